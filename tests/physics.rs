//! The engine against physics: closed-form solutions, index-2 systems with known answers, the
//! power balance of every shipped model, and the clipper against its analog-circuit twin.
//!
//! Tolerances are stated per test. "Relative over the run" means max|sim - exact| divided by
//! max|exact| over all samples.

mod common;
use common::model_files;

use bondsim::analysis::transient::{self, Outcome, Settings};
use bondsim::analysis::Prepared;

fn prepare_variant(path: &str, variant: Option<&str>, sets: &[(&str, &str)]) -> Prepared {
    let source = std::fs::read_to_string(path).unwrap();
    let sets: Vec<(String, String)> = sets
        .iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect();
    let c = bondsim::compile_source(
        bondsim::ModelText {
            text: &source,
            dir: std::path::Path::new(&path).parent(),
            edits: None,
            read: None,
        },
        variant,
        &sets,
    );
    assert!(
        !c.report.has_errors(),
        "{path}: {}",
        c.report.render(path, &source)
    );
    c.prepared.unwrap()
}

fn prepare(path: &str) -> Prepared {
    prepare_variant(path, None, &[])
}

fn run(p: &Prepared, outputs: &[&str], rtol: f64, atol: f64) -> Outcome {
    let mut s = Settings::of(&p.model.analyses[0]);
    s.rtol = rtol;
    s.atol = atol;
    let outputs: Vec<String> = outputs.iter().map(|s| s.to_string()).collect();
    let o = transient::run(p, &s, &outputs, &[], &mut |_| {}).unwrap();
    assert!(o.failure.is_none(), "{}: {:?}", p.model.name, o.failure);
    o
}

fn column(o: &Outcome, name: &str) -> Vec<f64> {
    let c = o.columns.iter().position(|x| x == name).unwrap();
    o.rows.iter().map(|r| r[c]).collect()
}

/// max|a - b| / max|b|.
fn rel_error(sim: &[f64], exact: &[f64]) -> f64 {
    assert_eq!(sim.len(), exact.len());
    let scale = exact.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let err = sim
        .iter()
        .zip(exact)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    err / scale
}

const TIGHT: (f64, f64) = (1e-10, 1e-13);

#[test]
fn rc_charging_matches_the_exponential_and_the_step_is_not_smeared() {
    let p = prepare("models/rc.json");
    let o = run(&p, &["C1.v", "R1.i"], TIGHT.0, TIGHT.1);
    let (r, c, t_on) = (1e3, 1e-6, 1e-3);
    let tau = r * c;
    let exact_v: Vec<f64> = o
        .times
        .iter()
        .map(|&t| {
            if t < t_on {
                0.0
            } else {
                1.0 - (-(t - t_on) / tau).exp()
            }
        })
        .collect();
    let exact_i: Vec<f64> = o
        .times
        .iter()
        .zip(&exact_v)
        .map(|(&t, v)| if t < t_on { 0.0 } else { (1.0 - v) / r })
        .collect();
    let ev = rel_error(&column(&o, "C1.v"), &exact_v);
    assert!(ev < 1e-6, "capacitor voltage: relative error {ev:e}");
    // The current jumps at the step: before it exactly zero, right at it the full 1 mA.
    let i = column(&o, "R1.i");
    let k_on = o.times.iter().position(|&t| t >= t_on).unwrap();
    assert_eq!(i[k_on - 1], 0.0);
    assert!(
        (i[k_on] - 1e-3).abs() < 1e-12,
        "current at the step {:e}",
        i[k_on]
    );
    let ei = rel_error(&i, &exact_i);
    assert!(ei < 1e-6, "resistor current: relative error {ei:e}");
}

#[test]
fn series_rlc_step_response_matches_the_underdamped_solution() {
    let p = prepare("models/rlc.json");
    let o = run(&p, &["C1.v", "L1.i"], TIGHT.0, TIGHT.1);
    let (r, l, c): (f64, f64, f64) = (10.0, 10e-3, 100e-6);
    let w0 = 1.0 / (l * c).sqrt();
    let zeta = r / 2.0 * (c / l).sqrt();
    assert!(zeta < 1.0, "the shipped RLC is underdamped");
    let wd = w0 * (1.0 - zeta * zeta).sqrt();
    let v = |t: f64| {
        1.0 - (-zeta * w0 * t).exp()
            * ((wd * t).cos() + zeta / (1.0 - zeta * zeta).sqrt() * (wd * t).sin())
    };
    let i = |t: f64| c * w0 / (1.0 - zeta * zeta).sqrt() * (-zeta * w0 * t).exp() * (wd * t).sin();
    let ev = rel_error(
        &column(&o, "C1.v"),
        &o.times.iter().map(|&t| v(t)).collect::<Vec<_>>(),
    );
    let ei = rel_error(
        &column(&o, "L1.i"),
        &o.times.iter().map(|&t| i(t)).collect::<Vec<_>>(),
    );
    assert!(
        ev < 1e-6 && ei < 1e-6,
        "relative errors: voltage {ev:e}, current {ei:e}"
    );
}

/// x(t) and v(t) of m x'' + c x' + k x = 0 from x(0) = x0, v(0) = 0.
fn msd_exact(t: f64) -> (f64, f64) {
    let (m, k, c, x0): (f64, f64, f64, f64) = (0.01, 1000.0, 0.2, 1e-3);
    let w0 = (k / m).sqrt();
    let zeta = c / (2.0 * (k * m).sqrt());
    let wd = w0 * (1.0 - zeta * zeta).sqrt();
    let e = (-zeta * w0 * t).exp();
    let x = x0 * e * ((wd * t).cos() + zeta / (1.0 - zeta * zeta).sqrt() * (wd * t).sin());
    let v = -x0 * w0 / (1.0 - zeta * zeta).sqrt() * e * (wd * t).sin();
    (x, v)
}

#[test]
fn mass_spring_damper_free_vibration_matches_the_closed_form() {
    let p = prepare("models/msd.json");
    let o = run(&p, &["body.v", "spring.f"], TIGHT.0, TIGHT.1);
    let exact_v: Vec<f64> = o.times.iter().map(|&t| msd_exact(t).1).collect();
    let exact_f: Vec<f64> = o.times.iter().map(|&t| 1000.0 * msd_exact(t).0).collect();
    let ev = rel_error(&column(&o, "body.v"), &exact_v);
    let ef = rel_error(&column(&o, "spring.f"), &exact_f);
    assert!(
        ev < 1e-6 && ef < 1e-6,
        "relative errors: velocity {ev:e}, spring force {ef:e}"
    );
}

#[test]
fn mechanical_and_analog_mass_spring_damper_give_the_same_trajectory() {
    let mech = run(
        &prepare("models/msd.json"),
        &["body.v", "spring.f"],
        1e-12,
        1e-15,
    );
    let analog = run(
        &prepare("models/msd-analog.json"),
        &["Cm.v", "Lk.i"],
        1e-12,
        1e-15,
    );
    let ev = rel_error(&column(&mech, "body.v"), &column(&analog, "Cm.v"));
    let ef = rel_error(&column(&mech, "spring.f"), &column(&analog, "Lk.i"));
    assert!(ev < 1e-9 && ef < 1e-9, "velocity {ev:e}, force {ef:e}");
}

#[test]
fn event_functions_find_the_damped_period() {
    let p = prepare("models/msd.json");
    let mut s = Settings::of(&p.model.analyses[0]);
    s.rtol = TIGHT.0;
    s.atol = TIGHT.1;
    let spring_force = p.expr_of("spring.f").unwrap();
    let o = transient::run(&p, &s, &[], &[spring_force], &mut |_| {}).unwrap();
    let rising: Vec<f64> = o.events.iter().filter(|e| e.2 > 0).map(|e| e.0).collect();
    assert!(rising.len() >= 5, "{:?}", o.events);
    let (m, k, c) = (0.01f64, 1000.0f64, 0.2f64);
    let wd = (k / m - (c / (2.0 * m)).powi(2)).sqrt();
    let period = 2.0 * std::f64::consts::PI / wd;
    for w in rising.windows(2) {
        assert!(
            ((w[1] - w[0]) - period).abs() < 1e-8 * period,
            "{} vs {period}",
            w[1] - w[0]
        );
    }
}

/// e^{At} of a 2x2 matrix, real or complex eigenvalues.
fn expm2(a: [[f64; 2]; 2], t: f64) -> [[f64; 2]; 2] {
    let tr = a[0][0] + a[1][1];
    let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    let s = tr / 2.0;
    let disc = s * s - det;
    // e^{At} = e^{st} (f0 I + f1 (A - sI))
    let (f0, f1) = if disc > 0.0 {
        let q = disc.sqrt();
        ((q * t).cosh(), (q * t).sinh() / q)
    } else if disc < 0.0 {
        let q = (-disc).sqrt();
        ((q * t).cos(), (q * t).sin() / q)
    } else {
        (1.0, t)
    };
    let e = (s * t).exp();
    let mut out = [[0.0; 2]; 2];
    for i in 0..2 {
        for j in 0..2 {
            let id = if i == j { 1.0 } else { 0.0 };
            out[i][j] = e * (f0 * id + f1 * (a[i][j] - s * id));
        }
    }
    out
}

#[test]
fn dc_motor_step_matches_the_second_order_response() {
    let p = prepare("models/dc-motor.json");
    let o = run(&p, &["motor.w", "motor.i"], TIGHT.0, TIGHT.1);
    // L di/dt = V - R i - K w; J dw/dt = K i - B w, with the load inertia and drag lumped in.
    let (v, r, l, k) = (6.0, 1.94, 45e-6, 0.0072);
    let (j, b) = (2.7e-7 + 3e-7, 1e-7 + 2e-7);
    let a = [[-r / l, -k / l], [k / j, -b / j]];
    let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    let u = [v / l, 0.0];
    // Steady state x_ss = -A^{-1} u; x(t) = x_ss - e^{At} x_ss from rest.
    let inv = [
        [a[1][1] / det, -a[0][1] / det],
        [-a[1][0] / det, a[0][0] / det],
    ];
    let xss = [
        -(inv[0][0] * u[0] + inv[0][1] * u[1]),
        -(inv[1][0] * u[0] + inv[1][1] * u[1]),
    ];
    let exact = |t: f64| {
        let e = expm2(a, t);
        let i = xss[0] - (e[0][0] * xss[0] + e[0][1] * xss[1]);
        let w = xss[1] - (e[1][0] * xss[0] + e[1][1] * xss[1]);
        (i, w)
    };
    let ei = rel_error(
        &column(&o, "motor.i"),
        &o.times.iter().map(|&t| exact(t).0).collect::<Vec<_>>(),
    );
    let ew = rel_error(
        &column(&o, "motor.w"),
        &o.times.iter().map(|&t| exact(t).1).collect::<Vec<_>>(),
    );
    assert!(
        ei < 1e-6 && ew < 1e-6,
        "relative errors: current {ei:e}, speed {ew:e}"
    );
    // Sanity: the no-load speed is about V/K, less what the drag takes.
    assert!((xss[1] - 824.0).abs() < 1.0, "{}", xss[1]);
}

#[test]
fn lever_behaves_as_one_mass_m1_plus_n2_m2() {
    let p = prepare("models/lever.json");
    let o = run(&p, &["mass1.v", "mass2.v"], TIGHT.0, TIGHT.1);
    let (m1, m2, n, f) = (0.02, 0.005, 3.0, 0.5);
    let a = f / (m1 + n * n * m2);
    let e1 = rel_error(
        &column(&o, "mass1.v"),
        &o.times.iter().map(|&t| a * t).collect::<Vec<_>>(),
    );
    let e2 = rel_error(
        &column(&o, "mass2.v"),
        &o.times.iter().map(|&t| n * a * t).collect::<Vec<_>>(),
    );
    assert!(e1 < 1e-6 && e2 < 1e-6, "{e1:e} {e2:e}");
    // It is index 2: one equation differentiated, one dummy derivative.
    assert_eq!(p.reduced.differentiated.len(), 1);
    assert_eq!(p.reduced.dummies.len(), 1);
}

#[test]
fn rack_and_pinion_has_effective_inertia_j_plus_m_r2() {
    let p = prepare("models/rack-pinion.json");
    let o = run(&p, &["pinion.w", "slider.v"], TIGHT.0, TIGHT.1);
    let (j, m, r, torque) = (2e-6, 0.05, 0.01, 1e-3);
    let alpha = torque / (j + m * r * r);
    let ew = rel_error(
        &column(&o, "pinion.w"),
        &o.times.iter().map(|&t| alpha * t).collect::<Vec<_>>(),
    );
    let ev = rel_error(
        &column(&o, "slider.v"),
        &o.times.iter().map(|&t| r * alpha * t).collect::<Vec<_>>(),
    );
    assert!(ew < 1e-6 && ev < 1e-6, "{ew:e} {ev:e}");
}

/// Required: 1e-6 of the largest term. Samples are consistent points, so the balance holds to
/// rounding; 1e-9 leaves room for ill-conditioned projections without hiding a real leak.
#[test]
fn power_balances_at_every_sample_for_every_model_and_variant() {
    let files = model_files();
    assert!(files.len() >= 10);
    for path in files {
        let source = std::fs::read_to_string(&path).unwrap();
        let variants: Vec<Option<String>> = std::iter::once(None)
            .chain(
                bondsim::check_source(bondsim::ModelText {
                    text: &source,
                    dir: std::path::Path::new(&path).parent(),
                    edits: None,
                    read: None,
                })
                .variants
                .iter()
                .map(|v| Some(v.clone())),
            )
            .collect();
        for variant in variants {
            let p = prepare_variant(&path, variant.as_deref(), &[]);
            let names: Vec<String> = p
                .model
                .components
                .iter()
                .map(|c| format!("{}.power", c.name))
                .collect();
            let refs: Vec<&str> = names.iter().map(|s| s.as_str()).collect();
            // The first 50 ms of the first analysis (the clipper's run for seconds).
            let mut s = Settings::of(&p.model.analyses[0]);
            s.stop = s.start + (s.stop - s.start).min(0.05);
            s.step = s.step.min(s.stop / 10.0);
            let names: Vec<String> = refs.iter().map(|x| x.to_string()).collect();
            let o = transient::run(&p, &s, &names, &[], &mut |_| {}).unwrap();
            assert!(o.failure.is_none(), "{path}: {:?}", o.failure);
            let sources: Vec<bool> = p
                .model
                .components
                .iter()
                .map(|c| c.kind.is_source())
                .collect();
            let mut worst = 0.0f64;
            for row in &o.rows {
                let delivered: f64 = row
                    .iter()
                    .zip(&sources)
                    .filter(|(_, s)| **s)
                    .map(|(v, _)| v)
                    .sum();
                let taken: f64 = row
                    .iter()
                    .zip(&sources)
                    .filter(|(_, s)| !**s)
                    .map(|(v, _)| v)
                    .sum();
                let largest = row.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                if largest > 0.0 {
                    worst = worst.max((delivered - taken).abs() / largest);
                }
            }
            assert!(
                worst < 1e-9,
                "{path} {variant:?}: power balance off by {worst:e} of the largest term"
            );
        }
    }
}

/// Required: 1e-13 of r*w. The cutter's speed is algebraic (the yoke ties it to the crank), and
/// its samples are read off the states through that equation's solution rather than solved
/// for: the constraint holds to rounding, where IDA's own point holds it to its corrector's
/// tolerance (6e-6 m/s here, unprojected).
#[test]
fn the_clippers_sampled_cutter_speed_keeps_the_yoke_kinematics_to_rounding() {
    let p = prepare("models/clipper.json");
    let s = Settings::of(&p.model.analyses[0]);
    let o = run(&p, &["cutter.v", "yoke.angle", "motor.w"], s.rtol, s.atol);
    let (v, angle, w) = (
        column(&o, "cutter.v"),
        column(&o, "yoke.angle"),
        column(&o, "motor.w"),
    );
    let r = 2e-3;
    let scale = w.iter().fold(0.0f64, |m, w| m.max((r * w).abs()));
    let worst = (0..v.len())
        .map(|i| (v[i] - r * angle[i].cos() * w[i]).abs())
        .fold(0.0f64, f64::max);
    assert!(scale > 1.0, "the crank turns: r*w up to {scale} m/s");
    assert!(
        worst < 1e-13 * scale,
        "v - r*cos(angle)*w up to {worst:e} m/s"
    );
}

#[test]
fn the_clipper_and_its_analog_circuit_twin_run_the_same_trajectory() {
    let (rtol, atol) = (1e-10, 1e-13);
    let mech = run(
        &prepare("models/clipper.json"),
        &["supply.power", "motor.w", "cutter.v"],
        rtol,
        atol,
    );
    let analog = run(
        &prepare("models/clipper-analog.json"),
        &["supply.power", "CJ.v", "Cm.v"],
        rtol,
        atol,
    );
    assert_eq!(mech.times.len(), 6001, "0.6 s every 0.1 ms");
    let ew = rel_error(&column(&mech, "motor.w"), &column(&analog, "CJ.v"));
    let ev = rel_error(&column(&mech, "cutter.v"), &column(&analog, "Cm.v"));
    let ep = rel_error(
        &column(&mech, "supply.power"),
        &column(&analog, "supply.power"),
    );
    // Same equations, different names and forms: they agree to the integration error.
    assert!(
        ew < 1e-6 && ev < 1e-5 && ep < 1e-6,
        "speed {ew:e}, cutter velocity {ev:e}, power {ep:e}"
    );
    // At 5.2 V the rotor settles near the 100 Hz (628 rad/s) the springs are tuned for.
    let w = column(&mech, "motor.w");
    let late = &w[5000..];
    let mean = late.iter().sum::<f64>() / late.len() as f64;
    assert!(
        (mean / (2.0 * std::f64::consts::PI) - 100.0).abs() < 3.0,
        "mean speed {mean} rad/s"
    );
}

#[test]
fn the_clipper_keeps_rotor_speed_and_angle_as_states() {
    for (path, variant, springs) in [
        ("models/clipper.json", None, true),
        ("models/clipper.json", Some("no_springs"), false),
    ] {
        let p = prepare_variant(path, variant, &[]);
        let r = &p.reduced;
        let states: Vec<&str> = r
            .states()
            .map(|k| r.dae.variables[k].name.as_str())
            .collect();
        let mut expected = vec!["w(rotor)", "motor.i", "yoke.angle"];
        if springs {
            expected.push("springs.f");
        }
        assert_eq!(states, expected, "{path} {variant:?}");
        let dummies: Vec<&str> = r
            .dummies
            .iter()
            .map(|d| r.dae.variables[d.var].name.as_str())
            .collect();
        // The slot friction's stuck equation reads der(v(slot)): it is a dummy too.
        assert_eq!(dummies, vec!["der(v(cut))", "der(v(slot))"]);
    }
    // Driven by an ideal speed source, only the angle (and the springs) keep states.
    let p = prepare("models/clipper-speed.json");
    let states: Vec<&str> = p
        .reduced
        .states()
        .map(|k| p.reduced.dae.variables[k].name.as_str())
        .collect();
    assert_eq!(states, vec!["yoke.angle", "springs.f"]);
}

#[test]
fn a_speed_driven_yoke_moves_the_cutter_as_r_w_cos() {
    let p = prepare("models/clipper-speed.json");
    let o = run(&p, &["cutter.v", "yoke.angle"], 1e-9, 1e-12);
    let w = 2.0 * std::f64::consts::PI * 100.0;
    let exact: Vec<f64> = o.times.iter().map(|&t| 0.002 * w * (w * t).cos()).collect();
    let e = rel_error(&column(&o, "cutter.v"), &exact);
    assert!(e < 1e-6, "{e:e}");
}

#[test]
fn parameters_can_be_set_with_units() {
    let heavy = prepare_variant("models/lever.json", None, &[("m2", "10 g")]);
    let o = run(&heavy, &["mass1.v"], TIGHT.0, TIGHT.1);
    let a = 0.5 / (0.02 + 9.0 * 0.01);
    let e = rel_error(
        &column(&o, "mass1.v"),
        &o.times.iter().map(|&t| a * t).collect::<Vec<_>>(),
    );
    assert!(e < 1e-6, "{e:e}");
}

#[test]
fn a_non_finite_residual_stops_the_run_naming_the_equation_and_keeping_the_samples() {
    let source = r#"{
      "format": "bondsim/1", "name": "collapse",
      "components": [
        { "name": "supply", "type": "voltage_source", "ports": { "p": "a" }, "V": "1 V*sqrt(1 - t/(5 ms))" },
        { "name": "load", "type": "resistor", "ports": { "p": "a", "n": "b" }, "R": "1 kohm" },
        { "name": "store", "type": "capacitor", "ports": { "p": "b" }, "C": "1 uF" }
      ],
      "analyses": [ { "name": "run", "type": "transient", "stop": "10 ms", "step": "0.1 ms", "outputs": ["store.v"] } ]
    }"#;
    let c = bondsim::compile_source(source, None, &[]);
    assert!(
        !c.report.has_errors(),
        "{}",
        c.report.render("collapse", source)
    );
    let p = c.prepared.unwrap();
    let s = Settings::of(&p.model.analyses[0]);
    let o = transient::run(&p, &s, &["store.v".to_string()], &[], &mut |_| {}).unwrap();
    let f = o
        .failure
        .expect("the supply's square root goes negative after 5 ms");
    assert!(f.last_good <= 5e-3 + 1e-12 && f.last_good > 4e-3, "{f}");
    assert_eq!(*o.times.last().unwrap(), f.last_good);
    let text = f.to_string();
    assert!(text.contains("supply"), "{text}");
}

/// The energy audit balances for every model: over the run, the mean power the sources supply
/// equals the sum of what every other component takes, to 1e-6 of the largest term (the
/// supplied power; for a free vibration, with no source, what the storage gives back to the
/// damper).
#[test]
fn the_energy_audit_balances_for_every_model() {
    use bondsim::analysis::audit;
    for path in model_files() {
        let source = std::fs::read_to_string(&path).unwrap();
        let p = prepare(&path);
        let mut a = p.model.analyses[0].clone();
        a.periodic = None;
        a.measures.clear();
        a.measures = audit::measures(&p, &a);
        let mut s = Settings::of(&a);
        s.stop = s.start + (s.stop - s.start).min(0.05);
        s.rtol = 1e-9;
        s.atol = 1e-12;
        let mut o = transient::run_analysis(&p, &a, &s, false, &mut |_| {}).unwrap();
        assert!(o.failure.is_none(), "{path}");
        let report = audit::audit(&p, &mut o, &a);
        assert_eq!(report.lines.len(), p.model.components.len());
        for l in &report.lines {
            // A converter's parts add up to what it takes.
            if !l.parts.is_empty() {
                let sum: f64 = l.parts.iter().map(|x| x.power).sum();
                assert!(
                    (sum - l.power).abs() <= 1e-12 * l.power.abs().max(1e-300),
                    "{path}"
                );
            }
        }
        let largest = report
            .lines
            .iter()
            .fold(0.0f64, |m, l| m.max(l.power.abs()));
        assert!(largest > 0.0, "{path}: nothing happens? {}", source.len());
        assert!(
            report.balance.abs() <= 1e-6 * largest,
            "{path}: supplied {} W, taken {} W",
            report.supplied,
            report.taken
        );
    }
}

/// In the mobility analogy a force or torque source imposes a through value and a velocity or
/// speed source an across value, whatever the bond graph calls them (Se, Sf). The network
/// checks had them the other way round (found by the fuzzer): two forces on one mass were
/// refused as a loop of across sources, and velocity sources in series as a force with nowhere
/// to go, while the real conflicts slipped through to the structure stage.
#[test]
fn mechanical_sources_are_through_or_across_as_the_mobility_analogy_says() {
    // 1 N - 2 N on 1 kg for 1 ms: v = -1 mm/s.
    let p = prepare("tests/data/sources/two-force-sources-on-a-mass.json");
    let o = run(&p, &["body.v"], 1e-9, 1e-12);
    let v = *column(&o, "body.v").last().unwrap();
    assert!((v + 1e-3).abs() < 1e-9, "{v}");
    // The body moves at the sum of the two: 1.5 m/s.
    let p = prepare("tests/data/sources/velocity-sources-in-series.json");
    let o = run(&p, &["body.v"], 1e-9, 1e-12);
    assert!(column(&o, "body.v").iter().all(|v| (v - 1.5).abs() < 1e-9));
    // The real conflicts are named by the network checks.
    for (file, code, culprits) in [
        ("two-velocity-sources-in-parallel", "E304", "`v1`, `v2`"),
        ("force-sources-in-series", "E305", "`f1`"),
    ] {
        let path = format!("tests/data/sources/{file}.json");
        let source = std::fs::read_to_string(&path).unwrap();
        let checked = bondsim::check_source(&source);
        let text = checked.report.render(&path, &source);
        assert!(
            text.starts_with(&format!("error[{code}]")) && text.contains(culprits),
            "{file}: {text}"
        );
    }
}

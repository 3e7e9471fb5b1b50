//! The clipper study: the measures against an independent solution of the thesis's equations,
//! the published numbers the engine must reproduce, and the CLI contract other tools rely on.

mod common;
use common::bondsim;

use bondsim::analysis::study;
use bondsim::analysis::transient::{self, Settings};
use bondsim::validate::{Analysis, SweepSpec};

fn source(path: &str) -> String {
    std::fs::read_to_string(path).unwrap()
}

/// The thesis's equations (CASE_STUDY.md) integrated by hand with classical RK4 at a fixed
/// step, the cutter's acceleration eliminated analytically: nothing shared with the engine but
/// the parameter values. Returns (mean supply power, mean rotation frequency) over whole
/// revolutions between `from` and `to` seconds.
#[allow(clippy::too_many_arguments)]
fn reference_clipper(v: f64, springs: bool, from: f64, to: f64) -> (f64, f64) {
    let (r_w, l, kt, j, b, tc) = (1.94, 45e-6, 0.0072, 2.7e-7, 0.0, 0.2e-3);
    let (r, m) = (0.002, 0.003);
    let k = if springs {
        m * (2.0 * std::f64::consts::PI * 100.0f64).powi(2)
    } else {
        0.0
    };
    let (mu_x, n, mu_y) = (0.4, 3.5, 0.25);
    let (v_th, w_th) = (1e-4, 0.01);
    // state: current, speed, angle, energy drawn from the supply
    let deriv = |s: [f64; 4]| -> [f64; 4] {
        let (i, w, th) = (s[0], s[1], s[2]);
        let (c, sn) = (th.cos(), th.sin());
        let vx = r * c * w;
        let vy = r * sn * w;
        let ty = (vy / v_th).tanh();
        // F_x = m*(r*c*dw - r*sn*w^2) + k*r*sn + mu_x*N*tanh(vx/v_th) = m*r*c*dw + g
        let g = -m * r * sn * w * w + k * r * sn + mu_x * n * (vx / v_th).tanh();
        let rhs = kt * i - b * w - tc * (w / w_th).tanh() - r * c * g;
        // J dw + r*c*(m r c dw) + r*sn*mu_y*|m r c dw + g|*ty = rhs: try both signs of F_x.
        let mut dw = f64::NAN;
        for sign in [1.0, -1.0] {
            let den = j + m * r * r * c * c + r * sn * mu_y * ty * sign * m * r * c;
            let cand = (rhs - r * sn * mu_y * ty * sign * g) / den;
            let fx = m * r * c * cand + g;
            if fx * sign >= 0.0 {
                dw = cand;
                break;
            }
        }
        let di = (v - r_w * i - kt * w) / l;
        [di, dw, w, v * i]
    };
    let dt = 2.5e-7;
    let mut s = [0.0f64; 4];
    let mut t = 0.0;
    let two_pi = 2.0 * std::f64::consts::PI;
    let mut first: Option<(f64, f64)> = None;
    let mut last: Option<(f64, f64)> = None;
    let mut revs = 0usize;
    while t < to {
        let k1 = deriv(s);
        let add = |a: [f64; 4], d: [f64; 4], h: f64| {
            [
                a[0] + h * d[0],
                a[1] + h * d[1],
                a[2] + h * d[2],
                a[3] + h * d[3],
            ]
        };
        let k2 = deriv(add(s, k1, dt / 2.0));
        let k3 = deriv(add(s, k2, dt / 2.0));
        let k4 = deriv(add(s, k3, dt));
        let next: [f64; 4] =
            std::array::from_fn(|q| s[q] + dt / 6.0 * (k1[q] + 2.0 * k2[q] + 2.0 * k3[q] + k4[q]));
        // A revolution ends where the angle passes a multiple of 2*pi (interpolated).
        let (a0, a1) = ((s[2] / two_pi).floor(), (next[2] / two_pi).floor());
        if a1 > a0 && t >= from {
            let target = a1 * two_pi;
            let frac = (target - s[2]) / (next[2] - s[2]);
            let tc_ = t + frac * dt;
            let e = s[3] + frac * (next[3] - s[3]);
            if first.is_none() {
                first = Some((tc_, e));
            } else {
                revs += 1;
            }
            last = Some((tc_, e));
        }
        s = next;
        t += dt;
    }
    let (t0, e0) = first.unwrap();
    let (t1, e1) = last.unwrap();
    ((e1 - e0) / (t1 - t0), revs as f64 / (t1 - t0))
}

#[test]
fn steady_power_and_frequency_agree_with_an_independent_solution_to_0_1_percent() {
    let src = source("models/clipper/ch5.json");
    for (variant, springs) in [("springs", true), ("no_springs", false)] {
        let sets = vec![("V".to_string(), "5.2 V".to_string())];
        let o = study::evaluate(&src, Some(variant), &sets, "steady").unwrap();
        let settle = o.settle.clone().unwrap();
        assert!(settle.settled && settle.time < 1.0, "{variant}: {settle:?}");
        let (p, f) = (o.measure("P").unwrap(), o.measure("f").unwrap());
        // The reference, well past the same settling time, over 20 revolutions.
        let (p_ref, f_ref) = reference_clipper(5.2, springs, 0.4, 0.6);
        // Required: 0.1 %. Measured: about 1e-6; 2e-5 leaves room without hiding a real error.
        assert!(
            (p / p_ref - 1.0).abs() < 2e-5,
            "{variant}: P = {p} W, reference {p_ref} W"
        );
        assert!(
            (f / f_ref - 1.0).abs() < 2e-5,
            "{variant}: f = {f} Hz, reference {f_ref} Hz"
        );
    }
}

#[test]
fn measures_of_a_speed_driven_yoke_have_their_closed_forms() {
    // Cutter velocity r*w*cos(w t): mean 0, RMS r*w/sqrt(2), max r*w, frequency w/(2 pi).
    let src = source("models/clipper-speed.json").replace(
        r#""outputs": ["drive.power", "cutter.v", "yoke.fx"] }"#,
        r#""outputs": ["drive.power", "cutter.v", "yoke.fx"],
            "measures": { "vmean": { "mean": "cutter.v", "periods": 5, "of": "yoke.angle" },
                          "vrms": { "rms": "cutter.v", "periods": 5, "of": "yoke.angle" },
                          "vmax": { "max": "cutter.v", "from": "50 ms" },
                          "f": { "frequency": "yoke.angle" },
                          "x_rms_window": { "rms": "yoke.x", "from": "20 ms", "to": "70 ms" } } }"#,
    );
    let c = bondsim::compile_source(&src, None, &[]);
    assert!(!c.report.has_errors(), "{}", c.report.render("speed", &src));
    let p = c.prepared.unwrap();
    let a = &p.model.analyses[0];
    let mut s = Settings::of(a);
    s.rtol = 1e-10;
    s.atol = 1e-13;
    let o = transient::run_analysis(&p, a, &s, false, &mut |_| {}).unwrap();
    let w = 2.0 * std::f64::consts::PI * 100.0;
    let rw = 0.002 * w;
    let get = |n: &str| o.measure(n).unwrap();
    assert!(get("vmean").abs() < 1e-8 * rw, "{}", get("vmean"));
    assert!(
        (get("vrms") / (rw / 2f64.sqrt()) - 1.0).abs() < 1e-8,
        "{}",
        get("vrms")
    );
    // The maximum is sampled every 0.1 ms: the peak is within a sampling step.
    assert!(
        get("vmax") <= rw * (1.0 + 1e-9) && get("vmax") > rw * (1.0 - 1e-3),
        "{}",
        get("vmax")
    );
    assert!((get("f") - 100.0).abs() < 1e-8, "{}", get("f"));
    // x = r*sin(w t): RMS over 5 whole periods is r/sqrt(2).
    assert!(
        (get("x_rms_window") / (0.002 / 2f64.sqrt()) - 1.0).abs() < 1e-8,
        "{}",
        get("x_rms_window")
    );
}

fn target(path: &str, sets: &[(&str, &str)]) -> Vec<study::TargetResult> {
    let src = source(path);
    let sets: Vec<(String, String)> = sets
        .iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect();
    let c = bondsim::compile_source(&src, None, &sets);
    let p = c.prepared.unwrap();
    let spec = p
        .model
        .analyses
        .iter()
        .find(|a| a.name == "at_f")
        .unwrap()
        .target
        .clone()
        .unwrap();
    spec.variants
        .iter()
        .map(|v| {
            let r = study::run_target(&src, &sets, &spec, v.as_deref());
            assert!(r.converged, "{path} {v:?}: {:?}", r.problem);
            r
        })
        .collect()
}

fn power(r: &study::TargetResult) -> f64 {
    r.measures.iter().find(|m| m.name == "P").unwrap().value
}

#[test]
fn table_7_1_is_reproduced_within_2_mw() {
    // Thesis table 7.1, simulated column, at the 26 Hz resonance: 25 mW without springs, 20 mW
    // with (a 22 % reduction).
    let r = target("models/clipper/setup.json", &[]);
    let (without, with) = (power(&r[0]), power(&r[1]));
    assert_eq!(r[0].variant.as_deref(), Some("no_springs"));
    assert!(
        (without - 0.025).abs() < 0.002,
        "without springs {without} W"
    );
    assert!((with - 0.020).abs() < 0.002, "with springs {with} W");
}

#[test]
fn chapter_5_low_friction_savings_are_reproduced_within_6_points() {
    // Section 5.2: guard Coulomb force cut to 0.01 N; savings 93, 75, 55 % at 100 Hz for motor
    // friction 0, 0.2 and 0.6 mN*m.
    for (tc, published) in [("0 N*m", 93.0), ("0.2 mN*m", 75.0), ("0.6 mN*m", 55.0)] {
        let r = target(
            "models/clipper/ch5.json",
            &[("N", "0.01 N/0.4"), ("Tc", tc)],
        );
        let saving = 100.0 * (1.0 - power(&r[1]) / power(&r[0]));
        assert!(
            (saving - published).abs() < 6.0,
            "Tc = {tc}: saving {saving:.1} %, published {published} %"
        );
    }
}

/// The chapter 5 clipper's sweep `name` cut to its first `points` values, and the analysis it
/// runs.
fn ch5_sweep(name: &str, points: usize) -> (String, SweepSpec, Analysis) {
    let src = source("models/clipper/ch5.json");
    let p = bondsim::compile_source(&src, None, &[]).prepared.unwrap();
    let sweep = p.model.analyses.iter().find(|a| a.name == name).unwrap();
    let mut spec = sweep.sweep.clone().unwrap();
    spec.parameters[0].1.truncate(points);
    let inner = p
        .model
        .analyses
        .iter()
        .find(|a| a.name == spec.analysis)
        .unwrap()
        .clone();
    (src, spec, inner)
}

#[test]
fn a_sweep_gives_the_same_table_on_one_thread_as_on_all() {
    let (src, spec, inner) = ch5_sweep("sweep_Tc", 3);
    let inner = &inner;
    let all = study::run_sweep(&src, &[], &spec, inner, &|| {});
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| study::run_sweep(&src, &[], &spec, inner, &|| {}));
    assert_eq!(all.len(), 6);
    for (a, b) in all.iter().zip(&one) {
        assert_eq!(a.variant, b.variant);
        let pa: Vec<f64> = a.measures.iter().map(|m| m.value).collect();
        let pb: Vec<f64> = b.measures.iter().map(|m| m.value).collect();
        assert_eq!(pa, pb, "identical, not merely close");
    }
    // More motor friction costs more power, in both variants.
    for v in ["no_springs", "springs"] {
        let ps: Vec<f64> = all
            .iter()
            .filter(|r| r.variant.as_deref() == Some(v))
            .map(|r| r.measures[0].value)
            .collect();
        assert!(ps.windows(2).all(|w| w[1] > w[0]), "{v}: {ps:?}");
    }
}

/// A target sweep continues each point from its neighbour (its cycle, its return map, a first
/// guess on the line through the last two answers, one revolution reported): every row must
/// still be the target a cold run finds, to the analysis's `periodic.rtol` (1e-5).
#[test]
fn a_continued_target_sweep_agrees_with_cold_targets_to_its_periodic_rtol() {
    let (src, spec, inner) = ch5_sweep("sweep_mu_x", 4);
    let inner = &inner;
    let rows = study::run_sweep(&src, &[], &spec, inner, &|| {});
    assert_eq!(rows.len(), 8);
    let target = inner.target.clone().unwrap();
    for r in &rows {
        let mu = r.parameters[0].1;
        let sets = [("mu_x".to_string(), format!("{mu}"))];
        let cold = study::run_target(&src, &sets, &target, r.variant.as_deref());
        assert!(cold.converged, "{:?}", cold.problem);
        let continued = r.target.as_ref().unwrap();
        assert!(continued.converged, "{:?}", continued.problem);
        let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
        assert!(
            rel(continued.value, cold.value) < 1e-5,
            "mu_x = {mu} {:?}: V {} continued, {} cold",
            r.variant,
            continued.value,
            cold.value
        );
        for m in &cold.measures {
            let c = r.measures.iter().find(|x| x.name == m.name).unwrap();
            assert!(
                rel(c.value, m.value) < 1e-5,
                "mu_x = {mu} {:?}: {} {} continued, {} cold",
                r.variant,
                m.name,
                c.value,
                m.value
            );
        }
        assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    }
}

#[test]
fn every_clipper_model_answers_the_json_contract() {
    let mut models: Vec<String> = std::fs::read_dir("models/clipper")
        .unwrap()
        .map(|e| e.unwrap().path().display().to_string())
        .filter(|p| p.ends_with(".json"))
        .collect();
    models.sort();
    assert_eq!(models.len(), 6, "{models:?}");
    let required = [
        "V", "R", "L", "K", "J", "B", "Tc", "r", "m", "k", "mu_x", "N", "c_x", "mu_y", "c_y",
    ];
    for m in &models {
        let checked = bondsim::check_source(&source(m));
        let base = checked.base.unwrap_or_else(|| panic!("{m} is valid"));
        for name in required {
            assert!(
                base.parameters.iter().any(|p| p.name == name),
                "{m} declares `{name}`"
            );
        }
        let variants = &checked.variants;
        assert!(
            variants.contains(&"springs".to_string())
                && variants.contains(&"no_springs".to_string()),
            "{m}: {variants:?}"
        );
        for variant in ["springs", "no_springs"] {
            let (code, stdout, stderr) = bondsim(&[
                "run",
                m,
                "--analysis",
                "steady",
                "--variant",
                variant,
                "--set",
                "V=5.0",
                "--json",
            ]);
            assert_eq!(code, 0, "{m} {variant}: {stderr}");
            let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
            let p = v["measures"]["P"].as_f64().unwrap_or(f64::NAN);
            let f = v["measures"]["f"].as_f64().unwrap_or(f64::NAN);
            assert!(p > 0.0 && f > 0.0, "{m} {variant}: P = {p}, f = {f}");
            assert_eq!(v["periodic"]["settled"], true, "{m} {variant} settles");
        }
    }
}

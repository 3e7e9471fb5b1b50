//! User definitions against physics and against the flat models they stand for: a component
//! given by its equations (the Duffing oscillator's cubic spring, Chua's diode) matched to an
//! independent numerical solution, a subsystem used several times matched to its closed-form
//! response and to the flat file it flattens to, the clipper written with subsystems matched to
//! the flat clipper, and a library imported by two models.
//!
//! Tolerances are stated per test; "of range" means divided by max|reference| over the run.

mod common;

use bondsim::analysis::transient::{self, Outcome, Settings};
use bondsim::analysis::{linear, Prepared};
use std::path::Path;

fn compile(path: &str, variant: Option<&str>, sets: &[(&str, &str)]) -> Prepared {
    let source = std::fs::read_to_string(path).unwrap();
    let sets: Vec<(String, String)> = sets
        .iter()
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .collect();
    let text = bondsim::ModelText {
        text: &source,
        dir: Path::new(path).parent(),
        edits: None,
        read: None,
    };
    let c = bondsim::compile_source(text, variant, &sets);
    assert!(
        !c.report.has_errors(),
        "{path}: {}",
        c.report.render(path, &source)
    );
    c.prepared.unwrap()
}

fn compile_text(source: &str) -> Prepared {
    let c = bondsim::compile_source(source, None, &[]);
    assert!(
        !c.report.has_errors(),
        "{}",
        c.report.render("model", source)
    );
    c.prepared.unwrap()
}

fn run(p: &Prepared, outputs: &[&str]) -> Outcome {
    let s = Settings::of(&p.model.analyses[0]);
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
fn of_range(sim: &[f64], reference: &[f64]) -> f64 {
    assert_eq!(sim.len(), reference.len());
    let scale = reference.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let err = sim
        .iter()
        .zip(reference)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    err / scale
}

/// max|a - b| / (max b - min b): compare.py's measure of a signal's error.
fn of_span(sim: &[f64], reference: &[f64]) -> f64 {
    assert_eq!(sim.len(), reference.len());
    let hi = reference.iter().fold(f64::NEG_INFINITY, |m, x| m.max(*x));
    let lo = reference.iter().fold(f64::INFINITY, |m, x| m.min(*x));
    let err = sim
        .iter()
        .zip(reference)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    err / (hi - lo)
}

/// Classical Runge-Kutta on `y' = f(t, y)`, sampled every `every` steps of `h`.
fn rk4(
    f: impl Fn(f64, &[f64]) -> Vec<f64>,
    y0: &[f64],
    h: f64,
    steps: usize,
    every: usize,
) -> Vec<Vec<f64>> {
    let mut y = y0.to_vec();
    let mut out = vec![y.clone()];
    let axpy = |y: &[f64], k: &[f64], a: f64| -> Vec<f64> {
        y.iter().zip(k).map(|(y, k)| y + a * k).collect()
    };
    for n in 0..steps {
        let t = n as f64 * h;
        let k1 = f(t, &y);
        let k2 = f(t + h / 2.0, &axpy(&y, &k1, h / 2.0));
        let k3 = f(t + h / 2.0, &axpy(&y, &k2, h / 2.0));
        let k4 = f(t + h, &axpy(&y, &k3, h));
        for i in 0..y.len() {
            y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        if (n + 1) % every == 0 {
            out.push(y.clone());
        }
    }
    out
}

#[test]
fn a_duffing_oscillator_with_a_user_cubic_spring_matches_an_independent_solution() {
    // x'' + 0.1 x' + x + x^3 = 0.5 cos(1.8 t), x(0) = 1 m, at rest; 20 s sampled every 10 ms.
    let p = compile("models/duffing.json", None, &[]);
    let o = run(&p, &["spring.x", "body.v"]);
    let reference = rk4(
        |t, y| {
            let (x, v) = (y[0], y[1]);
            vec![v, 0.5 * (1.8 * t).cos() - 0.1 * v - x - x * x * x]
        },
        &[1.0, 0.0],
        1e-4,
        200_000,
        100,
    );
    let x_ref: Vec<f64> = reference.iter().map(|y| y[0]).collect();
    let v_ref: Vec<f64> = reference.iter().map(|y| y[1]).collect();
    let ex = of_range(&column(&o, "spring.x"), &x_ref);
    let ev = of_range(&column(&o, "body.v"), &v_ref);
    assert!(ex < 1e-6 && ev < 1e-6, "x {ex:e}, v {ev:e} of range");
}

#[test]
fn chuas_circuit_with_a_user_diode_follows_an_independent_solution_and_its_double_scroll() {
    // The Modelica example's circuit: C1 dv1/dt = G (v2 - v1) - g(v1), C2 dv2/dt = G (v1 - v2) - iL,
    // L diL/dt = v2 - Ro iL, with v1 on C1 (the diode's node) and v2 on C2.
    let p = compile("models/chua.json", None, &[]);
    let (l, ro, g, c1, c2, ga, gb, ve) =
        (18.0, 12.5e-3, 0.565, 10.0, 100.0, -0.757576, -0.409091, 1.0);
    let diode = |v: f64| gb * v + (ga - gb) * ((v + ve).abs() - (v - ve).abs()) / 2.0;
    let f = |_t: f64, y: &[f64]| {
        let (v1, v2, il) = (y[0], y[1], y[2]);
        vec![
            (g * (v2 - v1) - diode(v1)) / c1,
            (g * (v1 - v2) - il) / c2,
            (v2 - ro * il) / l,
        ]
    };
    // The first 300 s: long enough to leave the start, short enough that the chaos has not
    // amplified the two solutions' rounding apart.
    let mut s = Settings::of(&p.model.analyses[0]);
    s.stop = 300.0;
    s.rtol = 1e-11;
    s.atol = 1e-13;
    let outputs: Vec<String> = ["c1.v", "c2.v", "l.i"]
        .iter()
        .map(|x| x.to_string())
        .collect();
    let o = transient::run(&p, &s, &outputs, &[], &mut |_| {}).unwrap();
    assert!(o.failure.is_none());
    let reference = rk4(f, &[4.0, 0.0, 0.0], 1e-3, 300_000, 1000);
    for (k, name) in ["c1.v", "c2.v", "l.i"].iter().enumerate() {
        let r: Vec<f64> = reference.iter().map(|y| y[k]).collect();
        let e = of_range(&column(&o, name), &r);
        assert!(e < 1e-5, "{name}: {e:e} of range");
    }
    // Over the example's whole run the state visits both scrolls, around v1 = +-1.5 V.
    let o = run(&p, &["c1.v"]);
    let v1 = column(&o, "c1.v");
    let (lo, hi) = v1
        .iter()
        .fold((0.0f64, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
    assert!(lo < -1.5 && hi > 1.5, "c1.v stays within [{lo}, {hi}]");
}

/// The transfer function of the LC ladder, from its chain (ABCD) matrices.
fn ladder_gain(hz: f64, sections: usize, r: f64, l: f64, c: f64) -> faer::c64 {
    use faer::c64;
    let w = 2.0 * std::f64::consts::PI * hz;
    let mul = |a: [c64; 4], b: [c64; 4]| {
        [
            a[0] * b[0] + a[1] * b[2],
            a[0] * b[1] + a[1] * b[3],
            a[2] * b[0] + a[3] * b[2],
            a[2] * b[1] + a[3] * b[3],
        ]
    };
    let one = c64::new(1.0, 0.0);
    let zero = c64::new(0.0, 0.0);
    let series = [one, c64::new(0.0, w * l), zero, one];
    let shunt = [one, zero, c64::new(0.0, w * c), one];
    let mut t = [one, zero, zero, one];
    for _ in 0..sections {
        t = mul(mul(t, series), shunt);
    }
    // Vs = V1 + Rs I1 with V1 = A V2 + B I2, I1 = C V2 + D I2 and I2 = V2 / RL.
    let rl = c64::new(r, 0.0);
    let vs_over_v2 = t[0] + t[1] / rl + rl * (t[2] + t[3] / rl);
    one / vs_over_v2
}

#[test]
fn an_lc_ladder_of_one_subsystem_used_four_times_matches_its_transfer_function() {
    let p = compile("models/rlc-ladder.json", None, &[]);
    let op = linear::start_point(&p).unwrap();
    let hz: Vec<f64> = (0..80)
        .map(|k| 1e6 * 1000f64.powf(k as f64 / 79.0))
        .collect();
    let h = linear::frequency_response(&p, &op, "source", "load.v", &hz).unwrap();
    for q in &h {
        let exact = ladder_gain(q.hz, 4, 50.0, 250e-9, 100e-12);
        let err = (faer::c64::new(q.re, q.im) - exact).norm() / exact.norm().max(1e-3);
        assert!(err < 1e-9, "at {} Hz: {err:e}", q.hz);
    }
}

/// The ladder written flat, as the flattening promises to read it.
const FLAT_LADDER: &str = r#"{
  "format": "bondsim/1", "name": "flat-ladder",
  "parameters": { "R": "50 ohm", "L": "250 nH", "C": "100 pF" },
  "components": [
    { "name": "source", "type": "voltage_source", "ports": { "p": "in" }, "V": "1 V" },
    { "name": "rs", "type": "resistor", "ports": { "p": "in", "n": "n0" }, "R": "R" },
    { "name": "s1.l", "type": "inductor", "ports": { "p": "n0", "n": "n1" }, "L": "L" },
    { "name": "s1.c", "type": "capacitor", "ports": { "p": "n1" }, "C": "SC1" },
    { "name": "s2.l", "type": "inductor", "ports": { "p": "n1", "n": "n2" }, "L": "L" },
    { "name": "s2.c", "type": "capacitor", "ports": { "p": "n2" }, "C": "C" },
    { "name": "s3.l", "type": "inductor", "ports": { "p": "n2", "n": "n3" }, "L": "L" },
    { "name": "s3.c", "type": "capacitor", "ports": { "p": "n3" }, "C": "C" },
    { "name": "s4.l", "type": "inductor", "ports": { "p": "n3", "n": "out" }, "L": "L" },
    { "name": "s4.c", "type": "capacitor", "ports": { "p": "out" }, "C": "C" },
    { "name": "load", "type": "resistor", "ports": { "p": "out" }, "R": "R" }
  ],
  "analyses": [ { "name": "step", "type": "transient", "stop": "200 ns", "step": "0.5 ns" } ]
}"#;

#[test]
fn a_subsystem_flattens_to_the_flat_file_it_stands_for_and_its_parts_take_settings() {
    // `--set s1.C` reaches one instance's parameter, and `s1.c.C` would reach its part's.
    let p = compile("models/rlc-ladder.json", None, &[("s1.C", "150 pF")]);
    // The flat file cannot name `s1.c` (dotted names are the flattening's): its names differ,
    // its numbers may not.
    let flat = FLAT_LADDER
        .replace("\"s1.", "\"a1_")
        .replace("\"s2.", "\"a2_")
        .replace("\"s3.", "\"a3_")
        .replace("\"s4.", "\"a4_")
        .replace("\"SC1\"", "\"150 pF\"");
    let q = compile_text(&flat);
    assert_eq!(p.reduced.dae.variables.len(), q.reduced.dae.variables.len());
    let a = run(&p, &["load.v", "s1.l.i", "s4.c.v"]);
    let b = run(&q, &["load.v", "a1_l.i", "a4_c.v"]);
    for (x, y) in [
        ("load.v", "load.v"),
        ("s1.l.i", "a1_l.i"),
        ("s4.c.v", "a4_c.v"),
    ] {
        let (u, v) = (column(&a, x), column(&b, y));
        assert_eq!(u, v, "{x} differs from the flat model's {y}");
    }
    // The instance's setting moved the response: the unset model differs.
    let base = run(&compile("models/rlc-ladder.json", None, &[]), &["load.v"]);
    assert_ne!(column(&base, "load.v"), column(&a, "load.v"));
    // The part's own parameter, inside the subsystem, set directly.
    let part = run(
        &compile("models/rlc-ladder.json", None, &[("s1.c.C", "150 pF")]),
        &["load.v"],
    );
    assert_eq!(column(&part, "load.v"), column(&a, "load.v"));
}

#[test]
fn the_clipper_written_with_subsystems_gives_the_flat_clippers_numbers() {
    for variant in ["springs", "no_springs"] {
        let flat = compile("models/clipper/ch5.json", Some(variant), &[]);
        let parts = compile("models/clipper/ch5-parts.json", Some(variant), &[]);
        let run_steady = |p: &Prepared| {
            let a = p
                .model
                .analyses
                .iter()
                .find(|a| a.name == "steady")
                .unwrap();
            transient::run_analysis(p, a, &Settings::of(a), true, &mut |_| {}).unwrap()
        };
        let (a, b) = (run_steady(&flat), run_steady(&parts));
        assert!(!a.measures.is_empty());
        for m in &a.measures {
            let other = b
                .measures
                .iter()
                .find(|x| x.name == m.name)
                .unwrap_or_else(|| panic!("{variant}: no measure {}", m.name));
            let rel = (m.value - other.value).abs() / m.value.abs().max(1e-30);
            assert!(
                rel <= 1e-6,
                "{variant} {}: {} flat, {} with subsystems ({rel:e})",
                m.name,
                m.value,
                other.value
            );
        }
    }
}

#[test]
fn one_library_serves_two_models_and_its_mistakes_point_into_it() {
    for model in ["models/duffing.json", "models/isolator.json"] {
        let source = std::fs::read_to_string(model).unwrap();
        assert!(
            source.contains("lib/mechanics.json"),
            "{model} imports the library"
        );
        let p = compile(model, None, &[]);
        assert!(p.model.components.iter().any(|c| c.kind.user.is_some()));
        run(&p, &[]);
    }
    // A mistake inside an imported library is shown in the library's file, at its line.
    let dir = common::Scratch::new("import");
    std::fs::create_dir_all(dir.join("lib")).unwrap();
    let lib = std::fs::read_to_string("models/lib/mechanics.json")
        .unwrap()
        .replace("\"f = k*x + k3*x^3\"", "\"f = k*x + k3*x^2\"");
    std::fs::write(dir.join("lib/mechanics.json"), &lib).unwrap();
    let model = std::fs::read_to_string("models/duffing.json").unwrap();
    std::fs::write(dir.join("duffing.json"), &model).unwrap();
    let path = dir.join("duffing.json");
    let (code, _, err) = common::bondsim(&["check", path.to_str().unwrap()]);
    assert_eq!(code, 1, "{err}");
    let line = lib.lines().position(|l| l.contains("k3*x^2")).unwrap() + 1;
    assert!(err.contains("E203"), "{err}");
    assert!(
        err.contains(&format!("lib/mechanics.json:{line}:")),
        "the error is not shown at line {line} of the library:\n{err}"
    );
    // An import that does not exist names the path as written.
    std::fs::remove_file(dir.join("lib/mechanics.json")).unwrap();
    let (code, _, err) = common::bondsim(&["check", path.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(
        err.contains("E604") && err.contains("lib/mechanics.json"),
        "{err}"
    );
}

#[test]
fn a_user_component_balances_power_with_the_network() {
    // The cubic spring's `power` (what it takes from the network, made from its ports) is the
    // rate of change of its energy k x^2/2 + k3 x^4/4: check against the sampled energy.
    let p = compile("models/duffing.json", None, &[]);
    let o = run(&p, &["spring.x", "spring.power"]);
    let x = column(&o, "spring.x");
    let power = column(&o, "spring.power");
    let energy: Vec<f64> = x.iter().map(|x| x * x / 2.0 + x.powi(4) / 4.0).collect();
    let h = 0.01;
    let mut worst = 0.0f64;
    for i in 1..x.len() - 1 {
        let rate = (energy[i + 1] - energy[i - 1]) / (2.0 * h);
        worst = worst.max((rate - power[i]).abs());
    }
    let scale = power.iter().fold(0.0f64, |m, p| m.max(p.abs()));
    // Central differences over 10 ms: second order, about (h^2/6) |P''| of a 1 rad/s motion.
    assert!(worst / scale < 1e-3, "{:e}", worst / scale);
}

#[test]
fn the_schema_describes_definitions_imports_and_their_instances() {
    let schema = bondsim::schema::schema();
    let props = &schema["properties"];
    assert!(props["definitions"].is_object() && props["import"].is_object());
    let def = &schema["$defs"]["definition"]["properties"];
    for key in bondsim::model::DEFINITION_KEYS {
        assert!(
            def[*key].is_object(),
            "the schema has no definition key `{key}`"
        );
    }
    // An instance of a user type is a component the schema accepts.
    let alternatives = schema["$defs"]["component"]["oneOf"].as_array().unwrap();
    assert!(alternatives
        .iter()
        .any(|c| c["properties"]["type"]["not"].is_object()));
}

#[test]
fn a_ball_on_a_user_defined_floor_bounces_to_the_analytic_heights() {
    // Dropped from h0 = 1 m with restitution e = 0.8: the k-th apex is e^(2k) h0, and the k-th
    // flight lasts 2 e^k sqrt(2 g h0)/g after the first fall of sqrt(2 h0/g).
    let p = compile("models/bouncing-ball.json", None, &[]);
    let o = run(&p, &["floor.h", "ball.v"]);
    let (h, t) = (column(&o, "floor.h"), o.times.clone());
    let (g, h0, e) = (9.81f64, 1.0f64, 0.8f64);
    let v1 = (2.0 * g * h0).sqrt();
    let mut impact = (2.0 * h0 / g).sqrt();
    for k in 1..=6 {
        let flight = 2.0 * e.powi(k) * v1 / g;
        let (from, to) = (impact, impact + flight);
        let apex = t
            .iter()
            .zip(&h)
            .filter(|(t, _)| **t > from && **t < to)
            .fold(f64::NEG_INFINITY, |m, (_, h)| m.max(*h));
        let exact = e.powi(2 * k) * h0;
        // Sampled every 0.1 ms: the sampled apex is at most g (0.05 ms)^2 / 2 below the true one.
        assert!(
            (apex - exact).abs() <= 1e-6 * exact + 2e-8,
            "apex {k}: {apex} m, expected {exact} m"
        );
        impact = to;
    }
    assert!(o.resets >= 6, "only {} bounces", o.resets);
    // Every sample is there, and each one of the first fall is on its parabola: IDA's steps
    // there are long, and a bounce found at the end of a step must not swallow the samples
    // inside it.
    let step = 1e-4;
    let samples = (t.last().copied().unwrap_or(0.0) / step).round() as usize;
    let sampled = |k: usize| t.iter().any(|x| (x - k as f64 * step).abs() < 1e-9);
    let gaps: Vec<usize> = (0..=samples).filter(|&k| !sampled(k)).collect();
    assert!(gaps.is_empty(), "no samples at steps {gaps:?}");
    let first_impact = (2.0 * h0 / g).sqrt();
    for (t, h) in t.iter().zip(&h).filter(|(t, _)| **t < first_impact) {
        let exact = h0 - g * t * t / 2.0;
        assert!(
            (h - exact).abs() < 1e-6,
            "at {t} s: {h} m, falling freely {exact} m"
        );
    }
    // Between bounces the ball never sinks below the floor by more than one sample's fall.
    let lowest = h.iter().fold(f64::INFINITY, |m, x| m.min(*x));
    assert!(lowest > -1e-9, "the ball went {lowest} m into the floor");
}

#[test]
fn an_if_in_a_user_equation_is_an_event_and_an_elastic_stop_returns_the_energy() {
    // A ball falling on a stiff one-sided spring, `f = if(h < 0, -k*h, 0)`: lossless, it comes
    // back to the height it fell from, bounce after bounce.
    let src = r#"{
      "format": "bondsim/1", "name": "elastic-stop",
      "parameters": { "m": "50 g", "g": "9.81 m/s^2" },
      "definitions": {
        "stop": {
          "ports": { "p": "translational" },
          "parameters": { "k": { "unit": "N/m" }, "h0": { "unit": "m" } },
          "variables": { "h": { "unit": "m", "start": "h0" }, "f": { "unit": "N" } },
          "equations": [ "der(h) = p.v", "f = if(h < 0, -k*h, 0)", "p.f = -f" ]
        }
      },
      "nodes": { "ball": "translational" },
      "components": [
        { "name": "ball", "type": "mass", "ports": { "p": "ball" }, "m": "m" },
        { "name": "gravity", "type": "force_source", "ports": { "p": "ball" }, "F": "-m*g" },
        { "name": "stop", "type": "stop", "ports": { "p": "ball" }, "k": "1e5 N/m", "h0": "0.2 m" }
      ],
      "analyses": [ { "name": "drop", "type": "transient", "stop": "2 s", "step": "0.1 ms",
        "rtol": 1e-10, "atol": 1e-13, "measures": { "apex": { "max": "stop.h", "from": "0.3 s" } } } ]
    }"#;
    let p = compile_text(src);
    let o = run(&p, &["stop.h"]);
    let h = column(&o, "stop.h");
    let apex = h
        .iter()
        .zip(&o.times)
        .filter(|(_, t)| **t > 0.3)
        .fold(f64::NEG_INFINITY, |m, (h, _)| m.max(*h));
    assert!((apex - 0.2).abs() < 1e-6, "apex after bouncing: {apex} m");
    assert!(
        o.mode_switches >= 4,
        "{} switches of the contact",
        o.mode_switches
    );
    // In contact the spring holds it: the deepest point is where m g h0 + m g d = k d^2 / 2.
    let (m, g, k) = (0.05f64, 9.81f64, 1e5f64);
    let d = (m * g + ((m * g).powi(2) + 2.0 * k * m * g * 0.2).sqrt()) / k;
    let lowest = h.iter().fold(f64::INFINITY, |a, x| a.min(*x));
    assert!(
        (lowest + d).abs() < 1e-3 * d,
        "deepest {lowest} m, expected {} m",
        -d
    );
}

#[test]
fn positions_are_the_integrals_of_velocities_and_cost_nothing_unread() {
    // The mass-spring-damper released from x0 = 1 mm: x(t) = e^(-z w t) (x0 cos(wd t) +
    // z w x0 / wd sin(wd t)), read as the mass's position, the spring's deflection and, in a
    // transformer's ratio, as a model variable.
    let base = std::fs::read_to_string("models/msd.json").unwrap();
    let with_positions = base
        .replace(
            r#""outputs": ["body.v", "spring.f"]"#,
            r#""outputs": ["body.v", "body.x", "spring.x", "damper.x"]"#,
        )
        .replace(r#""m": "m" }"#, r#""m": "m", "x0": "x0" }"#);
    assert_ne!(with_positions, base);
    let plain = compile_text(&base);
    let p = compile_text(&with_positions);
    // Three positions read, three unknowns more (each with its derivative), nothing else.
    assert_eq!(
        p.reduced.states().count(),
        plain.reduced.states().count() + 3
    );
    let mut settings = Settings::of(&p.model.analyses[0]);
    settings.rtol = 1e-10;
    settings.atol = 1e-14;
    let outputs: Vec<String> = ["body.x", "spring.x", "damper.x"]
        .map(String::from)
        .to_vec();
    let o = transient::run(&p, &settings, &outputs, &[], &mut |_| {}).unwrap();
    let (m, k, c, x0) = (0.01f64, 1000.0f64, 0.2f64, 1e-3f64);
    let w = (k / m).sqrt();
    let z = c / (2.0 * (k * m).sqrt());
    let wd = w * (1.0 - z * z).sqrt();
    let exact: Vec<f64> = o
        .times
        .iter()
        .map(|t| (-z * w * t).exp() * (x0 * (wd * t).cos() + z * w * x0 / wd * (wd * t).sin()))
        .collect();
    for name in ["body.x", "spring.x"] {
        let e = of_range(&column(&o, name), &exact);
        assert!(e < 1e-7, "{name}: {e:e} of range");
    }
    // A damper's deflection is measured from the start: x - x0.
    let moved: Vec<f64> = exact.iter().map(|x| x - x0).collect();
    assert!(of_range(&column(&o, "damper.x"), &moved) < 1e-7);
    // An angle read inside an equation: a lever whose ratio follows a rotor's angle.
    let src = r#"{ "format": "bondsim/1", "name": "crank-by-angle",
      "nodes": { "rotor": "rotational", "slider": "translational" },
      "components": [
        { "name": "drive", "type": "speed_source", "ports": { "p": "rotor" }, "w": "10 rad/s" },
        { "name": "shaft", "type": "inertia", "ports": { "p": "rotor" }, "J": "1e-4 kg*m^2", "phi0": 0.5 },
        { "name": "crank", "type": "transformer", "ports": { "p1": "rotor", "p2": "slider" }, "n": "-(0.01 m)*sin(shaft.phi)" },
        { "name": "slider_mass", "type": "mass", "ports": { "p": "slider" }, "m": "10 g", "x0": "0.01 m*cos(0.5)" }
      ],
      "analyses": [ { "name": "turn", "type": "transient", "stop": "1 s", "step": "10 ms", "rtol": 1e-9, "atol": 1e-12,
        "outputs": ["slider_mass.x"] } ] }"#;
    let p = compile_text(src);
    let o = run(&p, &["slider_mass.x", "shaft.phi"]);
    for (t, (x, phi)) in o.times.iter().zip(
        column(&o, "slider_mass.x")
            .iter()
            .zip(column(&o, "shaft.phi")),
    ) {
        let angle = 0.5 + 10.0 * t;
        assert!((phi - angle).abs() < 1e-8, "phi {phi} at {t}");
        assert!((x - 0.01 * angle.cos()).abs() < 1e-8, "x {x} at {t}");
    }
}

#[test]
fn modelicas_elastogap_written_with_definitions_matches_an_independent_solution() {
    // Modelica.Mechanics.Translational.Examples.ElastoGap from the library `lib/modelica.json`:
    // mass1 between two spring-dampers (x1'' + 3 x1' + 20 x1 = 0), mass2 between two one-sided
    // gaps (u = s_rel - 1.5 < 0 in contact, f = c u + min(max(d v_rel, c u), -c u)), both from
    // s = 2 m at rest. Reference: RK4 at 10 us (first order across the contact instants: about
    // 1e-5 m). The Modelica Association's Dymola trajectory is compared too where
    // `../shared/msl` holds it, by its rule: 1e-3 of each signal's range.
    let p = compile("models/msl/ElastoGap.json", None, &[]);
    let names = [
        "elastoGap1.v_rel",
        "elastoGap2.s_rel",
        "springDamper1.v_rel",
        "springDamper2.s_rel",
    ];
    let o = run(&p, &names);
    let (c, d) = (10.0f64, 1.5f64);
    let gap = |s_rel: f64, v_rel: f64| {
        let u = s_rel - 1.5;
        if u < 0.0 {
            let fc = c * u;
            fc + (d * v_rel).max(fc).min(-fc)
        } else {
            0.0
        }
    };
    let f = |_t: f64, y: &[f64]| {
        let (x1, v1, x2, v2) = (y[0], y[1], y[2], y[3]);
        // Tension of each element (into it at its p flange): gap 1 has p at mass2 and s_rel =
        // x2 + 2; gap 2 has p at the fixed end and s_rel = 2 - x2, v_rel = -v2.
        let f1 = gap(x2 + 2.0, v2);
        let f2 = gap(2.0 - x2, -v2);
        let sd1 = c * (x1 + 2.0 - 1.0) + d * v1;
        let sd2 = c * (2.0 - x1 - 1.0) - d * v1;
        vec![v1, -sd1 + sd2, v2, -f1 + f2]
    };
    let reference = rk4(f, &[2.0, 0.0, 2.0, 0.0], 1e-5, 500_000, 500);
    let columns: [Vec<f64>; 4] = [
        reference.iter().map(|y| y[3]).collect(),
        reference.iter().map(|y| 2.0 - y[2]).collect(),
        reference.iter().map(|y| y[1]).collect(),
        reference.iter().map(|y| 2.0 - y[0]).collect(),
    ];
    for (name, r) in names.iter().zip(&columns) {
        let e = of_span(&column(&o, name), r);
        assert!(e < 1e-4, "{name}: {e:e} of range");
    }
    against_msl_reference(&o, "Translational.ElastoGap", &names, 0.005);
}

/// Where `../shared/msl` holds the Modelica Association's reference trajectory of `example`,
/// each signal within 1e-3 of its range on the reference's grid (`compare.py`'s rule: rows at
/// repeated instants left out); `step` is the engine's sampling step, on that grid.
fn against_msl_reference(o: &Outcome, example: &str, names: &[&str], step: f64) {
    let path = format!("../shared/msl/{example}.csv");
    let Ok(text) = std::fs::read_to_string(&path) else {
        return;
    };
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(|h| h.trim_matches('"').to_string())
        .collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    let times: Vec<f64> = rows.iter().map(|r| r[0]).collect();
    let once = |t: f64| times.iter().filter(|x| **x == t).count() == 1;
    let kept: Vec<&Vec<f64>> = rows.iter().filter(|r| once(r[0])).collect();
    for name in names {
        let k = header.iter().position(|h| h == name).unwrap();
        let sim = column(o, name);
        let lo = kept.iter().fold(f64::INFINITY, |m, r| m.min(r[k]));
        let hi = kept.iter().fold(f64::NEG_INFINITY, |m, r| m.max(r[k]));
        let mut worst = 0.0f64;
        for r in &kept {
            let i = (r[0] / step).round() as usize;
            worst = worst.max((sim[i] - r[k]).abs());
        }
        assert!(
            worst <= 1e-3 * (hi - lo),
            "{example} {name}: {:e} of range against the reference",
            worst / (hi - lo)
        );
    }
}

#[test]
fn modelicas_backlash_written_with_definitions_matches_an_independent_solution() {
    // Modelica.Mechanics.Rotational.Examples.Backlash: J phi1'' = -(c phi1 + d phi1'), and
    // behind a 45-degree backlash J phi2'' = -tau with the capped, push-only contact torque;
    // both from 90 degrees at rest. Reference: RK4 at 2 us.
    let p = compile("models/msl/Backlash.json", None, &[]);
    let names = [
        "elastoBacklash.phi_rel",
        "elastoBacklash.w_rel",
        "springDamper.phi_rel",
        "springDamper.w_rel",
    ];
    let o = run(&p, &names);
    let (c, d, j, half) = (20e3f64, 50.0f64, 5.0f64, std::f64::consts::PI / 8.0);
    let backlash = |phi: f64, w: f64| {
        if phi > half {
            let tc = c * (phi - half);
            (tc + tc.min(d * w)).max(0.0)
        } else if phi < -half {
            let tc = c * (phi + half);
            (tc + tc.max(d * w)).min(0.0)
        } else {
            0.0
        }
    };
    let f = |_t: f64, y: &[f64]| {
        let (p1, w1, p2, w2) = (y[0], y[1], y[2], y[3]);
        vec![w1, -(c * p1 + d * w1) / j, w2, -backlash(p2, w2) / j]
    };
    let h0 = std::f64::consts::FRAC_PI_2;
    let reference = rk4(f, &[h0, 0.0, h0, 0.0], 2e-6, 500_000, 250);
    let columns: [Vec<f64>; 4] = [
        reference.iter().map(|y| y[2]).collect(),
        reference.iter().map(|y| y[3]).collect(),
        reference.iter().map(|y| y[0]).collect(),
        reference.iter().map(|y| y[1]).collect(),
    ];
    for (name, r) in names.iter().zip(&columns) {
        let e = of_span(&column(&o, name), r);
        assert!(e < 1e-4, "{name}: {e:e} of range");
    }
    against_msl_reference(&o, "Rotational.Backlash", &names, 0.0005);
}

#[test]
fn a_kink_held_at_zero_by_the_other_branch_of_an_if_does_not_stop_the_run() {
    // Modelica's PreLoad example with four elasto-gaps: out of contact a gap's `min(..., -f_c)`
    // had an argument held at exactly zero, and IDA refused to go on after such a root ("root
    // found at and very near"), stopping at t = 25 s. A restart from the same point sets the
    // function aside. (The cap is now evaluated with noEvent, as Modelica does; the restart
    // still guards any other kink held at zero.)
    let p = compile("models/msl/PreLoad.json", None, &[]);
    let o = run(&p, &["innerContactA.s_rel", "innerContactB.s_rel"]);
    assert_eq!(*o.times.last().unwrap(), 100.0);
    against_msl_reference(
        &o,
        "Translational.PreLoad",
        &["innerContactA.s_rel", "innerContactB.s_rel"],
        0.05,
    );
}

#[test]
fn a_subsystem_with_equations_reads_its_parts_and_power_balances() {
    // A subsystem that mixes a part (a resistor) and an equation part reading the part's
    // current: `reading = 2*r.i` is the instance's own variable, `load.reading`.
    let src = r#"{
      "format": "bondsim/1", "name": "mixed",
      "definitions": {
        "sensed_load": {
          "ports": { "a": "electrical" },
          "parameters": { "R": { "unit": "ohm" } },
          "variables": { "reading": { "unit": "A" } },
          "components": [ { "name": "r", "type": "resistor", "ports": { "p": "a" }, "R": "R" } ],
          "equations": [ "reading = 2*r.i" ]
        }
      },
      "components": [
        { "name": "src", "type": "voltage_source", "ports": { "p": "x" }, "V": "2 V" },
        { "name": "load", "type": "sensed_load", "ports": { "a": "x" }, "R": "4 ohm" }
      ],
      "analyses": [ { "name": "dc", "type": "transient", "stop": "1 ms", "step": "0.5 ms" } ]
    }"#;
    let p = compile_text(src);
    let o = run(
        &p,
        &["load.reading", "load.r.i", "src.power", "load.r.power"],
    );
    let last = |n: &str| *column(&o, n).last().unwrap();
    assert!((last("load.r.i") - 0.5).abs() < 1e-12);
    assert!((last("load.reading") - 1.0).abs() < 1e-12);
    assert!((last("src.power") - last("load.r.power")).abs() < 1e-12);
}

#[test]
fn optional_parameters_start_only_when_given_and_bounds_are_checked() {
    let with_start = |extra: &str| {
        format!(
            r#"{{ "format": "bondsim/1", "name": "optional",
          "definitions": {{ "spring_from": {{
            "ports": {{ "p": "translational" }},
            "parameters": {{ "k": {{ "unit": "N/m", "positive": true }}, "x0": {{ "unit": "m", "optional": true }} }},
            "variables": {{ "x": {{ "unit": "m", "start": "x0" }}, "f": {{ "unit": "N" }} }},
            "equations": [ "der(x) = p.v", "f = k*x", "p.f = f" ] }} }},
          "components": [
            {{ "name": "body", "type": "mass", "ports": {{ "p": "a" }}, "m": "1 kg" }},
            {{ "name": "s", "type": "spring_from", "ports": {{ "p": "a" }}, "k": "1 N/m"{extra} }} ],
          "analyses": [ {{ "name": "free", "type": "transient", "stop": "1 s", "step": "0.5 s" }} ] }}"#
        )
    };
    let p = compile_text(&with_start(""));
    assert_eq!(column(&run(&p, &["s.x"]), "s.x")[0], 0.0);
    let p = compile_text(&with_start(r#", "x0": "2 m""#));
    assert_eq!(column(&run(&p, &["s.x"]), "s.x")[0], 2.0);
    let c = bondsim::check_source(&with_start("").replace(r#""k": "1 N/m""#, r#""k": "0 N/m""#));
    assert!(
        c.report.items.iter().any(|d| d.code.id() == "E205"),
        "k = 0 is not above 0"
    );
}

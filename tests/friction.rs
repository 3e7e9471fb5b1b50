//! Stick-slip friction against independent references (scripts/independent/friction.py: scipy,
//! each mode's equations written by hand, mode changes located as events, rtol 1e-12).

mod common;

use bondsim::analysis::transient::{self, Settings};

fn reference() -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string("tests/data/friction_reference.json").unwrap())
        .unwrap()
}

/// Largest difference from the reference over its grid, as a fraction of the signal's range,
/// per signal.
fn worst_against_reference(src: &str, example: &serde_json::Value) -> Vec<(String, f64)> {
    let p = bondsim::compile_source(src, None, &[]).prepared.unwrap();
    let a = p.model.analyses[0].clone();
    let o = transient::run_analysis(&p, &a, &Settings::of(&a), true, &mut |_| {}).unwrap();
    assert!(o.failure.is_none(), "{:?}", o.failure);
    let times: Vec<f64> = example["times"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_f64().unwrap())
        .collect();
    let mut out = Vec::new();
    for (name, values) in example["signals"].as_object().unwrap() {
        let want: Vec<f64> = values
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let c = o.columns.iter().position(|c| c == name).unwrap();
        let lo = want.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = want.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let mut worst: f64 = 0.0;
        for (t, w) in times.iter().zip(&want) {
            // Samples every 1 ms; the reference every 10 ms.
            let k = o.times.iter().position(|s| (s - t).abs() < 1e-9).unwrap();
            worst = worst.max((o.rows[k][c] - w).abs() / (hi - lo));
        }
        out.push((name.clone(), worst));
    }
    out
}

fn smoothed(src: &str) -> String {
    let mut v: serde_json::Value = serde_json::from_str(src).unwrap();
    for c in v["components"].as_array_mut().unwrap() {
        if c["type"].as_str().unwrap().contains("friction") {
            c["law"] = "smooth".into();
        }
    }
    v.to_string()
}

#[test]
fn sticking_examples_match_the_independent_reference_to_1e_3_of_range_at_default_settings() {
    let r = reference();
    for (name, example) in r["examples"].as_object().unwrap() {
        let path = example["model"].as_str().unwrap();
        let src = std::fs::read_to_string(path).unwrap();
        // The examples leave rtol and atol at their defaults.
        assert!(!src.contains("rtol"), "{path}");
        for (signal, worst) in worst_against_reference(&src, example) {
            eprintln!("{name} {signal}: {worst:.1e} of range");
            assert!(worst < 1e-3, "{name} {signal}: {worst:.1e} of its range");
        }
    }
}

/// The smoothed law cannot stick (it creeps): on these examples it is off by more than 1e-3 of
/// a signal's range, and `--verify` says so, naming the signal and the friction.
#[test]
fn the_smoothed_law_is_either_as_good_or_flagged_by_verify() {
    let r = reference();
    for (name, example) in r["examples"].as_object().unwrap() {
        let path = example["model"].as_str().unwrap();
        let src = smoothed(&std::fs::read_to_string(path).unwrap());
        let bad: Vec<String> = worst_against_reference(&src, example)
            .into_iter()
            .filter(|(_, w)| *w >= 1e-3)
            .map(|(s, _)| s)
            .collect();
        let file = common::ScratchFile::new(&format!("smoothed-{name}"), &format!("{name}.json"));
        std::fs::write(&file, &src).unwrap();
        let (code, out, err) = common::bondsim(&["run", file.to_str().unwrap(), "--verify"]);
        assert_eq!(code, 0, "{err}");
        assert!(out.contains("verify (friction law)"), "{out}");
        for s in &bad {
            assert!(
                err.contains(&format!("warning: `{s}` changes by"))
                    && err.contains("on law \"hybrid\""),
                "{name}: {s} is off but not flagged:\n{err}"
            );
        }
    }
}

/// The stuck phases are exact: a stuck brake holds the wheel at rest (not creeping) while the
/// load is within the static limit, and the friction torque equals the load there.
#[test]
fn a_stuck_brake_holds_exactly_and_its_torque_is_the_load() {
    let src = std::fs::read_to_string("models/friction/brake.json").unwrap();
    let p = bondsim::compile_source(&src, None, &[]).prepared.unwrap();
    let a = p.model.analyses[0].clone();
    let o = transient::run_analysis(&p, &a, &Settings::of(&a), true, &mut |_| {}).unwrap();
    let (w, tau) = (0, 1);
    let mut stuck = 0;
    for (t, row) in o.times.iter().zip(&o.rows) {
        let load = 0.8 * (2.0 * std::f64::consts::PI * t).sin();
        if row[w].abs() < 1e-9 {
            stuck += 1;
            assert!(
                (row[tau] - load).abs() < 1e-9,
                "t = {t}: {} against {load}",
                row[tau]
            );
            assert!(
                row[tau].abs() <= 0.6 + 1e-9,
                "t = {t}: holds {} > 0.6 N*m",
                row[tau]
            );
        }
    }
    assert!(stuck > 500, "{stuck} stuck samples");
    // It sticks and slips at every half period: events, not a creep.
    assert!(o.mode_switches >= 10, "{}", o.mode_switches);
}

#[test]
fn a_setting_word_that_is_not_allowed_and_a_smoothing_velocity_without_the_smoothed_law_are_errors()
{
    let src = std::fs::read_to_string("models/friction/brake.json").unwrap();
    let bad = src.replace("\"Tc\": \"Tc\",", "\"Tc\": \"Tc\", \"law\": \"tanh\", ");
    let file = common::ScratchFile::new("bad-law", "bad-law.json");
    std::fs::write(&file, &bad).unwrap();
    let (code, _, err) = common::bondsim(&["check", file.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(
        err.contains("error[E210]") && err.contains("\"hybrid\", \"smooth\""),
        "{err}"
    );
    let bad = src.replace(
        "\"Tc\": \"Tc\",",
        "\"Tc\": \"Tc\", \"w_th\": \"1e-4 rad/s\",",
    );
    std::fs::write(&file, &bad).unwrap();
    let (code, _, err) = common::bondsim(&["check", file.to_str().unwrap()]);
    assert_eq!(code, 1);
    assert!(
        err.contains("error[E211]") && err.contains("add \"law\": \"smooth\""),
        "{err}"
    );
}

/// The motor's rotor friction sticks too: below its breakaway (stall torque K*V/R under Tc)
/// the rotor stays at rest, held by tau_f = K*i; above it the rotor runs up to the speed where
/// K*i = Tc + (B + b)*w, i = (V - K*w)/R.
#[test]
fn a_motor_below_its_breakaway_torque_stays_at_rest_and_above_it_runs_to_its_closed_form() {
    let src = std::fs::read_to_string("models/dc-motor.json")
        .unwrap()
        .replace(
            "\"B\": \"1e-7 N*m*s/rad\" }",
            "\"B\": \"1e-7 N*m*s/rad\", \"Tc\": \"1 mN*m\" }",
        );
    let src = src
        .replace("\"stop\": \"0.2 s\"", "\"stop\": \"1 s\"")
        .replace(
            "[\"motor.w\", \"motor.i\", \"supply.power\"]",
            "[\"motor.w\", \"motor.i\", \"motor.tau_f\"]",
        );
    let (k, r, tc, b) = (0.0072, 1.94, 1e-3, 1e-7 + 2e-7);
    for (volts, runs) in [(0.2, false), (0.5, true)] {
        let sets = [("V".to_string(), format!("{volts} V"))];
        let p = bondsim::compile_source(&src, None, &sets).prepared.unwrap();
        let a = p.model.analyses[0].clone();
        let o = transient::run_analysis(&p, &a, &Settings::of(&a), true, &mut |_| {}).unwrap();
        assert!(o.failure.is_none(), "{:?}", o.failure);
        let last = o.rows.last().unwrap();
        if runs {
            let w = (k * volts / r - tc) / (k * k / r + b);
            assert!((last[0] / w - 1.0).abs() < 1e-5, "{} against {w}", last[0]);
        } else {
            for row in &o.rows {
                assert!(row[0].abs() < 1e-9, "the rotor moved: w = {}", row[0]);
                assert!(
                    (row[2] - k * row[1]).abs() < 1e-12,
                    "tau_f {} against K*i {}",
                    row[2],
                    k * row[1]
                );
            }
        }
    }
}

/// The first analysis of a model text with its outputs in the file's order; errors and
/// failures fail the test.
fn run(src: &str) -> transient::Outcome {
    let c = bondsim::compile_source(src, None, &[]);
    assert!(!c.report.has_errors(), "{}", c.report.render("m", src));
    let p = c.prepared.unwrap();
    let a = p.model.analyses[0].clone();
    let o = transient::run_analysis(&p, &a, &Settings::of(&a), true, &mut |_| {}).unwrap();
    assert!(o.failure.is_none(), "{:?}", o.failure);
    o
}

/// A freewheel (a one-way clutch left disengaged) transmits only pushing torque: driven
/// forward, the input carries the output with it (both accelerate as one body); when the
/// torque turns, the input slows and the output coasts on at the speed it had. Engaged, the
/// clutch drags the coasting output with its sliding torque until the two turn together.
#[test]
fn a_one_way_clutch_pushes_forward_freewheels_backward_and_drags_when_engaged() {
    let model = |engaged: f64| {
        format!(
            r#"{{ "format": "bondsim/1", "name": "freewheel",
          "nodes": {{ "in": "rotational", "out": "rotational" }},
          "components": [
            {{ "name": "drive", "type": "torque_source", "ports": {{ "p": "in" }}, "T": "2 N*m*(1 - 2*step(t - 1 s))" }},
            {{ "name": "input", "type": "inertia", "ports": {{ "p": "in" }}, "J": "1 kg*m^2" }},
            {{ "name": "clutch", "type": "one_way_clutch", "ports": {{ "p": "out", "n": "in" }}, "fn_max": "1 N", "f_normalized": {engaged}, "peak": 2 }},
            {{ "name": "output", "type": "inertia", "ports": {{ "p": "out" }}, "J": "3 kg*m^2" }}
          ],
          "analyses": [ {{ "name": "run", "type": "transient", "stop": "2 s", "step": "10 ms",
            "outputs": ["input.w", "output.w", "clutch.w_rel", "clutch.tau"] }} ] }}"#
        )
    };
    // Disengaged: 2 N*m on 4 kg*m^2 up to 1 s (w = t/2 for both), then -2 N*m on the input
    // alone (w_in = 0.5 - 2*(t - 1)) while the output keeps 0.5 rad/s.
    let o = run(&model(0.0));
    for (t, row) in o.times.iter().zip(&o.rows) {
        let (w_in, w_out, w_rel) = (row[0], row[1], row[2]);
        let (exact_in, exact_out) = if *t <= 1.0 {
            (t / 2.0, t / 2.0)
        } else {
            (0.5 - 2.0 * (t - 1.0), 0.5)
        };
        assert!(
            (w_in - exact_in).abs() < 1e-5,
            "t = {t}: input {w_in} against {exact_in}"
        );
        assert!(
            (w_out - exact_out).abs() < 1e-5,
            "t = {t}: output {w_out} against {exact_out}"
        );
        assert!(
            w_rel >= -1e-9,
            "t = {t}: the output fell behind the input ({w_rel})"
        );
    }
    // Engaged (sliding torque 0.5 N*m, static 1 N*m): the braked input drags the output at
    // 0.5 N*m while they slip, w_out = 0.5 - 0.5*(t - 1)/3.
    let o = run(&model(1.0));
    for (t, row) in o.times.iter().zip(&o.rows) {
        if *t > 1.01 && *t < 1.4 {
            let exact_out = 0.5 - 0.5 * (t - 1.0) / 3.0;
            assert!(
                (row[1] - exact_out).abs() < 1e-5,
                "t = {t}: {} against {exact_out}",
                row[1]
            );
            assert!(
                (row[3] - 0.5).abs() < 1e-6,
                "t = {t}: slipping torque {}",
                row[3]
            );
        }
    }
}

/// A brake (a clutch with its input at the housing) engaged at 0.5 s: a constant sliding torque
/// cgeo*mu*fn_max = 5 N*m stops a 2 kg*m^2 wheel spinning at 10 rad/s by 4.5 s, and it stays
/// stopped (stuck, holding nothing); disengaged, the wheel spins on.
#[test]
fn a_brake_engaged_by_a_signal_stops_a_wheel_at_the_closed_form_time_and_holds_it() {
    let src = r#"{ "format": "bondsim/1", "name": "brake",
      "nodes": { "hub": "rotational" },
      "components": [
        { "name": "wheel", "type": "inertia", "ports": { "p": "hub" }, "J": "2 kg*m^2", "w0": "10 rad/s" },
        { "name": "brake", "type": "clutch", "ports": { "p": "hub" }, "fn_max": "10 N", "mu": 0.5, "cgeo": "1 m", "peak": 1.2,
          "f_normalized": "step(t - 0.5 s)" }
      ],
      "analyses": [ { "name": "run", "type": "transient", "stop": "6 s", "step": "10 ms", "outputs": ["wheel.w", "brake.tau"] } ] }"#;
    let o = run(src);
    for (t, row) in o.times.iter().zip(&o.rows) {
        let exact = if *t <= 0.5 {
            10.0
        } else {
            (10.0 - 2.5 * (t - 0.5)).max(0.0)
        };
        assert!(
            (row[0] - exact).abs() < 1e-6,
            "t = {t}: {} against {exact}",
            row[0]
        );
        if *t > 0.51 && *t < 4.49 {
            assert!(
                (row[1] - 5.0).abs() < 1e-9,
                "t = {t}: sliding torque {}",
                row[1]
            );
        }
        if *t > 4.51 {
            assert!(
                row[1].abs() < 1e-9,
                "t = {t}: a stopped wheel needs no torque"
            );
        }
    }
}

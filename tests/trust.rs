//! Numbers you can trust: a study's every point equals the single run with the same parameters,
//! a measure that is not a number says so, and JSON tells "not a number" from "no value".

mod common;
use common::bondsim;

use bondsim::analysis::study;

/// The mass-spring-damper released from a deflection, its peak speeds as measures, and a sweep
/// over the damper that repeats a value (a warm start would make the repeats differ).
const MSD_SWEEP: &str = r#"{
  "format": "bondsim/1",
  "name": "msd-sweep",
  "parameters": { "m": "10 g", "k": "1000 N/m", "c": "0.2 N*s/m", "x0": "1 mm" },
  "nodes": { "body": "translational" },
  "components": [
    { "name": "body",   "type": "mass",   "ports": { "p": "body" }, "m": "m" },
    { "name": "spring", "type": "spring", "ports": { "p": "body", "n": "ground" }, "k": "k", "x0": "x0" },
    { "name": "damper", "type": "damper", "ports": { "p": "body", "n": "ground" }, "c": "c" }
  ],
  "analyses": [
    { "name": "free", "type": "transient", "stop": "0.2 s", "step": "0.1 ms", "outputs": ["body.v"],
      "measures": { "vmax": { "max": "body.v" }, "vmin": { "min": "body.v" }, "p": { "mean": "damper.power" } } },
    { "name": "sw", "type": "sweep", "analysis": "free", "parameters": { "c": [0.1, 0.3, 0.3, 0.3, 0.5] } },
    { "name": "sw_continued", "type": "sweep", "analysis": "free", "continuation": true,
      "parameters": { "c": [0.1, 0.3, 0.3] } },
    { "name": "peak", "type": "target", "analysis": "free", "parameter": "c", "measure": "vmax",
      "value": "0.25 m/s", "bracket": ["0.05 N*s/m", "0.6 N*s/m"], "tol": 1e-6 }
  ]
}"#;

fn single_run(src: &str, c: f64) -> Vec<f64> {
    let o = study::evaluate(src, None, &[("c".into(), format!("{c} N*s/m"))], "free").unwrap();
    o.measures.iter().map(|m| m.value).collect()
}

fn sweep_rows(src: &str, name: &str) -> Vec<study::SweepRow> {
    let p = bondsim::compile_source(src, None, &[]).prepared.unwrap();
    let a = p.model.analyses.iter().find(|a| a.name == name).unwrap();
    let spec = a.sweep.clone().unwrap();
    let inner = p
        .model
        .analyses
        .iter()
        .find(|x| x.name == spec.analysis)
        .unwrap();
    study::run_sweep(src, &[], &spec, inner, &|| {})
}

#[test]
fn every_point_of_a_transient_sweep_equals_the_single_run() {
    let rows = sweep_rows(MSD_SWEEP, "sw");
    assert_eq!(rows.len(), 5);
    for r in &rows {
        let c = r.parameters[0].1;
        let got: Vec<f64> = r.measures.iter().map(|m| m.value).collect();
        // Same compile, same start, same solver: the same numbers to the last digit.
        assert_eq!(got, single_run(MSD_SWEEP, c), "c = {c}");
    }
    // The free decay's first peak speed: a more damped body is slower (and the repeated value
    // repeats the answer, which a warm start from the previous point's rest would not).
    let vmax: Vec<f64> = rows.iter().map(|r| r.measures[0].value).collect();
    assert_eq!(vmax[1], vmax[2]);
    assert_eq!(vmax[2], vmax[3]);
    assert!(vmax[0] > vmax[1] && vmax[3] > vmax[4], "{vmax:?}");
    // Underdamped release from x0: the first peak speed is x0*wn*exp(-zeta*phi/sqrt(1-zeta^2))
    // at wn*t = atan(sqrt(1-zeta^2)/zeta)/sqrt(1-zeta^2): within the 0.1 ms sampling.
    let (m, k, x0) = (0.01f64, 1000.0f64, 1e-3f64);
    let wn = (k / m).sqrt();
    for r in &rows {
        let c = r.parameters[0].1;
        let zeta = c / (2.0 * (k * m).sqrt());
        let s = (1.0 - zeta * zeta).sqrt();
        let peak = x0 * wn * (-zeta * (s / zeta).atan() / s).exp();
        let got = -r.measures[1].value; // the body moves toward the spring first
        assert!(
            (got - peak).abs() < 2e-3 * peak,
            "c = {c}: {got} against {peak}"
        );
    }
}

#[test]
fn continuation_is_asked_for_and_then_starts_from_the_previous_point() {
    let rows = sweep_rows(MSD_SWEEP, "sw_continued");
    let vmax: Vec<f64> = rows.iter().map(|r| r.measures[0].value).collect();
    // The first point starts from the model's x0; the next ones where the previous stopped:
    // after 0.2 s at c = 0.3 (zeta*wn*t = 3) little motion is left.
    assert_eq!(vmax[0], single_run(MSD_SWEEP, 0.1)[0]);
    assert_ne!(vmax[1], single_run(MSD_SWEEP, 0.3)[0]);
    assert!(vmax[2] < 0.2 * vmax[1], "{vmax:?}");
}

#[test]
fn a_target_over_a_plain_transient_runs_every_iteration_from_the_initial_values() {
    let p = bondsim::compile_source(MSD_SWEEP, None, &[])
        .prepared
        .unwrap();
    let a = p.model.analyses.iter().find(|a| a.name == "peak").unwrap();
    let t = study::run_target(MSD_SWEEP, &[], a.target.as_ref().unwrap(), None);
    assert!(t.converged, "{:?}", t.problem);
    // Each iteration's measure is what a single run at that c gives.
    for it in &t.iterations {
        assert_eq!(it.measure, single_run(MSD_SWEEP, it.parameter)[0]);
    }
}

#[test]
fn a_nan_sample_makes_min_max_and_peak_to_peak_nan_with_a_warning() {
    // sqrt of a quantity that goes negative: NaN for part of the run.
    let src = r#"{
      "format": "bondsim/1", "name": "nan-measure",
      "parameters": {},
      "nodes": { "a": "electrical" },
      "components": [
        { "name": "src", "type": "voltage_source", "ports": { "p": "a" },
          "V": { "waveform": "sine", "amplitude": "1 V", "frequency": "1 Hz" } },
        { "name": "load", "type": "resistor", "ports": { "p": "a" }, "R": "1 ohm" }
      ],
      "analyses": [ { "name": "run", "type": "transient", "stop": "1 s", "step": "10 ms",
        "measures": {
          "hi": { "max": "sqrt(load.v/(1 V))" }, "lo": { "min": "sqrt(load.v/(1 V))" },
          "pp": { "peak_to_peak": "sqrt(load.v/(1 V))" }, "ok": { "max": "load.v" } } } ]
    }"#;
    let dir = std::env::temp_dir().join(format!("bondsim-nan-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("nan.json");
    std::fs::write(&file, src).unwrap();
    let (code, out, err) = bondsim(&["run", file.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    for m in ["hi", "lo", "pp"] {
        assert_eq!(v["measures"][m], "NaN", "{m}: {out}");
        assert!(err.contains(&format!("measure `{m}` is NaN")), "{m}: {err}");
    }
    assert!((v["measures"]["ok"].as_f64().unwrap() - 1.0).abs() < 1e-3);
    assert!(!err.contains("measure `ok`"), "{err}");
}

#[test]
fn json_keeps_null_for_a_window_that_never_completed() {
    // A window starting after the stop time never completes: null, not "NaN".
    let src = MSD_SWEEP.replace(
        r#""p": { "mean": "damper.power" }"#,
        r#""p": { "mean": "damper.power", "from": "0.15 s", "to": "0.3 s" }"#,
    );
    let dir = std::env::temp_dir().join(format!("bondsim-null-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("null.json");
    std::fs::write(&file, &src).unwrap();
    let (code, out, err) = bondsim(&[
        "run",
        file.to_str().unwrap(),
        "--analysis",
        "free",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!(v["measures"]["p"].is_null(), "{out}");
    assert!(v["measures"]["vmax"].is_f64());
    assert!(
        err.contains(
            "measure `p` has no value: its window t = 0.15 .. 0.3 s is not inside the run"
        ),
        "{err}"
    );
}

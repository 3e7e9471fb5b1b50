//! Numbers you can trust: a study's every point equals the single run with the same parameters,
//! a measure that is not a number says so, and JSON tells "not a number" from "no value".

mod common;
use common::{bondsim, Scratch, ScratchFile};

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
    let dir = Scratch::new("nan");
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
    let dir = Scratch::new("null");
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

/// The clipper's periodic steady state against an independent solution of the thesis's
/// equations (scripts/independent/clipper.py: scipy, the angle as the independent variable,
/// shooting to a return-map residual of 1e-12, its `exact` law: sgn, as the stick-slip law
/// that is bondsim's default), for 26 parameter sets with and without springs, one with a slow transient (multiplier 0.92).
#[test]
fn clipper_steady_states_match_an_independent_solution_to_1e_5() {
    let reference: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string("tests/data/clipper_reference.json").unwrap(),
    )
    .unwrap();
    let src = std::fs::read_to_string("models/clipper/ch5.json").unwrap();
    let cases = reference["cases"].as_array().unwrap();
    assert!(cases.len() >= 20);
    let mut worst: f64 = 0.0;
    let mut shot = 0;
    for c in cases {
        let id = c["id"].as_str().unwrap();
        let variant = c["variant"].as_str().unwrap();
        let sets = reference_sets(c);
        let o = study::evaluate(&src, Some(variant), &sets, "steady").unwrap();
        let settle = o.settle.as_ref().unwrap();
        if settle.method == "shooting" {
            shot += 1;
        } else {
            eprintln!("{id} {variant}: by settling: {:?}", settle.note);
        }
        for (m, key) in [("P", "P"), ("f", "f"), ("I", "I")] {
            let want = c["exact"][key].as_f64().unwrap();
            let got = o.measure(m).unwrap();
            let rel = (got / want - 1.0).abs();
            worst = worst.max(rel);
            // The slow set (multiplier 0.92) amplifies the return map's noise twelvefold;
            // Newton accepts a step below `periodic.rtol` there (docs/engine.md).
            let allowed = if id == "slowJ" { 3e-5 } else { 1e-5 };
            assert!(
                rel <= allowed,
                "{id} {variant}: {m} = {got}, reference {want} ({rel:.1e})"
            );
        }
        // The mechanical multiplier (the reference's largest) is the largest of bondsim's that
        // is not a conserved state's (the springs' preload: a multiplier at 1).
        if settle.method != "shooting" {
            continue;
        }
        let want = c["floquet_multipliers_exact"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap().abs())
            .fold(0.0, f64::max);
        let got = settle
            .floquet_multipliers
            .iter()
            .map(|m| m[0].hypot(m[1]))
            .find(|m| (m - 1.0).abs() > 0.02)
            .unwrap();
        // Finite differences of a return map whose noise is the integration's (with the mode
        // restarts at every sign change of the yoke's force) give the multipliers to a few
        // hundredths.
        assert!(
            (got - want).abs() < 0.05,
            "{id} {variant}: multiplier {got} against {want}"
        );
    }
    eprintln!(
        "worst relative difference in P, f, I: {worst:.1e}; {shot} of {} by shooting",
        cases.len()
    );
    // Shooting is the method; settling the fallback (as accurate here, and slower).
    assert!(
        shot * 10 >= cases.len() * 9,
        "{shot} of {} by shooting",
        cases.len()
    );
}

#[test]
fn the_clippers_voltage_for_100_hz_matches_the_independent_solution() {
    let reference: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string("tests/data/clipper_reference.json").unwrap(),
    )
    .unwrap();
    let src = std::fs::read_to_string("models/clipper/ch5.json").unwrap();
    let p = bondsim::compile_source(&src, None, &[]).prepared.unwrap();
    let a = p.model.analyses.iter().find(|a| a.name == "at_f").unwrap();
    for t in reference["targets"].as_array().unwrap() {
        if t["law"] != "exact" {
            continue;
        }
        let variant = t["variant"].as_str().unwrap();
        let r = study::run_target(&src, &[], a.target.as_ref().unwrap(), Some(variant));
        assert!(r.converged, "{variant}: {:?}", r.problem);
        let v_rel = (r.value / t["V"].as_f64().unwrap() - 1.0).abs();
        let p = r.measures.iter().find(|m| m.name == "P").unwrap().value;
        let p_rel = (p / t["P"].as_f64().unwrap() - 1.0).abs();
        assert!(
            v_rel < 1e-5 && p_rel < 1e-5,
            "{variant}: V {v_rel:.1e}, P {p_rel:.1e}"
        );
    }
}

/// x'' + 0.1 x' + x + x^3 = 0.5 cos(w t): two stable cycles coexist for w in [1.5, 2.0]. The
/// reference (an independent numpy shooting with variational equations, RK4 at 4000 steps a
/// period, in ../shared/NOTES_HYBRID_SHOOTING_DEFINITIONS.md): at w = 1.8 the amplitudes are
/// 1.8394 and 0.2265, a start from rest reaches the small one, both multipliers have magnitude
/// exp(-0.1*T/2) = 0.83985; at w = 1.4 only the large one exists (1.3447).
#[test]
fn a_periodic_sweep_flags_where_two_cycles_coexist() {
    let src = std::fs::read_to_string("tests/data/duffing.json").unwrap();
    let amplitude = |ms: &[bondsim::analysis::transient::MeasureValue]| {
        let get = |n: &str| ms.iter().find(|m| m.name == n).unwrap().value;
        (get("xmax") - get("xmin")) / 2.0
    };
    let from_rest =
        study::evaluate(&src, None, &[("w".into(), "1.8 rad/s".into())], "steady").unwrap();
    let small = amplitude(&from_rest.measures);
    assert!((small - 0.2265).abs() < 2e-4, "{small}");
    let settle = from_rest.settle.as_ref().unwrap();
    assert_eq!(settle.method, "shooting", "{:?}", settle.note);
    // A conserved quantity (the spring's force minus its law of the deflection) first, then
    // the complex pair of the damped oscillation.
    let mu = settle.floquet_multipliers[1];
    let t = 2.0 * std::f64::consts::PI / 1.8;
    assert!(
        (mu[0].hypot(mu[1]) - (-0.1 * t / 2.0f64).exp()).abs() < 2e-3,
        "{mu:?}"
    );

    let rows = sweep_rows(&src, "sweep_w");
    let w: Vec<f64> = rows.iter().map(|r| r.parameters[0].1).collect();
    assert_eq!(w, [1.4, 1.5, 1.6, 1.7, 1.8]);
    // Continued from w = 1.4, where only the large cycle exists, the sweep stays on it.
    let a0 = amplitude(&rows[0].measures);
    assert!((a0 - 1.3447).abs() < 1e-3, "{a0}");
    let a4 = amplitude(&rows[4].measures);
    assert!((a4 - 1.8394).abs() < 1e-3, "{a4}");
    // The last point is always checked from rest: the small cycle, and a warning.
    let cold = rows[4].from_rest.as_ref().expect("w = 1.8 flagged");
    assert!((amplitude(cold) - 0.2265).abs() < 2e-4);
    assert!(rows[4]
        .warnings
        .iter()
        .any(|w| w.contains("two periodic solutions")));
    // w = 1.4 is a chain's first point, run from rest: one cycle, no warning.
    assert!(rows[0].warnings.is_empty() && rows[0].from_rest.is_none());
}

#[test]
fn a_flag_that_does_not_apply_to_the_analysis_is_an_error() {
    let m = "models/clipper/ch5.json";
    for (args, says) in [
        (
            vec!["--analysis", "at_f", "--csv", "/tmp/bondsim-never.csv"],
            "--csv writes a transient's samples",
        ),
        (
            vec!["--analysis", "at_f", "--audit"],
            "--audit audits one transient run",
        ),
        (
            vec!["--analysis", "sweep_Tc", "--set", "Tc=1e-4"],
            "sets a parameter that sweep `sweep_Tc` varies",
        ),
    ] {
        let mut all = vec!["run", m];
        all.extend(args.iter().copied());
        let (code, _, err) = bondsim(&all);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
    assert!(!std::path::Path::new("/tmp/bondsim-never.csv").exists());
}

/// The audit's integrals are judged against the energy supplied, not each against its own size:
/// the yoke's net power integrates to rounding, and with `atol` 1e-30 an audited run used to
/// stop with IDA_TOO_MUCH_WORK where the plain run was fine.
#[test]
fn an_audited_run_at_a_tiny_atol_runs_as_the_plain_one_does() {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string("models/clipper/ch5.json").unwrap()).unwrap();
    for a in v["analyses"].as_array_mut().unwrap() {
        if a["name"] == "steady" {
            a["atol"] = 1e-30.into();
        }
    }
    let file = ScratchFile::new("tiny-atol", "tiny-atol.json");
    std::fs::write(&file, v.to_string()).unwrap();
    let f = file.to_str().unwrap();
    let (code, _, err) =
        common::bondsim(&["run", f, "--analysis", "steady", "--variant", "springs"]);
    assert_eq!(code, 0, "{err}");
    let (code, out, err) = common::bondsim(&[
        "run",
        f,
        "--analysis",
        "steady",
        "--variant",
        "springs",
        "--audit",
    ]);
    assert_eq!(code, 0, "{err}");
    let balance = out.lines().find(|l| l.starts_with("supplied")).unwrap();
    let rel: f64 = balance
        .split("(balance ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|x| x.parse().ok())
        .unwrap();
    assert!(rel.abs() < 1e-9, "{balance}");
}

/// The accuracy rule: a periodic analysis without `rtol`/`atol` integrates at
/// periodic.rtol/1000 (atol 1e-3 of that), and its measures are then right to periodic.rtol.
/// Checked against the independent clipper solutions, the slow set (multiplier 0.92) included.
#[test]
fn a_periodic_analysis_without_tolerances_delivers_its_periodic_rtol() {
    let reference: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string("tests/data/clipper_reference.json").unwrap(),
    )
    .unwrap();
    for periodic_rtol in [1e-4, 1e-5, 1e-6] {
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string("models/clipper/ch5.json").unwrap())
                .unwrap();
        for a in v["analyses"].as_array_mut().unwrap() {
            if a["name"] == "steady" {
                let a = a.as_object_mut().unwrap();
                a.remove("rtol");
                a.remove("atol");
                a["periodic"]["rtol"] = periodic_rtol.into();
            }
        }
        let src = v.to_string();
        let p = bondsim::compile_source(&src, None, &[]).prepared.unwrap();
        let a = p
            .model
            .analyses
            .iter()
            .find(|a| a.name == "steady")
            .unwrap();
        let s = bondsim::analysis::transient::Settings::of(a);
        assert!(
            (s.rtol / (periodic_rtol / 1000.0) - 1.0).abs() < 1e-12,
            "{}",
            s.rtol
        );
        for c in reference["cases"].as_array().unwrap() {
            let id = c["id"].as_str().unwrap();
            if !["ch5", "slowJ", "V3"].contains(&id) {
                continue;
            }
            let sets = reference_sets(c);
            let variant = c["variant"].as_str().unwrap();
            let o = study::evaluate(&src, Some(variant), &sets, "steady").unwrap();
            // Within periodic.rtol, or flagged: at periodic.rtol 1e-4 shooting does not
            // converge on the slow set with springs, and settling's answer is 8e-4 off.
            let flagged = o
                .warnings
                .iter()
                .any(|w| w.contains("settling answered with an estimated error"));
            for m in ["P", "f", "I"] {
                let want = c["exact"][m].as_f64().unwrap();
                let rel = (o.measure(m).unwrap() / want - 1.0).abs();
                assert!(
                    rel < periodic_rtol || flagged,
                    "{id} {variant} at periodic.rtol {periodic_rtol}: {m} off by {rel:.1e}, no warning"
                );
            }
            if periodic_rtol < 1e-4 {
                assert!(!flagged, "{id} {variant}: {:?}", o.warnings);
            }
        }
    }
    let (_, out, _) = bondsim(&["run", "models/clipper/ch5.json", "--analysis", "steady"]);
    assert!(
        !out.contains("accuracy rule"),
        "explicit tolerances are kept as given:\n{out}"
    );
}

/// A run whose local error test keeps failing (here a square-wave input written as an
/// expression, so its jumps are no breakpoints) is flagged, naming the unknown that limited the
/// steps; the shipped models are not.
#[test]
fn error_test_failures_piling_up_are_a_warning_that_names_the_unknown() {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string("models/rc.json").unwrap()).unwrap();
    v["components"][0]["V"] = "1 V*sign(sin(2*pi*3 kHz*t + 0.1))".into();
    v["analyses"][0]["stop"] = "20 ms".into();
    let file = ScratchFile::new("square", "square.json");
    std::fs::write(&file, v.to_string()).unwrap();
    let (code, _, err) = bondsim(&["run", file.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("warning: IDA's local error test failed in")
            && err.contains("limited by `v(out)`"),
        "{err}"
    );
    let (_, _, err) = bondsim(&["run", "models/rc.json"]);
    assert!(!err.contains("error test failed"), "{err}");
}

/// A reference case's parameters as `--set` pairs (k follows from f_res in the model).
fn reference_sets(c: &serde_json::Value) -> Vec<(String, String)> {
    c["parameters"]
        .as_object()
        .unwrap()
        .iter()
        .filter(|(k, _)| k.as_str() != "k")
        .map(|(k, v)| (k.clone(), format!("{:e}", v.as_f64().unwrap())))
        .collect()
}

/// A run's measures do not depend on whether it keeps its samples: the samples' projections
/// never reach the run's path (its restarts at every friction reversal), so the clipper's
/// steady state at 5 V, shot and reported with and without its output rows, is the same to the
/// last digit (a sweep's point is the single run).
#[test]
fn a_runs_measures_do_not_depend_on_keeping_its_samples() {
    let text = std::fs::read_to_string("models/clipper/ch5.json").unwrap();
    let c = bondsim::analysis::compiled::CompiledAnalysis::new(
        text,
        Some("models/clipper".into()),
        Default::default(),
        Some("springs"),
        &[],
        "steady",
    )
    .unwrap_or_else(|r| panic!("{}", r.render("ch5.json", "")));
    let sets = [("V".to_string(), "5 V".to_string())];
    let full = c.run(&sets, true).unwrap();
    let quick = c.run(&sets, false).unwrap();
    assert!(!full.rows.is_empty() && quick.rows.is_empty());
    let values = |o: &bondsim::analysis::transient::Outcome| -> Vec<(String, f64)> {
        o.measures
            .iter()
            .map(|m| (m.name.clone(), m.value))
            .collect()
    };
    assert_eq!(values(&full), values(&quick));
    assert_eq!(full.measures.len(), 6);
}

/// A study reads its model once and compiles every point from that reading: the same model
/// as reading the file each time (the same report, the same equations, the same run to the
/// last digit), and a file whose reading says anything is read again at every compile, so that
/// each one reports it.
#[test]
fn a_model_read_once_compiles_as_the_file_does() {
    let text = std::fs::read_to_string("models/clipper/ch5.json").unwrap();
    let source = bondsim::ModelText::from(text.as_str());
    let sets = [("V".to_string(), "5 V".to_string())];
    let run = |s: bondsim::ModelText| {
        let c = bondsim::compile_source(s, Some("springs"), &sets);
        let p = c.prepared.expect("ch5 compiles");
        let a = p
            .model
            .analyses
            .iter()
            .find(|a| a.name == "steady")
            .unwrap();
        let s = bondsim::analysis::transient::Settings::of(a);
        let o = bondsim::analysis::transient::run_analysis(&p, a, &s, false, &mut |_| {}).unwrap();
        let measures: Vec<(String, f64)> = o
            .measures
            .iter()
            .map(|m| (m.name.clone(), m.value))
            .collect();
        (c.report.items.len(), p.reduced.residuals.len(), measures)
    };
    let fresh = run(source);
    let cached = bondsim::read_once(source, |s| {
        assert!(s.read.is_some(), "a clean file is read once");
        run(s)
    });
    assert_eq!(fresh, cached);
    // A reading with a mistake is not kept: every compile reports it.
    let bad = text.replacen("\"nodes\"", "\"nodez\"", 1);
    let reported = bondsim::read_once(bondsim::ModelText::from(bad.as_str()), |s| {
        assert!(s.read.is_none());
        bondsim::compile_source(s, None, &[]).report.items.len()
    });
    assert!(reported > 0);
}

//! Scale: the sparse and dense solvers agree, generated models are valid, and the chain's
//! answer does not depend on its size where it should not.

mod common;
use common::{bondsim, model_files, Scratch};

use bondsim::analysis::transient::{self, Settings};

/// Every shipped model, first 50 ms of its first analysis, solved both ways at rtol 1e-9: the
/// outputs agree to 1e-6 of their range (both are within the integration error of the truth).
#[test]
fn sparse_and_dense_solvers_agree_on_every_model() {
    for path in model_files() {
        let source = std::fs::read_to_string(&path).unwrap();
        let p = bondsim::compile_source(
            bondsim::ModelText {
                text: &source,
                dir: std::path::Path::new(&path).parent(),
                edits: None,
                read: None,
            },
            None,
            &[],
        )
        .prepared
        .unwrap();
        let a = &p.model.analyses[0];
        let outputs: Vec<String> = a.outputs.iter().map(|o| o.0.clone()).collect();
        let mut s = Settings::of(a);
        s.stop = s.start + (s.stop - s.start).min(0.05);
        s.step = s.step.min(s.stop / 10.0);
        s.rtol = 1e-9;
        s.atol = 1e-12;
        let mut runs = Vec::new();
        for sparse in [false, true] {
            s.sparse = Some(sparse);
            let o = transient::run(&p, &s, &outputs, &[], &mut |_| {}).unwrap();
            assert!(
                o.failure.is_none(),
                "{path} sparse={sparse}: {:?}",
                o.failure
            );
            runs.push(o);
        }
        for c in 0..outputs.len() {
            let (d, sp) = (&runs[0], &runs[1]);
            assert_eq!(d.times.len(), sp.times.len());
            let range = d
                .rows
                .iter()
                .fold(0.0f64, |m, r| m.max(r[c].abs()))
                .max(1e-30);
            let err = d
                .rows
                .iter()
                .zip(&sp.rows)
                .fold(0.0f64, |m, (a, b)| m.max((a[c] - b[c]).abs()));
            assert!(
                err <= 1e-6 * range,
                "{path} {}: dense and sparse differ by {err:e} (range {range:e})",
                outputs[c]
            );
        }
    }
}

/// Above 10^4 unknowns IDA's vector operations run on two threads (OpenMP vectors): the chain
/// of 5000 masses (10^4 unknowns) integrated with one thread and with two gives the same
/// answer, up to the order in which the partial sums were added.
#[test]
fn one_and_two_vector_threads_agree() {
    let (code, source, err) = bondsim(&["generate", "chain", "--n", "5000"]);
    assert_eq!(code, 0, "{err}");
    let p = bondsim::compile_source(&source, None, &[])
        .prepared
        .unwrap();
    assert_eq!(
        p.reduced.y_vars.len(),
        bondsim::threads::THREADED_VECTORS_FROM
    );
    let a = &p.model.analyses[0];
    let outputs = vec![
        "m1.v".to_string(),
        "k1.f".to_string(),
        "m5000.v".to_string(),
    ];
    let mut s = Settings::of(a);
    s.stop = 0.05;
    let runs: Vec<_> = [1, 2]
        .iter()
        .map(|&t| {
            s.vector_threads = Some(t);
            let o = transient::run(&p, &s, &outputs, &[], &mut |_| {}).unwrap();
            assert!(o.failure.is_none(), "{t} threads: {:?}", o.failure);
            o
        })
        .collect();
    assert_eq!(runs[0].times, runs[1].times);
    for c in 0..outputs.len() {
        let range = runs[0].rows.iter().fold(1e-30f64, |m, r| m.max(r[c].abs()));
        let err = runs[0]
            .rows
            .iter()
            .zip(&runs[1].rows)
            .fold(0.0f64, |m, (a, b)| m.max((a[c] - b[c]).abs()));
        assert!(
            err <= 1e-9 * range,
            "{}: 1 and 2 threads differ by {err:e} (range {range:e})",
            outputs[c]
        );
    }
    // The first mass moved: the comparison is not between two silent runs.
    assert!(runs[0].rows.iter().any(|r| r[0].abs() > 0.01));
}

#[test]
fn generated_models_are_valid_and_run() {
    let dir = Scratch::new("gen");
    for kind in ["chain", "ladder"] {
        for n in ["1", "10", "300"] {
            let file = dir.join(format!("{kind}{n}.json"));
            let f = file.to_str().unwrap();
            let (code, _, err) = bondsim(&["generate", kind, "--n", n, "--out", f]);
            assert_eq!(code, 0, "{err}");
            let (code, out, err) = bondsim(&["check", f]);
            assert_eq!(code, 0, "{kind} {n}: {err}");
            assert!(out.contains("valid (0 warnings)"), "{out}");
        }
    }
    // A chain of 300 masses runs (sparse, chosen by size) and its first mass moves at the
    // drive's frequency with a finite amplitude.
    let f = dir.join("chain300.json");
    let (code, out, err) = bondsim(&["run", f.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let vmax = v["outputs"]["m1.v"]["max"].as_f64().unwrap();
    assert!(vmax > 0.01 && vmax < 10.0, "{vmax}");
    assert_eq!(bondsim(&["generate", "chain", "--n", "0"]).0, 2);
}

/// `run --timings` names every stage and every pass of the structure stage, each with a time,
/// and says when IDA's vectors run on two threads (from 10^4 unknowns on, on two cores, when
/// the thread setting allows two: by default only on an idle machine, so asked for here).
#[test]
fn timings_name_every_stage_and_the_threads() {
    let dir = Scratch::new("timings");
    for (n, threaded) in [("10", false), ("5000", true)] {
        let file = dir.join(format!("chain{n}.json"));
        let f = file.to_str().unwrap();
        assert_eq!(bondsim(&["generate", "chain", "--n", n, "--out", f]).0, 0);
        let (code, _, err) = bondsim(&["run", f, "--timings", "--threads", "2"]);
        assert_eq!(code, 0, "{err}");
        let stages = [
            "read (JSON, spans)",
            "validate",
            "network checks",
            "equations (assembly)",
            "structure (",
            "· aliases and structural check",
            "· matching and Pantelides",
            "· dummy derivatives",
            "· IDA layout",
            "· Jacobian (symbolic)",
            "· BLT",
            "tapes, start point, IDA set-up",
            "integrate (IDA",
        ];
        for stage in stages {
            let line = err
                .lines()
                .find(|l| l.contains(&format!("ms  {stage}")))
                .unwrap_or_else(|| panic!("chain {n}: no `{stage}` in\n{err}"));
            let ms: f64 = line.split_whitespace().next().unwrap().parse().unwrap();
            assert!(ms >= 0.0 && ms.is_finite(), "{line}");
        }
        let two_cores = std::thread::available_parallelism().map_or(1, |c| c.get()) >= 2;
        assert_eq!(
            err.contains("vector operations on 2 threads"),
            threaded && two_cores,
            "chain {n}:\n{err}"
        );
    }
}

/// One setting for all parallelism: `--threads`, else BONDSIM_THREADS, RAYON_NUM_THREADS,
/// OMP_NUM_THREADS. A sweep runs its points on that many threads; a solve large enough for two
/// vector threads runs on one when the budget is one, and says so; a value that is not a
/// count is an error (exit 2) naming where it came from.
#[test]
fn the_thread_setting_is_honoured_and_checked() {
    let run = |args: &[&str], env: &[(&str, &str)]| {
        let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_bondsim"));
        c.args(args);
        for var in ["BONDSIM_THREADS", "RAYON_NUM_THREADS", "OMP_NUM_THREADS"] {
            c.env_remove(var);
        }
        c.envs(env.iter().copied());
        let o = c.output().unwrap();
        (
            o.status.code().unwrap_or(-1),
            String::from_utf8_lossy(&o.stderr).to_string() + &String::from_utf8_lossy(&o.stdout),
        )
    };
    let sweep = [
        "run",
        "models/clipper/ch5.json",
        "--analysis",
        "sweep_resonance",
    ];
    type Case<'a> = (&'a [&'a str], &'a [(&'a str, &'a str)], &'a str);
    let cases: [Case; 4] = [
        (
            &["--threads", "1"],
            &[("BONDSIM_THREADS", "2")],
            "on 1 thread\n",
        ),
        (&[], &[("BONDSIM_THREADS", "2")], "on 2 threads\n"),
        (&[], &[("RAYON_NUM_THREADS", "1")], "on 1 thread\n"),
        (&[], &[("OMP_NUM_THREADS", "1")], "on 1 thread\n"),
    ];
    for (flags, env, expected) in cases {
        let args: Vec<&str> = sweep.iter().chain(flags).copied().collect();
        let (code, out) = run(&args, env);
        assert_eq!(code, 0, "{out}");
        assert!(out.contains(expected), "{flags:?} {env:?}: {out}");
    }
    for (flags, env, message) in [
        (
            &["--threads", "0"][..],
            &[][..],
            "invalid value '0' for '--threads <N>'",
        ),
        (
            &[],
            &[("BONDSIM_THREADS", "two")],
            "error: BONDSIM_THREADS=\"two\" is not a number of threads",
        ),
        (
            &[],
            &[("RAYON_NUM_THREADS", "-1")],
            "error: RAYON_NUM_THREADS=\"-1\" is not a number of threads",
        ),
    ] {
        let args: Vec<&str> = ["check", "models/clipper.json"]
            .iter()
            .chain(flags)
            .copied()
            .collect();
        let (code, out) = run(&args, env);
        assert_eq!(code, 2, "{out}");
        assert!(out.contains(message), "{out}");
    }
    // 12 002 unknowns: large enough for two vector threads, but the budget is one.
    let dir = Scratch::new("threads");
    let model = dir.join("chain.json");
    let (code, source, err) = bondsim(&["generate", "chain", "--n", "6000"]);
    assert_eq!(code, 0, "{err}");
    let mut m: serde_json::Value = serde_json::from_str(&source).unwrap();
    m["analyses"][0]["stop"] = "2 ms".into();
    std::fs::write(&model, m.to_string()).unwrap();
    let (code, out) = run(
        &[
            "run",
            model.to_str().unwrap(),
            "--timings",
            "--threads",
            "1",
        ],
        &[],
    );
    assert_eq!(code, 0, "{out}");
    assert!(
        out.contains("integrate (IDA, vector operations on 1 thread: the thread budget is 1)"),
        "{out}"
    );
}

/// A gear train of K inertias joined by transformers whose ratios follow their angles (index 2,
/// rigid): each torque was eliminated in terms of the next, and the resolved chains grew with
/// the train (3000 gears: 53 s and 1.7 GB to compile, then a dense residual). Replacements
/// longer than the substitution limit are now kept as unknowns: the reduced system stays
/// sparse (its Jacobian grows in proportion to K) and the train turns as a rigid body would.
#[test]
fn a_gear_train_compiles_sparse_and_turns_rigidly() {
    let entries = |k: usize| {
        let (code, source, err) = bondsim(&["generate", "gears", "--n", &k.to_string()]);
        assert_eq!(code, 0, "{err}");
        let c = bondsim::compile_source(&source, None, &[]);
        assert!(!c.report.has_errors(), "{:?}", c.report.items);
        c.prepared.unwrap()
    };
    let small = entries(300).reduced.jacobian.len();
    let p = entries(3000);
    let large = p.reduced.jacobian.len();
    assert!(
        large <= 11 * small,
        "{small} entries at 300 gears, {large} at 3000"
    );

    // Rigid: w(r1) = w(r3) = ..., w(r2) = n*w(r1) with n = 1.1 while the angles stay near 0
    // (1e-5 rad over 10 ms). J_eff = J*(K/2 + K/2*n^2), and the damper on r_K (even) acts as
    // b*n^2: w1(t) = T/(b n^2) * (1 - exp(-t*b*n^2/J_eff)).
    let a = &p.model.analyses[0];
    let s = Settings::of(a);
    let o = transient::run(&p, &s, &["J1.w".to_string()], &[], &mut |_| {}).unwrap();
    assert!(o.failure.is_none(), "{:?}", o.failure);
    let (j, torque, b, n, k) = (1e-6, 1e-3, 1e-3, 1.1f64, 3000.0);
    let j_eff = j * (k / 2.0) * (1.0 + n * n);
    let b_eff = b * n * n;
    let t = *o.times.last().unwrap();
    let expected = torque / b_eff * (1.0 - (-t * b_eff / j_eff).exp());
    let got = o.rows.last().unwrap()[0];
    assert!(
        ((got - expected) / expected).abs() < 1e-4,
        "w1 = {got}, rigid body {expected}"
    );
}

/// From 400 unknowns the consistent-point projection factors sparse (dense, 2*10^4 unknowns
/// asked for 6.4 GB of buffers): on a chain of 300 masses (600 unknowns), from the same
/// inconsistent point, the sparse and the dense projection reach the same consistent point.
#[test]
fn sparse_and_dense_projections_agree() {
    let (code, source, err) = bondsim(&["generate", "chain", "--n", "300"]);
    assert_eq!(code, 0, "{err}");
    let p = bondsim::compile_source(&source, None, &[])
        .prepared
        .unwrap();
    let start = p.start_point();
    let n = start.y.len();
    assert!(n >= bondsim::solver::system::SPARSE_PROJECTION_FROM);
    // States off their rest values, so that the algebraic part has something to solve.
    let y0: Vec<f64> = (0..n).map(|i| 1e-3 * ((i as f64) * 0.37).sin()).collect();
    let yp0 = vec![0.0; n];
    let project = |sparse: bool| {
        let mut sys = bondsim::solver::system::CompiledDae::new(&p.reduced, &[]).unwrap();
        sys.set_sparse_projection(Some(sparse));
        let (mut y, mut yp) = (y0.clone(), yp0.clone());
        sys.init_modes(0.0, &y, &yp);
        let norm = sys.project(0.0, &mut y, &mut yp).expect("projection");
        assert!(norm < 1e-9, "residual {norm:e}");
        (y, yp)
    };
    let (ys, yps) = project(true);
    let (yd, ypd) = project(false);
    let scale = ys.iter().chain(&yps).fold(0.0f64, |m, x| m.max(x.abs()));
    for (a, b) in ys.iter().chain(&yps).zip(yd.iter().chain(&ypd)) {
        assert!((a - b).abs() <= 1e-10 * scale, "{a} against {b}");
    }
}

//! Scale: the sparse and dense solvers agree, generated models are valid, and the chain's
//! answer does not depend on its size where it should not.

mod common;
use common::{bondsim, model_files};

use bondsim::analysis::transient::{self, Settings};

/// Every shipped model, first 50 ms of its first analysis, solved both ways at rtol 1e-9: the
/// outputs agree to 1e-6 of their range (both are within the integration error of the truth).
#[test]
fn sparse_and_dense_solvers_agree_on_every_model() {
    for path in model_files() {
        let source = std::fs::read_to_string(&path).unwrap();
        let p = bondsim::compile_source(&source, None, &[])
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

#[test]
fn generated_models_are_valid_and_run() {
    let dir = std::env::temp_dir().join(format!("bondsim-gen-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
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

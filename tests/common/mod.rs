//! Helpers the integration tests share.
#![allow(dead_code)]

use std::process::Command;

/// Runs the bondsim binary: (exit code, stdout, stderr).
pub fn bondsim(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_bondsim"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

/// Every shipped model, `models/` and `models/clipper/`, sorted.
pub fn model_files() -> Vec<String> {
    let mut out: Vec<String> = ["models", "models/clipper"]
        .iter()
        .flat_map(|d| std::fs::read_dir(d).unwrap())
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .map(|p| p.display().to_string())
        .collect();
    out.sort();
    out
}

/// Compiles a model text, failing the test with the rendered diagnostics on any error.
pub fn compile_text(source: &str) -> bondsim::analysis::Prepared {
    let c = bondsim::compile_source(source, None, &[]);
    assert!(
        !c.report.has_errors(),
        "{}",
        c.report.render("model", source)
    );
    c.prepared.unwrap()
}

/// Runs the model's first analysis (a transient) with `outputs`; a failure fails the test.
pub fn run_first(
    p: &bondsim::analysis::Prepared,
    outputs: &[&str],
) -> bondsim::analysis::transient::Outcome {
    use bondsim::analysis::transient::{self, Settings};
    let s = Settings::of(&p.model.analyses[0]);
    let outputs: Vec<String> = outputs.iter().map(|s| s.to_string()).collect();
    let o = transient::run(p, &s, &outputs, &[], &mut |_| {}).unwrap();
    assert!(o.failure.is_none(), "{:?}", o.failure);
    o
}

/// One output's samples.
pub fn column(o: &bondsim::analysis::transient::Outcome, name: &str) -> Vec<f64> {
    let c = o.columns.iter().position(|x| x == name).unwrap();
    o.rows.iter().map(|r| r[c]).collect()
}

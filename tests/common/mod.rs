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

//! The command line as a user meets it: exit codes, where output goes, and what it says.

use std::process::Command;

fn bondsim(args: &[&str]) -> (i32, String, String) {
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

#[test]
fn check_exits_0_for_valid_1_for_invalid_2_for_usage() {
    let (code, stdout, _) = bondsim(&["check", "models/clipper.json"]);
    assert_eq!(code, 0);
    assert!(
        stdout.contains("cutter  mass m = 3 g, analog capacitor C = 3 mF to ground")
            || stdout.contains("mass m = 3 g, analog capacitor C = 3 mF to ground"),
        "{stdout}"
    );
    assert!(stdout.contains("valid"), "{stdout}");

    let (code, _, stderr) = bondsim(&["check", "tests/bad/E110-unknown-parameter.json"]);
    assert_eq!(code, 1);
    assert!(
        stderr.contains("error[E110]") && stderr.contains("did you mean `R`?"),
        "{stderr}"
    );

    assert_eq!(bondsim(&["check"]).0, 2, "missing argument");
    assert_eq!(
        bondsim(&["check", "no/such/file.json"]).0,
        2,
        "unreadable file"
    );
    assert_eq!(bondsim(&["frobnicate"]).0, 2, "unknown command");
}

#[test]
fn defaults_that_matter_are_said_out_loud() {
    let (_, _, stderr) = bondsim(&["check", "models/clipper.json"]);
    assert!(
        stderr.contains("`guard.v_th` is not given: using 1e-4 m/s"),
        "{stderr}"
    );
}

#[test]
fn check_json_lists_diagnostics_with_line_and_column() {
    let (code, stdout, _) = bondsim(&["check", "--json", "tests/bad/E203-dimension-mismatch.json"]);
    assert_eq!(code, 1);
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["valid"], false);
    let d = &v["diagnostics"][0];
    assert_eq!(d["code"], "E203");
    assert_eq!(d["path"], "components[2].k");
    assert!(d["line"].as_u64().unwrap() > 1 && d["column"].as_u64().unwrap() > 1);
}

#[test]
fn schema_is_json_and_docs_are_markdown() {
    let (code, stdout, _) = bondsim(&["schema"]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(v["$schema"], "https://json-schema.org/draft/2020-12/schema");
    let (code, stdout, _) = bondsim(&["docs"]);
    assert_eq!(code, 0);
    assert!(stdout.starts_with("# Components"));
}

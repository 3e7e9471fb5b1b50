//! The command line as a user meets it: exit codes, where output goes, and what it says.

mod common;
use common::{bondsim, Scratch, ScratchFile};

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
        stderr.contains("`guard.law` is not given: using hybrid"),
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

#[test]
fn run_prints_a_table_writes_csv_and_reports_json_with_measures() {
    let dir = Scratch::new("cli");
    let csv = dir.join("rc.csv");
    let (code, stdout, stderr) =
        bondsim(&["run", "models/rc.json", "--csv", csv.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.contains("C1.v") && stdout.contains("steps"),
        "{stdout}"
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("t [s],C1.v [V],R1.i [A],source.power [W]")
    );
    assert_eq!(lines.count(), 201, "0 to 10 ms every 0.05 ms");

    let (code, stdout, _) = bondsim(&[
        "run",
        "models/clipper.json",
        "--variant",
        "no_springs",
        "--set",
        "V=5.0 V",
        "--json",
    ]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert!(v["measures"].is_object());
    assert_eq!(v["variant"], "no_springs");
    assert_eq!(v["set"]["V"], "5.0 V");
    assert!(v["stats"]["steps"].as_i64().unwrap() > 100);
    assert!(v["outputs"]["supply.power"]["mean"].as_f64().unwrap() > 0.0);
}

#[test]
fn run_usage_and_model_mistakes_have_clear_exits() {
    let (code, _, stderr) = bondsim(&["run", "models/rc.json", "--analysis", "nope"]);
    assert_eq!(code, 2);
    assert!(stderr.contains("`charge`"), "{stderr}");
    let (code, _, stderr) = bondsim(&["run", "models/rc.json", "--set", "Q=3"]);
    assert_eq!(code, 1);
    assert!(
        stderr.contains("no top-level parameter `Q`") && stderr.contains("`R`"),
        "{stderr}"
    );
    let (code, _, stderr) = bondsim(&["run", "models/rc.json", "--set", "R=abc"]);
    assert_eq!(code, 1);
    assert!(
        stderr.contains("unknown name `abc`") && stderr.contains("the command line (--set R)"),
        "{stderr}"
    );
    let (code, _, stderr) = bondsim(&["run", "models/rc.json", "--set", "R"]);
    assert_eq!(code, 2, "{stderr}");
    let (code, _, stderr) = bondsim(&["run", "models/rc.json", "--variant", "x"]);
    assert_eq!(code, 1);
    assert!(stderr.contains("no variant `x`"), "{stderr}");
    let (code, _, stderr) = bondsim(&["run", "tests/bad/E501-over-determined.json"]);
    assert_eq!(code, 1);
    assert!(stderr.contains("error[E501]"), "{stderr}");
}

#[test]
fn equations_shows_where_the_derivative_causality_went() {
    let (code, stdout, _) = bondsim(&["equations", "models/clipper.json", "--reduced"]);
    assert_eq!(code, 0);
    assert!(
        stdout.contains("Pantelides: 2 equations differentiated"),
        "{stdout}"
    );
    assert!(
        stdout.contains("der(v(cut))")
            && stdout.contains("states (4): w(rotor), motor.i, yoke.angle, springs.f"),
        "{stdout}"
    );
    let (code, stdout, _) = bondsim(&["equations", "models/rlc.json"]);
    assert_eq!(code, 0);
    assert!(
        stdout.contains("node mid: through values sum to zero"),
        "{stdout}"
    );
}

#[test]
fn the_audit_says_where_the_power_goes_and_that_it_balances() {
    let (code, stdout, stderr) = bondsim(&[
        "run",
        "models/clipper/ch5.json",
        "--analysis",
        "steady",
        "--audit",
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert!(
        stdout.contains("energy audit")
            && stdout.contains("guard")
            && stdout.contains("dissipates"),
        "{stdout}"
    );
    let (code, stdout, _) = bondsim(&[
        "run",
        "models/clipper/ch5.json",
        "--analysis",
        "steady",
        "--audit",
        "--json",
    ]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let supplied = v["audit"]["supplied"].as_f64().unwrap();
    let balance = v["audit"]["balance"].as_f64().unwrap();
    assert!(
        supplied > 1.0 && balance.abs() < 1e-9 * supplied,
        "{supplied} {balance}"
    );
    // The audit's own measures stay out of `measures`.
    assert!(v["measures"]
        .as_object()
        .unwrap()
        .keys()
        .all(|k| !k.starts_with("audit")));

    // Every variant is audited; `springs` is the base model, so it is not repeated.
    let audits = v["audits"].as_array().expect("one audit per variant");
    assert_eq!(audits.len(), 2);
    assert_eq!(audits[1]["variant"], "no_springs");
    let with = &audits[0];
    let line = |a: &serde_json::Value, name: &str| {
        a["lines"]
            .as_array()
            .unwrap()
            .iter()
            .find(|l| l["component"] == name)
            .cloned()
            .unwrap()
    };
    // The motor's losses, part by part: copper R*I_rms^2 against the measured rms current.
    let motor = line(with, "motor");
    let parts = motor["parts"].as_array().unwrap();
    let copper = parts[0]["power"].as_f64().unwrap();
    let i_rms = v["measures"]["I"].as_f64().unwrap();
    assert!(
        (copper - 1.94 * i_rms * i_rms).abs() < 1e-6 * copper,
        "{copper} vs {i_rms}"
    );
    // Per revolution the cutter takes in and gives back twice its peak kinetic energy,
    // m*(r*w)^2, and the springs twice their peak elastic energy, k*r^2 (r = 2 mm): the
    // springs return what the mass needs, which is why they save power.
    let f = v["measures"]["f"].as_f64().unwrap();
    let (m, r) = (0.003, 0.002);
    let k = m * (2.0 * std::f64::consts::PI * 100.0f64).powi(2);
    let kinetic = m * (r * 2.0 * std::f64::consts::PI * f).powi(2);
    let cutter = line(with, "cutter")["exchanged"].as_f64().unwrap();
    let springs = line(with, "springs")["exchanged"].as_f64().unwrap();
    assert!(
        (cutter / kinetic - 1.0).abs() < 0.01,
        "{cutter} vs {kinetic}"
    );
    assert!(
        (springs / (k * r * r) - 1.0).abs() < 0.01,
        "{springs} vs {}",
        k * r * r
    );
    for a in audits {
        let (s, b) = (
            a["supplied"].as_f64().unwrap(),
            a["balance"].as_f64().unwrap(),
        );
        assert!(b.abs() < 1e-6 * s, "{a}");
    }
    assert!(audits[1]["lines"]
        .as_array()
        .unwrap()
        .iter()
        .all(|l| l["component"] != "springs"));
}

#[test]
fn explain_reads_every_model_three_ways() {
    let (code, out, _) = bondsim(&["explain", "models/msd.json"]);
    assert_eq!(code, 0);
    // m = 10 g, k = 1000 N/m, c = 0.2 N*s/m in both analogies.
    for want in [
        "C = m = 10 mF",
        "L = m = 10 mH",
        "L = 1/k = 1 mH",
        "C = 1/k = 1 mF",
        "R = 1/c = 5 ohm",
        "R = c = 200 mohm",
        "I (inertance",
    ] {
        assert!(out.contains(want), "{want} missing from\n{out}");
    }
    // A parameter given by its own name (`"k": "k"`) reads once.
    assert!(
        out.contains("spring (spring): spring k = 1 kN/m\n"),
        "{out}"
    );
    assert!(!out.contains("k = k ="), "{out}");
    // Every component's element in both analogies, with values: sources, couplings, the motor.
    let (_, out, _) = bondsim(&["explain", "models/clipper/ch5.json"]);
    for want in [
        "supply (voltage_source): voltage source V = 5.2 V\n    mobility:   itself, V = 5.2 V\n    impedance:  itself, V = 5.2 V",
        "a transformer K = 0.0072 V*s/rad (v = K*w)",
        "a gyrator G = K = 0.0072 V*s/rad, then inductor L = J = 270 nH",
        "n = 1/(r*cos(angle)) and 1/(r*sin(angle)), r = 2 mm",
        "capacitor, C = 1/k = 844.343197 uF",
    ] {
        assert!(out.contains(want), "{want} missing from\n{out}");
    }
    let (_, out, _) = bondsim(&["explain", "models/lever.json", "--markdown"]);
    for want in [
        "| `push` | force source F = 500 mN (force_source) | current source, I = F = 500 mN | voltage source, V = F = 500 mN | Se (effort 500 mN) |",
        "| `lever` | transformer n = 3 (across2 = n*across1) (transformer) | transformer, n = 3 | transformer, n = 1/n = 0.3333 | TF (n = 3) |",
    ] {
        assert!(out.contains(want), "{want} missing from\n{out}");
    }
    for m in common::model_files() {
        let (code, out, err) = bondsim(&["explain", &m, "--markdown"]);
        assert_eq!(code, 0, "{m}: {err}");
        assert!(
            out.contains("| component | role in the mechanism | mobility analogy")
                && out.contains("```text"),
            "{m}"
        );
        assert!(!out.contains(" = k = "), "{m}");
    }
}

#[test]
fn draw_writes_each_view_and_refuses_a_model_too_big_to_read() {
    let dir = Scratch::new("draw");
    for view in ["circuit", "impedance", "bondgraph", "mechanical"] {
        let file = dir.join(format!("{view}.svg"));
        let (code, _, stderr) = bondsim(&[
            "draw",
            "models/clipper.json",
            "--view",
            view,
            "--svg",
            file.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{stderr}");
        let svg = std::fs::read_to_string(&file).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("cutter"), "{view}");
    }
    let (code, stdout, _) = bondsim(&[
        "draw",
        "models/msd.json",
        "--view",
        "bondgraph",
        "--svg",
        "-",
    ]);
    assert_eq!(code, 0);
    assert!(
        stdout.contains("I : body") && stdout.contains("integral causality"),
        "{stdout}"
    );
    let (code, _, stderr) = bondsim(&[
        "draw",
        "models/msd.json",
        "--view",
        "sideways",
        "--svg",
        "-",
    ]);
    assert_eq!(code, 2, "{stderr}");

    let big = dir.join("chain.json");
    let (code, _, _) = bondsim(&[
        "generate",
        "chain",
        "--n",
        "500",
        "--out",
        big.to_str().unwrap(),
    ]);
    assert_eq!(code, 0);
    let (code, _, stderr) = bondsim(&["draw", big.to_str().unwrap(), "--svg", "-"]);
    assert_eq!(code, 1);
    assert!(stderr.contains("readable pictures"), "{stderr}");
}

/// A node with 10^5 branches sums their currents in an expression 10^5 deep, more than the
/// main thread's stack holds for a recursive walk (it aborted with a stack overflow). Physics:
/// 1 V through 1 ohm into a node with 10^5 resistors of 1 kohm (0.01 ohm together) and 1 mF to
/// ground settles, after 100 time constants of 9.9 us, to 1/1.01 A.
#[test]
fn a_node_with_a_hundred_thousand_branches_runs() {
    let branches = 100_000;
    let mut components = vec![
        r#"{"name":"source","type":"voltage_source","ports":{"p":"hub"},"V":"1 V"}"#.to_string(),
        r#"{"name":"Rs","type":"resistor","ports":{"p":"hub","n":"star"},"R":"1 ohm"}"#.into(),
        r#"{"name":"C0","type":"capacitor","ports":{"p":"star"},"C":"1 mF"}"#.into(),
    ];
    components.extend((0..branches).map(|i| {
        format!(r#"{{"name":"R{i}","type":"resistor","ports":{{"p":"star"}},"R":"1000 ohm"}}"#)
    }));
    let model = format!(
        r#"{{"format":"bondsim/1","name":"star","components":[{}],"analyses":[{{"name":"run","type":"transient","stop":"1 ms","step":"1 ms","outputs":["Rs.i"]}}]}}"#,
        components.join(",")
    );
    let dir = Scratch::new("star");
    let path = dir.join("star.json");
    std::fs::write(&path, model).unwrap();
    let (code, stdout, stderr) = bondsim(&["run", path.to_str().unwrap(), "--json"]);
    drop(dir);
    assert_eq!(code, 0, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let current = v["outputs"]["Rs.i"]["final"].as_f64().unwrap();
    assert!((current - 1.0 / 1.01).abs() < 1e-9, "{current}");
}

/// Writes `text` as a model file of its own in the temporary folder, for one test: it is
/// removed when the returned file is dropped, so the caller keeps it while it is used.
fn temp_model(name: &str, text: &str) -> ScratchFile {
    let path = ScratchFile::new(&format!("cli-{name}"), &format!("{name}.json"));
    std::fs::write(&path, text).unwrap();
    path
}

/// The rc model with an analysis whose measure states its window: the last 5 ms of 10.
fn rc_with_windowed_measure(extra: &str) -> String {
    std::fs::read_to_string("models/rc.json").unwrap().replace(
        r#""outputs": ["C1.v", "R1.i", "source.power"]"#,
        &format!(
            r#""outputs": ["C1.v"], "measures": {{ "P": {{ "mean": "source.power", "from": "5 ms" }} }}{extra}"#
        ),
    )
}

/// --audit integrates over the measures' window when the analysis states one, and says so: the
/// source's mean power in the audit is the measure `P` over 5 ms .. 10 ms, not the whole run.
#[test]
fn the_audit_takes_the_measures_window_and_says_which() {
    let path = temp_model("audit-window", &rc_with_windowed_measure(""));
    let path = path.to_str().unwrap();
    let (code, stdout, stderr) = bondsim(&["run", path, "--audit", "--json"]);
    assert_eq!(code, 0, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let audit = &v["audit"];
    assert_eq!(audit["from"].as_f64(), Some(0.005), "{audit}");
    assert_eq!(audit["to"].as_f64(), Some(0.01), "{audit}");
    assert_eq!(audit["window"], "the window of measure `P`");
    let source = audit["lines"]
        .as_array()
        .unwrap()
        .iter()
        .find(|l| l["component"] == "source")
        .unwrap()["power"]
        .as_f64()
        .unwrap();
    let p = v["measures"]["P"].as_f64().unwrap();
    assert!((source - p).abs() <= 1e-12 * p.abs(), "{source} vs {p}");
    let (_, text, _) = bondsim(&["run", path, "--audit"]);
    assert!(
        text.contains("mean power over t = 5 ms .. 10 ms (the window of measure `P`):"),
        "{text}"
    );
    // Without a window of its own, the audit says it is the whole run.
    let (_, text, _) = bondsim(&["run", "models/rc.json", "--audit"]);
    assert!(
        text.contains("mean power over t = 0 s .. 10 ms (the whole run):"),
        "{text}"
    );
}

/// `--set` with a value of the wrong dimension is an error at the flag, in the model's unit.
#[test]
fn a_set_of_the_wrong_dimension_is_reported_at_the_flag() {
    let (code, _, stderr) = bondsim(&["run", "models/msd.json", "--set", "k=3 kg"]);
    assert_eq!(code, 1, "{stderr}");
    assert!(
        stderr.starts_with(
            "error[E203]: --set k=3 kg: `k` is stiffness [N/m] in the model (`1000 N/m`), but `3 kg` is mass [kg]\n --> the command line (--set k)\n"
        ),
        "{stderr}"
    );
    assert!(stderr.contains("help: give it in N/m"), "{stderr}");
    assert!(!stderr.contains("models/msd.json:"), "{stderr}");
    // A bare number adopts the dimension, and the right dimension is taken as it is.
    for ok in ["k=1500", "k=1.5 kN/m"] {
        let (code, _, stderr) = bondsim(&["run", "models/msd.json", "--set", ok]);
        assert_eq!(code, 0, "{ok}: {stderr}");
    }
}

/// `bondsim equations` writes a negative term as a subtraction, never `+ -`.
#[test]
fn equations_write_negative_terms_as_subtractions() {
    let (code, stdout, _) = bondsim(&["equations", "models/chua.json"]);
    assert_eq!(code, 0);
    assert!(
        stdout.contains("nr.i = -0.409091*nr.v - 0.348485*(abs(nr.v + 1) - abs(nr.v - 1))/2"),
        "{stdout}"
    );
    for m in [
        "models/chua.json",
        "models/bouncing-ball.json",
        "models/msl/Vehicle.json",
    ] {
        let (_, stdout, _) = bondsim(&["equations", m, "--reduced"]);
        assert!(
            !stdout.contains("+ -") && !stdout.contains("- -"),
            "{m}:\n{stdout}"
        );
    }
}

/// Counts agree with their nouns: one unknown, one sample, one revolution.
#[test]
fn a_count_of_one_takes_the_singular() {
    let one = temp_model(
        "one-unknown",
        r#"{ "format": "bondsim/1",
             "components": [ { "name": "s", "type": "voltage_source", "ports": { "p": "a" }, "V": "1 V" },
                             { "name": "r", "type": "resistor", "ports": { "p": "a" }, "R": "1 ohm" } ],
             "analyses": [ { "name": "t", "type": "transient", "stop": "1 ms", "step": "1 ms", "outputs": ["r.i"] } ] }"#,
    );
    let one = one.to_str().unwrap();
    let (code, stdout, stderr) = bondsim(&["run", one, "--timings"]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stderr.contains("(1 unknown after reduction)"), "{stderr}");
    assert!(stdout.contains("over the 2 samples"), "{stdout}");
    let (_, stdout, _) = bondsim(&["equations", one, "--reduced"]);
    assert!(
        !stdout.contains(" 1 unknowns")
            && !stdout.contains(" 1 equations")
            && !stdout.contains(" 1 blocks"),
        "{stdout}"
    );
    assert!(stdout.contains("1 block in solving order"), "{stdout}");
    let everywhere = [
        "1 unknowns",
        "1 equations",
        "1 states",
        "1 iterations",
        "1 revolutions",
        "1 periods",
        "1 samples",
        "1 runs",
        "1 points",
        "1 steps",
        "1 values",
    ];
    for out in [
        stdout,
        bondsim(&["check", "tests/bad/E501-over-determined.json"]).2,
    ] {
        for wrong in everywhere {
            assert!(!out.contains(wrong), "`{wrong}` in\n{out}");
        }
    }
}

/// A parameter given by the model's parameter of the same name is not named twice.
#[test]
fn a_parameter_named_as_its_own_value_is_said_once() {
    for cmd in ["check", "explain"] {
        let (_, stdout, _) = bondsim(&[cmd, "models/clipper/ch5.json"]);
        assert!(
            stdout.contains("spring k = 1.184353 kN/m"),
            "{cmd}:\n{stdout}"
        );
        assert!(
            stdout.contains("voltage source V = 5.2 V"),
            "{cmd}:\n{stdout}"
        );
        assert!(
            !stdout.contains("k = k =") && !stdout.contains("V = V ="),
            "{cmd}:\n{stdout}"
        );
        // A parameter of another name still shows both.
        assert!(stdout.contains("mu = mu_x = 0.4"), "{cmd}:\n{stdout}");
    }
}

/// `linear_solver` is a transient's key, as docs/model-format.md says: both choices run and agree.
#[test]
fn linear_solver_is_accepted_and_both_solvers_agree() {
    let mut finals = Vec::new();
    for solver in ["dense", "sparse"] {
        let text = std::fs::read_to_string("models/rc.json").unwrap().replace(
            r#""step": "0.05 ms","#,
            &format!(r#""step": "0.05 ms", "linear_solver": "{solver}","#),
        );
        let path = temp_model(&format!("solver-{solver}"), &text);
        let (code, stdout, stderr) = bondsim(&["run", path.to_str().unwrap(), "--json"]);
        assert_eq!(code, 0, "{solver}: {stderr}");
        let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
        finals.push(v["outputs"]["C1.v"]["final"].as_f64().unwrap());
    }
    assert!((finals[0] - finals[1]).abs() < 1e-6, "{finals:?}");
}

/// A bare number inside `sin` adopts 1/s (docs/model-format.md, dimensions).
#[test]
fn a_bare_frequency_inside_sin_adopts_its_dimension() {
    let text = std::fs::read_to_string("models/rc.json").unwrap().replace(
        r#""V": { "waveform": "step", "initial": "0 V", "final": "1 V", "at": "1 ms" }"#,
        r#""V": "1 V*sin(2*pi*50*t)""#,
    );
    assert!(text.contains("sin(2*pi*50*t)"));
    let path = temp_model("sine-50", &text);
    let (code, stdout, stderr) = bondsim(&["check", path.to_str().unwrap()]);
    assert_eq!(code, 0, "{stdout}{stderr}");
}

//! Hostile input through the command line: values too deep or too large to read, files that never
//! end, outputs that cannot be written, control characters in names, file names that would leave
//! `--out`, writes cut off midway. Each case was filed as an issue; each runs the binary, whose
//! work thread has the stack the recursive passes need (`src/main.rs`).

mod common;
use common::{bondsim, Scratch};
use std::path::Path;
use std::process::{Command, Stdio};

/// A fresh folder of its own for one test, removed when dropped (kept if the test fails).
fn scratch(name: &str) -> Scratch {
    Scratch::new(&format!("hostile-{name}"))
}

/// A source driving a capacitor directly (so its value is differentiated by the index
/// reduction) and a resistor; the parameter `R0` and the source's `V` are given.
fn model(r0: &str, v: &str) -> String {
    serde_json::json!({
        "format": "bondsim/1",
        "name": "hostile",
        "parameters": { "R0": r0 },
        "components": [
            { "name": "V1", "type": "voltage_source", "ports": { "p": "a" }, "V": v },
            { "name": "C1", "type": "capacitor", "ports": { "p": "a" }, "C": "1 mF" },
            { "name": "R1", "type": "resistor", "ports": { "p": "a" }, "R": "R0" }
        ],
        "analyses": [ { "name": "run", "type": "transient", "stop": "1 ms", "step": "0.5 ms", "outputs": ["C1.i"] } ]
    })
    .to_string()
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

/// The issue's values aborted the process with a stack overflow (SIGABRT); now each is an error
/// naming the value, the limit and its code.
#[test]
fn values_too_deep_or_too_large_are_errors_not_stack_overflows() {
    let dir = scratch("limits");
    let n = 1_000_000;
    let cases = [
        (
            "parens",
            format!("{}1{}", "(".repeat(n / 2), ")".repeat(n / 2)),
            "E113",
        ),
        ("sum", vec!["1"; n].join("+"), "E113"),
        ("minus", format!("{}1", "-".repeat(n)), "E113"),
        ("pow", vec!["1"; 100_000].join("^"), "E113"),
        (
            "sin",
            format!("{}1{}", "sin(".repeat(100_000), ")".repeat(100_000)),
            "E113",
        ),
        (
            "parens1001",
            format!("{}1{}", "(".repeat(1001), ")".repeat(1001)),
            "E112",
        ),
        ("minus1001", format!("{}1", "-".repeat(1001)), "E112"),
        ("pow1001", vec!["1"; 1002].join("^"), "E112"),
        (
            "sin1001",
            format!("{}1{}", "sin(".repeat(1001), ")".repeat(1001)),
            "E112",
        ),
        ("sum10001", vec!["1"; 5001].join("+"), "E113"),
    ];
    for (name, value, code) in cases {
        let f = write(
            &dir,
            &format!("{name}.json"),
            &model(&format!("1 ohm*({value})"), "1 V"),
        );
        let (status, _, stderr) = bondsim(&["check", &f]);
        assert_eq!(status, 1, "{name}: {}", &stderr[..stderr.len().min(400)]);
        let first = stderr.lines().next().unwrap_or("");
        assert!(
            first.starts_with(&format!("error[{code}]: the value of parameter `R0`")),
            "{name}: {first}"
        );
        let limit = if code == "E112" {
            "more than 1000 levels deep: at most 1000 are allowed"
        } else {
            "at most"
        };
        assert!(first.contains(limit), "{name}: {first}");
        assert!(stderr.contains("(parameters.R0)"), "{name}");
    }
}

/// Values at the limits compile, run and print: every pass over them (dimensions, index
/// reduction, derivatives, tapes, printing) stays within the stack.
#[test]
fn values_at_the_limits_compile_and_run() {
    let dir = scratch("at-limits");
    let leaf = "t*1 Hz";
    // The outer `1 V*(...)` is one level: 999 more make 1000.
    let d = 999;
    let cases = [
        (
            "sin",
            format!("{}{leaf}{}", "sin(".repeat(d), ")".repeat(d)),
        ),
        ("minus", format!("{}{leaf}", "-".repeat(d))),
        ("pow", format!("{leaf}{}", "^1".repeat(d))),
        (
            "parens",
            format!("{}{leaf}{}", "(".repeat(d), ")".repeat(d)),
        ),
        (
            "calls",
            format!("{}{leaf}{}", "sin(-(".repeat(d / 3), "))".repeat(d / 3)),
        ),
        // 4 tokens a term and 1 between: 9994 tokens with the `1 V*( )` around them.
        ("sum", vec![leaf; 1998].join("+")),
    ];
    for (name, value) in cases {
        let f = write(
            &dir,
            &format!("{name}.json"),
            &model("1 kohm", &format!("1 V*({value})")),
        );
        for args in [
            vec!["run", &f, "--json"],
            vec!["equations", &f, "--reduced"],
        ] {
            let (status, _, stderr) = bondsim(&args);
            assert_eq!(
                status,
                0,
                "{name} {args:?}: {}",
                &stderr[..stderr.len().min(400)]
            );
        }
    }
}

/// `check /dev/zero` read until memory ran out; a model file is read up to 512 MiB.
#[test]
fn model_files_are_read_up_to_a_limit() {
    let (status, _, stderr) = bondsim(&["check", "/dev/zero"]);
    assert_eq!(status, 2, "{stderr}");
    assert!(
        stderr.starts_with("error[E003]: /dev/zero holds more than the 512 MiB (536870912 bytes)"),
        "{stderr}"
    );
    let dir = scratch("big");
    let big = dir.join("big.json");
    // Sparse: no disk space is used.
    std::fs::File::create(&big)
        .unwrap()
        .set_len((512 << 20) + 1)
        .unwrap();
    let (status, _, stderr) = bondsim(&["check", big.to_str().unwrap()]);
    assert_eq!(status, 2, "{stderr}");
    assert!(
        stderr.contains("big.json is 536870913 bytes, more than the 512 MiB"),
        "{stderr}"
    );
}

fn to_dev_full(args: &[&str], which: &str) -> (i32, String) {
    let full = || {
        std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap()
    };
    let mut c = Command::new(env!("CARGO_BIN_EXE_bondsim"));
    c.args(args);
    if which == "stdout" {
        c.stdout(full()).stderr(Stdio::piped());
    } else {
        c.stdout(Stdio::null()).stderr(full());
    }
    let out = c.output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

/// A failed write to stdout panicked (exit 101); now it is reported and the exit code is 2. A
/// closed pipe still ends quietly with 141.
#[test]
fn failed_writes_are_reported_and_a_closed_pipe_is_quiet() {
    for args in [
        &["run", "models/msd.json", "--json"][..],
        &["run", "models/msd.json"],
        &["check", "models/msd.json"],
        &["check", "--json", "models/msd.json"],
        &["equations", "models/msd.json"],
        &["explain", "models/msd.json"],
        &["modes", "models/msd.json"],
        &["docs"],
        &["schema"],
        &["--help"],
    ] {
        let (status, stderr) = to_dev_full(args, "stdout");
        assert_eq!(status, 2, "{args:?}: {stderr}");
        assert_eq!(
            stderr.lines().last(),
            Some("bondsim: could not write to standard output: No space left on device"),
            "{args:?}"
        );
    }
    // Standard error itself cannot be written: nothing to say it on, but no panic either.
    let (status, _) = to_dev_full(
        &["check", "tests/bad/E110-unknown-parameter.json"],
        "stderr",
    );
    assert_eq!(status, 2);

    let mut child = Command::new(env!("CARGO_BIN_EXE_bondsim"))
        .args(["run", "models/msd.json", "--json"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(141));
    assert_eq!(String::from_utf8_lossy(&out.stderr), "");
}

/// Escape sequences in a component's type or name reached the terminal raw (clearing it,
/// retitling the window); now every control character is shown escaped, `\u{1b}`.
#[test]
fn control_characters_from_the_model_are_shown_escaped() {
    let dir = scratch("controls");
    let bad = serde_json::json!({
        "format": "bondsim/1",
        "components": [
            { "name": "V1", "type": "voltage_source", "ports": { "p": "a" }, "V": "1 V" },
            { "name": "R1", "type": "\u{1b}[2Jresistor\u{1b}]0;pwned\u{7}\u{9b}", "ports": { "p": "a" }, "R": "1 ohm" },
            { "name": "R\u{1b}[31m2", "type": "resistor", "ports": { "p": "a" }, "R": "1 ohm" }
        ]
    });
    let f = write(&dir, "bad.json", &bad.to_string());
    let (status, _, stderr) = bondsim(&["check", &f]);
    assert_eq!(status, 1);
    assert!(
        stderr.contains("unknown component type `\\u{1b}[2Jresistor\\u{1b}]0;pwned\\u{7}\\u{9b}`")
            && stderr.contains("`R\\u{1b}[31m2` cannot be a component name"),
        "{stderr}"
    );
    // A valid model's text (its description) in the summary, and C1 and DEL controls, which
    // JSON output escapes as JSON does.
    let good = model("1 ohm", "1 V").replace(
        "\"name\":\"hostile\"",
        "\"name\":\"hostile\",\"description\":\"\\u001b[2J \\u009b31m \\u007f\"",
    );
    let f = write(&dir, "good.json", &good);
    let (status, stdout, stderr) = bondsim(&["check", &f]);
    assert_eq!(status, 0, "{stderr}");
    assert!(stdout.contains("\\u{1b}[2J \\u{9b}31m \\u{7f}"), "{stdout}");
    // JSON keeps the text, escaped as JSON escapes it (`\u009b`, not a raw C1 control).
    let (_, stdout, _) = bondsim(&[
        "check",
        "--json",
        &dir.join("bad.json").display().to_string(),
    ]);
    assert!(
        !stdout.contains(['\u{1b}', '\u{9b}']) && stdout.contains("\\u009b"),
        "{stdout}"
    );
    let v: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert!(v["diagnostics"][0]["message"]
        .as_str()
        .unwrap()
        .contains("\u{1b}[2J"));
    // The name of a file that cannot be read.
    let (_, _, stderr) = bondsim(&["check", &format!("{}/no\u{1b}[2J.json", dir.display())]);
    assert!(
        stderr.contains("no\\u{1b}[2J.json") && !stderr.contains('\u{1b}'),
        "{stderr}"
    );
}

/// A sweep named `../../x` wrote its table outside `--out`; analysis, measure and variant names
/// are now plain names, checked with a location, and `--out` must be a directory.
#[test]
fn names_that_would_leave_the_output_folder_are_refused() {
    let dir = scratch("names");
    let out = dir.join("a").join("b").join("out");
    let mut m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string("models/rc.json").unwrap()).unwrap();
    m["analyses"][0]["measures"] = serde_json::json!({ "../../m": { "final": "C1.v" } });
    m["variants"] = serde_json::json!({ "": { "set": { "R": "2 kohm" } } });
    m["analyses"].as_array_mut().unwrap().push(serde_json::json!({
        "name": "../../x", "type": "sweep", "analysis": "charge", "parameters": { "R": ["1 kohm", "2 kohm"] }
    }));
    let f = write(&dir, "names.json", &m.to_string());
    let (status, _, stderr) = bondsim(&[
        "run",
        &f,
        "--analysis",
        "../../x",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(status, 1, "{stderr}");
    for want in [
        "error[E201]: `../../x` cannot be an analysis name",
        "(analyses[1].name)",
        "error[E201]: `../../m` cannot be a measure name",
        "error[E201]: a variant name cannot be empty",
    ] {
        assert!(stderr.contains(want), "{want} missing from\n{stderr}");
    }
    assert!(!dir.join("a").join("x.csv").exists());

    let (status, _, stderr) = bondsim(&["run", "models/rc.json", "--out", "/dev/null"]);
    assert_eq!(status, 2);
    assert!(
        stderr.contains("--out must be a directory, and /dev/null is not one"),
        "{stderr}"
    );
}

/// A write cut off midway (here by the file size limit, whose signal kills the process as a
/// crash would) truncated the previous file and left half a new one; now the previous file
/// stays whole until the new one is complete. Both a CSV and an SVG (`draw`).
#[test]
fn a_write_cut_off_midway_leaves_the_previous_file_whole() {
    let dir = scratch("atomic");
    let bin = env!("CARGO_BIN_EXE_bondsim");
    let csv = dir.join("rc.csv").display().to_string();
    let svg = dir.join("clipper.svg").display().to_string();
    let good = [
        format!("run models/rc.json --csv {csv}"),
        format!("draw models/clipper.json --view circuit --svg {svg}"),
    ];
    // Other contents, in the same files, with files limited to 8 blocks (4 or 8 kB): SIGXFSZ
    // kills the process in its first write past the limit.
    let cut = [
        format!("{} --set R=2000", good[0]),
        format!("draw models/clipper.json --view bondgraph --svg {svg}"),
    ];
    for ((good, cut), file) in good.iter().zip(&cut).zip([&csv, &svg]) {
        let (status, _, stderr) = bondsim(&good.split(' ').collect::<Vec<_>>());
        assert_eq!(status, 0, "{stderr}");
        let before = std::fs::read(file).unwrap();
        assert!(before.len() > 8192, "{file}: {} bytes", before.len());
        let status = Command::new("sh")
            .arg("-c")
            .arg(format!("ulimit -f 8; exec {bin} {cut}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .unwrap();
        assert!(!status.success(), "{cut}");
        assert!(std::fs::read(file).unwrap() == before, "{file} was changed");
    }
}

/// A variant that removes a component twice is told so, not offered the same name as a
/// "did you mean".
#[test]
fn a_variant_removing_a_component_twice_says_so() {
    let dir = scratch("remove-twice");
    let src = std::fs::read_to_string("models/clipper/ch5.json")
        .unwrap()
        .replace(
            "\"remove\": [\"springs\"]",
            "\"remove\": [\"springs\", \"springs\"]",
        );
    assert!(src.contains("[\"springs\", \"springs\"]"));
    let file = dir.join("m.json");
    std::fs::write(&file, src).unwrap();
    let (code, _, err) = bondsim(&[
        "run",
        file.to_str().unwrap(),
        "--analysis",
        "steady",
        "--variant",
        "no_springs",
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("variant `no_springs` removes `springs` twice"),
        "{err}"
    );
    assert!(!err.contains("did you mean"), "{err}");
}

/// SIGINT (and SIGTERM) during a long run: it stops at the next landing, writes the samples it
/// has as a whole CSV (no partial row, no temporary file left), says so and exits 130.
#[test]
fn an_interrupted_run_stops_cleanly_and_keeps_what_it_computed() {
    let dir = scratch("sigint");
    let model = dir.join("chain.json");
    let (code, _, err) = bondsim(&[
        "generate",
        "chain",
        "--n",
        "2000",
        "--out",
        model.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&model).unwrap()).unwrap();
    v["analyses"][0]["stop"] = "1000 s".into();
    std::fs::write(&model, v.to_string()).unwrap();
    for signal in ["-INT", "-TERM"] {
        let csv = dir.join("out.csv");
        let _ = std::fs::remove_file(&csv);
        let child = Command::new(env!("CARGO_BIN_EXE_bondsim"))
            .args([
                "run",
                model.to_str().unwrap(),
                "--csv",
                csv.to_str().unwrap(),
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(1500));
        // The shell's own `kill`: a minimal Debian has no procps.
        let killed = Command::new("sh")
            .args(["-c", &format!("kill {signal} {}", child.id())])
            .status()
            .unwrap();
        assert!(killed.success());
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(130), "{signal}: {err}");
        assert!(
            err.contains("interrupted at t = ") && err.contains("bondsim: interrupted"),
            "{err}"
        );
        let text = std::fs::read_to_string(&csv).unwrap();
        assert!(
            text.ends_with('\n') && text.lines().count() > 2,
            "{text:.200}"
        );
        assert!(
            text.lines().skip(1).all(|l| l.split(',').count() == 2),
            "a partial row"
        );
        let leftovers: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
            .collect();
        assert!(leftovers.is_empty(), "{leftovers:?}");
    }
}

/// Two parameters defined in terms of each other are one mistake: the other parameters still
/// resolve (they used to be reported "unknown", one error each, with a help about units).
#[test]
fn a_parameter_cycle_is_one_error_not_a_cascade() {
    let dir = scratch("cycle");
    let src = std::fs::read_to_string("models/msd.json").unwrap().replace(
        "\"x0\": \"1 mm\" }",
        "\"x0\": \"1 mm\", \"a\": \"b\", \"b\": \"2*a\" }",
    );
    assert!(src.contains("\"b\": \"2*a\""));
    let file = dir.join("m.json");
    std::fs::write(&file, src).unwrap();
    let (code, _, err) = bondsim(&["check", file.to_str().unwrap()]);
    assert_eq!(code, 1, "{err}");
    assert_eq!(err.matches("error[").count(), 1, "{err}");
    assert!(
        err.contains("error[E204]: parameters defined in terms of each other: a -> b -> a"),
        "{err}"
    );
    let (_, _, err) = bondsim(&["run", "models/msd.json", "--set", "k=m*k"]);
    assert_eq!(err.matches("error[").count(), 1, "{err}");
}

/// Values that read model variables are dimension-checked with their parameters' own
/// dimensions: a force where a lever's ratio belongs is rejected, a ratio that varies with a
/// velocity made dimensionless is accepted (both used to pass, the parameters counted as bare
/// numbers).
#[test]
fn values_that_read_model_variables_are_dimension_checked_with_their_parameters() {
    let dir = scratch("dims");
    let src = std::fs::read_to_string("models/lever.json").unwrap();
    let wrong = src.replace("\"n\": \"n\" }", "\"n\": \"F*cos(mass1.v/(1 m/s))\" }");
    let right = src.replace("\"n\": \"n\" }", "\"n\": \"n*(1 + 0.1*mass1.v/(1 m/s))\" }");
    assert!(wrong != src && right != src);
    for (text, ok) in [(wrong, false), (right, true)] {
        let file = dir.join("m.json");
        std::fs::write(&file, text).unwrap();
        let (code, _, err) = bondsim(&["check", file.to_str().unwrap()]);
        if ok {
            assert_eq!(code, 0, "{err}");
        } else {
            assert_eq!(code, 1, "{err}");
            assert!(err.contains("error[E203]: `lever.n` should be dimensionless number [1], but `F*cos(mass1.v/(1 m/s))` is force [N]"), "{err}");
        }
    }
}

/// A sweep whose grid (the product of its parameters' values) is beyond the limit is an error
/// at check time; it used to pass and then allocate until the machine ran out of memory.
#[test]
fn a_sweep_with_too_many_points_is_refused_before_it_runs() {
    let dir = scratch("big-sweep");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string("models/msd.json").unwrap()).unwrap();
    v["analyses"]
        .as_array_mut()
        .unwrap()
        .push(serde_json::json!({
            "name": "big", "type": "sweep", "analysis": "free",
            "parameters": {
                "m": { "from": "1 g", "to": "3000 g", "step": "1 g" },
                "k": { "from": "1 N/m", "to": "3000 N/m", "step": "1 N/m" },
                "c": { "from": "0.001 N*s/m", "to": "3 N*s/m", "step": "0.001 N*s/m" }
            }
        }));
    let file = dir.join("m.json");
    std::fs::write(&file, v.to_string()).unwrap();
    for cmd in ["check", "run"] {
        let args: Vec<&str> = if cmd == "run" {
            vec!["run", file.to_str().unwrap(), "--analysis", "big"]
        } else {
            vec!["check", file.to_str().unwrap()]
        };
        let (code, _, err) = bondsim(&args);
        assert_eq!(code, 1, "{err}");
        assert!(
            err.contains("error[E401]: sweep `big` has 27000000000 points"),
            "{err}"
        );
    }
}

/// `linearize` (dense) refuses a model too large for it, naming its size and the
/// alternatives, before allocating (10^4 masses asked for a 3.2 GB block and aborted);
/// `modes` and `response` solve the same model sparse.
#[test]
fn linearize_refuses_a_model_beyond_its_dense_limit_and_modes_and_response_go_sparse() {
    let dir = scratch("dense");
    let model = dir.join("chain.json");
    let (code, _, err) = bondsim(&[
        "generate",
        "chain",
        "--n",
        "1001",
        "--out",
        model.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let m = model.to_str().unwrap();
    let (code, _, err) = bondsim(&["linearize", m]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.contains("the model has 2002 unknowns")
            && err.contains("takes at most 2000")
            && err.contains("(`bondsim modes`, sparse)")
            && err.contains("`bondsim response`, sparse"),
        "{err}"
    );
    let (code, out, err) = bondsim(&["modes", m]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("the 20 lowest modes"), "{out}");
    let (code, out, err) = bondsim(&[
        "response", m, "--input", "push", "--output", "m1.v", "--points", "20",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("(20 points)") && out.contains("largest magnitude"),
        "{out}"
    );
}

/// `generate` streams its model (10^7 masses: 2.5 GB written with 5 MB resident, measured for
/// docs/robustness.md) and writes the same text it always did.
#[test]
fn generate_streams_the_same_model_text() {
    let (code, out, err) = bondsim(&["generate", "chain", "--n", "3"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        out,
        std::fs::read_to_string("docs/figures/draw/chain-3.json").unwrap()
    );
    let dir = scratch("generate");
    let file = dir.join("ladder.json");
    let (code, _, err) = bondsim(&[
        "generate",
        "ladder",
        "--n",
        "20000",
        "--out",
        file.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
    assert_eq!(v["components"].as_array().unwrap().len(), 60001);
}

/// A transformer whose ratio follows the rotor angle through 1000 nested `sin(`: its index
/// reduction differentiates the ratio, and the Jacobian differentiates that again. Copied, the
/// derivatives grew with the depth squared and cubed (27 s and 7 GB to `check`); shared, they
/// grow with the depth, and `check` and a short `run` fit in 1.5 GB of address space (the
/// work thread's stack and the allocator's reservations included).
#[test]
fn a_deeply_nested_ratio_of_a_state_compiles_in_bounded_memory() {
    let dir = scratch("deep-ratio");
    let mut m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string("models/clipper-analog.json").unwrap())
            .unwrap();
    let depth = 999;
    let ratio = format!("r*{}tx.x1{}", "sin(".repeat(depth), ")".repeat(depth));
    for c in m["components"].as_array_mut().unwrap() {
        if c["name"] == "tx" {
            c["n"] = ratio.clone().into();
        }
    }
    m["analyses"][0]["stop"] = "1 ms".into();
    let f = write(&dir, "deep.json", &m.to_string());
    for command in ["check", "run"] {
        let out = Command::new("sh")
            .arg("-c")
            .arg(format!("ulimit -v 1500000 && exec \"$0\" {command} \"$1\"",))
            .arg(env!("CARGO_BIN_EXE_bondsim"))
            .arg(&f)
            .env("RAYON_NUM_THREADS", "1")
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{command}: {err}");
    }
}

/// Found by the fuzzer: a free shaft between a spring and an inertia, behind a friction that
/// carries no force (no Coulomb level, no viscous part), passed the structural check, and
/// index reduction then differentiated its equations without end, each derivative larger than
/// the last: `check` hung. Now one error names the equation and the likely cause.
#[test]
fn index_reduction_that_would_not_end_is_an_error() {
    for (file, culprit) in [
        ("index-without-end", "rf1: friction force"),
        // Three transformers in a loop, one with a time-varying ratio.
        ("index-without-end-transformers", "tf5: ratio"),
    ] {
        let (code, _, err) = bondsim(&["check", &format!("tests/data/{file}.json")]);
        assert_eq!(code, 1, "{err}");
        assert!(
            err.starts_with(&format!(
                "error[E501]: index reduction would differentiate `{culprit}"
            )),
            "{err}"
        );
        assert_eq!(err.matches("error[").count(), 1, "{err}");
    }
}

/// Found by the fuzzer: an RC network with two open ends, where two capacitors in series carry
/// a current held at zero at both ends. Structurally it determines its unknowns; numerically its
/// block is singular, and IDA spent a million steps failing at the first. Now `check` says which
/// equations cannot determine which unknowns.
#[test]
fn a_numerically_singular_block_is_an_error_before_the_solver_tries() {
    let (code, _, err) = bondsim(&["check", "tests/data/open-ends-singular.json"]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.starts_with(
            "error[E501]: the equations `node n0: through values sum to zero`, `node n3: through values sum to zero` cannot determine"
        ),
        "{err}"
    );
    assert!(err.contains("constant and linearly dependent"), "{err}");
}

/// Definitions read as hostile input: nesting `der` or parentheses without end, subsystems that
/// multiply to 10^11 parts from a 1 KB file, an import of a device that never ends, and imports
/// that import each other. Each ends at once with its own error, within 500 MB; libraries that import each other are
/// read once each.
#[test]
fn hostile_definitions_end_in_errors_within_bounded_memory() {
    let dir = scratch("definitions");
    let spring = |eq: &str| {
        serde_json::json!({
            "format": "bondsim/1", "name": "hostile-definition",
            "definitions": { "s": {
                "ports": { "p": "translational" },
                "variables": { "x": { "unit": "m" }, "f": { "unit": "N" } },
                "equations": [ eq, "f = 1 N/m*x", "p.f = f" ] } },
            "components": [
                { "name": "m", "type": "mass", "ports": { "p": "a" }, "m": "1 kg" },
                { "name": "k", "type": "s", "ports": { "p": "a" } } ]
        })
        .to_string()
    };
    let mut defs = serde_json::Map::new();
    defs.insert(
        "d0".into(),
        serde_json::json!({ "ports": { "a": "electrical" },
            "components": [ { "name": "r", "type": "resistor", "ports": { "p": "a" }, "R": "1 ohm" } ] }),
    );
    for k in 1..12 {
        let parts: Vec<_> = (0..10)
            .map(|j| serde_json::json!({ "name": format!("s{j}"), "type": format!("d{}", k - 1), "ports": { "a": "a" } }))
            .collect();
        defs.insert(
            format!("d{k}"),
            serde_json::json!({ "ports": { "a": "electrical" }, "components": parts }),
        );
    }
    let boom = serde_json::json!({ "format": "bondsim/1", "name": "boom", "definitions": defs,
        "components": [
            { "name": "src", "type": "current_source", "ports": { "p": "a" }, "I": "1 A" },
            { "name": "x", "type": "d11", "ports": { "a": "a" } } ] })
    .to_string();
    let importing = |what: &str| {
        serde_json::json!({ "format": "bondsim/1", "name": "imports", "import": [what],
            "components": [ { "name": "r", "type": "resistor", "ports": { "p": "a" }, "R": "1 ohm" } ] })
        .to_string()
    };
    write(
        &dir,
        "a.json",
        r#"{ "format": "bondsim/1", "import": ["b.json"], "definitions": {} }"#,
    );
    write(
        &dir,
        "b.json",
        r#"{ "format": "bondsim/1", "import": ["a.json"], "definitions": {} }"#,
    );
    let cases = [
        (
            "deep-der",
            spring(&format!("{}x{} = p.v", "der(".repeat(50), ")".repeat(50))),
            "E601",
        ),
        (
            "deep-parens",
            spring(&format!(
                "der(x) = {}p.v{}",
                "(".repeat(5000),
                ")".repeat(5000)
            )),
            "E112",
        ),
        ("multiplying", boom, "E113"),
        ("device", importing("/dev/zero"), "E604"),
    ];
    for (name, text, code) in cases {
        let f = write(&dir, &format!("{name}.json"), &text);
        let out = Command::new("sh")
            .arg("-c")
            .arg("ulimit -v 500000 && exec \"$0\" check \"$1\"")
            .arg(env!("CARGO_BIN_EXE_bondsim"))
            .arg(&f)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{name}: {err}");
        assert!(
            err.contains(&format!("error[{code}]")),
            "{name}: expected {code}:\n{err}"
        );
    }
    // Libraries that import each other are each read once: the model is valid.
    let f = write(&dir, "import-cycle.json", &importing("a.json"));
    let (code, _, err) = bondsim(&["check", &f]);
    assert_eq!(code, 0, "{err}");
}

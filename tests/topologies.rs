//! The `bondsim run` flags that change what runs and what is written: `base`, a variant's
//! removals (N002, E306), `--remove`, several `--variant`, `--sweep`, `--stop`/`--step`/`--rtol`,
//! CSV headers with units, the `.meta.json` beside every table and `--png`; each through the CLI.

mod common;
use common::{bondsim, Scratch};
use serde_json::Value;
use std::path::Path;

/// A mass on a spring and damper with measures, two variants and a target.
const OSC: &str = r#"{
  "format": "bondsim/1",
  "name": "osc",
  "parameters": { "m": "10 g", "k": "1000 N/m", "c": "0.2 N*s/m", "x0": "1 mm" },
  "nodes": { "body": "translational" },
  "components": [
    { "name": "body",   "type": "mass",   "ports": { "p": "body" }, "m": "m" },
    { "name": "spring", "type": "spring", "ports": { "p": "body", "n": "ground" }, "k": "k", "x0": "x0" },
    { "name": "damper", "type": "damper", "ports": { "p": "body", "n": "ground" }, "c": "c" }
  ],
  "variants": { "stiff": { "set": { "k": "2000 N/m" } }, "undamped": { "remove": ["damper"] } },
  "analyses": [
    { "name": "free", "type": "transient", "stop": "0.05 s", "step": "0.5 ms",
      "outputs": ["body.v", "damper.power"],
      "measures": { "v_rms": { "rms": "body.v" }, "P_damp": { "mean": "damper.power" } } },
    { "name": "tune", "type": "target", "analysis": "free", "parameter": "c", "measure": "v_rms",
      "value": "150 mm/s", "bracket": ["0.05 N*s/m", "2 N*s/m"], "variants": ["base", "stiff"] },
    { "name": "k_sweep", "type": "sweep", "analysis": "free",
      "parameters": { "k": ["500 N/m", "1500 N/m"] }, "variants": ["base", "stiff"], "measures": ["v_rms"] },
    { "name": "damp_sweep", "type": "sweep", "analysis": "free",
      "parameters": { "k": ["500 N/m", "1500 N/m"] }, "measures": ["P_damp"] }
  ]
}
"#;

/// [`OSC`] without `damp_sweep`, which needs P_damp: every variant is validated with every
/// study, so without it `undamped` (and `--remove damper`) may drop P_damp.
fn osc_without_damp_sweep() -> String {
    let at = OSC.find(",\n    { \"name\": \"damp_sweep\"").unwrap();
    let end = OSC.rfind("\n  ]\n}").unwrap();
    format!("{}{}", &OSC[..at], &OSC[end..])
}

/// A fresh folder of its own for one test, removed when dropped (kept if the test fails).
fn scratch(name: &str) -> Scratch {
    Scratch::new(&format!("topo-{name}"))
}

/// Writes a model into `dir` and returns its path as the CLI takes it.
fn model(dir: &Path, file: &str, text: &str) -> String {
    let path = dir.join(file);
    std::fs::write(&path, text).unwrap();
    path.display().to_string()
}

fn json(stdout: &str) -> Value {
    serde_json::from_str(stdout).unwrap_or_else(|e| panic!("{e}: {stdout}"))
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn header(csv: &Path) -> String {
    read(csv).lines().next().unwrap().to_string()
}

/// A transient's measure from `run --json`.
fn measure(args: &[&str], name: &str) -> Value {
    let (code, out, err) = bondsim(&[&["run"], args, &["--json"]].concat());
    assert_eq!(code, 0, "{err}");
    json(&out)["measures"][name].clone()
}

#[test]
fn base_names_the_model_as_written() {
    let dir = scratch("base");
    let osc = model(&dir, "osc.json", OSC);
    let (code, out, err) = bondsim(&["run", &osc, "--variant", "base", "--json"]);
    assert_eq!(code, 0, "{err}");
    let with_base = json(&out);
    assert_eq!(with_base["variant"], Value::Null);
    assert_eq!(
        with_base["provenance"]["variants"],
        serde_json::json!(["base"])
    );
    assert_eq!(
        with_base["measures"],
        json(&bondsim(&["run", &osc, "--json"]).1)["measures"]
    );
    // `base` in a sweep's list: the model as written, beside a variant.
    let (code, out, err) = bondsim(&["run", &osc, "--analysis", "k_sweep", "--json"]);
    assert_eq!(code, 0, "{err}");
    let rows = json(&out)["rows"].as_array().unwrap().clone();
    let variants: Vec<&Value> = rows.iter().map(|r| &r["variant"]).collect();
    assert_eq!(
        variants,
        [&Value::Null, &Value::Null, &"stiff".into(), &"stiff".into()]
    );
    assert_eq!(
        rows[1]["measures"]["v_rms"],
        measure(&[&osc, "--set", "k=1500 N/m"], "v_rms")
    );
    let (code, out, _) = bondsim(&["run", &osc, "--analysis", "k_sweep"]);
    assert_eq!(code, 0);
    assert!(out.contains("\n(base)      "), "{out}");
}

#[test]
fn a_variant_may_not_be_called_base() {
    let dir = scratch("e106");
    let bad = OSC.replace("\"stiff\": {", "\"base\": {");
    let file = model(&dir, "bad.json", &bad);
    let (code, _, err) = bondsim(&["check", &file]);
    assert_eq!(code, 1);
    assert!(
        err.contains(
            "error[E106]: a variant may not be called `base`: `base` names the unmodified model"
        ),
        "{err}"
    );
    assert!(err.contains("bad.json:11:17 (variants.base)"), "{err}");
}

#[test]
fn a_removal_leaves_out_what_reads_the_component() {
    let dir = scratch("n002");
    let osc = model(&dir, "osc.json", &osc_without_damp_sweep());
    let (code, out, err) = bondsim(&["run", &osc, "--variant", "undamped", "--json"]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains(&format!(
        "note[N002]: variant `undamped` removes `damper`: output `damper.power` of `free` is left out for it\n --> {osc}:14:29 (analyses[0].outputs[1])"
    )), "{err}");
    assert!(err.contains(&format!(
        "note[N002]: variant `undamped` removes `damper`: measure `P_damp` of `free` is left out for it\n --> {osc}:15:51 (analyses[0].measures.P_damp)"
    )), "{err}");
    let r = json(&out);
    let outputs: Vec<&String> = r["outputs"].as_object().unwrap().keys().collect();
    assert_eq!(outputs, ["body.v"]);
    let measures: Vec<&String> = r["measures"].as_object().unwrap().keys().collect();
    assert_eq!(measures, ["v_rms"]);
}

#[test]
fn a_study_that_needs_a_removed_reader_is_e306() {
    let dir = scratch("e306");
    // A sweep that shows P_damp of a variant without the damper.
    let sweep = OSC.replace(
        "\"measures\": [\"P_damp\"]",
        "\"variants\": [\"base\", \"undamped\"], \"measures\": [\"P_damp\"]",
    );
    let file = model(&dir, "sweep.json", &sweep);
    let (code, _, err) = bondsim(&["check", &file]);
    assert_eq!(code, 1);
    assert!(err.contains(&format!(
        "error[E306]: variant `undamped` removes `damper`, which measure `P_damp` of `free` reads, and `damp_sweep` needs that measure\n --> {file}:15:61 (analyses[0].measures.P_damp)"
    )), "{err}");
    assert!(err.contains("= help: leave variant `undamped` out of `damp_sweep`, or give `damp_sweep` a measure that every variant has"), "{err}");
    // A target that solves for it.
    let target = OSC
        .replace("\"measure\": \"v_rms\"", "\"measure\": \"P_damp\"")
        .replace("\"value\": \"150 mm/s\"", "\"value\": \"5 mW\"")
        .replace(
            "[\"base\", \"stiff\"] },\n    { \"name\": \"k_sweep\"",
            "[\"undamped\"] },\n    { \"name\": \"k_sweep\"",
        );
    let file = model(&dir, "target.json", &target);
    let (code, _, err) = bondsim(&["run", &file, "--analysis", "tune"]);
    assert_eq!(code, 1);
    assert!(err.contains("error[E306]: variant `undamped` removes `damper`, which measure `P_damp` of `free` reads, and `tune` needs that measure"), "{err}");
    // The periodic angle.
    let rot = r#"{ "format": "bondsim/1", "name": "rot",
  "nodes": { "shaft": "rotational" },
  "components": [
    { "name": "drive", "type": "torque_source", "ports": { "p": "shaft" }, "T": "1 mN*m" },
    { "name": "rotor", "type": "inertia", "ports": { "p": "shaft" }, "J": "1e-6 kg*m^2" },
    { "name": "drag", "type": "rotational_damper", "ports": { "p": "shaft" }, "b": "1e-5 N*m*s/rad" } ],
  "variants": { "bare": { "remove": ["rotor"] } },
  "analyses": [ { "name": "spin", "type": "transient", "stop": "2 s", "step": "1 ms",
      "periodic": { "angle": "rotor.phi" }, "measures": { "f": { "frequency": "drag.phi" } } } ] }"#;
    let file = model(&dir, "rot.json", rot);
    let (code, _, err) = bondsim(&["run", &file, "--variant", "bare"]);
    assert_eq!(code, 1);
    assert!(err.contains(&format!(
        "error[E306]: variant `bare` removes `rotor`, which the `periodic` angle of `spin` reads\n --> {file}:9:30 (analyses[0].periodic.angle)"
    )), "{err}");
    assert!(err.contains("= help: `spin` cannot run without `rotor`: keep it in variant `bare`, or run the variant with another analysis"), "{err}");
}

#[test]
fn a_variant_named_for_a_study_is_checked_before_it_runs() {
    // `damp_sweep` runs the base model only; named on the command line, it runs `undamped` too,
    // which drops the P_damp it shows: E306 before any point runs, not a failure of each point.
    let dir = scratch("e306-cli");
    let osc = model(&dir, "osc.json", OSC);
    let (code, out, err) = bondsim(&[
        "run",
        &osc,
        "--analysis",
        "damp_sweep",
        "--variant",
        "base",
        "--variant",
        "undamped",
    ]);
    assert_eq!((code, out.as_str()), (1, ""), "{err}");
    assert!(err.starts_with("note[N002]: variant `undamped` removes `damper`: output `damper.power` of `free` is left out for it"), "{err}");
    assert!(err.contains("error[E306]: variant `undamped` removes `damper`, which measure `P_damp` of `free` reads, and `damp_sweep` needs that measure"), "{err}");
    assert!(!err.contains("warning: sweep"), "{err}");
}

#[test]
fn remove_applies_after_the_variant_and_at_every_point() {
    let dir = scratch("remove");
    let osc = model(&dir, "osc.json", &osc_without_damp_sweep());
    // With the sweep that needs P_damp, --remove damper is E306.
    let with_sweep = model(&dir, "with_sweep.json", OSC);
    let (code, _, err) = bondsim(&["run", &with_sweep, "--remove", "damper"]);
    assert_eq!(code, 1);
    assert!(err.contains("error[E306]: `--remove damper` removes `damper`, which measure `P_damp` of `free` reads, and `damp_sweep` needs that measure\n --> "), "{err}");
    assert!(
        err.contains(
            "= help: `damp_sweep` cannot run without `damper`: keep it, or run another analysis"
        ),
        "{err}"
    );
    let (code, out, err) = bondsim(&["run", &osc, "--remove", "damper", "--json"]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("note[N002]"), "{err}");
    let r = json(&out);
    assert_eq!(
        r["measures"]["v_rms"],
        measure(&[&osc, "--variant", "undamped"], "v_rms")
    );
    assert_eq!(r["measures"]["P_damp"], Value::Null);
    assert_eq!(r["provenance"]["remove"], serde_json::json!(["damper"]));
    // After the variant: `stiff` without its damper.
    assert_eq!(
        measure(&[&osc, "--variant", "stiff", "--remove", "damper"], "v_rms"),
        measure(
            &[&osc, "--set", "k=2000 N/m", "--variant", "undamped"],
            "v_rms"
        )
    );
    // At every point of a sweep.
    let (code, out, err) = bondsim(&[
        "run",
        &osc,
        "--analysis",
        "k_sweep",
        "--remove",
        "damper",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let rows = json(&out)["rows"].clone();
    assert_eq!(
        rows[0]["measures"]["v_rms"],
        measure(
            &[&osc, "--variant", "undamped", "--set", "k=500 N/m"],
            "v_rms"
        )
    );
    assert_ne!(
        rows[0]["measures"]["v_rms"],
        measure(&[&osc, "--set", "k=500 N/m"], "v_rms")
    );
}

#[test]
fn remove_with_a_typo_suggests_the_component() {
    let dir = scratch("remove-typo");
    let osc = model(&dir, "osc.json", OSC);
    let (code, _, err) = bondsim(&["run", &osc, "--remove", "dampr"]);
    assert_eq!(code, 1);
    assert_eq!(
        err,
        "error[E306]: --remove dampr: the model has no component `dampr`\n --> the command line (--remove dampr)\n  = help: did you mean `damper`?\n"
    );
}

/// The polylines of an SVG drawn with more than two points: the curves, not the axes or the
/// legend's swatches.
fn curves(svg: &str) -> usize {
    svg.split("<polyline")
        .skip(1)
        .map(|p| p.split("/>").next().unwrap_or(""))
        .filter(|p| {
            let points = p
                .split("points=\"")
                .nth(1)
                .and_then(|s| s.split('"').next());
            points.is_some_and(|s| s.split_whitespace().count() > 2) && !p.contains("#000000")
        })
        .count()
}

/// Whether a text element of the SVG (a legend entry) reads `label`.
fn has_label(svg: &str, label: &str) -> bool {
    svg.contains(&format!(">\n{label}\n</text>"))
}

/// The `width` and `height` of an SVG's root element.
fn svg_size(svg: &str) -> (u32, u32) {
    let attr = |name: &str| -> u32 {
        let root = &svg[svg.find("<svg").unwrap()..];
        let v = root.split(&format!(" {name}=\"")).nth(1).unwrap();
        v.split('"').next().unwrap().parse().unwrap()
    };
    (attr("width"), attr("height"))
}

#[test]
fn several_variants_overlay_one_plot_per_output() {
    let dir = scratch("overlay");
    let osc = model(&dir, "osc.json", &osc_without_damp_sweep());
    let out_dir = dir.join("out");
    let od = out_dir.display().to_string();
    let (code, out, err) = bondsim(&[
        "run",
        &osc,
        "--variant",
        "base",
        "--variant",
        "undamped",
        "--out",
        &od,
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("osc, variant (base), analysis `free`"),
        "{out}"
    );
    assert!(
        out.contains("osc, variant undamped, analysis `free`"),
        "{out}"
    );
    assert_eq!(
        header(&out_dir.join("outputs_base.csv")),
        "t [s],body.v [m/s],damper.power [W]"
    );
    assert_eq!(
        header(&out_dir.join("outputs_undamped.csv")),
        "t [s],body.v [m/s]"
    );
    let v = read(&out_dir.join("body_v.svg"));
    assert!(has_label(&v, "base") && has_label(&v, "undamped"), "{v}");
    assert_eq!(curves(&v), 2);
    // Only the base has a damper.
    let p = read(&out_dir.join("damper_power.svg"));
    assert_eq!(curves(&p), 1);
    assert!(!has_label(&p, "undamped"));
    // The clipper with and without its springs.
    let out_dir = dir.join("clipper");
    let od = out_dir.display().to_string();
    let (code, _, err) = bondsim(&[
        "run",
        "models/clipper/ch5.json",
        "--variant",
        "springs",
        "--variant",
        "no_springs",
        "--stop",
        "0.05 s",
        "--out",
        &od,
    ]);
    assert_eq!(code, 0, "{err}");
    let svg = read(&out_dir.join("supply_power.svg"));
    assert!(has_label(&svg, "springs") && has_label(&svg, "no_springs"));
    assert_eq!(curves(&svg), 2);
    assert!(err.contains("did not reach periodic steady state"), "{err}");
}

#[test]
fn several_variants_refuse_one_run_flags() {
    let dir = scratch("overlay-flags");
    let osc = model(&dir, "osc.json", OSC);
    let csv = dir.join("x.csv").display().to_string();
    for flags in [["--csv", csv.as_str()], ["--verify", "--json"]] {
        let (code, _, err) = bondsim(
            &[
                &["run", &osc, "--variant", "base", "--variant", "stiff"],
                &flags[..],
            ]
            .concat(),
        );
        assert_eq!(code, 2, "{err}");
        assert!(err.contains("applies to one run; 2 variants were named: use --out DIR for each variant's table and the overlaid plots"), "{err}");
    }
}

#[test]
fn variants_named_replace_a_studys_own() {
    let dir = scratch("study-variants");
    let osc = model(&dir, "osc.json", &osc_without_damp_sweep());
    let (code, out, err) = bondsim(&[
        "run",
        &osc,
        "--analysis",
        "tune",
        "--variant",
        "stiff",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let targets = json(&out)["targets"].as_array().unwrap().clone();
    assert_eq!(targets.len(), 1);
    assert_eq!(targets[0]["variant"], "stiff");
    let (code, out, err) = bondsim(&[
        "run",
        &osc,
        "--analysis",
        "k_sweep",
        "--variant",
        "undamped",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let rows = json(&out)["rows"].as_array().unwrap().clone();
    assert_eq!(rows.len(), 2);
    assert!(rows.iter().all(|r| r["variant"] == "undamped"));
}

fn sweep_rows(args: &[&str]) -> Vec<Value> {
    let (code, out, err) = bondsim(&[&["run"], args, &["--json"]].concat());
    assert_eq!(code, 0, "{err}");
    json(&out)["rows"].as_array().unwrap().clone()
}

fn parameter(rows: &[Value], name: &str) -> Vec<f64> {
    rows.iter()
        .map(|r| r["parameters"][name].as_f64().unwrap())
        .collect()
}

#[test]
fn sweep_flag_ranges_counts_lists_and_grids() {
    let dir = scratch("sweep");
    let osc = model(&dir, "osc.json", OSC);
    let by_step = sweep_rows(&[&osc, "--sweep", "k=500 N/m..1.5 kN/m:500 N/m"]);
    assert_eq!(parameter(&by_step, "k"), [500.0, 1000.0, 1500.0]);
    let by_count = sweep_rows(&[&osc, "--sweep", "k=500 N/m..1500 N/m:3 points"]);
    assert_eq!(parameter(&by_count, "k"), [500.0, 1000.0, 1500.0]);
    let listed = sweep_rows(&[&osc, "--sweep", "k=[500 N/m, 1500 N/m]"]);
    assert_eq!(parameter(&listed, "k"), [500.0, 1500.0]);
    // Two flags: every combination, the last fastest.
    let grid = sweep_rows(&[
        &osc,
        "--sweep",
        "k=[500, 1500]",
        "--sweep",
        "m=[10 g, 20 g]",
    ]);
    assert_eq!(parameter(&grid, "k"), [500.0, 500.0, 1500.0, 1500.0]);
    assert_eq!(parameter(&grid, "m"), [0.01, 0.02, 0.01, 0.02]);
    let (code, out, err) = bondsim(&["run", &osc, "--sweep", "k=[500, 1500]"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.starts_with("osc: sweep `free-sweep`: 2 points"),
        "{out}"
    );
    // Over a target: the target at each point, of the base model unless --variant names others.
    let (code, out, err) = bondsim(&[
        "run",
        &osc,
        "--analysis",
        "tune",
        "--sweep",
        "m=[10 g, 20 g]",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let r = json(&out);
    assert_eq!(r["analysis"]["name"], "tune-sweep");
    let rows = r["rows"].as_array().unwrap();
    assert_eq!(parameter(rows, "m"), [0.01, 0.02]);
    assert!(
        rows.iter()
            .all(|r| r["variant"].is_null() && r["measures"]["c"].as_f64().unwrap() > 0.0),
        "{rows:?}"
    );
    let rows = sweep_rows(&[
        &osc,
        "--analysis",
        "tune",
        "--sweep",
        "m=[10 g, 20 g]",
        "--variant",
        "base",
        "--variant",
        "stiff",
    ]);
    assert_eq!(rows.len(), 4);
    assert_eq!(rows[3]["variant"], "stiff");
    // Over a sweep, and mistakes in the flag.
    let (code, _, err) = bondsim(&["run", &osc, "--analysis", "k_sweep", "--sweep", "m=[10 g]"]);
    assert_eq!(code, 2);
    assert_eq!(err, "error: --sweep sweeps a transient or a target; `k_sweep` is a sweep already: name its inner analysis with --analysis\n");
    let (code, _, err) = bondsim(&["run", &osc, "--sweep", "k=1..2"]);
    assert_eq!(code, 2);
    assert_eq!(
        err,
        "error: --sweep k: `1..2` gives no step: write FROM..TO:STEP or FROM..TO:N points\n"
    );
    let (code, _, err) = bondsim(&["run", &osc, "--sweep", "kk=[1, 2]"]);
    assert_eq!(code, 1);
    assert!(err.starts_with("error[E202]: sweep `free-sweep` varies `kk`, which is not a top-level parameter\n --> the command line (--sweep kk)\n  = help: did you mean `k`?"), "{err}");
}

#[test]
fn a_sweep_point_equals_the_single_run() {
    let dir = scratch("sweep-equals");
    let msd = model(&dir, "msd.json", OSC);
    let rows = sweep_rows(&[
        &msd,
        "--sweep",
        "k=[700 N/m, 1.3 kN/m]",
        "--variant",
        "stiff",
    ]);
    for (row, k) in rows.iter().zip(["700 N/m", "1.3 kN/m"]) {
        let set = format!("k={k}");
        for name in ["v_rms", "P_damp"] {
            // To the last digit.
            assert_eq!(
                row["measures"][name],
                measure(&[&msd, "--variant", "stiff", "--set", &set], name),
                "{name} at {k}"
            );
        }
    }
}

#[test]
fn stop_step_and_rtol_set_the_transient_that_runs() {
    let dir = scratch("settings");
    let osc = model(&dir, "osc.json", OSC);
    let csv = dir.join("short.csv");
    let (code, _, err) = bondsim(&[
        "run",
        &osc,
        "--stop",
        "10 ms",
        "--step",
        "1 ms",
        "--rtol",
        "1e-8",
        "--csv",
        &csv.display().to_string(),
    ]);
    assert_eq!(code, 0, "{err}");
    let text = read(&csv);
    let times: Vec<&str> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap())
        .collect();
    assert_eq!(times.len(), 11);
    assert_eq!(times[10], "0.01");
    let meta = json(&read(&dir.join("short.meta.json")));
    assert_eq!(
        meta["settings_changed"],
        serde_json::json!({ "stop": "10 ms", "step": "1 ms", "rtol": "1e-8" })
    );
    assert_eq!(meta["analysis_settings"]["stop"], 0.01);
    assert_eq!(meta["analysis_settings"]["rtol"], 1e-8);
    // Through a target: the value found is the one the shorter run needs.
    let (code, out, err) = bondsim(&[
        "run",
        &osc,
        "--analysis",
        "tune",
        "--variant",
        "base",
        "--stop",
        "20 ms",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let c = json(&out)["targets"][0]["value"].as_f64().unwrap();
    let set = format!("c={c}");
    let short = measure(&[&osc, "--set", &set, "--stop", "20 ms"], "v_rms")
        .as_f64()
        .unwrap();
    let long = measure(&[&osc, "--set", &set], "v_rms").as_f64().unwrap();
    assert!((short - 0.15).abs() < 1e-6 * 0.15, "{short}");
    assert!((long - 0.15).abs() > 1e-3, "{long}");
    // A unit that is not a time, and an analysis that runs no transient.
    let (code, _, err) = bondsim(&["run", &osc, "--stop", "2 kg"]);
    assert_eq!(code, 1);
    assert!(err.starts_with("error[E203]: `stop` of analysis `free` should be time [s], but `2 kg` is mass [kg]\n --> the command line (--stop 2 kg)"), "{err}");
    let orphan = OSC.replace(
        "\"analysis\": \"free\", \"parameter\"",
        "\"analysis\": \"gone\", \"parameter\"",
    );
    let file = model(&dir, "orphan.json", &orphan);
    let (code, _, err) = bondsim(&["run", &file, "--analysis", "tune", "--step", "1 ms"]);
    assert_eq!(code, 2);
    assert_eq!(
        err,
        "error: --step sets a transient's `step`; `tune` runs no transient\n"
    );
}

#[test]
fn csv_headers_carry_units_unless_plain() {
    let dir = scratch("headers");
    let osc = model(&dir, "osc.json", OSC);
    let out_dir = dir.join("out");
    let od = out_dir.display().to_string();
    for (analysis, file, units, plain) in [
        (
            "free",
            "outputs.csv",
            "t [s],body.v [m/s],damper.power [W]",
            "t,body.v,damper.power",
        ),
        (
            "k_sweep",
            "k_sweep.csv",
            "variant,k [N/m],v_rms [m/s]",
            "variant,k,v_rms",
        ),
        (
            "tune",
            "tune.csv",
            "variant,iteration,parameter [N*s/m],measure [m/s]",
            "variant,iteration,parameter,measure",
        ),
    ] {
        let (code, _, err) = bondsim(&["run", &osc, "--analysis", analysis, "--out", &od]);
        assert_eq!(code, 0, "{err}");
        assert_eq!(header(&out_dir.join(file)), units);
        let (code, _, err) = bondsim(&[
            "run",
            &osc,
            "--analysis",
            analysis,
            "--out",
            &od,
            "--plain-header",
        ]);
        assert_eq!(code, 0, "{err}");
        assert_eq!(header(&out_dir.join(file)), plain);
    }
}

#[test]
fn every_table_has_its_metadata_beside_it() {
    let dir = scratch("meta");
    let osc = model(&dir, "osc.json", &osc_without_damp_sweep());
    let out_dir = dir.join("out");
    let od = out_dir.display().to_string();
    let (code, out, err) = bondsim(&[
        "run",
        &osc,
        "--variant",
        "stiff",
        "--set",
        "m=12 g",
        "--remove",
        "damper",
        "--sweep",
        "k=[500 N/m, 1 kN/m]",
        "--stop",
        "20 ms",
        "--out",
        &od,
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let meta = json(&read(&out_dir.join("free-sweep.meta.json")));
    let sha = bondsim::output::metadata::sha256_hex(&std::fs::read(&osc).unwrap());
    let expected = serde_json::json!({
        "bondsim": env!("CARGO_PKG_VERSION"),
        "model_file": osc,
        "model_sha256": sha,
        "model_name": "osc",
        "analysis": "free-sweep",
        "variants": ["stiff"],
        "set": { "m": "12 g" },
        "remove": ["damper"],
        "sweep": ["k=[500 N/m, 1 kN/m]"],
        "settings_changed": { "stop": "20 ms" },
        "analysis_settings": { "name": "free-sweep", "type": "sweep", "runs": "free",
                               "parameters": [{ "name": "k", "values": [500.0, 1000.0] }] },
        "columns": [
            { "name": "variant", "unit": "" },
            { "name": "k", "unit": "N/m" },
            { "name": "v_rms", "unit": "m/s" },
        ],
    });
    assert_eq!(meta, expected);
    // The --json report carries the same record, less what belongs to one table.
    let mut record = expected.clone();
    let o = record.as_object_mut().unwrap();
    o.remove("analysis_settings");
    o.remove("columns");
    assert_eq!(json(&out)["provenance"], record);
    // A transient's CSV, named by --csv.
    let csv = dir.join("run.csv");
    let (code, _, err) = bondsim(&["run", &osc, "--csv", &csv.display().to_string()]);
    assert_eq!(code, 0, "{err}");
    let meta = json(&read(&dir.join("run.meta.json")));
    assert_eq!(meta["model_sha256"], sha.as_str());
    assert_eq!(meta["variants"], serde_json::json!(["base"]));
    assert_eq!(meta["analysis_settings"]["type"], "transient");
    assert_eq!(
        meta["columns"][2],
        serde_json::json!({ "name": "damper.power", "unit": "W" })
    );
}

/// Checks a PNG against the SVG it was drawn from: same size, and a picture on it.
fn assert_png_of(svg: &Path) {
    let png = svg.with_extension("png");
    let bytes = std::fs::read(&png).unwrap_or_else(|e| panic!("{}: {e}", png.display()));
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(&bytes[12..16], b"IHDR");
    let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
    assert_eq!((w, h), svg_size(&read(svg)), "{}", png.display());
    let image = resvg::tiny_skia::Pixmap::decode_png(&bytes).unwrap();
    let drawn = image
        .pixels()
        .iter()
        .filter(|p| (p.red(), p.green(), p.blue()) != (255, 255, 255))
        .count();
    assert!(drawn > 1000, "{}: {drawn} pixels drawn", png.display());
}

#[test]
fn png_beside_every_svg() {
    let dir = scratch("png");
    let osc = model(&dir, "osc.json", OSC);
    let out_dir = dir.join("out");
    let od = out_dir.display().to_string();
    let (code, _, err) = bondsim(&[
        "run",
        &osc,
        "--variant",
        "base",
        "--variant",
        "stiff",
        "--out",
        &od,
        "--png",
    ]);
    assert_eq!(code, 0, "{err}");
    for svg in ["body_v.svg", "damper_power.svg"] {
        assert_png_of(&out_dir.join(svg));
    }
    // The curves are drawn in colour (the first series' blue), not only axes and text.
    let image =
        resvg::tiny_skia::Pixmap::decode_png(&std::fs::read(out_dir.join("body_v.png")).unwrap())
            .unwrap();
    assert!(image
        .pixels()
        .iter()
        .any(|p| p.red() < 80 && p.blue() > 150));
    let (code, _, err) = bondsim(&["run", &osc, "--analysis", "k_sweep", "--out", &od, "--png"]);
    assert_eq!(code, 0, "{err}");
    assert_png_of(&out_dir.join("k_sweep_v_rms.svg"));
    assert_png_of(&out_dir.join("k_sweep_v_rms_saving.svg"));
    let (code, _, err) = bondsim(&["run", &osc, "--png"]);
    assert_eq!(code, 2);
    assert_eq!(
        err,
        "error: --png writes PNG files beside the SVG plots of --out DIR; give --out DIR\n"
    );
    // draw: beside the --svg file, never with `--svg -`.
    let svg = dir.join("circuit.svg");
    let (code, _, err) = bondsim(&[
        "draw",
        "models/msd.json",
        "--svg",
        &svg.display().to_string(),
        "--png",
    ]);
    assert_eq!(code, 0, "{err}");
    assert_png_of(&svg);
    let (code, out, err) = bondsim(&["draw", "models/msd.json", "--svg", "-", "--png"]);
    assert_eq!((code, out.as_str()), (2, ""));
    assert_eq!(
        err,
        "error: --png writes a file beside the SVG; with `--svg -` there is none\n"
    );
}

//! `bondsim diff`: the clipper against its `no_springs` variant, and two files that differ in
//! one spring. The reports are golden; the results are checked against single runs; the
//! drawings are rendered to PNG and looked at for their marks.

mod common;
use common::{bondsim, Scratch};
use std::path::PathBuf;

const CLIPPER: &str = "models/clipper/ch5.json";
const STIFF: &str = "tests/data/clipper-stiff-spring.json";

/// A folder for `--out` that does not exist yet (`diff` makes it), in a scratch folder that
/// goes with it when dropped: (the scratch folder, the `--out` folder).
fn out_dir(name: &str) -> (Scratch, PathBuf) {
    let scratch = Scratch::new(&format!("diff-{name}"));
    let d = scratch.join("out");
    (scratch, d)
}

#[test]
fn a_variant_that_removes_the_springs() {
    let (code, stdout, stderr) = bondsim(&["diff", CLIPPER, "--variant", "no_springs"]);
    assert_eq!(code, 0, "{stderr}");
    insta::assert_snapshot!("clipper-no-springs", stdout);
    // Markdown: the same sections, as tables.
    let (code, md, _) = bondsim(&["diff", CLIPPER, "--variant", "no_springs", "--markdown"]);
    assert_eq!(code, 0);
    for section in [
        "# `base` against `no_springs`",
        "## network as written",
        "| removed | springs | spring [p=cut n=ground] |",
        "## compiled system",
        "| states | 4 | 3 |",
    ] {
        assert!(md.contains(section), "{section} missing in\n{md}");
    }
}

#[test]
fn two_files_that_differ_in_one_spring() {
    let (code, stdout, stderr) = bondsim(&["diff", CLIPPER, STIFF]);
    assert_eq!(code, 0, "{stderr}");
    insta::assert_snapshot!("clipper-stiff-spring", stdout);
    let (_, json, _) = bondsim(&["diff", CLIPPER, STIFF, "--json"]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let changes = v["structure"]["parameters"].as_array().unwrap();
    assert_eq!(changes.len(), 1, "{json}");
    assert_eq!(changes[0]["component"], "springs");
    assert_eq!(changes[0]["name"], "k");
    // k = m*(2*pi*100 Hz)^2 with m = 3 g, against 2 kN/m.
    let k = 0.003 * (2.0 * std::f64::consts::PI * 100.0f64).powi(2);
    let change = changes[0]["change"].as_f64().unwrap();
    assert!((change - (2000.0 - k) / k).abs() < 1e-12, "{change}");
    assert!(v["structure"]["added"].as_array().unwrap().is_empty());
    assert_eq!(v["compiled"][0]["states"], v["compiled"][1]["states"]);
}

/// The measures side by side are those of `bondsim run --audit` of each side (the audit's
/// integrals join IDA's error control, so a run with them takes other steps than one without),
/// and the audit's components each side's power: the change is (b - a)/|a|.
#[test]
fn results_are_the_single_runs_side_by_side() {
    let (code, json, stderr) = bondsim(&[
        "diff",
        CLIPPER,
        "--variant",
        "no_springs",
        "--analysis",
        "steady",
        "--audit",
        "--json",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let run = |variant: &str| -> serde_json::Value {
        let (code, out, err) = bondsim(&[
            "run",
            CLIPPER,
            "--analysis",
            "steady",
            "--variant",
            variant,
            "--audit",
            "--json",
        ]);
        assert_eq!(code, 0, "{err}");
        serde_json::from_str(&out).unwrap()
    };
    let (a, b) = (run("base"), run("no_springs"));
    let measures = v["results"]["measures"].as_array().unwrap();
    assert_eq!(measures.len(), 6);
    for m in measures {
        let name = m["name"].as_str().unwrap();
        let (x, y) = (
            a["measures"][name].as_f64().unwrap(),
            b["measures"][name].as_f64().unwrap(),
        );
        assert_eq!(m["a"].as_f64().unwrap(), x, "{name}");
        assert_eq!(m["b"].as_f64().unwrap(), y, "{name}");
        let pct = m["change_percent"].as_f64().unwrap();
        assert!((pct - 100.0 * (y - x) / x.abs()).abs() < 1e-9, "{name}");
    }
    // The springs save power: the thesis's point, about 7 % here.
    let p = measures.iter().find(|m| m["name"] == "P").unwrap();
    let pct = p["change_percent"].as_f64().unwrap();
    assert!(pct > 3.0 && pct < 12.0, "{pct}");
    // The audit: the removed spring is on the first side only, and the supplied power on each
    // side is what the components take (balance of each audit).
    let lines = v["results"]["audit"].as_array().unwrap();
    let springs = lines.iter().find(|l| l["component"] == "springs").unwrap();
    assert!(springs["b"].is_null());
    let supplied = v["results"]["supplied"].as_array().unwrap();
    assert!((supplied[0].as_f64().unwrap() - a["measures"]["P"].as_f64().unwrap()).abs() < 1e-6);
}

fn png_size(png: &[u8]) -> (u32, u32) {
    assert_eq!(&png[1..4], b"PNG");
    (
        u32::from_be_bytes(png[16..20].try_into().unwrap()),
        u32::from_be_bytes(png[20..24].try_into().unwrap()),
    )
}

fn svg_size(svg: &str) -> (u32, u32) {
    let attr = |name: &str| -> u32 {
        let at = svg.find(&format!(" {name}=\"")).unwrap() + name.len() + 3;
        let end = svg[at..].find('"').unwrap();
        svg[at..at + end].parse::<f64>().unwrap().ceil() as u32
    };
    (attr("width"), attr("height"))
}

/// How many pixels are within a small distance of the colour `#rrggbb`.
fn pixels_of(png: &[u8], hex: &str) -> usize {
    let c = |i: usize| u8::from_str_radix(&hex[1 + 2 * i..3 + 2 * i], 16).unwrap() as i32;
    let (r, g, b) = (c(0), c(1), c(2));
    let image = resvg::tiny_skia::Pixmap::decode_png(png).unwrap();
    image
        .pixels()
        .iter()
        .filter(|p| {
            (p.red() as i32 - r).abs() < 24
                && (p.green() as i32 - g).abs() < 24
                && (p.blue() as i32 - b).abs() < 24
        })
        .count()
}

#[test]
fn drawings_mark_what_differs_and_render() {
    let (_scratch, dir) = out_dir("variant");
    let (code, _, stderr) = bondsim(&[
        "diff",
        CLIPPER,
        "--variant",
        "no_springs",
        "--analysis",
        "steady",
        "--out",
        dir.to_str().unwrap(),
        "--png",
    ]);
    assert_eq!(code, 0, "{stderr}");
    for side in ["a", "b"] {
        let svg = std::fs::read_to_string(dir.join(format!("{side}.svg"))).unwrap();
        let png = std::fs::read(dir.join(format!("{side}.png"))).unwrap();
        assert_eq!(png_size(&png), svg_size(&svg), "{side}");
        assert!(png.len() > 10_000, "{side}: {} bytes", png.len());
    }
    // The first circuit shows the removed springs, dashed and grey.
    let a = std::fs::read_to_string(dir.join("a.svg")).unwrap();
    assert!(a.contains("stroke-dasharray"), "no dashed element");
    assert!(pixels_of(&std::fs::read(dir.join("a.png")).unwrap(), "#9a9a9a") > 50);
    // One overlay per output, both sides on it.
    let overlay = std::fs::read_to_string(dir.join("cutter_v.svg")).unwrap();
    // plotters writes each text on a line of its own: the legend's entries.
    for label in ["base", "no_springs"] {
        assert!(overlay.lines().any(|l| l.trim() == label), "{label}");
    }
    assert!(std::fs::read_to_string(dir.join("diff.md"))
        .unwrap()
        .contains("## results of `steady`"));

    let (_scratch, dir) = out_dir("files");
    let (code, _, stderr) = bondsim(&[
        "diff",
        CLIPPER,
        STIFF,
        "--out",
        dir.to_str().unwrap(),
        "--png",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let b = std::fs::read_to_string(dir.join("b.svg")).unwrap();
    assert!(
        b.contains("k: 1.184353 kN/m (k) -&gt; 2 kN/m")
            || b.contains("k: 1.184353 kN/m (k) -> 2 kN/m"),
        "{b}"
    );
    // The changed spring in orange on both pictures.
    for side in ["a", "b"] {
        let png = std::fs::read(dir.join(format!("{side}.png"))).unwrap();
        assert!(pixels_of(&png, "#d35400") > 50, "{side}");
    }
}

#[test]
fn usage_mistakes_are_errors() {
    for (args, says) in [
        (vec!["diff", CLIPPER], "name a second file"),
        (
            vec!["diff", CLIPPER, "--variant", "base"],
            "both sides are `base`",
        ),
        (
            vec!["diff", CLIPPER, "--variant", "no_springs", "--audit"],
            "--audit compares the power of one run",
        ),
        (
            vec!["diff", CLIPPER, "--variant", "no_springs", "--png"],
            "give --out DIR",
        ),
        (
            vec![
                "diff",
                CLIPPER,
                "--variant",
                "a",
                "--variant",
                "b",
                "--variant",
                "c",
            ],
            "at most two --variant",
        ),
        (
            vec![
                "diff",
                CLIPPER,
                "--variant",
                "no_springs",
                "--markdown",
                "--json",
            ],
            "give one",
        ),
    ] {
        let (code, _, stderr) = bondsim(&args);
        assert_eq!(code, 2, "{args:?}: {stderr}");
        assert!(stderr.contains(says), "{args:?}: {stderr}");
    }
    let (code, _, stderr) = bondsim(&[
        "diff",
        CLIPPER,
        "--variant",
        "no_springs",
        "--analysis",
        "sweep_Tc",
    ]);
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("diff compares one run"), "{stderr}");
    let (code, _, stderr) = bondsim(&["diff", CLIPPER, "--variant", "sprngs"]);
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("no variant `sprngs`"), "{stderr}");
}

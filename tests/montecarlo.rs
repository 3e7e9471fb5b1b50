//! Monte Carlo studies and sharded studies: each sample is the run with its values, a sharded
//! study merges into the whole run's files byte for byte, and `merge` refuses parts that do not
//! make one whole.

mod common;
use common::{bondsim, Scratch};
use std::path::Path;

const MODEL: &str = "models/msd-tolerance.json";

/// A fresh folder of its own for one test, removed when dropped (kept if the test fails).
fn fresh_dir(name: &str) -> Scratch {
    Scratch::new(&format!("mc-{name}"))
}

fn ok(args: &[&str]) -> String {
    let (code, stdout, stderr) = bondsim(args);
    assert_eq!(code, 0, "bondsim {args:?}\n{stdout}\n{stderr}");
    stdout
}

/// The rows of a table (header skipped), as numbers after the variant.
fn rows(path: &Path) -> Vec<Vec<f64>> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').skip(1).map(|c| c.parse().unwrap()).collect())
        .collect()
}

#[test]
fn every_sample_is_the_run_with_its_values_and_obeys_the_physics() {
    let dir = fresh_dir("samples");
    let d = dir.to_str().unwrap();
    ok(&["run", MODEL, "--analysis", "spread", "--out", d]);
    let table = rows(&dir.join("spread.csv"));
    assert_eq!(table.len(), 200);
    // Released from rest at x0 = 1 mm: the largest spring force is k * x0, at t = 0.
    for r in &table {
        let (m, k, c, f_peak) = (r[0], r[1], r[2], r[3]);
        assert!((f_peak - k * 1e-3).abs() <= 1e-12 * f_peak, "{r:?}");
        assert!(
            (950.0..=1050.0).contains(&k),
            "k is uniform on 950..1050 N/m: {k}"
        );
        assert!((m - 0.01).abs() < 0.01 * 0.05 * 2.0, "m within 6 sd: {m}");
        assert!(c > 0.0, "a lognormal is positive: {c}");
    }
    // Each row is exactly what `bondsim run --set` gives with its values.
    for r in table.iter().take(3) {
        let sets = [
            format!("m={:e} kg", r[0]),
            format!("k={:e} kg*s^-2", r[1]),
            format!("c={:e} kg*s^-1", r[2]),
        ];
        let mut args = vec!["run", MODEL, "--analysis", "free", "--json"];
        for s in &sets {
            args.extend(["--set", s.as_str()]);
        }
        let v: serde_json::Value = serde_json::from_str(&ok(&args)).unwrap();
        let measure = |name: &str| {
            v["measures"][name]
                .as_f64()
                .unwrap_or_else(|| panic!("no measure {name} in {v}"))
        };
        assert_eq!(measure("f_peak"), r[3]);
        assert_eq!(measure("v_rms"), r[4]);
    }
    // The summary is the table's: the median of f_peak is the middle of its sorted column.
    let summary = std::fs::read_to_string(dir.join("spread_summary.csv")).unwrap();
    let line = summary
        .lines()
        .find(|l| l.starts_with("base,f_peak,"))
        .unwrap();
    let cells: Vec<&str> = line.split(',').collect();
    let mut column: Vec<f64> = table.iter().map(|r| r[3]).collect();
    column.sort_by(f64::total_cmp);
    let median = (column[99] + column[100]) / 2.0;
    let header: Vec<&str> = summary.lines().next().unwrap().split(',').collect();
    let at = header.iter().position(|h| *h == "q50").unwrap();
    assert!((cells[at].parse::<f64>().unwrap() - median).abs() <= 1e-15 * median);
    assert!(dir.join("spread_f_peak_histogram.svg").exists());
}

/// Every file a whole run writes, read for comparison.
fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| !p.file_name().unwrap().to_string_lossy().contains("_part-"))
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                std::fs::read(&p).unwrap(),
            )
        })
        .collect();
    out.sort();
    out
}

#[test]
fn a_sharded_monte_carlo_study_merges_into_the_whole_run_byte_for_byte() {
    let whole = fresh_dir("whole");
    let parts = fresh_dir("parts");
    ok(&[
        "run",
        MODEL,
        "--analysis",
        "spread",
        "--out",
        whole.to_str().unwrap(),
    ]);
    for i in 1..=3 {
        let shard = format!("{i}/3");
        ok(&[
            "run",
            MODEL,
            "--analysis",
            "spread",
            "--shard",
            &shard,
            "--out",
            parts.to_str().unwrap(),
        ]);
    }
    let said = ok(&["merge", parts.to_str().unwrap()]);
    assert!(
        said.contains("study `spread`: 3 parts, 200 rows joined"),
        "{said}"
    );
    let (a, b) = (files(&whole), files(&parts));
    assert_eq!(
        a.iter().map(|f| &f.0).collect::<Vec<_>>(),
        b.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    for (x, y) in a.iter().zip(&b) {
        assert!(
            x.1 == y.1,
            "{} differs between the whole run and the merge",
            x.0
        );
    }
}

#[test]
fn a_sharded_warm_started_sweep_merges_into_the_whole_table() {
    // Three chains (one per k) over two values of c, in 4 parts: one part is empty, and the
    // others keep each chain whole, so every point is computed as in the whole run.
    let args = |out: &str| -> Vec<String> {
        [
            "run",
            "models/msd.json",
            "--sweep",
            "k=[900 N/m, 1000 N/m, 1100 N/m]",
            "--sweep",
            "c=[0.1 N*s/m, 0.2 N*s/m]",
            "--out",
            out,
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    };
    let whole = fresh_dir("sweep-whole");
    let parts = fresh_dir("sweep-parts");
    let w: Vec<String> = args(whole.to_str().unwrap());
    ok(&w.iter().map(String::as_str).collect::<Vec<_>>());
    for i in 1..=4 {
        let mut a = args(parts.to_str().unwrap());
        a.extend(["--shard".to_string(), format!("{i}/4")]);
        ok(&a.iter().map(String::as_str).collect::<Vec<_>>());
    }
    ok(&["merge", parts.to_str().unwrap()]);
    let table = |d: &Path| {
        let name = std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .find(|n| n.ends_with(".csv") && !n.contains("_part-"))
            .unwrap();
        (name.clone(), std::fs::read(d.join(&name)).unwrap())
    };
    let (a, b) = (table(&whole), table(&parts));
    assert_eq!(a.0, b.0);
    assert!(a.1 == b.1, "the merged table differs from the whole run's");
    assert_eq!(
        String::from_utf8_lossy(&a.1).lines().count(),
        7,
        "a header and 6 points"
    );
}

#[test]
fn merge_refuses_parts_that_do_not_make_one_whole() {
    let parts = fresh_dir("refused");
    let p = parts.to_str().unwrap();
    for i in [1, 3] {
        let shard = format!("{i}/3");
        ok(&[
            "run",
            MODEL,
            "--analysis",
            "spread",
            "--shard",
            &shard,
            "--out",
            p,
        ]);
    }
    let (code, _, stderr) = bondsim(&["merge", p]);
    assert_eq!(code, 2);
    assert!(stderr.contains("part 2 is missing"), "{stderr}");
    assert!(
        !parts.join("spread.csv").exists(),
        "nothing is written for an incomplete set"
    );

    // Part 2 of another seed: another run, refused.
    let text = std::fs::read_to_string(MODEL)
        .unwrap()
        .replace("\"seed\": 1", "\"seed\": 2");
    let other = parts.join("other.json");
    std::fs::write(&other, text).unwrap();
    ok(&[
        "run",
        other.to_str().unwrap(),
        "--analysis",
        "spread",
        "--shard",
        "2/3",
        "--out",
        p,
    ]);
    let (code, _, stderr) = bondsim(&["merge", p]);
    assert_eq!(code, 2);
    assert!(
        stderr.contains("part 2 of study `spread` was run differently"),
        "{stderr}"
    );

    // A part cut short (a killed job's leftover written by hand): refused by its row count.
    ok(&[
        "run",
        MODEL,
        "--analysis",
        "spread",
        "--shard",
        "2/3",
        "--out",
        p,
    ]);
    let part = parts.join("spread_part-3-of-3.csv");
    let text = std::fs::read_to_string(&part).unwrap();
    let cut: String = text.lines().take(10).map(|l| format!("{l}\n")).collect();
    std::fs::write(&part, cut).unwrap();
    let (code, _, stderr) = bondsim(&["merge", p]);
    assert_eq!(code, 2);
    assert!(stderr.contains("the part is cut short"), "{stderr}");
}

#[test]
fn shard_flags_that_do_not_apply_are_errors() {
    let (code, _, stderr) = bondsim(&["run", MODEL, "--analysis", "spread", "--shard", "1/2"]);
    assert_eq!(code, 2);
    assert!(stderr.contains("give --out DIR"), "{stderr}");
    let (code, _, stderr) = bondsim(&[
        "run",
        MODEL,
        "--analysis",
        "free",
        "--shard",
        "1/2",
        "--out",
        "/tmp",
    ]);
    assert_eq!(code, 2);
    assert!(
        stderr.contains("--shard splits a sweep or a Monte Carlo study; `free` is a transient"),
        "{stderr}"
    );
    for bad in ["0/2", "3/2", "1", "a/b"] {
        let (code, _, stderr) = bondsim(&[
            "run",
            MODEL,
            "--analysis",
            "spread",
            "--shard",
            bad,
            "--out",
            "/tmp",
        ]);
        assert_eq!(code, 2, "{bad}");
        assert!(
            stderr.contains("expected I/N, part I of N counted from 1"),
            "{bad}: {stderr}"
        );
    }
    let (code, _, stderr) = bondsim(&["run", MODEL, "--analysis", "spread", "--set", "k=1 kN/m"]);
    assert_eq!(code, 2);
    assert!(
        stderr.contains("Monte Carlo study `spread` varies"),
        "{stderr}"
    );
}

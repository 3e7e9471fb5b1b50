//! Every model in `models/msl/` against the Modelica Association's reference trajectory of the
//! example it translates (`tests/data/msl/`), by the rule the project is judged by: on the
//! reference's grid, each signal within 1e-3 of its range (max - min over the compared rows),
//! the engine's samples interpolated linearly onto the reference times. The models run at
//! default solver settings, with each element's own defaults.

use bondsim::analysis::transient::{self, Settings};
use std::path::Path;

/// The reference's columns by name, and its rows.
fn read_reference(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(|h| h.trim_matches('"').to_string())
        .collect();
    let rows = lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

/// `values` at time `t`, linear between the samples at `times` (sorted).
fn interpolate(times: &[f64], values: &[f64], t: f64) -> f64 {
    let k = times.partition_point(|&x| x < t);
    if k == 0 {
        return values[0];
    }
    if k >= times.len() {
        return values[times.len() - 1];
    }
    let (t0, t1) = (times[k - 1], times[k]);
    if t1 == t0 {
        return values[k];
    }
    values[k - 1] + (values[k] - values[k - 1]) * (t - t0) / (t1 - t0)
}

/// The worst error of each reference signal, as a fraction of its range.
fn errors_against_reference(model: &Path, reference: &Path) -> Vec<(String, f64)> {
    let source = std::fs::read_to_string(model).unwrap();
    let text = bondsim::ModelText {
        text: &source,
        dir: model.parent(),
        edits: None,
        read: None,
    };
    let c = bondsim::compile_source(text, None, &[]);
    let shown = model.display().to_string();
    assert!(
        !c.report.has_errors(),
        "{shown}: {}",
        c.report.render(&shown, &source)
    );
    let p = c.prepared.unwrap();
    let analysis = p
        .model
        .analyses
        .iter()
        .find(|a| a.name == "reference")
        .unwrap_or_else(|| panic!("{shown} has no analysis `reference`"));
    let (header, rows) = read_reference(reference);
    let signals: Vec<String> = header[1..].to_vec();
    let s = Settings::of(analysis);
    let o = transient::run(&p, &s, &signals, &[], &mut |_| {}).unwrap();
    assert!(o.failure.is_none(), "{shown}: {:?}", o.failure);
    let mut out = Vec::new();
    for (k, name) in signals.iter().enumerate() {
        let column = o
            .columns
            .iter()
            .position(|c| c == name)
            .unwrap_or_else(|| panic!("{shown} does not output `{name}`"));
        let sim: Vec<f64> = o.rows.iter().map(|r| r[column]).collect();
        let reference: Vec<f64> = rows.iter().map(|r| r[k + 1]).collect();
        let hi = reference.iter().fold(f64::NEG_INFINITY, |m, x| m.max(*x));
        let lo = reference.iter().fold(f64::INFINITY, |m, x| m.min(*x));
        let range = if hi > lo {
            hi - lo
        } else {
            hi.abs().max(lo.abs()).max(f64::MIN_POSITIVE)
        };
        let worst = rows.iter().fold(0.0f64, |m, r| {
            m.max((interpolate(&o.times, &sim, r[0]) - r[k + 1]).abs())
        });
        out.push((name.clone(), worst / range));
    }
    out
}

#[test]
fn every_modelica_example_matches_its_reference_within_1e_3_of_range_at_default_settings() {
    let mut models: Vec<_> = std::fs::read_dir("models/msl")
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    models.sort();
    assert!(models.len() >= 8, "{models:?}");
    let mut failures = Vec::new();
    for model in &models {
        let text = std::fs::read_to_string(model).unwrap();
        // Default settings: no analysis of these models tunes the solver.
        for key in ["\"rtol\"", "\"atol\"", "\"max_step\""] {
            assert!(!text.contains(key), "{} sets {key}", model.display());
        }
        let stem = model.file_stem().unwrap().to_string_lossy().to_string();
        let reference = Path::new("tests/data/msl").join(format!("{stem}.csv"));
        assert!(reference.exists(), "{} has no reference", model.display());
        for (signal, error) in errors_against_reference(model, &reference) {
            eprintln!("{stem:28} {signal:24} {error:.3e} of range");
            if error.is_nan() || error > 1e-3 {
                failures.push(format!("{stem} {signal}: {error:e} of range"));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

//! `bondsim run --verify`: how far a transient's numbers are from what a tighter run gives.
//!
//! Contract: reruns the analysis with `rtol` and `atol` 10 times tighter (a periodic analysis's
//! `periodic.rtol` too), and, when the model has frictions on the smoothed law, once more with
//! every one of them on the stick-slip law (the model error of smoothing, which no tolerance
//! shows). Reports per output the largest change of its samples as a fraction of its range, and
//! per measure its relative change; a change above the analysis's accuracy (its `periodic.rtol`
//! for a periodic analysis, else 1e-3 of the range) is a warning that names the output. Periodic
//! runs compare measures only: their samples start wherever each run's cycle starts.

use bondsim::analysis::transient::{self, Outcome, Settings};
use bondsim::analysis::Prepared;
use bondsim::validate::Analysis;

/// What one comparison found.
pub struct Check {
    /// "tolerance" or "friction law".
    pub what: &'static str,
    pub how: String,
    /// (output, largest change / range of the output).
    pub outputs: Vec<(String, f64)>,
    /// (measure, relative change).
    pub measures: Vec<(String, f64)>,
    pub failure: Option<String>,
}

/// The accuracy the analysis states: what a change is measured against.
pub fn accuracy(a: &Analysis) -> f64 {
    a.periodic.as_ref().map(|p| p.rtol).unwrap_or(1e-3)
}

pub fn verify(
    p: &Prepared,
    analysis: &Analysis,
    settings: &Settings,
    first: &Outcome,
    source: bondsim::ModelText<'_>,
    variant: Option<&str>,
    sets: &[(String, String)],
) -> Vec<Check> {
    let mut checks = Vec::new();
    let mut tight = settings.clone();
    tight.rtol /= 10.0;
    tight.atol /= 10.0;
    let mut tighter = analysis.clone();
    if let Some(per) = tighter.periodic.as_mut() {
        per.rtol /= 10.0;
    }
    let how = format!(
        "rtol {:e} and atol {:e}{}",
        tight.rtol,
        tight.atol,
        if analysis.periodic.is_some() {
            ", periodic.rtol / 10"
        } else {
            ""
        }
    );
    checks.push(compare(
        "tolerance",
        how,
        first,
        transient::run_analysis(p, &tighter, &tight, true, &mut |_| {}),
        analysis.periodic.is_some(),
    ));
    let smoothed = smoothed_frictions(source.text);
    if !smoothed.is_empty() {
        let hybrid_source = with_stick_slip(source.text);
        let compiled = bondsim::compile_source(
            bondsim::ModelText {
                text: &hybrid_source,
                dir: source.dir,
                edits: source.edits,
                read: None,
            },
            variant,
            sets,
        );
        let result = match compiled.prepared {
            Some(q) => match q.model.analyses.iter().find(|a| a.name == analysis.name) {
                Some(a) => transient::run_analysis(&q, a, settings, true, &mut |_| {}),
                None => Err("the analysis is missing from the rebuilt model".into()),
            },
            None => Err("the model with the stick-slip law does not build".into()),
        };
        checks.push(compare(
            "friction law",
            format!("{} on law \"hybrid\"", smoothed.join(", ")),
            first,
            result,
            analysis.periodic.is_some(),
        ));
    }
    checks
}

fn compare(
    what: &'static str,
    how: String,
    first: &Outcome,
    second: Result<Outcome, String>,
    periodic: bool,
) -> Check {
    let mut check = Check {
        what,
        how,
        outputs: Vec::new(),
        measures: Vec::new(),
        failure: None,
    };
    let second = match second {
        Ok(o) => o,
        Err(e) => {
            check.failure = Some(e);
            return check;
        }
    };
    if let Some(f) = &second.failure {
        check.failure = Some(f.to_string());
    }
    for (a, b) in first.measures.iter().zip(&second.measures) {
        let change = ((a.value - b.value) / a.value.abs().max(f64::MIN_POSITIVE)).abs();
        check.measures.push((a.name.clone(), change));
    }
    if !periodic {
        for (c, name) in first.columns.iter().enumerate() {
            let column = |o: &Outcome| o.rows.iter().map(|r| r[c]).collect::<Vec<f64>>();
            let (x, y) = (column(first), column(&second));
            let lo = x.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let range = if hi > lo {
                hi - lo
            } else {
                hi.abs().max(lo.abs()).max(f64::MIN_POSITIVE)
            };
            // Same sample times when both runs completed; the shorter one bounds the comparison.
            let worst = x
                .iter()
                .zip(&y)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0f64, |m, d| if d.is_nan() { f64::NAN } else { m.max(d) });
            check.outputs.push((name.clone(), worst / range));
        }
    }
    check
}

/// The names of the frictions on `law: "smooth"`, read from the model's JSON.
fn smoothed_frictions(source: &str) -> Vec<String> {
    let Ok(v) = serde_json::from_str::<serde_json::Value>(source) else {
        return Vec::new();
    };
    v["components"]
        .as_array()
        .into_iter()
        .flatten()
        .filter(|c| c["law"].as_str() == Some("smooth"))
        .filter_map(|c| c["name"].as_str().map(|n| format!("`{n}`")))
        .collect()
}

/// The model with every smoothed friction on the stick-slip law (its smoothing velocity removed).
fn with_stick_slip(source: &str) -> String {
    let Ok(mut v) = serde_json::from_str::<serde_json::Value>(source) else {
        return source.to_string();
    };
    if let Some(list) = v["components"].as_array_mut() {
        for c in list {
            if c["law"].as_str() == Some("smooth") {
                if let Some(obj) = c.as_object_mut() {
                    obj.remove("law");
                    obj.remove("v_th");
                    obj.remove("w_th");
                }
            }
        }
    }
    v.to_string()
}

/// The text report, and the warnings for changes above the accuracy.
pub fn text(checks: &[Check], accuracy: f64) -> (String, Vec<String>) {
    let mut s = String::new();
    let mut warnings = Vec::new();
    for c in checks {
        s.push_str(&format!("\nverify ({}): rerun with {}\n", c.what, c.how));
        if let Some(f) = &c.failure {
            s.push_str(&format!("  the rerun failed: {f}\n"));
            warnings.push(format!("--verify could not rerun with {}: {f}", c.how));
            continue;
        }
        let mut table = |heading: &str, rows: &[(String, f64)], what: &str| {
            if !rows.is_empty() {
                s.push_str(&format!("  {:<24} {heading:>14}\n", what));
            }
            for (name, change) in rows {
                let flag = change.is_nan() || *change > accuracy;
                s.push_str(&format!(
                    "  {name:<24} {change:>14.2e}{}\n",
                    if flag { "  (!)" } else { "" }
                ));
                if flag {
                    let subject = if what == "output" {
                        format!("`{name}`")
                    } else {
                        format!("measure `{name}`")
                    };
                    warnings.push(format!(
                        "{subject} changes by {change:.1e} ({heading}) with {} ({}): more than the analysis's accuracy {accuracy:.0e}",
                        c.how, c.what
                    ));
                }
            }
        };
        table("of its range", &c.outputs, "output");
        table("relative", &c.measures, "measure");
    }
    (s, warnings)
}

pub fn json(checks: &[Check], accuracy: f64) -> serde_json::Value {
    let map = |v: &[(String, f64)]| {
        v.iter()
            .map(|(n, x)| (n.clone(), bondsim::output::json_f64(*x)))
            .collect::<serde_json::Map<_, _>>()
    };
    serde_json::json!({
        "accuracy": accuracy,
        "checks": checks.iter().map(|c| serde_json::json!({
            "what": c.what,
            "rerun": c.how,
            "outputs": map(&c.outputs),
            "measures": map(&c.measures),
            "failure": c.failure,
        })).collect::<Vec<_>>(),
    })
}

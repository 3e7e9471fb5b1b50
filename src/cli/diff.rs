//! `bondsim diff A.json [B.json] [--variant X]... [--analysis NAME] [--audit] [--markdown|--json]
//! [--out DIR]`: two topologies side by side (a thin call into `analysis::compare`).
//!
//! Sides: two files (each with the same `--variant`, or the first and second `--variant` each),
//! or one file and one variant (against `base`) or two variants. Exit 0 when the comparison was
//! made (whether or not the models differ), 1 when a side does not compile or its run fails, 2 for
//! a usage error.

use bondsim::analysis::compare::{self, ModelDiff, ResultsDiff, SideLabel};
use bondsim::analysis::transient::{self, MeasureValue, Outcome, Settings};
use bondsim::analysis::Prepared;
use bondsim::output::diff::{render, Style};
use bondsim::output::plot::{line_plot, Series};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// The first model file.
    a: PathBuf,
    /// The second model file (default: the first, with another variant).
    b: Option<PathBuf>,
    /// A variant to compare (`base`: the model as written). One file: one --variant compares it
    /// with `base`, two compare them with each other. Two files: one --variant is built from
    /// both, two are the first's and the second's.
    #[arg(long = "variant", value_name = "NAME")]
    variants: Vec<String>,
    /// Run this analysis (a transient or a target) on both sides and compare every measure.
    #[arg(long)]
    analysis: Option<String>,
    /// With --analysis (a transient): each component's mean power on both sides.
    #[arg(long)]
    audit: bool,
    /// Override a top-level parameter on both sides: `--set m="5 g"`. Repeatable.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    sets: Vec<String>,
    /// Print the comparison as Markdown.
    #[arg(long)]
    markdown: bool,
    /// Print the comparison as JSON.
    #[arg(long)]
    json: bool,
    /// Write both circuits with the differences marked (`a.svg`, `b.svg`), the comparison as
    /// `diff.md`, and with a transient --analysis one plot per output with both sides.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Also write every SVG as PNG beside it (with --out).
    #[arg(long)]
    png: bool,
}

struct Side {
    label: SideLabel,
    path: PathBuf,
    source: String,
    prepared: Prepared,
}

fn variant_of(name: Option<&String>) -> Option<String> {
    name.filter(|v| v.as_str() != bondsim::model::BASE_VARIANT)
        .cloned()
}

pub fn run(args: Args) -> ExitCode {
    let usage = |msg: &str| -> ExitCode {
        if let Err(code) = super::out::write(super::out::Stream::Err, &format!("error: {msg}\n")) {
            return code;
        }
        ExitCode::from(2)
    };
    if args.markdown && args.json {
        return usage("--markdown and --json each choose the whole report; give one");
    }
    if args.audit && args.analysis.is_none() {
        return usage("--audit compares the power of one run; name its transient with --analysis");
    }
    if args.png && args.out.is_none() {
        return usage("--png writes PNG files beside the SVGs of --out DIR; give --out DIR");
    }
    let (pa, pb, va, vb) = match (&args.b, args.variants.len()) {
        (Some(b), 0) => (&args.a, b, None, None),
        (Some(b), 1) => (&args.a, b, variant_of(args.variants.first()), variant_of(args.variants.first())),
        (Some(b), 2) => (&args.a, b, variant_of(args.variants.first()), variant_of(args.variants.get(1))),
        (None, 1) => (&args.a, &args.a, None, variant_of(args.variants.first())),
        (None, 2) => (&args.a, &args.a, variant_of(args.variants.first()), variant_of(args.variants.get(1))),
        (None, 0) => {
            return usage("diff compares two models: name a second file, or a --variant of this one (`bondsim diff M.json --variant no_springs`)")
        }
        _ => return usage("diff compares two sides: give at most two --variant"),
    };
    let same_file = pa == pb;
    let stem = |p: &Path| p.file_stem().map(|s| s.to_string_lossy().into_owned());
    // Two files are named by their stems (`ch5`, `ch5-stiff`), or by their paths when the
    // stems are the same.
    let by_stem = stem(pa) != stem(pb);
    let label = |path: &Path, v: &Option<String>| -> String {
        let variant = v
            .clone()
            .unwrap_or_else(|| bondsim::model::BASE_VARIANT.to_string());
        if same_file {
            variant
        } else {
            let stem = match stem(path).filter(|_| by_stem) {
                Some(s) => s,
                None => path.display().to_string(),
            };
            match v {
                Some(v) => format!("{stem}:{v}"),
                None => stem,
            }
        }
    };
    let (la, lb) = (label(pa, &va), label(pb, &vb));
    if la == lb {
        return usage(&format!(
            "both sides are `{la}`: name two different files or variants"
        ));
    }
    bondsim::output::png::also_write_png(args.png);
    let a = match side(pa, va, la, &args.sets) {
        Ok(s) => s,
        Err(code) => return code,
    };
    let b = match side(pb, vb, lb, &args.sets) {
        Ok(s) => s,
        Err(code) => return code,
    };
    let mut diff = ModelDiff {
        a: a.label.clone(),
        b: b.label.clone(),
        structure: compare::structure(&a.prepared.model, &b.prepared.model),
        compiled: (
            compare::compiled(&a.prepared),
            compare::compiled(&b.prepared),
        ),
        results: None,
    };
    let mut runs: Option<(Outcome, Outcome)> = None;
    if let Some(name) = &args.analysis {
        match results(&args, name, &a, &b) {
            Ok((r, o)) => {
                diff.results = Some(r);
                runs = o;
            }
            Err(e) => {
                errln!("error: {e}");
                return ExitCode::from(1);
            }
        }
    }
    if let Some(dir) = &args.out {
        if let Err(e) = files(dir, &diff, &a, &b, runs.as_ref()) {
            errln!("error: {e}");
            return ExitCode::from(2);
        }
    }
    if args.json {
        out_json!(&serde_json::to_value(&diff).unwrap_or_default());
    } else {
        let style = if args.markdown {
            Style::Markdown
        } else {
            Style::Text
        };
        out!("{}", render(&diff, style));
    }
    ExitCode::SUCCESS
}

fn side(
    path: &Path,
    variant: Option<String>,
    label: String,
    sets: &[String],
) -> Result<Side, ExitCode> {
    let source = super::read_model_file(path)?;
    let prepared = super::compile_model(path, variant.as_deref(), sets)?;
    Ok(Side {
        label: SideLabel {
            label,
            file: path.display().to_string(),
            variant,
        },
        path: path.to_path_buf(),
        source,
        prepared,
    })
}

fn pairs(sets: &[String]) -> Vec<(String, String)> {
    sets.iter()
        .filter_map(|s| s.split_once('='))
        .map(|(n, v)| (n.trim().to_string(), v.trim().to_string()))
        .collect()
}

/// Runs the analysis on both sides: a transient's measures (and audit), or a target's value
/// found and its measures there. The transients' outcomes come back for the overlay plots.
fn results(
    args: &Args,
    name: &str,
    a: &Side,
    b: &Side,
) -> Result<(ResultsDiff, Option<(Outcome, Outcome)>), String> {
    let find = |s: &Side| {
        s.prepared
            .model
            .analyses
            .iter()
            .find(|x| x.name == name)
            .cloned()
            .ok_or_else(|| format!("`{}` has no analysis `{name}`", s.label.label))
    };
    let (an_a, an_b) = (find(a)?, find(b)?);
    if an_a.sweep.is_some() {
        return Err(format!(
            "`{name}` is a sweep; diff compares one run: name its transient or target (`--analysis {}`)",
            an_a.sweep.as_ref().map_or("NAME", |s| s.analysis.as_str())
        ));
    }
    if an_a.target.is_some() {
        if args.audit {
            return Err(format!(
                "--audit audits one transient; `{name}` is a target: audit its transient with --set for the value found"
            ));
        }
        let target =
            |s: &Side, an: &bondsim::validate::Analysis| -> Result<Vec<MeasureValue>, String> {
                let spec = an.target.as_ref().ok_or("not a target")?;
                let text = super::model_text(&s.source, &s.path);
                let r = bondsim::analysis::study::run_target(
                    text,
                    &pairs(&args.sets),
                    spec,
                    s.label.variant.as_deref(),
                );
                if !r.converged {
                    return Err(format!(
                        "the target `{name}` of `{}` did not converge: {}",
                        s.label.label,
                        r.problem.unwrap_or_default()
                    ));
                }
                let unit = s.prepared.parameter_unit(&spec.parameter);
                let mut ms = vec![found(&spec.parameter, r.value, unit)];
                ms.extend(r.measures);
                Ok(ms)
            };
        let (ma, mb) = (target(a, &an_a)?, target(b, &an_b)?);
        return Ok((
            ResultsDiff {
                analysis: name.to_string(),
                measures: compare::measures(&ma, &mb),
                audit: None,
                supplied: None,
            },
            None,
        ));
    }
    let run = |s: &Side,
               an: &bondsim::validate::Analysis|
     -> Result<(Outcome, Option<bondsim::analysis::audit::Audit>), String> {
        let settings = Settings::of(an);
        let mut with_audit = an.clone();
        if args.audit {
            with_audit
                .measures
                .extend(bondsim::analysis::audit::measures(&s.prepared, an));
        }
        let mut o = transient::run_analysis(&s.prepared, &with_audit, &settings, true, &mut |_| {})
            .map_err(|e| format!("`{name}` of `{}` could not be set up: {e}", s.label.label))?;
        if let Some(f) = &o.failure {
            return Err(format!(
                "the run of `{name}` of `{}` failed: {f}",
                s.label.label
            ));
        }
        let audit = args
            .audit
            .then(|| bondsim::analysis::audit::audit(&s.prepared, &mut o, an));
        Ok((o, audit))
    };
    let ((oa, aa), (ob, ab)) = (run(a, &an_a)?, run(b, &an_b)?);
    let (audit, supplied) = match (&aa, &ab) {
        (Some(x), Some(y)) => (Some(compare::audits(x, y)), Some((x.supplied, y.supplied))),
        _ => (None, None),
    };
    Ok((
        ResultsDiff {
            analysis: name.to_string(),
            measures: compare::measures(&oa.measures, &ob.measures),
            audit,
            supplied,
        },
        Some((oa, ob)),
    ))
}

/// A target's value found, as a measure to compare.
fn found(parameter: &str, value: f64, unit: String) -> MeasureValue {
    MeasureValue {
        name: format!("{parameter} (found)"),
        value,
        unit,
        stat: bondsim::validate::Stat::Final,
        from: f64::NAN,
        to: f64::NAN,
        complete: true,
    }
}

/// The two circuits, the Markdown report and, for a transient, one overlay per output.
fn files(
    dir: &Path,
    diff: &ModelDiff,
    a: &Side,
    b: &Side,
    runs: Option<&(Outcome, Outcome)>,
) -> Result<(), String> {
    use bondsim::output::files::{ensure_dir, file_in, write_atomic, write_svg};
    ensure_dir(dir)?;
    let view = bondsim::output::draw::View::Circuit;
    let (marks_a, marks_b) = highlights(diff);
    for (name, side, marks) in [("a", a, &marks_a), ("b", b, &marks_b)] {
        let svg = bondsim::output::draw::draw_highlighted(&side.prepared, view, marks);
        write_svg(&dir.join(format!("{name}.svg")), &svg)?;
    }
    let md = dir.join("diff.md");
    write_atomic(&md, render(diff, Style::Markdown).as_bytes())
        .map_err(|e| format!("cannot write {}: {e}", md.display()))?;
    let Some((oa, ob)) = runs else {
        return Ok(());
    };
    let mut columns: Vec<&String> = oa.columns.iter().collect();
    for c in &ob.columns {
        if !columns.contains(&c) {
            columns.push(c);
        }
    }
    for name in columns {
        let series: Vec<Series> = [(&diff.a.label, oa, a), (&diff.b.label, ob, b)]
            .into_iter()
            .filter_map(|(label, o, _)| {
                let c = o.columns.iter().position(|x| x == name)?;
                Some(Series {
                    label: label.clone(),
                    points: o
                        .times
                        .iter()
                        .zip(&o.rows)
                        .map(|(t, r)| (*t, r[c]))
                        .collect(),
                })
            })
            .collect();
        let unit = [a, b]
            .iter()
            .find_map(|s| s.prepared.output_unit(name))
            .unwrap_or_default();
        let y = if unit.is_empty() {
            name.clone()
        } else {
            format!("{name} [{unit}]")
        };
        line_plot(
            &file_in(dir, &[&name.replace('.', "_")], "svg")?,
            &format!("{} against {}: {name}", diff.a.label, diff.b.label),
            "t [s]",
            &y,
            &series,
            false,
        )?;
    }
    Ok(())
}

/// What each side's drawing marks: the first model its removals (dashed), the second its
/// additions (green), both what changed in a component (orange, with the change).
fn highlights(
    diff: &ModelDiff,
) -> (
    bondsim::output::draw::Highlights,
    bondsim::output::draw::Highlights,
) {
    use bondsim::output::draw::Highlights;
    let s = &diff.structure;
    let mut a = Highlights::default();
    let mut b = Highlights::default();
    for c in &s.removed {
        a.removed.insert(c.name.clone());
    }
    for c in &s.added {
        b.added.insert(c.name.clone());
    }
    let mut note = |name: &str, text: String| {
        for h in [&mut a, &mut b] {
            h.changed
                .entry(name.to_string())
                .and_modify(|n| {
                    n.push_str("; ");
                    n.push_str(&text);
                })
                .or_insert_with(|| text.clone());
        }
    };
    for r in &s.retyped {
        note(&r.name, format!("{} -> {}", r.from, r.to));
    }
    for r in &s.rewired {
        note(&r.component, format!("{}: {} -> {}", r.port, r.from, r.to));
    }
    for p in &s.parameters {
        if let Some(c) = &p.component {
            let value = |v: &Option<String>| v.clone().unwrap_or_else(|| "-".into());
            note(
                c,
                format!("{}: {} -> {}", p.name, value(&p.from), value(&p.to)),
            );
        }
    }
    (a, b)
}

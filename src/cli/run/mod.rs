//! `bondsim run MODEL.json [--analysis NAME] [--variant NAME] [--set NAME=VALUE]... [--csv FILE]
//! [--json] [--out DIR]`: one analysis (transient, target or sweep) and its report.
//!
//! `mod.rs` reads the flags, turns them into model edits and provenance, and dispatches;
//! `single.rs` runs one transient, `overlay.rs` several variants of one, `studies.rs` targets
//! and sweeps. Every table is written with its units and its `.meta.json` (`write_meta`).

use bondsim::analysis::study::{self, SweepRow, TargetResult};
use bondsim::analysis::transient::{self, MeasureValue, Outcome, Settings};
use bondsim::analysis::Prepared;
use bondsim::output::metadata::{header_cell, Column, Provenance};
use bondsim::output::plot::{line_plot, Series};
use bondsim::output::{counted, format_si, format_sig, json_f64, json_measure};
use bondsim::validate::Analysis;
use rayon::prelude::*;
use std::fmt::Write as _;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

mod overlay;
mod single;
mod studies;
use overlay::*;
use single::*;
use studies::*;

#[derive(clap::Args)]
pub struct Args {
    /// The model file.
    model: PathBuf,
    /// Which of the model's analyses to run (default: the first).
    #[arg(long)]
    analysis: Option<String>,
    /// Build this variant of the model instead of the base (`base`: the model as written).
    /// Repeatable: a transient runs each and, with --out, overlays them on one plot per output;
    /// a target or a sweep runs these variants instead of its own list.
    #[arg(long = "variant", value_name = "NAME")]
    variants: Vec<String>,
    /// Remove a component for this run (after the variant), as a variant's `remove` does.
    /// Repeatable.
    #[arg(long = "remove", value_name = "COMPONENT")]
    removals: Vec<String>,
    /// Sweep the analysis over a parameter: `NAME=FROM..TO:STEP`, `NAME=FROM..TO:N points` or
    /// `NAME=[V1, V2, ...]`, with units (`--sweep "f_drive=50 Hz..150 Hz:5 Hz"`). Repeatable:
    /// the grid of every combination.
    #[arg(long = "sweep", value_name = "NAME=RANGE")]
    sweeps: Vec<String>,
    /// The end time of the transient that runs (with its unit: `--stop "2 s"`).
    #[arg(long, value_name = "TIME")]
    stop: Option<String>,
    /// The output step of the transient that runs (`--step "0.1 ms"`).
    #[arg(long, value_name = "TIME")]
    step: Option<String>,
    /// The relative tolerance of the transient that runs (`--rtol 1e-6`).
    #[arg(long, value_name = "RTOL")]
    rtol: Option<String>,
    /// Also write every SVG plot as PNG beside it (with --out).
    #[arg(long)]
    png: bool,
    /// CSV headers without units (`supply.power` instead of `supply.power [W]`), for tools
    /// that match columns by name.
    #[arg(long)]
    plain_header: bool,
    /// Override a top-level parameter, with units: `--set m="5 g"`. Repeatable.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    sets: Vec<String>,
    /// Write `t` and the analysis's outputs at every step to this CSV file (transient).
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Print a machine-readable report on stdout.
    #[arg(long)]
    json: bool,
    /// Write CSV files and SVG plots of the results into this directory.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Run part I of N of a sweep or Monte Carlo study (`--shard 3/10`, counted from 1), and
    /// write its rows as `NAME_part-I-of-N.csv` under --out; `bondsim merge DIR` joins the
    /// parts into the table one whole run writes. The split is deterministic: any machine may
    /// run any part.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Print the wall time of each stage (read, validate, ..., integrate) on stderr.
    #[arg(long)]
    timings: bool,
    /// The energy audit of a transient: every component's mean power over the measures' window
    /// (the last revolutions at periodic steady state, else the whole run) and the balance.
    #[arg(long)]
    audit: bool,
    /// Rerun a transient at 10x tighter tolerances (and any smoothed friction on the stick-slip
    /// law) and report how much each output and measure moves: its estimated error.
    #[arg(long)]
    verify: bool,
}

pub fn run(args: Args) -> ExitCode {
    bondsim::interrupt::defer();
    let source = match super::read_model_file(&args.model) {
        Ok(s) => s,
        Err(code) => return code,
    };
    let file = args.model.display().to_string();
    let mut sets = Vec::new();
    for s in &args.sets {
        match s.split_once('=') {
            Some((name, value)) if !name.trim().is_empty() => {
                sets.push((name.trim().to_string(), value.trim().to_string()))
            }
            _ => {
                errln!("error: --set expects NAME=VALUE (for example --set m=\"5 g\"), not `{s}`");
                return ExitCode::from(2);
            }
        }
    }
    let (edits, sweep_name) = match command_line_edits(&args, &source) {
        Ok(e) => e,
        Err(e) => {
            errln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let text = bondsim::ModelText {
        edits: Some(&edits),
        ..super::model_text(&source, &args.model)
    };
    // A target or sweep runs its own variants; the base model (or the first variant named) is
    // what is checked here.
    let compiled = bondsim::compile_source(text, args.variants.first().map(String::as_str), &sets);
    if !compiled.report.items.is_empty() {
        err!("{}", compiled.report.render(&file, &source));
    }
    let Some(p) = compiled.prepared else {
        return ExitCode::from(1);
    };
    if args.timings {
        if let Err(code) = print_timings(&compiled.timings, p.reduced.y_vars.len()) {
            return code;
        }
    }
    let analysis = match sweep_name.as_ref().or(args.analysis.as_ref()) {
        Some(name) => p.model.analyses.iter().find(|a| &a.name == name),
        None => p.model.analyses.first(),
    };
    let Some(analysis) = analysis.cloned() else {
        let known: Vec<String> = p
            .model
            .analyses
            .iter()
            .map(|a| format!("`{}`", a.name))
            .collect();
        match &args.analysis {
            Some(name) => errln!(
                "error: the model has no analysis `{name}`; it has {}",
                if known.is_empty() { "none".into() } else { known.join(", ") }
            ),
            None => errln!(
                "error: {file} declares no analysis\n  = help: add one to `analyses`, e.g. {{ \"name\": \"run\", \"type\": \"transient\", \"stop\": \"1 s\", \"step\": \"1 ms\" }}"
            ),
        }
        return ExitCode::from(2);
    };
    if args.png && args.out.is_none() {
        errln!("error: --png writes PNG files beside the SVG plots of --out DIR; give --out DIR");
        return ExitCode::from(2);
    }
    bondsim::output::png::also_write_png(args.png);
    if let Some(dir) = &args.out {
        if let Err(e) = bondsim::output::files::ensure_dir(dir) {
            errln!("error: {e}");
            return ExitCode::from(2);
        }
    }
    let shard = match &args.shard {
        None => None,
        Some(text) => match study::Shard::parse(text) {
            Ok(s) if analysis.sweep.is_some() && args.out.is_some() => Some(s),
            Ok(_) if analysis.sweep.is_none() => {
                errln!(
                    "error: --shard splits a sweep or a Monte Carlo study; `{}` is a {}",
                    analysis.name,
                    analysis.kind
                );
                return ExitCode::from(2);
            }
            Ok(_) => {
                errln!("error: --shard writes its part of the table under --out DIR; give --out DIR (the same for every part, then `bondsim merge DIR`)");
                return ExitCode::from(2);
            }
            Err(e) => {
                errln!("error: {e}");
                return ExitCode::from(2);
            }
        },
    };
    let ctx = Context {
        model_name: &p.model.name,
        shard,
        source: text,
        file: &file,
        sets: &sets,
        args: &args,
        provenance: provenance(&args, &file, &source, &p.model.name, &analysis.name, &sets),
    };
    // A flag that does not apply to the chosen analysis is an error, never ignored.
    if analysis.kind != "transient" && args.csv.is_some() {
        errln!(
            "error: --csv writes a transient's samples; `{}` is a {}: use --out DIR for its table and plots",
            analysis.name, analysis.kind
        );
        return ExitCode::from(2);
    }
    if analysis.kind != "transient" && args.verify {
        errln!(
            "error: --verify reruns one transient; `{}` is a {}: verify its transient (`--analysis NAME`) with --set for the point you want",
            analysis.name, analysis.kind
        );
        return ExitCode::from(2);
    }
    if analysis.kind != "transient" && args.audit {
        errln!(
            "error: --audit audits one transient run; `{}` is a {}: run its transient (`--analysis {}`) with --audit and --set for the point you want",
            analysis.name,
            analysis.kind,
            analysis
                .sweep
                .as_ref()
                .map(|s| s.analysis.as_str())
                .or(analysis.target.as_ref().map(|t| t.analysis.as_str()))
                .unwrap_or("NAME")
        );
        return ExitCode::from(2);
    }
    if let Some(spec) = &analysis.sweep {
        if let Some((name, _)) = sets
            .iter()
            .find(|(n, _)| spec.parameters.iter().any(|(p, _)| p == n))
        {
            errln!(
                "error: --set {name}=... sets a parameter that {} `{}` varies; the study would override it at every point",
                if spec.monte_carlo.is_some() { "Monte Carlo study" } else { "sweep" },
                analysis.name
            );
            errln!("  = help: leave out --set {name}, or change the study's values in the model");
            return ExitCode::from(2);
        }
    }
    if args.variants.len() > 1 && analysis.kind == "transient" {
        for (flag, given) in [
            ("--csv FILE", args.csv.is_some()),
            ("--verify", args.verify),
        ] {
            if given {
                errln!(
                    "error: {flag} applies to one run; {} variants were named: use --out DIR for each variant's table and the overlaid plots",
                    args.variants.len()
                );
                return ExitCode::from(2);
            }
        }
        return overlay_run(&ctx, &analysis);
    }
    if let Err(code) = check_study_variants(&ctx, &analysis) {
        return code;
    }
    if analysis.target.is_some() {
        target(&ctx, &p, &analysis)
    } else if analysis.sweep.is_some() {
        sweep(&ctx, &p, &analysis)
    } else {
        transient_run(&ctx, &p, &analysis)
    }
}

/// Compiles each variant a target or sweep runs, besides the one compiled already, so that a
/// variant's mistake (a removal that takes a measure the study needs: E306) is reported as
/// such before any point runs, not as a failure of every point.
fn check_study_variants(ctx: &Context, analysis: &Analysis) -> Result<(), ExitCode> {
    let listed = match (&analysis.target, &analysis.sweep) {
        (Some(t), _) => &t.variants,
        (_, Some(s)) => &s.variants,
        _ => return Ok(()),
    };
    let compiled = first_variant(ctx.args);
    let mut failed = false;
    for v in variants_of(ctx, listed).iter().filter(|v| **v != compiled) {
        let c = bondsim::compile_source(ctx.source, v.as_deref(), ctx.sets);
        if c.report.has_errors() {
            super::out::write(
                super::out::Stream::Err,
                &c.report.render(ctx.file, ctx.source.text),
            )?;
            failed = true;
        }
    }
    if failed {
        return Err(ExitCode::from(1));
    }
    Ok(())
}

/// The model changes the flags ask for (`--remove`, `--sweep`, `--stop`, `--step`, `--rtol`),
/// and the name of the analysis a `--sweep` becomes.
fn command_line_edits(
    args: &Args,
    source: &str,
) -> Result<(bondsim::model::edits::ModelEdits, Option<String>), String> {
    use bondsim::model::edits::{parse_sweep, ModelEdits};
    let mut edits = ModelEdits {
        removals: args.removals.clone(),
        ..ModelEdits::default()
    };
    let settings = [
        ("stop", &args.stop),
        ("step", &args.step),
        ("rtol", &args.rtol),
    ];
    if args.sweeps.is_empty() && settings.iter().all(|s| s.1.is_none()) && args.variants.is_empty()
    {
        return Ok((edits, None));
    }
    let mut report = bondsim::diagnostics::Report::default();
    // A model that does not read is reported by the compile that follows.
    let Some(m) = bondsim::model::read(source, &mut report) else {
        return Ok((edits, None));
    };
    let chosen = match &args.analysis {
        Some(a) => m.analyses.iter().find(|x| &x.name.value == a),
        None => m.analyses.first(),
    };
    let Some(chosen) = chosen else {
        return Ok((edits, None));
    };
    if !args.variants.is_empty()
        && matches!(
            chosen.kind.value.as_str(),
            "target" | "sweep" | "monte_carlo"
        )
    {
        edits.study_variants = Some((chosen.name.value.clone(), args.variants.clone()));
    }
    // The transient that finally runs: a sweep runs a target or a transient, a target a transient.
    let mut transient = chosen;
    for _ in 0..m.analyses.len() {
        if transient.kind.value == "transient" {
            break;
        }
        let inner = transient
            .settings
            .iter()
            .find(|p| p.name.value == "analysis")
            .and_then(|p| match &p.value.value {
                bondsim::model::ValueSrc::Text(t) => m.analyses.iter().find(|a| &a.name.value == t),
                _ => None,
            });
        match inner {
            Some(i) => transient = i,
            None => break,
        }
    }
    for (key, value) in settings {
        if let Some(v) = value {
            if transient.kind.value != "transient" {
                return Err(format!(
                    "--{key} sets a transient's `{key}`; `{}` runs no transient",
                    chosen.name.value
                ));
            }
            edits
                .settings
                .push((transient.name.value.clone(), key.to_string(), v.clone()));
        }
    }
    if args.sweeps.is_empty() {
        return Ok((edits, None));
    }
    if matches!(chosen.kind.value.as_str(), "sweep" | "monte_carlo") {
        return Err(format!(
            "--sweep sweeps a transient or a target; `{}` is a {} already: name its inner analysis with --analysis",
            chosen.name.value, chosen.kind.value
        ));
    }
    for flag in &args.sweeps {
        edits.sweeps.push(parse_sweep(flag)?);
    }
    edits.sweep_of = Some(chosen.name.value.clone());
    edits.sweep_variants = args.variants.clone();
    let name = edits.sweep_name(&m);
    Ok((edits, name))
}

fn provenance(
    args: &Args,
    file: &str,
    source: &str,
    model: &str,
    analysis: &str,
    sets: &[(String, String)],
) -> Provenance {
    let mut p = Provenance::new(file, source, model, analysis);
    p.variants = if args.variants.is_empty() {
        vec![bondsim::model::BASE_VARIANT.to_string()]
    } else {
        args.variants.clone()
    };
    p.set = sets.to_vec();
    p.remove = args.removals.clone();
    p.sweep = args.sweeps.clone();
    for (flag, v) in [
        ("stop", &args.stop),
        ("step", &args.step),
        ("rtol", &args.rtol),
    ] {
        if let Some(v) = v {
            p.settings.push((flag.to_string(), v.clone()));
        }
    }
    p
}

/// A table's columns and units, as its header shows them (without units under --plain-header).
fn header(ctx: &Context, columns: &[Column]) -> Vec<String> {
    columns
        .iter()
        .map(|c| {
            if ctx.args.plain_header {
                c.name.clone()
            } else {
                header_cell(&c.name, &c.unit)
            }
        })
        .collect()
}

/// Writes a table's metadata (`FILE.meta.json`) beside it.
fn write_meta(
    ctx: &Context,
    table: &Path,
    settings: serde_json::Value,
    columns: &[Column],
) -> Result<(), String> {
    let path = bondsim::output::metadata::sidecar(table);
    bondsim::output::metadata::write(&path, &ctx.provenance.json(settings, columns))
}

fn column(name: &str, unit: &str) -> Column {
    Column {
        name: name.to_string(),
        unit: unit.to_string(),
    }
}

/// A transient's table: `t` and each output, with units.
fn transient_columns(o: &Outcome, units: &[String]) -> Vec<Column> {
    std::iter::once(column("t", "s"))
        .chain(
            o.columns
                .iter()
                .enumerate()
                .map(|(c, name)| column(name, units.get(c).map(String::as_str).unwrap_or(""))),
        )
        .collect()
}

fn print_timings(t: &[(&'static str, Duration)], unknowns: usize) -> Result<(), ExitCode> {
    let mut text = String::new();
    for (name, d) in t {
        let _ = writeln!(text, "  {:>10.3} ms  {name}", d.as_secs_f64() * 1e3);
    }
    let _ = writeln!(text, "  ({} after reduction)", counted(unknowns, "unknown"));
    super::out::write(super::out::Stream::Err, &text)
}

struct Context<'a> {
    /// The model's `name` (validated once, not again for the report).
    model_name: &'a str,
    /// `--shard I/N`: the part of a study to run.
    shard: Option<study::Shard>,
    source: bondsim::ModelText<'a>,
    file: &'a str,
    sets: &'a [(String, String)],
    args: &'a Args,
    /// How the results are made, written beside every table.
    provenance: Provenance,
}

fn set_map(sets: &[(String, String)]) -> serde_json::Map<String, serde_json::Value> {
    sets.iter()
        .map(|(k, v)| (k.clone(), v.clone().into()))
        .collect()
}

/// Each measure by name: `null` when its window never completed, "NaN", "inf" or "-inf" when
/// it was computed and is not a finite number (docs/model-format.md).
fn measures_json(ms: &[MeasureValue]) -> serde_json::Map<String, serde_json::Value> {
    ms.iter()
        .map(|m| (m.name.clone(), json_measure(m.value, m.complete)))
        .collect()
}

/// A value that was not found (a target that did not converge) is null; a computed value that
/// is not finite is a string ([`json_f64`]).
fn json_number(x: f64) -> serde_json::Value {
    if x.is_nan() {
        serde_json::Value::Null
    } else {
        json_f64(x)
    }
}

fn measure_table(ms: &[MeasureValue]) -> String {
    let mut out = String::new();
    if ms.is_empty() {
        return out;
    }
    let w = ms.iter().map(|m| m.name.len()).max().unwrap_or(4).max(7);
    let _ = writeln!(out, "\n{:<w$}  {:>16}  over", "measure", "value");
    for m in ms {
        let _ = writeln!(
            out,
            "{:<w$}  {:>16}  {} of t = {} .. {}",
            m.name,
            format_sig(m.value, &m.unit, 6),
            m.stat.name().replace('_', "-"),
            format_sig(m.from, "s", 6),
            format_sig(m.to, "s", 6)
        );
    }
    out
}

fn variants_of(ctx: &Context, listed: &[Option<String>]) -> Vec<Option<String>> {
    if ctx.args.variants.is_empty() {
        return listed.to_vec();
    }
    ctx.args.variants.iter().map(|v| as_variant(v)).collect()
}

/// A variant's name as the studies take it: `base` is the model as written (None).
fn as_variant(name: &str) -> Option<String> {
    (name != bondsim::model::BASE_VARIANT).then(|| name.to_string())
}

fn first_variant(args: &Args) -> Option<String> {
    args.variants.first().and_then(|v| as_variant(v))
}

/// Label of a run's variant in reports, plots and file names.
fn variant_label(v: Option<&str>) -> &str {
    v.unwrap_or(bondsim::model::BASE_VARIANT)
}

fn axis_label(name: &str, unit: &str) -> String {
    if unit.is_empty() {
        name.to_string()
    } else {
        format!("{name} [{unit}]")
    }
}

/// The unit of each of the analysis's outputs.
fn output_units(p: &Prepared, analysis: &Analysis) -> Vec<String> {
    analysis
        .outputs
        .iter()
        .map(|o| p.output_unit(&o.0).unwrap_or_default())
        .collect()
}

/// Progress on stderr, only once a run has taken more than a second.
struct Progress {
    start: f64,
    stop: f64,
    began: Instant,
    last: Option<Instant>,
    terminal: bool,
    shown: bool,
    /// A write to stderr that failed: no more are tried, and the run ends with its exit code.
    failed: Option<ExitCode>,
}

impl Progress {
    fn new(start: f64, stop: f64) -> Progress {
        Progress {
            start,
            stop,
            began: Instant::now(),
            last: None,
            terminal: std::io::stderr().is_terminal(),
            shown: false,
            failed: None,
        }
    }
    fn update(&mut self, t: f64) {
        let now = Instant::now();
        if self.failed.is_some() || now.duration_since(self.began) < Duration::from_secs(1) {
            return;
        }
        let every = if self.terminal {
            Duration::from_millis(200)
        } else {
            Duration::from_secs(5)
        };
        if self.last.is_some_and(|l| now.duration_since(l) < every) {
            return;
        }
        self.last = Some(now);
        let frac = ((t - self.start) / (self.stop - self.start)).clamp(0.0, 1.0);
        let msg = format!(
            "  t = {} of {} ({:.0} %), {:.1} s elapsed",
            format_si(t, "s"),
            format_si(self.stop, "s"),
            frac * 100.0,
            now.duration_since(self.began).as_secs_f64()
        );
        // The line's own `\r` is written as it is; `msg` holds only numbers.
        let line = if self.terminal {
            format!("\r{msg}   ")
        } else {
            format!("{msg}\n")
        };
        self.failed = super::out::write_raw(super::out::Stream::Err, &line).err();
        self.shown = true;
    }
    fn finish(&mut self) -> Result<(), ExitCode> {
        if let Some(code) = self.failed {
            return Err(code);
        }
        if self.shown && self.terminal {
            super::out::write(super::out::Stream::Err, "\n")?;
        }
        Ok(())
    }
}

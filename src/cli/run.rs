//! `bondsim run MODEL.json [--analysis NAME] [--variant NAME] [--set NAME=VALUE]... [--csv FILE]
//! [--json] [--out DIR]`: one analysis (transient, target or sweep) and its report.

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
    let ctx = Context {
        model_name: &p.model.name,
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
                "error: --set {name}=... sets a parameter that sweep `{}` varies; the sweep would override it at every point",
                analysis.name
            );
            errln!("  = help: leave out --set {name}, or change the sweep's values in the model");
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
    if !args.variants.is_empty() && matches!(chosen.kind.value.as_str(), "target" | "sweep") {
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
    if chosen.kind.value == "sweep" {
        return Err(format!(
            "--sweep sweeps a transient or a target; `{}` is a sweep already: name its inner analysis with --analysis",
            chosen.name.value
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

// ----- transient -----

fn transient_run(ctx: &Context, p: &Prepared, analysis: &Analysis) -> ExitCode {
    let args = ctx.args;
    let settings = Settings::of(analysis);
    let outputs: Vec<String> = analysis.outputs.iter().map(|o| o.0.clone()).collect();
    let started = Instant::now();
    let mut progress = Progress::new(settings.start, settings.stop);
    let keep = args.csv.is_some() || args.out.is_some() || !outputs.is_empty();
    let mut with_audit = analysis.clone();
    if args.audit {
        with_audit
            .measures
            .extend(bondsim::analysis::audit::measures(p, analysis));
    }
    let result =
        transient::run_analysis(p, &with_audit, &settings, keep, &mut |t| progress.update(t));
    if let Err(code) = progress.finish() {
        return code;
    }
    let wall = started.elapsed();
    let mut outcome = match result {
        Ok(o) => o,
        Err(e) => {
            errln!("error: the run could not be set up: {e}");
            return ExitCode::from(1);
        }
    };
    if args.timings {
        if let Err(code) = print_timings(&outcome.timings, p.reduced.y_vars.len()) {
            return code;
        }
    }
    let audit = args.audit.then(|| {
        let mut a = bondsim::analysis::audit::audit(p, &mut outcome, analysis);
        a.variant = first_variant(args);
        a
    });
    // Without --variant, the audit covers every variant too: where the power goes with and
    // without each change.
    let mut audits: Vec<bondsim::analysis::audit::Audit> = audit.iter().cloned().collect();
    if args.audit && args.variants.is_empty() {
        for name in variant_names(ctx.source.text) {
            match audit_variant(ctx, &name, &analysis.name) {
                Ok(a) if same_audit(&a, &audits[0]) => {
                    errln!(
                        "note: variant `{name}` audits the same as the base model; not repeated"
                    );
                }
                Ok(a) => audits.push(a),
                Err(e) => errln!("warning: the audit of variant `{name}` could not be run: {e}"),
            }
        }
    }
    let units = output_units(p, analysis);
    if let Some(path) = &args.csv {
        if let Err(e) = write_csv(ctx, path, &outcome, &units, &settings, analysis) {
            errln!("error: {e}");
            return ExitCode::from(2);
        }
    }
    if let Some(dir) = &args.out {
        if let Err(e) = transient_files(ctx, dir, &outcome, &units, &settings, analysis) {
            errln!("error: {e}");
            return ExitCode::from(2);
        }
    }
    let variant = first_variant(args);
    let variant = variant.as_deref();
    let checks = if args.verify && outcome.failure.is_none() {
        super::verify::verify(
            p, analysis, &settings, &outcome, ctx.source, variant, ctx.sets,
        )
    } else {
        Vec::new()
    };
    let accuracy = super::verify::accuracy(analysis);
    let (verify_text, verify_warnings) = super::verify::text(&checks, accuracy);
    if args.json {
        let mut report = json_report(ctx, analysis, &settings, variant, &outcome, wall);
        if args.verify {
            report["verify"] = super::verify::json(&checks, accuracy);
        }
        if let Some(a) = &audit {
            report["audit"] = serde_json::to_value(a).unwrap_or_default();
        }
        if audits.len() > 1 {
            report["audits"] = serde_json::to_value(&audits).unwrap_or_default();
        }
        report["provenance"] = ctx.provenance.json(serde_json::Value::Null, &[]);
        out_json!(&report);
    } else {
        let text = text_report(
            &p.model.name,
            analysis,
            &settings,
            variant,
            &outcome,
            &units,
            wall,
        );
        out!("{text}");
        for a in &audits {
            out!("{}", audit_text(a));
        }
        if args.verify {
            out!("{verify_text}");
        }
    }
    for w in &verify_warnings {
        errln!("warning: {w}");
    }
    if let (false, Some(dir)) = (audits.is_empty(), &args.out) {
        if let Err(e) = audit_plot(dir, &p.model.name, &audits) {
            errln!("error: {e}");
            return ExitCode::from(2);
        }
    }
    for w in &outcome.warnings {
        errln!("warning: {w}");
    }
    if let Some(f) = &outcome.failure {
        errln!(
            "error[E502]: the run of `{}` stopped early: {f}",
            analysis.name
        );
        if !f.interrupted() {
            errln!("  = help: look at the equation named above, tighten `rtol`/`atol`, or set `max_step` in the analysis");
        }
        return ExitCode::from(1);
    }
    if let Some(s) = outcome.settle.as_ref().filter(|s| !s.settled) {
        errln!(
            "warning: `{}` did not reach periodic steady state by t = {} ({}); its measures are over the last revolutions run",
            analysis.name,
            format_si(s.time, "s"),
            counted(s.periods, "revolution")
        );
        errln!("  = help: raise `stop` (the time limit), or loosen `periodic.rtol`");
    }
    ExitCode::SUCCESS
}

fn audit_text(a: &bondsim::analysis::audit::Audit) -> String {
    let mut out = String::new();
    let which = match &a.variant {
        Some(v) => format!("variant `{v}`"),
        None => "the base model".to_string(),
    };
    let _ = writeln!(
        out,
        "\nenergy audit of {which}, mean power over t = {} .. {} ({}):",
        format_sig(a.from, "s", 6),
        format_sig(a.to, "s", 6),
        a.window
    );
    let w = a
        .lines
        .iter()
        .map(|l| l.component.len())
        .chain(
            a.lines
                .iter()
                .flat_map(|l| l.parts.iter().map(|p| p.what.len() + 2)),
        )
        .max()
        .unwrap_or(9)
        .max(9);
    let exchanged_header = if a.periods.is_some() {
        "taken in (and given back) per period"
    } else {
        "taken in over the window"
    };
    let _ = writeln!(
        out,
        "{:<w$}  {:<20} {:<11} {:>14} {:>9}   {exchanged_header}",
        "component", "kind", "role", "mean power", "share"
    );
    let share = |x: f64| {
        if a.supplied != 0.0 {
            100.0 * x / a.supplied
        } else {
            f64::NAN
        }
    };
    for l in &a.lines {
        let exchanged = l
            .exchanged
            .map(|e| format_sig(e, "J", 4))
            .unwrap_or_default();
        let _ = writeln!(
            out,
            "{:<w$}  {:<20} {:<11} {:>14} {:>8.2} %   {exchanged}",
            l.component,
            l.kind,
            format!("{:?}", l.role).to_lowercase(),
            format_sig(l.power, "W", 6),
            share(l.power)
        );
        for part in &l.parts {
            let _ = writeln!(
                out,
                "  {:<width$}  {:<20} {:<11} {:>14} {:>8.2} %",
                part.what,
                "",
                "",
                format_sig(part.power, "W", 6),
                share(part.power),
                width = w - 2
            );
        }
    }
    let rel = if a.supplied != 0.0 {
        a.balance / a.supplied
    } else {
        f64::NAN
    };
    let _ = writeln!(
        out,
        "supplied {} = taken {} {} {} (balance {:.1e} of the supplied power)",
        format_sig(a.supplied, "W", 6),
        format_sig(a.taken, "W", 6),
        if a.balance < 0.0 { "-" } else { "+" },
        format_sig(a.balance.abs(), "W", 3),
        rel
    );
    out
}

fn variant_names(source: &str) -> Vec<String> {
    let mut report = bondsim::diagnostics::Report::default();
    bondsim::model::read(source, &mut report)
        .map(|m| m.variants.iter().map(|v| v.name.value.clone()).collect())
        .unwrap_or_default()
}

fn same_audit(a: &bondsim::analysis::audit::Audit, b: &bondsim::analysis::audit::Audit) -> bool {
    a.lines.len() == b.lines.len()
        && a.lines.iter().zip(&b.lines).all(|(x, y)| {
            // The same model run again: equal to the solver's tolerance, not bit for bit.
            x.component == y.component && (x.power - y.power).abs() <= 1e-6 * b.supplied.abs()
        })
}

/// The audit of one variant: its own compile and run of the same analysis.
fn audit_variant(
    ctx: &Context,
    variant: &str,
    analysis: &str,
) -> Result<bondsim::analysis::audit::Audit, String> {
    let c = bondsim::compile_source(ctx.source, Some(variant), ctx.sets);
    let p = c
        .prepared
        .ok_or_else(|| "the variant does not compile".to_string())?;
    let an = p
        .model
        .analyses
        .iter()
        .find(|a| a.name == analysis)
        .cloned()
        .ok_or_else(|| format!("it has no analysis `{analysis}`"))?;
    let settings = Settings::of(&an);
    let mut with_audit = an.clone();
    with_audit
        .measures
        .extend(bondsim::analysis::audit::measures(&p, &an));
    let mut outcome = transient::run_analysis(&p, &with_audit, &settings, false, &mut |_| {})
        .map_err(|e| e.to_string())?;
    if let Some(f) = &outcome.failure {
        return Err(f.to_string());
    }
    let mut a = bondsim::analysis::audit::audit(&p, &mut outcome, &an);
    a.variant = Some(variant.to_string());
    Ok(a)
}

/// The audit as stacked bars, one per variant: where the supplied power goes.
fn audit_plot(
    dir: &Path,
    model: &str,
    audits: &[bondsim::analysis::audit::Audit],
) -> Result<(), String> {
    use bondsim::analysis::audit::Role;
    let bars: Vec<(String, Vec<(String, f64)>)> = audits
        .iter()
        .map(|a| {
            // Converters show their losses part by part; storage and ideal couplings average
            // to rounding noise: not a share worth a bar.
            let mut parts = Vec::new();
            for l in &a.lines {
                if l.role == Role::Supplies {
                    continue;
                }
                if l.parts.is_empty() {
                    parts.push((l.component.clone(), l.power * 1e3));
                } else {
                    for p in &l.parts {
                        parts.push((format!("{}: {}", l.component, p.what), p.power * 1e3));
                    }
                }
            }
            parts.retain(|p| p.1 > 1e-6 * a.supplied.abs() * 1e3);
            let name = a.variant.clone().unwrap_or_else(|| "base".into());
            (format!("{name}: {}", format_sig(a.supplied, "W", 4)), parts)
        })
        .collect();
    bondsim::output::plot::stacked_bars(
        &dir.join("audit.svg"),
        &format!("{model}: where the supplied power goes"),
        "mean power [mW]",
        &bars,
    )
}

/// A transient's samples as CSV, and its metadata beside it.
fn write_csv(
    ctx: &Context,
    path: &Path,
    o: &Outcome,
    units: &[String],
    settings: &Settings,
    analysis: &Analysis,
) -> Result<(), String> {
    use bondsim::output::csv::{Cell, Writer};
    let columns = transient_columns(o, units);
    let names = header(ctx, &columns);
    bondsim::output::files::write_atomic_with(path, |w| {
        let mut w = Writer::new(w);
        w.header(names.iter().map(String::as_str))?;
        for (t, row) in o.times.iter().zip(&o.rows) {
            w.row(std::iter::once(Cell::Num(*t)).chain(row.iter().map(|v| Cell::Num(*v))))?;
        }
        w.finish()
    })
    .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    write_meta(ctx, path, analysis_json(analysis, settings), &columns)
}

fn transient_files(
    ctx: &Context,
    dir: &Path,
    o: &Outcome,
    units: &[String],
    settings: &Settings,
    analysis: &Analysis,
) -> Result<(), String> {
    let model = ctx.model_name;
    let csv = dir.join("outputs.csv");
    write_csv(ctx, &csv, o, units, settings, analysis)?;
    for (c, name) in o.columns.iter().enumerate() {
        let points: Vec<(f64, f64)> = o
            .times
            .iter()
            .zip(&o.rows)
            .map(|(t, r)| (*t, r[c]))
            .collect();
        let unit = units.get(c).map(String::as_str).unwrap_or("");
        let file = bondsim::output::files::file_in(dir, &[&name.replace('.', "_")], "svg")?;
        line_plot(
            &file,
            &format!("{model}: {name}"),
            "t [s]",
            &if unit.is_empty() {
                name.clone()
            } else {
                format!("{name} [{unit}]")
            },
            &[Series {
                label: name.clone(),
                points,
            }],
            false,
        )?;
    }
    Ok(())
}

/// Mean, min, max and final value of each output over the samples.
fn column_summary(o: &Outcome, c: usize) -> (f64, f64, f64, f64) {
    let vals: Vec<f64> = o.rows.iter().map(|r| r[c]).collect();
    let n = vals.len().max(1) as f64;
    let mean = vals.iter().sum::<f64>() / n;
    // A NaN sample makes the summary NaN (f64::min and max would skip it).
    let min = vals.iter().copied().fold(f64::INFINITY, transient::nan_min);
    let max = vals
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, transient::nan_max);
    (mean, min, max, vals.last().copied().unwrap_or(f64::NAN))
}

fn analysis_json(a: &Analysis, s: &Settings) -> serde_json::Value {
    serde_json::json!({
        "name": a.name, "type": a.kind, "start": s.start, "stop": s.stop, "step": s.step,
        "rtol": s.rtol, "atol": s.atol, "max_step": s.max_step,
        "error_test": if s.error_test_all { "all" } else { "states" },
    })
}

fn json_report(
    ctx: &Context,
    a: &Analysis,
    s: &Settings,
    variant: Option<&str>,
    o: &Outcome,
    wall: Duration,
) -> serde_json::Value {
    let mut outputs = serde_json::Map::new();
    for (c, name) in o.columns.iter().enumerate() {
        let (mean, min, max, last) = column_summary(o, c);
        outputs.insert(
            name.clone(),
            serde_json::json!({ "final": json_f64(last), "mean": json_f64(mean), "min": json_f64(min), "max": json_f64(max) }),
        );
    }
    serde_json::json!({
        "model": ctx.model_name,
        "file": ctx.file,
        "analysis": analysis_json(a, s),
        "variant": variant,
        "set": set_map(ctx.sets),
        "samples": o.times.len(),
        "mode_switches": o.mode_switches,
        "resets": o.resets,
        "unrefined_samples": o.unrefined_samples,
        "stats": o.stats,
        "wall_time_s": wall.as_secs_f64(),
        "outputs": outputs,
        "measures": measures_json(&o.measures),
        "measure_windows": o.measures.iter().map(|m| serde_json::json!({
            "name": m.name, "stat": m.stat, "unit": m.unit, "from": m.from, "to": m.to,
        })).collect::<Vec<_>>(),
        "periodic": o.settle,
        "failure": o.failure.as_ref().map(|f| serde_json::json!({
            "message": f.to_string(), "last_good_t": f.last_good,
        })),
    })
}

fn text_report(
    model: &str,
    a: &Analysis,
    s: &Settings,
    variant: Option<&str>,
    o: &Outcome,
    units: &[String],
    wall: Duration,
) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{model}, variant {}, analysis `{}`: transient {} to {}, step {}, rtol {:e}, atol {:e}{}",
        variant.unwrap_or("(base)"),
        a.name,
        format_si(s.start, "s"),
        format_si(s.stop, "s"),
        format_si(s.step, "s"),
        s.rtol,
        s.atol,
        if Settings::from_accuracy_rule(a) {
            " (from periodic.rtol by the accuracy rule, docs/engine.md)"
        } else {
            ""
        }
    );
    if let Some(st) = &o.settle {
        if st.method == "shooting" {
            let mus: Vec<String> = st
                .floquet_multipliers
                .iter()
                .map(|m| {
                    if m[1] == 0.0 {
                        format!("{:.4}", m[0])
                    } else {
                        format!("{:.4}{:+.4}i", m[0], m[1])
                    }
                })
                .collect();
            let _ = writeln!(
                out,
                "periodic steady state by shooting: {}, distance to the cycle {:.1e}, {} integrated; measures over {} of the cycle, to t = {}",
                counted(st.newton_iterations, "Newton iteration"),
                st.residual.unwrap_or(f64::NAN),
                counted(st.periods_integrated, "revolution"),
                counted(st.periods, "revolution"),
                format_sig(st.time, "s", 4)
            );
            let _ = writeln!(out, "Floquet multipliers: {}", mus.join(", "));
        } else {
            let _ = writeln!(
                out,
                "{} by settling after {}, at t = {}{}",
                if st.settled {
                    "periodic steady state"
                } else {
                    "NOT settled"
                },
                counted(st.periods, "revolution"),
                format_sig(st.time, "s", 4),
                st.estimated_error
                    .map(|e| format!(" (change still to come {e:.1e})"))
                    .unwrap_or_default()
            );
        }
        if let Some(note) = &st.note {
            let _ = writeln!(out, "  note: {note}");
        }
    }
    let st = &o.stats;
    let _ = writeln!(
        out,
        "solved in {:.1} ms: {}, {} residual and {} Jacobian evaluations, {} error-test and {} convergence failures",
        wall.as_secs_f64() * 1e3,
        counted(st.steps, "step"),
        st.residual_evals,
        st.jacobian_evals,
        st.error_test_fails,
        st.nonlinear_conv_fails
    );
    if o.resets > 0 {
        let _ = writeln!(
            out,
            "{} {} states (the components' `events`)",
            counted(o.resets, "event"),
            if o.resets == 1 { "resets" } else { "reset" }
        );
    }
    if !o.columns.is_empty() && !o.rows.is_empty() && o.rows.len() > 1 {
        let w = o.columns.iter().map(|c| c.len()).max().unwrap_or(6).max(6);
        let _ = writeln!(
            out,
            "\n{:<w$}  {:>16} {:>16} {:>16} {:>16}",
            "output", "final", "mean", "min", "max"
        );
        for (c, name) in o.columns.iter().enumerate() {
            let (mean, min, max, last) = column_summary(o, c);
            let unit = units.get(c).map(String::as_str).unwrap_or("");
            let f = |v: f64| format_sig(v, unit, 6);
            let _ = writeln!(
                out,
                "{name:<w$}  {:>16} {:>16} {:>16} {:>16}",
                f(last),
                f(mean),
                f(min),
                f(max)
            );
        }
        let _ = writeln!(
            out,
            "(mean, min and max over the {})",
            counted(o.times.len(), "sample")
        );
    }
    out.push_str(&measure_table(&o.measures));
    out
}

// ----- target -----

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

// ----- several variants of one transient -----

/// One transient of each variant named, run in parallel: each one's report, and with --out
/// each one's table (`outputs_VARIANT.csv`) and one plot per output with a curve per variant
/// on a shared time axis.
fn overlay_run(ctx: &Context, analysis: &Analysis) -> ExitCode {
    let args = ctx.args;
    struct VariantRun {
        variant: Option<String>,
        model: String,
        analysis: Analysis,
        settings: Settings,
        units: Vec<String>,
        outcome: Result<Outcome, String>,
        audit: Option<bondsim::analysis::audit::Audit>,
        wall: Duration,
        /// What compiling this variant said (the first variant's was printed already).
        diagnostics: String,
    }
    let runs: Vec<VariantRun> = args
        .variants
        .par_iter()
        .enumerate()
        .map(|(i, name)| {
            let variant = as_variant(name);
            let started = Instant::now();
            let c = bondsim::compile_source(ctx.source, variant.as_deref(), ctx.sets);
            let diagnostics = if i > 0 && !c.report.items.is_empty() {
                c.report.render(ctx.file, ctx.source.text)
            } else {
                String::new()
            };
            let failed = |e: String| VariantRun {
                variant: variant.clone(),
                model: ctx.model_name.to_string(),
                analysis: analysis.clone(),
                settings: Settings::of(analysis),
                units: Vec::new(),
                outcome: Err(e),
                audit: None,
                wall: started.elapsed(),
                diagnostics: diagnostics.clone(),
            };
            let Some(p) = c.prepared else {
                let first = c.report.items.iter().find(|d| d.is_error());
                return failed(first.map_or("it does not compile".into(), |d| d.message.clone()));
            };
            let Some(an) = p.model.analyses.iter().find(|a| a.name == analysis.name) else {
                return failed(format!("it has no analysis `{}`", analysis.name));
            };
            let settings = Settings::of(an);
            let mut with_audit = an.clone();
            if args.audit {
                with_audit
                    .measures
                    .extend(bondsim::analysis::audit::measures(&p, an));
            }
            let mut outcome =
                transient::run_analysis(&p, &with_audit, &settings, true, &mut |_| {});
            let audit = match (&mut outcome, args.audit) {
                (Ok(o), true) if o.failure.is_none() => {
                    let mut a = bondsim::analysis::audit::audit(&p, o, an);
                    a.variant = variant.clone();
                    Some(a)
                }
                _ => None,
            };
            VariantRun {
                variant: variant.clone(),
                model: p.model.name.clone(),
                analysis: an.clone(),
                settings,
                units: output_units(&p, an),
                outcome: outcome.map_err(|e| e.to_string()),
                audit,
                wall: started.elapsed(),
                diagnostics,
            }
        })
        .collect();
    let mut code = ExitCode::SUCCESS;
    let mut reports = Vec::new();
    for r in &runs {
        err!("{}", r.diagnostics);
        match &r.outcome {
            Ok(o) => {
                if args.json {
                    reports.push(json_report(
                        ctx,
                        &r.analysis,
                        &r.settings,
                        r.variant.as_deref(),
                        o,
                        r.wall,
                    ));
                } else {
                    out!(
                        "{}\n",
                        text_report(
                            &r.model,
                            &r.analysis,
                            &r.settings,
                            r.variant.as_deref(),
                            o,
                            &r.units,
                            r.wall
                        )
                    );
                    if let Some(a) = &r.audit {
                        out!("{}\n", audit_text(a));
                    }
                }
                if let Some(f) = &o.failure {
                    errln!(
                        "error[E502]: the run of `{}` for variant `{}` stopped early: {f}",
                        r.analysis.name,
                        variant_label(r.variant.as_deref())
                    );
                    code = ExitCode::from(1);
                }
                for w in &o.warnings {
                    errln!(
                        "warning: variant `{}`: {w}",
                        variant_label(r.variant.as_deref())
                    );
                }
                if let Some(s) = o.settle.as_ref().filter(|s| !s.settled) {
                    errln!(
                        "warning: variant `{}`: `{}` did not reach periodic steady state by t = {} ({} revolutions); its measures are over the last revolutions run",
                        variant_label(r.variant.as_deref()),
                        r.analysis.name,
                        format_si(s.time, "s"),
                        s.periods
                    );
                }
            }
            Err(e) => {
                errln!(
                    "error: variant `{}` could not be run: {e}",
                    variant_label(r.variant.as_deref())
                );
                code = ExitCode::from(1);
            }
        }
    }
    if args.json {
        out_json!(&serde_json::json!({
            "provenance": ctx.provenance.json(serde_json::Value::Null, &[]),
            "runs": reports,
        }));
    }
    if let Some(dir) = &args.out {
        let done: Vec<OverlaidRun> = runs
            .iter()
            .filter_map(|r| {
                Some(OverlaidRun {
                    variant: variant_label(r.variant.as_deref()),
                    outcome: r.outcome.as_ref().ok()?,
                    units: &r.units,
                    settings: &r.settings,
                    analysis: &r.analysis,
                })
            })
            .collect();
        if let Err(e) = overlay_files(ctx, dir, &analysis.name, &done) {
            errln!("error: {e}");
            return ExitCode::from(2);
        }
        let audits: Vec<bondsim::analysis::audit::Audit> =
            runs.iter().filter_map(|r| r.audit.clone()).collect();
        if !audits.is_empty() {
            if let Err(e) = audit_plot(dir, ctx.model_name, &audits) {
                errln!("error: {e}");
                return ExitCode::from(2);
            }
        }
    }
    code
}

/// Each variant's samples as `outputs_VARIANT.csv`, and one SVG per output (`COMP_VAR.svg`)
/// with a curve per variant that has that output.
struct OverlaidRun<'a> {
    variant: &'a str,
    outcome: &'a Outcome,
    units: &'a [String],
    settings: &'a Settings,
    analysis: &'a Analysis,
}

fn overlay_files(
    ctx: &Context,
    dir: &Path,
    analysis: &str,
    runs: &[OverlaidRun],
) -> Result<(), String> {
    use bondsim::output::files::file_in;
    let model = ctx.model_name;
    for r in runs {
        let csv = file_in(dir, &["outputs", r.variant], "csv")?;
        write_csv(ctx, &csv, r.outcome, r.units, r.settings, r.analysis)?;
    }
    let mut columns: Vec<(String, String)> = Vec::new();
    for OverlaidRun {
        outcome: o, units, ..
    } in runs
    {
        for (c, name) in o.columns.iter().enumerate() {
            if !columns.iter().any(|x| &x.0 == name) {
                columns.push((name.clone(), units.get(c).cloned().unwrap_or_default()));
            }
        }
    }
    for (name, unit) in &columns {
        let series: Vec<Series> = runs
            .iter()
            .filter_map(|r| {
                let o = r.outcome;
                let c = o.columns.iter().position(|x| x == name)?;
                Some(Series {
                    label: r.variant.to_string(),
                    points: o
                        .times
                        .iter()
                        .zip(&o.rows)
                        .map(|(t, r)| (*t, r[c]))
                        .collect(),
                })
            })
            .collect();
        let file = file_in(dir, &[&name.replace('.', "_")], "svg")?;
        line_plot(
            &file,
            &format!("{model}, `{analysis}`: {name}"),
            "t [s]",
            &axis_label(name, unit),
            &series,
            false,
        )?;
    }
    Ok(())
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
        .map(|o| {
            let (comp, var) =
                bondsim::validate::split_ref(&o.0, |n| p.model.component(n).is_some())
                    .unwrap_or((&o.0, ""));
            let dim = p
                .model
                .component(comp)
                .and_then(|(_, c)| c.variable_dim(var));
            bondsim::output::unit_of(dim)
        })
        .collect()
}

fn target(ctx: &Context, p: &Prepared, a: &Analysis) -> ExitCode {
    let Some(spec) = &a.target else {
        return ExitCode::from(2);
    };
    let started = Instant::now();
    let variants = variants_of(ctx, &spec.variants);
    let results: Vec<TargetResult> = variants
        .par_iter()
        .map(|v| study::run_target(ctx.source, ctx.sets, spec, v.as_deref()))
        .collect();
    let wall = started.elapsed();
    let unit_of_param = p
        .model
        .parameters
        .iter()
        .find(|x| x.name == spec.parameter)
        .and_then(|x| x.dim.known())
        .map(|d| bondsim::output::unit_of(Some(d)))
        .unwrap_or_default();
    if let Some(dir) = &ctx.args.out {
        let path = match bondsim::output::files::file_in(dir, &[&a.name], "csv") {
            Ok(path) => path,
            Err(e) => {
                errln!("error: {e}");
                return ExitCode::from(2);
            }
        };
        let measure_unit = results
            .iter()
            .flat_map(|r| &r.measures)
            .find(|m| m.name == spec.measure)
            .map(|m| m.unit.clone())
            .unwrap_or_default();
        let columns = [
            column("variant", ""),
            column("iteration", ""),
            column("parameter", &unit_of_param),
            column("measure", &measure_unit),
        ];
        if let Err(e) = write_target_csv(&path, &header(ctx, &columns), &results) {
            errln!("error: cannot write {}: {e}", path.display());
            return ExitCode::from(2);
        }
        if let Err(e) = write_meta(
            ctx,
            &path,
            serde_json::json!({ "name": a.name, "type": "target" }),
            &columns,
        ) {
            errln!("error: {e}");
            return ExitCode::from(2);
        }
    }
    if ctx.args.json {
        let mut measures = serde_json::Map::new();
        for r in &results {
            let prefix = if results.len() > 1 {
                format!("{}.", r.variant.as_deref().unwrap_or("base"))
            } else {
                String::new()
            };
            measures.insert(format!("{prefix}{}", r.parameter), json_number(r.value));
            for m in &r.measures {
                measures.insert(
                    format!("{prefix}{}", m.name),
                    json_measure(m.value, m.complete),
                );
            }
        }
        let v = serde_json::json!({
            "model": p.model.name,
            "file": ctx.file,
            "analysis": { "name": a.name, "type": "target", "runs": spec.analysis,
                          "parameter": spec.parameter, "measure": spec.measure, "value": spec.value,
                          "bracket": [spec.bracket.0, spec.bracket.1], "tol": spec.tol },
            "set": set_map(ctx.sets),
            "wall_time_s": wall.as_secs_f64(),
            "measures": measures,
            "targets": results,
        });
        let mut v = v;
        v["provenance"] = ctx.provenance.json(serde_json::Value::Null, &[]);
        out_json!(&v);
    } else {
        out!("{}", target_text(p, a, &results, &unit_of_param, wall));
    }
    for r in &results {
        for w in &r.warnings {
            errln!(
                "warning: target `{}` for variant {}: {w}",
                a.name,
                r.variant.as_deref().unwrap_or("(base)")
            );
        }
    }
    if results.iter().any(|r| !r.converged) {
        for r in results.iter().filter(|r| !r.converged) {
            errln!(
                "error: target `{}` for variant {}: {}",
                a.name,
                r.variant.as_deref().unwrap_or("(base)"),
                r.problem.as_deref().unwrap_or("did not converge")
            );
        }
        return ExitCode::from(1);
    }
    ExitCode::SUCCESS
}

fn target_text(
    p: &Prepared,
    a: &Analysis,
    results: &[TargetResult],
    unit: &str,
    wall: Duration,
) -> String {
    let mut out = String::new();
    let Some(spec) = &a.target else { return out };
    let goal_unit = results
        .iter()
        .flat_map(|r| r.measures.iter())
        .find(|m| m.name == spec.measure)
        .map(|m| m.unit.clone())
        .unwrap_or_default();
    let _ = writeln!(
        out,
        "{}: target `{}`, {} such that `{}` of `{}` = {}  ({} in {:.2} s)",
        p.model.name,
        a.name,
        spec.parameter,
        spec.measure,
        spec.analysis,
        format_sig(spec.value, &goal_unit, 6),
        counted(
            results.iter().map(|r| r.iterations.len()).sum::<usize>(),
            "run"
        ),
        wall.as_secs_f64()
    );
    let names: Vec<String> = results
        .iter()
        .flat_map(|r| r.measures.iter().map(|m| m.name.clone()))
        .fold(Vec::new(), |mut acc, n| {
            if !acc.contains(&n) {
                acc.push(n);
            }
            acc
        });
    let _ = write!(
        out,
        "\n{:<14} {:>14} {:>6}",
        "variant", spec.parameter, "runs"
    );
    for n in &names {
        let _ = write!(out, " {n:>16}");
    }
    let _ = writeln!(out);
    for r in results {
        let _ = write!(
            out,
            "{:<14} {:>14} {:>6}",
            r.variant.as_deref().unwrap_or("(base)"),
            format_sig(r.value, unit, 6),
            r.iterations.len()
        );
        for n in &names {
            let v = r.measures.iter().find(|m| &m.name == n);
            let _ = write!(
                out,
                " {:>16}",
                v.map(|m| format_sig(m.value, &m.unit, 6))
                    .unwrap_or_else(|| "-".into())
            );
        }
        let _ = writeln!(out);
    }
    // Each variant against the first: the saving the thesis reports.
    if results.len() > 1 && results.iter().all(|r| r.converged) {
        let reference = &results[0];
        let _ = writeln!(
            out,
            "\nchange against `{}` (the first variant listed):",
            reference.variant.as_deref().unwrap_or("(base)")
        );
        for r in &results[1..] {
            let mut parts = Vec::new();
            for m in &r.measures {
                if let Some(base) = reference.measures.iter().find(|x| x.name == m.name) {
                    if base.value != 0.0 && m.name != spec.measure {
                        parts.push(format!(
                            "{} {:+.2} %",
                            m.name,
                            100.0 * (m.value / base.value - 1.0)
                        ));
                    }
                }
            }
            let _ = writeln!(
                out,
                "  {}: {}",
                r.variant.as_deref().unwrap_or("(base)"),
                parts.join(", ")
            );
        }
    }
    out
}

fn write_target_csv(
    path: &Path,
    header: &[String],
    results: &[TargetResult],
) -> std::io::Result<()> {
    use bondsim::output::csv::{Cell, Writer};
    bondsim::output::files::write_atomic_with(path, |w| {
        let mut w = Writer::new(w);
        w.header(header.iter().map(String::as_str))?;
        for r in results {
            for (i, it) in r.iterations.iter().enumerate() {
                w.row([
                    Cell::Text(r.variant.as_deref().unwrap_or("base")),
                    Cell::Int(i + 1),
                    Cell::Num(it.parameter),
                    Cell::Num(it.measure),
                ])?;
            }
        }
        w.finish()
    })
}

// ----- sweep -----

fn sweep(ctx: &Context, p: &Prepared, a: &Analysis) -> ExitCode {
    let Some(spec) = &a.sweep else {
        return ExitCode::from(2);
    };
    let mut spec = spec.clone();
    spec.variants = variants_of(ctx, &spec.variants);
    let Some(inner) = p.model.analyses.iter().find(|x| x.name == spec.analysis) else {
        return ExitCode::from(2);
    };
    let total = study::grid(&spec).len() as u64;
    let bar = indicatif::ProgressBar::new(total);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "  {bar:40} {pos}/{len} runs, {elapsed} elapsed, {eta} to go",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let started = Instant::now();
    let rows = study::run_sweep(ctx.source, ctx.sets, &spec, inner, &|| bar.inc(1));
    bar.finish_and_clear();
    let wall = started.elapsed();
    let wanted: Vec<String> = if spec.measures.is_empty() {
        rows.iter()
            .flat_map(|r| r.measures.iter().map(|m| m.name.clone()))
            .fold(Vec::new(), |mut acc, n| {
                if !acc.contains(&n) {
                    acc.push(n);
                }
                acc
            })
    } else {
        spec.measures.clone()
    };
    let target_param = inner.target.as_ref().map(|t| t.parameter.clone());
    if let Some(dir) = &ctx.args.out {
        if let Err(e) = sweep_files(
            ctx,
            dir,
            p,
            a,
            &spec,
            &rows,
            &wanted,
            target_param.as_deref(),
        ) {
            errln!("error: {e}");
            return ExitCode::from(2);
        }
    }
    if ctx.args.json {
        let v = serde_json::json!({
            "model": p.model.name,
            "file": ctx.file,
            "analysis": { "name": a.name, "type": "sweep", "runs": spec.analysis,
                          "parameters": spec.parameters.iter().map(|(n, v)| serde_json::json!({ "name": n, "values": v })).collect::<Vec<_>>() },
            "set": set_map(ctx.sets),
            "wall_time_s": wall.as_secs_f64(),
            "measures": serde_json::Map::new(),
            "rows": rows.iter().map(|r| {
                let mut m = measures_json(&r.measures);
                if let (Some(t), Some(name)) = (&r.target, &target_param) {
                    m.insert(name.clone(), json_number(t.value));
                }
                serde_json::json!({
                    "variant": r.variant,
                    "parameters": r.parameters.iter().map(|(n, v)| (n.clone(), json_number(*v))).collect::<serde_json::Map<_, _>>(),
                    "measures": m,
                    "runs": r.target.as_ref().map(|t| t.iterations.len()).unwrap_or(1),
                    "problem": r.problem,
                    "warnings": r.warnings,
                    "from_rest": r.from_rest.as_ref().map(|ms| measures_json(ms)),
                })
            }).collect::<Vec<_>>(),
        });
        let mut v = v;
        v["provenance"] = ctx.provenance.json(serde_json::Value::Null, &[]);
        out_json!(&v);
    } else {
        out!(
            "{}",
            sweep_text(p, a, &rows, &wanted, target_param.as_deref(), wall)
        );
    }
    for r in rows.iter().filter(|r| !r.warnings.is_empty()) {
        let at: Vec<String> = r
            .parameters
            .iter()
            .map(|(n, v)| format!("{n} = {v}"))
            .collect();
        for w in &r.warnings {
            errln!(
                "warning: sweep `{}`, variant {}, {}: {w}",
                a.name,
                r.variant.as_deref().unwrap_or("(base)"),
                at.join(", ")
            );
        }
    }
    let failed: Vec<&SweepRow> = rows.iter().filter(|r| r.problem.is_some()).collect();
    for r in &failed {
        let at: Vec<String> = r
            .parameters
            .iter()
            .map(|(n, v)| format!("{n} = {v}"))
            .collect();
        errln!(
            "warning: sweep `{}`, variant {}, {}: {}",
            a.name,
            r.variant.as_deref().unwrap_or("(base)"),
            at.join(", "),
            r.problem.as_deref().unwrap_or("")
        );
    }
    if !failed.is_empty() {
        return ExitCode::from(1);
    }
    ExitCode::SUCCESS
}

fn row_value(r: &SweepRow, name: &str, target_param: Option<&str>) -> Option<(f64, String)> {
    if Some(name) == target_param {
        return r.target.as_ref().map(|t| (t.value, String::new()));
    }
    r.measures
        .iter()
        .find(|m| m.name == name)
        .map(|m| (m.value, m.unit.clone()))
}

fn sweep_text(
    p: &Prepared,
    a: &Analysis,
    rows: &[SweepRow],
    wanted: &[String],
    target_param: Option<&str>,
    wall: Duration,
) -> String {
    let mut out = String::new();
    let runs: usize = rows
        .iter()
        .map(|r| r.target.as_ref().map(|t| t.iterations.len()).unwrap_or(1))
        .sum();
    let _ = writeln!(
        out,
        "{}: sweep `{}`: {}, {} in {:.2} s on {}",
        p.model.name,
        a.name,
        counted(rows.len(), "point"),
        counted(runs, "run"),
        wall.as_secs_f64(),
        counted(rayon::current_num_threads(), "thread")
    );
    let pnames: Vec<String> = rows
        .first()
        .map(|r| r.parameters.iter().map(|x| x.0.clone()).collect())
        .unwrap_or_default();
    let mut cols: Vec<String> = target_param
        .map(|t| vec![t.to_string()])
        .unwrap_or_default();
    cols.extend(wanted.iter().cloned());
    let _ = write!(out, "\n{:<12}", "variant");
    for n in pnames.iter().chain(cols.iter()) {
        let _ = write!(out, " {n:>14}");
    }
    let _ = writeln!(out);
    for r in rows {
        let _ = write!(out, "{:<12}", r.variant.as_deref().unwrap_or("(base)"));
        for (_, v) in &r.parameters {
            let _ = write!(out, " {:>14}", format_sig(*v, "", 5));
        }
        for c in &cols {
            let cell = match row_value(r, c, target_param) {
                Some((v, unit)) => format_sig(v, &unit, 5),
                None => "-".into(),
            };
            let _ = write!(out, " {cell:>14}");
        }
        if !r.warnings.is_empty() {
            // The warnings themselves go to stderr; the row says it has one.
            let _ = write!(out, "  (!)");
        }
        let _ = writeln!(out);
    }
    if rows.iter().any(|r| !r.warnings.is_empty()) {
        let _ = writeln!(out, "(!): a warning for this row, printed on stderr");
    }
    out
}

/// CSV of the table; one SVG per measure against the first swept parameter, one curve per
/// variant; with two or more variants also the change of each against the first (the saving).
#[allow(clippy::too_many_arguments)]
fn sweep_files(
    ctx: &Context,
    dir: &Path,
    p: &Prepared,
    a: &Analysis,
    spec: &bondsim::validate::SweepSpec,
    rows: &[SweepRow],
    wanted: &[String],
    target_param: Option<&str>,
) -> Result<(), String> {
    use bondsim::output::csv::{Cell, Writer};
    use bondsim::output::files::file_in;
    let path = file_in(dir, &[&a.name], "csv")?;
    let pnames: Vec<&str> = spec.parameters.iter().map(|x| x.0.as_str()).collect();
    let mut cols: Vec<String> = target_param
        .map(|t| vec![t.to_string()])
        .unwrap_or_default();
    cols.extend(wanted.iter().cloned());
    let unit_of_parameter = |name: &str| {
        p.model
            .parameters
            .iter()
            .find(|x| x.name == name)
            .and_then(|x| x.dim.known())
            .map(|d| bondsim::output::unit_of(Some(d)))
            .unwrap_or_default()
    };
    let columns: Vec<Column> = std::iter::once(column("variant", ""))
        .chain(pnames.iter().map(|n| column(n, &unit_of_parameter(n))))
        .chain(cols.iter().map(|c| {
            let unit = if Some(c.as_str()) == target_param {
                unit_of_parameter(c)
            } else {
                rows.iter()
                    .find_map(|r| row_value(r, c, target_param))
                    .map(|v| v.1)
                    .unwrap_or_default()
            };
            column(c, &unit)
        }))
        .collect();
    let names = header(ctx, &columns);
    bondsim::output::files::write_atomic_with(&path, |w| {
        let mut w = Writer::new(w);
        w.header(names.iter().map(String::as_str))?;
        for r in rows {
            let ps = r.parameters.iter().map(|x| Cell::Num(x.1));
            let cs = cols.iter().map(|c| match row_value(r, c, target_param) {
                Some(v) => Cell::Num(v.0),
                None => Cell::Empty,
            });
            let variant = Cell::Text(r.variant.as_deref().unwrap_or("base"));
            w.row(std::iter::once(variant).chain(ps).chain(cs))?;
        }
        w.finish()
    })
    .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    write_meta(
        ctx,
        &path,
        serde_json::json!({ "name": a.name, "type": "sweep", "runs": spec.analysis }),
        &columns,
    )?;
    let Some((xname, _)) = spec.parameters.first() else {
        return Ok(());
    };
    // The swept parameter in the unit the model writes it in (`Tc` in mN*m, `f_drive` in Hz).
    let written = p
        .model
        .parameters
        .iter()
        .find(|x| &x.name == xname)
        .and_then(|x| bondsim::output::written_unit(&x.text));
    let (xunit, xscale) = written.unwrap_or_default();
    let xscale = if xscale > 0.0 { xscale } else { 1.0 };
    let xlabel = if xunit.is_empty() {
        xname.clone()
    } else {
        format!("{xname} [{xunit}]")
    };
    let variants: Vec<Option<String>> = spec.variants.clone();
    for c in &cols {
        let unit = rows
            .iter()
            .find_map(|r| row_value(r, c, target_param))
            .map(|v| v.1)
            .unwrap_or_default();
        let series: Vec<Series> = variants
            .iter()
            .map(|v| Series {
                label: v.clone().unwrap_or_else(|| "base".into()),
                points: rows
                    .iter()
                    .filter(|r| &r.variant == v)
                    .filter_map(|r| {
                        Some((r.parameters.first()?.1, row_value(r, c, target_param)?.0))
                    })
                    .collect(),
            })
            .collect();
        let file = file_in(dir, &[&a.name, c], "svg")?;
        let ylabel = if unit.is_empty() {
            c.clone()
        } else {
            format!("{c} [{unit}]")
        };
        line_plot(
            &file,
            &format!("{}: {c} against {xname}", p.model.name),
            &xlabel,
            &ylabel,
            &series,
            true,
        )?;
        if variants.len() > 1 {
            let reference = &variants[0];
            let changes: Vec<Series> = variants[1..]
                .iter()
                .map(|v| Series {
                    label: format!(
                        "{} against {}",
                        v.as_deref().unwrap_or("base"),
                        reference.as_deref().unwrap_or("base")
                    ),
                    points: rows
                        .iter()
                        .filter(|r| &r.variant == v)
                        .filter_map(|r| {
                            let x = r.parameters.first()?.1 / xscale;
                            let base = rows.iter().find(|b| {
                                &b.variant == reference && b.parameters == r.parameters
                            })?;
                            let (vb, _) = row_value(base, c, target_param)?;
                            let (vv, _) = row_value(r, c, target_param)?;
                            Some((x, 100.0 * (1.0 - vv / vb)))
                        })
                        .collect(),
                })
                .collect();
            let file = file_in(dir, &[&a.name, c, "saving"], "svg")?;
            line_plot(
                &file,
                &format!(
                    "{}: reduction of {c} against {}",
                    p.model.name,
                    reference.as_deref().unwrap_or("base")
                ),
                &xlabel,
                &format!("reduction of {c} [%]"),
                &changes,
                true,
            )?;
        }
    }
    Ok(())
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

//! One transient: its run, its report, its audit and its files.

use super::*;

pub(super) fn transient_run(ctx: &Context, p: &Prepared, analysis: &Analysis) -> ExitCode {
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
        crate::bondsim_cli::verify::verify(
            p, analysis, &settings, &outcome, ctx.source, variant, ctx.sets,
        )
    } else {
        Vec::new()
    };
    let accuracy = crate::bondsim_cli::verify::accuracy(analysis);
    let (verify_text, verify_warnings) = crate::bondsim_cli::verify::text(&checks, accuracy);
    if args.json {
        let mut report = json_report(ctx, analysis, &settings, variant, &outcome, wall);
        if args.verify {
            report["verify"] = crate::bondsim_cli::verify::json(&checks, accuracy);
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

pub(super) fn audit_text(a: &bondsim::analysis::audit::Audit) -> String {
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

pub(super) fn variant_names(source: &str) -> Vec<String> {
    let mut report = bondsim::diagnostics::Report::default();
    bondsim::model::read(source, &mut report)
        .map(|m| m.variants.iter().map(|v| v.name.value.clone()).collect())
        .unwrap_or_default()
}

pub(super) fn same_audit(
    a: &bondsim::analysis::audit::Audit,
    b: &bondsim::analysis::audit::Audit,
) -> bool {
    a.lines.len() == b.lines.len()
        && a.lines.iter().zip(&b.lines).all(|(x, y)| {
            // The same model run again: equal to the solver's tolerance, not bit for bit.
            x.component == y.component && (x.power - y.power).abs() <= 1e-6 * b.supplied.abs()
        })
}

/// The audit of one variant: its own compile and run of the same analysis.
pub(super) fn audit_variant(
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
pub(super) fn audit_plot(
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
pub(super) fn write_csv(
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

pub(super) fn transient_files(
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
pub(super) fn column_summary(o: &Outcome, c: usize) -> (f64, f64, f64, f64) {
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

pub(super) fn analysis_json(a: &Analysis, s: &Settings) -> serde_json::Value {
    serde_json::json!({
        "name": a.name, "type": a.kind, "start": s.start, "stop": s.stop, "step": s.step,
        "rtol": s.rtol, "atol": s.atol, "max_step": s.max_step,
        "error_test": if s.error_test_all { "all" } else { "states" },
    })
}

pub(super) fn json_report(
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

pub(super) fn text_report(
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

//! Several variants of one transient, run in parallel and overlaid on one plot per output.

use super::*;

/// One transient of each variant named, run in parallel: each one's report, and with --out
/// each one's table (`outputs_VARIANT.csv`) and one plot per output with a curve per variant
/// on a shared time axis.
pub(super) fn overlay_run(ctx: &Context, analysis: &Analysis) -> ExitCode {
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
pub(super) struct OverlaidRun<'a> {
    variant: &'a str,
    outcome: &'a Outcome,
    units: &'a [String],
    settings: &'a Settings,
    analysis: &'a Analysis,
}

pub(super) fn overlay_files(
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

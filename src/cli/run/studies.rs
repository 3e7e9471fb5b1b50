//! Targets and sweeps: their runs, tables, reports and plots.

use super::*;
use bondsim::analysis::study::row_value;
use bondsim::output::shards::SummaryRow;

pub(super) fn target(ctx: &Context, p: &Prepared, a: &Analysis) -> ExitCode {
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
    let unit_of_param = p.parameter_unit(&spec.parameter);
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

pub(super) fn target_text(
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

pub(super) fn write_target_csv(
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

pub(super) fn sweep(ctx: &Context, p: &Prepared, a: &Analysis) -> ExitCode {
    let Some(spec) = &a.sweep else {
        return ExitCode::from(2);
    };
    let mut spec = spec.clone();
    spec.variants = variants_of(ctx, &spec.variants);
    let Some(inner) = p.model.analyses.iter().find(|x| x.name == spec.analysis) else {
        return ExitCode::from(2);
    };
    let total = study::study_points(&spec, ctx.shard).0.len() as u64;
    let bar = indicatif::ProgressBar::new(total);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "  {bar:40} {pos}/{len} runs, {elapsed} elapsed, {eta} to go",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let started = Instant::now();
    let rows = study::run_sweep_shard(ctx.source, ctx.sets, &spec, inner, ctx.shard, &|| {
        bar.inc(1)
    });
    bar.finish_and_clear();
    let wall = started.elapsed();
    let wanted = study::reported_measures(&spec, &rows);
    let target_param = inner.target.as_ref().map(|t| t.parameter.clone());
    let mut summary = None;
    if let Some(dir) = &ctx.args.out {
        match sweep_files(
            ctx,
            dir,
            p,
            a,
            &spec,
            &rows,
            &wanted,
            target_param.as_deref(),
        ) {
            Ok(s) => summary = s,
            Err(e) => {
                errln!("error: {e}");
                return ExitCode::from(2);
            }
        }
    }
    // A whole Monte Carlo study is reported by its summary; without --out it is computed from
    // the rows as the table file would hold them (the same numbers).
    if spec.monte_carlo.is_some() && ctx.shard.is_none() && summary.is_none() {
        summary = Some(summary_of_rows(&rows, &wanted));
    }
    if ctx.args.json {
        let v = serde_json::json!({
            "model": p.model.name,
            "file": ctx.file,
            "analysis": study_settings(a, &spec, &wanted),
            "shard": ctx.shard.map(|s| shard_json(s, &spec, rows.len())),
            "summary": summary.as_ref().map(|rows| rows.iter().map(|r| serde_json::json!({
                "variant": r.variant, "measure": r.measure, "unit": r.unit,
                "runs": r.summary.runs, "missing": r.summary.missing,
                "mean": json_number(r.summary.mean), "sd": json_number(r.summary.sd),
                "min": json_number(r.summary.min), "max": json_number(r.summary.max),
                "quantiles": r.summary.quantiles.iter().map(|(q, v)| (format!("{q}"), json_number(*v))).collect::<serde_json::Map<_, _>>(),
            })).collect::<Vec<_>>()),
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
    } else if let Some(summary) = &summary {
        out!("{}", monte_carlo_text(p, a, &spec, &rows, summary, wall));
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

pub(super) fn sweep_text(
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
pub(super) fn sweep_files(
    ctx: &Context,
    dir: &Path,
    p: &Prepared,
    a: &Analysis,
    spec: &bondsim::validate::SweepSpec,
    rows: &[SweepRow],
    wanted: &[String],
    target_param: Option<&str>,
) -> Result<Option<Vec<SummaryRow>>, String> {
    use bondsim::output::csv::{Cell, Writer};
    use bondsim::output::files::file_in;
    let stem = match ctx.shard {
        Some(s) => bondsim::output::shards::part_stem(&a.name, s.index, s.count),
        None => a.name.clone(),
    };
    let path = file_in(dir, &[&stem], "csv")?;
    let pnames: Vec<&str> = spec.parameters.iter().map(|x| x.0.as_str()).collect();
    let mut cols: Vec<String> = target_param
        .map(|t| vec![t.to_string()])
        .unwrap_or_default();
    cols.extend(wanted.iter().cloned());
    let unit_of_parameter = |name: &str| p.parameter_unit(name);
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
    let mut record = ctx
        .provenance
        .json(study_settings(a, spec, wanted), &columns);
    if let Some(s) = ctx.shard {
        // A part's table alone: the plots and the summary are made from the merged table.
        record["shard"] = shard_json(s, spec, rows.len());
        bondsim::output::metadata::write(&bondsim::output::metadata::sidecar(&path), &record)?;
        return Ok(None);
    }
    bondsim::output::metadata::write(&bondsim::output::metadata::sidecar(&path), &record)?;
    if spec.monte_carlo.is_some() {
        let (summary, _) = bondsim::output::shards::monte_carlo_summary(&path, &record)?;
        return Ok(Some(summary));
    }
    let Some((xname, _)) = spec.parameters.first() else {
        return Ok(None);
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
    Ok(None)
}

/// What a study's table is, for its record and `--json`: a sweep's grid, or a Monte Carlo
/// study's sampling and the measures its summary covers.
fn study_settings(
    a: &Analysis,
    spec: &bondsim::validate::SweepSpec,
    wanted: &[String],
) -> serde_json::Value {
    match &spec.monte_carlo {
        Some(mc) => serde_json::json!({
            "name": a.name, "type": "monte_carlo", "runs": spec.analysis,
            "samples": mc.samples, "seed": mc.seed, "bins": mc.bins,
            "variants": spec.variants.iter().map(|v| v.as_deref().unwrap_or("base")).collect::<Vec<_>>(),
            "parameters": mc.distributions.iter().map(|(n, d)| {
                let mut v = serde_json::to_value(d).unwrap_or_default();
                v["name"] = n.clone().into();
                v
            }).collect::<Vec<_>>(),
            "measures": wanted,
        }),
        None => serde_json::json!({
            "name": a.name, "type": "sweep", "runs": spec.analysis,
            "parameters": spec.parameters.iter().map(|(n, v)| serde_json::json!({ "name": n, "values": v })).collect::<Vec<_>>(),
        }),
    }
}

/// A part's place in the whole study (`shard` of its record).
fn shard_json(
    s: study::Shard,
    spec: &bondsim::validate::SweepSpec,
    rows: usize,
) -> serde_json::Value {
    // The first row of this part in the whole table: the rows of the parts before it.
    let first: usize = (1..s.index)
        .map(|k| {
            study::study_points(
                spec,
                Some(study::Shard {
                    index: k,
                    count: s.count,
                }),
            )
            .0
            .len()
        })
        .sum();
    serde_json::json!({ "index": s.index, "count": s.count, "first_row": first, "rows": rows, "of": study::study_size(spec) })
}

/// The summary of a Monte Carlo study from its rows (the numbers its table holds).
fn summary_of_rows(rows: &[SweepRow], wanted: &[String]) -> Vec<SummaryRow> {
    let mut variants: Vec<String> = Vec::new();
    for r in rows {
        let v = r.variant.clone().unwrap_or_else(|| "base".into());
        if !variants.contains(&v) {
            variants.push(v);
        }
    }
    let mut out = Vec::new();
    for v in &variants {
        for m in wanted {
            let of_variant = rows
                .iter()
                .filter(|r| r.variant.as_deref().unwrap_or("base") == v);
            let values: Vec<f64> = of_variant
                .clone()
                .map(|r| row_value(r, m, None).map_or(f64::NAN, |x| x.0))
                .collect();
            let unit = of_variant
                .filter_map(|r| row_value(r, m, None))
                .map(|x| x.1)
                .next()
                .unwrap_or_default();
            out.push(SummaryRow {
                variant: v.clone(),
                measure: m.clone(),
                unit,
                summary: bondsim::analysis::montecarlo::summarize(&values),
            });
        }
    }
    out
}

/// The report of a whole Monte Carlo study: each measure's spread per variant.
fn monte_carlo_text(
    p: &Prepared,
    a: &Analysis,
    spec: &bondsim::validate::SweepSpec,
    rows: &[SweepRow],
    summary: &[SummaryRow],
    wall: Duration,
) -> String {
    let mut out = String::new();
    let Some(mc) = &spec.monte_carlo else {
        return out;
    };
    let _ = writeln!(
        out,
        "{}: Monte Carlo study `{}`: {} of `{}` (seed {}), {} in {:.2} s on {}",
        p.model.name,
        a.name,
        counted(mc.samples, "sample"),
        spec.analysis,
        mc.seed,
        counted(rows.len(), "run"),
        wall.as_secs_f64(),
        counted(rayon::current_num_threads(), "thread")
    );
    for (name, d) in &mc.distributions {
        // In the unit the model writes the parameter in (`f_res` in Hz, not rad/s).
        let param = p.model.parameters.iter().find(|x| &x.name == name);
        let (unit, scale) = param
            .and_then(|x| bondsim::output::written_unit(&x.text))
            .or_else(|| {
                param
                    .and_then(|x| x.dim.known())
                    .map(|d| (bondsim::output::unit_of(Some(d)), 1.0))
            })
            .unwrap_or_else(|| (String::new(), 1.0));
        let f = |x: f64| {
            format!("{} {unit}", format_sig(x / scale, "", 5))
                .trim_end()
                .to_string()
        };
        let _ = writeln!(
            out,
            "  {name}: {}",
            match *d {
                bondsim::validate::Distribution::Normal { mean, sd } =>
                    format!("normal, mean {}, sd {}", f(mean), f(sd)),
                bondsim::validate::Distribution::Uniform { from, to } =>
                    format!("uniform from {} to {}", f(from), f(to)),
                bondsim::validate::Distribution::Lognormal { median, sigma } => format!(
                    "lognormal, median {}, sigma of ln {}",
                    f(median),
                    format_sig(sigma, "", 4)
                ),
            }
        );
    }
    let _ = writeln!(
        out,
        "\n{:<12} {:<10} {:>6} {:>12} {:>12} {:>12} {:>12} {:>12} {:>12} {:>12}",
        "variant", "measure", "runs", "mean", "sd", "min", "5 %", "median", "95 %", "max"
    );
    for r in summary {
        let s = &r.summary;
        let q = |p: f64| {
            s.quantiles
                .iter()
                .find(|x| x.0 == p)
                .map_or(f64::NAN, |x| x.1)
        };
        let f = |x: f64| format_sig(x, &r.unit, 5);
        let _ = writeln!(
            out,
            "{:<12} {:<10} {:>6} {:>12} {:>12} {:>12} {:>12} {:>12} {:>12} {:>12}",
            r.variant,
            r.measure,
            s.runs,
            f(s.mean),
            f(s.sd),
            f(s.min),
            f(q(0.05)),
            f(q(0.5)),
            f(q(0.95)),
            f(s.max)
        );
    }
    let missing: usize = summary.iter().map(|r| r.summary.missing).max().unwrap_or(0);
    if missing > 0 {
        let _ = writeln!(
            out,
            "({} gave no value; left out of the statistics)",
            counted(missing, "run")
        );
    }
    out
}

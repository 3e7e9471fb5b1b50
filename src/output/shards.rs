//! A study's table in parts, and what is made from the whole table: `bondsim run --shard I/N`
//! writes part I, `bondsim merge DIR` joins the parts, and the summary of a Monte Carlo study
//! (quantiles per variant and measure, histograms) is computed from the table file alone.
//!
//! Contract: part I of N of study NAME is `NAME_part-I-of-N.csv` with its `.meta.json`, which
//! holds the whole study's provenance plus `shard` (`index`, `count`, `first_row`, `rows`,
//! `of`). [`merge`] joins a folder's complete sets of parts: every part present once, the same
//! header, the same provenance; the rows in part order make `NAME.csv`, byte for byte the table
//! one unsharded run writes (rows are written by the same writer in the same order), and
//! `NAME.meta.json` is the parts' record without `shard`. A Monte Carlo table's summary
//! ([`monte_carlo_summary`]) is read back from the table file both after a whole run and
//! after a merge, so the two give the same bytes. Nothing is written when a set is incomplete
//! or inconsistent; the error names what is missing.

use super::files::{file_in, write_atomic};
use super::metadata::{self, header_cell, Column};
use crate::analysis::montecarlo::{summarize, QUANTILES};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The file stem of part `index` of `count` of a study.
pub fn part_stem(study: &str, index: usize, count: usize) -> String {
    format!("{study}_part-{index}-of-{count}")
}

/// (study, index, count) of a part's file name (`NAME_part-I-of-N.csv`).
fn parse_part(file_name: &str) -> Option<(String, usize, usize)> {
    let stem = file_name.strip_suffix(".csv")?;
    let (study, part) = stem.rsplit_once("_part-")?;
    let (i, n) = part.split_once("-of-")?;
    let (i, n) = (i.parse().ok()?, n.parse().ok()?);
    (!study.is_empty() && i >= 1 && i <= n).then(|| (study.to_string(), i, n))
}

/// What [`merge`] wrote for one study.
#[derive(Debug)]
pub struct Merged {
    pub study: String,
    pub parts: usize,
    pub rows: usize,
    pub files: Vec<PathBuf>,
}

/// Joins every complete set of parts in `dir` (see the module's contract).
pub fn merge(dir: &Path) -> Result<Vec<Merged>, String> {
    let entries =
        std::fs::read_dir(dir).map_err(|e| format!("cannot read {}: {e}", dir.display()))?;
    // (study, count) -> index -> path; BTreeMaps so that the order is the names', not the disk's.
    let mut sets: BTreeMap<(String, usize), BTreeMap<usize, PathBuf>> = BTreeMap::new();
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if let Some((study, i, n)) = parse_part(&name) {
            sets.entry((study, n)).or_default().insert(i, entry.path());
        }
    }
    if sets.is_empty() {
        return Err(format!(
            "{} holds no parts (files named NAME_part-I-of-N.csv, written by `bondsim run --shard I/N --out DIR`)",
            dir.display()
        ));
    }
    let studies: Vec<&String> = sets.keys().map(|k| &k.0).collect();
    if let Some(w) = studies.windows(2).find(|w| w[0] == w[1]) {
        return Err(format!(
            "{} holds parts of study `{}` split in different numbers of parts; keep one split",
            dir.display(),
            w[0]
        ));
    }
    let mut done = Vec::new();
    for ((study, count), parts) in &sets {
        let missing: Vec<String> = (1..=*count)
            .filter(|i| !parts.contains_key(i))
            .map(|i| i.to_string())
            .collect();
        if !missing.is_empty() {
            return Err(format!(
                "study `{study}` is split in {count} parts, and {} {} {} missing from {}: run `bondsim run ... --shard I/{count}` for {}",
                if missing.len() == 1 { "part" } else { "parts" },
                missing.join(", "),
                if missing.len() == 1 { "is" } else { "are" },
                dir.display(),
                if missing.len() == 1 { "it" } else { "each" }
            ));
        }
        done.push(merge_one(dir, study, *count, parts)?);
    }
    Ok(done)
}

fn merge_one(
    dir: &Path,
    study: &str,
    count: usize,
    parts: &BTreeMap<usize, PathBuf>,
) -> Result<Merged, String> {
    let mut header: Option<String> = None;
    let mut record: Option<serde_json::Value> = None;
    let mut text = String::new();
    let mut rows = 0;
    for (i, path) in parts {
        let part = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        let meta_path = metadata::sidecar(path);
        let meta_text = std::fs::read_to_string(&meta_path).map_err(|e| {
            format!(
                "cannot read {} (every part has its record beside it): {e}",
                meta_path.display()
            )
        })?;
        let mut meta: serde_json::Value = serde_json::from_str(&meta_text)
            .map_err(|e| format!("{} is not a part's record: {e}", meta_path.display()))?;
        let shard = meta
            .as_object_mut()
            .and_then(|o| o.remove("shard"))
            .ok_or_else(|| {
                format!(
                    "{} has no `shard`: not a part's record",
                    meta_path.display()
                )
            })?;
        let expected_rows = shard["rows"].as_u64().unwrap_or(u64::MAX) as usize;
        if shard["index"].as_u64() != Some(*i as u64)
            || shard["count"].as_u64() != Some(count as u64)
        {
            return Err(format!(
                "{} says it is part {} of {}, but is named part {i} of {count}",
                meta_path.display(),
                shard["index"],
                shard["count"]
            ));
        }
        match &record {
            None => record = Some(meta),
            Some(r) if *r == meta => {}
            Some(_) => {
                return Err(format!(
                    "part {i} of study `{study}` was run differently from part 1 (another model file, bondsim version, variant or --set: compare the .meta.json files); merge only parts of one run"
                ))
            }
        }
        let (head, body) = part.split_once('\n').unwrap_or((&part, ""));
        match &header {
            None => {
                header = Some(head.to_string());
                text.push_str(head);
                text.push('\n');
            }
            Some(h) if h == head => {}
            Some(_) => {
                return Err(format!(
                    "part {i} of study `{study}` has another header than part 1: {}",
                    path.display()
                ))
            }
        }
        let n = body.lines().count();
        if n != expected_rows {
            return Err(format!(
                "{} holds {n} rows, and its record says {expected_rows}: the part is cut short (rerun it)",
                path.display()
            ));
        }
        rows += n;
        text.push_str(body);
    }
    let record = record.unwrap_or_default();
    let table = file_in(dir, &[study], "csv")?;
    write_atomic(&table, text.as_bytes())
        .map_err(|e| format!("cannot write {}: {e}", table.display()))?;
    let meta = metadata::sidecar(&table);
    metadata::write(&meta, &record)?;
    let mut files = vec![table.clone(), meta];
    if record["analysis_settings"]["type"] == "monte_carlo" {
        files.extend(monte_carlo_summary(&table, &record)?.1);
    }
    Ok(Merged {
        study: study.to_string(),
        parts: count,
        rows,
        files,
    })
}

/// One measure of one variant over a Monte Carlo study's runs.
#[derive(Clone, Debug)]
pub struct SummaryRow {
    pub variant: String,
    pub measure: String,
    pub unit: String,
    pub summary: crate::analysis::montecarlo::Summary,
}

/// Reads a Monte Carlo study's table (`NAME.csv`, whose record `record` names its measures
/// under `analysis_settings.measures`) and writes `NAME_summary.csv` (with its record) and one
/// histogram per measure, `NAME_MEASURE_histogram.svg`, the variants overlaid on the same bins.
/// Returns the summary's rows and the files written.
pub fn monte_carlo_summary(
    table: &Path,
    record: &serde_json::Value,
) -> Result<(Vec<SummaryRow>, Vec<PathBuf>), String> {
    let settings = &record["analysis_settings"];
    let study = settings["name"]
        .as_str()
        .unwrap_or("monte_carlo")
        .to_string();
    let bins = settings["bins"].as_u64().unwrap_or(20) as usize;
    let measures: Vec<String> = settings["measures"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|m| m.as_str().map(str::to_string))
                .collect()
        })
        .unwrap_or_default();
    let columns: Vec<Column> =
        serde_json::from_value(record["columns"].clone()).unwrap_or_default();
    let dir = table.parent().unwrap_or(Path::new("."));
    let mut reader = ::csv::ReaderBuilder::new()
        .flexible(true)
        .from_path(table)
        .map_err(|e| format!("cannot read {}: {e}", table.display()))?;
    // variant -> measure column -> values, in order of first appearance.
    let mut variants: Vec<(String, Vec<Vec<f64>>)> = Vec::new();
    let index: Vec<Option<usize>> = measures
        .iter()
        .map(|m| columns.iter().position(|c| &c.name == m))
        .collect();
    for rec in reader.records() {
        let rec = rec.map_err(|e| format!("cannot read {}: {e}", table.display()))?;
        let variant = rec
            .get(0)
            .unwrap_or("")
            .trim_start_matches('\'')
            .to_string();
        let at = match variants.iter().position(|v| v.0 == variant) {
            Some(k) => k,
            None => {
                variants.push((variant, vec![Vec::new(); measures.len()]));
                variants.len() - 1
            }
        };
        for (k, col) in index.iter().enumerate() {
            let x = col
                .and_then(|c| rec.get(c))
                .and_then(|t| t.parse::<f64>().ok())
                .unwrap_or(f64::NAN);
            variants[at].1[k].push(x);
        }
    }
    let mut out = Vec::new();
    for (variant, values) in &variants {
        for (k, m) in measures.iter().enumerate() {
            let unit = index[k]
                .map(|c| columns[c].unit.clone())
                .unwrap_or_default();
            out.push(SummaryRow {
                variant: variant.clone(),
                measure: m.clone(),
                unit,
                summary: summarize(&values[k]),
            });
        }
    }
    let summary_path = file_in(dir, &[&study, "summary"], "csv")?;
    let mut names: Vec<String> = [
        "variant", "measure", "unit", "runs", "missing", "mean", "sd", "min",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    names.extend(QUANTILES.iter().map(|p| format!("q{}", p * 100.0)));
    names.push("max".into());
    super::files::write_atomic_with(&summary_path, |w| {
        use super::csv::{Cell, Writer};
        let mut w = Writer::new(w);
        w.header(names.iter().map(String::as_str))?;
        for r in &out {
            let s = &r.summary;
            let mut cells = vec![
                Cell::Text(&r.variant),
                Cell::Text(&r.measure),
                Cell::Text(&r.unit),
                Cell::Int(s.runs),
                Cell::Int(s.missing),
                Cell::Num(s.mean),
                Cell::Num(s.sd),
                Cell::Num(s.min),
            ];
            cells.extend(s.quantiles.iter().map(|q| Cell::Num(q.1)));
            cells.push(Cell::Num(s.max));
            w.row(cells)?;
        }
        w.finish()
    })
    .map_err(|e| format!("cannot write {}: {e}", summary_path.display()))?;
    let mut summary_record = record.clone();
    summary_record["columns"] = serde_json::json!(names
        .iter()
        .map(|n| serde_json::json!({ "name": n, "unit": if n.starts_with('q') || ["mean", "sd", "min", "max"].contains(&n.as_str()) { "(the measure's)" } else { "" } }))
        .collect::<Vec<_>>());
    let summary_meta = metadata::sidecar(&summary_path);
    metadata::write(&summary_meta, &summary_record)?;
    let mut files = vec![summary_path, summary_meta];
    for (k, m) in measures.iter().enumerate() {
        let pooled: Vec<f64> = variants
            .iter()
            .flat_map(|v| v.1[k].iter().copied())
            .collect();
        let (edges, _) = crate::analysis::montecarlo::histogram(&pooled, bins);
        if edges.len() < 2 {
            continue;
        }
        let unit = index[k]
            .map(|c| columns[c].unit.clone())
            .unwrap_or_default();
        let series: Vec<super::plot::Series> = variants
            .iter()
            .map(|(variant, values)| {
                let counts = counts_in(&values[k], &edges);
                let mut points = Vec::with_capacity(2 * counts.len() + 2);
                points.push((edges[0], 0.0));
                for (b, c) in counts.iter().enumerate() {
                    points.push((edges[b], *c as f64));
                    points.push((edges[b + 1], *c as f64));
                }
                points.push((edges[edges.len() - 1], 0.0));
                super::plot::Series {
                    label: variant.clone(),
                    points,
                }
            })
            .collect();
        let path = file_in(dir, &[&study, m, "histogram"], "svg")?;
        let runs: usize = variants
            .iter()
            .map(|v| v.1[k].iter().filter(|x| x.is_finite()).count())
            .sum();
        super::plot::line_plot(
            &path,
            &format!("{study}: {m} over {runs} runs"),
            &header_cell(m, &unit),
            "runs per bin",
            &series,
            false,
        )?;
        files.push(path);
    }
    Ok((out, files))
}

/// The finite values in each bin of `edges` (the last bin includes its right edge).
fn counts_in(values: &[f64], edges: &[f64]) -> Vec<usize> {
    let bins = edges.len() - 1;
    let (lo, hi) = (edges[0], edges[bins]);
    let width = (hi - lo) / bins as f64;
    let mut counts = vec![0usize; bins];
    for &x in values.iter().filter(|x| x.is_finite()) {
        counts[(((x - lo) / width) as usize).min(bins - 1)] += 1;
    }
    counts
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn part_names_read_back() {
        assert_eq!(part_stem("mc", 3, 10), "mc_part-3-of-10");
        assert_eq!(
            parse_part("mc_part-3-of-10.csv"),
            Some(("mc".into(), 3, 10))
        );
        assert_eq!(
            parse_part("a_part-b_part-1-of-2.csv"),
            Some(("a_part-b".into(), 1, 2))
        );
        assert_eq!(parse_part("mc_part-0-of-2.csv"), None);
        assert_eq!(parse_part("mc_part-3-of-2.csv"), None);
        assert_eq!(parse_part("mc.csv"), None);
    }
}

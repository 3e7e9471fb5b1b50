//! `bondsim diff` as text and as Markdown, from `analysis::compare::ModelDiff`.
//!
//! Contract: the same sections in both forms and in the same order: the network as written
//! (components added, removed, retyped, rewired; parameters changed), the compiled system
//! (states, constraints, index, dummy derivatives), then the results when an analysis was run.
//! An empty section says "none" rather than disappearing, so a reader knows it was compared.

use super::format_sig;
use crate::analysis::compare::{CompiledSummary, ModelDiff};
use std::fmt::Write as _;

/// How the report is laid out: plain text for the terminal, or Markdown (tables).
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum Style {
    Text,
    Markdown,
}

fn or_dash(v: &Option<String>) -> &str {
    v.as_deref().unwrap_or("-")
}

fn number(v: Option<f64>, unit: &str) -> String {
    v.map(|x| format_sig(x, unit, 6))
        .unwrap_or_else(|| "-".into())
}

fn percent(v: Option<f64>) -> String {
    v.map(|x| format!("{x:+.2} %"))
        .unwrap_or_else(|| "-".into())
}

/// A table: text with aligned columns, or Markdown.
fn table(out: &mut String, style: Style, header: &[&str], rows: &[Vec<String>]) {
    match style {
        Style::Markdown => {
            let _ = writeln!(out, "| {} |", header.join(" | "));
            let _ = writeln!(
                out,
                "|{}|",
                header.iter().map(|_| "---").collect::<Vec<_>>().join("|")
            );
            for r in rows {
                let cells: Vec<String> = r.iter().map(|c| c.replace('|', "\\|")).collect();
                let _ = writeln!(out, "| {} |", cells.join(" | "));
            }
        }
        Style::Text => {
            let mut widths: Vec<usize> = header.iter().map(|h| h.chars().count()).collect();
            for r in rows {
                for (i, c) in r.iter().enumerate() {
                    if let Some(w) = widths.get_mut(i) {
                        *w = (*w).max(c.chars().count());
                    }
                }
            }
            let line = |cells: Vec<&str>| {
                let mut s = String::from(" ");
                for (i, c) in cells.iter().enumerate() {
                    let pad = widths[i].saturating_sub(c.chars().count());
                    s.push(' ');
                    s.push_str(c);
                    if i + 1 < cells.len() {
                        s.push_str(&" ".repeat(pad + 1));
                    }
                }
                s
            };
            let _ = writeln!(out, "{}", line(header.to_vec()));
            for r in rows {
                let _ = writeln!(out, "{}", line(r.iter().map(String::as_str).collect()));
            }
        }
    }
}

fn heading(out: &mut String, style: Style, text: &str) {
    match style {
        Style::Markdown => {
            let _ = writeln!(out, "\n## {text}\n");
        }
        Style::Text => {
            let _ = writeln!(out, "\n{text}:");
        }
    }
}

fn none(out: &mut String, style: Style) {
    let _ = writeln!(out, "{}none", if style == Style::Text { "  " } else { "" });
}

/// The whole report.
pub fn render(d: &ModelDiff, style: Style) -> String {
    let mut out = String::new();
    let (a, b) = (&d.a.label, &d.b.label);
    match style {
        Style::Markdown => {
            let _ = writeln!(out, "# `{a}` against `{b}`");
        }
        Style::Text => {
            if d.a.file == d.b.file {
                let _ = writeln!(out, "{}: `{a}` against `{b}`", d.a.file);
            } else {
                let _ = writeln!(out, "`{a}` ({}) against `{b}` ({})", d.a.file, d.b.file);
            }
        }
    }
    let s = &d.structure;
    heading(&mut out, style, "network as written");
    if s.is_empty() {
        none(&mut out, style);
    }
    let mut rows = Vec::new();
    for c in &s.removed {
        rows.push(vec![
            "removed".into(),
            c.name.clone(),
            format!("{} [{}]", c.kind, c.ports.join(" ")),
        ]);
    }
    for c in &s.added {
        rows.push(vec![
            "added".into(),
            c.name.clone(),
            format!("{} [{}]", c.kind, c.ports.join(" ")),
        ]);
    }
    for r in &s.retyped {
        rows.push(vec![
            "retyped".into(),
            r.name.clone(),
            format!("{} -> {}", r.from, r.to),
        ]);
    }
    for r in &s.rewired {
        rows.push(vec![
            "rewired".into(),
            format!("{}.{}", r.component, r.port),
            format!("{} -> {}", r.from, r.to),
        ]);
    }
    if !rows.is_empty() {
        table(&mut out, style, &["change", "component", "what"], &rows);
    }
    if !s.parameters.is_empty() {
        if !rows.is_empty() && style == Style::Text {
            out.push('\n');
        }
        let rows: Vec<Vec<String>> = s
            .parameters
            .iter()
            .map(|p| {
                vec![
                    match &p.component {
                        Some(c) => format!("{c}.{}", p.name),
                        None => p.name.clone(),
                    },
                    or_dash(&p.from).to_string(),
                    or_dash(&p.to).to_string(),
                    percent(p.change.map(|x| 100.0 * x)),
                ]
            })
            .collect();
        table(&mut out, style, &["parameter", a, b, "change"], &rows);
    }
    heading(&mut out, style, "compiled system");
    compiled(&mut out, style, a, b, &d.compiled.0, &d.compiled.1);
    if let Some(r) = &d.results {
        heading(&mut out, style, &format!("results of `{}`", r.analysis));
        if r.measures.is_empty() {
            none(&mut out, style);
        } else {
            let rows: Vec<Vec<String>> = r
                .measures
                .iter()
                .map(|m| {
                    vec![
                        m.name.clone(),
                        number(m.a, &m.unit),
                        number(m.b, &m.unit),
                        percent(m.change_percent),
                    ]
                })
                .collect();
            table(&mut out, style, &["measure", a, b, "change"], &rows);
        }
        if let Some(lines) = &r.audit {
            heading(
                &mut out,
                style,
                "where the power goes (mean power per component)",
            );
            let rows: Vec<Vec<String>> = lines
                .iter()
                .map(|l| {
                    vec![
                        l.component.clone(),
                        number(l.a, "W"),
                        number(l.b, "W"),
                        number(l.difference, "W"),
                    ]
                })
                .collect();
            table(&mut out, style, &["component", a, b, "difference"], &rows);
            if let Some((sa, sb)) = r.supplied {
                let _ = writeln!(
                    out,
                    "{}supplied: {} against {} ({})",
                    if style == Style::Text { "  " } else { "\n" },
                    format_sig(sa, "W", 6),
                    format_sig(sb, "W", 6),
                    percent((sa != 0.0).then(|| 100.0 * (sb - sa) / sa.abs()))
                );
            }
        }
    }
    out
}

fn compiled(
    out: &mut String,
    style: Style,
    a: &str,
    b: &str,
    x: &CompiledSummary,
    y: &CompiledSummary,
) {
    let list = |v: &[String]| {
        if v.is_empty() {
            "none".to_string()
        } else {
            v.join(", ")
        }
    };
    let only = |v: &[String], w: &[String]| -> Vec<String> {
        v.iter().filter(|s| !w.contains(s)).cloned().collect()
    };
    let rows = vec![
        vec![
            "equations = unknowns".into(),
            x.unknowns.to_string(),
            y.unknowns.to_string(),
        ],
        vec![
            "states".into(),
            x.states.len().to_string(),
            y.states.len().to_string(),
        ],
        vec![
            "algebraic unknowns".into(),
            x.algebraic.to_string(),
            y.algebraic.to_string(),
        ],
        vec![
            "constraints differentiated".into(),
            x.constraints.len().to_string(),
            y.constraints.len().to_string(),
        ],
        vec![
            "index before reduction".into(),
            x.index.to_string(),
            y.index.to_string(),
        ],
        vec![
            "dummy derivatives".into(),
            list(&x.dummy_derivatives),
            list(&y.dummy_derivatives),
        ],
    ];
    table(out, style, &["", a, b], &rows);
    let lead = if style == Style::Text { "  " } else { "- " };
    let (sa, sb) = (only(&x.states, &y.states), only(&y.states, &x.states));
    if !sa.is_empty() {
        let _ = writeln!(out, "{lead}states only in `{a}`: {}", sa.join(", "));
    }
    if !sb.is_empty() {
        let _ = writeln!(out, "{lead}states only in `{b}`: {}", sb.join(", "));
    }
    let (ca, cb) = (
        only(&x.constraints, &y.constraints),
        only(&y.constraints, &x.constraints),
    );
    for c in &ca {
        let _ = writeln!(out, "{lead}constraint only in `{a}`: {c}");
    }
    for c in &cb {
        let _ = writeln!(out, "{lead}constraint only in `{b}`: {c}");
    }
}

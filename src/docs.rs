//! Reference documentation generated from the registry: `docs/components.md`.
//!
//! Contract: the text is a pure function of the registry and the waveform table, so a test can
//! keep the committed file current (`bondsim docs > docs/components.md`).

use crate::components::{Absent, Family, PortDomain, REGISTRY};
use crate::waveform::WAVEFORMS;
use std::fmt::Write as _;

pub fn components_md() -> String {
    let mut out = String::new();
    let _ = writeln!(out, "# Components\n");
    let _ = writeln!(
        out,
        "Generated from the component registry by `bondsim docs`; do not edit by hand (a test compares).\n\n\
         Conventions (the mobility analogy): a port's across variable is its node's potential relative to \
         `ground` (voltage, velocity, angular velocity); its through variable is what flows from the node into \
         the component (current, force, torque). A component's `power` is the power it takes from the network, \
         except for sources, whose `power` is what they deliver. Generic elements (`resistor`, `capacitor`, \
         `inductor`, sources, `transformer`, `gyrator`) take the domain of their nodes, and their parameters' \
         units follow it: `across` and `through` below stand for the domain's units \
         (electrical V and A, translational m/s and N, rotational rad/s and N*m). A negative terminal \
         (`n`, `n1`, `n2`) left out of `ports` is tied to `ground`.\n"
    );
    for (family, title) in [
        (Family::Generic, "Generic analog elements (any domain)"),
        (Family::Translational, "Translational"),
        (Family::Rotational, "Rotational"),
        (Family::Coupling, "Couplings between domains"),
    ] {
        let _ = writeln!(out, "## {title}\n");
        for k in REGISTRY.iter().filter(|k| k.family == family) {
            let _ = writeln!(out, "### `{}`\n\n{}\n", k.type_name, k.summary);
            let _ = writeln!(
                out,
                "Analogs: bond graph **{}**; mobility analogy: {}; impedance analogy: {}.\n",
                k.analogy.bond_graph, k.analogy.mobility, k.analogy.impedance
            );
            let _ = writeln!(out, "| port | domain | |\n| --- | --- | --- |");
            for p in k.ports {
                let dom = match p.domain {
                    PortDomain::Fixed(d) => d.name().to_string(),
                    PortDomain::Group(0) => "any (shared with the other terminal)".to_string(),
                    PortDomain::Group(g) => format!("any (side {})", g + 1),
                };
                let opt = match p.optional {
                    None => "",
                    Some(Absent::Ground) => " (optional: ground)",
                    Some(Absent::Unconnected) => " (optional)",
                    Some(Absent::Free) => " (optional: free)",
                };
                let _ = writeln!(out, "| `{}`{} | {} | {} |", p.name, opt, dom, p.doc);
            }
            let _ = writeln!(
                out,
                "\n| parameter | unit | default | accepts | |\n| --- | --- | --- | --- | --- |"
            );
            for p in k.params {
                let default = match p.default {
                    None => "required".to_string(),
                    Some("") => "none".to_string(),
                    Some(d) if p.default_matters => format!("`{d}` (said when used)"),
                    Some(d) => format!("`{d}`"),
                };
                let mut bounds = String::new();
                if let Some(m) = p.min {
                    bounds = if p.min_inclusive && m == 0.0 {
                        ", >= 0".into()
                    } else if m == 0.0 {
                        ", > 0".into()
                    } else {
                        format!(", >= {m}")
                    };
                }
                let accepts = match p.accepts {
                    crate::components::Accepts::Constant => "constants",
                    crate::components::Accepts::Time => "constants, `t`, waveforms",
                    crate::components::Accepts::Variables => "constants, `t`, model variables",
                };
                let _ = writeln!(
                    out,
                    "| `{}` | {}{} | {} | {} | {} |",
                    p.name,
                    p.dim.describe_generic(),
                    bounds,
                    default,
                    accepts,
                    p.doc
                );
            }
            if !k.one_of.is_empty() {
                let groups: Vec<String> = k
                    .one_of
                    .iter()
                    .map(|g| {
                        g.iter()
                            .map(|n| format!("`{n}`"))
                            .collect::<Vec<_>>()
                            .join(" with ")
                    })
                    .collect();
                let _ = writeln!(out, "\nGive exactly one of: {}.", groups.join("; or "));
            }
            let _ = writeln!(out, "\n| variable | unit | |\n| --- | --- | --- |");
            for v in k.variables.iter().chain(crate::components::position_of(k)) {
                let _ = writeln!(
                    out,
                    "| `{}` | {} | {} |",
                    v.name,
                    v.dim.describe_generic(),
                    v.doc
                );
            }
            let _ = writeln!(out);
        }
    }
    shipped_md(&mut out);
    let _ = writeln!(out, "## Waveforms (source values)\n");
    let _ = writeln!(out, "A source's value may be a constant, an expression of `t`, or an object `{{ \"waveform\": NAME, ... }}`. The solver stops at each breakpoint, so steps are not smeared.\n");
    let _ = writeln!(out, "| waveform | fields | meaning |\n| --- | --- | --- |");
    for w in WAVEFORMS {
        let mut fields: Vec<String> = w
            .fields
            .iter()
            .map(|f| match f.default {
                Some(d) => format!("`{}` (default {})", f.name, crate::expr::format_number(d)),
                None => format!("`{}`", f.name),
            })
            .collect();
        if w.takes_points {
            fields.push("`points`".into());
        }
        let _ = writeln!(out, "| `{}` | {} | {} |", w.name, fields.join(", "), w.doc);
    }
    out
}

/// `docs/errors.md`: every diagnostic code, with the golden example that shows it.
pub fn errors_md() -> String {
    let mut out = String::from(
        "# Diagnostics\n\nGenerated by `bondsim docs errors`; do not edit by hand (a test compares).\n\n\
         Every message names the code, the JSON path, line and column, what was expected, and a fix where one is known. \
         `E` codes are errors (the model is invalid, exit code 1), `W` warnings, `N` notes. \
         `tests/bad/` holds one model per kind of mistake; its rendered message is in `tests/snapshots/`. \
         Every mistake in a file is reported, each once: what depends on a mistake already reported (a parameter that does not parse, \
         a component of unknown type (nor what sets or removes its parts), a port under a wrong name, a misspelt parameter of a component or a subsystem, read as the one it suggests, a misspelt key, whose block (`parameters`, `measures`, a component's `ports`) or name (an analysis's or a component's `name` and `type`) is read as the key it suggests and whose setting is not missing as well, a waveform field or a range whose value is wrong) is not reported again \
         (`tests/bad/*-no-cascade*.json`), and the same mistake in many points of a table is reported at its first, with how many more have it.\n\n\
         | code | meaning |\n| --- | --- |\n",
    );
    for c in crate::diagnostics::Code::ALL {
        let _ = writeln!(out, "| {} | {} |", c.id(), c.title());
    }
    out.push_str("\n## Limits\n\nEach ends in its own error before any work is done; `docs/robustness.md` has the measurements behind them.\n\n| limit | value | beyond it |\n| --- | --- | --- |\n");
    for (limit, value, beyond) in [
        (
            "model file".to_string(),
            "512 MiB, read with a cap".to_string(),
            "E003",
        ),
        (
            "nesting of one value (parentheses, signs, calls, `^`)".into(),
            crate::expr::MAX_DEPTH.to_string(),
            "E112",
        ),
        (
            "size of one value".into(),
            format!(
                "{} tokens, {} bytes",
                crate::expr::MAX_TOKENS,
                crate::expr::MAX_TEXT
            ),
            "E113",
        ),
        (
            "library files one model imports (imports of imports included), and their size".into(),
            format!(
                "{} files of {} MiB",
                crate::definitions::MAX_IMPORTS,
                crate::definitions::MAX_LIBRARY_BYTES >> 20
            ),
            "E604",
        ),
        (
            "nesting of subsystems".into(),
            crate::definitions::MAX_NESTING.to_string(),
            "E603",
        ),
        (
            "components of a model once its subsystems are flattened".into(),
            crate::definitions::MAX_FLAT_COMPONENTS.to_string(),
            "E113",
        ),
        ("values of one swept range".into(), "10000".into(), "E401"),
        (
            "points of a sweep (the product of its ranges)".into(),
            crate::validate::MAX_SWEEP_POINTS.to_string(),
            "E401",
        ),
        (
            "differentiations of one equation by the index reduction".into(),
            crate::structure::MAX_DIFFERENTIATIONS.to_string(),
            "E501",
        ),
        (
            "unknowns for `linearize` (dense; `modes` is sparse from ".to_string()
                + &crate::analysis::linear::SPARSE_MODES_FROM.to_string()
                + ")",
            crate::analysis::linear::DENSE_LIMIT.to_string(),
            "exit 1, naming the size and the alternatives",
        ),
        (
            "memory of the Krylov basis of sparse `modes` (states x 2 count vectors)".into(),
            format!("{} MiB", crate::analysis::linear::MAX_KRYLOV_BYTES >> 20),
            "exit 1, naming the size and the alternatives (`--count`, `response`, `run`)",
        ),
        ("`generate --n`".into(), "1 to 10000000".into(), "exit 2"),
        (
            "output names (analyses, measures, variants)".into(),
            "letters, digits, `_`, `-`".into(),
            "E201",
        ),
    ] {
        let _ = writeln!(out, "| {limit} | {value} | {beyond} |");
    }
    out.push_str("\n## Exit codes\n\n| code | meaning |\n| --- | --- |\n");
    for (code, meaning) in [
        ("0", "done (warnings may have been printed)"),
        ("1", "the model is invalid, or a run failed (`E502`: what was computed before is kept)"),
        ("2", "a usage mistake: an unknown command or flag, a flag that does not apply, a file that cannot be read or written"),
        ("101", "a bug in bondsim (a panic): please report it with the model"),
        ("130", "interrupted (SIGINT or SIGTERM): the run stopped at its next landing and wrote what it had, whole; a second signal quits at once"),
        ("141", "the output pipe was closed (`bondsim ... | head`)"),
    ] {
        let _ = writeln!(out, "| {code} | {} |", meaning.replace('|', "\\|"));
    }
    out
}

/// The shipped definitions (`library/*.json`), as written there.
fn shipped_md(out: &mut String) {
    use crate::model::ValueSrc;
    let _ = writeln!(out, "## Shipped definitions (thermal, diodes, machines)\n");
    let _ = writeln!(
        out,
        "These kinds are written in bondsim's own definition language (`library/*.json`, compiled into \
         the binary) and used by name without an import; a model's own definition of the same name takes \
         a shipped one's place. The thermal domain's across variable is the temperature `T` [K] and its \
         through variable the heat flow `Q_flow` [W]; a thermal port is a pseudo-bond, which no power \
         balance counts. The built-in simple kinds above are still Rust; `docs/model-format.md` says how \
         definitions work.\n"
    );
    let mut report = crate::diagnostics::Report::default();
    for d in crate::definitions::shipped::definitions(&mut report) {
        let file = d
            .loc
            .file
            .as_ref()
            .map(|f| f.name.trim_start_matches("bondsim:").to_string())
            .unwrap_or_default();
        let _ = writeln!(out, "### `{}` ({file})\n", d.name.value);
        if let Some(text) = &d.description {
            let _ = writeln!(out, "{}\n", text.value);
        }
        let meta: Vec<String> = d
            .analogy
            .iter()
            .map(|(k, v)| format!("{}: {}", k.value.replace('_', " "), v.value))
            .collect();
        if !meta.is_empty() {
            let _ = writeln!(out, "Analogs: {}.\n", meta.join("; "));
        }
        let _ = writeln!(out, "| port | domain | |\n| --- | --- | --- |");
        for p in &d.ports {
            let _ = writeln!(
                out,
                "| `{}`{} | {} | {} |",
                p.name.value,
                match (p.optional, p.free) {
                    (true, true) => " (optional: free)",
                    (true, false) => " (optional: ground)",
                    _ => "",
                },
                p.domain.value,
                p.description
                    .as_ref()
                    .map(|x| x.value.as_str())
                    .unwrap_or("")
            );
        }
        let value = |v: &Option<crate::model::Spanned<ValueSrc>>| match v.as_ref().map(|v| &v.value)
        {
            Some(ValueSrc::Number(x)) => format!("`{}`", crate::expr::format_number(*x)),
            Some(ValueSrc::Text(t)) => format!("`{t}`"),
            Some(ValueSrc::Waveform(_)) => "a waveform".to_string(),
            None => String::new(),
        };
        let unit = |q: &crate::model::DefQuantityDecl| {
            q.unit
                .as_ref()
                .map(|u| u.value.clone())
                .unwrap_or_else(|| "1".into())
        };
        if !d.parameters.is_empty() {
            let _ = writeln!(
                out,
                "\n| parameter | unit | default | |\n| --- | --- | --- | --- |"
            );
            for p in &d.parameters {
                let default = match value(&p.value) {
                    v if !v.is_empty() => v,
                    _ => "required".to_string(),
                };
                let _ = writeln!(
                    out,
                    "| `{}` | {} | {} | {} |",
                    p.name.value,
                    unit(p),
                    default,
                    p.description
                        .as_ref()
                        .map(|x| x.value.as_str())
                        .unwrap_or("")
                );
            }
        }
        if !d.variables.is_empty() {
            let _ = writeln!(
                out,
                "\n| variable | unit | start | |\n| --- | --- | --- | --- |"
            );
            for v in &d.variables {
                let _ = writeln!(
                    out,
                    "| `{}` | {} | {} | {} |",
                    v.name.value,
                    unit(v),
                    value(&v.value),
                    v.description
                        .as_ref()
                        .map(|x| x.value.as_str())
                        .unwrap_or("")
                );
            }
        }
        if !d.equations.is_empty() {
            let _ = writeln!(out, "\nEquations:\n\n```");
            for e in &d.equations {
                let _ = writeln!(out, "{}", e.value);
            }
            let _ = writeln!(out, "```");
        }
        if !d.components.is_empty() {
            let _ = writeln!(out, "\nParts:\n");
            for c in &d.components {
                let _ = writeln!(out, "- `{}`: `{}`", c.name.value, c.type_name.value);
            }
        }
        let _ = writeln!(out);
    }
}

//! The DAE in readable form, with the users' names: as assembled, and through index reduction.
//!
//! Contract: deterministic text (variables and equations in their numbered order), numbers shown
//! to 12 significant digits; pure formatting, no I/O.

use crate::analysis::Prepared;
use crate::equations::tape::Slot;
use std::fmt::Write as _;

/// The equations as assembled from the components and nodes.
pub fn assembled(p: &Prepared) -> String {
    // The assembled DAE is the start of the reduced one (reduction only appends).
    let d = &p.reduced.dae;
    let variables = &d.variables[..p.assembled_variables.min(d.variables.len())];
    let equations = &d.equations[..p.assembled_equations.min(d.equations.len())];
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{}: {} in {}, as the components and nodes state them",
        p.model.name,
        super::counted(equations.len(), "equation"),
        super::counted(
            variables.iter().filter(|v| v.der_of.is_none()).count(),
            "unknown"
        )
    );
    let _ = writeln!(
        out,
        "\nunknowns (a `der(...)` is the time derivative of one):"
    );
    for v in variables.iter().filter(|v| v.der_of.is_none()) {
        let unit = v.dim.map(|x| x.unit()).unwrap_or_default();
        // A derivative the reduction made (Pantelides) is not in the assembled equations.
        let differentiated = if v.der.is_some_and(|k| k < variables.len()) {
            "  (appears differentiated)"
        } else {
            ""
        };
        // A dimension that could not be told is left out rather than shown as `[]`.
        let unit = if unit.is_empty() {
            String::new()
        } else {
            format!("[{unit}]")
        };
        let line = format!("  {:<24} {unit}{differentiated}", v.name);
        let _ = writeln!(out, "{}", line.trim_end());
    }
    let _ = writeln!(out, "\nequations:");
    for (i, e) in equations.iter().enumerate() {
        let _ = writeln!(
            out,
            "  ({:>2}) {} = {}",
            i + 1,
            d.show(&e.lhs),
            d.show(&e.rhs)
        );
        let _ = writeln!(out, "       {}", d.describe_origin(&e.origin));
    }
    out
}

/// The reduction step by step, and the index-1 system IDA solves.
pub fn reduced(p: &Prepared) -> String {
    let r = &p.reduced;
    let d = &r.dae;
    let mut out = String::new();
    let _ = writeln!(out, "{}: index reduction", p.model.name);
    let _ = writeln!(
        out,
        "\n1. alias elimination and explicit substitution removed {}\n   (a = b, a = -b, and unknowns an equation defines outright):",
        super::counted(r.alias_equations.len(), "equation")
    );
    for (k, a) in r.alias.iter().enumerate() {
        if let Some(a) = a {
            if d.variables[k].der_of.is_none() {
                let _ = writeln!(out, "  {} := {}", d.variables[k].name, d.show(a));
            }
        }
    }
    let _ = writeln!(
        out,
        "\n2. Pantelides: {} equation{} differentiated",
        r.differentiated.len(),
        if r.differentiated.len() == 1 { "" } else { "s" }
    );
    if r.differentiated.is_empty() {
        let _ = writeln!(
            out,
            "  none: every storage element is in integral causality (the DAE is index 1 as written)"
        );
    }
    for &e in &r.differentiated {
        let eq = &d.equations[e];
        if let crate::equations::EqOrigin::Differentiated(parent) = eq.origin {
            let pe = &d.equations[parent];
            let _ = writeln!(
                out,
                "  {} = {}\n    constrains variables whose derivatives the system also needs (a storage\n    element in derivative causality), so its time derivative joins the system:\n    0 = {}",
                d.show(&pe.lhs),
                d.show(&pe.rhs),
                d.show(&eq.residual)
            );
            let _ = writeln!(out, "    ({})", d.describe_origin(&pe.origin));
        }
    }
    let _ = writeln!(out, "\n3. dummy derivatives (become algebraic unknowns):");
    if r.dummies.is_empty() {
        let _ = writeln!(out, "  none");
    }
    for dm in &r.dummies {
        let _ = writeln!(out, "  {}\n    {}", d.variables[dm.var].name, dm.reason);
    }
    let states: Vec<String> = r.states().map(|k| d.variables[k].name.clone()).collect();
    let _ = writeln!(out, "\n4. states ({}): {}", states.len(), states.join(", "));
    let algebraic: Vec<String> = r
        .y_vars
        .iter()
        .zip(&r.differential)
        .filter(|(_, s)| !**s)
        .map(|(k, _)| d.variables[*k].name.clone())
        .collect();
    let _ = writeln!(
        out,
        "   algebraic ({}): {}",
        algebraic.len(),
        algebraic.join(", ")
    );
    let _ = writeln!(
        out,
        "\n5. the index-1 system: {}, {}, {}, {} in solving order:",
        super::counted(r.equations.len(), "equation"),
        super::counted(r.y_vars.len(), "unknown"),
        super::counted(r.jacobian.len(), "Jacobian nonzero"),
        super::counted(r.blocks.len(), "block")
    );
    let solved = |col: usize| {
        let k = r.y_vars[col];
        if r.differential[col] {
            // The derivative of the state is what the block determines.
            d.variables[k]
                .der
                .filter(|&dv| r.slots.get(dv) == Some(&Slot::Yp(col)))
                .map(|dv| d.variables[dv].name.clone())
                .unwrap_or_else(|| format!("der({})", d.variables[k].name))
        } else {
            d.variables[k].name.clone()
        }
    };
    for (i, (rows, cols)) in r.blocks.iter().enumerate() {
        let names: Vec<String> = cols.iter().map(|&c| solved(c as usize)).collect();
        let _ = writeln!(
            out,
            "  block {} solves {}{}:",
            i + 1,
            names.join(", "),
            if rows.len() > 1 {
                " together (an algebraic loop)"
            } else {
                ""
            }
        );
        for &row in rows {
            let row = row as usize;
            let e = r.equations[row];
            let _ = writeln!(out, "    0 = {}", d.show(&r.residuals[row]));
            let _ = writeln!(out, "        {}", d.describe_origin(&d.equations[e].origin));
        }
    }
    out
}

//! `bondsim explain`: one model read three ways (mobility analogy, impedance analogy, bond graph),
//! every component with its element and value in each, and the equations the engine solves.
//!
//! Contract: pure formatting from the registry's metadata and the compiled model; text or
//! Markdown (tables that drop into course notes). Values are the model's, in SI with prefixes.

use crate::analysis::Prepared;
use crate::components::Domain;
use crate::output::format_si;
use crate::validate::Component;
use std::fmt::Write as _;

/// (mobility analog, impedance analog, bond-graph element), with values where the kind has one.
pub fn analogs(c: &Component) -> (String, String, String) {
    let v = |p: &str| {
        c.param(p).and_then(|x| match x.value {
            crate::validate::PValue::Const(v) => Some(v),
            _ => None,
        })
    };
    let si = |x: Option<f64>, unit: &str| {
        x.map(|x| format_si(x, unit))
            .unwrap_or_else(|| "(variable)".into())
    };
    let inv = |x: Option<f64>| x.map(|x| 1.0 / x);
    let a = c.kind.analogy;
    match c.kind.type_name {
        "mass" => (
            format!("capacitor to ground, C = m = {}", si(v("m"), "F")),
            format!("inductor, L = m = {}", si(v("m"), "H")),
            format!("I (inertance {})", si(v("m"), "kg")),
        ),
        "inertia" => (
            format!("capacitor to ground, C = J = {}", si(v("J"), "F")),
            format!("inductor, L = J = {}", si(v("J"), "H")),
            format!("I (inertance {} kg*m^2)", si(v("J"), "")),
        ),
        "spring" | "torsion_spring" => (
            format!("inductor, L = 1/k = {}", si(inv(v("k")), "H")),
            format!("capacitor, C = 1/k = {}", si(inv(v("k")), "F")),
            format!("C (compliance 1/k = {})", si(inv(v("k")), "")),
        ),
        "damper" | "rotational_damper" => {
            let coef = v("c").or(v("b"));
            (
                format!("resistor, R = 1/c = {}", si(inv(coef), "ohm")),
                format!("resistor, R = c = {}", si(coef, "ohm")),
                format!("R (resistance c = {})", si(coef, "")),
            )
        }
        "capacitor" => (
            format!(
                "itself, C = {} (the analog of a mass m = C)",
                si(v("C"), "F")
            ),
            format!(
                "itself, C = {} (the analog of a spring k = 1/C)",
                si(v("C"), "F")
            ),
            format!("C (capacitance {})", si(v("C"), "F")),
        ),
        "inductor" => (
            format!(
                "itself, L = {} (the analog of a spring k = 1/L)",
                si(v("L"), "H")
            ),
            format!(
                "itself, L = {} (the analog of a mass m = L)",
                si(v("L"), "H")
            ),
            format!("I (inductance {})", si(v("L"), "H")),
        ),
        "resistor" => (
            format!(
                "itself, R = {} (the analog of a damper c = 1/R)",
                si(v("R"), "ohm")
            ),
            format!(
                "itself, R = {} (the analog of a damper c = R)",
                si(v("R"), "ohm")
            ),
            format!("R (resistance {})", si(v("R"), "ohm")),
        ),
        _ => (
            a.mobility.to_string(),
            a.impedance.to_string(),
            a.bond_graph.to_string(),
        ),
    }
}

fn pairs(d: Domain) -> (&'static str, &'static str, &'static str) {
    // (mobility, impedance, bond graph) readings of the domain's across and through variables.
    match d {
        Domain::Electrical => (
            "voltage = voltage, current = current",
            "voltage = force, current = velocity",
            "effort = voltage, flow = current",
        ),
        Domain::Translational => (
            "velocity = voltage, force = current",
            "force = voltage, velocity = current",
            "effort = force, flow = velocity",
        ),
        Domain::Rotational => (
            "angular velocity = voltage, torque = current",
            "torque = voltage, angular velocity = current",
            "effort = torque, flow = angular velocity",
        ),
        Domain::Thermal => (
            "temperature = voltage, heat flow = current",
            "temperature = voltage, heat flow = current (no mechanical reading: the thermal analog is the same in both)",
            "pseudo-bond: effort = temperature, flow = heat flow, their product is not a power",
        ),
    }
}

/// The explanation, as plain text or Markdown.
pub fn explain(p: &Prepared, markdown: bool) -> String {
    let m = &p.model;
    let mut out = String::new();
    if markdown {
        let _ = writeln!(out, "# {}\n", m.name);
        if let Some(d) = &m.description {
            let _ = writeln!(out, "{d}\n");
        }
        let _ = writeln!(out, "## Components in three readings\n");
        let _ = writeln!(
            out,
            "| component | what it is | mobility analogy | impedance analogy | bond graph |"
        );
        let _ = writeln!(out, "| --- | --- | --- | --- | --- |");
    } else {
        let _ = writeln!(
            out,
            "{}: components in three readings (mobility analogy, impedance analogy, bond graph)\n",
            m.name
        );
    }
    for c in &m.components {
        let (mob, imp, bg) = analogs(c);
        let what = c.describe();
        if markdown {
            let _ = writeln!(
                out,
                "| `{}` | {} ({}) | {mob} | {imp} | {bg} |",
                c.name, what, c.kind.type_name
            );
        } else {
            let _ = writeln!(out, "{} ({}): {what}", c.name, c.kind.type_name);
            let _ = writeln!(
                out,
                "    mobility:  {mob}\n    impedance: {imp}\n    bond graph: {bg}"
            );
        }
    }
    let mut domains: Vec<Domain> = m.nodes.iter().map(|n| n.domain).collect();
    domains.sort();
    domains.dedup();
    if markdown {
        let _ = writeln!(out, "\n## What each reading pairs\n");
        let _ = writeln!(
            out,
            "| domain | mobility (the circuit bondsim solves) | impedance | bond graph |"
        );
        let _ = writeln!(out, "| --- | --- | --- | --- |");
    } else {
        let _ = writeln!(out, "\nwhat each reading pairs:");
    }
    for d in domains {
        let (mob, imp, bg) = pairs(d);
        if markdown {
            let _ = writeln!(out, "| {} | {mob} | {imp} | {bg} |", d.name());
        } else {
            let _ = writeln!(
                out,
                "  {:<14} mobility: {mob}; impedance: {imp}; bond graph: {bg}",
                d.name()
            );
        }
    }
    let reduced = crate::output::equations::reduced(p);
    if markdown {
        let _ = writeln!(
            out,
            "\n## The equations bondsim solves\n\n```text\n{reduced}```"
        );
    } else {
        let _ = writeln!(out, "\n{reduced}");
    }
    out
}

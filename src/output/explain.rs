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

/// (mobility analog, impedance analog, bond-graph element), each with its value and unit where
/// the kind has one. A coupling's impedance element depends on its sides: both mechanical, the
/// same kind with the ratio inverted; one mechanical and one electrical, the other kind.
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
    // As written in the model, with its unit: `1 N`, `2*pi*f*A*cos(2*pi*f*t)`.
    let shown = |p: &str| crate::output::draw::value(c, p).unwrap_or_else(|| "?".into());
    let inv = |x: Option<f64>| x.map(|x| 1.0 / x);
    let mechanical = |port: &str| {
        matches!(
            c.port_domain(port),
            Some(Domain::Translational | Domain::Rotational)
        )
    };
    let a = c.kind.analogy;
    let electrical = c.port_domain("p").is_none_or(|d| d == Domain::Electrical);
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
            let p = if c.kind.type_name == "damper" {
                "c"
            } else {
                "b"
            };
            let coef = v(p);
            (
                format!("resistor, R = 1/{p} = {}", si(inv(coef), "ohm")),
                format!("resistor, R = {p} = {}", si(coef, "ohm")),
                format!("R (resistance {p} = {})", si(coef, "")),
            )
        }
        "capacitor" if electrical => (
            format!("itself, C = {}", si(v("C"), "F")),
            format!("itself, C = {}", si(v("C"), "F")),
            format!("C (capacitance {})", si(v("C"), "F")),
        ),
        "inductor" if electrical => (
            format!("itself, L = {}", si(v("L"), "H")),
            format!("itself, L = {}", si(v("L"), "H")),
            format!("I (inductance {})", si(v("L"), "H")),
        ),
        "resistor" if electrical => (
            format!("itself, R = {}", si(v("R"), "ohm")),
            format!("itself, R = {}", si(v("R"), "ohm")),
            format!("R (resistance {})", si(v("R"), "ohm")),
        ),
        // The generic kinds on a mechanical node are the mechanical elements they stand for.
        "capacitor" => (
            format!(
                "capacitor to ground, C = {} (a mass m = C)",
                si(v("C"), "F")
            ),
            format!("inductor, L = C = {}", si(v("C"), "H")),
            format!("I (inertance {})", si(v("C"), "kg")),
        ),
        "inductor" => (
            format!("inductor, L = {} (a spring k = 1/L)", si(v("L"), "H")),
            format!("capacitor, C = L = {}", si(v("L"), "F")),
            format!("C (compliance {})", si(v("L"), "")),
        ),
        "resistor" => (
            format!("resistor, R = {} (a damper c = 1/R)", si(v("R"), "ohm")),
            format!("resistor, R = 1/R = {}", si(inv(v("R")), "ohm")),
            format!("R (resistance 1/R = {})", si(inv(v("R")), "")),
        ),
        "voltage_source" | "current_source" if electrical => {
            let (p, what) = if c.kind.type_name == "voltage_source" {
                ("V", "Se")
            } else {
                ("I", "Sf")
            };
            (
                format!("itself, {p} = {}", shown(p)),
                format!("itself, {p} = {}", shown(p)),
                format!("{what} ({})", shown(p)),
            )
        }
        "force_source" | "torque_source" | "current_source" => {
            let p = match c.kind.type_name {
                "force_source" => "F",
                "torque_source" => "T",
                _ => "I",
            };
            (
                format!("current source, I = {p} = {}", shown(p)),
                format!("voltage source, V = {p} = {}", shown(p)),
                format!("Se (effort {})", shown(p)),
            )
        }
        "velocity_source" | "speed_source" | "voltage_source" => {
            let p = match c.kind.type_name {
                "velocity_source" => "v",
                "speed_source" => "w",
                _ => "V",
            };
            (
                format!("voltage source, V = {p} = {}", shown(p)),
                format!("current source, I = {p} = {}", shown(p)),
                format!("Sf (flow {})", shown(p)),
            )
        }
        "transformer" | "gyrator" => {
            let gyrator = c.kind.type_name == "gyrator";
            let (p, same, other) = if gyrator {
                ("G", "gyrator", "transformer")
            } else {
                ("n", "transformer", "gyrator")
            };
            let impedance = match (mechanical("p1"), mechanical("p2")) {
                (true, true) => format!(
                    "{same}, {p} = 1/{p} = {}",
                    crate::output::draw::inverse(c, p)
                ),
                (false, false) => format!("itself, {p} = {}", shown(p)),
                _ => format!(
                    "{other}, {} = {p} = {}",
                    if gyrator { "n" } else { "G" },
                    shown(p)
                ),
            };
            (
                format!("{same}, {p} = {}", shown(p)),
                impedance,
                format!("{} ({p} = {})", if gyrator { "GY" } else { "TF" }, shown(p)),
            )
        }
        "emf" => (
            format!(
                "transformer, ratio K = {} (v = K*w and tau = K*i tie across to across)",
                shown("K")
            ),
            format!("gyrator, G = K = {}", shown("K")),
            format!("GY (modulus K = {})", shown("K")),
        ),
        "dc_motor" => {
            // The rotor's losses, where the model has them: viscous B and Coulomb Tc.
            let b = v("B").filter(|&b| b != 0.0);
            let tc = (v("Tc") != Some(0.0))
                .then(|| format!(", a nonlinear resistor Tc = {}", shown("Tc")));
            let tc = tc.unwrap_or_default();
            (
                format!(
                    "R = {} and L = {} in series, a transformer K = {} (v = K*w), then capacitor C = J = {}{}{tc} to ground",
                    shown("R"),
                    shown("L"),
                    shown("K"),
                    si(v("J"), "F"),
                    b.map(|b| format!(", resistor R = 1/B = {}", si(Some(1.0 / b), "ohm")))
                        .unwrap_or_default()
                ),
                format!(
                    "R = {} and L = {} in series, a gyrator G = K = {}, then inductor L = J = {}{}{tc} in series",
                    shown("R"),
                    shown("L"),
                    shown("K"),
                    si(v("J"), "H"),
                    b.map(|b| format!(", resistor R = B = {}", si(Some(b), "ohm")))
                        .unwrap_or_default()
                ),
                format!(
                    "GY (modulus K = {}) between the winding's R and I and the rotor's I and R",
                    shown("K")
                ),
            )
        }
        "scotch_yoke" => (
            format!(
                "modulated transformers n = r*cos(angle) into x and r*sin(angle) into y, r = {}",
                shown("r")
            ),
            format!(
                "modulated transformers n = 1/(r*cos(angle)) and 1/(r*sin(angle)), r = {}",
                shown("r")
            ),
            "MTF (two, modulated by the angle)".to_string(),
        ),
        "friction" | "rotational_friction" => {
            // The friction's law, without the parts it leaves at zero (a default viscous c).
            let level = ["mu", "normal", "Fc", "Tc", "c"]
                .iter()
                .filter(|p| c.param(p).is_some() && v(p) != Some(0.0))
                .map(|p| format!("{p} = {}", shown(p)))
                .collect::<Vec<_>>()
                .join(", ");
            (
                format!("nonlinear resistor (current = the friction force), {level}"),
                format!("nonlinear resistor (voltage = the friction force), {level}"),
                format!("R (nonlinear), {level}"),
            )
        }
        _ => {
            let params = c
                .kind
                .params
                .iter()
                .filter(|p| c.param(p.name).is_some())
                .map(|p| format!("{} = {}", p.name, shown(p.name)))
                .collect::<Vec<_>>()
                .join(", ");
            let with = |s: &str| {
                if params.is_empty() || c.kind.user.is_none() {
                    s.to_string()
                } else {
                    format!("{s} ({params})")
                }
            };
            (
                with(a.mobility),
                with(a.impedance),
                a.bond_graph.to_string(),
            )
        }
    }
}

/// What the component is in the mechanism, without the analog its description also names.
fn role(c: &Component) -> String {
    let d = c.describe();
    match d.find(", analog ") {
        Some(at) => d[..at].to_string(),
        None => d,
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
            "| component | role in the mechanism | mobility analogy | impedance analogy | bond graph |"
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
        let what = role(c);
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
                "    mobility:   {mob}\n    impedance:  {imp}\n    bond graph: {bg}"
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

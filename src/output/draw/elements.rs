//! Each component read as drawing elements: a one-port or two-port each, a DC motor as its
//! winding, coupling and rotor, a Scotch-yoke as two modulated transformers, a user kind as the
//! element its `bond_graph` names (or a labelled box); and parameter values as a drawing shows
//! them.
//!
//! Contract: a component's elements come in a fixed order, each carrying its component's index.

use super::{pretty, Elem, NodeInfo, Physical, Symbol, Term};
use crate::components::Domain;
use crate::validate::{Component, NodeRef, PValue};

/// `3 g`, or the expression as written when the value depends on the motion.
pub(crate) fn value(c: &Component, param: &str) -> Option<String> {
    let cp = c.param(param)?;
    Some(match cp.value {
        PValue::Const(v) => {
            let unit = c
                .kind
                .param(param)
                .and_then(|d| {
                    d.dim
                        .resolve(|g| c.group_domains.get(g as usize).copied().flatten())
                })
                .map(|d| crate::output::unit_of(Some(d)))
                .unwrap_or_default();
            crate::output::format_sig(v, &unit, 4)
        }
        PValue::Expr(_) => cp.text.clone(),
    })
}

/// `1/p` with the inverse unit, or `1/(expression)` when it depends on the motion.
pub(crate) fn inverse(c: &Component, param: &str) -> String {
    let Some(cp) = c.param(param) else {
        return "?".into();
    };
    match cp.value {
        PValue::Const(v) if v != 0.0 => {
            let unit = c
                .kind
                .param(param)
                .and_then(|d| {
                    d.dim
                        .resolve(|g| c.group_domains.get(g as usize).copied().flatten())
                })
                .map(|d| crate::output::unit_of(Some(crate::units::Dim([0; 5]).div(d))))
                .unwrap_or_default();
            crate::output::format_sig(1.0 / v, &unit, 4)
        }
        PValue::Const(_) => "?".into(),
        PValue::Expr(_) => format!("1/({})", cp.text),
    }
}

fn constant(c: &Component, param: &str) -> Option<f64> {
    match c.param(param)?.value {
        PValue::Const(v) => Some(v),
        PValue::Expr(_) => None,
    }
}

/// `1/k` as a value with the unit the analog element takes.
pub(super) fn analog_value(c: &Component, param: &str, invert: bool, unit: &str) -> String {
    match constant(c, param) {
        Some(v) if invert && v != 0.0 => crate::output::format_sig(1.0 / v, unit, 4),
        Some(v) if !invert => crate::output::format_sig(v, unit, 4),
        _ => "(variable)".into(),
    }
}

pub(super) fn elements_of(
    ci: usize,
    c: &Component,
    model_nodes: &[crate::validate::Node],
    nodes: &mut Vec<NodeInfo>,
    out: &mut Vec<Elem>,
) {
    let term = |port: &str| match c.node_of(port) {
        Some(NodeRef::Node(i)) => Term::Node(i),
        _ => Term::Ground,
    };
    let node_var = |port: &str| match c.node_of(port) {
        Some(NodeRef::Node(i)) => {
            let n = &model_nodes[i];
            Some(match n.domain {
                Domain::Rotational => format!("w({})", n.name),
                Domain::Thermal => format!("T({})", n.name),
                _ => format!("v({})", n.name),
            })
        }
        _ => None,
    };
    let v = |p: &str| value(c, p).unwrap_or_else(|| "?".into());
    let name = c.name.clone();
    let one = |symbol, physical, bond, analog: String, phys: String, state: Option<String>| Elem {
        component: ci,
        symbol,
        physical,
        bond,
        name: name.clone(),
        analog: pretty(&analog),
        physical_value: pretty(&phys),
        terms: vec![term("p"), term("n")],
        state,
        impedance: None,
    };
    use Physical as P;
    use Symbol as S;
    if c.kind.user.is_some() {
        out.extend(user_elements(c, ci, &name, &term));
        return;
    }
    let kind = c.kind.type_name;
    // A generic element on a mechanical node is the mechanical element it stands for: a
    // capacitor there stores kinetic energy (I), an inductor elastic energy (C).
    let electrical = c.port_domain("p").is_none_or(|d| d == Domain::Electrical);
    let e = match kind {
        "resistor" => one(
            S::Resistor,
            if electrical { P::Electrical } else { P::Damper },
            "R",
            format!("R = {}", v("R")),
            String::new(),
            None,
        ),
        "capacitor" => one(
            S::Capacitor,
            if electrical { P::Electrical } else { P::Mass },
            if electrical { "C" } else { "I" },
            format!("C = {}", v("C")),
            String::new(),
            node_var("p").filter(|_| term("n") == Term::Ground),
        ),
        "inductor" => one(
            S::Inductor,
            if electrical { P::Electrical } else { P::Spring },
            if electrical { "I" } else { "C" },
            format!("L = {}", v("L")),
            String::new(),
            Some(format!("{name}.i")),
        ),
        "voltage_source" => one(
            S::AcrossSource,
            if electrical {
                P::Electrical
            } else {
                P::Velocity
            },
            if electrical { "Se" } else { "Sf" },
            format!("V = {}", v("V")),
            String::new(),
            None,
        ),
        "current_source" => one(
            S::ThroughSource,
            if electrical { P::Electrical } else { P::Force },
            if electrical { "Sf" } else { "Se" },
            format!("I = {}", v("I")),
            String::new(),
            None,
        ),
        "mass" => one(
            S::Capacitor,
            P::Mass,
            "I",
            format!("C = m = {}", analog_value(c, "m", false, "F")),
            format!("m = {}", v("m")),
            node_var("p"),
        ),
        "inertia" => one(
            S::Capacitor,
            P::Mass,
            "I",
            format!("C = J = {}", analog_value(c, "J", false, "F")),
            format!("J = {}", v("J")),
            node_var("p"),
        ),
        "spring" | "torsion_spring" => one(
            S::Inductor,
            P::Spring,
            "C",
            format!("L = 1/k = {}", analog_value(c, "k", true, "H")),
            format!("k = {}", v("k")),
            Some(format!(
                "{name}.{}",
                if kind == "spring" { "f" } else { "tau" }
            )),
        ),
        "damper" => one(
            S::Resistor,
            P::Damper,
            "R",
            format!("R = 1/c = {}", analog_value(c, "c", true, "ohm")),
            format!("c = {}", v("c")),
            None,
        ),
        "rotational_damper" => one(
            S::Resistor,
            P::Damper,
            "R",
            format!("R = 1/b = {}", analog_value(c, "b", true, "ohm")),
            format!("b = {}", v("b")),
            None,
        ),
        "friction" => {
            let level = match (value(c, "mu"), value(c, "normal"), value(c, "Fc")) {
                (Some(mu), Some(n), _) => format!("mu = {mu}, N = {n}"),
                (_, _, Some(fc)) => format!("Fc = {fc}"),
                _ => value(c, "c")
                    .map(|x| format!("c = {x}"))
                    .unwrap_or_default(),
            };
            one(
                S::NonlinearResistor,
                P::Friction,
                "R",
                level.clone(),
                level,
                None,
            )
        }
        "rotational_friction" => {
            let level = format!("Tc = {}", v("Tc"));
            one(
                S::NonlinearResistor,
                P::Friction,
                "R",
                level.clone(),
                level,
                None,
            )
        }
        "force_source" => one(
            S::ThroughSource,
            P::Force,
            "Se",
            format!("I = F = {}", v("F")),
            format!("F = {}", v("F")),
            None,
        ),
        "torque_source" => one(
            S::ThroughSource,
            P::Force,
            "Se",
            format!("I = T = {}", v("T")),
            format!("T = {}", v("T")),
            None,
        ),
        "velocity_source" => one(
            S::AcrossSource,
            P::Velocity,
            "Sf",
            format!("V = v = {}", v("v")),
            format!("v = {}", v("v")),
            None,
        ),
        "speed_source" => one(
            S::AcrossSource,
            P::Velocity,
            "Sf",
            format!("V = w = {}", v("w")),
            format!("w = {}", v("w")),
            None,
        ),
        "transformer" | "gyrator" => {
            let (d1, d2) = (c.port_domain("p1"), c.port_domain("p2"));
            let gyrator = kind == "gyrator";
            let ratio = if gyrator {
                format!("G = {}", v("G"))
            } else {
                format!("n = {}", v("n"))
            };
            let modulated = matches!(
                c.param(if gyrator { "G" } else { "n" }).map(|p| &p.value),
                Some(PValue::Expr(_))
            );
            let physical = match (gyrator, d1, d2) {
                (true, _, _) => P::Motor,
                (false, Some(Domain::Rotational), Some(Domain::Translational))
                | (false, Some(Domain::Translational), Some(Domain::Rotational)) => P::RackPinion,
                (false, Some(Domain::Rotational), Some(Domain::Rotational)) => P::Gear,
                (false, Some(Domain::Translational), Some(Domain::Translational)) => P::Lever,
                _ => P::Electrical,
            };
            Elem {
                component: ci,
                symbol: if gyrator {
                    S::Gyrator
                } else if modulated {
                    S::ModulatedTransformer
                } else {
                    S::Transformer
                },
                physical,
                bond: if gyrator {
                    "GY"
                } else if modulated {
                    "MTF"
                } else {
                    "TF"
                },
                name: name.clone(),
                analog: pretty(&ratio),
                physical_value: pretty(&ratio),
                terms: vec![term("p1"), term("n1"), term("p2"), term("n2")],
                state: None,
                impedance: None,
            }
        }
        // v = K*w ties the winding's voltage to the rotor's speed, two across variables: a
        // transformer in the mobility circuit (a gyrator in the impedance one and the bond graph).
        "emf" => Elem {
            component: ci,
            symbol: S::Transformer,
            physical: P::Motor,
            bond: "GY",
            name: name.clone(),
            analog: pretty(&format!("K = {}", v("K"))),
            physical_value: pretty(&format!("K = {}", v("K"))),
            terms: vec![term("p"), term("n"), term("shaft"), Term::Ground],
            state: None,
            impedance: None,
        },
        "dc_motor" => {
            // The motor's own circuit (thesis figure 4.6): winding R and L in series, the
            // gyrator K, and the rotor's inertia and friction on the shaft.
            let mut inner = |suffix: &str| {
                nodes.push(NodeInfo {
                    name: format!("{name}.{suffix}"),
                    domain: Domain::Electrical,
                    internal: true,
                });
                Term::Node(nodes.len() - 1)
            };
            let (n1, n2) = (inner("1"), inner("2"));
            let part = |symbol,
                        physical,
                        bond,
                        label: &str,
                        analog: String,
                        phys: String,
                        terms: Vec<Term>,
                        state: Option<String>| Elem {
                component: ci,
                symbol,
                physical,
                bond,
                name: format!("{name} {label}"),
                analog: pretty(&analog),
                physical_value: pretty(&phys),
                terms,
                state,
                impedance: None,
            };
            let shaft = term("shaft");
            out.push(part(
                S::Resistor,
                P::Electrical,
                "R",
                "R",
                format!("R = {}", v("R")),
                format!("R = {}", v("R")),
                vec![term("p"), n1],
                None,
            ));
            out.push(part(
                S::Inductor,
                P::Electrical,
                "I",
                "L",
                format!("L = {}", v("L")),
                format!("L = {}", v("L")),
                vec![n1, n2],
                Some(format!("{name}.i")),
            ));
            out.push(part(
                S::Transformer,
                P::Motor,
                "GY",
                "K",
                format!("K = {}", v("K")),
                format!("K = {}", v("K")),
                vec![n2, term("n"), shaft, Term::Ground],
                None,
            ));
            out.push(part(
                S::Capacitor,
                P::Mass,
                "I",
                "J",
                format!("C = J = {}", analog_value(c, "J", false, "F")),
                format!("J = {}", v("J")),
                vec![shaft, Term::Ground],
                node_var("shaft"),
            ));
            if constant(c, "B") != Some(0.0) {
                out.push(part(
                    S::Resistor,
                    P::Damper,
                    "R",
                    "B",
                    format!("R = 1/B = {}", analog_value(c, "B", true, "ohm")),
                    format!("B = {}", v("B")),
                    vec![shaft, Term::Ground],
                    None,
                ));
            }
            if constant(c, "Tc") != Some(0.0) {
                let t = format!("Tc = {}", v("Tc"));
                out.push(part(
                    S::NonlinearResistor,
                    P::Friction,
                    "R",
                    "Tc",
                    t.clone(),
                    t,
                    vec![shaft, Term::Ground],
                    None,
                ));
            }
            return;
        }
        "scotch_yoke" => {
            let r = v("r");
            let two = |port: &str, ratio: &str| Elem {
                component: ci,
                symbol: S::ModulatedTransformer,
                physical: P::Crank,
                bond: "MTF",
                name: format!("{name} {port}"),
                analog: pretty(&format!("n = r*{ratio}(angle), r = {r}")),
                physical_value: pretty(&format!("r = {r}")),
                terms: vec![term("shaft"), Term::Ground, term(port), Term::Ground],
                state: None,
                impedance: None,
            };
            out.push(two("x", "cos"));
            if c.port_connected("y") {
                out.push(two("y", "sin"));
            }
            return;
        }
        _ => one(
            S::Resistor,
            P::Electrical,
            "R",
            c.kind.analogy.mobility.to_string(),
            String::new(),
            None,
        ),
    };
    out.push(e);
}

/// A user-defined component, drawn as the element its `bond_graph` says it is (in the mobility
/// analogy of its domain: a mechanical `C` is a spring, an inductor) between its two ports, or
/// as a labelled box. A component of three or more ports is a box per port, from the port's
/// node to the reference, each named `component.port`.
fn user_elements(
    c: &crate::validate::Component,
    ci: usize,
    name: &str,
    term: &dyn Fn(&str) -> Term,
) -> Vec<Elem> {
    use Physical as P;
    use Symbol as S;
    let ports: Vec<&str> = c.kind.ports.iter().map(|p| p.name).collect();
    let electrical = ports
        .first()
        .and_then(|p| c.port_domain(p))
        .is_none_or(|d| d == Domain::Electrical);
    let bond = c.kind.analogy.bond_graph;
    let params: Vec<String> = c
        .kind
        .params
        .iter()
        .filter_map(|p| value(c, p.name).map(|v| format!("{} = {v}", p.name)))
        .collect();
    let label = pretty(&format!("{}: {}", c.kind.type_name, params.join(", ")));
    if ports.len() > 2 {
        return ports
            .iter()
            .enumerate()
            .map(|(k, p)| Elem {
                component: ci,
                symbol: S::Box,
                physical: P::Electrical,
                bond,
                name: format!("{name}.{p}"),
                // The parameters once, at the first port.
                analog: if k == 0 { label.clone() } else { String::new() },
                physical_value: if k == 0 { label.clone() } else { String::new() },
                terms: vec![term(p), Term::Ground],
                state: None,
                impedance: None,
            })
            .collect();
    }
    let (symbol, physical) = match (bond, electrical) {
        ("R", true) => (S::NonlinearResistor, P::Electrical),
        ("R", false) => (S::NonlinearResistor, P::Damper),
        ("C", true) => (S::Capacitor, P::Electrical),
        ("C", false) => (S::Inductor, P::Spring),
        ("I", true) => (S::Inductor, P::Electrical),
        ("I", false) => (S::Capacitor, P::Mass),
        _ => (S::Box, P::Electrical),
    };
    let mut terms: Vec<Term> = ports.iter().map(|p| term(p)).collect();
    terms.resize(2, Term::Ground);
    vec![Elem {
        component: ci,
        symbol,
        physical,
        bond,
        name: name.to_string(),
        analog: label.clone(),
        physical_value: label,
        terms,
        state: None,
        impedance: None,
    }]
}

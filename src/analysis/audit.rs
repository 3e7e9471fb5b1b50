//! The energy audit: every component's mean power over a run's window, by role, and the check
//! that what the sources supply is what the other components take.
//!
//! Contract: [`measures`] adds one mean-power measure per component to an analysis (exact
//! integrals, over the same window as the analysis's own measures: the window of its first
//! measure that states one (`from`/`to`, or `periods` of an angle), else the default, the last
//! revolutions at periodic steady state or the whole run); [`audit`] reads them back into lines
//! and a balance, and says which window it took. Storage elements take zero on average at steady state; what they take over a
//! transient is the energy they stored. This module does not print.

use super::transient::Outcome;
use super::Prepared;
use crate::expr::Expr;
use crate::units::Dim;
use crate::validate::{Analysis, Measure, Stat, Window};

/// What a component does with power, from its bond-graph element.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// Sources (Se, Sf): their `power` is what they deliver.
    Supplies,
    /// Resistive elements (R): dissipated.
    Dissipates,
    /// Storage (I, C): stored and returned.
    Stores,
    /// Converters with losses (a DC motor): their `power` is their losses and storage.
    Converts,
    /// Ideal transformers and gyrators (TF, MTF, GY): zero up to rounding.
    Transfers,
}

pub fn role_of(kind: &crate::components::ComponentKind) -> Role {
    let bg = kind.analogy.bond_graph;
    if kind.is_source() {
        Role::Supplies
    } else if kind.type_name == "dc_motor" {
        Role::Converts
    } else if kind.user.is_some() && !["R", "I", "C", "TF", "MTF", "GY"].contains(&bg) {
        // A user component that does not say what it is: its power is losses and storage.
        Role::Converts
    } else if bg.starts_with('R') {
        Role::Dissipates
    } else if bg.starts_with('I') || bg.starts_with('C') {
        Role::Stores
    } else {
        Role::Transfers
    }
}

const PREFIX: &str = "audit:";

/// Where a converter's losses go: (variable, what it is). The rest of its `power` is stored.
const LOSS_PARTS: &[(&str, &str, &str)] = &[
    ("dc_motor", "p_copper", "copper loss in the winding"),
    ("dc_motor", "p_friction", "rotor friction"),
];

/// One mean-power measure per component, named `audit:<component>`; per converter, one per
/// loss part (`audit:<component>.<part>`); per storage element, the mean of |power|
/// (`audit|:<component>`), which is twice the energy it takes in and gives back per unit time.
pub fn measures(p: &Prepared, analysis: &Analysis) -> Vec<Measure> {
    let window = window_source(analysis).map_or(Window::Default, |m| m.window.clone());
    let measure =
        |c: &crate::validate::Component, name: String, expr: Expr, text: String| Measure {
            name,
            stat: Stat::Mean,
            text,
            expr,
            dim: Some(Dim::POWER),
            window: window.clone(),
            loc: c.name_loc.clone(),
            // Near-zero means (an ideal yoke, a spring at steady state) are rounding noise per
            // revolution: they must not hold the run back.
            settles: false,
        };
    let mut out = Vec::new();
    for c in &p.model.components {
        let power = Expr::reference(format!("{}.power", c.name));
        out.push(measure(
            c,
            format!("{PREFIX}{}", c.name),
            power.clone(),
            format!("{}.power", c.name),
        ));
        for (kind, var, _) in LOSS_PARTS {
            if *kind == c.kind.type_name {
                let r = format!("{}.{var}", c.name);
                out.push(measure(
                    c,
                    format!("{PREFIX}{}.{var}", c.name),
                    Expr::reference(r.as_str()),
                    r,
                ));
            }
        }
        if role_of(c.kind) == Role::Stores {
            // sqrt(P^2 + eps^2) - eps rather than abs(P): abs of an unknown would become a
            // mode with switching events of its own (an integrand must not change the run it
            // measures), and sqrt(P^2) has no derivative at P = 0. The bias is below eps = 1 pW.
            let eps = 1e-12;
            let square = Expr::bin(crate::expr::BinOp::Mul, power.clone(), power);
            let padded = Expr::bin(crate::expr::BinOp::Add, square, Expr::num(eps * eps));
            let root = Expr::Call(crate::expr::Func::Sqrt, thin_vec::thin_vec![padded]);
            let abs = Expr::bin(crate::expr::BinOp::Sub, root, Expr::num(eps));
            out.push(measure(
                c,
                format!("{EXCHANGE}{}", c.name),
                abs,
                format!("abs({}.power)", c.name),
            ));
        }
    }
    out
}

const EXCHANGE: &str = "audit|:";

/// The analysis's own measure whose window the audit takes: the first, in file order, that
/// states one. None: the measures use the default window, and so does the audit.
fn window_source(analysis: &Analysis) -> Option<&Measure> {
    analysis.measures.iter().find(|m| {
        m.window != Window::Default && !m.name.starts_with(PREFIX) && !m.name.starts_with(EXCHANGE)
    })
}

/// The window the audit's measures were taken over, in words, and how many periods it spans
/// (for the energy a storage element exchanges per period; None when it is not a number of
/// periods).
fn window_description(analysis: &Analysis, outcome: &Outcome) -> (String, Option<usize>) {
    let periodic_angle = analysis.periodic.as_ref().map(|p| p.angle_text.as_str());
    match window_source(analysis) {
        Some(m) => match &m.window {
            Window::Periods { angle, n } => {
                let angle = angle.as_ref().map(|a| a.to_string());
                let of = angle.as_deref().or(periodic_angle).unwrap_or("the angle");
                (
                    format!(
                        "the window of measure `{}`: the last {} of `{of}`",
                        m.name,
                        crate::output::counted(*n, "revolution")
                    ),
                    Some(*n),
                )
            }
            _ => (format!("the window of measure `{}`", m.name), None),
        },
        None => match &analysis.periodic {
            // The run may stop before it has as many revolutions as the default window.
            Some(per) => {
                let done = outcome.settle.as_ref().map_or(per.periods, |s| s.periods);
                let n = per.periods.min(done).max(1);
                (
                    format!(
                        "the measures' default window: the last {} of `{}`",
                        crate::output::counted(n, "period"),
                        per.angle_text
                    ),
                    Some(n),
                )
            }
            None => ("the whole run".to_string(), None),
        },
    }
}

/// Part of a converter's power: a loss, or what it stores.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Part {
    pub what: String,
    pub power: f64,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct Line {
    pub component: String,
    pub kind: &'static str,
    pub role: Role,
    /// Mean power over the window (W): delivered for a source, taken for the others.
    pub power: f64,
    /// A converter's losses, part by part, and the rest (stored and returned).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub parts: Vec<Part>,
    /// A storage element: the energy it takes in and gives back per period (J) at periodic
    /// steady state, or over the run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub exchanged: Option<f64>,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct Audit {
    /// The variant audited (None: the base model).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub variant: Option<String>,
    /// Periods in the window (periodic steady state), for `exchanged`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub periods: Option<usize>,
    pub from: f64,
    pub to: f64,
    /// Which window `from` .. `to` is, in words: a measure's, the default one, the whole run.
    pub window: String,
    pub lines: Vec<Line>,
    /// What the sources deliver, and what all the other components take.
    pub supplied: f64,
    pub taken: f64,
    /// supplied - taken.
    pub balance: f64,
}

/// Reads the audit measures of a finished run of `analysis` (and removes them from its
/// measure list).
pub fn audit(p: &Prepared, outcome: &mut Outcome, analysis: &Analysis) -> Audit {
    let (window, periods) = window_description(analysis, outcome);
    let mut lines = Vec::new();
    let (mut from, mut to) = (f64::NAN, f64::NAN);
    for c in &p.model.components {
        let name = format!("{PREFIX}{}", c.name);
        if let Some(m) = outcome.measures.iter().find(|m| m.name == name) {
            from = m.from;
            to = m.to;
            let value_of = |n: &str| {
                outcome
                    .measures
                    .iter()
                    .find(|m| m.name == n)
                    .map(|m| m.value)
            };
            let mut parts: Vec<Part> = LOSS_PARTS
                .iter()
                .filter(|(kind, _, _)| *kind == c.kind.type_name)
                .filter_map(|(_, var, what)| {
                    let power = value_of(&format!("{PREFIX}{}.{var}", c.name))?;
                    Some(Part {
                        what: what.to_string(),
                        power,
                    })
                })
                .collect();
            if !parts.is_empty() {
                let losses: f64 = parts.iter().map(|x| x.power).sum();
                parts.push(Part {
                    what: "stored and returned".into(),
                    power: m.value - losses,
                });
            }
            // The mean of |P| over the window is twice what goes in (and comes back) per unit
            // time: in = out = (mean |P|) * window / 2 per window.
            let exchanged = value_of(&format!("{EXCHANGE}{}", c.name)).map(|mean_abs| {
                let span = m.to - m.from;
                mean_abs * span / 2.0 / periods.unwrap_or(1).max(1) as f64
            });
            lines.push(Line {
                component: c.name.clone(),
                kind: c.kind.type_name,
                role: role_of(c.kind),
                power: m.value,
                parts,
                exchanged,
            });
        }
    }
    outcome
        .measures
        .retain(|m| !m.name.starts_with(PREFIX) && !m.name.starts_with(EXCHANGE));
    let supplied: f64 = lines
        .iter()
        .filter(|l| l.role == Role::Supplies)
        .map(|l| l.power)
        .sum();
    let taken: f64 = lines
        .iter()
        .filter(|l| l.role != Role::Supplies)
        .map(|l| l.power)
        .sum();
    Audit {
        variant: None,
        periods,
        from,
        to,
        window,
        lines,
        supplied,
        taken,
        balance: supplied - taken,
    }
}

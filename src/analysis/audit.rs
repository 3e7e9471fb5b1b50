//! The energy audit: every component's mean power over a run's window, by role, and the check
//! that what the sources supply is what the other components take.
//!
//! Contract: [`measures`] adds one mean-power measure per component to an analysis (exact
//! integrals, over the same window as the analysis's other measures: the last revolutions at
//! periodic steady state, else the whole run); [`audit`] reads them back into lines and a
//! balance. Storage elements take zero on average at steady state; what they take over a
//! transient is the energy they stored. This module does not print.

use super::transient::Outcome;
use super::Prepared;
use crate::expr::Expr;
use crate::units::Dim;
use crate::validate::{Measure, Stat, Window};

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
    } else if bg.starts_with('R') {
        Role::Dissipates
    } else if bg.starts_with('I') || bg.starts_with('C') {
        Role::Stores
    } else {
        Role::Transfers
    }
}

const PREFIX: &str = "audit:";

/// One mean-power measure per component, named `audit:<component>`.
pub fn measures(p: &Prepared) -> Vec<Measure> {
    p.model
        .components
        .iter()
        .map(|c| Measure {
            name: format!("{PREFIX}{}", c.name),
            stat: Stat::Mean,
            text: format!("{}.power", c.name),
            expr: Expr::Ref(format!("{}.power", c.name)),
            dim: Some(Dim::POWER),
            window: Window::Default,
            loc: c.name_loc.clone(),
            // Near-zero means (an ideal yoke, a spring at steady state) are rounding noise per
            // revolution: they must not hold the run back.
            settles: false,
        })
        .collect()
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct Line {
    pub component: String,
    pub kind: &'static str,
    pub role: Role,
    /// Mean power over the window (W): delivered for a source, taken for the others.
    pub power: f64,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct Audit {
    pub from: f64,
    pub to: f64,
    pub lines: Vec<Line>,
    /// What the sources deliver, and what all the other components take.
    pub supplied: f64,
    pub taken: f64,
    /// supplied - taken.
    pub balance: f64,
}

/// Reads the audit measures of a finished run (and removes them from its measure list).
pub fn audit(p: &Prepared, outcome: &mut Outcome) -> Audit {
    let mut lines = Vec::new();
    let (mut from, mut to) = (f64::NAN, f64::NAN);
    for c in &p.model.components {
        let name = format!("{PREFIX}{}", c.name);
        if let Some(m) = outcome.measures.iter().find(|m| m.name == name) {
            from = m.from;
            to = m.to;
            lines.push(Line {
                component: c.name.clone(),
                kind: c.kind.type_name,
                role: role_of(c.kind),
                power: m.value,
            });
        }
    }
    outcome.measures.retain(|m| !m.name.starts_with(PREFIX));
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
        from,
        to,
        lines,
        supplied,
        taken,
        balance: supplied - taken,
    }
}

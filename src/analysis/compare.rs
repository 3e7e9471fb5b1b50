//! Two versions of a model side by side (`bondsim diff`): what differs in the network as
//! written, in the compiled system, and in the results of one analysis.
//!
//! Contract: a difference is stated in the model's terms (component, port, node and parameter
//! names, values with units), never as variable numbers; lists keep the order of the first
//! model, then the second's additions, so the same two models always give the same diff. This
//! module computes; `output::diff` renders text and Markdown, and the JSON is this data.

use super::audit::Audit;
use super::transient::MeasureValue;
use super::Prepared;
use crate::validate::{CParam, Component, PValue};
use serde::Serialize;

/// One side of a comparison: a model file and the variant built from it.
#[derive(Clone, Debug, Serialize)]
pub struct SideLabel {
    /// What the reports call it: the variant's name, or the file's when two files are compared.
    pub label: String,
    pub file: String,
    pub variant: Option<String>,
}

#[derive(Clone, Debug, Serialize)]
pub struct ComponentEntry {
    pub name: String,
    pub kind: String,
    /// `port=node`, in the kind's port order.
    pub ports: Vec<String>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Retyped {
    pub name: String,
    pub from: String,
    pub to: String,
}

#[derive(Clone, Debug, Serialize)]
pub struct Rewired {
    pub component: String,
    pub port: String,
    pub from: String,
    pub to: String,
}

/// A parameter whose value differs: a top-level one (`component` None) or a component's.
#[derive(Clone, Debug, Serialize)]
pub struct ParameterChange {
    pub component: Option<String>,
    pub name: String,
    /// As the model gives it, with its unit (`1.18435 kN/m (k = m*(2*pi*f_res)^2)`); None when
    /// that side does not have the parameter.
    pub from: Option<String>,
    pub to: Option<String>,
    /// Relative change of a number present on both sides.
    pub change: Option<f64>,
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct StructureDiff {
    pub added: Vec<ComponentEntry>,
    pub removed: Vec<ComponentEntry>,
    pub retyped: Vec<Retyped>,
    pub rewired: Vec<Rewired>,
    pub parameters: Vec<ParameterChange>,
}

impl StructureDiff {
    pub fn is_empty(&self) -> bool {
        self.added.is_empty()
            && self.removed.is_empty()
            && self.retyped.is_empty()
            && self.rewired.is_empty()
            && self.parameters.is_empty()
    }
}

/// The compiled system of one side, in names.
#[derive(Clone, Debug, Serialize)]
pub struct CompiledSummary {
    pub equations: usize,
    pub unknowns: usize,
    pub states: Vec<String>,
    pub algebraic: usize,
    /// The constraints index reduction differentiated (each as `lhs = rhs`, and whose it is).
    pub constraints: Vec<String>,
    /// The DAE's differentiation index before reduction (1 when nothing was differentiated).
    pub index: usize,
    pub dummy_derivatives: Vec<String>,
}

#[derive(Clone, Debug, Serialize)]
pub struct MeasureChange {
    pub name: String,
    pub unit: String,
    pub a: Option<f64>,
    pub b: Option<f64>,
    /// (b - a) / |a|, in per cent.
    pub change_percent: Option<f64>,
}

/// A component's mean power on each side (`--audit`).
#[derive(Clone, Debug, Serialize)]
pub struct PowerChange {
    pub component: String,
    pub a: Option<f64>,
    pub b: Option<f64>,
    pub difference: Option<f64>,
}

#[derive(Clone, Debug, Serialize)]
pub struct ResultsDiff {
    pub analysis: String,
    pub measures: Vec<MeasureChange>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub audit: Option<Vec<PowerChange>>,
    /// Supplied power on each side, when audited.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub supplied: Option<(f64, f64)>,
}

#[derive(Clone, Debug, Serialize)]
pub struct ModelDiff {
    pub a: SideLabel,
    pub b: SideLabel,
    pub structure: StructureDiff,
    pub compiled: (CompiledSummary, CompiledSummary),
    #[serde(skip_serializing_if = "Option::is_none")]
    pub results: Option<ResultsDiff>,
}

fn entry(m: &crate::validate::Checked, c: &Component) -> ComponentEntry {
    ComponentEntry {
        name: c.name.clone(),
        kind: c.kind.type_name.to_string(),
        ports: c
            .ports
            .iter()
            .map(|p| format!("{}={}", p.port, m.node_name(p.node)))
            .collect(),
    }
}

/// A component parameter as the model gives it, with its unit.
fn shown(c: &Component, p: &CParam) -> String {
    match &p.value {
        PValue::Const(v) => {
            let unit = c
                .kind
                .param(p.name)
                .and_then(|d| {
                    d.dim
                        .resolve(|g| c.group_domains.get(g as usize).copied().flatten())
                })
                .map(|d| d.unit())
                .unwrap_or_default();
            let value = crate::output::format_si(*v, &unit);
            let literal = matches!(
                crate::expr::parse(&p.text),
                Ok(crate::expr::Expr::Num { .. })
            ) || p.text == value;
            if literal {
                value
            } else {
                format!("{value} ({})", p.text)
            }
        }
        PValue::Expr(_) => p.text.clone(),
    }
}

fn number(p: &CParam) -> Option<f64> {
    match p.value {
        PValue::Const(v) => Some(v),
        PValue::Expr(_) => None,
    }
}

fn relative(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    let (a, b) = (a?, b?);
    (a != 0.0 && a.is_finite() && b.is_finite()).then(|| (b - a) / a.abs())
}

/// What differs between the two models as validated.
pub fn structure(a: &crate::validate::Checked, b: &crate::validate::Checked) -> StructureDiff {
    let mut d = StructureDiff::default();
    for ca in &a.components {
        let Some((_, cb)) = b.component(&ca.name) else {
            d.removed.push(entry(a, ca));
            continue;
        };
        if ca.kind.type_name != cb.kind.type_name {
            d.retyped.push(Retyped {
                name: ca.name.clone(),
                from: ca.kind.type_name.to_string(),
                to: cb.kind.type_name.to_string(),
            });
            continue;
        }
        for pa in &ca.ports {
            let to = cb
                .node_of(pa.port)
                .map(|n| b.node_name(n).to_string())
                .unwrap_or_else(|| "(unconnected)".into());
            let from = a.node_name(pa.node);
            if from != to {
                d.rewired.push(Rewired {
                    component: ca.name.clone(),
                    port: pa.port.to_string(),
                    from: from.to_string(),
                    to,
                });
            }
        }
        for pa in &ca.params {
            let pb = cb.param(pa.name);
            let (sa, sb) = (Some(shown(ca, pa)), pb.map(|p| shown(cb, p)));
            if sa != sb {
                d.parameters.push(ParameterChange {
                    component: Some(ca.name.clone()),
                    name: pa.name.to_string(),
                    from: sa,
                    to: sb,
                    change: relative(number(pa), pb.and_then(number)),
                });
            }
        }
        for pb in &cb.params {
            if ca.param(pb.name).is_none() {
                d.parameters.push(ParameterChange {
                    component: Some(ca.name.clone()),
                    name: pb.name.to_string(),
                    from: None,
                    to: Some(shown(cb, pb)),
                    change: None,
                });
            }
        }
    }
    for cb in &b.components {
        if a.component(&cb.name).is_none() {
            d.added.push(entry(b, cb));
        }
    }
    let top = |m: &crate::validate::Checked, name: &str| {
        m.parameters.iter().find(|p| p.name == name).map(|p| {
            let unit = crate::output::unit_of(p.dim.known());
            let value = crate::output::format_si(p.value, &unit);
            let literal = matches!(
                crate::expr::parse(&p.text),
                Ok(crate::expr::Expr::Num { .. })
            ) || p.text == value;
            let text = if literal {
                value
            } else {
                format!("{value} ({})", p.text)
            };
            (text, p.value)
        })
    };
    let mut names: Vec<&str> = a.parameters.iter().map(|p| p.name.as_str()).collect();
    for p in &b.parameters {
        if !names.contains(&p.name.as_str()) {
            names.push(&p.name);
        }
    }
    for name in names {
        let (ta, tb) = (top(a, name), top(b, name));
        if ta.as_ref().map(|t| &t.0) != tb.as_ref().map(|t| &t.0) {
            d.parameters.push(ParameterChange {
                component: None,
                name: name.to_string(),
                change: relative(ta.as_ref().map(|t| t.1), tb.as_ref().map(|t| t.1)),
                from: ta.map(|t| t.0),
                to: tb.map(|t| t.0),
            });
        }
    }
    d
}

/// The compiled system of a prepared model, in names.
pub fn compiled(p: &Prepared) -> CompiledSummary {
    let r = &p.reduced;
    let d = &r.dae;
    let mut depth_max = 0;
    let mut constraints = Vec::new();
    for &e in &r.differentiated {
        let mut depth = 0;
        let mut at = e;
        while let crate::equations::EqOrigin::Differentiated(parent) = d.equations[at].origin {
            depth += 1;
            at = parent;
            if depth > d.equations.len() {
                break;
            }
        }
        depth_max = depth_max.max(depth);
        if let crate::equations::EqOrigin::Differentiated(parent) = d.equations[e].origin {
            let pe = &d.equations[parent];
            constraints.push(format!(
                "{} = {} ({})",
                d.show(&pe.lhs),
                d.show(&pe.rhs),
                d.describe_origin(&pe.origin)
            ));
        }
    }
    CompiledSummary {
        equations: r.equations.len(),
        unknowns: r.y_vars.len(),
        states: r.states().map(|k| d.variables[k].name.clone()).collect(),
        algebraic: r.differential.iter().filter(|s| !**s).count(),
        constraints,
        index: if r.differentiated.is_empty() {
            1
        } else {
            depth_max + 1
        },
        dummy_derivatives: r
            .dummies
            .iter()
            .map(|dm| d.variables[dm.var].name.clone())
            .collect(),
    }
}

/// Every measure of either side, in the first side's order, with the change in per cent.
pub fn measures(a: &[MeasureValue], b: &[MeasureValue]) -> Vec<MeasureChange> {
    let mut names: Vec<(&str, &str)> = a
        .iter()
        .map(|m| (m.name.as_str(), m.unit.as_str()))
        .collect();
    for m in b {
        if !names.iter().any(|n| n.0 == m.name) {
            names.push((&m.name, &m.unit));
        }
    }
    let value = |side: &[MeasureValue], name: &str| {
        side.iter()
            .find(|m| m.name == name && m.complete)
            .map(|m| m.value)
    };
    names
        .into_iter()
        .map(|(name, unit)| {
            let (va, vb) = (value(a, name), value(b, name));
            MeasureChange {
                name: name.to_string(),
                unit: unit.to_string(),
                a: va,
                b: vb,
                change_percent: relative(va, vb).map(|r| 100.0 * r),
            }
        })
        .collect()
}

/// Each component's mean power on both sides, in the first side's order.
pub fn audits(a: &Audit, b: &Audit) -> Vec<PowerChange> {
    let mut names: Vec<&str> = a.lines.iter().map(|l| l.component.as_str()).collect();
    for l in &b.lines {
        if !names.contains(&l.component.as_str()) {
            names.push(&l.component);
        }
    }
    let power = |side: &Audit, name: &str| {
        side.lines
            .iter()
            .find(|l| l.component == name)
            .map(|l| l.power)
    };
    names
        .into_iter()
        .map(|name| {
            let (pa, pb) = (power(a, name), power(b, name));
            PowerChange {
                component: name.to_string(),
                a: pa,
                b: pb,
                difference: match (pa, pb) {
                    (Some(x), Some(y)) => Some(y - x),
                    (Some(x), None) => Some(-x),
                    (None, Some(y)) => Some(y),
                    (None, None) => None,
                },
            }
        })
        .collect()
}

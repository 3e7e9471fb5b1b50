//! Validation: from the file's shape ([`model::Model`](crate::model::Model)) to a checked model
//! ([`Checked`]).
//!
//! Contract: on success every parameter is a finite SI number of a known dimension; every
//! component has a registered kind, all its required ports connected to nodes of the right
//! domain, and every parameter value checked for dimension and bounds (a constant folded to a
//! number; a time- or variable-dependent value kept as an expression whose references name real
//! variables); every node has a domain; every analysis has valid settings and outputs. All
//! mistakes are collected, each at its JSON location, in the model's own words. Variants are
//! applied here ([`apply_variant`]). Topology (references, source loops) is checked in `network`.
//!
//! Code map: the check for a mistake is found by its kind; each submodule is one
//! `impl Validator` block.
//! - `mod.rs`: the checked types, the entry points ([`validate`], [`apply_variant`],
//!   [`set_parameter`], [`default_notes`]), the `Validator` and the helpers its parts share
//!   (names, `comp.var` references, spans in a value, suggestions).
//! - `parameters.rs`: top-level parameters (names, duplicates, dependency order, cycles), reading
//!   a value as written, folding constants, unknown names.
//! - `ports.rs`: declared nodes, component names, kinds and ports, node domains, `layout.order`.
//! - `values.rs`: component parameter values (choices, waveforms, dimensions, bounds, time and
//!   variable dependence, references to model variables) and plain numeric fields.
//! - `analyses.rs`: analyses and their settings and outputs, measures, `periodic`, sweeps and
//!   targets and the analyses they run, and the names of analyses, measures and variants.

mod analyses;
mod montecarlo;
mod parameters;
mod ports;
mod studies;
mod values;

use crate::components::{ComponentKind, Domain, Instance, PortDomain};
use crate::diagnostics::{did_you_mean, Code, Diagnostic, Location, Report};
use crate::expr::{self, DimOf, Expr};
use crate::model::{list, ComponentDecl, Model, Param, Spanned, ValueSrc};
use crate::units::Dim;
use std::collections::BTreeMap;

pub const GROUND: &str = "ground";

/// Constants an expression may use besides parameters.
pub const CONSTANTS: &[(&str, f64)] = &[("pi", std::f64::consts::PI)];

#[derive(Clone, Debug)]
pub struct ParamValue {
    pub name: String,
    pub value: f64,
    pub dim: DimOf,
    pub text: String,
    pub loc: Location,
}

/// Where a node is connected: ground or one of the model's nodes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum NodeRef {
    Ground,
    Node(usize),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DomainSource {
    Declared,
    /// Fixed by a port of a component kind with a fixed domain.
    Port,
    /// Only generic ports meet here and nothing declares it: electrical by default.
    Default,
}

#[derive(Clone, Debug)]
pub struct Node {
    pub name: String,
    pub domain: Domain,
    pub domain_source: DomainSource,
    /// The `nodes` entry, or the first port that names it.
    pub loc: Location,
}

#[derive(Clone, Debug)]
pub struct PortConn {
    pub port: &'static str,
    pub node: NodeRef,
    /// The `ports` entry; None when an optional port was left out and tied to ground.
    pub loc: Option<Location>,
}

/// One port's connection, as the network stage reads it. `Checked::netlist` holds every
/// component's ports, in component order and, within a component, in the order of its `ports`:
/// a large network's components are hundreds of bytes each with their locations and
/// parameters, and the network checks need only this (48 bytes a port). Gathered while each
/// component is being checked, so that no pass over the components is needed for it.
#[derive(Clone, Copy, Debug)]
pub struct PortEnd {
    pub component: u32,
    pub kind: &'static ComponentKind,
    pub port: &'static str,
    pub node: NodeRef,
}

/// A checked parameter value.
#[derive(Clone, Debug)]
pub enum PValue {
    Const(f64),
    /// Depends on time or model variables; parameter names are already replaced by numbers.
    Expr(Expr),
}

#[derive(Clone, Debug)]
pub struct CParam {
    pub name: &'static str,
    pub value: PValue,
    /// As written (`"3 g"`), or the default's text.
    pub text: String,
    pub defaulted: bool,
    pub loc: Option<Location>,
    pub breakpoints: Vec<f64>,
}

#[derive(Clone, Debug)]
pub struct Component {
    pub name: String,
    pub kind: &'static ComponentKind,
    pub ports: Vec<PortConn>,
    pub group_domains: Vec<Option<Domain>>,
    pub params: Vec<CParam>,
    pub loc: Location,
    /// The `name` entry, where messages about the whole component point.
    pub name_loc: Location,
}

impl Component {
    pub fn param(&self, name: &str) -> Option<&CParam> {
        self.params.iter().find(|p| p.name == name)
    }
    pub fn node_of(&self, port: &str) -> Option<NodeRef> {
        self.ports.iter().find(|p| p.port == port).map(|p| p.node)
    }
    pub fn port_connected(&self, port: &str) -> bool {
        matches!(self.node_of(port), Some(NodeRef::Node(_)))
    }
    /// Domain of a port: fixed by its kind, or its group's.
    pub fn port_domain(&self, port: &str) -> Option<Domain> {
        match self.kind.port(port)?.domain {
            PortDomain::Fixed(d) => Some(d),
            PortDomain::Group(g) => self.group_domains.get(g as usize).copied().flatten(),
        }
    }
    /// Runs `f` with the [`Instance`] view of this component.
    pub fn with_instance<R>(&self, f: impl FnOnce(&Instance) -> R) -> R {
        // A value written as a plain quantity reads as written ("3 g"); an expression also shows
        // its value ("k = 1.184 kN/m"), but for a model parameter of the same name, which would
        // read `k = k = 1 kN/m` where it is shown as `k = ...`.
        let text = |p: &str| {
            let c = self.param(p)?;
            let literal = matches!(expr::parse(&c.text), Ok(Expr::Num { .. }));
            let own_name = c.text.trim() == p;
            match (&c.value, literal) {
                (PValue::Const(v), false) => {
                    let unit = self
                        .kind
                        .param(p)
                        .and_then(|d| {
                            d.dim
                                .resolve(|g| self.group_domains.get(g as usize).copied().flatten())
                        })
                        .map(|d| d.unit())
                        .unwrap_or_default();
                    let shown = crate::output::format_si(*v, &unit);
                    Some(if own_name {
                        shown
                    } else {
                        format!("{} = {shown}", c.text)
                    })
                }
                _ => Some(c.text.clone()),
            }
        };
        let value = |p: &str| match self.param(p).map(|c| &c.value) {
            Some(PValue::Const(v)) => Some(*v),
            _ => None,
        };
        let inst = Instance {
            name: &self.name,
            kind: self.kind,
            group_domains: &self.group_domains,
            param_text: &text,
            param_value: &value,
        };
        f(&inst)
    }
    pub fn describe(&self) -> String {
        self.with_instance(|i| (self.kind.describe)(i))
    }
    /// Dimension of one of this component's exposed variables.
    pub fn variable_dim(&self, var: &str) -> Option<Dim> {
        let v = self.kind.variable(var)?;
        v.dim
            .resolve(|g| self.group_domains.get(g as usize).copied().flatten())
    }
}

#[derive(Clone, Debug)]
pub struct Analysis {
    pub name: String,
    pub kind: String,
    pub start: f64,
    pub stop: f64,
    pub step: f64,
    pub rtol: Option<f64>,
    pub atol: Option<f64>,
    pub max_step: Option<f64>,
    /// `"error_test": "all"`: algebraic unknowns join IDA's local error test (default: states).
    pub error_test_all: bool,
    /// `"linear_solver"`: Some(true) sparse, Some(false) dense, None auto (by size).
    pub sparse: Option<bool>,
    pub measures: Vec<Measure>,
    pub periodic: Option<Periodic>,
    pub sweep: Option<SweepSpec>,
    pub target: Option<TargetSpec>,
    /// (dotted name, component index, variable) of each output.
    pub outputs: Vec<(String, usize, String)>,
    pub loc: Location,
}

/// What a measure computes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Stat {
    Mean,
    Rms,
    Min,
    Max,
    PeakToPeak,
    Final,
    /// The mean frequency of an angle, in Hz.
    Frequency,
}

impl Stat {
    pub const ALL: &'static [(&'static str, Stat)] = &[
        ("mean", Stat::Mean),
        ("rms", Stat::Rms),
        ("min", Stat::Min),
        ("max", Stat::Max),
        ("peak_to_peak", Stat::PeakToPeak),
        ("final", Stat::Final),
        ("frequency", Stat::Frequency),
    ];
    pub fn name(self) -> &'static str {
        Stat::ALL
            .iter()
            .find(|s| s.1 == self)
            .map(|s| s.0)
            .unwrap_or("?")
    }
}

/// Over which part of the run a measure is taken.
#[derive(Clone, Debug, PartialEq)]
pub enum Window {
    /// The last `periods` whole periods of the analysis's periodic angle when it has one, else
    /// the whole run.
    Default,
    /// The last `n` whole periods of an angle (None: the periodic angle of the analysis).
    Periods { angle: Option<Expr>, n: usize },
    /// From `from` to `to` seconds (`to` None: the end of the run).
    Time { from: f64, to: Option<f64> },
}

#[derive(Clone, Debug)]
pub struct Measure {
    pub name: String,
    pub stat: Stat,
    /// The expression measured, as written, and over the model's variables (parameters folded).
    pub text: String,
    pub expr: Expr,
    /// Its dimension (Hz for a frequency), when known.
    pub dim: Option<Dim>,
    pub window: Window,
    pub loc: Location,
    /// Whether it takes part in the periodic steady-state test (the analysis's own measures do;
    /// the audit's, added by the engine, do not).
    pub settles: bool,
}

/// Run until the motion is periodic.
#[derive(Clone, Debug)]
pub struct Periodic {
    pub angle_text: String,
    pub angle: Expr,
    /// Relative change of every measure between consecutive periods that counts as settled.
    pub rtol: f64,
    /// How many consecutive periods must agree; also the default averaging window.
    pub periods: usize,
}

#[derive(Clone, Debug)]
pub struct SweepSpec {
    pub analysis: String,
    /// Each swept top-level parameter and its values in SI units (a grid over all of them).
    pub parameters: Vec<(String, Vec<f64>)>,
    /// Variants to run (None: the base model).
    pub variants: Vec<Option<String>>,
    /// Measures to report (empty: all of the inner analysis's).
    pub measures: Vec<String>,
    /// `continuation`: each point starts from its neighbour's final state (None: by the inner
    /// analysis, see [`warm_starts`]).
    pub continuation: Option<bool>,
    /// A Monte Carlo study: its points are random samples of `monte_carlo.distributions`
    /// instead of the grid of `parameters` (which then lists the names, with no values).
    pub monte_carlo: Option<MonteCarloSpec>,
}

/// A Monte Carlo study's sampling (`"type": "monte_carlo"`): sample i draws every parameter
/// from its distribution with a random stream that depends only on the seed, i and the
/// parameter's place, so that any shard of the samples is the same numbers as the whole run.
#[derive(Clone, Debug, PartialEq)]
pub struct MonteCarloSpec {
    pub samples: usize,
    pub seed: u64,
    /// Bins of each measure's histogram.
    pub bins: usize,
    /// Each varied top-level parameter and its distribution, in the order written.
    pub distributions: Vec<(String, Distribution)>,
}

/// A parameter's distribution, in SI units.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
#[serde(tag = "distribution", rename_all = "snake_case")]
pub enum Distribution {
    Normal {
        mean: f64,
        sd: f64,
    },
    Uniform {
        from: f64,
        to: f64,
    },
    /// ln(x) is normal with mean ln(median) and standard deviation `sigma`.
    Lognormal {
        median: f64,
        sigma: f64,
    },
}

/// The most samples a Monte Carlo study may have (per variant); shard larger studies' runs with
/// `--shard`, which only draws its own samples.
pub const MAX_MONTE_CARLO_SAMPLES: usize = 10_000_000;

/// The most grid points a sweep may have (the product over its parameters), per variant.
pub const MAX_SWEEP_POINTS: usize = 100_000;

/// Whether the runs of a study start from a neighbour's final state. A periodic analysis
/// warm-starts by default (its steady state does not depend on where it starts, unless two
/// cycles coexist, which the sweep checks); a plain transient starts every run from the model's
/// initial values, because its answer depends on them, unless the study asks for continuation.
pub fn warm_starts(continuation: Option<bool>, inner: &Analysis) -> bool {
    continuation.unwrap_or(inner.periodic.is_some())
}

#[derive(Clone, Debug)]
pub struct TargetSpec {
    pub analysis: String,
    pub parameter: String,
    pub measure: String,
    /// The value the measure must reach, in SI units.
    pub value: f64,
    pub bracket: (f64, f64),
    /// Relative tolerance on the measure.
    pub tol: f64,
    pub max_iter: usize,
    pub variants: Vec<Option<String>>,
    /// `continuation`, as for a sweep ([`warm_starts`]).
    pub continuation: Option<bool>,
}

/// A model that passed validation.
#[derive(Clone, Debug)]
pub struct Checked {
    pub name: String,
    pub description: Option<String>,
    pub parameters: Vec<ParamValue>,
    pub nodes: Vec<Node>,
    pub components: Vec<Component>,
    /// Every component's ports, flattened ([`PortEnd`]). Read by [`crate::network::Network::build`]
    /// only, and emptied once the network is checked (`lib.rs`: at 10^5 masses, 24 MB that no
    /// later stage reads).
    pub netlist: Vec<PortEnd>,
    pub analyses: Vec<Analysis>,
    pub variants: Vec<String>,
    /// The variant this model was built for (None: the base model).
    pub variant: Option<String>,
    /// `layout.order`, as node indices: the drawing walks these nodes first, in this order.
    pub layout_order: Vec<usize>,
}

impl Checked {
    pub fn component(&self, name: &str) -> Option<(usize, &Component)> {
        self.components
            .iter()
            .enumerate()
            .find(|(_, c)| c.name == name)
    }
    pub fn node_name(&self, n: NodeRef) -> &str {
        match n {
            NodeRef::Ground => GROUND,
            NodeRef::Node(i) => &self.nodes[i].name,
        }
    }
}

/// Applies a variant to the model's declarations: removes, then sets, then adds.
pub fn apply_variant(m: &Model, name: &str, report: &mut Report) -> Option<Model> {
    let v = m.variants.iter().find(|v| v.name.value == name)?;
    // The other variants only by name, and only when a study lists variants (it reads their
    // names): with thousands of variants, copying every one for each variant made `check`
    // quadratic in them.
    let listed = m
        .analyses
        .iter()
        .any(|a| a.lists.iter().any(|l| l.0.value == "variants"));
    let Model {
        format,
        name: model_name,
        description,
        parameters,
        nodes,
        components,
        variants,
        analyses,
        layout_order,
        definitions,
        imports,
        overrides,
        removals,
        bounded,
        replaced,
    } = m;
    let mut out = Model {
        format: format.clone(),
        name: model_name.clone(),
        description: description.clone(),
        parameters: parameters.clone(),
        nodes: nodes.clone(),
        components: components.clone(),
        variants: variants
            .iter()
            .filter(|x| listed || x.name.value == name)
            .map(|x| crate::model::Variant {
                name: x.name.clone(),
                remove: Vec::new(),
                add: Vec::new(),
                set: Vec::new(),
                description: x.description.clone(),
            })
            .collect(),
        analyses: analyses.clone(),
        layout_order: layout_order.clone(),
        definitions: definitions.clone(),
        imports: imports.clone(),
        overrides: overrides.clone(),
        removals: removals.clone(),
        bounded: bounded.clone(),
        replaced: replaced.clone(),
    };
    for r in &v.remove {
        // A part of a subsystem instance: removed, and checked, when flattening.
        if r.value.contains('.') && !m.components.iter().any(|c| c.name.value == r.value) {
            if out.removals.iter().any(|x| x.value == r.value) {
                report.push(
                    Diagnostic::error(
                        Code::DuplicateName,
                        format!("variant `{name}` removes `{}` twice", r.value),
                    )
                    .at_loc(&r.loc)
                    .help("list each component once in `remove`"),
                );
            } else {
                out.removals.push(r.clone());
            }
            continue;
        }
        let before = out.components.len();
        out.components.retain(|c| c.name.value != r.value);
        if out.components.len() == before {
            // Removed already by this variant: a repeat, not a typo.
            if m.components.iter().any(|c| c.name.value == r.value) {
                report.push(
                    Diagnostic::error(
                        Code::DuplicateName,
                        format!("variant `{name}` removes `{}` twice", r.value),
                    )
                    .at_loc(&r.loc)
                    .help("list each component once in `remove`"),
                );
                continue;
            }
            let names: Vec<&str> = m.components.iter().map(|c| c.name.value.as_str()).collect();
            let message = if is_command_line(name) {
                format!("{}: the model has no component `{}`", r.loc.path, r.value)
            } else {
                format!(
                    "variant `{name}` removes `{}`, which is not a component",
                    r.value
                )
            };
            let mut d = Diagnostic::error(Code::UnknownComponentRef, message).at_loc(&r.loc);
            if let Some(s) = did_you_mean(&r.value, names.iter().copied()) {
                d = d.help(s);
            }
            report.push(d);
        }
    }
    for s in &v.set {
        match out
            .parameters
            .iter_mut()
            .find(|p| p.name.value == s.name.value)
        {
            Some(p) => p.value = s.value.clone(),
            // A part's parameter (`t1.L`, `R1.R`): applied, and checked, when flattening.
            None if s.name.value.contains('.') => out.overrides.push(s.clone()),
            None => {
                let names: Vec<&str> = m.parameters.iter().map(|p| p.name.value.as_str()).collect();
                let mut d = Diagnostic::error(
                    Code::UnknownParameter,
                    format!(
                        "variant `{name}` sets `{}`, which is not a top-level parameter",
                        s.name.value
                    ),
                )
                .at_loc(&s.name.loc);
                d = d.help(suggest(
                    &s.name.value,
                    &names,
                    "`set` changes entries of `parameters`",
                ));
                report.push(d);
            }
        }
    }
    out.components.extend(v.add.iter().cloned());
    let removed: Vec<&str> = v
        .remove
        .iter()
        .map(|r| r.value.as_str())
        .filter(|r| {
            m.components.iter().any(|c| c.name.value == *r)
                && !v.add.iter().any(|c| c.name.value == *r)
        })
        .collect();
    if !removed.is_empty() && !drop_readers_of_removed(&mut out, name, &removed, report) {
        return None;
    }
    Some(out)
}

/// Whether a variant is the command line's `--remove` (`lib::select_variant`), not the file's.
fn is_command_line(variant: &str) -> bool {
    variant.starts_with("--")
}

/// Who removes a component, as messages name it: "variant `no_springs`" or "`--remove springs`".
fn remover(variant: &str) -> String {
    if is_command_line(variant) {
        format!("`{variant}`")
    } else {
        format!("variant `{variant}`")
    }
}

/// Whether a study (a target or a sweep) runs the variant: it lists it in `variants`. A
/// command-line removal applies to every run, so every study runs it.
fn study_runs(a: &crate::model::AnalysisDecl, variant: &str) -> bool {
    is_command_line(variant)
        || a.lists
            .iter()
            .filter(|l| l.0.value == "variants")
            .any(|l| l.1.iter().any(|v| v.value == variant))
}

/// The measures that the targets and sweeps which run the variant need, with the study's name.
fn measures_needed(
    m: &Model,
    runs: &dyn Fn(&crate::model::AnalysisDecl) -> bool,
) -> Vec<(String, String)> {
    let text_setting = |a: &crate::model::AnalysisDecl, key: &str| {
        a.settings
            .iter()
            .find(|p| p.name.value == key)
            .and_then(|p| match &p.value.value {
                ValueSrc::Text(t) => Some(t.clone()),
                _ => None,
            })
    };
    let mut needed = Vec::new();
    for a in m.analyses.iter().filter(|a| runs(a)) {
        let by = a.name.value.clone();
        match a.kind.value.as_str() {
            "target" => needed.extend(text_setting(a, "measure").map(|t| (t, by.clone()))),
            "sweep" => {
                for l in a.lists.iter().filter(|l| l.0.value == "measures") {
                    needed.extend(l.1.iter().map(|x| (x.value.clone(), by.clone())));
                }
                // A sweep over a target runs the target for its own variants.
                let inner = text_setting(a, "analysis")
                    .and_then(|n| m.analyses.iter().find(|x| x.name.value == n));
                if let Some(t) = inner.filter(|t| t.kind.value == "target") {
                    needed.extend(text_setting(t, "measure").map(|t| (t, by.clone())));
                }
            }
            _ => {}
        }
    }
    needed
}

/// The component a reference (`springs.power`, `t1.l.i`) reads, when it is one of `removed`.
fn removed_in<'r>(text: &str, removed: &[&'r str]) -> Option<&'r str> {
    text.split(|c: char| !(c.is_alphanumeric() || c == '_' || c == '.'))
        .filter_map(|word| word.split('.').next().filter(|_| word.contains('.')))
        .find_map(|comp| removed.iter().find(|r| **r == comp).copied())
}

/// Leaves out, with a note, the outputs and measures that read a component the variant
/// removes: they have no meaning for that variant. A measure that a target or a sweep needs,
/// or a `periodic` angle, cannot be left out: an error naming the variant, the reader and the
/// component. False when there was such an error.
fn drop_readers_of_removed(
    out: &mut Model,
    variant: &str,
    removed: &[&str],
    report: &mut Report,
) -> bool {
    let mut ok = true;
    let needed = measures_needed(out, &|a| study_runs(a, variant));
    let who = remover(variant);
    let mut dropped: Vec<String> = Vec::new();
    for a in &mut out.analyses {
        let analysis = a.name.value.clone();
        a.outputs.retain(|o| match removed_in(&o.value, removed) {
            Some(comp) => {
                report.push(
                    Diagnostic::note(
                        Code::VariantDropsReader,
                        format!(
                            "{who} removes `{comp}`: output `{}` of `{analysis}` is left out for it",
                            o.value
                        ),
                    )
                    .at_loc(&o.loc),
                );
                false
            }
            None => true,
        });
        let mut kept = Vec::with_capacity(a.measures.len());
        for ms in std::mem::take(&mut a.measures) {
            let reads = ms.fields.iter().find_map(|f| match &f.value.value {
                ValueSrc::Text(t) => removed_in(t, removed),
                _ => None,
            });
            let Some(comp) = reads else {
                kept.push(ms);
                continue;
            };
            match needed.iter().find(|(m, _)| *m == ms.name.value) {
                Some((_, by)) => {
                    ok = false;
                    report.push(
                        Diagnostic::error(
                            Code::UnknownComponentRef,
                            format!(
                                "{who} removes `{comp}`, which measure `{}` of `{analysis}` reads, and `{by}` needs that measure",
                                ms.name.value
                            ),
                        )
                        .at_loc(&ms.loc)
                        .help(if is_command_line(variant) {
                            format!("`{by}` cannot run without `{comp}`: keep it, or run another analysis")
                        } else {
                            format!("leave variant `{variant}` out of `{by}`, or give `{by}` a measure that every variant has")
                        }),
                    );
                    kept.push(ms);
                }
                None => {
                    report.push(
                        Diagnostic::note(
                            Code::VariantDropsReader,
                            format!(
                                "{who} removes `{comp}`: measure `{}` of `{analysis}` is left out for it",
                                ms.name.value
                            ),
                        )
                        .at_loc(&ms.name.loc),
                    );
                    dropped.push(ms.name.value.clone());
                }
            }
        }
        a.measures = kept;
        if let Some(per) = &a.periodic {
            for f in &per.fields {
                if let ValueSrc::Text(t) = &f.value.value {
                    if let Some(comp) = removed_in(t, removed) {
                        ok = false;
                        report.push(
                            Diagnostic::error(
                                Code::UnknownComponentRef,
                                format!(
                                    "{who} removes `{comp}`, which the `periodic` {} of `{analysis}` reads",
                                    f.name.value
                                ),
                            )
                            .at_loc(&f.value.loc)
                            .help(format!(
                                "`{analysis}` cannot run without `{comp}`: {}",
                                if is_command_line(variant) {
                                    format!("leave out {variant}, or run another analysis")
                                } else {
                                    format!("keep it in variant `{variant}`, or run the variant with another analysis")
                                }
                            )),
                        );
                    }
                }
            }
        }
    }
    // A study that does not run this variant but names a measure left out of it is not part of
    // the variant's model: it would only be refused for a measure it never reads there.
    let others_needed = measures_needed(out, &|_| true);
    out.analyses.retain(|a| {
        study_runs(a, variant)
            || !others_needed
                .iter()
                .any(|(m, by)| *by == a.name.value && dropped.contains(m))
    });
    ok
}

/// Overrides a top-level parameter (`--set m="5 g"`); false when there is no such parameter.
pub fn set_parameter(m: &mut Model, name: &str, value: &str) -> bool {
    let value_src = || Spanned {
        value: ValueSrc::Text(value.to_string()),
        loc: Location::new(format!("--set {name}"), 0..0),
    };
    if name.contains('.') && !m.parameters.iter().any(|p| p.name.value == name) {
        // A part's parameter: checked when the model is flattened.
        m.overrides.push(Param {
            name: Spanned {
                value: name.to_string(),
                loc: Location::new(format!("--set {name}"), 0..0),
            },
            value: value_src(),
        });
        return true;
    }
    match m.parameters.iter_mut().find(|p| p.name.value == name) {
        Some(p) => {
            let file_value = std::mem::replace(&mut p.value, value_src());
            // Set twice: the file's value is the one kept.
            if !file_value.loc.path.starts_with("--set") {
                m.replaced.push(Param {
                    name: p.name.clone(),
                    value: file_value,
                });
            }
            true
        }
        None => false,
    }
}

/// Validates a model (the base, or a variant already applied). Returns None when any error was
/// found; every error is in `report`.
pub fn validate(m: &Model, variant: Option<&str>, report: &mut Report) -> Option<Checked> {
    let errors_before = report.errors();
    // Definitions and part settings: the model flattened, with the kinds given by equations.
    let flat;
    let (m, user_kinds) =
        if m.definitions.is_empty() && m.overrides.is_empty() && m.removals.is_empty() {
            (m, Vec::new())
        } else {
            let (f, kinds) = crate::definitions::flatten(m, report)?;
            flat = f;
            (&flat, kinds)
        };
    let mut v = Validator {
        report,
        params: BTreeMap::new(),
        failed: Default::default(),
        user_kinds,
        failed_components: Default::default(),
        bounds_reported: Default::default(),
    };
    let parameters = v.parameters(&m.parameters, &m.replaced);
    v.subsystem_bounds(&m.bounded);
    let (nodes, node_index) = v.declared_nodes(m);
    let mut comps = v.components(m, &node_index);
    let nodes = v.infer_domains(m, nodes, &mut comps);
    let (components, netlist) = v.component_params(comps, &nodes);
    let analyses = v.analyses(m, &components);
    v.variant_names(m, variant);
    let layout_order = v.layout_order(m, &nodes);
    let checked = Checked {
        name: m
            .name
            .as_ref()
            .map(|n| n.value.clone())
            .unwrap_or_else(|| "unnamed".into()),
        description: m.description.as_ref().map(|d| d.value.clone()),
        parameters,
        nodes,
        components,
        netlist,
        analyses,
        variants: m.variants.iter().map(|v| v.name.value.clone()).collect(),
        variant: variant.map(str::to_string),
        layout_order,
    };
    if report.errors() > errors_before {
        None
    } else {
        Some(checked)
    }
}

/// A node before its domain is known: name, declared domain, where it first appears, whether
/// `nodes` declares it.
type RawNode = (String, Option<Domain>, Location, bool);

struct Validator<'r> {
    report: &'r mut Report,
    /// Top-level parameters resolved so far, by name (sorted, so no HashMap order leaks).
    params: BTreeMap<String, (f64, DimOf)>,
    /// Parameters whose definition failed (already reported): uses of them are not re-reported.
    failed: std::collections::BTreeSet<String>,
    /// The kinds the model's `definitions` give by equations.
    user_kinds: Vec<&'static ComponentKind>,
    /// Components left out for a mistake already reported (an unknown type): references to
    /// their variables are not reported again as references to no component.
    failed_components: std::collections::BTreeSet<String>,
    /// Values a subsystem's bound rejected (where they are written): a part that reads one
    /// and bounds it too does not report it again.
    bounds_reported: std::collections::BTreeSet<(String, usize, usize)>,
}

/// A component before its parameters are checked.
struct Pending<'m> {
    decl: &'m ComponentDecl,
    kind: &'static ComponentKind,
    ports: Vec<PortConn>,
    group_domains: Vec<Option<Domain>>,
}

/// Byte range of a sub-span of a JSON string value (`+1` skips the opening quote).
fn inner_span(loc: &Location, r: &std::ops::Range<usize>) -> std::ops::Range<usize> {
    (loc.span.start + 1 + r.start)..(loc.span.start + 1 + r.end.max(r.start + 1))
}

impl Validator<'_> {
    fn push(&mut self, d: Diagnostic) {
        self.report.push(d);
    }

    /// `component.variable` where the component was left out for a mistake already reported.
    fn refers_to_failed_component(&self, r: &str) -> bool {
        split_ref(r, |n| self.failed_components.contains(n))
            .is_some_and(|(c, _)| self.failed_components.contains(c))
    }
}

/// Resolves `component.variable` to the component's index and the variable's dimension.
pub fn resolve_ref(r: &str, comps: &[Component]) -> Result<(usize, Dim), (String, Option<String>)> {
    let Some((cname, var)) = split_ref(r, |n| comps.iter().any(|c| c.name == n)) else {
        return Err((
            "a model variable is written `component.variable`".into(),
            None,
        ));
    };
    let Some((ci, c)) = comps.iter().enumerate().find(|(_, c)| c.name == cname) else {
        let names: Vec<&str> = comps.iter().map(|c| c.name.as_str()).collect();
        return Err((
            format!("there is no component `{cname}`"),
            did_you_mean(cname, names.iter().copied()),
        ));
    };
    let vnames: Vec<&str> = c.kind.variables.iter().map(|v| v.name).collect();
    match c.variable_dim(var) {
        Some(d) => Ok((ci, d)),
        None => {
            let help = match did_you_mean(var, vnames.iter().copied()) {
                Some(h) => format!("{h} ({} variables: {})", c.kind.type_name, list(&vnames)),
                None => format!("{} variables: {}", c.kind.type_name, list(&vnames)),
            };
            Err((
                format!("`{cname}` ({}) has no variable `{var}`", c.kind.type_name),
                Some(help),
            ))
        }
    }
}

/// `component.variable` split where `component` names a part: the longest such name first
/// (`t1.l.i` is `t1.l`'s `i`; `s1.p.f` is `s1`'s `p.f`). Without a match, at the first dot.
pub fn split_ref(r: &str, is_component: impl Fn(&str) -> bool) -> Option<(&str, &str)> {
    r.rmatch_indices('.')
        .map(|(i, _)| (&r[..i], &r[i + 1..]))
        .find(|(c, _)| is_component(c))
        .or_else(|| r.split_once('.'))
}

/// "did you mean `x`?" when a candidate is close, else "{what}: `a`, `b`, ...".
fn suggest(name: &str, candidates: &[&str], what: &str) -> String {
    match did_you_mean(name, candidates.iter().copied()) {
        Some(h) => h,
        None => format!("{what}: {}", list(candidates)),
    }
}

fn valid_name(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_alphabetic())
        && chars.all(|c| c.is_alphanumeric() || c == '_')
}

/// A name that may be part of a file name (analyses, measures, variants: `run --out` names
/// files after them): letters, digits, `_` and `-`, starting with a letter or digit. No `/`,
/// `..` or leading `-`, so the file stays in its folder and is not read as an option.
pub fn valid_file_name(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_alphanumeric())
        && chars.all(|c| c.is_alphanumeric() || c == '_' || c == '-')
}

/// A value as the user wrote it, for messages.
pub fn value_text(v: &Spanned<ValueSrc>) -> String {
    match &v.value {
        ValueSrc::Number(x) => expr::format_number(*x),
        ValueSrc::Text(s) => s.clone(),
        ValueSrc::Waveform(w) => format!("{} waveform", w.kind.value),
    }
}

/// The span of `name` inside a string value, or the whole value.
fn name_span(src: &Spanned<ValueSrc>, name: &str) -> std::ops::Range<usize> {
    if let ValueSrc::Text(s) = &src.value {
        if let Some(i) = s.find(name) {
            if !s.contains('\\') {
                return inner_span(&src.loc, &(i..i + name.len()));
            }
        }
    }
    src.loc.span.clone()
}

/// Notes for defaults that change results, said out loud.
pub fn default_notes(c: &Checked) -> Vec<Diagnostic> {
    let mut out = Vec::new();
    for comp in &c.components {
        for p in &comp.params {
            let def = comp.kind.param(p.name).unwrap();
            if !(p.defaulted && def.default_matters) {
                continue;
            }
            // A breakaway velocity matters only with a breakaway force; a smoothing speed only
            // with a Coulomb term.
            let relevant = match p.name {
                "v_brk" => comp.param("Fbrk").is_some(),
                "w_brk" => comp.param("Tbrk").is_some(),
                "w_th" => comp
                    .param("Tc")
                    .is_some_and(|t| !matches!(t.value, PValue::Const(x) if x == 0.0)),
                _ => true,
            };
            if relevant {
                out.push(
                    Diagnostic::note(
                        Code::DefaultUsed,
                        format!(
                            "`{}.{}` is not given: using {} ({})",
                            comp.name, p.name, p.text, def.doc
                        ),
                    )
                    .at_loc(&comp.name_loc),
                );
            }
        }
    }
    out
}

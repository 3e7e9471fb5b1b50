//! Validation: from the file's shape ([`model::Model`]) to a checked model ([`Checked`]).
//!
//! Contract: on success every parameter is a finite SI number of a known dimension; every
//! component has a registered kind, all its required ports connected to nodes of the right
//! domain, and every parameter value checked for dimension and bounds (a constant folded to a
//! number; a time- or variable-dependent value kept as an expression whose references name real
//! variables); every node has a domain; every analysis has valid settings and outputs. All
//! mistakes are collected, each at its JSON location, in the model's own words. Variants are
//! applied here ([`apply_variant`]). Topology (references, source loops) is checked in `network`.

use crate::components::{
    self, Absent, Accepts, ComponentKind, Domain, Instance, ParamDef, PortDomain,
};
use crate::diagnostics::{did_you_mean, Code, Diagnostic, Location, Report};
use crate::expr::{self, DimOf, Expr};
use crate::model::{self, list, ComponentDecl, Model, Param, Spanned, ValueSrc};
use crate::units::Dim;
use crate::waveform;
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
        // its value ("k = 1.184 kN/m").
        let text = |p: &str| {
            let c = self.param(p)?;
            let literal = matches!(expr::parse(&c.text), Ok(Expr::Num { .. }));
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
                    Some(format!(
                        "{} = {}",
                        c.text,
                        crate::output::format_si(*v, &unit)
                    ))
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
}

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
    /// Every component's ports, flattened ([`PortEnd`]).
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
    let mut out = m.clone();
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
            let mut d = Diagnostic::error(
                Code::UnknownComponentRef,
                format!(
                    "variant `{name}` removes `{}`, which is not a component",
                    r.value
                ),
            )
            .at_loc(&r.loc);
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
    Some(out)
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
            p.value = Spanned {
                value: ValueSrc::Text(value.to_string()),
                loc: Location::new(format!("--set {name}"), 0..0),
            };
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
    };
    let parameters = v.parameters(&m.parameters);
    let (nodes, node_index) = v.declared_nodes(m);
    let mut comps = v.components(m, &node_index);
    let nodes = v.infer_domains(m, nodes, &mut comps);
    let (components, netlist) = v.component_params(comps, &nodes);
    let analyses = v.analyses(m, &components);
    v.variant_names(m);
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

    /// `layout.order`: every name must be a node (ground is where the drawing ends, not a
    /// place to start from).
    fn layout_order(&mut self, m: &Model, nodes: &[Node]) -> Vec<usize> {
        let names: Vec<&str> = nodes.iter().map(|n| n.name.as_str()).collect();
        let mut out = Vec::new();
        for entry in &m.layout_order {
            match names.iter().position(|n| *n == entry.value) {
                Some(i) if !out.contains(&i) => out.push(i),
                Some(_) => {}
                None => {
                    let d = Diagnostic::error(
                        Code::UnknownLayoutNode,
                        format!(
                            "`layout.order` names `{}`, which is not a node of the model",
                            entry.value
                        ),
                    )
                    .at(entry.loc.path.clone(), entry.loc.span.clone())
                    .help(suggest(&entry.value, &names, "its nodes"));
                    self.push(d);
                }
            }
        }
        out
    }

    /// Parses a value as written; Number gives a free-dimension literal.
    fn parse_value(&mut self, v: &Spanned<ValueSrc>, what: &str) -> Option<Expr> {
        match &v.value {
            ValueSrc::Number(x) => Some(Expr::num(*x)),
            ValueSrc::Text(s) => match expr::parse(s) {
                Ok(e) => Some(e),
                Err(e) if e.limit.is_some() => {
                    let (code, help) = match e.limit {
                        Some(expr::Limit::Depth) => (
                            Code::ValueTooDeep,
                            "flatten it: remove parentheses and signs that change nothing, or compute constant parts in top-level parameters of their own",
                        ),
                        _ => (
                            Code::ValueTooLarge,
                            "split it: compute constant parts in top-level parameters of their own",
                        ),
                    };
                    self.push(
                        Diagnostic::error(code, format!("the value of {what} {}", e.message))
                            .at(v.loc.path.clone(), inner_span(&v.loc, &e.span))
                            .help(help),
                    );
                    None
                }
                Err(e) => {
                    let mut d = Diagnostic::error(
                        Code::BadExpression,
                        format!("cannot read the value of {what}: {}", e.message),
                    )
                    .at(v.loc.path.clone(), inner_span(&v.loc, &e.span));
                    if let Some(h) = e.help {
                        d = d.help(h);
                    }
                    self.push(d);
                    None
                }
            },
            ValueSrc::Waveform(_) => {
                self.push(
                    Diagnostic::error(
                        Code::VariableNotAllowed,
                        format!("{what} takes a number, not a waveform"),
                    )
                    .at_loc(&v.loc)
                    .help("waveforms are for source values (V, I, F, v, T, w)"),
                );
                None
            }
        }
    }

    fn parameters(&mut self, decls: &[Param]) -> Vec<ParamValue> {
        let mut seen: BTreeMap<&str, &Param> = BTreeMap::new();
        let mut parsed: Vec<(&Param, Expr)> = Vec::new();
        for p in decls {
            let name = p.name.value.as_str();
            if let Some(first) = seen.get(name) {
                let _ = first;
                self.push(
                    Diagnostic::error(
                        Code::DuplicateName,
                        format!("parameter `{name}` is defined twice"),
                    )
                    .at_loc(&p.name.loc),
                );
                continue;
            }
            seen.insert(name, p);
            if !valid_name(name)
                || CONSTANTS.iter().any(|c| c.0 == name)
                || name == "t"
                || expr::Func::from_name(name).is_some()
            {
                self.push(
                    Diagnostic::error(Code::BadExpression, format!("`{name}` cannot be a parameter name"))
                        .at_loc(&p.name.loc)
                        .help("names start with a letter, use letters, digits and `_`, and are not `t`, `pi` or a function name"),
                );
                continue;
            }
            if let Some(e) = self.parse_value(&p.value, &format!("parameter `{name}`")) {
                parsed.push((p, e));
            }
        }
        // Dependency order, with cycles named.
        let index: BTreeMap<&str, usize> = parsed
            .iter()
            .enumerate()
            .map(|(i, (p, _))| (p.name.value.as_str(), i))
            .collect();
        let mut graph = petgraph::Graph::<usize, ()>::new();
        let ids: Vec<_> = (0..parsed.len()).map(|i| graph.add_node(i)).collect();
        for (i, (_, e)) in parsed.iter().enumerate() {
            e.visit_names(&mut |n| {
                if let Expr::Name(n) = n {
                    if let Some(&j) = index.get(n.as_str()) {
                        graph.add_edge(ids[j], ids[i], ());
                    }
                }
            });
        }
        let mut in_cycle = vec![false; parsed.len()];
        // Tarjan gives the strongly connected parts dependents first: reversed, it is an order
        // in which every parameter comes after what it reads, cycles or not (a cycle's members
        // fail together and only what depends on them follows them).
        let sccs = petgraph::algo::tarjan_scc(&graph);
        for scc in &sccs {
            let self_loop = scc.len() == 1 && graph.contains_edge(scc[0], scc[0]);
            if scc.len() > 1 || self_loop {
                let mut members: Vec<usize> = scc.iter().map(|&n| graph[n]).collect();
                members.sort();
                for &m in &members {
                    in_cycle[m] = true;
                }
                let names: Vec<&str> = members
                    .iter()
                    .map(|&m| parsed[m].0.name.value.as_str())
                    .collect();
                let mut chain = names.clone();
                chain.push(names[0]);
                let first = parsed[members[0]].0;
                self.push(
                    Diagnostic::error(
                        Code::ParameterCycle,
                        format!(
                            "parameters defined in terms of each other: {}",
                            chain.join(" -> ")
                        ),
                    )
                    .at_loc(&first.value.loc)
                    .help("give one of them a value that does not depend on the others"),
                );
            }
        }
        let order: Vec<_> = sccs.iter().rev().flatten().copied().collect();
        let mut out = Vec::new();
        let mut failed: Vec<bool> = in_cycle.clone();
        for node in order.iter().map(|&n| graph[n]) {
            let (p, e) = &parsed[node];
            if failed[node] {
                continue;
            }
            // A parameter that depends on a failed one is skipped silently: its cause is reported.
            let mut depends_on_failed = false;
            e.visit_names(&mut |n| {
                if let Expr::Name(n) = n {
                    if let Some(&j) = index.get(n.as_str()) {
                        if failed[j] {
                            depends_on_failed = true;
                        }
                    }
                }
            });
            if depends_on_failed {
                failed[node] = true;
                continue;
            }
            match self.constant(e, &p.value, &format!("parameter `{}`", p.name.value)) {
                Some((value, dim)) => {
                    self.params.insert(p.name.value.clone(), (value, dim));
                    out.push(ParamValue {
                        name: p.name.value.clone(),
                        value,
                        dim,
                        text: value_text(&p.value),
                        loc: p.value.loc.clone(),
                    });
                }
                None => failed[node] = true,
            }
        }
        for (i, (p, _)) in parsed.iter().enumerate() {
            if failed[i] {
                self.failed.insert(p.name.value.clone());
            }
        }
        for p in decls {
            if !parsed.iter().any(|(q, _)| q.name.value == p.name.value) {
                self.failed.insert(p.name.value.clone());
            }
        }
        // Keep file order for output.
        out.sort_by_key(|p| index.get(p.name.as_str()).copied().unwrap_or(usize::MAX));
        out
    }

    /// Checks that every name in `e` is a parameter or constant, then evaluates it.
    fn constant(&mut self, e: &Expr, src: &Spanned<ValueSrc>, what: &str) -> Option<(f64, DimOf)> {
        if !self.names_known(e, src, what, false) {
            return None;
        }
        let dim = match expr::infer_dim(e, &mut |n| self.name_dim(n)) {
            Ok(d) => d,
            Err(err) => {
                self.push(
                    Diagnostic::error(
                        Code::DimensionMismatch,
                        format!("in {what}: {}", err.message),
                    )
                    .at_loc(&src.loc),
                );
                return None;
            }
        };
        let value = e.eval(&mut |n| self.name_value(n))?;
        if !value.is_finite() {
            self.push(
                Diagnostic::error(Code::NotFinite, format!("{what} evaluates to {value}"))
                    .at_loc(&src.loc)
                    .help("check for a division by zero, the log or sqrt of a negative number, or an overflow"),
            );
            return None;
        }
        Some((value, dim))
    }

    fn name_dim(&self, n: &Expr) -> Option<DimOf> {
        match n {
            Expr::Name(s) => self.params.get(s.as_str()).map(|p| p.1).or_else(|| {
                CONSTANTS
                    .iter()
                    .any(|c| c.0 == s.as_str())
                    .then_some(DimOf::Free)
            }),
            _ => None,
        }
    }
    fn name_value(&self, n: &Expr) -> Option<f64> {
        match n {
            Expr::Name(s) => self
                .params
                .get(s.as_str())
                .map(|p| p.0)
                .or_else(|| CONSTANTS.iter().find(|c| c.0 == s.as_str()).map(|c| c.1)),
            _ => None,
        }
    }

    /// Reports unknown names (and references or `t` where they are not allowed). True when all known.
    // Collapsing the inner `if`s into guards would let `t` and references fall through to the
    // unknown-name arm.
    #[allow(clippy::collapsible_match)]
    fn names_known(
        &mut self,
        e: &Expr,
        src: &Spanned<ValueSrc>,
        what: &str,
        allow_time: bool,
    ) -> bool {
        let mut ok = true;
        let mut names: Vec<Expr> = Vec::new();
        e.visit_names(&mut |n| names.push(n.clone()));
        for n in names {
            match &n {
                Expr::Name(s) if s.as_str() == "t" => {
                    if !allow_time {
                        ok = false;
                        self.push(
                            Diagnostic::error(
                                Code::VariableNotAllowed,
                                format!("{what} must be a constant, but it uses time `t`"),
                            )
                            .at_loc(&src.loc),
                        );
                    }
                }
                Expr::Name(s) if self.failed.contains(s.as_str()) => ok = false,
                Expr::Name(s) => {
                    if self.name_dim(&n).is_none() {
                        ok = false;
                        let known: Vec<&str> = self
                            .params
                            .keys()
                            .map(String::as_str)
                            .chain(CONSTANTS.iter().map(|c| c.0))
                            .collect();
                        let mut d = Diagnostic::error(
                            Code::UnknownName,
                            format!("unknown name `{s}` in {what}"),
                        )
                        .at(src.loc.path.clone(), name_span(src, s));
                        d = d.help(match did_you_mean(s, known.iter().copied()) {
                            Some(h) => h,
                            None if crate::units::lookup_unit(s).is_some() => {
                                format!("`{s}` is a unit: write it right after a number, separated by a space (`2 {s}`)")
                            }
                            None if known.is_empty() => "define it under the top-level `parameters`".to_string(),
                            None => format!("parameters: {}", list(&known)),
                        });
                        self.push(d);
                    }
                }
                Expr::Ref(r) => {
                    if !allow_time {
                        ok = false;
                        self.push(
                            Diagnostic::error(Code::VariableNotAllowed, format!("{what} must be a constant, but it refers to the model variable `{r}`"))
                                .at(src.loc.path.clone(), name_span(src, r))
                                .help("only some parameters accept model variables (a friction's `normal`, a transformer's `n`): see docs/components.md"),
                        );
                    }
                }
                _ => {}
            }
        }
        ok
    }

    fn declared_nodes(&mut self, m: &Model) -> (Vec<RawNode>, BTreeMap<String, usize>) {
        let mut nodes: Vec<RawNode> = Vec::new();
        let mut index = BTreeMap::new();
        for n in &m.nodes {
            if n.name.value == GROUND {
                self.push(
                    Diagnostic::error(
                        Code::DuplicateName,
                        "`ground` is the reference of every domain and cannot be declared",
                    )
                    .at_loc(&n.name.loc)
                    .help("remove this entry"),
                );
                continue;
            }
            if index.contains_key(&n.name.value) {
                self.push(
                    Diagnostic::error(
                        Code::DuplicateName,
                        format!("node `{}` is declared twice", n.name.value),
                    )
                    .at_loc(&n.name.loc),
                );
                continue;
            }
            let domain = Domain::from_name(&n.domain.value);
            if domain.is_none() {
                let names: Vec<&str> = Domain::ALL.iter().map(|d| d.name()).collect();
                let mut d = Diagnostic::error(
                    Code::UnknownDomain,
                    format!(
                        "unknown domain `{}` for node `{}`",
                        n.domain.value, n.name.value
                    ),
                )
                .at_loc(&n.domain.loc);
                d = d.help(match did_you_mean(&n.domain.value, names.iter().copied()) {
                    Some(h) => format!("{h} (domains: {})", list(&names)),
                    None => format!("domains: {}", list(&names)),
                });
                self.push(d);
            }
            index.insert(n.name.value.clone(), nodes.len());
            nodes.push((n.name.value.clone(), domain, n.name.loc.clone(), true));
        }
        (nodes, index)
    }

    fn components<'m>(
        &mut self,
        m: &'m Model,
        node_index: &BTreeMap<String, usize>,
    ) -> (Vec<Pending<'m>>, Vec<RawNode>) {
        let mut nodes: Vec<RawNode> = Vec::new();
        let _ = &mut nodes;
        let mut index = node_index.clone();
        let mut extra_nodes: Vec<RawNode> = Vec::new();
        let mut out = Vec::with_capacity(m.components.len());
        let mut names: BTreeMap<&str, &Location> = BTreeMap::new();
        for c in &m.components {
            let name = c.name.value.as_str();
            if let Some(first) = names.get(name) {
                let (line_note, _) = (format!("the first `{name}` is at {}", first.path), ());
                self.push(
                    Diagnostic::error(
                        Code::DuplicateName,
                        format!("two components are named `{name}`"),
                    )
                    .at_loc(&c.name.loc)
                    .with_note(line_note)
                    .help("component names must be unique: rename one"),
                );
                continue;
            }
            names.insert(name, &c.name.loc);
            // A subsystem's parts are named after their instance (`t1.l`).
            let name_ok = match c.origin {
                Some(_) => name.split('.').all(valid_name),
                None => valid_name(name),
            };
            if !name_ok {
                self.push(
                    Diagnostic::error(Code::BadExpression, format!("`{name}` cannot be a component name"))
                        .at_loc(&c.name.loc)
                        .help("names start with a letter and use letters, digits and `_` (they appear in references like `name.v`)"),
                );
            }
            let user = self
                .user_kinds
                .iter()
                .copied()
                .find(|k| k.type_name == c.type_name.value);
            let Some(kind) = user.or_else(|| components::lookup(&c.type_name.value)) else {
                let types: Vec<&str> = components::REGISTRY
                    .iter()
                    .chain(self.user_kinds.iter())
                    .map(|k| k.type_name)
                    .collect();
                let mut d = Diagnostic::error(
                    Code::UnknownType,
                    format!(
                        "unknown component type `{}` for `{name}`",
                        c.type_name.value
                    ),
                )
                .at_loc(&c.type_name.loc);
                d = d.help(
                    match did_you_mean(&c.type_name.value, types.iter().copied()) {
                        Some(h) => h,
                        None => format!("component types: {}", types.join(" ")),
                    },
                );
                self.push(d);
                continue;
            };
            let mut ports = Vec::new();
            for (port, node) in &c.ports {
                let Some(def) = kind.port(&port.value) else {
                    let pnames: Vec<&str> = kind.ports.iter().map(|p| p.name).collect();
                    let mut d = Diagnostic::error(
                        Code::UnknownPort,
                        format!("`{name}` ({}) has no port `{}`", kind.type_name, port.value),
                    )
                    .at_loc(&port.loc);
                    d = d.help(match did_you_mean(&port.value, pnames.iter().copied()) {
                        Some(h) => format!("{h} ({} ports: {})", kind.type_name, list(&pnames)),
                        None => format!("{} ports: {}", kind.type_name, list(&pnames)),
                    });
                    self.push(d);
                    continue;
                };
                let node_ref = if node.value == GROUND {
                    NodeRef::Ground
                } else {
                    let node_ok = match c.origin {
                        Some(_) => node.value.split('.').all(valid_name),
                        None => valid_name(&node.value),
                    };
                    if !node_ok {
                        self.push(
                            Diagnostic::error(
                                Code::BadExpression,
                                format!("`{}` cannot be a node name", node.value),
                            )
                            .at_loc(&node.loc)
                            .help("node names start with a letter and use letters, digits and `_`"),
                        );
                    }
                    let next = node_index.len() + extra_nodes.len();
                    let i = *index.entry(node.value.clone()).or_insert_with(|| {
                        extra_nodes.push((node.value.clone(), None, node.loc.clone(), false));
                        next
                    });
                    NodeRef::Node(i)
                };
                ports.push(PortConn {
                    port: def.name,
                    node: node_ref,
                    loc: Some(node.loc.clone()),
                });
            }
            for def in kind.ports {
                if ports.iter().any(|p| p.port == def.name) {
                    continue;
                }
                match def.optional {
                    Some(Absent::Ground) => ports.push(PortConn {
                        port: def.name,
                        node: NodeRef::Ground,
                        loc: None,
                    }),
                    Some(Absent::Unconnected) => {}
                    None => {
                        let loc = c.ports_loc.clone().unwrap_or_else(|| c.loc.clone());
                        self.push(
                            Diagnostic::error(
                                Code::MissingPort,
                                format!(
                                    "port `{}` of `{name}` ({}) is not connected",
                                    def.name, kind.type_name
                                ),
                            )
                            .at_loc(&loc)
                            .help(format!(
                                "add \"{}\": \"<node>\" to its `ports` ({})",
                                def.name, def.doc
                            )),
                        );
                    }
                }
            }
            // Keep the kind's port order, whatever the file's order.
            ports.sort_by_key(|p| kind.ports.iter().position(|d| d.name == p.port));
            let groups = kind
                .ports
                .iter()
                .filter_map(|p| {
                    if let PortDomain::Group(g) = p.domain {
                        Some(g as usize + 1)
                    } else {
                        None
                    }
                })
                .max()
                .unwrap_or(0);
            out.push(Pending {
                decl: c,
                kind,
                ports,
                group_domains: vec![None; groups],
            });
        }
        (out, extra_nodes)
    }

    /// Every node's domain: declared, fixed by a port, shared across a generic component's group,
    /// or electrical by default. Conflicts are reported with every port involved.
    fn infer_domains(
        &mut self,
        _m: &Model,
        declared: Vec<RawNode>,
        comps: &mut (Vec<Pending>, Vec<RawNode>),
    ) -> Vec<Node> {
        let (pending, extra) = comps;
        let mut all: Vec<RawNode> = declared;
        all.append(extra);
        let n = all.len();
        // Union-find over nodes joined by a generic group (a capacitor's p and n share a domain).
        let mut uf = petgraph::unionfind::UnionFind::<usize>::new(n);
        for c in pending.iter() {
            let mut first_in_group: BTreeMap<u8, usize> = BTreeMap::new();
            for pc in &c.ports {
                if let (PortDomain::Group(g), NodeRef::Node(i)) = (
                    c.kind
                        .port(pc.port)
                        .map(|d| d.domain)
                        .unwrap_or(PortDomain::Group(0)),
                    pc.node,
                ) {
                    match first_in_group.get(&g) {
                        Some(&j) => {
                            uf.union(i, j);
                        }
                        None => {
                            first_in_group.insert(g, i);
                        }
                    }
                }
            }
        }
        // What fixes each class's domain: declarations and fixed-domain ports, in file order.
        let mut evidence: BTreeMap<usize, Vec<(Domain, String, Option<Location>)>> =
            BTreeMap::new();
        for (i, node) in all.iter().enumerate() {
            if let (true, Some(d)) = (node.3, node.1) {
                evidence.entry(uf.find(i)).or_default().push((
                    d,
                    format!("`nodes` declares `{}` {}", node.0, d.name()),
                    Some(node.2.clone()),
                ));
            }
        }
        for c in pending.iter() {
            for pc in &c.ports {
                if let (Some(PortDomain::Fixed(d)), NodeRef::Node(i)) =
                    (c.kind.port(pc.port).map(|d| d.domain), pc.node)
                {
                    evidence.entry(uf.find(i)).or_default().push((
                        d,
                        format!(
                            "`{}.{}` ({}) is {} at node `{}`",
                            c.decl.name.value,
                            pc.port,
                            c.kind.type_name,
                            d.name(),
                            all[i].0
                        ),
                        pc.loc.clone(),
                    ));
                }
            }
        }
        let mut class_domain: BTreeMap<usize, (Domain, DomainSource)> = BTreeMap::new();
        for (class, ev) in &evidence {
            let first = ev[0].0;
            if let Some(conflict) = ev.iter().find(|e| e.0 != first) {
                let members: Vec<&str> = (0..n)
                    .filter(|&i| uf.find(i) == *class)
                    .map(|i| all[i].0.as_str())
                    .collect();
                let mut d = Diagnostic::error(
                    Code::DomainConflict,
                    format!(
                        "node{} {} mix{} domains: {} and {}",
                        if members.len() > 1 { "s" } else { "" },
                        list(&members),
                        if members.len() > 1 { "" } else { "es" },
                        first.name(),
                        conflict.0.name()
                    ),
                );
                if let Some(loc) = &conflict.2 {
                    d = d.at_loc(loc);
                }
                for e in ev {
                    d = d.with_note(e.1.clone());
                }
                d = d.help("connect ports of one domain to a node; to couple domains use a transformer, gyrator, emf, dc_motor or scotch_yoke");
                self.push(d);
            }
            let source = if ev.iter().any(|e| e.1.starts_with("`nodes`")) {
                DomainSource::Declared
            } else {
                DomainSource::Port
            };
            class_domain.insert(*class, (first, source));
        }
        let nodes: Vec<Node> = all
            .into_iter()
            .enumerate()
            .map(|(i, (name, _, loc, _))| {
                let (domain, domain_source) = class_domain
                    .get(&uf.find(i))
                    .copied()
                    .unwrap_or((Domain::Electrical, DomainSource::Default));
                Node {
                    name,
                    domain,
                    domain_source,
                    loc,
                }
            })
            .collect();
        for c in pending.iter_mut() {
            for pc in &c.ports {
                if let (Some(PortDomain::Group(g)), NodeRef::Node(i)) =
                    (c.kind.port(pc.port).map(|d| d.domain), pc.node)
                {
                    c.group_domains[g as usize] = Some(nodes[i].domain);
                }
            }
            // A group with every port on ground takes the domain of the component's other group,
            // or electrical: it carries no flow, so its domain changes nothing.
            for g in 0..c.group_domains.len() {
                if c.group_domains[g].is_none() {
                    c.group_domains[g] = Some(Domain::Electrical);
                }
            }
        }
        nodes
    }

    fn component_params(
        &mut self,
        comps: (Vec<Pending>, Vec<RawNode>),
        nodes: &[Node],
    ) -> (Vec<Component>, Vec<PortEnd>) {
        let _ = nodes;
        let mut out = Vec::with_capacity(comps.0.len());
        let mut netlist = Vec::with_capacity(comps.0.iter().map(|c| c.ports.len()).sum());
        for c in comps.0 {
            let cname = c.decl.name.value.clone();
            let kind = c.kind;
            let mut params: Vec<CParam> = Vec::new();
            let given: Vec<&Param> = c.decl.params.iter().collect();
            // A misspelt parameter whose suggestion is a missing one is reported once, as the typo.
            let mut suggested: Vec<&str> = c.decl.unreadable.iter().map(String::as_str).collect();
            for p in &given {
                if kind.param(&p.name.value).is_none() {
                    if let Some(s) = kind
                        .params
                        .iter()
                        .find(|d| did_you_mean(&p.name.value, [d.name]).is_some())
                    {
                        suggested.push(s.name);
                    }
                }
            }
            for p in &given {
                if kind.param(&p.name.value).is_none() {
                    let pnames: Vec<&str> = kind.params.iter().map(|p| p.name).collect();
                    let describe = |n: &str| {
                        let def = kind.param(n).unwrap();
                        let dim = def
                            .dim
                            .resolve(|g| c.group_domains.get(g as usize).copied().flatten());
                        match dim {
                            Some(d) => format!("`{n}` [{}]", d.unit()),
                            None => format!("`{n}`"),
                        }
                    };
                    let all: Vec<String> = pnames.iter().map(|n| describe(n)).collect();
                    let mut help = format!("{} parameters: {}", kind.type_name, all.join(", "));
                    if let Some(s) = did_you_mean(&p.name.value, pnames.iter().copied()) {
                        help = format!("{help}; {s}");
                    }
                    self.push(
                        Diagnostic::error(
                            Code::UnknownParameter,
                            format!(
                                "unknown parameter `{}` for component `{cname}` ({})",
                                p.name.value, kind.type_name
                            ),
                        )
                        .at_loc(&p.name.loc)
                        .help(help),
                    );
                }
            }
            // one_of: exactly one group given completely.
            if !kind.one_of.is_empty() {
                let is_given = |n: &str| given.iter().any(|p| p.name.value == n);
                let complete: Vec<&&[&str]> = kind
                    .one_of
                    .iter()
                    .filter(|g| g.iter().all(|n| is_given(n)))
                    .collect();
                let partial: Vec<&&[&str]> = kind
                    .one_of
                    .iter()
                    .filter(|g| g.iter().any(|n| is_given(n)) && !g.iter().all(|n| is_given(n)))
                    .collect();
                let options: Vec<String> = kind
                    .one_of
                    .iter()
                    .map(|g| {
                        g.iter()
                            .map(|n| format!("`{n}`"))
                            .collect::<Vec<_>>()
                            .join(" with ")
                    })
                    .collect();
                if complete.len() != 1 || !partial.is_empty() {
                    let msg = if complete.len() > 1 {
                        format!(
                            "`{cname}` ({}) gives both {}",
                            kind.type_name,
                            options.join(" and ")
                        )
                    } else if let Some(g) = partial.first() {
                        let missing: Vec<&str> =
                            g.iter().copied().filter(|n| !is_given(n)).collect();
                        format!(
                            "`{cname}` ({}) gives {} without {}",
                            kind.type_name,
                            g.iter()
                                .copied()
                                .filter(|n| is_given(n))
                                .map(|n| format!("`{n}`"))
                                .collect::<Vec<_>>()
                                .join(", "),
                            list(&missing)
                        )
                    } else {
                        format!(
                            "`{cname}` ({}) needs {}",
                            kind.type_name,
                            options.join(" or ")
                        )
                    };
                    self.push(
                        Diagnostic::error(Code::MissingParameter, msg)
                            .at_loc(&c.decl.name.loc)
                            .help(format!("give exactly one of: {}", options.join("; or "))),
                    );
                }
            }
            // The words chosen for settings (`law`), written or defaulted: they decide which
            // other parameters apply.
            let chosen = |name: &str| -> Option<String> {
                let def = kind.param(name)?;
                match given.iter().find(|p| p.name.value == name) {
                    Some(p) => match &p.value.value {
                        ValueSrc::Text(t) => Some(t.trim().to_string()),
                        _ => None,
                    },
                    None => def.default.map(str::to_string),
                }
            };
            for def in kind.params {
                let written = given.iter().find(|p| p.name.value == def.name);
                if let Some((setting, word)) = def.only_with {
                    let current = chosen(setting);
                    if current.as_deref() != Some(word) {
                        if let Some(p) = written {
                            let defaulted = !given.iter().any(|g| g.name.value == setting);
                            let now = current.unwrap_or_default();
                            let tail = if defaulted { " (the default)" } else { "" };
                            self.push(
                                Diagnostic::error(
                                    Code::NotApplicable,
                                    format!(
                                        "`{cname}.{}` does not apply with {setting} `{now}`{tail}",
                                        def.name
                                    ),
                                )
                                .at_loc(&p.name.loc)
                                .help(format!(
                                    "{}: {}; add \"{setting}\": \"{word}\" to use it, or remove `{}`",
                                    def.name, def.doc, def.name
                                )),
                            );
                        }
                        continue;
                    }
                }
                let dim = def
                    .dim
                    .resolve(|g| c.group_domains.get(g as usize).copied().flatten());
                let what = format!("`{cname}.{}`", def.name);
                match written {
                    Some(p) => {
                        if let Some(cp) = self.component_param(&c, def, &p.value, dim, &what, false)
                        {
                            params.push(cp);
                        }
                    }
                    None => match def.default {
                        None if suggested.contains(&def.name) => {}
                        None => {
                            let unit = dim.map(|d| format!(" [{}]", d.unit())).unwrap_or_default();
                            self.push(
                                Diagnostic::error(
                                    Code::MissingParameter,
                                    format!(
                                        "`{cname}` ({}) needs parameter `{}`",
                                        kind.type_name, def.name
                                    ),
                                )
                                .at_loc(&c.decl.name.loc)
                                .help(format!("add \"{}\": <{}{unit}>", def.name, def.doc)),
                            );
                        }
                        Some("") => {}
                        Some(text) => {
                            let src = Spanned {
                                value: ValueSrc::Text(text.to_string()),
                                loc: c.decl.name.loc.clone(),
                            };
                            if let Some(cp) = self.component_param(&c, def, &src, dim, &what, true)
                            {
                                params.push(cp);
                            }
                        }
                    },
                }
            }
            let component = out.len() as u32;
            netlist.extend(c.ports.iter().map(|pc| PortEnd {
                component,
                kind,
                port: pc.port,
                node: pc.node,
            }));
            out.push(Component {
                name: cname,
                kind,
                ports: c.ports,
                group_domains: c.group_domains,
                params,
                loc: c.decl.loc.clone(),
                name_loc: c.decl.name.loc.clone(),
            });
        }
        // References to other components' variables are checked once every component is known.
        for c in &out {
            for p in &c.params {
                // Waveforms were checked field by field; only values that refer to model
                // variables still need their references and dimensions checked.
                let refers = matches!(&p.value, PValue::Expr(e) if { let mut r = false; e.visit_names(&mut |n| r |= matches!(n, Expr::Ref(_))); r });
                if let (true, PValue::Expr(e)) = (refers, &p.value) {
                    let loc = p.loc.clone().unwrap_or_else(|| c.loc.clone());
                    let src = Spanned {
                        value: ValueSrc::Text(p.text.clone()),
                        loc,
                    };
                    let dims = self.check_refs(e, &src, &out, &format!("`{}.{}`", c.name, p.name));
                    if let Some(dims) = dims {
                        let def = c.kind.param(p.name).unwrap();
                        let expected = def
                            .dim
                            .resolve(|g| c.group_domains.get(g as usize).copied().flatten());
                        // The value as written, with its parameters' own dimensions (the
                        // folded one has them as bare numbers, which would pass anything).
                        let written = expr::parse(&p.text).ok();
                        self.check_dim_with_refs(
                            written.as_ref().unwrap_or(e),
                            &dims,
                            expected,
                            &src,
                            &format!("`{}.{}`", c.name, p.name),
                        );
                    }
                }
            }
        }
        (out, netlist)
    }

    fn component_param(
        &mut self,
        c: &Pending,
        def: &'static ParamDef,
        src: &Spanned<ValueSrc>,
        dim: Option<Dim>,
        what: &str,
        defaulted: bool,
    ) -> Option<CParam> {
        let text = value_text(src);
        if !def.choices.is_empty() {
            let word = match &src.value {
                ValueSrc::Text(t) => def.choices.iter().position(|w| *w == t.trim()),
                _ => None,
            };
            let quoted: Vec<String> = def.choices.iter().map(|w| format!("\"{w}\"")).collect();
            let Some(index) = word else {
                self.push(
                    Diagnostic::error(
                        Code::BadChoice,
                        format!(
                            "{what} is \"{text}\", which is not one of {}",
                            quoted.join(", ")
                        ),
                    )
                    .at_loc(&src.loc)
                    .help(format!("{}: {}", def.name, def.doc)),
                );
                return None;
            };
            return Some(CParam {
                name: def.name,
                value: PValue::Const(index as f64),
                text: def.choices[index].to_string(),
                defaulted,
                loc: (!defaulted).then(|| src.loc.clone()),
                breakpoints: vec![],
            });
        }
        if let ValueSrc::Waveform(w) = &src.value {
            if def.accepts < Accepts::Time {
                self.push(
                    Diagnostic::error(
                        Code::VariableNotAllowed,
                        format!("{what} takes a constant, not a waveform"),
                    )
                    .at_loc(&src.loc)
                    .help("waveforms are for source values"),
                );
                return None;
            }
            let built = self.waveform(w, dim?, what)?;
            return Some(CParam {
                name: def.name,
                value: PValue::Expr(built.expr),
                text,
                defaulted,
                loc: Some(src.loc.clone()),
                breakpoints: built.breakpoints,
            });
        }
        let e = self.parse_value(src, what)?;
        if !e.is_time_varying() {
            let (value, vdim) = self.constant(&e, src, what)?;
            if let (DimOf::Known(got), Some(expected)) = (vdim, dim) {
                if got != expected {
                    self.dim_mismatch(what, &text, got, expected, src, c.kind.type_name);
                    return None;
                }
            }
            if let Some(min) = def.min {
                let bad = if def.min_inclusive {
                    value < min
                } else {
                    value <= min
                };
                if bad {
                    let bound = if def.min_inclusive {
                        "zero or more"
                    } else {
                        "more than zero"
                    };
                    self.push(
                        Diagnostic::error(
                            Code::OutOfBounds,
                            format!(
                                "{what} must be {bound}, but it is {}",
                                crate::output::format_si(
                                    value,
                                    &dim.map(|d| d.unit()).unwrap_or_default()
                                )
                            ),
                        )
                        .at_loc(&src.loc)
                        .help(format!("{}: {}", def.name, def.doc)),
                    );
                    return None;
                }
            }
            return Some(CParam {
                name: def.name,
                value: PValue::Const(value),
                text,
                defaulted,
                loc: (!defaulted).then(|| src.loc.clone()),
                breakpoints: vec![],
            });
        }
        // Time- or variable-dependent.
        let allow = def.accepts >= Accepts::Time;
        let uses_refs = {
            let mut r = false;
            e.visit_names(&mut |n| {
                if matches!(n, Expr::Ref(_)) {
                    r = true
                }
            });
            r
        };
        if !allow || (uses_refs && def.accepts < Accepts::Variables) {
            let mut names = Vec::new();
            e.visit_names(&mut |n| names.push(n.to_string()));
            let culprit = names
                .iter()
                .find(|n| n.contains('.') || *n == "t")
                .cloned()
                .unwrap_or_default();
            let kinds_ok: Vec<&str> = match def.accepts {
                Accepts::Constant => vec!["parameters and constants"],
                Accepts::Time => vec!["parameters, constants and time `t`"],
                Accepts::Variables => vec![],
            };
            self.push(
                Diagnostic::error(Code::VariableNotAllowed, format!("{what} may use only {}, but it uses `{culprit}`", kinds_ok.join("")))
                    .at(src.loc.path.clone(), name_span(src, &culprit))
                    .help("parameters that accept model variables: a friction's `normal`, a rotational_friction's `Tc`, a transformer's `n`, a gyrator's `G`; sources accept `t` and waveforms"),
            );
            return None;
        }
        if !self.names_known(&e, src, what, true) {
            return None;
        }
        // Fold parameters and constants into numbers; keep t and references.
        let folded = e.substitute(&mut |n| match n {
            Expr::Name(s) if s.as_str() == "t" => Some(Expr::Time),
            Expr::Name(_) => self.name_value(n).map(Expr::num),
            _ => None,
        });
        if !uses_refs {
            // Only time: the dimension can be checked now.
            let got = expr::infer_dim(&e, &mut |n| match n {
                Expr::Name(s) if s.as_str() == "t" => Some(DimOf::Known(Dim::TIME)),
                _ => self.name_dim(n),
            });
            match got {
                Err(err) => {
                    self.push(
                        Diagnostic::error(
                            Code::DimensionMismatch,
                            format!("in {what}: {}", err.message),
                        )
                        .at_loc(&src.loc),
                    );
                    return None;
                }
                Ok(DimOf::Known(g)) => {
                    if let Some(expected) = dim {
                        if g != expected {
                            self.dim_mismatch(what, &text, g, expected, src, c.kind.type_name);
                            return None;
                        }
                    }
                }
                Ok(DimOf::Free) => {}
            }
        }
        Some(CParam {
            name: def.name,
            value: PValue::Expr(folded),
            text,
            defaulted,
            loc: Some(src.loc.clone()),
            breakpoints: vec![],
        })
    }

    fn dim_mismatch(
        &mut self,
        what: &str,
        text: &str,
        got: Dim,
        expected: Dim,
        src: &Spanned<ValueSrc>,
        kind: &str,
    ) {
        let mut d = Diagnostic::error(
            Code::DimensionMismatch,
            format!(
                "{what} should be {}, but `{text}` is {}",
                expected.describe(),
                got.describe()
            ),
        )
        .at_loc(&src.loc);
        d = d.help(format!(
            "write it with a unit of {}, e.g. \"1 {}\" (see the {kind} entry of docs/components.md)",
            expected.unit(),
            expected.unit()
        ));
        self.push(d);
    }

    fn waveform(
        &mut self,
        w: &model::Waveform,
        value_dim: Dim,
        what: &str,
    ) -> Option<waveform::Built> {
        let Some(def) = waveform::lookup(&w.kind.value) else {
            let mut d = Diagnostic::error(
                Code::BadWaveform,
                format!("unknown waveform `{}` in {what}", w.kind.value),
            )
            .at_loc(&w.kind.loc);
            d = d.help(suggest(&w.kind.value, waveform::NAMES, "waveforms"));
            self.push(d);
            return None;
        };
        let dim_of = |k: waveform::FieldKind| match k {
            waveform::FieldKind::Value => Some(value_dim),
            waveform::FieldKind::Time => Some(Dim::TIME),
            waveform::FieldKind::Frequency => Some(Dim::FREQUENCY),
            waveform::FieldKind::Angle | waveform::FieldKind::Count => Some(Dim::NONE),
        };
        let mut ok = true;
        let mut values: BTreeMap<&str, f64> = BTreeMap::new();
        for (name, v) in &w.fields {
            let Some(fd) = def.fields.iter().find(|f| f.name == name.value) else {
                let fnames: Vec<&str> = def.fields.iter().map(|f| f.name).collect();
                self.push(
                    Diagnostic::error(
                        Code::BadWaveform,
                        format!("a {} waveform has no field `{}`", def.name, name.value),
                    )
                    .at_loc(&name.loc)
                    .help(format!(
                        "{} fields: {}{}",
                        def.name,
                        list(&fnames),
                        if def.takes_points {
                            " and `points`"
                        } else {
                            ""
                        }
                    )),
                );
                ok = false;
                continue;
            };
            let fwhat = format!("{what} ({} `{}`)", def.name, fd.name);
            match self.field_value(v, dim_of(fd.kind), &fwhat) {
                Some(x) => {
                    values.insert(fd.name, x);
                }
                None => ok = false,
            }
        }
        for fd in def.fields {
            if !values.contains_key(fd.name) {
                match fd.default {
                    Some(x) => {
                        values.insert(fd.name, x);
                    }
                    None => {
                        ok = false;
                        self.push(
                            Diagnostic::error(
                                Code::BadWaveform,
                                format!("the {} waveform of {what} needs `{}`", def.name, fd.name),
                            )
                            .at_loc(&w.kind.loc)
                            .help(format!("`{}`: {}", fd.name, fd.doc)),
                        );
                    }
                }
            }
        }
        if !def.takes_points && !w.points.is_empty() {
            ok = false;
            self.push(
                Diagnostic::error(
                    Code::BadWaveform,
                    format!("a {} waveform takes no `points`", def.name),
                )
                .at_loc(&w.kind.loc),
            );
        }
        let mut points = Vec::new();
        for (t, y) in &w.points {
            let tv = self.field_value(
                t,
                Some(Dim::TIME),
                &format!("a time in the points of {what}"),
            );
            let yv = self.field_value(
                y,
                Some(value_dim),
                &format!("a value in the points of {what}"),
            );
            match (tv, yv) {
                (Some(a), Some(b)) => points.push((a, b)),
                _ => ok = false,
            }
        }
        if !ok {
            return None;
        }
        match waveform::build(def, &|n| values.get(n).copied().unwrap_or(0.0), &points) {
            Ok(b) => Some(b),
            Err(msg) => {
                self.push(
                    Diagnostic::error(Code::BadWaveform, format!("{what}: {msg}"))
                        .at_loc(&w.kind.loc),
                );
                None
            }
        }
    }

    /// An expression of the model's variables, parameters and time (a measure): parsed, names
    /// and references checked, parameters folded; with its dimension when known.
    fn model_expr(
        &mut self,
        src: &Spanned<ValueSrc>,
        comps: &[Component],
        what: &str,
    ) -> Option<(Expr, Option<Dim>)> {
        let e = self.parse_value(src, what)?;
        if !self.names_known(&e, src, what, true) {
            return None;
        }
        let dims = self.check_refs(&e, src, comps, what)?;
        let got = expr::infer_dim(&e, &mut |n| match n {
            Expr::Ref(r) => dims.get(r.as_str()).map(|d| DimOf::Known(*d)),
            Expr::Time => Some(DimOf::Known(Dim::TIME)),
            Expr::Name(s) if s.as_str() == "t" => Some(DimOf::Known(Dim::TIME)),
            _ => self.name_dim(n),
        });
        let dim = match got {
            Err(err) => {
                self.push(
                    Diagnostic::error(
                        Code::DimensionMismatch,
                        format!("in {what}: {}", err.message),
                    )
                    .at_loc(&src.loc),
                );
                return None;
            }
            Ok(DimOf::Known(d)) => Some(d),
            Ok(DimOf::Free) => None,
        };
        let folded = e.substitute(&mut |n| match n {
            Expr::Name(s) if s.as_str() == "t" => Some(Expr::Time),
            Expr::Name(_) => self.name_value(n).map(Expr::num),
            _ => None,
        });
        Some((folded, dim))
    }

    /// A `comp.var` that is an angle (a dimensionless variable such as `yoke.angle`).
    fn angle_ref(
        &mut self,
        src: &Spanned<ValueSrc>,
        comps: &[Component],
        what: &str,
    ) -> Option<(Expr, String)> {
        let (e, dim) = self.model_expr(src, comps, what)?;
        if dim.is_some_and(|d| !d.is_none()) {
            self.push(
                Diagnostic::error(
                    Code::DimensionMismatch,
                    format!(
                        "{what} should be an angle, but `{}` is {}",
                        value_text(src),
                        dim.map(|d| d.describe()).unwrap_or_default()
                    ),
                )
                .at_loc(&src.loc)
                .help("angles: `yoke.angle`, a transformer's `x1` on a rotational primary"),
            );
            return None;
        }
        Some((e, value_text(src)))
    }

    fn periodic(
        &mut self,
        b: &crate::model::Block,
        analysis: &str,
        comps: &[Component],
    ) -> Option<Periodic> {
        let mut angle = None;
        let mut rtol = 1e-5;
        let mut periods = 5usize;
        let mut ok = true;
        for f in &b.fields {
            let what = format!("`periodic.{}` of analysis `{analysis}`", f.name.value);
            match f.name.value.as_str() {
                "angle" => angle = self.angle_ref(&f.value, comps, &what),
                "rtol" => match self.field_value(&f.value, Some(Dim::NONE), &what) {
                    Some(x) if x > 0.0 && x < 1.0 => rtol = x,
                    Some(x) => {
                        ok = false;
                        self.push(
                            Diagnostic::error(
                                Code::BadAnalysis,
                                format!("{what} must be between 0 and 1, not {x}"),
                            )
                            .at_loc(&f.value.loc),
                        );
                    }
                    None => ok = false,
                },
                "periods" => match self.count(&f.value, &what, 1, 1000) {
                    Some(n) => periods = n,
                    None => ok = false,
                },
                _ => {
                    ok = false;
                    self.push(
                        Diagnostic::error(Code::UnknownKey, format!("unknown key `{}` in `periodic` of analysis `{analysis}`", f.name.value))
                            .at_loc(&f.name.loc)
                            .help("`periodic` takes `angle` (required), `rtol` (default 1e-5) and `periods` (default 5)"),
                    );
                }
            }
        }
        let Some((angle, angle_text)) = angle else {
            if ok {
                self.push(
                    Diagnostic::error(Code::MissingKey, format!("`periodic` of analysis `{analysis}` has no `angle`"))
                        .at_loc(&b.loc)
                        .help("name the angle whose revolutions are the periods: \"angle\": \"yoke.angle\""),
                );
            }
            return None;
        };
        ok.then_some(Periodic {
            angle_text,
            angle,
            rtol,
            periods,
        })
    }

    /// A whole number between `min` and `max`.
    fn count(
        &mut self,
        v: &Spanned<ValueSrc>,
        what: &str,
        min: usize,
        max: usize,
    ) -> Option<usize> {
        let x = self.field_value(v, Some(Dim::NONE), what)?;
        if x.fract() != 0.0 || x < min as f64 || x > max as f64 {
            self.push(
                Diagnostic::error(
                    Code::BadAnalysis,
                    format!("{what} must be a whole number from {min} to {max}, not {x}"),
                )
                .at_loc(&v.loc),
            );
            return None;
        }
        Some(x as usize)
    }

    fn measure(
        &mut self,
        md: &crate::model::MeasureDecl,
        analysis: &str,
        comps: &[Component],
        periodic: bool,
    ) -> Option<Measure> {
        let what = format!("measure `{}` of analysis `{analysis}`", md.name.value);
        let stats: Vec<&Param> = md
            .fields
            .iter()
            .filter(|f| Stat::ALL.iter().any(|s| s.0 == f.name.value))
            .collect();
        let stat_names: Vec<&str> = Stat::ALL.iter().map(|s| s.0).collect();
        if stats.len() != 1 {
            self.push(
                Diagnostic::error(
                    if stats.is_empty() { Code::MissingKey } else { Code::BadAnalysis },
                    format!("{what} needs exactly one of {}", list(&stat_names)),
                )
                .at_loc(&md.loc)
                .help("for example { \"mean\": \"supply.power\" } or { \"frequency\": \"yoke.angle\" }"),
            );
            return None;
        }
        let sp = stats[0];
        let stat = Stat::ALL
            .iter()
            .find(|s| s.0 == sp.name.value)
            .map(|s| s.1)?;
        let (expr, dim) = if stat == Stat::Frequency {
            let (e, _) = self.angle_ref(&sp.value, comps, &what)?;
            (e, Some(Dim::FREQUENCY))
        } else {
            let (e, d) = self.model_expr(&sp.value, comps, &what)?;
            (e, d)
        };
        let mut periods = None;
        let mut of = None;
        let (mut from, mut to) = (None, None);
        let mut ok = true;
        for f in &md.fields {
            let key = f.name.value.as_str();
            let fwhat = format!("`{key}` of {what}");
            match key {
                _ if std::ptr::eq(f, sp) => {}
                "periods" => periods = self.count(&f.value, &fwhat, 1, 100_000),
                "of" => of = self.angle_ref(&f.value, comps, &fwhat).map(|x| x.0),
                "from" => from = self.field_value(&f.value, Some(Dim::TIME), &fwhat),
                "to" => to = self.field_value(&f.value, Some(Dim::TIME), &fwhat),
                _ => {
                    ok = false;
                    let mut known = stat_names.clone();
                    known.extend(["periods", "of", "from", "to"]);
                    let mut d = Diagnostic::error(
                        Code::UnknownKey,
                        format!("unknown key `{key}` in {what}"),
                    )
                    .at_loc(&f.name.loc);
                    d = d.help(match did_you_mean(key, known.iter().copied()) {
                        Some(h) => format!("{h} (measure keys: {})", list(&known)),
                        None => format!("measure keys: {}", list(&known)),
                    });
                    self.push(d);
                }
            }
            if matches!(key, "periods" | "of" | "from" | "to")
                && periods.is_none()
                && of.is_none()
                && from.is_none()
                && to.is_none()
            {
                ok = false;
            }
        }
        if !ok {
            return None;
        }
        let window = match (periods, from, to) {
            (Some(_), Some(_), _) | (Some(_), _, Some(_)) => {
                self.push(
                    Diagnostic::error(Code::BadAnalysis, format!("{what} has both `periods` and a time window"))
                        .at_loc(&md.loc)
                        .help("average over the last N periods (`periods`, `of`) or between two times (`from`, `to`), not both"),
                );
                return None;
            }
            (Some(n), None, None) => {
                match of {
                    Some(angle) => Window::Periods {
                        angle: Some(angle),
                        n,
                    },
                    None if periodic => Window::Periods { angle: None, n },
                    None => {
                        self.push(
                        Diagnostic::error(Code::MissingKey, format!("{what} counts `periods` but of which angle?"))
                            .at_loc(&md.loc)
                            .help("add \"of\": \"yoke.angle\", or give the analysis a `periodic` block"),
                    );
                        return None;
                    }
                }
            }
            (None, None, None) => Window::Default,
            (None, from, to) => {
                if let (Some(a), Some(b)) = (from, to) {
                    if b <= a {
                        self.push(
                            Diagnostic::error(
                                Code::BadAnalysis,
                                format!("{what} ends ({b} s) before it starts ({a} s)"),
                            )
                            .at_loc(&md.loc),
                        );
                        return None;
                    }
                }
                Window::Time {
                    from: from.unwrap_or(0.0),
                    to,
                }
            }
        };
        Some(Measure {
            name: md.name.value.clone(),
            stat,
            text: value_text(&sp.value),
            expr,
            dim,
            window,
            loc: md.loc.clone(),
            settles: true,
        })
    }

    /// A `sweep` or `target` analysis; links to other analyses are checked afterwards.
    fn study(&mut self, a: &crate::model::AnalysisDecl, m: &Model) -> Option<Analysis> {
        let name = &a.name.value;
        let setting = |key: &str| a.settings.iter().find(|p| p.name.value == key);
        let text_of = |key: &str| setting(key).map(|p| value_text(&p.value));
        let mut ok = true;
        let Some(inner) = text_of("analysis") else {
            self.push(
                Diagnostic::error(
                    Code::MissingKey,
                    format!("{} analysis `{name}` has no `analysis`", a.kind.value),
                )
                .at_loc(&a.name.loc)
                .help("name the analysis it runs: \"analysis\": \"steady\""),
            );
            return None;
        };
        let variants: Vec<Option<String>> = match a.lists.iter().find(|l| l.0.value == "variants") {
            Some((_, items)) => items
                .iter()
                .map(|v| {
                    if !m.variants.iter().any(|x| x.name.value == v.value) {
                        ok = false;
                        let known: Vec<&str> = m.variants.iter().map(|x| x.name.value.as_str()).collect();
                        self.push(
                            Diagnostic::error(Code::UnknownComponentRef, format!("analysis `{name}` names variant `{}`, which the model does not have", v.value))
                                .at_loc(&v.loc)
                                .help(if known.is_empty() { "this model declares no variants".to_string() } else { format!("variants: {}", list(&known)) }),
                        );
                    }
                    Some(v.value.clone())
                })
                .collect(),
            None => vec![None],
        };
        let param_exists = |p: &str| m.parameters.iter().any(|x| x.name.value == p);
        let known_params: Vec<&str> = m.parameters.iter().map(|x| x.name.value.as_str()).collect();
        let base = Analysis {
            name: name.clone(),
            kind: a.kind.value.clone(),
            start: 0.0,
            stop: 0.0,
            step: 0.0,
            rtol: None,
            atol: None,
            max_step: None,
            error_test_all: false,
            sparse: None,
            measures: Vec::new(),
            periodic: None,
            sweep: None,
            target: None,
            outputs: Vec::new(),
            loc: a.loc.clone(),
        };
        if a.kind.value == "sweep" {
            let mut parameters = Vec::new();
            if a.sweep.is_empty() {
                ok = false;
                self.push(
                    Diagnostic::error(Code::MissingKey, format!("sweep `{name}` has no `parameters`"))
                        .at_loc(&a.name.loc)
                        .help("\"parameters\": { \"V\": { \"from\": \"4 V\", \"to\": \"6 V\", \"step\": \"0.5 V\" } }"),
                );
            }
            for sp in &a.sweep {
                let pwhat = format!("swept parameter `{}` of `{name}`", sp.name.value);
                if !param_exists(&sp.name.value) {
                    ok = false;
                    let mut d = Diagnostic::error(
                        Code::UnknownName,
                        format!(
                            "sweep `{name}` varies `{}`, which is not a top-level parameter",
                            sp.name.value
                        ),
                    )
                    .at_loc(&sp.name.loc);
                    d = d.help(suggest(&sp.name.value, &known_params, "parameters"));
                    self.push(d);
                    continue;
                }
                let dim = self.params.get(&sp.name.value).and_then(|p| p.1.known());
                let mut values = Vec::new();
                for v in &sp.values {
                    match self.field_value(v, dim, &pwhat) {
                        Some(x) => values.push(x),
                        None => ok = false,
                    }
                }
                if let Some(r) = &sp.range {
                    let get = |v: &mut Self, key: &str| {
                        r.fields.iter().find(|f| f.name.value == key).and_then(|f| {
                            v.field_value(
                                &f.value,
                                if key == "count" { Some(Dim::NONE) } else { dim },
                                &pwhat,
                            )
                        })
                    };
                    let (from, to) = (get(self, "from"), get(self, "to"));
                    let (step, count) = (get(self, "step"), get(self, "count"));
                    for f in &r.fields {
                        if !["from", "to", "step", "count"].contains(&f.name.value.as_str()) {
                            ok = false;
                            self.push(
                                Diagnostic::error(
                                    Code::UnknownKey,
                                    format!("unknown key `{}` in {pwhat}", f.name.value),
                                )
                                .at_loc(&f.name.loc)
                                .help("a range takes `from`, `to`, and `step` or `count`"),
                            );
                        }
                    }
                    match (from, to, step, count) {
                        (Some(a0), Some(b0), Some(h), None)
                            if h > 0.0 && b0 >= a0 && (b0 - a0) / h <= 10_000.0 =>
                        {
                            let n = ((b0 - a0) / h + 1e-9).floor() as usize;
                            // Rounded to 12 digits: 0.1 + 2*0.1 reads 0.3, not 0.30000000000000004.
                            values.extend((0..=n).map(|i| round12(a0 + i as f64 * h)));
                        }
                        (Some(a0), Some(b0), None, Some(c))
                            if (1.0..=10_000.0).contains(&c) && c.fract() == 0.0 =>
                        {
                            let c = c as usize;
                            values.extend((0..c).map(|i| {
                                if c == 1 {
                                    a0
                                } else {
                                    a0 + (b0 - a0) * i as f64 / (c - 1) as f64
                                }
                            }));
                        }
                        _ => {
                            ok = false;
                            self.push(
                                Diagnostic::error(Code::BadAnalysis, format!("{pwhat}: a range needs `from`, `to` (not below `from`) and a positive `step` or a whole `count`, at most 10000 values"))
                                    .at_loc(&r.loc),
                            );
                        }
                    }
                }
                parameters.push((sp.name.value.clone(), values));
            }
            // The grid is the product of the parameters' values: bounded before anything is
            // allocated for it (3 parameters of 3000 values each once passed and ran out of memory).
            let points = parameters
                .iter()
                .fold(1usize, |n, (_, v)| n.saturating_mul(v.len().max(1)));
            if ok && points > MAX_SWEEP_POINTS {
                ok = false;
                let sizes: Vec<String> = parameters
                    .iter()
                    .map(|(name, v)| format!("{} values of `{name}`", v.len()))
                    .collect();
                self.push(
                    Diagnostic::error(
                        Code::BadAnalysis,
                        format!(
                            "sweep `{}` has {} points ({}), more than the {MAX_SWEEP_POINTS} a sweep may have",
                            a.name.value,
                            if points == usize::MAX { "more than 10^19".to_string() } else { points.to_string() },
                            sizes.join(" x ")
                        ),
                    )
                    .at_loc(&a.name.loc)
                    .help("sweep fewer values (a coarser `step`), or split the study into several sweeps"),
                );
            }
            let measures = a
                .lists
                .iter()
                .find(|l| l.0.value == "measures")
                .map(|(_, items)| items.iter().map(|i| i.value.clone()).collect())
                .unwrap_or_default();
            return ok.then_some(Analysis {
                sweep: Some(SweepSpec {
                    analysis: inner,
                    parameters,
                    variants,
                    measures,
                    continuation: a.continuation.as_ref().map(|c| c.value),
                }),
                ..base
            });
        }
        // target
        let need = |v: &mut Self, key: &str, example: &str| -> Option<String> {
            match text_of(key) {
                Some(t) => Some(t),
                None => {
                    v.push(
                        Diagnostic::error(
                            Code::MissingKey,
                            format!("target `{name}` has no `{key}`"),
                        )
                        .at_loc(&a.name.loc)
                        .help(format!("for example \"{key}\": {example}")),
                    );
                    None
                }
            }
        };
        let parameter = need(self, "parameter", "\"V\"");
        let measure = need(self, "measure", "\"f\"");
        let value_src = setting("value");
        if value_src.is_none() {
            need(self, "value", "\"100 Hz\"");
        }
        let parameter = parameter?;
        if !param_exists(&parameter) {
            let mut d = Diagnostic::error(
                Code::UnknownName,
                format!("target `{name}` varies `{parameter}`, which is not a top-level parameter"),
            )
            .at_loc(
                &setting("parameter")
                    .map(|p| p.value.loc.clone())
                    .unwrap_or_default(),
            );
            d = d.help(suggest(&parameter, &known_params, "parameters"));
            self.push(d);
            return None;
        }
        let pdim = self.params.get(&parameter).and_then(|p| p.1.known());
        let what = format!("`value` of target `{name}`");
        let value = self.field_value(&value_src?.value, None, &what)?;
        let bracket = match &a.bracket {
            Some((vals, loc)) if vals.len() == 2 => {
                let lo = self.field_value(&vals[0], pdim, &format!("`bracket` of target `{name}`"));
                let hi = self.field_value(&vals[1], pdim, &format!("`bracket` of target `{name}`"));
                match (lo, hi) {
                    (Some(l), Some(h)) if l < h => (l, h),
                    (Some(_), Some(_)) => {
                        self.push(
                            Diagnostic::error(
                                Code::BadAnalysis,
                                format!("`bracket` of target `{name}` must go from low to high"),
                            )
                            .at_loc(loc),
                        );
                        return None;
                    }
                    _ => return None,
                }
            }
            Some((_, loc)) => {
                self.push(
                    Diagnostic::error(
                        Code::BadAnalysis,
                        format!("`bracket` of target `{name}` needs two values, low and high"),
                    )
                    .at_loc(loc),
                );
                return None;
            }
            None => {
                self.push(
                    Diagnostic::error(Code::MissingKey, format!("target `{name}` has no `bracket`"))
                        .at_loc(&a.name.loc)
                        .help("two values of the parameter between which the measure crosses the value: \"bracket\": [\"3 V\", \"8 V\"]"),
                );
                return None;
            }
        };
        let tol = match setting("tol") {
            Some(p) => match self.field_value(
                &p.value,
                Some(Dim::NONE),
                &format!("`tol` of target `{name}`"),
            ) {
                Some(x) if x > 0.0 && x < 0.1 => x,
                Some(x) => {
                    self.push(
                        Diagnostic::error(
                            Code::BadAnalysis,
                            format!("`tol` of target `{name}` must be between 0 and 0.1, not {x}"),
                        )
                        .at_loc(&p.value.loc),
                    );
                    return None;
                }
                None => return None,
            },
            None => 1e-6,
        };
        let max_iter = match setting("max_iter") {
            Some(p) => self.count(&p.value, &format!("`max_iter` of target `{name}`"), 1, 200)?,
            None => 40,
        };
        let measure = measure?;
        ok.then_some(Analysis {
            target: Some(TargetSpec {
                analysis: inner,
                parameter,
                measure,
                value,
                bracket,
                tol,
                max_iter,
                variants,
                continuation: a.continuation.as_ref().map(|c| c.value),
            }),
            ..base
        })
    }

    /// A sweep or target runs another analysis of the same model: it must exist, not be itself,
    /// and a target's measure must be one of that analysis's measures.
    fn check_study_links(&mut self, m: &Model, out: &mut Vec<Analysis>) {
        let snapshot: Vec<(String, String, Vec<String>, bool)> = out
            .iter()
            .map(|a| {
                (
                    a.name.clone(),
                    a.kind.clone(),
                    a.measures.iter().map(|x| x.name.clone()).collect(),
                    a.target.is_some(),
                )
            })
            .collect();
        let mut bad = Vec::new();
        for (i, a) in out.iter().enumerate() {
            let (inner, wanted): (&str, Vec<&str>) = match (&a.sweep, &a.target) {
                (Some(s), _) => (&s.analysis, s.measures.iter().map(String::as_str).collect()),
                (_, Some(t)) => (&t.analysis, vec![t.measure.as_str()]),
                _ => continue,
            };
            let loc = m
                .analyses
                .iter()
                .find(|d| d.name.value == a.name)
                .map(|d| d.loc.clone())
                .unwrap_or_default();
            let names: Vec<&str> = m.analyses.iter().map(|d| d.name.value.as_str()).collect();
            let Some(target) = snapshot.iter().find(|s| s.0 == inner) else {
                bad.push(i);
                if names.contains(&inner) {
                    // It is declared but has mistakes of its own, reported already.
                    continue;
                }
                let mut d = Diagnostic::error(
                    Code::BadAnalysis,
                    format!(
                        "analysis `{}` runs `{inner}`, which is not an analysis of this model",
                        a.name
                    ),
                )
                .at_loc(&loc);
                d = d.help(suggest(inner, &names, "analyses"));
                self.push(d);
                continue;
            };
            if target.0 == a.name
                || (a.target.is_some() && target.1 != "transient")
                || (a.sweep.is_some() && target.1 == "sweep")
            {
                bad.push(i);
                self.push(
                    Diagnostic::error(
                        Code::BadAnalysis,
                        format!(
                            "analysis `{}` cannot run `{inner}` (a {})",
                            a.name, target.1
                        ),
                    )
                    .at_loc(&loc)
                    .help("a target runs a transient; a sweep runs a transient or a target"),
                );
                continue;
            }
            // A sweep over a target reports the target's measures (its inner transient's).
            let available: Vec<String> = if target.3 {
                out.iter()
                    .find(|x| x.name == inner)
                    .and_then(|x| x.target.as_ref())
                    .and_then(|t| snapshot.iter().find(|s| s.0 == t.analysis))
                    .map(|s| s.2.clone())
                    .unwrap_or_default()
            } else {
                target.2.clone()
            };
            for w in wanted {
                if !available.iter().any(|x| x == w) {
                    bad.push(i);
                    let av: Vec<&str> = available.iter().map(String::as_str).collect();
                    self.push(
                        Diagnostic::error(Code::BadAnalysis, format!("analysis `{}` uses measure `{w}`, which `{inner}` does not declare", a.name))
                            .at_loc(&loc)
                            .help(if av.is_empty() { format!("`{inner}` declares no measures") } else { format!("measures of `{inner}`: {}", list(&av)) }),
                    );
                }
            }
        }
        bad.sort_unstable();
        bad.dedup();
        for i in bad.into_iter().rev() {
            out.remove(i);
        }
    }

    fn field_value(&mut self, v: &Spanned<ValueSrc>, dim: Option<Dim>, what: &str) -> Option<f64> {
        let e = self.parse_value(v, what)?;
        let (x, got) = self.constant(&e, v, what)?;
        if let (DimOf::Known(g), Some(d)) = (got, dim) {
            if g != d {
                self.push(
                    Diagnostic::error(
                        Code::DimensionMismatch,
                        format!(
                            "{what} should be {}, but `{}` is {}",
                            d.describe(),
                            value_text(v),
                            g.describe()
                        ),
                    )
                    .at_loc(&v.loc),
                );
                return None;
            }
        }
        Some(x)
    }

    /// Checks `comp.var` references against the components; returns each reference's dimension.
    fn check_refs(
        &mut self,
        e: &Expr,
        src: &Spanned<ValueSrc>,
        comps: &[Component],
        what: &str,
    ) -> Option<BTreeMap<String, Dim>> {
        let mut refs: Vec<String> = Vec::new();
        e.visit_names(&mut |n| {
            if let Expr::Ref(r) = n {
                refs.push(r.to_string());
            }
        });
        let mut dims = BTreeMap::new();
        let mut ok = true;
        for r in refs {
            match resolve_ref(&r, comps) {
                Ok((_, d)) => {
                    dims.insert(r, d);
                }
                Err(msg) => {
                    ok = false;
                    let (m, help) = msg;
                    let mut d = Diagnostic::error(
                        Code::UnknownVariable,
                        format!("{what} refers to `{r}`: {m}"),
                    )
                    .at(src.loc.path.clone(), name_span(src, &r));
                    if let Some(h) = help {
                        d = d.help(h);
                    }
                    self.push(d);
                }
            }
        }
        ok.then_some(dims)
    }

    fn check_dim_with_refs(
        &mut self,
        e: &Expr,
        dims: &BTreeMap<String, Dim>,
        expected: Option<Dim>,
        src: &Spanned<ValueSrc>,
        what: &str,
    ) {
        let got = expr::infer_dim(e, &mut |n| match n {
            Expr::Ref(r) => dims.get(r.as_str()).map(|d| DimOf::Known(*d)),
            Expr::Time => Some(DimOf::Known(Dim::TIME)),
            Expr::Name(s) if s.as_str() == "t" => Some(DimOf::Known(Dim::TIME)),
            Expr::Name(_) => self.name_dim(n),
            _ => None,
        });
        match got {
            Err(err) => self.push(
                Diagnostic::error(
                    Code::DimensionMismatch,
                    format!("in {what}: {}", err.message),
                )
                .at_loc(&src.loc),
            ),
            Ok(DimOf::Known(g)) => {
                if let Some(x) = expected {
                    if g != x {
                        self.push(
                            Diagnostic::error(
                                Code::DimensionMismatch,
                                format!(
                                    "{what} should be {}, but `{}` is {}",
                                    x.describe(),
                                    value_text(src),
                                    g.describe()
                                ),
                            )
                            .at_loc(&src.loc),
                        );
                    }
                }
            }
            Ok(DimOf::Free) => {}
        }
    }

    fn analyses(&mut self, m: &Model, comps: &[Component]) -> Vec<Analysis> {
        let mut out = self.analyses_each(m, comps);
        self.check_study_links(m, &mut out);
        out
    }

    /// An analysis, measure or variant name that is not a plain name ([`valid_file_name`]).
    fn check_file_name(&mut self, name: &Spanned<String>, what: &str) {
        if valid_file_name(&name.value) {
            return;
        }
        let shown = if name.value.is_empty() {
            format!("{what} name cannot be empty")
        } else {
            format!("`{}` cannot be {what} name", name.value)
        };
        self.push(
            Diagnostic::error(Code::BadExpression, shown)
                .at_loc(&name.loc)
                .help("these names use letters, digits, `_` and `-`, starting with a letter or digit (`bondsim run --out` names files after them)"),
        );
    }

    fn variant_names(&mut self, m: &Model) {
        for v in &m.variants {
            self.check_file_name(&v.name, "a variant");
        }
    }

    fn analyses_each(&mut self, m: &Model, comps: &[Component]) -> Vec<Analysis> {
        let mut out = Vec::new();
        let mut names: BTreeMap<&str, ()> = BTreeMap::new();
        for a in &m.analyses {
            self.check_file_name(&a.name, "an analysis");
            for md in &a.measures {
                self.check_file_name(&md.name, "a measure");
            }
            if names.insert(a.name.value.as_str(), ()).is_some() {
                self.push(
                    Diagnostic::error(
                        Code::DuplicateName,
                        format!("two analyses are named `{}`", a.name.value),
                    )
                    .at_loc(&a.name.loc),
                );
                continue;
            }
            if a.kind.value == "sweep" || a.kind.value == "target" {
                if let Some(x) = self.study(a, m) {
                    out.push(x);
                }
                continue;
            }
            if a.kind.value != "transient" {
                continue;
            }
            let get = |v: &mut Self, key: &str, dim: Dim| -> Option<Option<f64>> {
                let Some(p) = a.settings.iter().find(|p| p.name.value == key) else {
                    return Some(None);
                };
                let what = format!("`{}` of analysis `{}`", key, a.name.value);
                let x = v.field_value(&p.value, Some(dim), &what)?;
                if !(x.is_finite() && (x > 0.0 || key == "start")) || (key == "start" && x < 0.0) {
                    v.push(
                        Diagnostic::error(
                            Code::BadAnalysis,
                            format!(
                                "{what} must be {}, not {x}",
                                if key == "start" {
                                    "zero or more"
                                } else {
                                    "more than zero"
                                }
                            ),
                        )
                        .at_loc(&p.value.loc),
                    );
                    return None;
                }
                Some(Some(x))
            };
            let start = get(self, "start", Dim::TIME);
            let stop = get(self, "stop", Dim::TIME);
            let step = get(self, "step", Dim::TIME);
            let rtol = get(self, "rtol", Dim::NONE);
            let atol = get(self, "atol", Dim::NONE);
            let max_step = get(self, "max_step", Dim::TIME);
            let mut ok = [start, stop, step, rtol, atol, max_step]
                .iter()
                .all(Option::is_some);
            let mut sparse = None;
            if let Some(p) = a.settings.iter().find(|p| p.name.value == "linear_solver") {
                match &p.value.value {
                    ValueSrc::Text(t) if t == "auto" => {}
                    ValueSrc::Text(t) if t == "dense" => sparse = Some(false),
                    ValueSrc::Text(t) if t == "sparse" => sparse = Some(true),
                    _ => {
                        ok = false;
                        self.push(
                            Diagnostic::error(
                                Code::BadAnalysis,
                                format!(
                                    "`linear_solver` of analysis `{}` must be \"auto\", \"dense\" or \"sparse\"",
                                    a.name.value
                                ),
                            )
                            .at_loc(&p.value.loc)
                            .help("\"auto\" (the default) picks SUNDIALS' dense LU for small systems and faer's sparse LU from 64 unknowns on"),
                        );
                    }
                }
            }
            let mut error_test_all = false;
            if let Some(p) = a.settings.iter().find(|p| p.name.value == "error_test") {
                match &p.value.value {
                    ValueSrc::Text(t) if t == "states" => {}
                    ValueSrc::Text(t) if t == "all" => error_test_all = true,
                    _ => {
                        ok = false;
                        self.push(
                            Diagnostic::error(
                                Code::BadAnalysis,
                                format!(
                                    "`error_test` of analysis `{}` must be \"states\" or \"all\"",
                                    a.name.value
                                ),
                            )
                            .at_loc(&p.value.loc)
                            .help("\"states\" (the default) tests only the states' local errors; \"all\" also the algebraic unknowns'"),
                        );
                    }
                }
            }
            let start = start.flatten().unwrap_or(0.0);
            let (stop, step) = (stop.flatten(), step.flatten());
            for (key, v) in [("stop", stop), ("step", step)] {
                if v.is_none() && ok {
                    ok = false;
                    self.push(
                        Diagnostic::error(
                            Code::MissingKey,
                            format!("transient analysis `{}` has no `{key}`", a.name.value),
                        )
                        .at_loc(&a.name.loc)
                        .help(if key == "stop" {
                            "add \"stop\": \"0.6 s\" (the end time)"
                        } else {
                            "add \"step\": \"0.1 ms\" (the output interval)"
                        }),
                    );
                }
            }
            if let (Some(stop), Some(step)) = (stop, step) {
                if stop <= start {
                    ok = false;
                    self.push(
                        Diagnostic::error(
                            Code::BadAnalysis,
                            format!(
                                "analysis `{}` stops ({stop} s) before it starts ({start} s)",
                                a.name.value
                            ),
                        )
                        .at_loc(&a.loc),
                    );
                } else if (stop - start) / step > 1e8 {
                    ok = false;
                    self.push(
                        Diagnostic::error(
                            Code::BadAnalysis,
                            format!(
                                "analysis `{}` asks for {:.0} output points",
                                a.name.value,
                                (stop - start) / step
                            ),
                        )
                        .at_loc(&a.loc)
                        .help("use a larger `step`: at most 1e8 output points"),
                    );
                }
            }
            let mut outputs = Vec::new();
            for o in &a.outputs {
                match resolve_ref(&o.value, comps) {
                    Ok((ci, _)) => outputs.push((
                        o.value.clone(),
                        ci,
                        split_ref(&o.value, |n| comps.iter().any(|c| c.name == n))
                            .map(|x| x.1.to_string())
                            .unwrap_or_default(),
                    )),
                    Err((m, help)) => {
                        ok = false;
                        let mut d = Diagnostic::error(
                            Code::UnknownVariable,
                            format!("output `{}` of analysis `{}`: {m}", o.value, a.name.value),
                        )
                        .at_loc(&o.loc);
                        if let Some(h) = help {
                            d = d.help(h);
                        }
                        self.push(d);
                    }
                }
            }
            let periodic = match &a.periodic {
                Some(b) => {
                    let p = self.periodic(b, &a.name.value, comps);
                    ok &= p.is_some();
                    p
                }
                None => None,
            };
            let mut measures = Vec::new();
            for md in &a.measures {
                match self.measure(md, &a.name.value, comps, periodic.is_some()) {
                    Some(x) => measures.push(x),
                    None => ok = false,
                }
            }
            if ok {
                out.push(Analysis {
                    measures,
                    periodic,
                    sweep: None,
                    target: None,
                    name: a.name.value.clone(),
                    kind: a.kind.value.clone(),
                    start,
                    stop: stop.unwrap_or(0.0),
                    step: step.unwrap_or(0.0),
                    rtol: rtol.flatten(),
                    atol: atol.flatten(),
                    max_step: max_step.flatten(),
                    error_test_all,
                    sparse,
                    outputs,
                    loc: a.loc.clone(),
                });
            }
        }
        out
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

fn round12(x: f64) -> f64 {
    format!("{x:.11e}").parse().unwrap_or(x)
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

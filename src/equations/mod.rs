//! Equations: a validated network becomes a flat DAE, every equation and variable with its origin.
//!
//! Contract: [`assemble`] numbers the unknowns deterministically (node potentials in node order,
//! then each component's unknowns in file order) and builds one equation per component equation
//! plus, at every node, the through-sum law ("what flows in flows out"); a node's ports all share
//! its potential, so the across law holds by construction. Every time derivative is its own
//! variable (`der(x)`, linked by `Variable::der`), so the equations contain no `Expr::Der`.
//! References to model variables (`abs(yoke.fx)`) are resolved to unknowns or to the defining
//! expression of an observable. Breakpoints of time-dependent parameters and the components'
//! start values are collected. This module does not simplify the structure (see `structure`),
//! and it does not decide states: a variable with a derivative is a candidate state only.

pub mod symbolic;
pub mod tape;

use crate::components::{Builder, Domain};
use crate::expr::Expr;
use crate::units::Dim;
use crate::validate::{Checked, Component, NodeRef, PValue};
use symbolic as sym;

/// Where a variable comes from, in the model's terms.
#[derive(Clone, Debug, PartialEq)]
pub enum VarOrigin {
    /// The potential (across value) of a node.
    Node(usize),
    /// An unknown that a component declares (`motor.i`).
    Component { comp: usize, name: &'static str },
    /// The time derivative of another variable.
    Derivative(usize),
}

#[derive(Clone, Debug)]
pub struct Variable {
    /// Display name: `v(cut)`, `w(rotor)`, `motor.i`, `der(motor.i)`.
    pub name: String,
    pub origin: VarOrigin,
    pub dim: Option<Dim>,
    /// The variable that is this one's time derivative, when the equations use it.
    pub der: Option<usize>,
    /// The variable this one is the derivative of.
    pub der_of: Option<usize>,
}

/// Where an equation comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum EqOrigin {
    /// A component's own equation, with the physics it states.
    Component { comp: usize, why: &'static str },
    /// The through-sum at a node.
    Node(usize),
    /// The time derivative of another equation (index reduction).
    Differentiated(usize),
    /// `der(x) = x'` linking a state to its derivative when that derivative is itself a state.
    StateChain(usize),
}

#[derive(Clone, Debug)]
pub struct Equation {
    /// `residual = 0` (lhs - rhs, simplified). [`crate::structure::reduce`] moves the residuals
    /// of the equations it keeps into `Reduced::residuals`, substituted, and leaves 0 here;
    /// `lhs` and `rhs` stay for display.
    pub residual: Expr,
    /// The equation as the component wrote it, for display.
    pub lhs: Expr,
    pub rhs: Expr,
    pub origin: EqOrigin,
}

/// A start value a component asks for: `expr = value` at the start time.
#[derive(Clone, Debug)]
pub struct Initial {
    pub comp: usize,
    pub expr: Expr,
    pub value: f64,
}

/// A named quantity of a component (`cutter.v`, `supply.power`) as an expression of the unknowns.
#[derive(Clone, Debug)]
pub struct Observable {
    pub comp: usize,
    pub name: &'static str,
    pub expr: Expr,
}

#[derive(Clone, Debug)]
pub struct Dae {
    pub variables: Vec<Variable>,
    pub equations: Vec<Equation>,
    pub observables: Vec<Observable>,
    pub initial: Vec<Initial>,
    /// Sorted, distinct times where an input changes abruptly.
    pub breakpoints: Vec<f64>,
    pub component_names: Vec<String>,
    pub node_names: Vec<String>,
    /// The stick-slip elements, numbered as their `mode(k)` in the equations.
    pub hybrid: Vec<Hybrid>,
    /// State resets at events, in component order.
    pub events: Vec<ModelEvent>,
}

/// An event of a component that resets variables: when `condition` crosses zero in
/// `direction` (-1 falling, +1 rising, 0 either), each `(variable, value)` is applied, the
/// values computed just before.
#[derive(Clone, Debug)]
pub struct ModelEvent {
    pub comp: usize,
    pub condition: Expr,
    pub direction: i32,
    pub resets: Vec<(usize, Expr)>,
    pub why: &'static str,
}

/// A stick-slip friction's switching quantities, as expressions of the unknowns.
#[derive(Clone, Debug)]
pub struct Hybrid {
    pub comp: usize,
    /// Relative velocity (p - n).
    pub velocity: Expr,
    /// The friction force; while stuck, the force that holds the element.
    pub force: Expr,
    /// The largest force the stuck element holds (static friction).
    pub limit: Expr,
}

impl Dae {
    /// A fresh derivative variable of `k`, or the existing one.
    pub fn der_var(&mut self, k: usize) -> usize {
        if let Some(d) = self.variables[k].der {
            return d;
        }
        let name = format!("der({})", self.variables[k].name);
        let dim = self.variables[k].dim.map(|d| d.div(Dim::TIME));
        self.variables.push(Variable {
            name,
            origin: VarOrigin::Derivative(k),
            dim,
            der: None,
            der_of: Some(k),
        });
        let d = self.variables.len() - 1;
        self.variables[k].der = Some(d);
        d
    }

    /// The value of `comp.var` as an expression of the unknowns.
    pub fn observable(&self, comp: usize, name: &str) -> Option<&Expr> {
        self.observables
            .iter()
            .find(|o| o.comp == comp && o.name == name)
            .map(|o| &o.expr)
    }

    /// An expression with variable names in place of indices, for people.
    pub fn show(&self, e: &Expr) -> String {
        let rounded = self.name_modes(&round_numbers(e));
        sym::map_vars(&rounded, &mut |k| {
            Expr::name(
                self.variables
                    .get(k)
                    .map(|v| v.name.clone())
                    .unwrap_or_else(|| format!("x{k}")),
            )
        })
        .to_string()
    }

    /// [`Dae::show`] for an expression inside a sentence: one too long to read there (a
    /// derivative of a deeply nested value, written out) is described by its size instead.
    pub fn show_short(&self, e: &Expr) -> String {
        const OPERATIONS: usize = 60;
        if sym::written_size_up_to(e, OPERATIONS + 1) > OPERATIONS {
            return format!("an expression of more than {OPERATIONS} operations");
        }
        self.show(e)
    }

    /// `mode(k)` as `<friction>.mode`, the name people know it by.
    fn name_modes(&self, e: &Expr) -> Expr {
        match e {
            Expr::Call(crate::expr::Func::Mode, args) => {
                let comp = sym::as_num(&args[0])
                    .and_then(|k| self.hybrid.get(k as usize))
                    .and_then(|h| self.component_names.get(h.comp));
                match comp {
                    Some(name) => Expr::name(format!("{name}.mode")),
                    None => e.clone(),
                }
            }
            Expr::Neg(a) => Expr::Neg(Box::new(self.name_modes(a))),
            Expr::Bin(op, ab) => {
                let [a, b] = &**ab;
                Expr::bin(*op, self.name_modes(a), self.name_modes(b))
            }
            Expr::Call(f, args) => {
                Expr::Call(*f, args.iter().map(|a| self.name_modes(a)).collect())
            }
            // Shown, a shared subtree is written out where it is used.
            Expr::Shared(s) => self.name_modes(s),
            other => other.clone(),
        }
    }

    /// Where an equation comes from, in the model's terms.
    pub fn describe_origin(&self, o: &EqOrigin) -> String {
        match o {
            EqOrigin::Component { comp, why } => {
                format!("{}: {why}", self.component_names[*comp])
            }
            EqOrigin::Node(n) => {
                format!("node {}: through values sum to zero", self.node_names[*n])
            }
            EqOrigin::Differentiated(e) => match self.equations.get(*e) {
                Some(eq) => format!("d/dt of ({})", self.describe_origin(&eq.origin)),
                None => "a differentiated equation".into(),
            },
            EqOrigin::StateChain(v) => format!(
                "{} is a state whose derivative is also a state",
                self.variables[*v].name
            ),
        }
    }

    /// The components an equation belongs to (for messages in the network's terms).
    pub fn origin_component(&self, o: &EqOrigin) -> Option<usize> {
        match o {
            EqOrigin::Component { comp, .. } => Some(*comp),
            EqOrigin::Differentiated(e) => self
                .equations
                .get(*e)
                .and_then(|eq| self.origin_component(&eq.origin)),
            _ => None,
        }
    }
}

/// Numbers to 12 significant digits, so unit conversions read as written (45 uH, not
/// 4.4999999999999996e-5).
fn round_numbers(e: &Expr) -> Expr {
    match e {
        Expr::Num { value, dim } => {
            let r = format!("{value:.11e}").parse::<f64>().unwrap_or(*value);
            Expr::Num {
                value: r,
                dim: *dim,
            }
        }
        Expr::Neg(a) => Expr::Neg(Box::new(round_numbers(a))),
        Expr::Bin(op, ab) => {
            let [a, b] = &**ab;
            Expr::bin(*op, round_numbers(a), round_numbers(b))
        }
        Expr::Call(f, args) => Expr::Call(*f, args.iter().map(round_numbers).collect()),
        Expr::Shared(s) => round_numbers(s),
        other => other.clone(),
    }
}

fn node_var_name(domain: Domain, node: &str) -> String {
    match domain {
        Domain::Rotational => format!("w({node})"),
        Domain::Thermal => format!("T({node})"),
        _ => format!("v({node})"),
    }
}

/// Builds the flat DAE of a validated model. Errors are internal inconsistencies (a reference
/// validation let through), reported as text.
pub fn assemble(m: &Checked) -> Result<Dae, String> {
    // Most components bring one or two unknowns, and a few observables: reserving that much
    // spares copying large lists while they grow. The equations are counted before they are
    // made, and their list reserved exactly then.
    let guess = 2 * m.components.len() + m.nodes.len();
    let mut dae = Dae {
        variables: Vec::with_capacity(guess),
        equations: Vec::new(),
        observables: Vec::with_capacity(3 * m.components.len()),
        initial: Vec::new(),
        breakpoints: Vec::new(),
        component_names: m.components.iter().map(|c| c.name.clone()).collect(),
        node_names: m.nodes.iter().map(|n| n.name.clone()).collect(),
        hybrid: Vec::new(),
        events: Vec::new(),
    };
    for (i, n) in m.nodes.iter().enumerate() {
        dae.variables.push(Variable {
            name: node_var_name(n.domain, &n.name),
            origin: VarOrigin::Node(i),
            dim: Some(n.domain.across_dim()),
            der: None,
            der_of: None,
        });
    }
    let mut kcl: Vec<Vec<Expr>> = vec![Vec::new(); m.nodes.len()];
    // Per component: its unknowns' global indices, and its observables before reference resolution.
    let mut comp_unknowns: Vec<Vec<(&'static str, usize)>> = Vec::new();
    let mut pending_eqs: Vec<(usize, crate::components::Equation)> = Vec::new();

    // Per hybrid element, its switching quantities before reference resolution.
    let mut pending_hybrid: Vec<(usize, crate::components::HybridDecl)> = Vec::new();
    let mut pending_events: Vec<ModelEvent> = Vec::new();
    for (ci, c) in m.components.iter().enumerate() {
        let mut built = build_component(c);
        if built.hybrid.is_some() {
            // The element's number replaces the builder's mode marker.
            let element = Expr::Call(
                crate::expr::Func::Mode,
                thin_vec::thin_vec![Expr::num(pending_hybrid.len() as f64)],
            );
            let mut number = |e: &Expr| match e {
                Expr::Ref(r) if r.as_str() == "mode:" => Some(element.clone()),
                _ => None,
            };
            for eq in &mut built.equations {
                eq.lhs = eq.lhs.substitute(&mut number);
                eq.rhs = eq.rhs.substitute(&mut number);
            }
        }
        let base = dae.variables.len();
        let mut locals = Vec::new();
        for (k, (name, spec)) in built.unknowns.iter().enumerate() {
            let dim = spec.resolve(|g| c.group_domains.get(g as usize).copied().flatten());
            dae.variables.push(Variable {
                name: format!("{}.{}", c.name, name),
                origin: VarOrigin::Component { comp: ci, name },
                dim,
                der: None,
                der_of: None,
            });
            locals.push((*name, base + k));
        }
        // Local unknowns and port markers to global variables.
        let localize = |e: &Expr, dae: &mut Dae| -> Result<Expr, String> {
            localize_expr(e, c, base, &locals, dae)
        };
        for eq in built.equations {
            let lhs = localize(&eq.lhs, &mut dae)?;
            let rhs = localize(&eq.rhs, &mut dae)?;
            pending_eqs.push((
                ci,
                crate::components::Equation {
                    lhs,
                    rhs,
                    why: eq.why,
                },
            ));
        }
        for (port, e) in built.throughs {
            if let Some(NodeRef::Node(n)) = c.node_of(port) {
                let e = localize(&e, &mut dae)?;
                kcl[n].push(e);
            }
        }
        for (name, e) in built.observables {
            let e = localize(&e, &mut dae)?;
            dae.observables.push(Observable {
                comp: ci,
                name,
                expr: e,
            });
        }
        for (var, value) in built.initial {
            let var = localize(&var, &mut dae)?;
            let value = localize(&value, &mut dae)?;
            match sym::as_num(&sym::simplify(&value)) {
                Some(v) => dae.initial.push(Initial {
                    comp: ci,
                    expr: var,
                    value: v,
                }),
                None => return Err(format!("{}: a start value is not a constant", c.name)),
            }
        }
        if let Some(h) = built.hybrid {
            pending_hybrid.push((
                ci,
                crate::components::HybridDecl {
                    velocity: localize(&h.velocity, &mut dae)?,
                    force: localize(&h.force, &mut dae)?,
                    limit: localize(&h.limit, &mut dae)?,
                },
            ));
        }
        for ev in built.events {
            let condition = localize(&ev.condition, &mut dae)?;
            let mut resets = Vec::with_capacity(ev.resets.len());
            for (target, value) in &ev.resets {
                let Expr::Var(k) = localize(target, &mut dae)? else {
                    return Err(format!(
                        "{}: an event resets a port tied to ground (its value is always 0)",
                        c.name
                    ));
                };
                resets.push((k, localize(value, &mut dae)?));
            }
            pending_events.push(ModelEvent {
                comp: ci,
                condition,
                direction: ev.direction,
                resets,
                why: ev.why,
            });
        }
        for p in &c.params {
            dae.breakpoints.extend(p.breakpoints.iter().copied());
        }
        comp_unknowns.push(locals);
    }
    add_positions(
        m,
        &mut dae,
        &mut pending_eqs,
        &pending_hybrid,
        &pending_events,
        &kcl,
    );
    // Unknowns are observables too (looked up by (component, name): linear in the model).
    let declared: std::collections::BTreeSet<(usize, &'static str)> =
        dae.observables.iter().map(|o| (o.comp, o.name)).collect();
    for (ci, locals) in comp_unknowns.iter().enumerate() {
        for &(name, k) in locals {
            if !declared.contains(&(ci, name)) {
                dae.observables.push(Observable {
                    comp: ci,
                    name,
                    expr: Expr::Var(k),
                });
            }
        }
    }
    // The equations are reserved at their count (the guess above left over 40 % of their list
    // unused on the chain), and what the observables do not use of theirs is given back, before
    // the large lists of the equations are made.
    dae.observables.shrink_to_fit();
    dae.equations
        .reserve_exact(pending_eqs.len() + kcl.iter().filter(|t| !t.is_empty()).count());
    // Resolve dotted references (in parameters that accept model variables) everywhere.
    let lookup = dae.observables.clone();
    let resolve = |e: &Expr| resolve_refs(e, m, &lookup, 0);
    for (ci, eq) in pending_eqs {
        let lhs = sym::simplify(&resolve(&eq.lhs)?);
        let rhs = sym::simplify(&resolve(&eq.rhs)?);
        dae.equations.push(Equation {
            residual: sym::num(0.0),
            lhs,
            rhs,
            origin: EqOrigin::Component {
                comp: ci,
                why: eq.why,
            },
        });
    }
    for (n, terms) in kcl.into_iter().enumerate() {
        // A node no port uses has no law (its potential is unused; `check` warns about it).
        if terms.is_empty() {
            continue;
        }
        let mut sum = sym::num(0.0);
        for t in terms {
            sum = sym::add(sum, resolve(&t)?);
        }
        dae.equations.push(Equation {
            residual: sym::num(0.0),
            lhs: sum,
            rhs: sym::num(0.0),
            origin: EqOrigin::Node(n),
        });
    }
    for o in 0..dae.observables.len() {
        let e = sym::simplify(&resolve(&dae.observables[o].expr)?);
        dae.observables[o].expr = e;
    }
    for (comp, h) in pending_hybrid {
        dae.hybrid.push(Hybrid {
            comp,
            velocity: sym::simplify(&resolve(&h.velocity)?),
            force: sym::simplify(&resolve(&h.force)?),
            limit: sym::simplify(&resolve(&h.limit)?),
        });
    }
    for mut ev in pending_events {
        ev.condition = sym::simplify(&resolve(&ev.condition)?);
        for (_, value) in &mut ev.resets {
            *value = sym::simplify(&resolve(value)?);
        }
        dae.events.push(ev);
    }
    for i in 0..dae.initial.len() {
        let e = sym::simplify(&resolve(&dae.initial[i].expr)?);
        dae.initial[i].expr = e;
    }
    dae.breakpoints.retain(|t| t.is_finite());
    dae.breakpoints.sort_by(f64::total_cmp);
    dae.breakpoints.dedup();
    // The residuals last, in equation order, with nothing else allocated between them: the
    // structure stage walks them several times, and at 10^5 masses a walk is bound by memory
    // bandwidth, so trees packed together (not interleaved with each side's tree and the
    // temporaries of resolving them) are read faster.
    for eq in &mut dae.equations {
        eq.residual = sym::sub(eq.lhs.clone(), eq.rhs.clone());
    }
    Ok(dae)
}

/// The positions and angles the model reads (`body.x`, `rotor.phi`: in equations, parameter
/// values, outputs, measures, periodic angles), each made an unknown with `der(x) = v(p) -
/// v(n)` and its start value: only those read, so an unread position costs nothing.
fn add_positions(
    m: &Checked,
    dae: &mut Dae,
    pending_eqs: &mut Vec<(usize, crate::components::Equation)>,
    hybrid: &[(usize, crate::components::HybridDecl)],
    events: &[ModelEvent],
    kcl: &[Vec<Expr>],
) {
    use crate::components::position_of;
    let mut names: std::collections::BTreeSet<String> = std::collections::BTreeSet::new();
    let mut note = |e: &Expr| {
        e.visit_names(&mut |n| {
            if let Expr::Ref(r) = n {
                if r.ends_with(".x") || r.ends_with(".phi") {
                    names.insert(r.to_string());
                }
            }
        })
    };
    // References reach a component's equations and observables only through its values that
    // accept model variables, or a user kind's equations: a chain of 10^5 masses has none, and
    // walking all its trees cost 2.7 % of its `check`.
    let may_refer: Vec<bool> = m
        .components
        .iter()
        .map(|c| {
            c.kind.user.is_some() || c.params.iter().any(|p| matches!(p.value, PValue::Expr(_)))
        })
        .collect();
    for (ci, eq) in pending_eqs.iter() {
        if may_refer[*ci] {
            note(&eq.lhs);
            note(&eq.rhs);
        }
    }
    for o in &dae.observables {
        if may_refer[o.comp] {
            note(&o.expr);
        }
    }
    for (_, h) in hybrid {
        note(&h.velocity);
        note(&h.force);
        note(&h.limit);
    }
    for ev in events {
        note(&ev.condition);
        for (_, v) in &ev.resets {
            note(v);
        }
    }
    for terms in kcl {
        terms.iter().for_each(&mut note);
    }
    for a in &m.analyses {
        for (name, _, _) in &a.outputs {
            note(&Expr::reference(name.clone()));
        }
        for ms in &a.measures {
            note(&ms.expr);
        }
        if let Some(p) = &a.periodic {
            note(&p.angle);
        }
    }
    for name in names {
        let Some((comp, var)) = crate::validate::split_ref(&name, |n| m.component(n).is_some())
        else {
            continue;
        };
        let Some((ci, c)) = m.component(comp) else {
            continue;
        };
        let Some(def) = position_of(c.kind).filter(|d| d.name == var) else {
            continue;
        };
        let k = dae.variables.len();
        dae.variables.push(Variable {
            name: format!("{}.{}", c.name, def.name),
            origin: VarOrigin::Component {
                comp: ci,
                name: def.name,
            },
            dim: def.dim.resolve(|_| None),
            der: None,
            der_of: None,
        });
        let across = |port: &str| match c.node_of(port) {
            Some(NodeRef::Node(n)) => Expr::Var(n),
            _ => sym::num(0.0),
        };
        let d = dae.der_var(k);
        pending_eqs.push((
            ci,
            crate::components::Equation {
                lhs: Expr::Var(d),
                rhs: sym::sub(across("p"), across("n")),
                why: "position: der(x) = v(p) - v(n), the integral of the relative motion",
            },
        ));
        dae.observables.push(Observable {
            comp: ci,
            name: def.name,
            expr: Expr::Var(k),
        });
        let value = |p: &str| match c.param(p).map(|p| &p.value) {
            Some(PValue::Const(v)) => Some(*v),
            _ => None,
        };
        let start = value("x0").or_else(|| value("phi0")).or_else(|| {
            let preload = value("f0").or_else(|| value("tau0"))?;
            let k = value("k").filter(|k| *k != 0.0)?;
            Some(preload / k)
        });
        if let Some(v) = start {
            dae.initial.push(Initial {
                comp: ci,
                expr: Expr::Var(k),
                value: v,
            });
        }
    }
}

struct Built {
    unknowns: Vec<(&'static str, crate::components::DimSpec)>,
    equations: Vec<crate::components::Equation>,
    throughs: Vec<(&'static str, Expr)>,
    observables: Vec<(&'static str, Expr)>,
    initial: Vec<(Expr, Expr)>,
    hybrid: Option<crate::components::HybridDecl>,
    events: Vec<crate::components::ResetEvent>,
}

fn build_component(c: &Component) -> Built {
    let param = |name: &str| {
        c.param(name).map(|p| match &p.value {
            PValue::Const(v) => Expr::num(*v),
            PValue::Expr(e) => e.clone(),
        })
    };
    let connected = |port: &str| c.port_connected(port);
    c.with_instance(|inst| {
        let mut b = Builder::new(inst, &param, &connected);
        (c.kind.build)(&mut b);
        Built {
            unknowns: b.unknowns,
            equations: b.equations,
            throughs: b.throughs,
            observables: b.observables,
            initial: b.initial,
            hybrid: b.hybrid,
            events: b.events,
        }
    })
}

/// Maps a component's local unknowns, `Der`, and port markers to global variables.
fn localize_expr(
    e: &Expr,
    c: &Component,
    base: usize,
    locals: &[(&'static str, usize)],
    dae: &mut Dae,
) -> Result<Expr, String> {
    Ok(match e {
        Expr::Var(k) => {
            if *k >= locals.len() {
                return Err(format!("{}: unknown {k} out of range", c.name));
            }
            Expr::Var(base + k)
        }
        Expr::Der(k) => {
            if *k >= locals.len() {
                return Err(format!("{}: unknown {k} out of range", c.name));
            }
            Expr::Var(dae.der_var(base + k))
        }
        Expr::Ref(r) if !r.contains('.') => {
            let (port, derivative) = match r.strip_prefix("der:") {
                Some(p) => (p, true),
                None => (r.as_str(), false),
            };
            match c.node_of(port) {
                Some(NodeRef::Node(n)) => {
                    if derivative {
                        Expr::Var(dae.der_var(n))
                    } else {
                        Expr::Var(n)
                    }
                }
                _ => Expr::num(0.0),
            }
        }
        Expr::Name(n) if n.as_str() == "t" => Expr::Time,
        Expr::Neg(a) => Expr::Neg(Box::new(localize_expr(a, c, base, locals, dae)?)),
        Expr::Bin(op, ab) => {
            let [a, b] = &**ab;
            Expr::bin(
                *op,
                localize_expr(a, c, base, locals, dae)?,
                localize_expr(b, c, base, locals, dae)?,
            )
        }
        Expr::Call(f, args) => Expr::Call(
            *f,
            args.iter()
                .map(|a| localize_expr(a, c, base, locals, dae))
                .collect::<Result<_, _>>()?,
        ),
        other => other.clone(),
    })
}

/// Replaces `comp.var` references by the variable or the observable's expression.
fn resolve_refs(e: &Expr, m: &Checked, obs: &[Observable], depth: usize) -> Result<Expr, String> {
    if depth > 16 {
        return Err("references nest too deeply (a cycle of observables)".into());
    }
    Ok(match e {
        Expr::Ref(r) => {
            let Some((comp, var)) = crate::validate::split_ref(r, |n| m.component(n).is_some())
            else {
                return Err(format!("unresolved port marker `{r}`"));
            };
            let ci = m
                .component(comp)
                .map(|(i, _)| i)
                .ok_or_else(|| format!("unknown component `{comp}`"))?;
            let target = obs
                .iter()
                .find(|o| o.comp == ci && o.name == var)
                .ok_or_else(|| format!("`{r}` is not a variable of the model"))?;
            resolve_refs(&target.expr, m, obs, depth + 1)?
        }
        Expr::Neg(a) => Expr::Neg(Box::new(resolve_refs(a, m, obs, depth)?)),
        Expr::Bin(op, ab) => {
            let [a, b] = &**ab;
            Expr::bin(
                *op,
                resolve_refs(a, m, obs, depth)?,
                resolve_refs(b, m, obs, depth)?,
            )
        }
        Expr::Call(f, args) => Expr::Call(
            *f,
            args.iter()
                .map(|a| resolve_refs(a, m, obs, depth))
                .collect::<Result<_, _>>()?,
        ),
        other => other.clone(),
    })
}

//! Structure: from the flat DAE to an index-1 system IDA can solve, as Modelica tools do it.
//!
//! Contract: [`reduce`] runs, in this order (the order matters):
//! 1. alias elimination: `a = b` and `a = -b` equations (through-sums at two-port nodes, series
//!    elements) are removed with one of their variables; a variable that appears differentiated
//!    is kept over one that does not;
//! 2. a structural check (balance and a perfect matching with each variable and its derivative
//!    taken together), which names the over- and under-determined parts in the network's terms;
//! 3. Pantelides' algorithm: the equations that must be differentiated, and how often;
//! 4. dummy derivatives (Mattsson and Soederlind): for each differentiated set, the derivatives
//!    that become algebraic, preferring those whose coefficient is a nonzero constant (so a state
//!    whose coefficient can vanish, like the rotor speed behind `r*cos(angle)`, stays a state);
//! 5. the IDA layout: the unknown vector, the differential flags, each variable's [`Slot`], the
//!    residuals, and the Jacobian's pattern with its symbolic entries, computed once;
//! 6. block-lower-triangular order (Tarjan) of the index-1 system, for display and checks.
//!
//! It guarantees a square system whose derivative-and-algebraic Jacobian is structurally
//! nonsingular. It does not check numeric singularity (a pivot that vanishes at some state shows
//! up in the solver), and it does not pick states dynamically.

pub mod graph;

use crate::diagnostics::{Code, Diagnostic};
use crate::equations::symbolic::{self as sym, Wrt};
use crate::equations::tape::Slot;
use crate::equations::{Dae, EqOrigin, Equation, VarOrigin};
use crate::expr::Expr;
use crate::validate::Checked;
use graph::Adjacency;
use std::collections::BTreeMap;

/// A derivative chosen to be algebraic, with why.
#[derive(Clone, Debug)]
pub struct Dummy {
    pub var: usize,
    pub reason: String,
}

/// One nonzero of the Jacobian `dF/dy + cj*dF/dy'`. Compact (40 bytes), because a network of
/// 10^5 masses has about a million and the memory they take is most of this stage's cost.
#[derive(Clone, Debug)]
pub struct JacEntry {
    pub row: u32,
    pub col: u32,
    pub dy: Option<Partial>,
    pub dyp: Option<Partial>,
}

/// One part of a Jacobian entry: a constant, as most of a network's are, or an expression.
#[derive(Clone, Debug, PartialEq)]
pub enum Partial {
    Const(f64),
    Expr(Box<Expr>),
}

impl Partial {
    pub fn new(e: Expr) -> Partial {
        match sym::as_num(&e) {
            Some(v) => Partial::Const(v),
            None => Partial::Expr(Box::new(e)),
        }
    }

    /// The sum of two parts (two unknowns that share one slot of `y` or `y'`).
    fn plus(self, other: Partial) -> Partial {
        match (self, other) {
            (Partial::Const(a), Partial::Const(b)) => Partial::Const(a + b),
            (a, b) => Partial::new(sym::add(a.into_expr(), b.into_expr())),
        }
    }

    pub fn into_expr(self) -> Expr {
        match self {
            Partial::Const(v) => sym::num(v),
            Partial::Expr(e) => *e,
        }
    }
}

/// The block-lower-triangular order: block b solves rows `rows.of(b)` for unknowns
/// `cols.of(b)`. Compressed, because a large network has a block per row.
#[derive(Clone, Debug, Default)]
pub struct Blocks {
    rows: graph::Compressed,
    cols: graph::Compressed,
}

impl Blocks {
    pub fn len(&self) -> usize {
        self.rows.nodes()
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Each block's rows and unknowns, in solving order.
    pub fn iter(&self) -> impl Iterator<Item = (&[u32], &[u32])> {
        (0..self.len()).map(|b| (self.rows.of(b), self.cols.of(b)))
    }
}

impl<'a> IntoIterator for &'a Blocks {
    type Item = (&'a [u32], &'a [u32]);
    type IntoIter = Box<dyn Iterator<Item = (&'a [u32], &'a [u32])> + 'a>;
    fn into_iter(self) -> Self::IntoIter {
        Box::new(self.iter())
    }
}

#[derive(Clone, Debug)]
pub struct Reduced {
    /// The DAE with the variables and equations index reduction added.
    pub dae: Dae,
    /// Per variable: its replacement when alias elimination removed it.
    pub alias: Vec<Option<Expr>>,
    /// Equations removed as aliases.
    pub alias_equations: Vec<usize>,
    /// Equations Pantelides' algorithm added (each the derivative of another).
    pub differentiated: Vec<usize>,
    pub dummies: Vec<Dummy>,
    /// The equations of the final system, in order; row i of the residual is `equations[i]`.
    pub equations: Vec<usize>,
    /// The variable held in each entry of IDA's `y`.
    pub y_vars: Vec<usize>,
    pub differential: Vec<bool>,
    /// Where each variable lives (after aliases are substituted).
    pub slots: Vec<Slot>,
    pub residuals: Vec<Expr>,
    pub jacobian: Vec<JacEntry>,
    /// Blocks of rows (indices into `equations`) in solving order, each with the unknowns it
    /// determines (`y` indices; for a state, its derivative).
    pub blocks: Blocks,
}

impl Reduced {
    /// An expression over the original variables, with aliases substituted.
    pub fn substitute_aliases(&self, e: &Expr) -> Expr {
        sym::map_vars(e, &mut |k| match self.alias.get(k) {
            Some(Some(a)) => a.clone(),
            _ => Expr::Var(k),
        })
    }
    /// A copy with one more state per integrand: `der(q_k) = integrands[k]` (each measure's
    /// running integral, integrated by IDA under its error control). The integrands are over
    /// this system's variables; the new rows depend on nothing that depends on them.
    pub fn with_quadratures(&self, names: &[String], integrands: &[Expr]) -> Reduced {
        let mut r = self.clone();
        for (name, f) in names.iter().zip(integrands) {
            let f = self.substitute_aliases(f);
            let row = r.equations.len();
            let col = r.y_vars.len();
            let q = r.dae.variables.len();
            r.dae.variables.push(crate::equations::Variable {
                name: format!("integral of {name}"),
                origin: VarOrigin::Derivative(q),
                dim: None,
                der: None,
                der_of: None,
            });
            r.slots.push(Slot::Y(col));
            r.alias.push(None);
            // The derivative of q lives in y'(col); a stand-in variable names it.
            let dq = r.dae.variables.len();
            r.dae.variables.push(crate::equations::Variable {
                name: format!("der(integral of {name})"),
                origin: VarOrigin::Derivative(q),
                dim: None,
                der: None,
                der_of: Some(q),
            });
            r.dae.variables[q].der = Some(dq);
            r.slots.push(Slot::Yp(col));
            r.alias.push(None);
            let residual = sym::sub(Expr::Var(dq), f.clone());
            r.dae.equations.push(Equation {
                residual: residual.clone(),
                lhs: Expr::Var(dq),
                rhs: f.clone(),
                origin: EqOrigin::StateChain(q),
            });
            r.equations.push(r.dae.equations.len() - 1);
            r.y_vars.push(q);
            r.differential.push(true);
            r.residuals.push(residual.clone());
            r.jacobian.push(JacEntry {
                row: row as u32,
                col: col as u32,
                dy: None,
                dyp: Some(Partial::Const(1.0)),
            });
            let mut cols: BTreeMap<usize, (Option<Expr>, Option<Expr>)> = BTreeMap::new();
            let partials = sym::Derivatives::of(&f);
            for k in partials.vars() {
                let d = sym::neg(partials.wrt(Wrt::Var(k)));
                if sym::as_num(&d) == Some(0.0) {
                    continue;
                }
                match r.slots[k] {
                    Slot::Y(i) => {
                        let e = cols.entry(i).or_default();
                        e.0 = Some(match e.0.take() {
                            Some(p) => sym::add(p, d),
                            None => d,
                        });
                    }
                    Slot::Yp(i) => {
                        let e = cols.entry(i).or_default();
                        e.1 = Some(match e.1.take() {
                            Some(p) => sym::add(p, d),
                            None => d,
                        });
                    }
                    Slot::Const(_) => {}
                }
            }
            for (c, (dy, dyp)) in cols {
                r.jacobian.push(JacEntry {
                    row: row as u32,
                    col: c as u32,
                    dy: dy.map(Partial::new),
                    dyp: dyp.map(Partial::new),
                });
            }
        }
        r
    }

    pub fn states(&self) -> impl Iterator<Item = usize> + '_ {
        self.y_vars
            .iter()
            .zip(&self.differential)
            .filter(|(_, d)| **d)
            .map(|(v, _)| *v)
    }
}

/// Runs the passes. Errors are model mistakes, in the network's terms, located at a component.
/// Each variable's derivative links, read once from the variables into two compact arrays. The
/// passes below read them for every variable; at 10^5 masses a read of the variables themselves
/// (about 96 bytes each, 67 MB on the ladder) took about 10 ms, ten times the arrays' 8 bytes.
struct Links {
    der: Vec<u32>,
    der_of: Vec<u32>,
}

const NO_LINK: u32 = u32::MAX;

impl Links {
    /// The links, and whether each variable may be defined by an equation and eliminated (a
    /// component's algebraic unknown), from one read of the variables.
    fn new(dae: &Dae) -> (Links, Vec<bool>) {
        let mut links = Links {
            der: Vec::with_capacity(dae.variables.len()),
            der_of: Vec::with_capacity(dae.variables.len()),
        };
        links.sync(dae);
        let definable = dae
            .variables
            .iter()
            .zip(links.der.iter().zip(&links.der_of))
            .map(|(v, (&der, &der_of))| {
                der == NO_LINK
                    && der_of == NO_LINK
                    && matches!(v.origin, VarOrigin::Component { .. })
            })
            .collect();
        (links, definable)
    }

    /// Takes in the variables made since (derivatives and stand-ins are only ever appended,
    /// and a new derivative's link is the only link that changes on an older variable).
    fn sync(&mut self, dae: &Dae) {
        let link = |k: Option<usize>| k.map_or(NO_LINK, |k| k as u32);
        for v in &dae.variables[self.der.len()..] {
            self.der.push(link(v.der));
            self.der_of.push(link(v.der_of));
            if let Some(p) = v.der_of {
                self.der[p] = link(dae.variables[p].der);
            }
        }
    }

    fn der(&self, k: usize) -> Option<usize> {
        let d = self.der[k];
        (d != NO_LINK).then_some(d as usize)
    }

    fn der_of(&self, k: usize) -> Option<usize> {
        let d = self.der_of[k];
        (d != NO_LINK).then_some(d as usize)
    }
}

pub fn reduce(dae: Dae, m: &Checked) -> Result<Reduced, Vec<Diagnostic>> {
    reduce_timed(dae, m, &mut Vec::new())
}

/// [`reduce`], adding the time of each pass to `timings` (names start with `·`, as the
/// sub-stages of "structure").
pub fn reduce_timed(
    mut dae: Dae,
    m: &Checked,
    timings: &mut Vec<(&'static str, std::time::Duration)>,
) -> Result<Reduced, Vec<Diagnostic>> {
    let mut clock = std::time::Instant::now();
    let mut lap = |name: &'static str| {
        timings.push((name, clock.elapsed()));
        clock = std::time::Instant::now();
    };
    // Variables and equations are addressed in 32 bits below (links, the incidence lists and
    // matchings, and the solver's Jacobian).
    if dae.variables.len().max(dae.equations.len()) >= (u32::MAX / 4) as usize {
        return Err(vec![internal(format!(
            "{} unknowns in {} equations are more than this compiler addresses",
            dae.variables.len(),
            dae.equations.len()
        ))]);
    }
    let (mut links, definable) = Links::new(&dae);
    let (mut alias, mut alias_equations) = eliminate_aliases(&dae, &links);
    let sources: Vec<bool> = m.components.iter().map(|c| c.kind.is_source()).collect();
    // `has_alias`: whether each variable has a replacement, kept next to `alias` (16 bytes a
    // variable) for the passes that only ask that.
    let mut has_alias =
        eliminate_explicit(&dae, &sources, &definable, &mut alias, &mut alias_equations);
    let removed: Vec<bool> = {
        let mut r = vec![false; dae.equations.len()];
        for &e in &alias_equations {
            r[e] = true;
        }
        r
    };
    let subst = |e: &Expr| {
        sym::map_vars(e, &mut |k| match &alias[k] {
            Some(a) => a.clone(),
            None => Expr::Var(k),
        })
    };
    let mut active: Vec<usize> = (0..dae.equations.len()).filter(|&e| !removed[e]).collect();
    // Every kept residual is rebuilt, substituted, in equation order, and the originals are
    // freed only afterwards, so that the copies are laid out in order rather than over the holes
    // of freed trees: the later passes and the tape compiler walk them many times, and at 10^5
    // masses ordered trees made the tapes stage 0.39 -> 0.28 s (keeping the residuals that need
    // no substitution where they were, and rebuilding only the others, made the Jacobian pass
    // 40 -> 74 ms and the tapes 225 -> 295 ms on the ladder). The removed equations' residuals
    // are never read again.
    //
    // The variables of each equation are read once, from the copy just made while it is in
    // cache: the structural check, Pantelides and the Jacobian's size all need them.
    let mut originals = Vec::with_capacity(active.len());
    let mut inc = graph::Compressed::with_capacity(dae.equations.len(), 4 * dae.equations.len());
    let mut residual: Vec<Expr> = dae
        .equations
        .iter_mut()
        .zip(&removed)
        .map(|(e, &gone)| {
            if gone {
                inc.push([]);
                return sym::num(0.0);
            }
            let original = std::mem::replace(&mut e.residual, sym::num(0.0));
            let substituted = subst(&original);
            originals.push(original);
            push_vars(&mut inc, &substituted);
            substituted
        })
        .collect();
    // Freed on another core when there are many: at 10^5 masses, walking 2.8 million nodes to
    // free them took 16-20 ms of this stage, and nothing waits on the memory. A small model's
    // are freed here: waking a worker cost the clipper's whole compile more (about 20 us of
    // 145) than freeing its trees does.
    if originals.len() >= FREE_ELSEWHERE_FROM {
        rayon::spawn(move || drop(originals));
    } else {
        drop(originals);
    }
    check_structure(&dae, &links, &has_alias, &active, &inc, m)?;
    lap("· aliases and structural check");

    // ----- Pantelides -----
    let n0 = dae.equations.len();
    let mut eq_der: Vec<Option<usize>> = vec![None; n0];
    let mut eq_parent: Vec<Option<usize>> = vec![None; n0];
    // How many times each equation is a derivative of an original one.
    let mut eq_order: Vec<u32> = vec![0; n0];
    let mut assign: Vec<u32> = vec![graph::NONE; dae.variables.len()];
    let mut differentiated = Vec::new();
    let originals = active.clone();
    let limit = 4 * dae.variables.len() + 8;
    // Whether each variable is the highest derivative in use (no derivative, not an alias),
    // kept next to `assign` and updated where a derivative is made: read per incidence, the
    // variables themselves were a cache miss each at 10^5 masses.
    let mut highest: Vec<bool> = (0..dae.variables.len())
        .map(|v| links.der(v).is_none() && !has_alias[v])
        .collect();
    for &k in &originals {
        let mut i = k;
        let mut rounds = 0;
        loop {
            let (ok, vcol, ecol) = pantelides_augment(i, &inc, &highest, &mut assign);
            if ok {
                break;
            }
            rounds += 1;
            if rounds > limit {
                return Err(vec![internal(format!(
                    "index reduction did not terminate at `{}`",
                    dae.describe_origin(&dae.equations[k].origin)
                ))]);
            }
            for &j in &vcol {
                let d = dae.der_var(j);
                if assign.len() <= d {
                    assign.resize(d + 1, graph::NONE);
                }
                highest[j] = false;
                highest.resize(dae.variables.len(), true);
            }
            for &l in &ecol {
                let mut new_var = |v: usize| {
                    let d = dae.der_var(v);
                    if assign.len() <= d {
                        assign.resize(d + 1, graph::NONE);
                    }
                    highest[v] = false;
                    highest.resize(dae.variables.len(), true);
                    d
                };
                let order = eq_order[l] + 1;
                if order > MAX_DIFFERENTIATIONS {
                    return Err(vec![too_many_differentiations(&dae, l, order)]);
                }
                let d = sym::time_derivative(&residual[l], &mut new_var);
                let origin = EqOrigin::Differentiated(l);
                dae.equations.push(Equation {
                    residual: d.clone(),
                    lhs: d.clone(),
                    rhs: sym::num(0.0),
                    origin,
                });
                let id = dae.equations.len() - 1;
                push_vars(&mut inc, &d);
                residual.push(d);
                eq_der.push(None);
                eq_parent.push(Some(l));
                eq_order.push(order);
                eq_der[l] = Some(id);
                differentiated.push(id);
                active.push(id);
            }
            let mut moved: Vec<(usize, usize)> = Vec::new();
            for &j in &vcol {
                if let (Some(d), Some(e)) = (dae.variables[j].der, graph::some(assign[j])) {
                    if let Some(ed) = eq_der[e] {
                        moved.push((d, ed));
                    }
                }
            }
            for (d, ed) in moved {
                assign[d] = ed as u32;
            }
            i = match eq_der[i] {
                Some(d) => d,
                None => {
                    return Err(vec![internal(
                        "a colored equation was not differentiated".into(),
                    )])
                }
            };
        }
    }
    alias.resize(dae.variables.len(), None);
    has_alias.resize(dae.variables.len(), false);
    links.sync(&dae);
    lap("· matching and Pantelides");

    // ----- dummy derivatives -----
    let level = |mut e: usize| {
        let mut l = 0;
        while let Some(p) = eq_parent[e] {
            e = p;
            l += 1;
        }
        l
    };
    let with_initial: Vec<bool> = {
        let mut w = vec![false; dae.variables.len()];
        for ini in &dae.initial {
            for k in sym::vars_of(&ini.expr) {
                if let Some(Some(a)) = alias.get(k) {
                    for r in sym::vars_of(a) {
                        w[r] = true;
                    }
                } else {
                    w[k] = true;
                }
            }
        }
        w
    };
    let mut dummy_flag = vec![false; dae.variables.len()];
    let mut dummies = Vec::new();
    let mut rows: Vec<usize> = active
        .iter()
        .copied()
        .filter(|&e| eq_der[e].is_none() && level(e) >= 1)
        .collect();
    let mut candidates: Option<Vec<usize>> = None;
    while !rows.is_empty() {
        let cand: Vec<usize> = match &candidates {
            None => {
                let mut c: Vec<usize> = rows
                    .iter()
                    .flat_map(|&r| inc.of(r).iter().map(|&v| v as usize))
                    .filter(|&v| {
                        dae.variables[v].der.is_none() && dae.variables[v].der_of.is_some()
                    })
                    .collect();
                c.sort_unstable();
                c.dedup();
                c
            }
            Some(c) => c.clone(),
        };
        let chosen = select_dummies(&rows, &cand, &residual, &with_initial, &dae);
        let Some(chosen) = chosen else {
            return Err(vec![internal(
                "no set of dummy derivatives makes the differentiated equations solvable".into(),
            )]);
        };
        for (v, reason) in &chosen {
            dummy_flag[*v] = true;
            dummies.push(Dummy {
                var: *v,
                reason: reason.clone(),
            });
        }
        // One level down: the same equations differentiated once less, and the variables whose
        // derivatives were just chosen.
        rows = rows
            .iter()
            .filter_map(|&r| eq_parent[r])
            .filter(|&p| level(p) >= 1)
            .collect();
        let next: Vec<usize> = chosen
            .iter()
            .filter_map(|(v, _)| dae.variables[*v].der_of)
            .filter(|&v| dae.variables[v].der_of.is_some())
            .collect();
        candidates = Some(next);
    }

    lap("· dummy derivatives");

    // ----- IDA layout -----
    let nvars = dae.variables.len();
    let mut slots = vec![Slot::Const(0.0); nvars];
    let mut y_vars = Vec::new();
    let mut differential = Vec::new();
    let true_derivative: Vec<bool> = (0..nvars)
        .map(|k| links.der_of(k).is_some() && !dummy_flag[k] && !has_alias[k])
        .collect();
    let is_true_derivative = |k: usize| true_derivative[k];
    let mut y_index = vec![usize::MAX; nvars];
    for k in 0..nvars {
        if has_alias[k] {
            continue;
        }
        let has_state_der = links.der(k).is_some_and(is_true_derivative);
        if is_true_derivative(k) && !has_state_der {
            continue;
        }
        y_index[k] = y_vars.len();
        slots[k] = Slot::Y(y_vars.len());
        y_vars.push(k);
        differential.push(has_state_der);
    }
    let mut chain_eqs = Vec::new();
    for k in 0..nvars {
        if !is_true_derivative(k) {
            continue;
        }
        let Some(u) = links.der_of(k) else {
            continue;
        };
        let yu = y_index[u];
        if y_index[k] == usize::MAX {
            slots[k] = Slot::Yp(yu);
        } else {
            // k is itself a state: a stand-in for der(u) lives in y' and equals k.
            let stand_in = dae.variables.len();
            dae.variables.push(crate::equations::Variable {
                name: format!("der({})", dae.variables[u].name),
                origin: VarOrigin::Derivative(u),
                dim: dae.variables[k].dim,
                der: None,
                der_of: None,
            });
            slots.push(Slot::Yp(yu));
            alias.push(None);
            has_alias.push(false);
            dummy_flag.push(false);
            let r = sym::sub(Expr::Var(stand_in), Expr::Var(k));
            dae.equations.push(Equation {
                residual: r.clone(),
                lhs: Expr::Var(stand_in),
                rhs: Expr::Var(k),
                origin: EqOrigin::StateChain(u),
            });
            residual.push(r);
            chain_eqs.push(dae.equations.len() - 1);
        }
    }
    let mut equations = active.clone();
    equations.extend(chain_eqs);
    if equations.len() != y_vars.len() {
        return Err(vec![internal(format!(
            "the reduced system has {} equations for {} unknowns",
            equations.len(),
            y_vars.len()
        ))]);
    }
    lap("· IDA layout");
    // Moved, not copied: each equation appears once, and the substituted forms of the others
    // are not needed past this point (at 10^5 masses the copy was most of this pass).
    let residuals: Vec<Expr> = equations
        .iter()
        .map(|&e| std::mem::replace(&mut residual[e], sym::num(0.0)))
        .collect();
    drop(residual);
    // Row by row, each row's entries sorted by column: the pattern comes out in (row, col)
    // order. A residual linear in the unknowns (most of a network's) has its coefficients read
    // off its linear form instead of differentiated once per unknown.
    if y_vars.len() > u32::MAX as usize / 2 {
        return Err(vec![internal(format!(
            "{} unknowns are more than this solver addresses",
            y_vars.len()
        ))]);
    }
    // Reserved at its bound, the variables each row mentions (a state chain's row: two), so
    // that the list is written once into memory of its final size rather than grown and copied.
    let bound: usize = equations
        .iter()
        .map(|&e| if e < inc.nodes() { inc.of(e).len() } else { 2 })
        .sum();
    let mut jacobian: Vec<JacEntry> = Vec::with_capacity(bound);
    let mut row_entries: Vec<(u32, bool, Partial)> = Vec::new();
    let mut terms: Vec<(usize, f64)> = Vec::new();
    for (row, r) in residuals.iter().enumerate() {
        let row = row as u32;
        row_entries.clear();
        let mut push = |k: usize, d: Partial| match slots[k] {
            Slot::Y(i) => row_entries.push((i as u32, false, d)),
            Slot::Yp(i) => row_entries.push((i as u32, true, d)),
            Slot::Const(_) => {}
        };
        match sym::linear_form_into(r, &mut terms) {
            Some(_) => {
                for &(k, c) in &terms {
                    push(k, Partial::Const(c));
                }
            }
            None => {
                let partials = sym::Derivatives::of(r);
                for k in partials.vars() {
                    let d = partials.wrt(Wrt::Var(k));
                    if sym::as_num(&d) != Some(0.0) {
                        push(k, Partial::new(d));
                    }
                }
            }
        }
        // Stable: two unknowns in one slot add up in the order of their variables.
        row_entries.sort_by_key(|e| e.0);
        for (col, wrt_derivative, d) in row_entries.drain(..) {
            if !matches!(jacobian.last(), Some(last) if last.row == row && last.col == col) {
                jacobian.push(JacEntry {
                    row,
                    col,
                    dy: None,
                    dyp: None,
                });
            }
            let at = jacobian.len() - 1;
            let entry = &mut jacobian[at];
            let part = if wrt_derivative {
                &mut entry.dyp
            } else {
                &mut entry.dy
            };
            *part = Some(match part.take() {
                Some(prev) => prev.plus(d),
                None => d,
            });
        }
    }
    lap("· Jacobian (symbolic)");

    // ----- BLT of the index-1 system -----
    let n = y_vars.len();
    // The entries come row by row: each row's list is the run of its entries.
    let mut blt_rows = graph::Compressed::with_capacity(n, jacobian.len());
    let mut entries = jacobian.iter().peekable();
    for row in 0..n as u32 {
        blt_rows.push(std::iter::from_fn(|| {
            while let Some(j) = entries.next_if(|j| j.row == row) {
                let col = j.col as usize;
                let solved_for = if differential[col] {
                    j.dyp.is_some()
                } else {
                    j.dy.is_some()
                };
                if solved_for {
                    return Some(col);
                }
            }
            None
        }));
    }
    let (row_of_col, col_of_row) = graph::max_matching(&blt_rows, n);
    if let Some(r) = col_of_row.iter().position(|&c| c == graph::NONE) {
        return Err(vec![internal(format!(
            "after index reduction `{}` determines no unknown",
            dae.describe_origin(&dae.equations[equations[r]].origin)
        ))]);
    }
    let mut succ = graph::Compressed::with_capacity(n, jacobian.len());
    for r in 0..n {
        let needs = blt_rows
            .of(r)
            .iter()
            .filter_map(|&c| graph::some(row_of_col[c as usize]));
        succ.push(needs.filter(|&s| s != r));
    }
    let rows = graph::tarjan(&succ);
    let mut cols = graph::Compressed::with_capacity(rows.nodes(), n);
    for b in 0..rows.nodes() {
        cols.push(
            rows.of(b)
                .iter()
                .filter_map(|&r| graph::some(col_of_row[r as usize])),
        );
    }
    let blocks = Blocks { rows, cols };
    if let Some(d) =
        singular_constant_block(&blocks, &jacobian, &differential, &equations, &y_vars, &dae)
    {
        return Err(vec![d]);
    }
    lap("· BLT");

    Ok(Reduced {
        dae,
        alias,
        alias_equations,
        differentiated,
        dummies,
        equations,
        y_vars,
        differential,
        slots,
        residuals,
        jacobian,
        blocks,
    })
}

/// Blocks up to this size whose coefficients are all constant are checked for rank: dense
/// elimination, at most 64^3/3 operations a block.
const RANK_CHECKED_UP_TO: usize = 64;

/// A block whose coefficients (for the unknowns it solves: `y'` of a differential column, `y`
/// of an algebraic one) are all constant and linearly dependent: structurally it determines its
/// unknowns, numerically it cannot, and IDA fails at its first step after a million tries (the
/// fuzzer's RC network with two open ends: two capacitors in series whose current is zero at
/// both ends). Row-scaled elimination with partial pivoting; a pivot under 1e-10 of its row's
/// largest coefficient is a zero.
fn singular_constant_block(
    blocks: &Blocks,
    jacobian: &[JacEntry],
    differential: &[bool],
    equations: &[usize],
    y_vars: &[usize],
    dae: &Dae,
) -> Option<Diagnostic> {
    let n = differential.len();
    let mut row_start = vec![0usize; n + 1];
    for j in jacobian {
        row_start[j.row as usize + 1] += 1;
    }
    for r in 0..n {
        row_start[r + 1] += row_start[r];
    }
    let mut at = vec![usize::MAX; n];
    for b in 0..blocks.len() {
        let (rows, cols) = (blocks.rows.of(b), blocks.cols.of(b));
        let m = cols.len();
        if m == 0 || m > RANK_CHECKED_UP_TO || rows.len() != m {
            continue;
        }
        for (i, &c) in cols.iter().enumerate() {
            at[c as usize] = i;
        }
        let mut a = vec![0.0f64; m * m];
        let mut constant = true;
        'rows: for (i, &r) in rows.iter().enumerate() {
            for j in &jacobian[row_start[r as usize]..row_start[r as usize + 1]] {
                let col = j.col as usize;
                let Some(&k) = at.get(col).filter(|&&k| k != usize::MAX) else {
                    continue;
                };
                let part = if differential[col] { &j.dyp } else { &j.dy };
                match part {
                    Some(Partial::Const(v)) => a[i * m + k] += v,
                    Some(Partial::Expr(_)) => {
                        constant = false;
                        break 'rows;
                    }
                    None => {}
                }
            }
        }
        for &c in cols {
            at[c as usize] = usize::MAX;
        }
        if !constant || full_rank(&mut a, m) {
            continue;
        }
        let name = |c: u32| {
            let v = &dae.variables[y_vars[c as usize]].name;
            if differential[c as usize] {
                format!("der({v})")
            } else {
                v.clone()
            }
        };
        let unknowns: Vec<String> = cols.iter().map(|&c| format!("`{}`", name(c))).collect();
        let origins: Vec<String> = rows
            .iter()
            .map(|&r| {
                format!(
                    "`{}`",
                    dae.describe_origin(&dae.equations[equations[r as usize]].origin)
                )
            })
            .collect();
        return Some(
            Diagnostic::error(
                Code::StructurallySingular,
                format!(
                    "the equations {} cannot determine {}: their coefficients are constant and linearly dependent",
                    origins.join(", "),
                    unknowns.join(", ")
                ),
            )
            .with_note("the network fixes only a combination of these unknowns: typically storage elements in series whose current (force) is held at zero, or sources that fix the same value twice")
            .help("look for open ends (W302) and elements in series with nothing to carry their through value"),
        );
    }
    None
}

/// Whether the m x m matrix `a` (row-major, overwritten) has full rank.
fn full_rank(a: &mut [f64], m: usize) -> bool {
    for i in 0..m {
        let scale = a[i * m..(i + 1) * m]
            .iter()
            .fold(0.0f64, |s, x| s.max(x.abs()));
        // A zero row, or one with a NaN or an infinity, has no rank to speak of.
        if scale == 0.0 || !scale.is_finite() {
            return false;
        }
        a[i * m..(i + 1) * m].iter_mut().for_each(|x| *x /= scale);
    }
    for k in 0..m {
        let p = (k..m)
            .max_by(|&x, &y| a[x * m + k].abs().total_cmp(&a[y * m + k].abs()))
            .unwrap_or(k);
        let pivot = a[p * m + k].abs();
        if pivot <= 1e-10 || pivot.is_nan() {
            return false;
        }
        if p != k {
            for c in 0..m {
                a.swap(k * m + c, p * m + c);
            }
        }
        for r in k + 1..m {
            let f = a[r * m + k] / a[k * m + k];
            if f != 0.0 {
                for c in k..m {
                    a[r * m + c] -= f * a[k * m + c];
                }
            }
        }
    }
    true
}

/// Appends the variables of `e`, sorted and each once, as the next list of `inc`.
fn push_vars(inc: &mut graph::Compressed, e: &Expr) {
    inc.push_sorted_with(|out| sym::visit_vars(e, &mut |k| out.push(k as u32)));
}

/// The most times index reduction differentiates one equation. A lumped network's constraints
/// need at most three (positions, then velocities, then accelerations); the fuzzer found a
/// model (a free shaft between a spring and an inertia, behind a friction with no force) that
/// passed the structural check and whose equations were differentiated without end, each
/// derivative larger than the last: it hung `bondsim check`.
const MAX_DIFFERENTIATIONS: u32 = 6;

fn too_many_differentiations(dae: &Dae, l: usize, order: u32) -> Diagnostic {
    let mut root = l;
    while let EqOrigin::Differentiated(parent) = dae.equations[root].origin {
        root = parent;
    }
    Diagnostic::error(
        Code::StructurallySingular,
        format!(
            "index reduction would differentiate `{}` {order} times: a network needs at most {MAX_DIFFERENTIATIONS}",
            dae.describe_origin(&dae.equations[root].origin)
        ),
    )
    .with_note("part of the network is not determined: a node whose speed only appears as a difference, or elements that carry no force between parts that need one")
    .help("look for a node that nothing ties to the ground or to a mass (W301, W302 and the other warnings point there)")
}

fn internal(msg: String) -> Diagnostic {
    Diagnostic::error(Code::StructurallySingular, format!("index reduction failed: {msg}"))
        .help("this is a bondsim bug when the model passes `bondsim check`; please report it with the model")
}

/// Alias elimination over the equations in order. Returns each variable's replacement and the
/// removed equations.
fn eliminate_aliases(dae: &Dae, links: &Links) -> (Vec<Option<Expr>>, Vec<usize>) {
    let n = dae.variables.len();
    // Union-find with a sign: parent[k] = (sign, p) means x_k = sign * x_p.
    let mut parent: Vec<(f64, usize)> = (0..n).map(|k| (1.0, k)).collect();
    fn find(parent: &mut [(f64, usize)], k: usize) -> (f64, usize) {
        let (mut s, mut r) = parent[k];
        while parent[r].1 != r {
            s *= parent[r].0;
            r = parent[r].1;
        }
        parent[k] = (s, r);
        (s, r)
    }
    let mut removed = Vec::new();
    let mut used = vec![false; n];
    let mut merged: Vec<(usize, f64)> = Vec::new();
    for (e, eq) in dae.equations.iter().enumerate() {
        // Marked here, while the tree is in cache (a pass of its own re-read every tree).
        sym::visit_vars(&eq.residual, &mut |k| used[k] = true);
        let Some(c0) = sym::linear_form_into(&eq.residual, &mut merged) else {
            continue;
        };
        if c0 != 0.0 {
            continue;
        }
        // The coefficients per representative, in representative order, each summed in the
        // order its terms come (a stable sort, then runs added up: a node with thousands of
        // branches costs k log k, not k^2).
        for term in merged.iter_mut() {
            let (s, r) = find(&mut parent, term.0);
            *term = (r, term.1 * s);
        }
        merged.sort_by_key(|&(r, _)| r);
        merged.dedup_by(|later, kept| {
            let same = later.0 == kept.0;
            if same {
                kept.1 += later.1;
            }
            same
        });
        merged.retain(|&(_, c)| c != 0.0);
        let [(a, ca), (b, cb)] = merged[..] else {
            continue;
        };
        if ca.abs() != cb.abs() {
            continue;
        }
        if links.der_of(a).is_some() || links.der_of(b).is_some() {
            continue;
        }
        // b = s*a
        let s = -ca / cb;
        let (keep, drop) = match (links.der(a).is_some(), links.der(b).is_some()) {
            (false, true) => (b, a),
            _ => (a, b),
        };
        parent[drop] = (s, keep);
        if let (Some(dd), Some(dk)) = (links.der(drop), links.der(keep)) {
            parent[dd] = (s, dk);
        }
        removed.push(e);
    }
    let alias = (0..n)
        .map(|k| {
            let (s, r) = find(&mut parent, k);
            if !used[k] && links.der_of(k).is_none() && links.der(k).is_none() {
                // In no equation at all (a node no port uses): nothing to solve for.
                Some(sym::num(0.0))
            } else if r == k {
                None
            } else if s == 1.0 {
                Some(Expr::Var(r))
            } else {
                Some(sym::neg(Expr::Var(r)))
            }
        })
        .collect();
    (alias, removed)
}

/// From how many residuals the structure stage frees them on another core rather than in place:
/// about where freeing costs what waking a worker does (2 000 take about 50 us to free, and a
/// wake-up about 20 us).
const FREE_ELSEWHERE_FROM: usize = 1_000;

/// Expressions larger than this are not substituted (the residual would grow without bound).
const SUBSTITUTION_LIMIT: usize = 120;

fn expr_size(e: &Expr) -> usize {
    match e {
        Expr::Neg(a) => 1 + expr_size(a),
        Expr::Bin(_, ab) => {
            let [a, b] = &**ab;
            1 + expr_size(a) + expr_size(b)
        }
        Expr::Call(_, args) => 1 + args.iter().map(expr_size).sum::<usize>(),
        // Substituted, a shared subtree stays shared: it does not grow the residual.
        _ => 1,
    }
}

/// Explicit substitution ("tearing" of the trivial kind): an equation in which a component's
/// algebraic unknown appears exactly once, with a constant nonzero coefficient, defines it
/// (`damper.f = c*(v(a) - v(b))`, `cutter.f = m*der(v(cut))`); the unknown is replaced by that
/// expression everywhere and the equation removed. Node potentials and variables that appear
/// differentiated are kept, and so are the sources' equations (the inputs). Deterministic:
/// equations in order, candidates in variable order.
fn eliminate_explicit(
    dae: &Dae,
    sources: &[bool],
    definable: &[bool],
    alias: &mut [Option<Expr>],
    removed: &mut Vec<usize>,
) -> Vec<bool> {
    let mut is_removed = vec![false; dae.equations.len()];
    // The equation that defines each variable replaced here (usize::MAX: none).
    let mut defined_by = vec![usize::MAX; alias.len()];
    for &e in removed.iter() {
        is_removed[e] = true;
    }
    // Replacements may mention variables eliminated later; `resolve` follows them (memoized by
    // writing the resolved form back). A replacement already resolved (no replaced variable in
    // it, and in the constructors' form) would be rebuilt unchanged: it is copied as it is.
    fn resolve(e: &Expr, alias: &mut [Option<Expr>], depth: usize) -> Expr {
        sym::map_vars(e, &mut |k| {
            let Some(a) = &alias[k] else {
                return Expr::Var(k);
            };
            if depth >= 64 || is_resolved(a, alias) {
                return a.clone();
            }
            let a = a.clone();
            let r = resolve(&a, alias, depth + 1);
            alias[k] = Some(r.clone());
            r
        })
    }
    fn is_resolved(e: &Expr, alias: &[Option<Expr>]) -> bool {
        let mut clean = true;
        sym::visit_vars(e, &mut |k| clean &= alias[k].is_none());
        clean && sym::is_simplified(e)
    }
    // Per variable, read once in order rather than per mention: whether it may be defined by an
    // equation (`definable`, a component's algebraic unknown), and whether it has a replacement
    // yet (kept with `alias`, and returned). At 10^5 masses, looking these up in the variables
    // and the replacements themselves was a cache miss per mention.
    let mut has_alias: Vec<bool> = alias.iter().map(Option::is_some).collect();
    let mut mentioned = Vec::new();
    for (e, eq) in dae.equations.iter().enumerate() {
        if is_removed[e] {
            continue;
        }
        // A source's equation is the model's input: it stays, so that it can be driven
        // (frequency responses) and read.
        if matches!(eq.origin, EqOrigin::Component { comp, .. } if sources.get(comp).copied().unwrap_or(false))
        {
            continue;
        }
        // Resolved only when it mentions an eliminated variable (a copy of every residual was
        // most of this pass at 10^5 masses).
        let mut aliased = false;
        mentioned.clear();
        sym::visit_vars(&eq.residual, &mut |k| {
            aliased |= has_alias[k];
            mentioned.push(k);
        });
        let resolved;
        let res = if aliased {
            resolved = resolve(&eq.residual, alias, 0);
            mentioned.clear();
            sym::visit_vars(&resolved, &mut |k| mentioned.push(k));
            &resolved
        } else {
            &eq.residual
        };
        // Each variable with the number of times it appears, in variable order.
        mentioned.sort_unstable();
        let counts = mentioned
            .chunk_by(|a, b| a == b)
            .map(|run| (run[0], run.len()));
        let candidate = counts.into_iter().find_map(|(k, c)| {
            let eligible = c == 1 && !has_alias[k] && definable[k];
            if !eligible {
                return None;
            }
            let coef = sym::as_num(&sym::diff(res, Wrt::Var(k)))?;
            (coef != 0.0 && coef.is_finite()).then_some((k, coef))
        });
        let Some((x, coef)) = candidate else { continue };
        // res = coef*x + rest  =>  x = -rest/coef
        let rest = sym::map_vars(res, &mut |k| {
            if k == x {
                sym::num(0.0)
            } else {
                Expr::Var(k)
            }
        });
        let replacement = sym::div(sym::neg(rest), sym::num(coef));
        if expr_size(&replacement) > SUBSTITUTION_LIMIT {
            continue;
        }
        alias[x] = Some(replacement);
        has_alias[x] = true;
        is_removed[e] = true;
        defined_by[x] = e;
        removed.push(e);
    }
    let kept = resolve_all(alias, &defined_by);
    if !kept.is_empty() {
        for &x in &kept {
            has_alias[x] = false;
            is_removed[defined_by[x]] = false;
        }
        removed.retain(|&e| is_removed[e]);
    }
    removed.sort_unstable();
    has_alias
}

/// Every replacement in terms of the remaining variables only, each resolved once, after the
/// replacements it mentions: depth first, on an explicit stack. They form a DAG (a replacement
/// mentions only variables not replaced when it was made; one seen again while open is left
/// as it is). A replacement whose resolved form would be longer than [`SUBSTITUTION_LIMIT`]
/// written out is undone: its variable stays an unknown with the equation that defined it
/// (`defined_by`), and the variables it returns are those. A gear train's torques, each in
/// terms of the next, resolved to chains as long as the train (quadratic: 2000 inertias took
/// 2.1 s and 850 MB), and as one dense residual they made the Jacobian quadratic too; cut
/// into pieces of the limit's length the system stays sparse.
fn resolve_all(alias: &mut [Option<Expr>], defined_by: &[usize]) -> Vec<usize> {
    let mut kept = Vec::new();
    const NEW: u8 = 0;
    const OPEN: u8 = 1;
    const RESOLVED: u8 = 2;
    let mut state = vec![NEW; alias.len()];
    let mut stack = Vec::new();
    for root in 0..alias.len() {
        if alias[root].is_none() || state[root] == RESOLVED {
            continue;
        }
        stack.push(root);
        while let Some(&k) = stack.last() {
            state[k] = OPEN;
            let Some(a) = &alias[k] else {
                stack.pop();
                continue;
            };
            let (mut next, mut replaced) = (None, false);
            sym::visit_vars(a, &mut |j| {
                if alias[j].is_some() {
                    replaced = true;
                    if state[j] == NEW && next.is_none() {
                        next = Some(j);
                    }
                }
            });
            if let Some(j) = next {
                stack.push(j);
                continue;
            }
            stack.pop();
            state[k] = RESOLVED;
            // One that mentions no replaced variable is final as it is (in the constructors'
            // form already).
            if !replaced {
                continue;
            }
            let a = alias[k].take().unwrap_or_else(|| sym::num(0.0));
            let r = sym::simplify(&sym::map_vars(&a, &mut |j| match (&alias[j], state[j]) {
                (Some(b), RESOLVED) => b.clone(),
                _ => Expr::Var(j),
            }));
            let undo = defined_by[k] != usize::MAX
                && sym::written_size_up_to(&r, SUBSTITUTION_LIMIT + 1) > SUBSTITUTION_LIMIT;
            if undo {
                kept.push(k);
            } else {
                alias[k] = Some(r);
            }
        }
    }
    kept
}

/// Structural regularity: every equation can be matched to a distinct variable, a variable and
/// its derivative counting as one. Pantelides' algorithm terminates exactly when this holds.
fn check_structure(
    dae: &Dae,
    links: &Links,
    has_alias: &[bool],
    active: &[usize],
    inc: &graph::Compressed,
    m: &Checked,
) -> Result<(), Vec<Diagnostic>> {
    let base = |mut k: usize| {
        while let Some(p) = links.der_of(k) {
            k = p;
        }
        k
    };
    let cols: Vec<usize> = (0..dae.variables.len())
        .filter(|&k| !has_alias[k] && links.der_of(k).is_none())
        .collect();
    let mut col_index = vec![usize::MAX; dae.variables.len()];
    for (i, &k) in cols.iter().enumerate() {
        col_index[k] = i;
    }
    // Each variable's column is that of the variable it is a derivative of, at any depth: found
    // once per variable, in order (per incidence, the walk was a cache miss each at 10^5
    // masses). A derivative usually comes after its variable, whose column is then known.
    let mut base_col = vec![usize::MAX; dae.variables.len()];
    for k in 0..dae.variables.len() {
        base_col[k] = match links.der_of(k) {
            None => col_index[k],
            Some(p) if p < k => base_col[p],
            Some(_) => col_index[base(k)],
        };
    }
    let mut rows = graph::Compressed::with_capacity(active.len(), 4 * active.len());
    for &e in active {
        rows.push(
            inc.of(e)
                .iter()
                .map(|&k| base_col[k as usize])
                .filter(|&c| c != usize::MAX),
        );
        rows.sort_last();
    }
    let (row_of_col, col_of_row) = graph::max_matching(&rows, cols.len());
    let unmatched_rows: Vec<usize> = (0..rows.nodes())
        .filter(|&r| col_of_row[r] == graph::NONE)
        .collect();
    let unmatched_cols: Vec<usize> = (0..cols.len())
        .filter(|&c| row_of_col[c] == graph::NONE)
        .collect();
    if unmatched_rows.is_empty() && unmatched_cols.is_empty() {
        return Ok(());
    }
    let mut diags = Vec::new();
    let mut col_rows: Vec<Vec<u32>> = vec![Vec::new(); cols.len()];
    for r in 0..rows.nodes() {
        for &c in rows.of(r) {
            col_rows[c as usize].push(r as u32);
        }
    }
    // Over-determined part: alternating paths from unmatched equations (equation -> its
    // variables -> the equations they are matched to); under-determined: from unmatched
    // variables the other way round.
    if !unmatched_rows.is_empty() {
        let (seen_r, seen_c) = alternating_reach(&unmatched_rows, &rows, &row_of_col, cols.len());
        let eqs: Vec<usize> = (0..rows.nodes())
            .filter(|&r| seen_r[r])
            .map(|r| active[r])
            .collect();
        let vars: Vec<usize> = (0..cols.len())
            .filter(|&c| seen_c[c])
            .map(|c| cols[c])
            .collect();
        diags.push(singular_diagnostic(dae, m, &eqs, &vars, true));
    }
    if !unmatched_cols.is_empty() {
        let (seen_c, seen_r) =
            alternating_reach(&unmatched_cols, &col_rows, &col_of_row, rows.nodes());
        let eqs: Vec<usize> = (0..rows.nodes())
            .filter(|&r| seen_r[r])
            .map(|r| active[r])
            .collect();
        let vars: Vec<usize> = (0..cols.len())
            .filter(|&c| seen_c[c])
            .map(|c| cols[c])
            .collect();
        let mut d = singular_diagnostic(dae, m, &eqs, &vars, false);
        if !unmatched_rows.is_empty() {
            d = d.help("this is the other side of the over-determination above: removing the extra constraint gives these unknowns their equation back");
        }
        diags.push(d);
    }
    Err(diags)
}

/// From `starts` (one side of a bipartite graph), alternate: a node to its neighbours
/// (`adjacent`), a neighbour to the node it is matched to (`matched_of`). Returns which nodes of
/// each side were reached (starts' side, other side).
fn alternating_reach<A: Adjacency + ?Sized>(
    starts: &[usize],
    adjacent: &A,
    matched_of: &[u32],
    other_len: usize,
) -> (Vec<bool>, Vec<bool>) {
    let mut seen = vec![false; adjacent.nodes()];
    let mut seen_other = vec![false; other_len];
    let mut queue: Vec<usize> = starts.to_vec();
    for &s in starts {
        seen[s] = true;
    }
    while let Some(a) = queue.pop() {
        for &b in adjacent.of(a) {
            let b = b as usize;
            if !seen_other[b] {
                seen_other[b] = true;
                if let Some(a2) = graph::some(matched_of[b]) {
                    if !seen[a2] {
                        seen[a2] = true;
                        queue.push(a2);
                    }
                }
            }
        }
    }
    (seen, seen_other)
}

/// The components and nodes behind a set of equations and variables, in file order.
fn network_terms(dae: &Dae, eqs: &[usize], vars: &[usize]) -> (Vec<usize>, Vec<usize>) {
    let mut comps = Vec::new();
    let mut nodes = Vec::new();
    for &e in eqs {
        match &dae.equations[e].origin {
            EqOrigin::Component { comp, .. } => comps.push(*comp),
            EqOrigin::Node(n) => nodes.push(*n),
            _ => {}
        }
    }
    for &v in vars {
        match &dae.variables[v].origin {
            VarOrigin::Component { comp, .. } => comps.push(*comp),
            VarOrigin::Node(n) => nodes.push(*n),
            VarOrigin::Derivative(_) => {}
        }
    }
    comps.sort_unstable();
    comps.dedup();
    nodes.sort_unstable();
    nodes.dedup();
    (comps, nodes)
}

fn singular_diagnostic(
    dae: &Dae,
    m: &Checked,
    eqs: &[usize],
    vars: &[usize],
    over: bool,
) -> Diagnostic {
    let (comps, nodes) = network_terms(dae, eqs, vars);
    let quote = |v: &[String]| {
        v.iter()
            .map(|s| format!("`{s}`"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let comp_names: Vec<String> = comps
        .iter()
        .map(|&c| dae.component_names[c].clone())
        .collect();
    let node_names: Vec<String> = nodes.iter().map(|&n| dae.node_names[n].clone()).collect();
    let var_names: Vec<String> = vars
        .iter()
        .map(|&v| dae.variables[v].name.clone())
        .collect();
    let place = match (comp_names.is_empty(), node_names.is_empty()) {
        (false, false) => format!(
            "components {} at nodes {}",
            quote(&comp_names),
            quote(&node_names)
        ),
        (false, true) => format!("components {}", quote(&comp_names)),
        (true, false) => format!("nodes {}", quote(&node_names)),
        (true, true) => "the model".into(),
    };
    let message = if over {
        format!(
            "the model is over-determined: {} equations of {place} constrain only {} unknowns ({})",
            eqs.len(),
            vars.len(),
            quote(&var_names)
        )
    } else {
        format!(
            "the model is under-determined: nothing fixes {} of {place} ({} unknowns, {} equations)",
            quote(&var_names),
            vars.len(),
            eqs.len()
        )
    };
    let mut d = Diagnostic::error(Code::StructurallySingular, message);
    if let Some(&c) = comps.first() {
        d = d.at_loc(&m.components[c].name_loc);
    }
    for &e in eqs.iter().take(8) {
        let eq = &dae.equations[e];
        d = d.with_note(format!(
            "{}: {} = {}",
            dae.describe_origin(&eq.origin),
            dae.show(&eq.lhs),
            dae.show(&eq.rhs)
        ));
    }
    d.help(if over {
        "two elements impose the same across or through value (for example two sources fixing the same velocity through a transformer): remove one, or put a compliance (spring, resistor) between them"
    } else {
        "a part of the network is left free: connect it to a reference through an element that fixes its value, or remove it"
    })
}

/// One augmenting search of Pantelides' algorithm from equation `i` over highest derivatives.
/// Returns whether it succeeded, and the colored variables and equations when it did not.
fn pantelides_augment(
    i: usize,
    inc: &graph::Compressed,
    highest: &[bool],
    assign: &mut [u32],
) -> (bool, Vec<usize>, Vec<usize>) {
    let free = |v: u32, assign: &[u32]| highest[v as usize] && assign[v as usize] == graph::NONE;
    // Most equations of a network find a free variable of their own at once: that first step
    // of the search below, before anything is allocated for it.
    if let Some(&v) = inc.of(i).iter().find(|&&v| free(v, assign)) {
        assign[v as usize] = i as u32;
        return (true, Vec::new(), Vec::new());
    }
    let mut vcol: Vec<usize> = Vec::new();
    let mut ecol: Vec<usize> = vec![i];
    let mut vseen = std::collections::BTreeSet::new();
    let mut stack: Vec<(usize, usize)> = vec![(i, 0)];
    let mut via: Vec<usize> = Vec::new();
    while let Some(&mut (e, ref mut pos)) = stack.last_mut() {
        if *pos == 0 {
            if let Some(&v) = inc.of(e).iter().find(|&&v| free(v, assign)) {
                assign[v as usize] = e as u32;
                for (l, &v) in via.iter().enumerate().rev() {
                    assign[v] = stack[l].0 as u32;
                }
                return (true, Vec::new(), Vec::new());
            }
        }
        let mut next = None;
        while *pos < inc.of(e).len() {
            let v = inc.of(e)[*pos] as usize;
            *pos += 1;
            if highest[v] && vseen.insert(v) {
                next = Some(v);
                break;
            }
        }
        match next {
            Some(v) => {
                vcol.push(v);
                if let Some(e2) = graph::some(assign[v]) {
                    ecol.push(e2);
                    via.push(v);
                    stack.push((e2, 0));
                }
            }
            None => {
                stack.pop();
                via.pop();
            }
        }
    }
    vcol.sort_unstable();
    ecol.sort_unstable();
    ecol.dedup();
    (false, vcol, ecol)
}

/// Chooses, for the differentiated equations `rows`, as many derivatives among `cand` as there
/// are rows, such that rows and chosen derivatives match; preferred first: a constant nonzero
/// coefficient, then no user-given start value on the variable, then the larger coefficient.
fn select_dummies(
    rows: &[usize],
    cand: &[usize],
    residual: &[Expr],
    with_initial: &[bool],
    dae: &Dae,
) -> Option<Vec<(usize, String)>> {
    struct Scored {
        var: usize,
        constant: bool,
        free: bool,
        magnitude: f64,
        coefs: Vec<(usize, Expr)>,
    }
    // Each row differentiated for the candidates it mentions only: for every candidate and
    // every row it was quadratic in the set's size (a gear train of 1000 inertias: 0.9 s).
    let position: BTreeMap<usize, usize> = cand.iter().enumerate().map(|(i, &v)| (v, i)).collect();
    let mut coefs_of: Vec<Vec<(usize, Expr)>> = vec![Vec::new(); cand.len()];
    for &r in rows {
        let partials = sym::Derivatives::of(&residual[r]);
        for v in partials.vars() {
            let Some(&i) = position.get(&v) else { continue };
            let d = partials.wrt(Wrt::Var(v));
            if sym::as_num(&d) != Some(0.0) {
                coefs_of[i].push((r, d));
            }
        }
    }
    let mut scored: Vec<Scored> = cand
        .iter()
        .zip(coefs_of)
        .map(|(&v, coefs)| {
            let constant = !coefs.is_empty() && coefs.iter().all(|(_, d)| sym::as_num(d).is_some());
            let magnitude = coefs
                .iter()
                .filter_map(|(_, d)| sym::as_num(d))
                .fold(0.0f64, |a, b| a.max(b.abs()));
            let base = dae.variables[v].der_of.unwrap_or(v);
            Scored {
                var: v,
                constant,
                free: !with_initial.get(base).copied().unwrap_or(false),
                magnitude,
                coefs,
            }
        })
        .collect();
    scored.sort_by(|a, b| {
        b.constant
            .cmp(&a.constant)
            .then(b.free.cmp(&a.free))
            .then(b.magnitude.total_cmp(&a.magnitude))
            .then(a.var.cmp(&b.var))
    });
    // Greedy over the matroid of matchable column sets: keep a column when an augmenting path
    // from it reaches a free row.
    let row_pos: BTreeMap<usize, usize> = rows.iter().enumerate().map(|(i, &r)| (r, i)).collect();
    let col_rows: Vec<Vec<u32>> = scored
        .iter()
        .map(|s| {
            s.coefs
                .iter()
                .filter_map(|(r, _)| row_pos.get(r).map(|&i| i as u32))
                .collect()
        })
        .collect();
    let mut col_of_row = vec![graph::NONE; rows.len()];
    let mut row_of_col = vec![graph::NONE; scored.len()];
    let mut chosen = Vec::new();
    let mut visited = vec![graph::NONE; rows.len()];
    for c in 0..scored.len() {
        if chosen.len() == rows.len() {
            break;
        }
        if graph::augment(
            c,
            &col_rows,
            &mut col_of_row,
            &mut row_of_col,
            &mut visited,
            c as u32,
        ) {
            chosen.push(c);
        }
    }
    if chosen.len() < rows.len() {
        return None;
    }
    let name = |v: usize| dae.variables[v].name.clone();
    let mut is_chosen = vec![false; scored.len()];
    for &c in &chosen {
        is_chosen[c] = true;
    }
    // The columns each row has an entry in, in the order of `scored`.
    let mut cols_of_row: Vec<Vec<usize>> = vec![Vec::new(); rows.len()];
    for (c, rs) in col_rows.iter().enumerate() {
        for &i in rs {
            cols_of_row[i as usize].push(c);
        }
    }
    let mut out = Vec::new();
    for &c in &chosen {
        let s = &scored[c];
        let r = graph::some(row_of_col[c])
            .map(|i| rows[i])
            .unwrap_or(rows[0]);
        let coef = s
            .coefs
            .iter()
            .find(|(row, _)| *row == r)
            .map(|(_, d)| dae.show_short(d))
            .unwrap_or_default();
        let others: Vec<String> = row_pos
            .get(&r)
            .map_or(&[][..], |&i| &cols_of_row[i][..])
            .iter()
            .filter(|&&o| !is_chosen[o])
            .map(|&o| {
                let o = &scored[o];
                let d = o
                    .coefs
                    .iter()
                    .find(|(row, _)| *row == r)
                    .map(|(_, d)| dae.show_short(d))
                    .unwrap_or_default();
                format!("{} (coefficient {d})", name(o.var))
            })
            .collect();
        let mut reason = format!(
            "{} is solved from {} (coefficient {coef}{})",
            name(s.var),
            dae.describe_origin(&dae.equations[r].origin),
            if s.constant {
                ", a nonzero constant"
            } else {
                ""
            }
        );
        if !others.is_empty() {
            reason.push_str(&format!(
                "; kept as states: the variables behind {}",
                others.join(", ")
            ));
        }
        out.push((s.var, reason));
    }
    out.sort_by_key(|o| o.0);
    Some(out)
}

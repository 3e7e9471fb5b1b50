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
mod pantelides;
mod singular;
mod substitution;

use crate::diagnostics::{Code, Diagnostic};
use crate::equations::symbolic::{self as sym, Wrt};
use crate::equations::tape::Slot;
use crate::equations::{Dae, EqOrigin, Equation, VarOrigin};
use crate::expr::Expr;
use crate::validate::Checked;
use graph::Adjacency;
use pantelides::{pantelides_augment, select_dummies};
use singular::{check_structure, singular_constant_block, too_many_differentiations};
pub use singular::{MAX_DIFFERENTIATIONS, RANK_CHECKED_UP_TO};
use std::collections::BTreeMap;
use substitution::{eliminate_aliases, eliminate_explicit};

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
    /// `exprs` rewritten over the states and time alone, or None when one needs more. An
    /// unknown that a block of one equation determines (an algebraic unknown, or a state's
    /// derivative), the equation affine in it with a constant coefficient `c`, is replaced by
    /// its solution `-F(u = 0)/c`, through the blocks before it; any other unknown, or a
    /// solution through a kink (`abs`, `min`, a friction's mode: the residual locks its branch,
    /// a plain evaluation would not), gives None. The values are those of the consistent point
    /// at the same states, to rounding, without solving for it. Sized for systems a run
    /// projects (a long chain of solutions is shared, never copied).
    pub fn over_states(&self, exprs: &[Expr]) -> Option<Vec<Expr>> {
        let n = self.y_vars.len();
        let entry: BTreeMap<(u32, u32), &JacEntry> =
            self.jacobian.iter().map(|e| ((e.row, e.col), e)).collect();
        // Per column: the solution of its unknown (y for an algebraic one, y' for a state).
        let mut solution: Vec<Option<Expr>> = vec![None; n];
        for (rows, cols) in self.blocks.iter() {
            let (&[row], &[col]) = (rows, cols) else {
                continue;
            };
            let (row, col) = (row as usize, col as usize);
            let (Some(f), Some(e), Some(&differential)) = (
                self.residuals.get(row),
                entry.get(&(row as u32, col as u32)),
                self.differential.get(col),
            ) else {
                continue;
            };
            let c = match if differential { &e.dyp } else { &e.dy } {
                Some(Partial::Const(c)) if *c != 0.0 && c.is_finite() => *c,
                _ => continue,
            };
            let unknown = if differential {
                Slot::Yp(col)
            } else {
                Slot::Y(col)
            };
            let Some(at_zero) = self.in_solutions(f, &solution, Some(unknown)) else {
                continue;
            };
            let u = sym::neg(sym::div(at_zero, sym::num(c)));
            if !sym::has_kink(&u) {
                solution[col] = Some(sym::share(u));
            }
        }
        exprs
            .iter()
            .map(|e| self.in_solutions(&self.substitute_aliases(e), &solution, None))
            .collect()
    }

    /// `e` with each unknown replaced by its solution and `zero` by 0; None when an unknown
    /// has none.
    fn in_solutions(
        &self,
        e: &Expr,
        solution: &[Option<Expr>],
        zero: Option<Slot>,
    ) -> Option<Expr> {
        let mut complete = true;
        let out = sym::map_vars(e, &mut |k| {
            let slot = self.slots.get(k).copied().unwrap_or(Slot::Const(f64::NAN));
            if Some(slot) == zero {
                return sym::num(0.0);
            }
            match slot {
                Slot::Const(_) => Expr::Var(k),
                Slot::Y(j) if self.differential.get(j) == Some(&true) => Expr::Var(k),
                Slot::Y(j) | Slot::Yp(j) => {
                    let of_state = self.differential.get(j) == Some(&true);
                    match solution.get(j) {
                        // y' of an algebraic unknown does not occur; y of a state is read.
                        Some(Some(s)) if of_state == matches!(slot, Slot::Yp(_)) => s.clone(),
                        _ => {
                            complete = false;
                            sym::num(0.0)
                        }
                    }
                }
            }
        });
        complete.then_some(out)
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
    // are never read again: they are freed with the originals, not kept to the end.
    //
    // The variables of each equation are read once, from the copy just made while it is in
    // cache: the structural check, Pantelides and the Jacobian's size all need them.
    let mut originals = Vec::with_capacity(dae.equations.len());
    let mut inc = graph::Compressed::with_capacity(dae.equations.len(), 4 * dae.equations.len());
    let mut residual: Vec<Expr> = dae
        .equations
        .iter_mut()
        .zip(&removed)
        .map(|(e, &gone)| {
            let original = std::mem::replace(&mut e.residual, sym::num(0.0));
            if gone {
                inc.push([]);
                originals.push(original);
                return sym::num(0.0);
            }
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
            "the reduced system has {} for {}",
            crate::output::counted(equations.len(), "equation"),
            crate::output::counted(y_vars.len(), "unknown")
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

/// Appends the variables of `e`, sorted and each once, as the next list of `inc`.
fn push_vars(inc: &mut graph::Compressed, e: &Expr) {
    inc.push_sorted_with(|out| sym::visit_vars(e, &mut |k| out.push(k as u32)));
}

fn internal(msg: String) -> Diagnostic {
    Diagnostic::error(Code::StructurallySingular, format!("index reduction failed: {msg}"))
        .help("this is a bondsim bug when the model passes `bondsim check`; please report it with the model")
}

/// From how many residuals the structure stage frees them on another core rather than in place:
/// about where freeing costs what waking a worker does (2 000 take about 50 us to free, and a
/// wake-up about 20 us).
const FREE_ELSEWHERE_FROM: usize = 1_000;

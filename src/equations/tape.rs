//! Compiled evaluation: a list of expressions becomes one straight-line tape of register
//! operations, with common subexpressions shared, evaluated without allocation.
//!
//! Contract: [`Tape::compile`] accepts trees over `Var(k)` (mapped through a [`Slot`] to the
//! solver's `y`, `y'`, or a constant), `Time` and numbers; any other leaf (an unresolved name or
//! reference) is a bug of an earlier stage and is reported as `Err` with its text. [`Tape::eval`]
//! writes one value per compiled expression and never panics on any input values (non-finite
//! results are the caller's to check).

#[cfg(doc)]
use crate::expr::Shared;
use crate::expr::{BinOp, Expr, Func};
// Fx hashing places operations in the table of recent ones; no hash order reaches the tape.
use rustc_hash::{FxHashMap, FxHashSet, FxHasher};
use std::hash::{Hash, Hasher};

/// Where a DAE variable's value lives at evaluation time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Slot {
    Y(usize),
    Yp(usize),
    Const(f64),
}

/// The non-smooth functions of the unknowns (`abs(yoke.fx)`), each with the argument whose sign
/// selects its branch. Between events every tape evaluates them on a fixed branch, so the
/// residual stays smooth while IDA steps; the argument is an event function, and when it
/// crosses zero the analysis flips the mode and restarts IDA there (Modelica's discontinuity
/// locking). Functions of time alone are left alone: waveform breakpoints handle them.
#[derive(Clone, Debug, Default)]
pub struct ModeTable {
    /// The sign-deciding argument of each mode (for min/max: a - b); a placeholder 0 for the
    /// modes of hybrid elements.
    pub arguments: Vec<Expr>,
    /// Per mode: the hybrid element (`mode(k)`, a friction) whose discrete mode it is, or None
    /// for a mode that the sign of its argument decides.
    pub hybrid: Vec<Option<usize>>,
}

impl ModeTable {
    fn index_of(&mut self, arg: &Expr) -> usize {
        self.hybrid.resize(self.arguments.len(), None);
        match (0..self.arguments.len())
            .find(|&i| self.hybrid[i].is_none() && self.arguments[i] == *arg)
        {
            Some(i) => i,
            None => {
                self.arguments.push(arg.clone());
                self.hybrid.push(None);
                self.arguments.len() - 1
            }
        }
    }
    /// The mode of hybrid element `element`, added if no tape has read it yet.
    pub fn mode_of_hybrid(&mut self, element: usize) -> usize {
        self.index_of_hybrid(element)
    }
    fn index_of_hybrid(&mut self, element: usize) -> usize {
        self.hybrid.resize(self.arguments.len(), None);
        match self.hybrid.iter().position(|h| *h == Some(element)) {
            Some(i) => i,
            None => {
                self.arguments.push(Expr::num(0.0));
                self.hybrid.push(Some(element));
                self.arguments.len() - 1
            }
        }
    }
}

/// Hashable form of an op, for sharing common subexpressions (the f64 by its bits).
/// Indices beyond 32 bits would alias, but `build` refuses such tapes before any is used.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
enum Key {
    Const(u64),
    Y(u32),
    Yp(u32),
    Time,
    Un(u8, u32, u32, i32),
    Fused(u8, u32, u64),
}

#[derive(Clone, Debug, Default)]
pub struct Tape {
    ops: Vec<Inst>,
    outputs: Vec<u32>,
    regs: Vec<f64>,
    /// The first `invariant` operations read only constants and modes (a friction's
    /// `1 - mode^2`, a supply's voltage): between events they are the same at every
    /// evaluation, a fifth of the clipper's residual and Jacobian, so they are evaluated again
    /// only when the modes change ([`hoist_invariant`]).
    invariant: usize,
    /// The modes (their bits) the invariant registers hold values for; None: not yet evaluated.
    invariant_modes: Option<Vec<u64>>,
}

/// One straight-line operation: 32-bit register numbers, 16 bytes an instruction, because
/// evaluating a large model's residual streams the whole tape through memory at every step.
/// The compiler emits the plain forms, one register per operation; [`lower`] then folds loads
/// and constants into the fused forms and renumbers the registers densely.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Inst {
    Const(f64),
    Y(u32),
    Yp(u32),
    Time,
    Neg(u32),
    Add(u32, u32),
    Sub(u32, u32),
    Mul(u32, u32),
    Div(u32, u32),
    PowI(u32, i32),
    Pow(u32, u32),
    Call(Func, u32, u32),
    Locked(Func, u32, u32, u32),
    // Fused forms: a load or a constant read where it is used, not first copied into a
    // register (a mass-spring chain's residual needs about 40 % fewer instructions).
    MulCR(f64, u32),
    MulCY(f64, u32),
    MulCYp(f64, u32),
    SubYY(u32, u32),
    AddRY(u32, u32),
    SubRY(u32, u32),
}

impl Inst {
    /// The registers it reads.
    fn registers(&self) -> impl Iterator<Item = u32> {
        let (a, b) = match *self {
            Inst::Neg(a)
            | Inst::PowI(a, _)
            | Inst::MulCR(_, a)
            | Inst::AddRY(a, _)
            | Inst::SubRY(a, _) => (Some(a), None),
            Inst::Add(a, b)
            | Inst::Sub(a, b)
            | Inst::Mul(a, b)
            | Inst::Div(a, b)
            | Inst::Pow(a, b)
            | Inst::Call(_, a, b)
            | Inst::Locked(_, _, a, b) => (Some(a), Some(b)),
            Inst::Const(_)
            | Inst::Y(_)
            | Inst::Yp(_)
            | Inst::Time
            | Inst::MulCY(..)
            | Inst::MulCYp(..)
            | Inst::SubYY(..) => (None, None),
        };
        a.into_iter().chain(b)
    }

    /// The same instruction reading register `r(k)` where it read `k`.
    fn map_registers(self, r: impl Fn(u32) -> u32) -> Inst {
        match self {
            Inst::Neg(a) => Inst::Neg(r(a)),
            Inst::Add(a, b) => Inst::Add(r(a), r(b)),
            Inst::Sub(a, b) => Inst::Sub(r(a), r(b)),
            Inst::Mul(a, b) => Inst::Mul(r(a), r(b)),
            Inst::Div(a, b) => Inst::Div(r(a), r(b)),
            Inst::PowI(a, n) => Inst::PowI(r(a), n),
            Inst::Pow(a, b) => Inst::Pow(r(a), r(b)),
            Inst::Call(f, a, b) => Inst::Call(f, r(a), r(b)),
            Inst::Locked(f, m, a, b) => Inst::Locked(f, m, r(a), r(b)),
            Inst::MulCR(v, a) => Inst::MulCR(v, r(a)),
            Inst::AddRY(a, j) => Inst::AddRY(r(a), j),
            Inst::SubRY(a, j) => Inst::SubRY(r(a), j),
            leaf @ (Inst::Const(_)
            | Inst::Y(_)
            | Inst::Yp(_)
            | Inst::Time
            | Inst::MulCY(..)
            | Inst::MulCYp(..)
            | Inst::SubYY(..)) => leaf,
        }
    }
}

/// Lowers the compiler's operations to instructions: loads and constants used only as an
/// operand of a fusable operation are folded into it, and the registers left are renumbered
/// densely. Register and mode numbers fit in 32 bits: `build` refuses tapes of more than
/// u32::MAX operations, and every mode comes from one of them.
fn lower(ops: &[Inst], outputs: &[u32]) -> (Vec<Inst>, Vec<u32>) {
    let at = |k: u32| k as usize;
    let mut output = vec![false; ops.len()];
    for &o in outputs {
        output[at(o)] = true;
    }
    // A load or constant that is not an output can be folded into each of its readers that
    // has a fused form; it keeps its register only when some reader has none.
    let leaf =
        |k: u32| matches!(ops[at(k)], Inst::Const(_) | Inst::Y(_) | Inst::Yp(_)) && !output[at(k)];
    let fused = |op: &Inst| -> Option<Inst> {
        let c = |k: u32| match ops[at(k)] {
            Inst::Const(v) if leaf(k) => Some(v),
            _ => None,
        };
        let y = |k: u32| match ops[at(k)] {
            Inst::Y(i) if leaf(k) => Some(i),
            _ => None,
        };
        let yp = |k: u32| match ops[at(k)] {
            Inst::Yp(i) if leaf(k) => Some(i),
            _ => None,
        };
        match *op {
            Inst::Mul(a, b) => match (c(a), c(b)) {
                (Some(v), _) => Some(match (y(b), yp(b)) {
                    (Some(i), _) => Inst::MulCY(v, i),
                    (_, Some(i)) => Inst::MulCYp(v, i),
                    _ => Inst::MulCR(v, b),
                }),
                (None, Some(v)) => Some(match (y(a), yp(a)) {
                    (Some(i), _) => Inst::MulCY(v, i),
                    (_, Some(i)) => Inst::MulCYp(v, i),
                    _ => Inst::MulCR(v, a),
                }),
                _ => None,
            },
            Inst::Sub(a, b) => match (y(a), y(b)) {
                (Some(i), Some(j)) => Some(Inst::SubYY(i, j)),
                (None, Some(j)) if !leaf(a) => Some(Inst::SubRY(a, j)),
                _ => None,
            },
            Inst::Add(a, b) => match (y(a), y(b)) {
                (None, Some(j)) if !leaf(a) => Some(Inst::AddRY(a, j)),
                (Some(i), None) if !leaf(b) => Some(Inst::AddRY(b, i)),
                _ => None,
            },
            _ => None,
        }
    };
    // Which leaves some reader still needs in a register.
    let mut needed = vec![false; ops.len()];
    for (k, op) in ops.iter().enumerate() {
        let plain_reads = fused(op).unwrap_or(*op).registers();
        for r in plain_reads {
            needed[at(r)] = true;
        }
        if output[k] {
            needed[k] = true;
        }
    }
    let mut index = vec![u32::MAX; ops.len()];
    let mut insts = Vec::with_capacity(ops.len());
    for (k, op) in ops.iter().enumerate() {
        if leaf(k as u32) && !needed[k] {
            continue;
        }
        let inst = fused(op).unwrap_or(*op).map_registers(|j| index[at(j)]);
        index[k] = insts.len() as u32;
        insts.push(inst);
    }
    let outs = outputs.iter().map(|&o| index[at(o)]).collect();
    (insts, outs)
}

/// Moves the operations that read only constants and modes (and the results of such
/// operations) to the front, in their order, and renumbers the registers: the tape's order is
/// a topological one and so is the new one, as an invariant operation reads only invariant
/// ones. Returns the number of invariant operations. Evaluation gives the same bits either way.
fn hoist_invariant(ops: Vec<Inst>, outputs: Vec<u32>) -> (Vec<Inst>, Vec<u32>, usize) {
    let mut invariant = vec![false; ops.len()];
    for (k, op) in ops.iter().enumerate() {
        invariant[k] = match *op {
            Inst::Const(_) | Inst::Locked(Func::Mode, ..) => true,
            Inst::Y(_)
            | Inst::Yp(_)
            | Inst::Time
            | Inst::MulCY(..)
            | Inst::MulCYp(..)
            | Inst::SubYY(..)
            | Inst::AddRY(..)
            | Inst::SubRY(..) => false,
            // A locked function reads its mode and, on a mode of 0, its arguments.
            _ => op.registers().all(|r| invariant[r as usize]),
        };
    }
    let count = invariant.iter().filter(|&&i| i).count();
    if count == 0 || count == ops.len() {
        return (ops, outputs, count);
    }
    let order: Vec<usize> = (0..ops.len())
        .filter(|&k| invariant[k])
        .chain((0..ops.len()).filter(|&k| !invariant[k]))
        .collect();
    let mut index = vec![0u32; ops.len()];
    for (new, &old) in order.iter().enumerate() {
        index[old] = new as u32;
    }
    let moved = order
        .iter()
        .map(|&old| ops[old].map_registers(|r| index[r as usize]))
        .collect();
    let outputs = outputs.iter().map(|&o| index[o as usize]).collect();
    (moved, outputs, count)
}

struct Compiler<'a> {
    ops: Vec<Inst>,
    recent: Recent,
    /// The register of each load of `y[i]` and `y'[i]` (u32::MAX: none yet), looked up
    /// directly: loads are a third of a network's operations, and every use of one shares it.
    y_reg: Vec<u32>,
    yp_reg: Vec<u32>,
    slot: &'a dyn Fn(usize) -> Slot,
    modes: Option<&'a mut ModeTable>,
    /// The register of each shared subtree compiled so far (by [`Shared::key`]): compiled once
    /// however many expressions refer to it.
    shared: FxHashMap<usize, u32>,
}

/// The common subexpressions worth finding are near each other: a network's equations share
/// a branch's force with the next node's sum, not with one a million operations away. So
/// operations other than loads are looked up among the recent ones only, in a set-associative
/// table (four ways, the most recently used first) that grows with the tape up to 2^17
/// entries. Bounded, it stays in cache: a table of every operation of a 10^5-mass chain's
/// residuals was most of compiling them. A miss only costs a repeated operation, never a
/// different value; the result is deterministic.
struct Recent {
    /// Per way: (tag from the hash, operation number + 1; 0 is empty).
    sets: Vec<[(u32, u32); WAYS]>,
}

const WAYS: usize = 4;
const MAX_SETS: usize = 1 << 15;

impl Recent {
    fn new(sets: usize) -> Recent {
        Recent {
            sets: vec![[(0, 0); WAYS]; sets.next_power_of_two().clamp(16, MAX_SETS)],
        }
    }

    fn place(&self, hash: u64) -> (usize, u32) {
        ((hash as usize) & (self.sets.len() - 1), (hash >> 32) as u32)
    }

    fn find(&mut self, hash: u64, is: impl Fn(u32) -> bool) -> Option<u32> {
        let (set, tag) = self.place(hash);
        let ways = &mut self.sets[set];
        let w = (0..WAYS).find(|&w| ways[w].1 != 0 && ways[w].0 == tag && is(ways[w].1 - 1))?;
        let hit = ways[w];
        ways.copy_within(0..w, 1);
        ways[0] = hit;
        Some(hit.1 - 1)
    }

    fn insert(&mut self, hash: u64, op: u32) {
        let (set, tag) = self.place(hash);
        let ways = &mut self.sets[set];
        ways.copy_within(0..WAYS - 1, 1);
        ways[0] = (tag, op + 1);
    }

    /// Twice the sets once the tape outgrows them, refilled with the latest operations.
    fn grow_for(&mut self, ops: &[Inst]) {
        let capacity = self.sets.len() * WAYS;
        if ops.len() < 2 * capacity || self.sets.len() >= MAX_SETS {
            return;
        }
        *self = Recent::new(2 * self.sets.len());
        let from = ops.len().saturating_sub(capacity);
        for (k, op) in ops.iter().enumerate().skip(from) {
            if !matches!(op, Inst::Y(_) | Inst::Yp(_)) {
                self.insert(hash_of(&key_of(op)), k as u32);
            }
        }
    }
}

fn depends_on_unknowns(e: &Expr) -> bool {
    let mut any = false;
    super::symbolic::visit_vars(e, &mut |_| any = true);
    any
}

fn key_of(op: &Inst) -> Key {
    match *op {
        Inst::Const(v) => Key::Const(v.to_bits()),
        Inst::Y(i) => Key::Y(i),
        Inst::Yp(i) => Key::Yp(i),
        Inst::Time => Key::Time,
        Inst::Neg(a) => Key::Un(0, a, 0, 0),
        Inst::Add(a, b) => Key::Un(1, a, b, 0),
        Inst::Sub(a, b) => Key::Un(2, a, b, 0),
        Inst::Mul(a, b) => Key::Un(3, a, b, 0),
        Inst::Div(a, b) => Key::Un(4, a, b, 0),
        Inst::PowI(a, n) => Key::Un(5, a, 0, n),
        Inst::Pow(a, b) => Key::Un(6, a, b, 0),
        Inst::Call(f, a, b) => Key::Un(7 + f as u8, a, b, 0),
        Inst::Locked(f, m, a, b) => Key::Un(100 + f as u8, a, b, m as i32),
        // The compiler emits only plain forms; the fused ones appear in `lower`.
        Inst::MulCR(v, a) => Key::Fused(0, a, v.to_bits()),
        Inst::MulCY(v, a) => Key::Fused(1, a, v.to_bits()),
        Inst::MulCYp(v, a) => Key::Fused(2, a, v.to_bits()),
        Inst::SubYY(a, b) => Key::Un(201, a, b, 0),
        Inst::AddRY(a, b) => Key::Un(202, a, b, 0),
        Inst::SubRY(a, b) => Key::Un(203, a, b, 0),
    }
}

fn hash_of(key: &Key) -> u64 {
    let mut h = FxHasher::default();
    key.hash(&mut h);
    h.finish()
}

/// The entry for `i` in a register list grown on demand.
fn entry(regs: &mut Vec<u32>, i: u32) -> &mut u32 {
    let i = i as usize;
    if regs.len() <= i {
        regs.resize(i + 1, u32::MAX);
    }
    &mut regs[i]
}

impl Compiler<'_> {
    fn push(&mut self, op: Inst) -> u32 {
        let load = match op {
            Inst::Y(i) => Some(entry(&mut self.y_reg, i)),
            Inst::Yp(i) => Some(entry(&mut self.yp_reg, i)),
            _ => None,
        };
        if let Some(reg) = load {
            if *reg == u32::MAX {
                self.ops.push(op);
                *reg = (self.ops.len() - 1) as u32;
            }
            return *reg;
        }
        let key = key_of(&op);
        let hash = hash_of(&key);
        let ops = &self.ops;
        if let Some(r) = self.recent.find(hash, |r| key_of(&ops[r as usize]) == key) {
            return r;
        }
        self.ops.push(op);
        let r = (self.ops.len() - 1) as u32;
        self.recent.insert(hash, r);
        self.recent.grow_for(&self.ops);
        r
    }

    fn expr(&mut self, e: &Expr) -> Result<u32, String> {
        Ok(match e {
            Expr::Num { value, .. } => self.push(Inst::Const(*value)),
            Expr::Var(k) => match (self.slot)(*k) {
                Slot::Y(i) => self.push(Inst::Y(i as u32)),
                Slot::Yp(i) => self.push(Inst::Yp(i as u32)),
                Slot::Const(v) => self.push(Inst::Const(v)),
            },
            Expr::Time => self.push(Inst::Time),
            Expr::Neg(a) => {
                let a = self.expr(a)?;
                self.push(Inst::Neg(a))
            }
            Expr::Bin(op, ab) => {
                let [a, b] = &**ab;
                if let (BinOp::Pow, Expr::Num { value, .. }) = (op, b) {
                    if value.fract() == 0.0 && value.abs() <= 64.0 {
                        let a = self.expr(a)?;
                        return Ok(self.push(Inst::PowI(a, *value as i32)));
                    }
                }
                let (a, b) = (self.expr(a)?, self.expr(b)?);
                self.push(match op {
                    BinOp::Add => Inst::Add(a, b),
                    BinOp::Sub => Inst::Sub(a, b),
                    BinOp::Mul => Inst::Mul(a, b),
                    BinOp::Div => Inst::Div(a, b),
                    BinOp::Pow => Inst::Pow(a, b),
                })
            }
            Expr::Call(Func::Mode, args) => {
                let Some(table) = self.modes.as_deref_mut() else {
                    return Err("a hybrid element's mode read outside the model's equations".into());
                };
                let element = args
                    .first()
                    .and_then(super::symbolic::as_num)
                    .filter(|k| *k >= 0.0 && k.fract() == 0.0)
                    .ok_or("mode() of something else than an element number")?;
                let mode = table.index_of_hybrid(element as usize);
                let a = self.expr(&args[0])?;
                self.push(Inst::Locked(Func::Mode, mode as u32, a, a))
            }
            // The argument compiled without modes: its kinks are never events.
            Expr::Call(Func::NoEvent, args) => {
                let Some(inner) = args.first() else {
                    return Err("noEvent without an argument".into());
                };
                let modes = self.modes.take();
                let r = self.expr(inner);
                self.modes = modes;
                r?
            }
            Expr::Call(f, args)
                if self.modes.is_some()
                    && matches!(
                        f,
                        Func::Abs | Func::Sign | Func::Step | Func::Min | Func::Max
                    )
                    && args.iter().any(depends_on_unknowns) =>
            {
                let first = args.first().cloned().unwrap_or_else(|| Expr::num(0.0));
                let decider = match (f, args.get(1)) {
                    (Func::Min | Func::Max, Some(b)) => super::symbolic::sub(first, b.clone()),
                    _ => first,
                };
                let mode = match self.modes.as_deref_mut() {
                    Some(table) => table.index_of(&decider),
                    None => 0,
                };
                let a = match args.first() {
                    Some(a) => self.expr(a)?,
                    None => return Err(format!("{} without an argument", f.name())),
                };
                let b = match args.get(1) {
                    Some(b) => self.expr(b)?,
                    None => a,
                };
                self.push(Inst::Locked(*f, mode as u32, a, b))
            }
            Expr::Call(f, args) => {
                let a = match args.first() {
                    Some(a) => self.expr(a)?,
                    None => return Err(format!("{} without an argument", f.name())),
                };
                let b = match args.get(1) {
                    Some(b) => self.expr(b)?,
                    None => a,
                };
                self.push(Inst::Call(*f, a, b))
            }
            Expr::Shared(s) => match self.shared.get(&s.key()) {
                Some(&r) => r,
                None => {
                    let r = self.expr(s)?;
                    self.shared.insert(s.key(), r);
                    r
                }
            },
            Expr::Name(n) | Expr::Ref(n) => return Err(format!("unresolved name `{n}`")),
            Expr::Der(k) => return Err(format!("unresolved derivative of unknown {k}")),
        })
    }
}

/// The order to compile expressions in: by the first unknown each reads, so that expressions
/// sharing subexpressions are compiled near each other and [`Recent`] finds them (a chain's
/// force balance on a mass and the equations of its spring are N rows apart as assembled).
/// The order of evaluation changes, never a value. Kept as given when modes are being
/// assigned and some expression has a non-smooth function: mode numbers follow the order of
/// first appearance, and that order is the order of the events users see.
fn compile_order(
    exprs: &[&Expr],
    slot: &dyn Fn(usize) -> Slot,
    assigning_modes: bool,
) -> Vec<usize> {
    /// One walk: the smallest `y`/`y'` index read, and whether a non-smooth function appears.
    fn scan(
        e: &Expr,
        slot: &dyn Fn(usize) -> Slot,
        first: &mut usize,
        non_smooth: &mut bool,
        seen: &mut FxHashSet<usize>,
    ) {
        match e {
            Expr::Var(k) => {
                if let Slot::Y(i) | Slot::Yp(i) = slot(*k) {
                    *first = (*first).min(i);
                }
            }
            Expr::Call(f, args) => {
                *non_smooth |= matches!(
                    f,
                    Func::Abs | Func::Sign | Func::Step | Func::Min | Func::Max | Func::Mode
                );
                args.iter()
                    .for_each(|a| scan(a, slot, first, non_smooth, seen));
            }
            Expr::Neg(a) => scan(a, slot, first, non_smooth, seen),
            Expr::Bin(_, ab) => {
                let [a, b] = &**ab;
                scan(a, slot, first, non_smooth, seen);
                scan(b, slot, first, non_smooth, seen);
            }
            Expr::Shared(s) if seen.insert(s.key()) => scan(s, slot, first, non_smooth, seen),
            _ => {}
        }
    }
    let mut any_non_smooth = false;
    let first_unknown: Vec<usize> = exprs
        .iter()
        .map(|e| {
            let mut first = usize::MAX;
            scan(
                e,
                slot,
                &mut first,
                &mut any_non_smooth,
                &mut FxHashSet::default(),
            );
            first
        })
        .collect();
    let mut order: Vec<usize> = (0..exprs.len()).collect();
    if !(assigning_modes && any_non_smooth) {
        order.sort_by_key(|&i| first_unknown[i]);
    }
    order
}

impl Tape {
    /// Compiles with every function evaluated as written (no modes).
    pub fn compile<'e>(
        exprs: impl IntoIterator<Item = &'e Expr>,
        slot: &dyn Fn(usize) -> Slot,
    ) -> Result<Tape, String> {
        Tape::build(exprs, slot, None)
    }

    /// Compiles with the non-smooth functions of the unknowns locked to modes of `modes`.
    pub fn compile_locked<'e>(
        exprs: impl IntoIterator<Item = &'e Expr>,
        slot: &dyn Fn(usize) -> Slot,
        modes: &mut ModeTable,
    ) -> Result<Tape, String> {
        Tape::build(exprs, slot, Some(modes))
    }

    fn build<'e>(
        exprs: impl IntoIterator<Item = &'e Expr>,
        slot: &dyn Fn(usize) -> Slot,
        modes: Option<&mut ModeTable>,
    ) -> Result<Tape, String> {
        let exprs = exprs.into_iter();
        // A network's expressions are a few operations each: sized for eight.
        let guess = 8 * exprs.size_hint().0;
        let mut c = Compiler {
            ops: Vec::with_capacity(guess),
            recent: Recent::new(guess / WAYS),
            y_reg: Vec::new(),
            yp_reg: Vec::new(),
            slot,
            modes,
            shared: FxHashMap::default(),
        };
        let exprs: Vec<&Expr> = exprs.collect();
        let mut outputs = vec![0; exprs.len()];
        let order = compile_order(&exprs, slot, c.modes.is_some());
        for i in order {
            outputs[i] = c.expr(exprs[i])?;
        }
        if c.ops.len() > u32::MAX as usize {
            return Err(format!(
                "a tape of {} operations is more than this evaluator addresses",
                c.ops.len()
            ));
        }
        let (ops, outputs) = lower(&c.ops, &outputs);
        let (ops, outputs, invariant) = hoist_invariant(ops, outputs);
        let regs = vec![0.0; ops.len()];
        Ok(Tape {
            ops,
            outputs,
            regs,
            invariant,
            invariant_modes: None,
        })
    }

    pub fn len(&self) -> usize {
        self.outputs.len()
    }
    pub fn is_empty(&self) -> bool {
        self.outputs.is_empty()
    }
    /// Number of register operations (a measure of evaluation cost).
    pub fn op_count(&self) -> usize {
        self.ops.len()
    }

    /// Whether the tape reads no derivative and, of the unknowns, only those `allowed` marks
    /// (an unknown past its end counts as not allowed).
    pub fn reads_only(&self, allowed: &[bool]) -> bool {
        let ok = |i: u32| allowed.get(i as usize).copied().unwrap_or(false);
        self.ops.iter().all(|op| match *op {
            Inst::Yp(_) | Inst::MulCYp(..) => false,
            Inst::Y(i) | Inst::MulCY(_, i) | Inst::AddRY(_, i) | Inst::SubRY(_, i) => ok(i),
            Inst::SubYY(i, j) => ok(i) && ok(j),
            Inst::Const(_)
            | Inst::Time
            | Inst::Neg(_)
            | Inst::Add(..)
            | Inst::Sub(..)
            | Inst::Mul(..)
            | Inst::Div(..)
            | Inst::PowI(..)
            | Inst::Pow(..)
            | Inst::Call(..)
            | Inst::Locked(..)
            | Inst::MulCR(..) => true,
        })
    }

    /// Evaluates every expression; `out` has one entry per compiled expression.
    pub fn eval(&mut self, t: f64, y: &[f64], yp: &[f64], out: &mut [f64]) {
        self.eval_in_modes(t, y, yp, &[], out)
    }

    /// Evaluates with the locked functions on the branches `modes` gives (+1 or -1 each; a mode
    /// that is 0, or out of range, evaluates the function as written).
    pub fn eval_in_modes(&mut self, t: f64, y: &[f64], yp: &[f64], modes: &[f64], out: &mut [f64]) {
        // The invariant operations only when the modes changed since they were evaluated.
        let same = |held: &[u64]| {
            held.len() == modes.len() && held.iter().zip(modes).all(|(h, m)| *h == m.to_bits())
        };
        let start = match &mut self.invariant_modes {
            Some(held) if same(held) => self.invariant,
            held => {
                let bits = modes.iter().map(|m| m.to_bits());
                match held {
                    Some(h) => {
                        h.clear();
                        h.extend(bits);
                    }
                    None => *held = Some(bits.collect()),
                }
                0
            }
        };
        // Each operation writes its own register and reads earlier ones: the writes go through
        // the zip (no index to check), the reads through cells.
        let r = std::cell::Cell::from_mut(&mut self.regs[..]).as_slice_of_cells();
        let todo = self.ops.get(start..).unwrap_or_default();
        for (op, slot) in todo.iter().zip(r.get(start..).unwrap_or_default()) {
            let g = |a: u32| r[a as usize].get();
            let v = match *op {
                Inst::Const(v) => v,
                Inst::Y(i) => y.get(i as usize).copied().unwrap_or(f64::NAN),
                Inst::Yp(i) => yp.get(i as usize).copied().unwrap_or(f64::NAN),
                Inst::Time => t,
                Inst::Neg(a) => -g(a),
                Inst::Add(a, b) => g(a) + g(b),
                Inst::Sub(a, b) => g(a) - g(b),
                Inst::Mul(a, b) => g(a) * g(b),
                Inst::Div(a, b) => g(a) / g(b),
                Inst::PowI(a, n) => g(a).powi(n),
                Inst::Pow(a, b) => g(a).powf(g(b)),
                Inst::Call(f, a, b) => f.apply(g(a), g(b)),
                Inst::Locked(Func::Mode, m, _, _) => {
                    modes.get(m as usize).copied().unwrap_or(f64::NAN)
                }
                Inst::Locked(f, m, a, b) => match modes.get(m as usize) {
                    Some(&s) if s != 0.0 => match f {
                        Func::Abs => s * g(a),
                        Func::Sign => s,
                        Func::Step => {
                            if s > 0.0 {
                                1.0
                            } else {
                                0.0
                            }
                        }
                        Func::Min => {
                            if s > 0.0 {
                                g(b)
                            } else {
                                g(a)
                            }
                        }
                        Func::Max => {
                            if s > 0.0 {
                                g(a)
                            } else {
                                g(b)
                            }
                        }
                        _ => f.apply(g(a), g(b)),
                    },
                    _ => f.apply(g(a), g(b)),
                },
                Inst::MulCR(c, a) => c * g(a),
                Inst::MulCY(c, i) => c * y.get(i as usize).copied().unwrap_or(f64::NAN),
                Inst::MulCYp(c, i) => c * yp.get(i as usize).copied().unwrap_or(f64::NAN),
                Inst::SubYY(i, j) => {
                    y.get(i as usize).copied().unwrap_or(f64::NAN)
                        - y.get(j as usize).copied().unwrap_or(f64::NAN)
                }
                Inst::AddRY(a, j) => g(a) + y.get(j as usize).copied().unwrap_or(f64::NAN),
                Inst::SubRY(a, j) => g(a) - y.get(j as usize).copied().unwrap_or(f64::NAN),
            };
            slot.set(v);
        }
        for (o, &reg) in out.iter_mut().zip(&self.outputs) {
            *o = r[reg as usize].get();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::equations::symbolic as sym;
    use crate::expr::parse;

    /// A tape reads only the unknowns marked allowed (through every fused form: a scaled
    /// load, a difference of loads, a register plus a load) and no derivative.
    #[test]
    fn a_tape_knows_whether_it_reads_only_the_unknowns_allowed() {
        let slot = |k: usize| if k < 3 { Slot::Y(k) } else { Slot::Yp(k - 3) };
        let compile = |e: Expr| Tape::compile(&[e], &slot).unwrap();
        let y = Expr::Var;
        let fused = [
            sym::mul(sym::num(2.0), y(1)),
            sym::sub(y(0), y(1)),
            sym::add(sym::mul(y(0), y(0)), y(1)),
            sym::sub(sym::call(crate::expr::Func::Sin, vec![y(0)]), y(1)),
        ];
        for e in fused {
            let tape = compile(e.clone());
            assert!(tape.reads_only(&[true, true, false]), "{e:?}");
            assert!(!tape.reads_only(&[true, false, false]), "{e:?}");
        }
        // A derivative is never allowed, and an unknown past the marks is not.
        assert!(!compile(sym::mul(sym::num(2.0), y(3))).reads_only(&[true; 3]));
        assert!(!compile(y(2)).reads_only(&[true, true]));
        assert!(compile(sym::num(1.0)).reads_only(&[]));
    }

    /// Spring forces `k*(y[i] - y[i+1])` shared by a first list of equations and a second one
    /// n rows later, as an assembled chain has them: the operations per spring must not grow
    /// with n (they would if sharing were lost beyond the table of recent operations).
    #[test]
    fn subexpressions_n_rows_apart_are_shared_at_any_size() {
        let ops_for = |n: usize| {
            let force =
                |i: usize| sym::mul(sym::num(1000.0), sym::sub(Expr::Var(i), Expr::Var(i + 1)));
            let mut exprs: Vec<Expr> = (0..n)
                .map(|i| sym::add(force(i), Expr::Var(n + 1 + i)))
                .collect();
            exprs.extend(
                (0..n).map(|i| sym::sub(force(i), sym::mul(sym::num(0.05), Expr::Var(n + 1 + i)))),
            );
            Tape::compile(&exprs, &|k| Slot::Y(k)).unwrap().op_count()
        };
        let (small, double) = (ops_for(100), ops_for(200));
        let per_spring = double - small;
        assert_eq!(ops_for(100_000), small + (100_000 - 100) / 100 * per_spring);
    }

    #[test]
    fn tape_agrees_with_the_tree_walk_and_shares_subexpressions() {
        let text = "sin(x)*cos(x) + sin(x)^2 - x/(1 + y) + max(x, y) + 2^y";
        let e = parse(text).unwrap().substitute(&mut |n| match n {
            Expr::Name(s) if s.as_str() == "x" => Some(Expr::Var(0)),
            Expr::Name(s) if s.as_str() == "y" => Some(Expr::Var(1)),
            _ => None,
        });
        let slot = |k: usize| if k == 0 { Slot::Y(0) } else { Slot::Yp(0) };
        let mut tape = Tape::compile(std::slice::from_ref(&e), &slot).unwrap();
        let mut out = [0.0];
        tape.eval(0.0, &[0.4], &[1.7], &mut out);
        let walk = e
            .eval(&mut |l| match l {
                Expr::Var(0) => Some(0.4),
                Expr::Var(1) => Some(1.7),
                _ => None,
            })
            .unwrap();
        assert!((out[0] - walk).abs() < 1e-14);
        // sin(x) is computed once.
        let sins = tape
            .ops
            .iter()
            .filter(|o| matches!(o, Inst::Call(Func::Sin, ..)))
            .count();
        assert_eq!(sins, 1);
    }

    #[test]
    fn locked_functions_follow_their_mode_not_their_argument() {
        // abs(x0) and max(x0, 1) share nothing but the variable; each gets a mode.
        let e = parse("abs(x) + max(x, 1)")
            .unwrap()
            .substitute(&mut |n| match n {
                Expr::Name(s) if s.as_str() == "x" => Some(Expr::Var(0)),
                _ => None,
            });
        let mut modes = ModeTable::default();
        let mut tape = Tape::compile_locked(&[e], &|_| Slot::Y(0), &mut modes).unwrap();
        assert_eq!(modes.arguments.len(), 2);
        let mut out = [0.0];
        // On the branches x > 0 and x > 1, evaluated at x = -2: the smooth continuations.
        tape.eval_in_modes(0.0, &[-2.0], &[], &[1.0, 1.0], &mut out);
        assert_eq!(out[0], -2.0 + -2.0);
        // Free modes (0) evaluate as written.
        tape.eval_in_modes(0.0, &[-2.0], &[], &[0.0, 0.0], &mut out);
        assert_eq!(out[0], 2.0 + 1.0);
    }

    /// A friction's law as the components write it, `(1 - m^2)*stuck + m^2*sliding`: the
    /// operations of the mode alone are evaluated again exactly when the modes change, so the
    /// value always follows the modes of this evaluation.
    #[test]
    fn operations_of_the_modes_alone_follow_every_change_of_mode() {
        let m = sym::call(Func::Mode, vec![sym::num(0.0)]);
        let m2 = sym::mul(m.clone(), m.clone());
        let e = sym::add(
            sym::mul(sym::sub(sym::num(1.0), m2.clone()), Expr::Var(0)),
            sym::mul(m2, sym::mul(sym::num(3.0), Expr::Var(1))),
        );
        let mut table = ModeTable::default();
        let mut tape = Tape::compile_locked(&[e], &|k| Slot::Y(k), &mut table).unwrap();
        assert!(
            tape.invariant >= 3,
            "1, the mode, its square and 1 - m^2 come first"
        );
        let mut out = [0.0];
        for (mode, y, want) in [
            (1.0, [2.0, 5.0], 15.0),
            (1.0, [7.0, 1.0], 3.0),
            (0.0, [7.0, 1.0], 7.0),
            (0.0, [4.0, 1.0], 4.0),
            (-1.0, [4.0, 2.0], 6.0),
            (1.0, [4.0, 2.0], 6.0),
        ] {
            tape.eval_in_modes(0.0, &y, &[], &[mode], &mut out);
            assert_eq!(out[0], want, "mode {mode}, y {y:?}");
        }
        // Without modes the mode reads as NaN, and so does the value.
        tape.eval_in_modes(0.0, &[1.0, 1.0], &[], &[], &mut out);
        assert!(out[0].is_nan());
    }

    #[test]
    fn unresolved_names_are_reported() {
        let e = parse("a + 1").unwrap();
        let err = Tape::compile(&[e], &|_| Slot::Const(0.0)).unwrap_err();
        assert!(err.contains("`a`"));
    }
}

//! Symbolic algebra on the expression IR: simplifying constructors, partial and total
//! derivatives, and linear forms.
//!
//! Contract: every function here returns a simplified tree (constants folded, `0*x`, `1*x`,
//! `x+0`, `x^1` removed), so a derivative that vanishes structurally is the number 0 and drops
//! out of the incidence (an inductor with L = 0 has no derivative term). Derivatives follow the
//! chain rule through every [`Func`]; functions that are piecewise constant (`floor`, `step`,
//! `sign`) have derivative 0, `abs` has `sign`. Variables are `Expr::Var(k)`; `Expr::Der` must
//! already have been replaced by derivative variables (the equations stage does that).

// Guards such as `if x == 0.0` read as the algebra they state (and match -0.0 too).
#![allow(clippy::redundant_guards)]

use crate::expr::{BinOp, Expr, Func, Shared};
use rustc_hash::{FxHashMap, FxHashSet};
use std::borrow::Cow;

pub fn num(v: f64) -> Expr {
    Expr::num(v)
}

pub fn as_num(e: &Expr) -> Option<f64> {
    match e {
        Expr::Num { value, .. } => Some(*value),
        _ => None,
    }
}

pub fn neg(a: Expr) -> Expr {
    match a {
        Expr::Num { value, .. } => num(-value),
        Expr::Neg(inner) => *inner,
        other => Expr::Neg(Box::new(other)),
    }
}

pub fn add(a: Expr, b: Expr) -> Expr {
    match (as_num(&a), as_num(&b)) {
        (Some(x), Some(y)) => num(x + y),
        (Some(x), _) if x == 0.0 => b,
        (_, Some(y)) if y == 0.0 => a,
        _ => match b {
            Expr::Neg(inner) => Expr::bin(BinOp::Sub, a, *inner),
            b => Expr::bin(BinOp::Add, a, b),
        },
    }
}

pub fn sub(a: Expr, b: Expr) -> Expr {
    match (as_num(&a), as_num(&b)) {
        (Some(x), Some(y)) => num(x - y),
        (Some(x), _) if x == 0.0 => neg(b),
        (_, Some(y)) if y == 0.0 => a,
        _ => match b {
            Expr::Neg(inner) => Expr::bin(BinOp::Add, a, *inner),
            b => Expr::bin(BinOp::Sub, a, b),
        },
    }
}

pub fn mul(a: Expr, b: Expr) -> Expr {
    match (as_num(&a), as_num(&b)) {
        (Some(x), Some(y)) => num(x * y),
        (Some(x), _) | (_, Some(x)) if x == 0.0 => num(0.0),
        (Some(x), _) if x == 1.0 => b,
        (_, Some(y)) if y == 1.0 => a,
        (Some(x), _) if x == -1.0 => neg(b),
        (_, Some(y)) if y == -1.0 => neg(a),
        _ => match (a, b) {
            (Expr::Neg(x), Expr::Neg(y)) => mul(*x, *y),
            (Expr::Neg(x), y) => neg(mul(*x, y)),
            (x, Expr::Neg(y)) => neg(mul(x, *y)),
            // Numbers first, and folded together: 2*(3*x) = 6*x.
            (x, y) if as_num(&y).is_some() => mul(y, x),
            (Expr::Num { value, .. }, Expr::Bin(BinOp::Mul, pq)) if as_num(&pq[0]).is_some() => {
                let [p, q] = *pq;
                mul(num(value * as_num(&p).unwrap_or(1.0)), q)
            }
            (x, y) => Expr::bin(BinOp::Mul, x, y),
        },
    }
}

pub fn div(a: Expr, b: Expr) -> Expr {
    match (as_num(&a), as_num(&b)) {
        (Some(x), Some(y)) if y != 0.0 => num(x / y),
        (Some(x), _) if x == 0.0 => num(0.0),
        (_, Some(y)) if y == 1.0 => a,
        (_, Some(y)) if y == -1.0 => neg(a),
        _ => match (a, b) {
            (Expr::Neg(x), y) => neg(div(*x, y)),
            (x, y) => Expr::bin(BinOp::Div, x, y),
        },
    }
}

pub fn pow(a: Expr, b: Expr) -> Expr {
    match (as_num(&a), as_num(&b)) {
        (Some(x), Some(y)) => num(x.powf(y)),
        (_, Some(y)) if y == 1.0 => a,
        (_, Some(y)) if y == 0.0 => num(1.0),
        _ => Expr::bin(BinOp::Pow, a, b),
    }
}

pub fn call(f: Func, args: Vec<Expr>) -> Expr {
    if args.iter().all(|a| as_num(a).is_some()) {
        let a = args.first().and_then(as_num).unwrap_or(0.0);
        let b = args.get(1).and_then(as_num).unwrap_or(0.0);
        let v = f.apply(a, b);
        if v.is_finite() {
            return num(v);
        }
    }
    Expr::Call(f, args.into())
}

fn bin(op: BinOp, a: Expr, b: Expr) -> Expr {
    match op {
        BinOp::Add => add(a, b),
        BinOp::Sub => sub(a, b),
        BinOp::Mul => mul(a, b),
        BinOp::Div => div(a, b),
        BinOp::Pow => pow(a, b),
    }
}

/// Whether rebuilding `e` with the simplifying constructors ([`map_vars`] with every variable
/// kept) gives `e` back unchanged. Each arm states when its constructor returns
/// its operands as they are. It walks the tree without allocating, so that a replacement that is
/// already resolved is not rebuilt to find that out.
pub fn is_simplified(e: &Expr) -> bool {
    let zero = |x: Option<f64>| x.is_some_and(|v| v == 0.0);
    let is = |x: Option<f64>, c: f64| x.is_some_and(|v| v == c);
    let is_neg = |e: &Expr| matches!(e, Expr::Neg(_));
    match e {
        Expr::Neg(a) => !matches!(**a, Expr::Num { .. } | Expr::Neg(_)) && is_simplified(a),
        Expr::Bin(op, ab) => {
            let [a, b] = &**ab;
            let (x, y) = (as_num(a), as_num(b));
            let both = x.is_some() && y.is_some();
            // When the constructor returns something else than `Bin(op, a, b)`.
            let changes = match op {
                BinOp::Add | BinOp::Sub => both || zero(x) || zero(y) || is_neg(b),
                BinOp::Mul => {
                    both || zero(x)
                        || zero(y)
                        || is(x, 1.0)
                        || is(x, -1.0)
                        || is_neg(a)
                        || is_neg(b)
                        // numbers go first, and fold into a product that starts with one
                        || y.is_some()
                        || (x.is_some()
                            && matches!(b, Expr::Bin(BinOp::Mul, pq) if as_num(&pq[0]).is_some()))
                }
                BinOp::Div => {
                    (x.is_some() && y.is_some_and(|v| v != 0.0))
                        || zero(x)
                        || is(y, 1.0)
                        || is(y, -1.0)
                        || is_neg(a)
                }
                BinOp::Pow => both || is(y, 1.0) || is(y, 0.0),
            };
            !changes && is_simplified(a) && is_simplified(b)
        }
        Expr::Call(f, args) => {
            let folds = args.iter().all(|a| as_num(a).is_some()) && {
                let a = args.first().and_then(as_num).unwrap_or(0.0);
                let b = args.get(1).and_then(as_num).unwrap_or(0.0);
                f.apply(a, b).is_finite()
            };
            !folds && args.iter().all(is_simplified)
        }
        // What a shared subtree holds is simplified (its builders' invariant), and the
        // constructors take it as it is.
        _ => true,
    }
}

/// Rebuilds a tree bottom-up with the simplifying constructors. A shared subtree is kept as it
/// is: it is simplified already.
pub fn simplify(e: &Expr) -> Expr {
    match e {
        Expr::Num { value, .. } => num(*value),
        Expr::Neg(a) => neg(simplify(a)),
        Expr::Bin(op, ab) => {
            let [a, b] = &**ab;
            bin(*op, simplify(a), simplify(b))
        }
        Expr::Call(f, args) => call(*f, args.iter().map(simplify).collect()),
        other => other.clone(),
    }
}

/// Replaces every `Var(k)` by `f(k)`, simplifying as it goes; each shared subtree is mapped
/// once, and the results share it again.
pub fn map_vars(e: &Expr, f: &mut impl FnMut(usize) -> Expr) -> Expr {
    fn go(e: &Expr, f: &mut impl FnMut(usize) -> Expr, done: &mut FxHashMap<usize, Expr>) -> Expr {
        match e {
            Expr::Var(k) => f(*k),
            Expr::Neg(a) => neg(go(a, f, done)),
            Expr::Bin(op, ab) => {
                let [a, b] = &**ab;
                let a = go(a, f, done);
                bin(*op, a, go(b, f, done))
            }
            Expr::Call(func, args) => call(*func, args.iter().map(|a| go(a, f, done)).collect()),
            Expr::Shared(s) => {
                if let Some(m) = done.get(&s.key()) {
                    return m.clone();
                }
                let m = shared(go(s, f, done));
                done.insert(s.key(), m.clone());
                m
            }
            other => other.clone(),
        }
    }
    go(e, f, &mut FxHashMap::default())
}

/// Calls `f` on every variable index in the tree, with repeats, but once for each shared
/// subtree however many times it is met.
pub fn visit_vars(e: &Expr, f: &mut impl FnMut(usize)) {
    fn go(e: &Expr, f: &mut impl FnMut(usize), seen: &mut FxHashSet<usize>) {
        match e {
            Expr::Var(k) => f(*k),
            Expr::Neg(a) => go(a, f, seen),
            Expr::Bin(_, ab) => {
                let [a, b] = &**ab;
                go(a, f, seen);
                go(b, f, seen);
            }
            Expr::Call(_, args) => args.iter().for_each(|a| go(a, f, seen)),
            Expr::Shared(s) if seen.insert(s.key()) => go(s, f, seen),
            _ => {}
        }
    }
    go(e, f, &mut FxHashSet::default())
}

/// The sorted, distinct variables of a tree.
pub fn vars_of(e: &Expr) -> Vec<usize> {
    let mut v = Vec::new();
    visit_vars(e, &mut |k| v.push(k));
    v.sort_unstable();
    v.dedup();
    v
}

/// Subtrees from this many nodes are shared when a derivative would copy them; smaller ones
/// are copied, which costs less than the sharing (a network's residuals are all smaller, and
/// their derivatives are exactly what they were before sharing existed).
const SHARE_FROM: usize = 16;

/// `e` held as a shared subtree, unless it is a number or a leaf (which are copied) or shared
/// already.
pub fn share(e: Expr) -> Expr {
    shared(e)
}

/// Whether `e` has a kink: a function whose branch a residual tape locks to a mode (`abs`,
/// `sign`, `step`, `min`, `max`, a hybrid element's `mode`), or `floor`.
pub fn has_kink(e: &Expr) -> bool {
    fn go(e: &Expr, seen: &mut FxHashSet<usize>) -> bool {
        match e {
            Expr::Call(f, args) => {
                matches!(
                    f,
                    Func::Abs
                        | Func::Sign
                        | Func::Step
                        | Func::Min
                        | Func::Max
                        | Func::Mode
                        | Func::Floor
                ) || args.iter().any(|a| go(a, seen))
            }
            Expr::Neg(a) => go(a, seen),
            Expr::Bin(_, ab) => ab.iter().any(|a| go(a, seen)),
            Expr::Shared(s) => seen.insert(s.key()) && go(s, seen),
            _ => false,
        }
    }
    go(e, &mut FxHashSet::default())
}

fn shared(e: Expr) -> Expr {
    match e {
        Expr::Neg(_) | Expr::Bin(..) | Expr::Call(..) => Expr::Shared(Shared::new(e)),
        other => other,
    }
}

/// The number of nodes of `e` up to `cap`, a shared subtree counting as one.
fn size_up_to(e: &Expr, cap: usize) -> usize {
    count_up_to(e, cap, false)
}

/// The number of nodes of `e` written out (each shared subtree where it is used), up to `cap`.
pub fn written_size_up_to(e: &Expr, cap: usize) -> usize {
    count_up_to(e, cap, true)
}

/// Nodes of `e` up to `cap`, into shared subtrees when `through_shared` (else each is one).
fn count_up_to(e: &Expr, cap: usize, through_shared: bool) -> usize {
    fn go(e: &Expr, cap: usize, through: bool, n: &mut usize) {
        *n += 1;
        if *n >= cap {
            return;
        }
        match e {
            Expr::Neg(a) => go(a, cap, through, n),
            Expr::Bin(_, ab) => ab.iter().for_each(|x| go(x, cap, through, n)),
            Expr::Call(_, args) => args.iter().for_each(|x| go(x, cap, through, n)),
            Expr::Shared(s) if through => go(s, cap, through, n),
            _ => {}
        }
    }
    let mut n = 0;
    go(e, cap, through_shared, &mut n);
    n.min(cap)
}

/// `e` with every subtree of [`SHARE_FROM`] nodes or more held as a shared one, so that a
/// derivative copies at most that many nodes of it anywhere. Borrowed when `e` is smaller.
fn shared_form(e: &Expr) -> Cow<'_, Expr> {
    /// The rebuilt tree and its size with shared subtrees counting one.
    fn go(e: &Expr) -> (Expr, usize) {
        let operand = |x: &Expr| {
            let (x, n) = go(x);
            if n >= SHARE_FROM {
                (shared(x), 1)
            } else {
                (x, n)
            }
        };
        match e {
            Expr::Neg(a) => {
                let (a, n) = operand(a);
                (Expr::Neg(Box::new(a)), n + 1)
            }
            Expr::Bin(op, ab) => {
                let [a, b] = &**ab;
                let ((a, na), (b, nb)) = (operand(a), operand(b));
                (Expr::bin(*op, a, b), na + nb + 1)
            }
            Expr::Call(f, args) => {
                let mut n = 1;
                let args = args
                    .iter()
                    .map(|x| {
                        let (x, m) = operand(x);
                        n += m;
                        x
                    })
                    .collect();
                (Expr::Call(*f, args), n)
            }
            other => (other.clone(), 1),
        }
    }
    if size_up_to(e, SHARE_FROM) < SHARE_FROM {
        Cow::Borrowed(e)
    } else {
        Cow::Owned(go(e).0)
    }
}

/// What a partial derivative is taken with respect to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wrt {
    Var(usize),
    Time,
}

/// `mul(d, e.clone())` (`mul(e.clone(), d)` when `d_first` is false), copying `e` only when the
/// product does not fold to a number: differentiating a network's long sums for one unknown
/// multiplies most operands by a zero derivative, and copying them made that quadratic in depth.
fn mul_copying(d: Expr, e: &Expr, d_first: bool) -> Expr {
    // The first two arms of `mul`, which are symmetric in its operands.
    match (as_num(&d), as_num(e)) {
        (Some(x), Some(y)) => num(x * y),
        (Some(x), _) | (_, Some(x)) if x == 0.0 => num(0.0),
        _ if d_first => mul(d, e.clone()),
        _ => mul(e.clone(), d),
    }
}

/// The partial derivative of `e` with respect to one variable or to explicit time.
pub fn diff(e: &Expr, wrt: Wrt) -> Expr {
    Derivatives::of(e).wrt(wrt)
}

/// The partial derivatives of one expression. Its subtrees are shared once, here, so that
/// each derivative refers to them instead of copying: the derivatives' size and the time to
/// take them are linear in the size of `e` (with each shared subtree counted once), and so
/// are those of the derivatives' derivatives. Within one derivative each shared subtree is
/// differentiated once.
pub struct Derivatives<'e> {
    form: Cow<'e, Expr>,
}

impl<'e> Derivatives<'e> {
    pub fn of(e: &'e Expr) -> Derivatives<'e> {
        Derivatives {
            form: shared_form(e),
        }
    }

    pub fn wrt(&self, wrt: Wrt) -> Expr {
        differentiate(&self.form, wrt, &mut FxHashMap::default())
    }

    /// The variables the expression mentions, sorted and distinct.
    pub fn vars(&self) -> Vec<usize> {
        vars_of(&self.form)
    }
}

fn differentiate(e: &Expr, wrt: Wrt, done: &mut FxHashMap<usize, Expr>) -> Expr {
    match e {
        Expr::Shared(s) => {
            if let Some(d) = done.get(&s.key()) {
                return d.clone();
            }
            let d = differentiate(s, wrt, done);
            let d = if size_up_to(&d, SHARE_FROM) >= SHARE_FROM {
                shared(d)
            } else {
                d
            };
            done.insert(s.key(), d.clone());
            d
        }
        Expr::Num { .. } | Expr::Name(_) | Expr::Ref(_) | Expr::Der(_) => num(0.0),
        Expr::Var(k) => num(if wrt == Wrt::Var(*k) { 1.0 } else { 0.0 }),
        Expr::Time => num(if wrt == Wrt::Time { 1.0 } else { 0.0 }),
        Expr::Neg(a) => neg(differentiate(a, wrt, done)),
        Expr::Bin(op, ab) => {
            let [a, b] = &**ab;
            let (da, db) = (differentiate(a, wrt, done), differentiate(b, wrt, done));
            match op {
                BinOp::Add => add(da, db),
                BinOp::Sub => sub(da, db),
                BinOp::Mul => add(mul_copying(da, b, true), mul_copying(db, a, false)),
                // (a/b)' = a'/b - a*b'/b^2
                BinOp::Div => {
                    let first = match (as_num(&da), as_num(b)) {
                        (Some(x), Some(y)) if y != 0.0 => num(x / y),
                        (Some(x), _) if x == 0.0 => num(0.0),
                        _ => div(da, b.clone()),
                    };
                    let numerator = mul_copying(db, a, false);
                    let second = match as_num(&numerator) {
                        // What `div` folds 0/b^2 to when b is not a number.
                        Some(x) if x == 0.0 && as_num(b).is_none() => num(0.0),
                        _ => div(numerator, pow(b.clone(), num(2.0))),
                    };
                    sub(first, second)
                }
                BinOp::Pow => {
                    let (a, b) = (a.clone(), b.clone());
                    match as_num(&b) {
                        Some(c) => mul(mul(num(c), pow(a, num(c - 1.0))), da),
                        None => {
                            // (a^b)' = a^b * (b'*log(a) + b*a'/a)
                            let whole = pow(a.clone(), b.clone());
                            let inner = add(
                                mul(db, call(Func::Log, vec![a.clone()])),
                                div(mul(b, da), a),
                            );
                            mul(whole, inner)
                        }
                    }
                }
            }
        }
        Expr::Call(f, args) => {
            let da = differentiate(args.first().unwrap_or(&num(0.0)), wrt, done);
            let db = args.get(1).map(|b| differentiate(b, wrt, done));
            // A derivative that vanishes, found before the argument is copied into `cos(a)` and
            // the like: nested calls copied every argument only to multiply it by zero, cubic in
            // the nesting depth. The values are what the constructors below fold to when `a` is
            // not a number (`neg` of a zero product is -0).
            let zero = |d: &Expr| as_num(d).is_some_and(|x| x == 0.0);
            if zero(&da)
                && db.as_ref().is_none_or(zero)
                && args.first().is_some_and(|a| as_num(a).is_none())
            {
                return num(if matches!(f, Func::Cos | Func::Acos) {
                    -0.0
                } else {
                    0.0
                });
            }
            let a = args.first().cloned().unwrap_or_else(|| num(0.0));
            let one = || num(1.0);
            match f {
                Func::Sin => mul(call(Func::Cos, vec![a]), da),
                Func::Cos => neg(mul(call(Func::Sin, vec![a]), da)),
                Func::Tan => div(da, pow(call(Func::Cos, vec![a]), num(2.0))),
                Func::Asin => div(da, call(Func::Sqrt, vec![sub(one(), pow(a, num(2.0)))])),
                Func::Acos => neg(div(
                    da,
                    call(Func::Sqrt, vec![sub(one(), pow(a, num(2.0)))]),
                )),
                Func::Atan => div(da, add(one(), pow(a, num(2.0)))),
                Func::Sinh => mul(call(Func::Cosh, vec![a]), da),
                Func::Cosh => mul(call(Func::Sinh, vec![a]), da),
                Func::Tanh => mul(sub(one(), pow(call(Func::Tanh, vec![a]), num(2.0))), da),
                Func::Exp => mul(call(Func::Exp, vec![a]), da),
                Func::Log => div(da, a),
                Func::Sqrt => div(da, mul(num(2.0), call(Func::Sqrt, vec![a]))),
                Func::Abs => mul(call(Func::Sign, vec![a]), da),
                Func::NoEvent => call(Func::NoEvent, vec![da]),
                Func::Floor | Func::Step | Func::Sign | Func::Mode => num(0.0),
                Func::Min | Func::Max => {
                    let b = args.get(1).cloned().unwrap_or_else(|| num(0.0));
                    let db = db.unwrap_or_else(|| num(0.0));
                    // The branch that is selected carries the derivative.
                    let first = if *f == Func::Min {
                        call(Func::Step, vec![sub(b, a)])
                    } else {
                        call(Func::Step, vec![sub(a, b)])
                    };
                    add(mul(first.clone(), da), mul(sub(one(), first), db))
                }
            }
        }
    }
}

/// The total time derivative `sum_k de/dx_k * der(x_k) + de/dt`; `der_var(k)` gives (creating it
/// when needed) the variable that stands for the derivative of variable k.
pub fn time_derivative(e: &Expr, der_var: &mut impl FnMut(usize) -> usize) -> Expr {
    let d = Derivatives::of(e);
    let mut total = d.wrt(Wrt::Time);
    for k in d.vars() {
        let partial = d.wrt(Wrt::Var(k));
        if as_num(&partial) != Some(0.0) {
            total = add(total, mul(partial, Expr::Var(der_var(k))));
        }
    }
    total
}

/// `e` as `sum(c_k * x_k) + c0` when it is linear with constant coefficients.
pub fn linear_form(e: &Expr) -> Option<(Vec<(usize, f64)>, f64)> {
    let mut terms = Vec::new();
    let c0 = linear_form_into(e, &mut terms)?;
    Some((terms, c0))
}

/// [`linear_form`] into a buffer the caller reuses (`terms` is cleared first): a pass over
/// every equation of a large network then allocates nothing per equation.
pub fn linear_form_into(e: &Expr, terms: &mut Vec<(usize, f64)>) -> Option<f64> {
    fn go(e: &Expr, scale: f64, terms: &mut Vec<(usize, f64)>, c0: &mut f64) -> bool {
        match e {
            Expr::Num { value, .. } => {
                *c0 += scale * value;
                true
            }
            Expr::Var(k) => {
                terms.push((*k, scale));
                true
            }
            Expr::Neg(a) => go(a, -scale, terms, c0),
            // Read through: a replacement shared into several residuals is linear in each.
            Expr::Shared(s) => go(s, scale, terms, c0),
            Expr::Bin(BinOp::Add, ab) => {
                let [a, b] = &**ab;
                go(a, scale, terms, c0) && go(b, scale, terms, c0)
            }
            Expr::Bin(BinOp::Sub, ab) => {
                let [a, b] = &**ab;
                go(a, scale, terms, c0) && go(b, -scale, terms, c0)
            }
            Expr::Bin(BinOp::Mul, ab) => {
                let [a, b] = &**ab;
                match (as_num(a), as_num(b)) {
                    (Some(x), _) => go(b, scale * x, terms, c0),
                    (_, Some(y)) => go(a, scale * y, terms, c0),
                    _ => false,
                }
            }
            Expr::Bin(BinOp::Div, ab) => {
                let [a, b] = &**ab;
                match as_num(b) {
                    Some(y) if y != 0.0 => go(a, scale / y, terms, c0),
                    _ => false,
                }
            }
            _ => false,
        }
    }
    terms.clear();
    let mut c0 = 0.0;
    if !go(e, 1.0, terms, &mut c0) {
        return None;
    }
    // Stable, then each run added up in the order its terms came.
    terms.sort_by_key(|t| t.0);
    terms.dedup_by(|later, kept| {
        let same = later.0 == kept.0;
        if same {
            kept.1 += later.1;
        }
        same
    });
    terms.retain(|t| t.1 != 0.0);
    Some(c0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expr::parse;

    fn eval_at(e: &Expr, xs: &[f64], t: f64) -> f64 {
        e.eval(&mut |leaf| match leaf {
            Expr::Var(k) => xs.get(*k).copied(),
            Expr::Time => Some(t),
            _ => None,
        })
        .unwrap()
    }

    /// Parses with x0, x1 as variables.
    fn vars(text: &str) -> Expr {
        let e = parse(text).unwrap();
        e.substitute(&mut |n| match n {
            Expr::Name(s) if s.as_str() == "x" => Some(Expr::Var(0)),
            Expr::Name(s) if s.as_str() == "y" => Some(Expr::Var(1)),
            Expr::Name(s) if s.as_str() == "t" => Some(Expr::Time),
            _ => None,
        })
    }

    #[test]
    fn derivatives_match_central_differences() {
        let cases = [
            "sin(x)*cos(y) + x^3",
            "tanh(x/0.3)*abs(y) + exp(-x^2)",
            "x/y - sqrt(x*y)",
            "atan(x) + asin(x/4) + acos(x/5) + log(y) + tan(x)",
            "sinh(x)*cosh(y) + x^y",
            "min(x, y) + max(x, 2*y) + floor(x) + step(x - 1)",
            "(x - y)^2 * t + sin(t*x)",
        ];
        let (x, y, t) = (0.7, 1.3, 0.4);
        for text in cases {
            let e = vars(text);
            for (wrt, i) in [(Wrt::Var(0), 0), (Wrt::Var(1), 1), (Wrt::Time, 2)] {
                let d = diff(&e, wrt);
                let h = 1e-6;
                let mut p = [x, y, t];
                let mut m = [x, y, t];
                p[i] += h;
                m[i] -= h;
                let fd = (eval_at(&e, &p[..2], p[2]) - eval_at(&e, &m[..2], m[2])) / (2.0 * h);
                let exact = eval_at(&d, &[x, y], t);
                assert!(
                    (fd - exact).abs() <= 1e-6 * (1.0 + exact.abs()),
                    "d/d{wrt:?} of {text}: {exact} vs difference quotient {fd} ({d})"
                );
            }
        }
    }

    #[test]
    fn simplification_removes_vanishing_terms() {
        // An inductor with L = 0: 0*der(i) disappears.
        let e = simplify(&vars("x - (2*y + 0*x)"));
        assert_eq!(e.to_string(), "x0 - 2*x1");
        assert_eq!(simplify(&vars("--x * 1 + 0")).to_string(), "x0");
        assert_eq!(diff(&vars("3*x + y"), Wrt::Var(0)).to_string(), "3");
        assert_eq!(diff(&vars("y^2"), Wrt::Var(0)).to_string(), "0");
    }

    #[test]
    fn time_derivative_uses_the_derivative_variables() {
        // d/dt (x - r*cos(y)*x) with der(x) = x2, der(y) = x3.
        let e = vars("x - 0.002*cos(y)*x");
        let d = time_derivative(&e, &mut |k| k + 2);
        let at = [0.5, 0.3, 2.0, 7.0];
        let expect = 2.0 - 0.002 * (-(0.3f64).sin() * 7.0 * 0.5 + 0.3f64.cos() * 2.0);
        assert!((eval_at(&d, &at, 0.0) - expect).abs() < 1e-12, "{d}");
    }

    #[test]
    fn linear_forms() {
        let (terms, c0) = linear_form(&vars("x - (y*2 - 3)/2")).unwrap();
        assert_eq!(terms, vec![(0, 1.0), (1, -1.0)]);
        assert_eq!(c0, 1.5);
        assert!(linear_form(&vars("x*y")).is_none());
    }

    fn any_expr() -> impl proptest::strategy::Strategy<Value = Expr> {
        use proptest::prelude::*;
        // Numbers the constructors treat specially, and a few they do not.
        let leaf = prop_oneof![
            prop::sample::select(vec![0.0, -0.0, 1.0, -1.0, 2.0, 0.5, -3.0, f64::INFINITY])
                .prop_map(num),
            (0usize..3).prop_map(Expr::Var),
            Just(Expr::Time),
        ];
        leaf.prop_recursive(5, 64, 2, |inner| {
            let op = prop::sample::select(vec![
                BinOp::Add,
                BinOp::Sub,
                BinOp::Mul,
                BinOp::Div,
                BinOp::Pow,
            ]);
            let func = prop::sample::select(vec![Func::Sin, Func::Log, Func::Sqrt, Func::Max]);
            prop_oneof![
                inner.clone().prop_map(|a| Expr::Neg(Box::new(a))),
                (op, inner.clone(), inner.clone()).prop_map(|(op, a, b)| Expr::bin(op, a, b)),
                (func, proptest::collection::vec(inner, 1..3))
                    .prop_map(|(f, args)| Expr::Call(f, args.into())),
            ]
        })
    }

    proptest::proptest! {
        // 4000 cases unless PROPTEST_CASES says otherwise (`make explore`).
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(
            std::env::var("PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(4000)
        ))]
        // Raw trees (most not simplified) and their simplified forms: `is_simplified` says
        // exactly whether a rebuild changes the tree.
        #[test]
        fn is_simplified_says_whether_a_rebuild_changes_the_tree(e in any_expr()) {
            for e in [simplify(&e), e] {
                let rebuilt = map_vars(&e, &mut Expr::Var);
                let same = format!("{rebuilt:?}") == format!("{e:?}");
                proptest::prop_assert_eq!(is_simplified(&e), same, "{:?}", e);
            }
        }
    }
}

#[cfg(test)]
mod sharing {
    use super::*;
    use crate::equations::tape::{Slot, Tape};

    /// Distinct nodes: each shared subtree counted once.
    fn dag_size(e: &Expr, seen: &mut FxHashSet<usize>) -> usize {
        1 + match e {
            Expr::Neg(a) => dag_size(a, seen),
            Expr::Bin(_, ab) => dag_size(&ab[0], seen) + dag_size(&ab[1], seen),
            Expr::Call(_, args) => args.iter().map(|a| dag_size(a, seen)).sum(),
            Expr::Shared(s) if seen.insert(s.key()) => dag_size(s, seen),
            _ => 0,
        }
    }

    fn size(e: &Expr) -> usize {
        dag_size(e, &mut FxHashSet::default())
    }

    /// `sin(sin(...sin(x0)...)) * x1`, `depth` calls deep.
    fn nested(depth: usize) -> Expr {
        let mut e = Expr::Var(0);
        for _ in 0..depth {
            e = call(Func::Sin, vec![e]);
        }
        mul(e, Expr::Var(1))
    }

    /// The first and second derivatives of a value nested 10^4 deep, as a 7 GB transformer
    /// ratio of 1000 levels once needed: their size grows linearly with the depth (copies made
    /// it quadratic and cubic), and the tape that evaluates them agrees with the chain rule.
    #[test]
    fn derivatives_of_deep_nesting_are_linear_in_the_depth_and_right() {
        std::thread::Builder::new()
            .stack_size(256 << 20)
            .spawn(|| {
                let sizes = |depth: usize| {
                    let e = nested(depth);
                    let d1 = diff(&e, Wrt::Var(0));
                    let d2 = diff(&d1, Wrt::Var(0));
                    (size(&d1), size(&d2), d1, d2)
                };
                let (a1, a2, ..) = sizes(1_000);
                let (b1, b2, d1, d2) = sizes(10_000);
                // Ten times the depth, ten times the size (up to where the sharing starts).
                assert!(b1 <= 11 * a1 && b2 <= 11 * a2, "{a1} {b1} {a2} {b2}");
                assert!(b1 < 20 * 10_000 && b2 < 200 * 10_000, "{b1} {b2}");

                // d/dx f^n(x) = prod cos(f^k(x)), and the second derivative by the product rule
                // on that, summed level by level (s_k = sin^k(x), p = prod cos(s_k)).
                let (x, y) = (0.7f64, 1.3f64);
                let (mut s, mut p, mut dp) = (x, 1.0f64, 0.0f64);
                for _ in 0..10_000 {
                    // (p*cos(s))' = p'*cos(s) - p*sin(s)*s', and s' = p.
                    dp = dp * s.cos() - p * s.sin() * p;
                    p *= s.cos();
                    s = s.sin();
                }
                let slot = |k: usize| Slot::Y(k);
                let mut tape = Tape::compile([&d1, &d2], &slot).unwrap();
                assert!(tape.op_count() < 40 * 10_000, "{}", tape.op_count());
                let mut out = [0.0; 2];
                tape.eval(0.0, &[x, y], &[0.0, 0.0], &mut out);
                let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1e-300);
                assert!(close(out[0], p * y), "{} {}", out[0], p * y);
                assert!(close(out[1], dp * y), "{} {}", out[1], dp * y);
            })
            .unwrap()
            .join()
            .unwrap();
    }

    /// Small expressions are differentiated exactly as before sharing existed: nothing shared.
    #[test]
    fn small_expressions_share_nothing() {
        let e = mul(call(Func::Sin, vec![Expr::Var(0)]), Expr::Var(1));
        let d = diff(&e, Wrt::Var(0));
        let mut any = false;
        fn find(e: &Expr, any: &mut bool) {
            match e {
                Expr::Shared(_) => *any = true,
                Expr::Neg(a) => find(a, any),
                Expr::Bin(_, ab) => ab.iter().for_each(|x| find(x, any)),
                Expr::Call(_, args) => args.iter().for_each(|x| find(x, any)),
                _ => {}
            }
        }
        find(&d, &mut any);
        assert!(!any);
        assert_eq!(d.to_string(), "cos(x0)*x1");
    }
}

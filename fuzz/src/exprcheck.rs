//! The `expr` target's checks: value text -> `expr::parse` -> names as unknowns ->
//! `symbolic::simplify` and `symbolic::diff` -> `Display` -> `parse` again.
//!
//! What is asserted, each a property the code relies on or states:
//! 1. Nothing panics.
//! 2. `is_simplified` says exactly whether rebuilding with the simplifying constructors changes
//!    the tree (the property test in `equations/symbolic.rs`), for the parsed and the simplified tree.
//! 3. Simplifying keeps the value exactly, when every intermediate value of the original is
//!    finite and no product of constants is re-associated (`2*(3*x)` to `6*x`, the one rule that
//!    rounds): the other rules (`x + 0`, `1*x`, `x^1`, `-(-x)`, folding constants the way `eval`
//!    computes them...) are exact in IEEE arithmetic.
//! 4. A derivative with respect to an unknown the expression does not mention is the number 0
//!    (when every number in it is finite: 0*inf is NaN, and validation refuses non-finite
//!    values, E206), and a derivative mentions no unknown the expression does not.
//! 5. Printing gives text `parse` reads back (unless the text is over a size or depth limit),
//!    and, when every number prints exactly (`format_number` round-trips it) and is finite, the
//!    reparsed tree has the same value at the point, to the bit (NaN as NaN, -0 as 0): signs may
//!    move (`-2*x` reads back as `-(2*x)`), which IEEE negation does not round.
//! 6. The derivative agrees with a central difference where the function is visibly smooth there
//!    (two step sizes agree to 1e-7) and well scaled (no intermediate value over 1e6), to 1e-4
//!    relative; abs, floor, sign, step, min and max are left out.
//!
//! Known findings can be skipped so that fuzzing goes on past them (`BONDSIM_FUZZ_STRICT=1`
//! asserts them anyway): see [`KNOWN_PRINT_ASSOCIATIVITY`], now off (fixed).

use bondsim::equations::symbolic::{self as sym, Wrt};
use bondsim::expr::{self, BinOp, Expr, Func};

/// Finding 1 of the campaign: `Display` writes the right operand of `*` or `/` that is negative
/// (a negative number, or a negation) without parentheses, and the parser's unary minus takes the
/// whole product that follows: `x/(-2)/y` prints as `x/-2/y`, which reads back as `x/(-(2/y))`.
/// Fixed in 20f093b (a sign on the right of `*` or `/` is printed in parentheses): the switch
/// stays for a campaign on an older commit, where the round trip (5) is then skipped when the
/// printed text has `*-` or `/-`, unless strict.
pub const KNOWN_PRINT_ASSOCIATIVITY: bool = false;

fn strict() -> bool {
    static S: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *S.get_or_init(|| std::env::var_os("BONDSIM_FUZZ_STRICT").is_some())
}

/// The value of unknown k at the test point.
fn point_value(point: &[f64; 8], k: usize) -> f64 {
    point[k % 8] * (1.0 + (k / 8) as f64 * 0.1)
}

const T_VALUE: f64 = 0.37;

/// Evaluates with the unknowns at `point`; the flag says every intermediate value was finite.
fn eval(e: &Expr, point: &[f64; 8]) -> (f64, bool) {
    let mut finite = true;
    let v = eval_rec(e, point, &mut finite);
    (v, finite && v.is_finite())
}

fn eval_rec(e: &Expr, point: &[f64; 8], finite: &mut bool) -> f64 {
    let v = match e {
        Expr::Num { value, .. } => *value,
        Expr::Var(k) => point_value(point, *k),
        Expr::Time => T_VALUE,
        // Names are mapped to unknowns before evaluation; Der never appears here.
        Expr::Name(_) | Expr::Ref(_) | Expr::Der(_) => f64::NAN,
        Expr::Shared(a) => eval_rec(a, point, finite),
        Expr::Neg(a) => -eval_rec(a, point, finite),
        Expr::Bin(op, ab) => {
            let x = eval_rec(&ab[0], point, finite);
            let y = eval_rec(&ab[1], point, finite);
            match op {
                BinOp::Add => x + y,
                BinOp::Sub => x - y,
                BinOp::Mul => x * y,
                BinOp::Div => x / y,
                BinOp::Pow => x.powf(y),
            }
        }
        Expr::Call(f, args) => {
            let a = args
                .first()
                .map(|a| eval_rec(a, point, finite))
                .unwrap_or(f64::NAN);
            let b = args
                .get(1)
                .map(|b| eval_rec(b, point, finite))
                .unwrap_or(0.0);
            f.apply(a, b)
        }
    };
    if !v.is_finite() {
        *finite = false;
    }
    v
}

/// The largest magnitude of any intermediate value of `e` at the point.
fn largest_intermediate(e: &Expr, point: &[f64; 8]) -> f64 {
    let here = eval(e, point).0.abs();
    let below = match e {
        Expr::Shared(a) => largest_intermediate(a, point),
        Expr::Neg(a) => largest_intermediate(a, point),
        Expr::Bin(_, ab) => {
            largest_intermediate(&ab[0], point).max(largest_intermediate(&ab[1], point))
        }
        Expr::Call(_, args) => args
            .iter()
            .map(|a| largest_intermediate(a, point))
            .fold(0.0, f64::max),
        _ => 0.0,
    };
    here.max(below)
}

/// `Expr::eval`'s result, which must agree with [`eval`].
fn library_eval(e: &Expr, point: &[f64; 8]) -> Option<f64> {
    e.eval(&mut |x| match x {
        Expr::Var(k) => Some(point_value(point, *k)),
        Expr::Time => Some(T_VALUE),
        _ => None,
    })
}

fn same(a: f64, b: f64) -> bool {
    (a.is_nan() && b.is_nan()) || a == b
}

/// Names and references as unknowns (in order of first appearance), `t` as time; and names
/// `x<k>` (what `Display` prints for unknown k) back to unknown k.
fn map_names(e: &Expr, names: &mut Vec<String>) -> Expr {
    e.substitute(&mut |x| {
        let n = match x {
            Expr::Name(n) | Expr::Ref(n) => n.as_str(),
            _ => return None,
        };
        if n == "t" {
            return Some(Expr::Time);
        }
        let k = match names.iter().position(|m| m == n) {
            Some(k) => k,
            None => {
                names.push(n.to_string());
                names.len() - 1
            }
        };
        Some(Expr::Var(k))
    })
}

fn printed_back(e: &Expr) -> Expr {
    e.substitute(&mut |x| match x {
        Expr::Name(n) if n.as_str() == "t" => Some(Expr::Time),
        Expr::Name(n) => match n.strip_prefix('x').and_then(|k| k.parse::<usize>().ok()) {
            Some(k) => Some(Expr::Var(k)),
            None => panic!("printing made a name `{n}` that is not an unknown"),
        },
        Expr::Ref(n) => panic!("printing made a reference `{n}`"),
        _ => None,
    })
}

/// Whether `simplify` can re-associate a product of constants somewhere in `e`, which rounds
/// (and may overflow or underflow where the original did not). Conservative: it follows the
/// arms of `symbolic::mul` that can reach `c1*(c2*q) -> (c1*c2)*q`.
fn reassociates(e: &Expr) -> bool {
    fn strip(mut e: &Expr) -> &Expr {
        loop {
            match e {
                Expr::Neg(a) => e = a,
                Expr::Shared(a) => e = a,
                _ => return e,
            }
        }
    }
    fn starts_with_number(e: &Expr) -> bool {
        matches!(e, Expr::Bin(BinOp::Mul, pq) if sym::as_num(&pq[0]).is_some())
    }
    match e {
        Expr::Shared(a) => reassociates(a),
        Expr::Neg(a) => reassociates(a),
        Expr::Bin(op, ab) => {
            if reassociates(&ab[0]) || reassociates(&ab[1]) {
                return true;
            }
            if *op != BinOp::Mul {
                return false;
            }
            let (a, b) = (sym::simplify(&ab[0]), sym::simplify(&ab[1]));
            let (a, b) = (strip(&a), strip(&b));
            let (a, b) = if sym::as_num(b).is_some() {
                (b, a)
            } else {
                (a, b)
            };
            sym::as_num(a).is_some() && starts_with_number(b)
        }
        Expr::Call(_, args) => args.iter().any(reassociates),
        _ => false,
    }
}

/// Every number in the tree is finite and prints exactly (to the bit: -0 prints as `0`).
fn prints_exactly(e: &Expr) -> bool {
    match e {
        Expr::Num { value, .. } => {
            value.is_finite()
                && expr::format_number(*value)
                    .parse::<f64>()
                    .is_ok_and(|p| p.to_bits() == value.to_bits())
        }
        Expr::Shared(a) => prints_exactly(a),
        Expr::Neg(a) => prints_exactly(a),
        Expr::Bin(_, ab) => prints_exactly(&ab[0]) && prints_exactly(&ab[1]),
        Expr::Call(_, args) => args.iter().all(prints_exactly),
        _ => true,
    }
}

fn all_finite(e: &Expr) -> bool {
    match e {
        Expr::Num { value, .. } => value.is_finite(),
        Expr::Shared(a) => all_finite(a),
        Expr::Neg(a) => all_finite(a),
        Expr::Bin(_, ab) => all_finite(&ab[0]) && all_finite(&ab[1]),
        Expr::Call(_, args) => args.iter().all(all_finite),
        _ => true,
    }
}

/// Property 2.
fn check_is_simplified(e: &Expr) {
    let rebuilt = sym::map_vars(e, &mut Expr::Var);
    let same = format!("{rebuilt:?}") == format!("{e:?}");
    assert_eq!(
        sym::is_simplified(e),
        same,
        "is_simplified disagrees with a rebuild for {e:?} (rebuilt {rebuilt:?})"
    );
}

/// Property 5 for one tree.
fn check_round_trip(what: &str, e: &Expr, point: &[f64; 8]) {
    if !prints_exactly(e) {
        // Non-finite numbers print as `inf` and `NaN` (names); rounded ones are not exact.
        return;
    }
    let text = e.to_string();
    let back = match expr::parse(&text) {
        Ok(b) => b,
        Err(err) if err.limit.is_some() => return,
        Err(err) => panic!(
            "{what} `{e:?}` prints as `{text}`, which does not parse: {}",
            err.message
        ),
    };
    if KNOWN_PRINT_ASSOCIATIVITY && !strict() && (text.contains("*-") || text.contains("/-")) {
        return;
    }
    let back = printed_back(&back);
    let (x, _) = eval(e, point);
    let (y, _) = eval(&back, point);
    assert!(
        same(x, y),
        "{what} `{text}` reads back as `{back}` with another value: {x:e} then {y:e} \
         (tree {e:?}, read back {back:?})"
    );
}

/// The checks on one value text, with the unknowns at `point`.
pub fn check(text: &str, point: &[f64; 8]) {
    let Ok(parsed) = expr::parse(text) else {
        return;
    };
    let mut names = Vec::new();
    let e = map_names(&parsed, &mut names);
    // Our evaluator and the library's agree (the library's stops at names only).
    let (ve, e_finite) = eval(&e, point);
    if let Some(v) = library_eval(&e, point) {
        assert!(
            same(v, ve),
            "Expr::eval gives {v:e}, the walk {ve:e} for {e:?}"
        );
    }
    let s = sym::simplify(&e);
    check_is_simplified(&e);
    check_is_simplified(&s);
    // Property 3.
    let (vs, _) = eval(&s, point);
    if e_finite && !reassociates(&e) {
        assert!(
            same(ve, vs),
            "simplify changed the value of `{text}`: {ve:e} to {vs:e} (simplified `{s}`, {s:?})"
        );
    }
    check_round_trip("the parsed value", &e, point);
    check_round_trip("the simplified value", &s, point);
    // Property 4, and 6 for each unknown.
    let vars = sym::vars_of(&s);
    let absent = vars.last().map(|k| k + 1).unwrap_or(0);
    let d0 = sym::diff(&s, Wrt::Var(absent));
    // With an infinite number in the tree, 0*inf is NaN: validation refuses non-finite values
    // (E206), so such trees never reach the equations.
    let finite_numbers = all_finite(&s);
    assert!(
        !finite_numbers || sym::as_num(&d0) == Some(0.0),
        "d/dx{absent} of `{s}` (not in it) is `{d0}`, not 0"
    );
    // Time appears only as `t`: the time derivative of an expression without it is 0.
    let mut has_t = false;
    check_has_time(&s, &mut has_t);
    if !has_t {
        let dt = sym::diff(&s, Wrt::Time);
        assert!(
            !finite_numbers || sym::as_num(&dt) == Some(0.0),
            "d/dt of `{s}` (no t in it) is `{dt}`, not 0"
        );
    }
    for &k in vars.iter().take(3) {
        let d = sym::diff(&s, Wrt::Var(k));
        let dv = sym::vars_of(&d);
        assert!(
            dv.iter().all(|j| vars.binary_search(j).is_ok()),
            "d/dx{k} of `{s}` is `{d}`, which mentions unknowns {dv:?} not in {vars:?}"
        );
        check_round_trip("the derivative", &d, point);
        check_derivative(&s, &d, k, point);
    }
}

fn check_has_time(e: &Expr, has: &mut bool) {
    match e {
        Expr::Time => *has = true,
        Expr::Shared(a) => check_has_time(a, has),
        Expr::Neg(a) => check_has_time(a, has),
        Expr::Bin(_, ab) => {
            check_has_time(&ab[0], has);
            check_has_time(&ab[1], has);
        }
        Expr::Call(_, args) => args.iter().for_each(|a| check_has_time(a, has)),
        _ => {}
    }
}

/// Property 6: `d` (d e / d x_k) against central differences of `e` in x_k.
fn check_derivative(e: &Expr, d: &Expr, k: usize, point: &[f64; 8]) {
    let (dv, d_finite) = eval(d, point);
    if !d_finite || has_non_smooth(e) {
        return;
    }
    let x = point_value(point, k);
    let at = |dx: f64| -> Option<f64> {
        // Unknown k moves; the others stay. Unknowns share point slots k % 8 only through the
        // factor (k / 8); moving one slot would move several unknowns, so substitute instead.
        let moved = sym::map_vars(e, &mut |j| {
            if j == k {
                Expr::num(x + dx)
            } else {
                Expr::Var(j)
            }
        });
        let (v, ok) = eval(&moved, point);
        ok.then_some(v)
    };
    let h = 1e-4 * x.abs().max(1.0);
    let (Some(a), Some(b), Some(c), Some(dd)) = (at(h), at(-h), at(h / 2.0), at(-h / 2.0)) else {
        return;
    };
    let fd1 = (a - b) / (2.0 * h);
    let fd2 = (c - dd) / h;
    let scale = fd1.abs().max(fd2.abs()).max(1.0);
    // Smooth and well conditioned here: both steps agree closely.
    if (fd1 - fd2).abs() > 1e-7 * scale {
        return;
    }
    // Well scaled: no intermediate value so large that a step of h is lost in its rounding
    // (`sin(x + 4e16)` does not move with x in floating point, whatever its derivative says).
    if largest_intermediate(e, point) > 1e6 || a.abs() > 1e6 {
        return;
    }
    assert!(
        (dv - fd2).abs() <= 1e-4 * scale,
        "d/dx{k} of `{e}` is `{d}` = {dv:e} at the point, but central differences give {fd2:e} (and {fd1:e})"
    );
}

/// Functions whose derivative is not the central difference at a kink or jump: abs, floor,
/// sign, step, min, max. Excluded from property 6 altogether.
fn has_non_smooth(e: &Expr) -> bool {
    match e {
        Expr::Call(f, args) => {
            matches!(
                f,
                Func::Abs | Func::Floor | Func::Sign | Func::Step | Func::Min | Func::Max
            ) || args.iter().any(has_non_smooth)
        }
        Expr::Shared(a) => has_non_smooth(a),
        Expr::Neg(a) => has_non_smooth(a),
        Expr::Bin(_, ab) => has_non_smooth(&ab[0]) || has_non_smooth(&ab[1]),
        _ => false,
    }
}

/// Splits a fuzz input into the point (first 8 bytes) and the text (the rest, lossy UTF-8).
pub fn run(data: &[u8]) {
    let mut point = [0.0; 8];
    for (i, p) in point.iter_mut().enumerate() {
        let b = data.get(i).copied().unwrap_or(0) as i8;
        // In [-8, 8], never an integer, never 0: kinks of the non-smooth functions sit at
        // integers and 0.
        *p = b as f64 / 16.0 + 0.0137 * (i as f64 + 1.0);
    }
    let text = String::from_utf8_lossy(data.get(8..).unwrap_or(&[]));
    check(&text, &point);
}

//! The expression language of model values, and the expression IR the later stages build on.
//!
//! Contract: [`parse`] turns a value string (`"m*(2*pi*f_res)^2"`, `"45 uH"`, `"abs(yoke.fx)"`)
//! into an [`Expr`] tree, or an [`ExprError`] with the byte range of the mistake inside the
//! string. A unit binds to the number it follows (`1/(1184 N/m)` is `1/(1184*(N/m))`), and the
//! literal is converted to SI at parse time. [`infer_dim`] checks dimensions; a bare number has no
//! dimension of its own and adopts the one its context needs ("a number in SI units").
//! [`Expr::eval`] evaluates a constant expression by walking the tree: it is for parameters, not
//! for the solver's hot path. Names are not resolved here: the caller says what a name means.
//!
//! Limits: a value has at most [`MAX_TOKENS`] tokens and [`MAX_TEXT`] bytes, and nests at most
//! [`MAX_DEPTH`] levels (each parenthesis, sign, function call and `^` is a level). The parser
//! and every later pass recurse, once a level and once an operand of a chain of `+ - * /`: the
//! limits keep every accepted value, and what the equations make of it, within the stack of the
//! CLI's work threads (`src/main.rs`). A value over a limit is an [`ExprError`] whose `limit`
//! says which.
//!
//! `mod.rs` holds the tree and its printing, `parse.rs` the lexer and parser (and `table(...)`),
//! `dims.rs` the dimension inference.

use crate::units::Dim;
use std::fmt;
use thin_vec::ThinVec;

mod dims;
mod parse;
pub use dims::*;
pub use parse::*;

/// A function an expression may call.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Func {
    Sin,
    Cos,
    Tan,
    Asin,
    Acos,
    Atan,
    Sinh,
    Cosh,
    Tanh,
    Exp,
    Log,
    Sqrt,
    Abs,
    Floor,
    /// -1, 0 or 1 with the sign of x (the derivative of `abs`).
    Sign,
    /// Heaviside step: 0 for x < 0, 1 for x >= 0.
    Step,
    Min,
    Max,
    /// `noEvent(x)`: x, with the kinks inside it (abs, min, max, step, sign, `if`) evaluated as
    /// written at every step instead of being located as events (Modelica's `noEvent`). For
    /// expressions that are smooth enough across their kinks, such as a continuous
    /// piecewise law whose switch needs no restart.
    NoEvent,
    /// `mode(k)`: the discrete mode of hybrid element k (a friction: -1 sliding backward,
    /// 0 stuck, 1 sliding forward), frozen between events. Built by components, never parsed
    /// (it is not in [`Func::ALL`]); only tapes compiled with modes can read it.
    Mode,
}

impl Func {
    pub const ALL: &'static [Func] = &[
        Func::Sin,
        Func::Cos,
        Func::Tan,
        Func::Asin,
        Func::Acos,
        Func::Atan,
        Func::Sinh,
        Func::Cosh,
        Func::Tanh,
        Func::Exp,
        Func::Log,
        Func::Sqrt,
        Func::Abs,
        Func::Floor,
        Func::Sign,
        Func::Step,
        Func::Min,
        Func::Max,
        Func::NoEvent,
    ];
    pub fn name(self) -> &'static str {
        match self {
            Func::Sin => "sin",
            Func::Cos => "cos",
            Func::Tan => "tan",
            Func::Asin => "asin",
            Func::Acos => "acos",
            Func::Atan => "atan",
            Func::Sinh => "sinh",
            Func::Cosh => "cosh",
            Func::Tanh => "tanh",
            Func::Exp => "exp",
            Func::Log => "log",
            Func::Sqrt => "sqrt",
            Func::Abs => "abs",
            Func::Floor => "floor",
            Func::Sign => "sign",
            Func::Step => "step",
            Func::Min => "min",
            Func::Max => "max",
            Func::NoEvent => "noEvent",
            Func::Mode => "mode",
        }
    }
    pub fn arity(self) -> usize {
        match self {
            Func::Min | Func::Max => 2,
            _ => 1,
        }
    }
    pub fn from_name(s: &str) -> Option<Func> {
        Func::ALL.iter().copied().find(|f| f.name() == s)
    }
    pub fn apply(self, a: f64, b: f64) -> f64 {
        match self {
            Func::Sin => a.sin(),
            Func::Cos => a.cos(),
            Func::Tan => a.tan(),
            Func::Asin => a.asin(),
            Func::Acos => a.acos(),
            Func::Atan => a.atan(),
            Func::Sinh => a.sinh(),
            Func::Cosh => a.cosh(),
            Func::Tanh => a.tanh(),
            Func::Exp => a.exp(),
            Func::Log => a.ln(),
            Func::Sqrt => a.sqrt(),
            Func::Abs => a.abs(),
            Func::Floor => a.floor(),
            Func::Sign => {
                if a > 0.0 {
                    1.0
                } else if a < 0.0 {
                    -1.0
                } else {
                    0.0
                }
            }
            Func::Step => {
                if a >= 0.0 {
                    1.0
                } else {
                    0.0
                }
            }
            Func::Min => a.min(b),
            Func::Max => a.max(b),
            Func::NoEvent => a,
            // Known only to the tapes that hold the modes: never folded to a number.
            Func::Mode => f64::NAN,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BinOp {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
}

impl BinOp {
    fn symbol(self) -> &'static str {
        match self {
            BinOp::Add => "+",
            BinOp::Sub => "-",
            BinOp::Mul => "*",
            BinOp::Div => "/",
            BinOp::Pow => "^",
        }
    }
    fn precedence(self) -> u8 {
        match self {
            BinOp::Add | BinOp::Sub => 1,
            BinOp::Mul | BinOp::Div => 2,
            BinOp::Pow => 4,
        }
    }
}

/// An expression. Leaves are numbers (already in SI), names, and the unknowns of a DAE.
///
/// Sixteen bytes a node, and a binary node's two operands share one allocation: the structure
/// stage and the tape compiler walk millions of nodes at 10^5 masses, where a walk is bound by
/// memory bandwidth (2.6 ns a node against 1.0 ns when the trees fit in cache, at 32 bytes a
/// node). Names and calls' arguments are behind thin pointers for the same reason.
#[derive(Clone, Debug, PartialEq)]
pub enum Expr {
    /// A number; `dim` is set when the text gave it a unit (`"3 g"`), None for a bare number.
    Num {
        value: f64,
        dim: Option<Dim>,
    },
    /// A plain name: a parameter, `t`, or a constant such as `pi` until resolved.
    Name(Box<String>),
    /// A dotted reference to a variable of the running model (`yoke.fx`).
    Ref(Box<String>),
    /// Unknown number `i` of a DAE, and its time derivative (used by the equations stage).
    Var(usize),
    Der(usize),
    /// Simulation time.
    Time,
    Neg(Box<Expr>),
    /// `[a, b]` for `a op b`.
    Bin(BinOp, Box<[Expr; 2]>),
    Call(Func, ThinVec<Expr>),
    /// A subtree that several places share: the derivatives build these (see [`Shared`]).
    Shared(Shared),
}

/// A subtree held by several parents at once, so that a derivative refers to its operands
/// instead of copying them: `d/dx sin(sin(...sin(x)))` is a product of `cos` of every inner
/// level, and with copies it was quadratic in the depth, its own derivative cubic (a 1000-deep
/// transformer ratio took 7 GB). Passes that may meet one work once per shared subtree, keyed
/// by [`Shared::key`] (an address, never iterated, so no order reaches the output); a pass
/// that does not know about them sees through them, which is right but unshared.
///
/// Invariants kept by its only builders, in `equations::symbolic`: it never holds a number,
/// another `Shared` or a leaf, and what it holds is simplified.
#[derive(Clone, Debug)]
pub struct Shared(std::sync::Arc<Expr>);

impl Shared {
    pub fn new(e: Expr) -> Shared {
        Shared(std::sync::Arc::new(e))
    }
    /// Identifies the subtree while it is alive (its address).
    pub fn key(&self) -> usize {
        std::sync::Arc::as_ptr(&self.0) as usize
    }
}

impl std::ops::Deref for Shared {
    type Target = Expr;
    fn deref(&self) -> &Expr {
        &self.0
    }
}

impl PartialEq for Shared {
    fn eq(&self, other: &Shared) -> bool {
        std::sync::Arc::ptr_eq(&self.0, &other.0) || *self.0 == *other.0
    }
}

// The size the walks were measured with; a variant that grows the enum should be a decision.
const _: () = assert!(std::mem::size_of::<Expr>() == 16);

impl Expr {
    pub fn bin(op: BinOp, a: Expr, b: Expr) -> Expr {
        Expr::Bin(op, Box::new([a, b]))
    }

    pub fn name(n: impl Into<String>) -> Expr {
        Expr::Name(Box::new(n.into()))
    }

    pub fn reference(n: impl Into<String>) -> Expr {
        Expr::Ref(Box::new(n.into()))
    }

    pub fn num(v: f64) -> Expr {
        Expr::Num {
            value: v,
            dim: None,
        }
    }

    /// Calls `f` on every name and reference in the tree.
    pub fn visit_names<'a>(&'a self, f: &mut impl FnMut(&'a Expr)) {
        match self {
            Expr::Name(_) | Expr::Ref(_) => f(self),
            Expr::Neg(a) => a.visit_names(f),
            Expr::Bin(_, ab) => {
                let [a, b] = &**ab;
                a.visit_names(f);
                b.visit_names(f);
            }
            Expr::Call(_, args) => args.iter().for_each(|a| a.visit_names(f)),
            Expr::Shared(s) => s.visit_names(f),
            Expr::Num { .. } | Expr::Var(_) | Expr::Der(_) | Expr::Time => {}
        }
    }

    /// True when the tree mentions a variable of the running model (a reference, `t`, or an unknown).
    pub fn is_time_varying(&self) -> bool {
        match self {
            Expr::Ref(_) | Expr::Var(_) | Expr::Der(_) | Expr::Time => true,
            Expr::Name(n) => n.as_str() == "t",
            Expr::Num { .. } => false,
            Expr::Neg(a) => a.is_time_varying(),
            Expr::Bin(_, ab) => {
                let [a, b] = &**ab;
                a.is_time_varying() || b.is_time_varying()
            }
            Expr::Call(_, args) => args.iter().any(Expr::is_time_varying),
            Expr::Shared(s) => s.is_time_varying(),
        }
    }

    /// Replaces every name and reference by what `f` returns for it (None keeps it).
    pub fn substitute(&self, f: &mut impl FnMut(&Expr) -> Option<Expr>) -> Expr {
        match self {
            Expr::Name(_) | Expr::Ref(_) => f(self).unwrap_or_else(|| self.clone()),
            Expr::Neg(a) => Expr::Neg(Box::new(a.substitute(f))),
            Expr::Bin(op, ab) => {
                let [a, b] = &**ab;
                Expr::bin(*op, a.substitute(f), b.substitute(f))
            }
            Expr::Call(func, args) => {
                Expr::Call(*func, args.iter().map(|a| a.substitute(f)).collect())
            }
            Expr::Shared(s) => s.substitute(f),
            other => other.clone(),
        }
    }

    /// Evaluates the expression; `lookup` gives the value of a name or reference.
    pub fn eval(&self, lookup: &mut impl FnMut(&Expr) -> Option<f64>) -> Option<f64> {
        Some(match self {
            Expr::Num { value, .. } => *value,
            Expr::Name(_) | Expr::Ref(_) | Expr::Var(_) | Expr::Der(_) | Expr::Time => {
                lookup(self)?
            }
            Expr::Neg(a) => -a.eval(lookup)?,
            Expr::Bin(op, ab) => {
                let [a, b] = &**ab;
                let (x, y) = (a.eval(lookup)?, b.eval(lookup)?);
                match op {
                    BinOp::Add => x + y,
                    BinOp::Sub => x - y,
                    BinOp::Mul => x * y,
                    BinOp::Div => x / y,
                    BinOp::Pow => x.powf(y),
                }
            }
            Expr::Call(func, args) => {
                let a = args.first()?.eval(lookup)?;
                let b = match args.get(1) {
                    Some(e) => e.eval(lookup)?,
                    None => 0.0,
                };
                func.apply(a, b)
            }
            Expr::Shared(s) => s.eval(lookup)?,
        })
    }

    /// Whether `self` is written with a leading minus (`-3`, `-x`, `-0.4*v`, `-t/2`).
    fn has_leading_minus(&self) -> bool {
        match self {
            Expr::Num { value, .. } => *value < 0.0,
            Expr::Neg(_) => true,
            Expr::Bin(op @ (BinOp::Mul | BinOp::Div), ab) => {
                ab[0].precedence() >= op.precedence() && ab[0].has_leading_minus()
            }
            Expr::Shared(s) => s.has_leading_minus(),
            _ => false,
        }
    }

    /// Writes `self`, which [`Expr::has_leading_minus`], without that minus, as the right
    /// operand of a sum: `-0.4*v` as `0.4*v`, `-(x + y)` as `(x + y)`.
    fn write_without_leading_minus(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Expr::Num { value, .. } => f.write_str(&format_number(-*value)),
            Expr::Neg(a) if a.precedence() <= 1 => write!(f, "({a})"),
            Expr::Neg(a) => write!(f, "{a}"),
            Expr::Bin(op, ab) => {
                let [a, b] = &**ab;
                a.write_without_leading_minus(f)?;
                f.write_str(op.symbol())?;
                // As Display writes the right operand of `*` and `/`.
                let p = op.precedence();
                if b.precedence() <= p || b.precedence() == 3 {
                    write!(f, "({b})")
                } else {
                    write!(f, "{b}")
                }
            }
            Expr::Shared(s) => s.write_without_leading_minus(f),
            other => write!(f, "{other}"),
        }
    }

    fn precedence(&self) -> u8 {
        match self {
            Expr::Bin(op, ..) => op.precedence(),
            Expr::Neg(_) => 3,
            Expr::Num { value, .. } if *value < 0.0 => 3,
            Expr::Shared(s) => s.precedence(),
            _ => 5,
        }
    }
}

impl fmt::Display for Expr {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Expr::Num { value, .. } => write!(f, "{}", format_number(*value)),
            Expr::Name(n) | Expr::Ref(n) => f.write_str(n),
            Expr::Var(i) => write!(f, "x{i}"),
            Expr::Der(i) => write!(f, "der(x{i})"),
            Expr::Time => f.write_str("t"),
            Expr::Neg(a) => {
                if a.precedence() <= 3 {
                    write!(f, "-({a})")
                } else {
                    write!(f, "-{a}")
                }
            }
            Expr::Bin(op @ (BinOp::Add | BinOp::Sub), ab) if ab[1].has_leading_minus() => {
                // `a + -3*x` reads `a - 3*x`, and `a - -3*x` reads `a + 3*x`.
                let [a, b] = &**ab;
                if a.precedence() < 1 {
                    write!(f, "({a})")?;
                } else {
                    write!(f, "{a}")?;
                }
                f.write_str(if *op == BinOp::Add { " - " } else { " + " })?;
                b.write_without_leading_minus(f)
            }
            Expr::Bin(op, ab) => {
                let [a, b] = &**ab;
                let p = op.precedence();
                // `^` is right-associative; the others are left-associative. A sign on the right
                // of `*` or `/` is wrapped: the parser reads `x/-2/y` as `x/(-(2/y))`.
                let (left_paren, right_paren) = match op {
                    BinOp::Pow => (a.precedence() <= p, b.precedence() < p),
                    BinOp::Mul | BinOp::Div => (
                        a.precedence() < p,
                        b.precedence() <= p || b.precedence() == 3,
                    ),
                    _ => (a.precedence() < p, b.precedence() <= p),
                };
                // Written straight to `f`, never through a string per operand: that copied
                // each subtree's text once a level, quadratic in the depth.
                let operand = |f: &mut fmt::Formatter<'_>, e: &Expr, paren: bool| {
                    if paren {
                        write!(f, "({e})")
                    } else {
                        write!(f, "{e}")
                    }
                };
                operand(f, a, left_paren)?;
                if p == 1 {
                    write!(f, " {} ", op.symbol())?;
                } else {
                    f.write_str(op.symbol())?;
                }
                operand(f, b, right_paren)
            }
            Expr::Call(func, args) => {
                write!(f, "{}(", func.name())?;
                for (i, a) in args.iter().enumerate() {
                    if i > 0 {
                        f.write_str(", ")?;
                    }
                    write!(f, "{a}")?;
                }
                f.write_str(")")
            }
            Expr::Shared(s) => s.fmt(f),
        }
    }
}

/// Shortest round-trip form, with exponents for very large or small magnitudes.
pub fn format_number(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if (1e-4..1e6).contains(&a) {
        let s = format!("{v}");
        if s.len() <= 12 {
            return s;
        }
        return format!("{}", (v * 1e9).round() / 1e9);
    }
    format!("{v:e}")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn value(s: &str) -> f64 {
        parse(s)
            .unwrap()
            .eval(&mut |e| match e {
                Expr::Name(n) if n.as_str() == "pi" => Some(std::f64::consts::PI),
                _ => None,
            })
            .unwrap()
    }

    fn dim(s: &str) -> DimOf {
        infer_dim(&parse(s).unwrap(), &mut |e| match e {
            Expr::Name(n) if n.as_str() == "m" => Some(DimOf::Known(Dim::MASS)),
            Expr::Name(n) if n.as_str() == "f" => Some(DimOf::Known(Dim::FREQUENCY)),
            _ => None,
        })
        .unwrap()
    }

    #[test]
    fn numbers_with_units_are_converted_to_si() {
        assert!((value("45 uH") - 45e-6).abs() < 1e-18);
        assert!((value("0.2 mN*m") - 2e-4).abs() < 1e-15);
        assert!((value("1/(1184 N/m)") - 1.0 / 1184.0).abs() < 1e-15);
        assert!((value("2.7e-7 kg*m^2") - 2.7e-7).abs() < 1e-20);
        assert!((value("6000 rpm") - 200.0 * std::f64::consts::PI).abs() < 1e-9);
        assert!((value("-2^2") + 4.0).abs() < 1e-15);
        assert!((value("2^-1") - 0.5).abs() < 1e-15);
        assert!((value("2^3^2") - 512.0).abs() < 1e-12);
        assert!((value("10 - 4 - 3") - 3.0).abs() < 1e-15);
        assert!((value("max(1, 2*pi)") - 2.0 * std::f64::consts::PI).abs() < 1e-15);
    }

    #[test]
    fn dimensions_follow_the_algebra() {
        assert_eq!(
            dim("m*(2*pi*f)^2"),
            DimOf::Known(Dim::FORCE.div(Dim::LENGTH))
        );
        assert_eq!(dim("0.0072 V*s/rad"), DimOf::Known(Dim([1, 2, -2, -1, 0])));
        assert_eq!(dim("1e-3 1/K"), DimOf::Known(Dim([0, 0, 0, 0, -1])));
        assert_eq!(
            dim("table(2, [[0, 0 N], [1, 10 N]])"),
            DimOf::Known(Dim::FORCE)
        );
        assert_eq!(value("2 1/ms"), 2000.0);
        assert_eq!(dim("5 W/m^2/K^4"), DimOf::Known(Dim([1, 0, -3, 0, -4])));
        assert_eq!(dim("2*pi"), DimOf::Free);
        assert_eq!(dim("m + 5"), DimOf::Known(Dim::MASS));
        assert_eq!(dim("sqrt(m^2)"), DimOf::Known(Dim::MASS));
        let bad = infer_dim(&parse("m + 3 s").unwrap(), &mut |_| {
            Some(DimOf::Known(Dim::MASS))
        });
        assert!(bad.unwrap_err().message.contains("cannot add mass [kg]"));
    }

    /// docs/model-format.md: a bare number adopts the dimension its context needs. Inside a
    /// function of a pure number a bare factor adopts what makes the argument one; a product
    /// elsewhere keeps its other factors' dimension, and an argument with no bare factor to
    /// adopt anything is still an error.
    #[test]
    fn bare_numbers_adopt_a_dimension_inside_functions_of_pure_numbers() {
        let err = |s: &str| {
            infer_dim(&parse(s).unwrap(), &mut |e| match e {
                Expr::Name(n) if n.as_str() == "t" => Some(DimOf::Known(Dim::TIME)),
                Expr::Name(n) if n.as_str() == "f" => Some(DimOf::Known(Dim::FREQUENCY)),
                _ => None,
            })
            .err()
        };
        for ok in [
            "sin(2*pi*50*t)",
            "cos(-t/0.001)",
            "exp(-(3*t))",
            "sin(2*pi*f*t)",
        ] {
            assert_eq!(err(ok), None, "{ok}");
        }
        assert_eq!(dim("sin(2*pi*50*m)"), DimOf::Free);
        for bad in ["sin(t)", "sin(3 s*t)", "exp(t + 2)"] {
            assert!(
                err(bad).is_some_and(|e| e.message.contains("needs a dimensionless argument")),
                "{bad}: {:?}",
                err(bad)
            );
        }
        assert_eq!(dim("2*m"), DimOf::Known(Dim::MASS));
        assert_eq!(dim("50*m"), DimOf::Known(Dim::MASS));
    }

    #[test]
    fn tables_interpolate_jump_and_hold() {
        let at = |x: f64| {
            value(&format!(
                "table({x} m/s, [[-1 m/s, 2 N], [0 m/s, 0 N], [1 m/s, 0 N], [1 m/s, 5 N], [3 m/s, 9 N]])"
            ))
        };
        for (x, y) in [
            (-5.0, 2.0),
            (-0.5, 1.0),
            (0.5, 0.0),
            (1.0, 5.0),
            (2.0, 7.0),
            (9.0, 9.0),
        ] {
            assert!((at(x) - y).abs() < 1e-12, "x = {x}: {}", at(x));
        }
        for bad in [
            "table(1, [[0, 1], [0, 2], [0, 3]])",
            "table(1, [[1, 1], [0, 2]])",
            "table(1 m, [[0 m, 1], [1 s, 2]])",
            "table(1, [[x, 1]])",
            "table(1, [[0, 1]",
            "table(1, [])",
        ] {
            assert!(parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn parse_errors_point_into_the_string() {
        let e = parse("3 *").unwrap_err();
        assert_eq!(e.span, 3..3);
        let e = parse("foo(2)").unwrap_err();
        assert!(e.message.contains("unknown function `foo`"));
        let e = parse("3g").unwrap_err();
        assert!(e.help.unwrap().contains("space"));
        assert!(parse("").is_err());
        assert!(parse("(1").is_err());
        assert!(parse("min(1)").is_err());
        assert!(parse("2 $").is_err());
    }

    #[test]
    fn values_over_a_limit_are_refused_and_those_at_it_read() {
        // The parser recurses once a level: 1000 levels need more than a debug build's test
        // thread has (the CLI's threads have 256 MB).
        std::thread::Builder::new()
            .stack_size(64 << 20)
            .spawn(limits)
            .unwrap()
            .join()
            .unwrap();
    }

    fn limits() {
        let nest =
            |open: &str, close: &str, n: usize| format!("{}x{}", open.repeat(n), close.repeat(n));
        for (open, close) in [("(", ")"), ("-", ""), ("+", ""), ("sin(", ")"), ("2^", "")] {
            let at = nest(open, close, MAX_DEPTH);
            assert!(parse(&at).is_ok(), "{open} x {MAX_DEPTH}");
            let over = parse(&nest(open, close, MAX_DEPTH + 1)).unwrap_err();
            assert_eq!(over.limit, Some(Limit::Depth), "{open}: {}", over.message);
        }
        // A long chain of `+` nests nothing; its size is what counts.
        let terms = |n: usize| vec!["a"; n].join("+");
        assert!(parse(&terms(MAX_TOKENS / 2)).is_ok());
        let e = parse(&terms(MAX_TOKENS / 2 + 1)).unwrap_err();
        assert_eq!(e.limit, Some(Limit::Size));
        let e = parse(&format!("1{}", " ".repeat(MAX_TEXT))).unwrap_err();
        assert_eq!(e.limit, Some(Limit::Size));
        assert_eq!(parse("(1").unwrap_err().limit, None);
        // docs/errors.md states the limits (the codes' titles).
        use crate::diagnostics::Code;
        assert!(Code::ValueTooDeep.title().contains(&MAX_DEPTH.to_string()));
        assert!(Code::ValueTooLarge
            .title()
            .contains(&MAX_TOKENS.to_string()));
        assert!(Code::ValueTooLarge.title().contains(&MAX_TEXT.to_string()));
    }

    #[test]
    fn printing_round_trips_through_the_parser() {
        for s in [
            "a - (b - c)",
            "a/(b*c)",
            "-(a + b)*c",
            "a^b^c",
            "(a^b)^c",
            "abs(yoke.fx)*mu",
            "-a^2",
            // Found by the fuzzer: printed as `x/-2/y` and `a*-b/c`, which read back as
            // `x/(-(2/y))` and `a*(-(b/c))`.
            "x/(-2)/y",
            "a*(-b)/c",
            "a/(-b)*c",
        ] {
            let e = parse(s).unwrap();
            let printed = e.to_string();
            assert_eq!(parse(&printed).unwrap(), e, "{s} printed as {printed}");
        }
    }
}

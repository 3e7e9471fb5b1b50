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

use crate::units::{lookup_unit, Dim};
use std::fmt;
use std::ops::Range;
use thin_vec::ThinVec;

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

/// The deepest nesting a value may have: parentheses, unary signs, function calls and the
/// right-hand sides of `^` each count a level. Far beyond any hand-written value, and shallow
/// enough for the parser's recursion on a 2 MB test thread (release build; the golden tests).
pub const MAX_DEPTH: usize = 1000;

/// The most tokens (numbers, names, operators, parentheses, commas) one value may have. A chain
/// `a + b + ...` is a tree as deep as it is long, walked recursively by the later passes (a
/// node's through-sum of 10^5 branches is as deep, and tested). The bound is lower than the
/// stack needs because derivatives grow faster than the value: the time derivative of a product
/// of n factors has n^2 of them (10^4 tokens: 120 MB to compile; 10^5: 11 GB).
pub const MAX_TOKENS: usize = 10_000;

/// The longest text one value may have, in bytes: the lexer holds every character of it.
pub const MAX_TEXT: usize = 1_000_000;

/// Which limit a value exceeded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Limit {
    /// Nested more than [`MAX_DEPTH`] levels.
    Depth,
    /// More than [`MAX_TOKENS`] tokens or [`MAX_TEXT`] bytes.
    Size,
}

/// A parse error: what was wrong and where inside the value string (byte range).
#[derive(Clone, Debug, PartialEq)]
pub struct ExprError {
    pub message: String,
    pub span: Range<usize>,
    pub help: Option<String>,
    /// Set when the value is well-formed as far as read but over a limit.
    pub limit: Option<Limit>,
}

/// Parses a value string into an expression.
pub fn parse(text: &str) -> Result<Expr, ExprError> {
    parse_recording(text, false).map(|(e, _)| e)
}

/// `text` with every name and dotted reference that `f` maps replaced by `f`'s text, the rest
/// (numbers, units, functions, spacing) as written. Units are never taken for names: `2 m` keeps
/// its metre whatever `f` says about `m`. A definition's parameters and parts are scoped this way.
pub fn rename(text: &str, mut f: impl FnMut(&str) -> Option<String>) -> Result<String, ExprError> {
    let (_, spans) = parse_recording(text, true)?;
    let mut out = String::with_capacity(text.len());
    let mut at = 0;
    for r in spans {
        if let Some(new) = f(&text[r.clone()]) {
            out.push_str(&text[at..r.start]);
            out.push_str(&new);
            at = r.end;
        }
    }
    out.push_str(&text[at..]);
    Ok(out)
}

fn parse_recording(text: &str, record: bool) -> Result<(Expr, Vec<Range<usize>>), ExprError> {
    if text.len() > MAX_TEXT {
        return Err(ExprError {
            message: format!(
                "is {} bytes long: at most {MAX_TEXT} are allowed",
                text.len()
            ),
            span: 0..0,
            help: None,
            limit: Some(Limit::Size),
        });
    }
    let tokens = lex(text)?;
    let mut p = Parser {
        tokens,
        pos: 0,
        text_len: text.len(),
        depth: 0,
        name_spans: record.then(Vec::new),
    };
    if p.tokens.is_empty() {
        return Err(ExprError {
            limit: None,
            message: "empty value".into(),
            span: 0..text.len(),
            help: None,
        });
    }
    let e = p.expr(0)?;
    if let Some(tok) = p.tokens.get(p.pos) {
        let help = match tok.kind {
            Tok::Ident(ref s) if lookup_unit(s).is_some() => Some(format!(
                "a unit binds only to the number right before it; write the number and unit together, as in `2 {s}`"
            )),
            _ => None,
        };
        return Err(ExprError {
            limit: None,
            message: format!("unexpected {}", tok.kind.describe()),
            span: tok.span.clone(),
            help,
        });
    }
    Ok((e, p.name_spans.unwrap_or_default()))
}

#[derive(Clone, Debug, PartialEq)]
enum Tok {
    Number(f64),
    Ident(String),
    Op(char),
    LParen,
    RParen,
    LBracket,
    RBracket,
    Comma,
}

impl Tok {
    fn describe(&self) -> String {
        match self {
            Tok::Number(v) => format!("number `{v}`"),
            Tok::Ident(s) => format!("name `{s}`"),
            Tok::Op(c) => format!("`{c}`"),
            Tok::LParen => "`(`".into(),
            Tok::RParen => "`)`".into(),
            Tok::LBracket => "`[`".into(),
            Tok::RBracket => "`]`".into(),
            Tok::Comma => "`,`".into(),
        }
    }
}

#[derive(Clone, Debug)]
struct Token {
    kind: Tok,
    span: Range<usize>,
    /// Whitespace came right before this token (a unit after a number needs it).
    spaced: bool,
}

fn lex(text: &str) -> Result<Vec<Token>, ExprError> {
    let mut out = Vec::new();
    let chars: Vec<(usize, char)> = text.char_indices().collect();
    let mut i = 0;
    let mut spaced = false;
    while i < chars.len() {
        let (start, c) = chars[i];
        if c.is_whitespace() {
            spaced = true;
            i += 1;
            continue;
        }
        let end_of = |j: usize| chars.get(j).map(|x| x.0).unwrap_or(text.len());
        let kind;
        if c.is_ascii_digit()
            || (c == '.' && chars.get(i + 1).is_some_and(|x| x.1.is_ascii_digit()))
        {
            let mut j = i;
            while j < chars.len() && (chars[j].1.is_ascii_digit() || chars[j].1 == '.') {
                j += 1;
            }
            // An exponent only when digits follow: `2e-3` is a number, `2 e` is not.
            if j < chars.len() && (chars[j].1 == 'e' || chars[j].1 == 'E') {
                let mut k = j + 1;
                if k < chars.len() && (chars[k].1 == '+' || chars[k].1 == '-') {
                    k += 1;
                }
                if k < chars.len() && chars[k].1.is_ascii_digit() {
                    while k < chars.len() && chars[k].1.is_ascii_digit() {
                        k += 1;
                    }
                    j = k;
                }
            }
            let s = &text[start..end_of(j)];
            let v: f64 = s.parse().map_err(|_| ExprError {
                limit: None,
                message: format!("`{s}` is not a number"),
                span: start..end_of(j),
                help: None,
            })?;
            kind = Tok::Number(v);
            i = j;
        } else if c.is_alphabetic() || c == '_' {
            let mut j = i;
            while j < chars.len()
                && (chars[j].1.is_alphanumeric() || chars[j].1 == '_' || chars[j].1 == '.')
            {
                j += 1;
            }
            let s = &text[start..end_of(j)];
            if s.ends_with('.') || s.contains("..") {
                return Err(ExprError {
                    limit: None,
                    message: format!("`{s}` is not a valid name"),
                    span: start..end_of(j),
                    help: Some(
                        "a reference to a model variable is written `component.variable`".into(),
                    ),
                });
            }
            kind = Tok::Ident(s.to_string());
            i = j;
        } else {
            kind = match c {
                '+' | '-' | '*' | '/' | '^' => Tok::Op(c),
                '·' => Tok::Op('*'),
                '(' => Tok::LParen,
                ')' => Tok::RParen,
                '[' => Tok::LBracket,
                ']' => Tok::RBracket,
                ',' => Tok::Comma,
                _ => {
                    return Err(ExprError {
                        limit: None,
                        message: format!("unexpected character `{}`", c.escape_default()),
                        span: start..end_of(i + 1),
                        help: None,
                    })
                }
            };
            i += 1;
        }
        if out.len() == MAX_TOKENS {
            return Err(ExprError {
                message: format!(
                    "has more than {MAX_TOKENS} tokens: at most {MAX_TOKENS} are allowed (numbers, names, operators, parentheses and commas each count)"
                ),
                span: start..end_of(i),
                help: None,
                limit: Some(Limit::Size),
            });
        }
        out.push(Token {
            kind,
            span: start..end_of(i),
            spaced,
        });
        spaced = false;
    }
    Ok(out)
}

struct Parser {
    tokens: Vec<Token>,
    pos: usize,
    text_len: usize,
    /// Levels of nesting open at `pos` (see [`MAX_DEPTH`]).
    depth: usize,
    /// When set, the span of every name and reference read (for [`rename`]).
    name_spans: Option<Vec<Range<usize>>>,
}

impl Parser {
    /// Opens a level of nesting at the token before `pos`; [`Parser::leave`] closes it.
    fn enter(&mut self) -> Result<(), ExprError> {
        self.depth += 1;
        if self.depth > MAX_DEPTH {
            let span = self
                .tokens
                .get(self.pos.saturating_sub(1))
                .map(|t| t.span.clone())
                .unwrap_or(self.text_len..self.text_len);
            return Err(ExprError {
                message: format!(
                    "nests more than {MAX_DEPTH} levels deep: at most {MAX_DEPTH} are allowed (each parenthesis, sign, function call and `^` is a level)"
                ),
                span,
                help: None,
                limit: Some(Limit::Depth),
            });
        }
        Ok(())
    }
    fn leave(&mut self) {
        self.depth -= 1;
    }
    /// `f` one level deeper.
    fn nested<T>(
        &mut self,
        f: impl FnOnce(&mut Self) -> Result<T, ExprError>,
    ) -> Result<T, ExprError> {
        self.enter()?;
        let r = f(self);
        self.leave();
        r
    }

    fn peek(&self) -> Option<&Tok> {
        self.tokens.get(self.pos).map(|t| &t.kind)
    }
    fn span_here(&self) -> Range<usize> {
        self.tokens
            .get(self.pos)
            .map(|t| t.span.clone())
            .unwrap_or(self.text_len..self.text_len)
    }
    fn end_error(&self, what: &str) -> ExprError {
        match self.tokens.get(self.pos) {
            Some(t) => ExprError {
                limit: None,
                message: format!("expected {what}, found {}", t.kind.describe()),
                span: t.span.clone(),
                help: None,
            },
            None => ExprError {
                limit: None,
                message: format!("expected {what} at the end of the value"),
                span: self.text_len..self.text_len,
                help: None,
            },
        }
    }

    /// Precedence climbing: `min_prec` is the weakest operator this call may consume.
    fn expr(&mut self, min_prec: u8) -> Result<Expr, ExprError> {
        let mut lhs = self.unary()?;
        loop {
            let op = match self.peek() {
                Some(Tok::Op('+')) => BinOp::Add,
                Some(Tok::Op('-')) => BinOp::Sub,
                Some(Tok::Op('*')) => BinOp::Mul,
                Some(Tok::Op('/')) => BinOp::Div,
                Some(Tok::Op('^')) => BinOp::Pow,
                _ => break,
            };
            let prec = op.precedence();
            if prec < min_prec {
                break;
            }
            self.pos += 1;
            // `^` is right-associative, and binds tighter than unary minus on its left (-2^2 = -4).
            let rhs = if op == BinOp::Pow {
                self.nested(Self::expr_pow_rhs)?
            } else {
                self.expr(prec + 1)?
            };
            lhs = Expr::bin(op, lhs, rhs);
        }
        Ok(lhs)
    }

    fn expr_pow_rhs(&mut self) -> Result<Expr, ExprError> {
        if let Some(Tok::Op('-')) = self.peek() {
            self.pos += 1;
            let inner = self.nested(Self::expr_pow_rhs)?;
            return Ok(Expr::Neg(Box::new(inner)));
        }
        let base = self.primary()?;
        if let Some(Tok::Op('^')) = self.peek() {
            self.pos += 1;
            let exp = self.nested(Self::expr_pow_rhs)?;
            return Ok(Expr::bin(BinOp::Pow, base, exp));
        }
        Ok(base)
    }

    fn unary(&mut self) -> Result<Expr, ExprError> {
        match self.peek() {
            Some(Tok::Op('-')) => {
                self.pos += 1;
                let inner = self.nested(|p| p.expr(BinOp::Mul.precedence()))?;
                Ok(match inner {
                    Expr::Num { value, dim } => Expr::Num { value: -value, dim },
                    other => Expr::Neg(Box::new(other)),
                })
            }
            Some(Tok::Op('+')) => {
                self.pos += 1;
                self.nested(|p| p.expr(BinOp::Mul.precedence()))
            }
            _ => self.primary(),
        }
    }

    fn primary(&mut self) -> Result<Expr, ExprError> {
        let Some(tok) = self.tokens.get(self.pos).cloned() else {
            return Err(self.end_error("a number, a name or `(`"));
        };
        self.pos += 1;
        match tok.kind {
            Tok::Number(v) => self.maybe_unit(v),
            Tok::Ident(name) => {
                if name == "table" && self.peek() == Some(&Tok::LParen) {
                    self.pos += 1;
                    return self.table(tok.span);
                }
                if let Some(Tok::LParen) = self.peek() {
                    let Some(func) = Func::from_name(&name) else {
                        return Err(ExprError {
                            limit: None,
                            message: format!("unknown function `{name}`"),
                            span: tok.span,
                            help: Some(format!(
                                "functions: {}",
                                Func::ALL
                                    .iter()
                                    .map(|f| f.name())
                                    .collect::<Vec<_>>()
                                    .join(" ")
                            )),
                        });
                    };
                    self.pos += 1;
                    let mut args = Vec::new();
                    if let Some(Tok::RParen) = self.peek() {
                    } else {
                        loop {
                            args.push(self.nested(|p| p.expr(0))?);
                            match self.peek() {
                                Some(Tok::Comma) => self.pos += 1,
                                _ => break,
                            }
                        }
                    }
                    match self.peek() {
                        Some(Tok::RParen) => self.pos += 1,
                        _ => return Err(self.end_error("`)` to close the call")),
                    }
                    if args.len() != func.arity() {
                        return Err(ExprError {
                            limit: None,
                            message: format!(
                                "`{}` takes {} argument{}, found {}",
                                func.name(),
                                func.arity(),
                                if func.arity() == 1 { "" } else { "s" },
                                args.len()
                            ),
                            span: tok.span,
                            help: None,
                        });
                    }
                    return Ok(Expr::Call(func, args.into()));
                }
                if let Some(spans) = &mut self.name_spans {
                    spans.push(tok.span.clone());
                }
                if name.contains('.') {
                    Ok(Expr::reference(name))
                } else {
                    Ok(Expr::name(name))
                }
            }
            Tok::LParen => {
                let e = self.nested(|p| p.expr(0))?;
                match self.peek() {
                    Some(Tok::RParen) => {
                        self.pos += 1;
                        Ok(e)
                    }
                    _ => Err(self.end_error("`)`")),
                }
            }
            other => {
                self.pos -= 1;
                Err(ExprError {
                    limit: None,
                    message: format!(
                        "expected a number, a name or `(`, found {}",
                        other.describe()
                    ),
                    span: self.span_here(),
                    help: None,
                })
            }
        }
    }

    /// `table(x, [[x0, y0], [x1, y1], ...])` after `table(`: linear interpolation of x through
    /// constant points with units, rewritten at once into kinks of `max` and `step`
    /// ([`crate::waveform::piecewise_linear`]). Points without a unit are pure numbers.
    fn table(&mut self, span: Range<usize>) -> Result<Expr, ExprError> {
        let x = self.nested(|p| p.expr(0))?;
        let expect = |p: &mut Parser, tok: Tok, what: &str| -> Result<(), ExprError> {
            if p.peek() == Some(&tok) {
                p.pos += 1;
                Ok(())
            } else {
                Err(p.end_error(what))
            }
        };
        expect(
            self,
            Tok::Comma,
            "`,` and the table's points `[[x0, y0], [x1, y1], ...]`",
        )?;
        expect(
            self,
            Tok::LBracket,
            "the table's points `[[x0, y0], [x1, y1], ...]`",
        )?;
        let mut points: Vec<[(f64, Option<Dim>); 2]> = Vec::new();
        loop {
            let start = self.span_here();
            expect(self, Tok::LBracket, "a point `[x, y]`")?;
            let mut pair = [(0.0, None); 2];
            for (k, slot) in pair.iter_mut().enumerate() {
                let at = self.span_here();
                let e = self.nested(|p| p.expr(0))?;
                let (Some(v), Ok(d)) = (e.eval(&mut |_| None), infer_dim(&e, &mut |_| None)) else {
                    return Err(ExprError {
                        limit: None,
                        message: format!(
                            "a table's {} must be a constant number",
                            if k == 0 { "abscissa" } else { "value" }
                        ),
                        span: at.start..self.span_here().start,
                        help: Some(
                            "write numbers with their units: `[[0 m/s, 0.5], [1 m/s, 0.3]]`".into(),
                        ),
                    });
                };
                *slot = (v, d.known());
                if k == 0 {
                    expect(self, Tok::Comma, "`,` between a point's x and y")?;
                }
            }
            expect(self, Tok::RBracket, "`]` to close the point")?;
            points.push(pair);
            if points.len() > MAX_TOKENS {
                return Err(ExprError {
                    limit: Some(Limit::Size),
                    message: "a table has too many points".into(),
                    span: start,
                    help: None,
                });
            }
            match self.peek() {
                Some(Tok::Comma) => self.pos += 1,
                _ => break,
            }
        }
        expect(self, Tok::RBracket, "`]` to close the table's points")?;
        expect(self, Tok::RParen, "`)` to close `table(`")?;
        // One dimension per column: the first unit written, and every other must agree.
        let column = |k: usize| -> Result<Dim, ExprError> {
            let mut found: Option<Dim> = None;
            for p in &points {
                if let Some(d) = p[k].1 {
                    match found {
                        Some(f) if f != d => {
                            return Err(ExprError {
                                limit: None,
                                message: format!(
                                    "the table's {} mix {} and {}",
                                    if k == 0 { "abscissae" } else { "values" },
                                    f.describe(),
                                    d.describe()
                                ),
                                span: span.clone(),
                                help: None,
                            })
                        }
                        _ => found = Some(d),
                    }
                }
            }
            Ok(found.unwrap_or(Dim::NONE))
        };
        let (xdim, ydim) = (column(0)?, column(1)?);
        let data: Vec<(f64, f64)> = points.iter().map(|p| (p[0].0, p[1].0)).collect();
        let number = |v: f64, role: crate::waveform::TableConstant| {
            use crate::waveform::TableConstant::*;
            Expr::Num {
                value: v,
                dim: Some(match role {
                    X => xdim,
                    Y => ydim,
                    Slope => ydim.div(xdim),
                }),
            }
        };
        crate::waveform::piecewise_linear(x, &data, &number).map_err(|message| ExprError {
            limit: None,
            message,
            span,
            help: None,
        })
    }

    /// After a number: a unit term `sym ([*/] sym)*` with optional integer powers, when the next
    /// name is a unit symbol written after a space.
    fn maybe_unit(&mut self, value: f64) -> Result<Expr, ExprError> {
        let is_unit_at = |p: &Parser, k: usize| -> bool {
            matches!(p.tokens.get(k), Some(Token { kind: Tok::Ident(s), .. }) if lookup_unit(s).is_some())
        };
        let Some(first) = self.tokens.get(self.pos) else {
            return Ok(Expr::num(value));
        };
        // A reciprocal unit, `1e-3 1/K`: the `1` opens a unit term that divides.
        let reciprocal = first.spaced
            && matches!(first.kind, Tok::Number(n) if n == 1.0)
            && matches!(
                self.tokens.get(self.pos + 1).map(|t| &t.kind),
                Some(Tok::Op('/'))
            )
            && is_unit_at(self, self.pos + 2);
        if reciprocal {
            self.pos += 2;
        } else if !first.spaced || !is_unit_at(self, self.pos) {
            if let Tok::Ident(s) = &first.kind {
                if !first.spaced && !s.contains('.') {
                    return Err(ExprError { limit: None,
                        message: format!("`{s}` right after a number"),
                        span: first.span.clone(),
                        help: Some("put a space between a number and its unit (`45 uH`), or `*` before a name".into()),
                    });
                }
            }
            return Ok(Expr::num(value));
        }
        let mut factor = 1.0;
        let mut dim = Dim::NONE;
        let mut dividing = reciprocal;
        while let Some(Token {
            kind: Tok::Ident(sym),
            ..
        }) = self.tokens.get(self.pos).cloned()
        {
            let unit = lookup_unit(&sym).expect("checked by is_unit_at");
            self.pos += 1;
            let mut power = 1i32;
            if let Some(Tok::Op('^')) = self.peek() {
                let neg = matches!(
                    self.tokens.get(self.pos + 1).map(|t| &t.kind),
                    Some(Tok::Op('-'))
                );
                let k = self.pos + 1 + neg as usize;
                if let Some(Tok::Number(n)) = self.tokens.get(k).map(|t| &t.kind) {
                    if n.fract() == 0.0 && n.abs() <= 12.0 {
                        power = if neg { -(*n as i32) } else { *n as i32 };
                        self.pos = k + 1;
                    }
                }
            }
            if dividing {
                power = -power;
            }
            factor *= unit.factor.powi(power);
            dim = dim.mul(unit.dim.powi(power));
            // Continue the unit term only when `*` or `/` is followed by another unit symbol.
            match self.peek() {
                Some(Tok::Op('*')) if is_unit_at(self, self.pos + 1) => {
                    dividing = false;
                    self.pos += 1;
                }
                Some(Tok::Op('/')) if is_unit_at(self, self.pos + 1) => {
                    dividing = true;
                    self.pos += 1;
                }
                _ => break,
            }
        }
        Ok(Expr::Num {
            value: value * factor,
            dim: Some(dim),
        })
    }
}

/// The dimension of an expression: known, or free (a bare number that adopts its context's).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DimOf {
    Known(Dim),
    Free,
}

impl DimOf {
    pub fn known(self) -> Option<Dim> {
        match self {
            DimOf::Known(d) => Some(d),
            DimOf::Free => None,
        }
    }
}

/// A dimension mismatch inside an expression, described for the user.
#[derive(Clone, Debug, PartialEq)]
pub struct DimError {
    pub message: String,
}

/// Infers the dimension of `e`; `dim_of_name` gives the dimension of each name and reference.
pub fn infer_dim(
    e: &Expr,
    dim_of_name: &mut impl FnMut(&Expr) -> Option<DimOf>,
) -> Result<DimOf, DimError> {
    use DimOf::*;
    let err = |message: String| Err(DimError { message });
    Ok(match e {
        Expr::Num { dim: Some(d), .. } => Known(*d),
        Expr::Num { dim: None, .. } => Free,
        Expr::Time => Known(Dim::TIME),
        Expr::Name(_) | Expr::Ref(_) | Expr::Var(_) | Expr::Der(_) => {
            dim_of_name(e).unwrap_or(Free)
        }
        Expr::Neg(a) => infer_dim(a, dim_of_name)?,
        Expr::Shared(s) => infer_dim(s, dim_of_name)?,
        Expr::Bin(op, ab) => {
            let [a, b] = &**ab;
            let da = infer_dim(a, dim_of_name)?;
            match op {
                BinOp::Add | BinOp::Sub => {
                    let db = infer_dim(b, dim_of_name)?;
                    match (da, db) {
                        (Known(x), Known(y)) if x != y => {
                            return err(format!(
                                "cannot {} {} (`{a}`) and {} (`{b}`)",
                                if *op == BinOp::Add { "add" } else { "subtract" },
                                x.describe(),
                                y.describe()
                            ))
                        }
                        (Known(x), _) | (_, Known(x)) => Known(x),
                        _ => Free,
                    }
                }
                BinOp::Mul | BinOp::Div => {
                    let db = infer_dim(b, dim_of_name)?;
                    match (da, db) {
                        (Free, Free) => Free,
                        _ => {
                            let x = da.known().unwrap_or(Dim::NONE);
                            let y = db.known().unwrap_or(Dim::NONE);
                            Known(if *op == BinOp::Mul {
                                x.mul(y)
                            } else {
                                x.div(y)
                            })
                        }
                    }
                }
                BinOp::Pow => {
                    let db = infer_dim(b, dim_of_name)?;
                    if let Known(y) = db {
                        if !y.is_none() {
                            return err(format!(
                                "an exponent must be a number, but `{b}` is {}",
                                y.describe()
                            ));
                        }
                    }
                    match da {
                        Free => Free,
                        Known(x) if x.is_none() => Known(x),
                        Known(x) => {
                            let Some(n) = b.eval(&mut |_| None) else {
                                return err(format!(
                                    "`{a}` has dimension {}, so its exponent must be a constant number, not `{b}`",
                                    x.describe()
                                ));
                            };
                            if n.fract() == 0.0 && n.abs() <= 12.0 {
                                Known(x.powi(n as i32))
                            } else if (n * 2.0).fract() == 0.0 {
                                match x.powi((n * 2.0) as i32).root(2) {
                                    Some(r) => Known(r),
                                    None => {
                                        return err(format!(
                                            "{} to the power {n} has no dimension",
                                            x.describe()
                                        ))
                                    }
                                }
                            } else {
                                return err(format!(
                                    "{} to the power {n} has no dimension",
                                    x.describe()
                                ));
                            }
                        }
                    }
                }
            }
        }
        Expr::Call(func, args) => {
            let dims: Vec<DimOf> = args
                .iter()
                .map(|a| infer_dim(a, dim_of_name))
                .collect::<Result<_, _>>()?;
            match func {
                Func::Abs | Func::Floor | Func::NoEvent => dims[0],
                // The Heaviside step of a quantity of any dimension is a pure number.
                Func::Step | Func::Sign | Func::Mode => Free,
                Func::Sqrt => match dims[0] {
                    Known(x) => match x.root(2) {
                        Some(r) => Known(r),
                        None => return err(format!("sqrt of {} has no dimension", x.describe())),
                    },
                    Free => Free,
                },
                Func::Min | Func::Max => match (dims[0], dims[1]) {
                    (Known(x), Known(y)) if x != y => {
                        return err(format!(
                            "`{}` compares {} with {}",
                            func.name(),
                            x.describe(),
                            y.describe()
                        ))
                    }
                    (Known(x), _) | (_, Known(x)) => Known(x),
                    _ => Free,
                },
                _ => {
                    if let Known(x) = dims[0] {
                        if !x.is_none() {
                            return err(format!(
                                "`{}` needs a dimensionless argument, but `{}` is {}",
                                func.name(),
                                args[0],
                                x.describe()
                            ));
                        }
                    }
                    Free
                }
            }
        }
    })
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

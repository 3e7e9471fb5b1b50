//! The lexer and the recursive-descent parser of value strings, with their limits.

use super::*;
use crate::units::lookup_unit;
use std::ops::Range;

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

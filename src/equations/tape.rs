//! Compiled evaluation: a list of expressions becomes one straight-line tape of register
//! operations, with common subexpressions shared, evaluated without allocation.
//!
//! Contract: [`Tape::compile`] accepts trees over `Var(k)` (mapped through a [`Slot`] to the
//! solver's `y`, `y'`, or a constant), `Time` and numbers; any other leaf (an unresolved name or
//! reference) is a bug of an earlier stage and is reported as `Err` with its text. [`Tape::eval`]
//! writes one value per compiled expression and never panics on any input values (non-finite
//! results are the caller's to check).

use crate::expr::{BinOp, Expr, Func};
use std::collections::HashMap;

/// Where a DAE variable's value lives at evaluation time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Slot {
    Y(usize),
    Yp(usize),
    Const(f64),
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Op {
    Const(f64),
    Y(usize),
    Yp(usize),
    Time,
    Neg(usize),
    Add(usize, usize),
    Sub(usize, usize),
    Mul(usize, usize),
    Div(usize, usize),
    PowI(usize, i32),
    Pow(usize, usize),
    Call(Func, usize, usize),
}

/// Hashable form of an op, for sharing common subexpressions (the f64 by its bits).
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
enum Key {
    Const(u64),
    Y(usize),
    Yp(usize),
    Time,
    Un(u8, usize, usize, i32),
}

#[derive(Clone, Debug, Default)]
pub struct Tape {
    ops: Vec<Op>,
    outputs: Vec<usize>,
    regs: Vec<f64>,
}

struct Compiler<'a> {
    ops: Vec<Op>,
    seen: HashMap<Key, usize>,
    slot: &'a dyn Fn(usize) -> Slot,
}

impl Compiler<'_> {
    fn push(&mut self, op: Op) -> usize {
        let key = match op {
            Op::Const(v) => Key::Const(v.to_bits()),
            Op::Y(i) => Key::Y(i),
            Op::Yp(i) => Key::Yp(i),
            Op::Time => Key::Time,
            Op::Neg(a) => Key::Un(0, a, 0, 0),
            Op::Add(a, b) => Key::Un(1, a, b, 0),
            Op::Sub(a, b) => Key::Un(2, a, b, 0),
            Op::Mul(a, b) => Key::Un(3, a, b, 0),
            Op::Div(a, b) => Key::Un(4, a, b, 0),
            Op::PowI(a, n) => Key::Un(5, a, 0, n),
            Op::Pow(a, b) => Key::Un(6, a, b, 0),
            Op::Call(f, a, b) => Key::Un(7 + f as u8, a, b, 0),
        };
        if let Some(&r) = self.seen.get(&key) {
            return r;
        }
        self.ops.push(op);
        let r = self.ops.len() - 1;
        self.seen.insert(key, r);
        r
    }

    fn expr(&mut self, e: &Expr) -> Result<usize, String> {
        Ok(match e {
            Expr::Num { value, .. } => self.push(Op::Const(*value)),
            Expr::Var(k) => match (self.slot)(*k) {
                Slot::Y(i) => self.push(Op::Y(i)),
                Slot::Yp(i) => self.push(Op::Yp(i)),
                Slot::Const(v) => self.push(Op::Const(v)),
            },
            Expr::Time => self.push(Op::Time),
            Expr::Neg(a) => {
                let a = self.expr(a)?;
                self.push(Op::Neg(a))
            }
            Expr::Bin(op, a, b) => {
                if let (BinOp::Pow, Expr::Num { value, .. }) = (op, b.as_ref()) {
                    if value.fract() == 0.0 && value.abs() <= 64.0 {
                        let a = self.expr(a)?;
                        return Ok(self.push(Op::PowI(a, *value as i32)));
                    }
                }
                let (a, b) = (self.expr(a)?, self.expr(b)?);
                self.push(match op {
                    BinOp::Add => Op::Add(a, b),
                    BinOp::Sub => Op::Sub(a, b),
                    BinOp::Mul => Op::Mul(a, b),
                    BinOp::Div => Op::Div(a, b),
                    BinOp::Pow => Op::Pow(a, b),
                })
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
                self.push(Op::Call(*f, a, b))
            }
            Expr::Name(n) | Expr::Ref(n) => return Err(format!("unresolved name `{n}`")),
            Expr::Der(k) => return Err(format!("unresolved derivative of unknown {k}")),
        })
    }
}

impl Tape {
    pub fn compile(exprs: &[Expr], slot: &dyn Fn(usize) -> Slot) -> Result<Tape, String> {
        let mut c = Compiler {
            ops: Vec::new(),
            seen: HashMap::new(),
            slot,
        };
        let mut outputs = Vec::with_capacity(exprs.len());
        for e in exprs {
            outputs.push(c.expr(e)?);
        }
        let regs = vec![0.0; c.ops.len()];
        Ok(Tape {
            ops: c.ops,
            outputs,
            regs,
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

    /// Evaluates every expression; `out` has one entry per compiled expression.
    pub fn eval(&mut self, t: f64, y: &[f64], yp: &[f64], out: &mut [f64]) {
        let r = &mut self.regs;
        for (k, op) in self.ops.iter().enumerate() {
            let v = match *op {
                Op::Const(v) => v,
                Op::Y(i) => y.get(i).copied().unwrap_or(f64::NAN),
                Op::Yp(i) => yp.get(i).copied().unwrap_or(f64::NAN),
                Op::Time => t,
                Op::Neg(a) => -r[a],
                Op::Add(a, b) => r[a] + r[b],
                Op::Sub(a, b) => r[a] - r[b],
                Op::Mul(a, b) => r[a] * r[b],
                Op::Div(a, b) => r[a] / r[b],
                Op::PowI(a, n) => r[a].powi(n),
                Op::Pow(a, b) => r[a].powf(r[b]),
                Op::Call(f, a, b) => f.apply(r[a], r[b]),
            };
            r[k] = v;
        }
        for (o, &reg) in out.iter_mut().zip(&self.outputs) {
            *o = r[reg];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expr::parse;

    #[test]
    fn tape_agrees_with_the_tree_walk_and_shares_subexpressions() {
        let text = "sin(x)*cos(x) + sin(x)^2 - x/(1 + y) + max(x, y) + 2^y";
        let e = parse(text).unwrap().substitute(&mut |n| match n {
            Expr::Name(s) if s == "x" => Some(Expr::Var(0)),
            Expr::Name(s) if s == "y" => Some(Expr::Var(1)),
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
            .filter(|o| matches!(o, Op::Call(Func::Sin, ..)))
            .count();
        assert_eq!(sins, 1);
    }

    #[test]
    fn unresolved_names_are_reported() {
        let e = parse("a + 1").unwrap();
        let err = Tape::compile(&[e], &|_| Slot::Const(0.0)).unwrap_err();
        assert!(err.contains("`a`"));
    }
}

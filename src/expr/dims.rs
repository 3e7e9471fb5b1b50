//! Dimensions of expressions: known, or free (a bare number that adopts its context's).
//!
//! Contract: a bare number adopts the dimension its context needs where that is determined: in
//! a sum or a comparison (`m + 5` is a mass) and as a factor of the argument of a function that
//! takes a pure number (`sin(2*pi*50*t)`: the 50 is 1/s). Elsewhere a product keeps the
//! dimension of its other factors (`2*m` is a mass): a numeric coefficient never hides a
//! mistake in the dimensions of the rest.

use super::*;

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
                        // A bare number among the argument's factors adopts what makes it a
                        // pure number: in `sin(2*pi*50*t)` the 50 is 50 Hz.
                        if !x.is_none() && !has_free_factor(&args[0], dim_of_name)? {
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

/// Whether a factor of the product `e` (through `*`, `/`, signs) is free: a bare number, or a
/// name whose value is one, that can take whatever dimension the product needs.
fn has_free_factor(
    e: &Expr,
    dim_of_name: &mut impl FnMut(&Expr) -> Option<DimOf>,
) -> Result<bool, DimError> {
    Ok(match e {
        Expr::Bin(BinOp::Mul | BinOp::Div, ab) => {
            let [a, b] = &**ab;
            has_free_factor(a, dim_of_name)? || has_free_factor(b, dim_of_name)?
        }
        Expr::Neg(a) => has_free_factor(a, dim_of_name)?,
        Expr::Shared(s) => has_free_factor(s, dim_of_name)?,
        _ => infer_dim(e, dim_of_name)? == DimOf::Free,
    })
}

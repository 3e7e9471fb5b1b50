//! The reduced DAE as IDA sees it: residuals and the exact Jacobian evaluated from compiled tapes.
//!
//! Contract: [`CompiledDae`] evaluates `F(t, y, y')` and `dF/dy + cj*dF/dy'` (pattern fixed at
//! compile time) without allocating, records the first residual row that turned non-finite (so
//! a failure can name its equation), and reports it to IDA as recoverable. [`CompiledDae::project`]
//! makes a point consistent (algebraic unknowns and state derivatives solved for fixed states):
//! outputs are taken at consistent points, so they satisfy the model's equations, including the
//! through-sums, to rounding rather than to the integration tolerance.

use super::{Dae, Recoverable};
use crate::equations::tape::{Slot, Tape};
use crate::structure::Reduced;
use faer::linalg::solvers::Solve;

pub struct CompiledDae {
    n: usize,
    residual: Tape,
    jac: Tape,
    /// (row, col, output index of dF/dy, of dF/dy') per nonzero.
    layout: Vec<(usize, usize, Option<usize>, Option<usize>)>,
    jac_values: Vec<f64>,
    differential: Vec<bool>,
    events: Tape,
    /// First non-finite residual: (time, row).
    pub nonfinite: Option<(f64, usize)>,
    projection: ProjectionBuffers,
}

impl CompiledDae {
    /// Compiles the residuals, the Jacobian entries and the event functions (over the same slots).
    pub fn new(r: &Reduced, events: &[crate::expr::Expr]) -> Result<CompiledDae, String> {
        let slot = |k: usize| r.slots.get(k).copied().unwrap_or(Slot::Const(f64::NAN));
        let residual = Tape::compile(&r.residuals, &slot)?;
        let mut exprs = Vec::new();
        let mut layout = Vec::new();
        for e in &r.jacobian {
            let dy = e.dy.as_ref().map(|d| {
                exprs.push(d.clone());
                exprs.len() - 1
            });
            let dyp = e.dyp.as_ref().map(|d| {
                exprs.push(d.clone());
                exprs.len() - 1
            });
            layout.push((e.row, e.col, dy, dyp));
        }
        let jac = Tape::compile(&exprs, &slot)?;
        let events: Vec<_> = events.iter().map(|e| r.substitute_aliases(e)).collect();
        let events = Tape::compile(&events, &slot)?;
        let n = r.y_vars.len();
        Ok(CompiledDae {
            n,
            residual,
            jac_values: vec![0.0; exprs.len()],
            jac,
            layout,
            differential: r.differential.clone(),
            events,
            nonfinite: None,
            projection: ProjectionBuffers::default(),
        })
    }

    pub fn residual_ops(&self) -> usize {
        self.residual.op_count()
    }
    pub fn jacobian_nonzeros(&self) -> usize {
        self.layout.len()
    }

    /// Fills `dy` and `dyp` (dense, column-major n*n) with the two parts of the Jacobian.
    fn jacobian_parts(&mut self, t: f64, y: &[f64], yp: &[f64], dy: &mut [f64], dyp: &mut [f64]) {
        self.jac.eval(t, y, yp, &mut self.jac_values);
        dy.fill(0.0);
        dyp.fill(0.0);
        let n = self.n;
        for &(row, col, a, b) in &self.layout {
            if let Some(a) = a {
                dy[col * n + row] = self.jac_values[a];
            }
            if let Some(b) = b {
                dyp[col * n + row] = self.jac_values[b];
            }
        }
    }

    /// Solves `F(t, y, y') = 0` for the algebraic entries of `y` and the derivatives of the
    /// states, the states held fixed: Newton with the exact Jacobian, refactored only when the
    /// chord iteration stops contracting. Returns the final residual norm, or None when the
    /// iteration failed.
    pub fn project(&mut self, t: f64, y: &mut [f64], yp: &mut [f64]) -> Option<f64> {
        let n = self.n;
        // Tiny systems: threads cost more than they save.
        faer::set_global_parallelism(faer::Par::Seq);
        let mut p = std::mem::take(&mut self.projection);
        p.resize(n);
        let mut lu: Option<faer::linalg::solvers::PartialPivLu<f64>> = None;
        let mut last_step = f64::INFINITY;
        let mut result = None;
        let mut last_norm = f64::INFINITY;
        for _ in 0..12 {
            self.residual.eval(t, y, yp, &mut p.r);
            let norm = p.r.iter().fold(0.0f64, |a, b| a.max(b.abs()));
            if !norm.is_finite() {
                break;
            }
            // Converged, or stalled at rounding level with a fresh Jacobian.
            if norm == 0.0 || (norm > 0.5 * last_norm && lu.is_none() && last_step < 1e-8) {
                result = Some(norm);
                break;
            }
            last_norm = norm;
            if lu.is_none() {
                self.jacobian_parts(t, y, yp, &mut p.dy, &mut p.dyp);
                let a = faer::Mat::<f64>::from_fn(n, n, |i, j| {
                    if self.differential[j] {
                        p.dyp[j * n + i]
                    } else {
                        p.dy[j * n + i]
                    }
                });
                lu = Some(a.partial_piv_lu());
            }
            let mut rhs = faer::Mat::<f64>::from_fn(n, 1, |i, _| -p.r[i]);
            if let Some(lu) = &lu {
                lu.solve_in_place(&mut rhs);
            }
            let mut step = 0.0f64;
            let mut finite = true;
            for j in 0..n {
                let d = rhs[(j, 0)];
                finite &= d.is_finite();
                let z = if self.differential[j] {
                    &mut yp[j]
                } else {
                    &mut y[j]
                };
                step = step.max(d.abs() / (z.abs() + 1e-6));
                *z += d;
            }
            if !finite {
                break;
            }
            if step < 1e-14 {
                self.residual.eval(t, y, yp, &mut p.r);
                result = Some(p.r.iter().fold(0.0f64, |a, b| a.max(b.abs())));
                break;
            }
            if step > 0.5 * last_step {
                lu = None;
            }
            last_step = step;
        }
        self.projection = p;
        result
    }

    pub fn residual_into(&mut self, t: f64, y: &[f64], yp: &[f64], r: &mut [f64]) {
        self.residual.eval(t, y, yp, r);
    }
}

#[derive(Default)]
struct ProjectionBuffers {
    r: Vec<f64>,
    dy: Vec<f64>,
    dyp: Vec<f64>,
}

impl ProjectionBuffers {
    fn resize(&mut self, n: usize) {
        self.r.resize(n, 0.0);
        self.dy.resize(n * n, 0.0);
        self.dyp.resize(n * n, 0.0);
    }
}

impl Dae for CompiledDae {
    fn size(&self) -> usize {
        self.n
    }
    fn residual(
        &mut self,
        t: f64,
        y: &[f64],
        yp: &[f64],
        r: &mut [f64],
    ) -> Result<(), Recoverable> {
        self.residual.eval(t, y, yp, r);
        if let Some(row) = r.iter().position(|x| !x.is_finite()) {
            if self.nonfinite.is_none() {
                self.nonfinite = Some((t, row));
            }
            return Err(Recoverable);
        }
        Ok(())
    }
    fn jacobian(
        &mut self,
        t: f64,
        cj: f64,
        y: &[f64],
        yp: &[f64],
        jac: &mut [f64],
    ) -> Option<Result<(), Recoverable>> {
        self.jac.eval(t, y, yp, &mut self.jac_values);
        jac.fill(0.0);
        let n = self.n;
        for &(row, col, a, b) in &self.layout {
            let mut v = 0.0;
            if let Some(a) = a {
                v += self.jac_values[a];
            }
            if let Some(b) = b {
                v += cj * self.jac_values[b];
            }
            jac[col * n + row] = v;
        }
        if jac.iter().all(|x| x.is_finite()) {
            Some(Ok(()))
        } else {
            Some(Err(Recoverable))
        }
    }
    fn root_count(&self) -> usize {
        self.events.len()
    }
    fn roots(&mut self, t: f64, y: &[f64], yp: &[f64], g: &mut [f64]) {
        self.events.eval(t, y, yp, g);
    }
}

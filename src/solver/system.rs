//! The reduced DAE as IDA sees it: residuals and the exact Jacobian evaluated from compiled tapes.
//!
//! Contract: [`CompiledDae`] evaluates `F(t, y, y')` and `dF/dy + cj*dF/dy'` (pattern fixed at
//! compile time) without allocating, records the first residual row that turned non-finite (so
//! a failure can name its equation), and reports it to IDA as recoverable. [`CompiledDae::project`]
//! makes a point consistent (algebraic unknowns and state derivatives solved for fixed states):
//! outputs are taken at consistent points, so they satisfy the model's equations, including the
//! through-sums, to rounding rather than to the integration tolerance.

use super::{Dae, Recoverable};
use crate::equations::tape::{ModeTable, Slot, Tape};
use crate::structure::{Partial, Reduced};

pub struct CompiledDae {
    n: usize,
    residual: Tape,
    jac: Tape,
    /// Per nonzero, in (row, col) order: where its two parts are in `jac_values`.
    layout: Vec<Nonzero>,
    /// The pattern in CSC form, and each layout entry's position in it.
    csc_col_ptr: Vec<usize>,
    csc_row_idx: Vec<usize>,
    csc_position: Vec<u32>,
    /// The Jacobian tape's outputs, then a zero (the part an entry does not have), then the
    /// constant parts, written once here: most of a network's entries are constants, and they
    /// cost the tape nothing.
    jac_values: Vec<f64>,
    differential: Vec<bool>,
    /// Branch of each non-smooth function (+1/-1), and the arguments that decide them.
    modes: Vec<f64>,
    /// The largest magnitude each mode's argument has had (the scale of its hysteresis).
    mode_scale: Vec<f64>,
    mode_arguments: Tape,
    /// Per hybrid element (a stick-slip friction): the mode that holds its discrete state.
    hybrid_mode: Vec<usize>,
    /// Per mode: whether a hybrid element owns it (its sign is not decided by an argument).
    owned: Vec<bool>,
    /// Per hybrid element: relative velocity, force and static limit, in that order.
    switching: Tape,
    switch_values: Vec<f64>,
    events: Tape,
    /// First non-finite residual: (time, row).
    pub nonfinite: Option<(f64, usize)>,
    projection: ProjectionBuffers,
    /// The output samples' own: a run's path (its starts and restarts, which use `projection`)
    /// must not depend on whether, or which, samples were projected.
    sample_projection: ProjectionBuffers,
    /// The projection's factorization: None by size ([`SPARSE_PROJECTION_FROM`]), or as set.
    sparse_projection: Option<bool>,
    /// The projection stops when the step it predicts next, relative to each unknown, is
    /// below this ([`CompiledDae::set_projection_tolerance`]).
    projection_tolerance: f64,
}

/// The projection's stopping rule when no run has set one: rounding level.
pub const PROJECTION_TOLERANCE_FLOOR: f64 = 1e-11;

/// From this many unknowns the consistent-point projection factors its matrix with faer's
/// sparse LU on the Jacobian's pattern. Dense, a network of 2*10^4 unknowns asked for 6.4 GB of
/// buffers and 10^12 operations a factorization (a large model with a stick-slip friction,
/// or any linear analysis beyond a few hundred unknowns).
pub const SPARSE_PROJECTION_FROM: usize = 400;

/// One nonzero of the Jacobian, 16 bytes: its place and the positions of `dF/dy` and `dF/dy'`
/// in `jac_values`.
#[derive(Clone, Copy, Debug)]
struct Nonzero {
    row: u32,
    col: u32,
    dy: u32,
    dyp: u32,
}

impl CompiledDae {
    /// Compiles the residuals, the Jacobian entries and the event functions (over the same slots).
    pub fn new(r: &Reduced, events: &[crate::expr::Expr]) -> Result<CompiledDae, String> {
        let slot = |k: usize| r.slots.get(k).copied().unwrap_or(Slot::Const(f64::NAN));
        let mut table = ModeTable::default();
        let residual = Tape::compile_locked(&r.residuals, &slot, &mut table)?;
        let parts = || {
            r.jacobian
                .iter()
                .flat_map(|e| e.dy.iter().chain(e.dyp.iter()))
        };
        let expressions = parts().filter(|p| matches!(p, Partial::Expr(_))).count();
        if expressions + 2 * r.jacobian.len() >= u32::MAX as usize {
            return Err(format!(
                "a Jacobian of {} nonzeros is more than this solver addresses",
                r.jacobian.len()
            ));
        }
        // Entries in (row, col) order, dF/dy before dF/dy'; the expressions compiled where
        // they are.
        let zero = expressions as u32;
        let mut jac_values = vec![0.0; expressions + 1];
        let mut next_expression = 0;
        let mut place = |part: &Option<Partial>| match part {
            None => zero,
            Some(Partial::Expr(_)) => {
                next_expression += 1;
                next_expression - 1
            }
            Some(Partial::Const(v)) => {
                jac_values.push(*v);
                (jac_values.len() - 1) as u32
            }
        };
        let layout: Vec<Nonzero> = r
            .jacobian
            .iter()
            .map(|e| Nonzero {
                row: e.row,
                col: e.col,
                dy: place(&e.dy),
                dyp: place(&e.dyp),
            })
            .collect();
        let jac = Tape::compile_locked(
            parts().filter_map(|p| match p {
                Partial::Expr(e) => Some(e.as_ref()),
                Partial::Const(_) => None,
            }),
            &slot,
            &mut table,
        )?;
        let n = r.y_vars.len();
        // Column-major order of the nonzeros, rows sorted within a column: the layout's rows
        // never decrease (the structure stage and its quadratures emit them row by row), so a
        // stable counting pass by column keeps them sorted.
        if layout.windows(2).any(|w| w[1].row < w[0].row) {
            return Err("the Jacobian's entries are not in row order (a bondsim bug)".into());
        }
        let mut csc_col_ptr = vec![0usize; n + 1];
        for e in &layout {
            csc_col_ptr[e.col as usize + 1] += 1;
        }
        for j in 0..n {
            csc_col_ptr[j + 1] += csc_col_ptr[j];
        }
        let mut next = csc_col_ptr.clone();
        let mut csc_row_idx = vec![0usize; layout.len()];
        let mut csc_position = vec![0u32; layout.len()];
        for (k, e) in layout.iter().enumerate() {
            let pos = next[e.col as usize];
            next[e.col as usize] += 1;
            csc_position[k] = pos as u32;
            csc_row_idx[pos] = e.row as usize;
        }
        // The hybrid elements' switching quantities read the same locked branches (a normal
        // force `abs(yoke.fx)`), so they are compiled into the same table.
        let switching_exprs: Vec<crate::expr::Expr> = r
            .dae
            .hybrid
            .iter()
            .flat_map(|h| [&h.velocity, &h.force, &h.limit])
            .map(|e| r.substitute_aliases(e))
            .collect();
        let switching = Tape::compile_locked(&switching_exprs, &slot, &mut table)?;
        let hybrid_mode: Vec<usize> = (0..r.dae.hybrid.len())
            .map(|k| table.mode_of_hybrid(k))
            .collect();
        let mut owned = vec![false; table.arguments.len()];
        for &m in &hybrid_mode {
            owned[m] = true;
        }
        let mode_arguments = Tape::compile(&table.arguments, &slot)?;
        let events: Vec<_> = events.iter().map(|e| r.substitute_aliases(e)).collect();
        let events = Tape::compile(&events, &slot)?;
        Ok(CompiledDae {
            n,
            residual,
            jac_values,
            jac,
            layout,
            csc_col_ptr,
            csc_row_idx,
            csc_position,
            differential: r.differential.clone(),
            modes: vec![1.0; table.arguments.len()],
            mode_scale: vec![0.0; table.arguments.len()],
            mode_arguments,
            switch_values: vec![0.0; switching_exprs.len()],
            switching,
            hybrid_mode,
            owned,
            events,
            nonfinite: None,
            projection: ProjectionBuffers::default(),
            sample_projection: ProjectionBuffers::default(),
            sparse_projection: None,
            projection_tolerance: PROJECTION_TOLERANCE_FLOOR,
        })
    }

    /// Number of non-smooth functions locked to modes (their arguments come first among the
    /// event functions).
    pub fn mode_count(&self) -> usize {
        self.modes.len()
    }

    /// Sets every mode from the sign of its argument at a point (a start or a restart). An
    /// argument exactly at zero (a model at rest) leaves its function free, evaluated as
    /// written, until [`CompiledDae::check_modes`] sees which way it went.
    pub fn init_modes(&mut self, t: f64, y: &[f64], yp: &[f64]) {
        let mut v = vec![0.0; self.modes.len()];
        self.mode_arguments.eval(t, y, yp, &mut v);
        for ((m, x), &owned) in self.modes.iter_mut().zip(v).zip(&self.owned) {
            if owned {
                continue;
            }
            *m = if x > 0.0 {
                1.0
            } else if x < 0.0 {
                -1.0
            } else {
                0.0
            };
        }
    }

    /// Locks free modes whose argument has left zero, and corrects locked modes whose argument
    /// has the other sign (a crossing the root finder could not see). True when a locked mode
    /// changed: the integrator must restart.
    pub fn check_modes(&mut self, t: f64, y: &[f64], yp: &[f64]) -> bool {
        let mut v = vec![0.0; self.modes.len()];
        self.mode_arguments.eval(t, y, yp, &mut v);
        let mut changed = false;
        if self.mode_scale.len() != self.modes.len() {
            self.mode_scale = vec![0.0; self.modes.len()];
        }
        for (((m, x), scale), &owned) in self
            .modes
            .iter_mut()
            .zip(v)
            .zip(self.mode_scale.iter_mut())
            .zip(&self.owned)
        {
            if owned {
                continue;
            }
            *scale = scale.max(x.abs());
            // Hysteresis: right after a switch the argument sits at rounding level on either
            // side; only a clear disagreement flips a locked branch.
            if *m != 0.0 && x.abs() <= 1e-9 * *scale {
                continue;
            }
            let sign = if x > 0.0 {
                1.0
            } else if x < 0.0 {
                -1.0
            } else {
                continue;
            };
            if *m == 0.0 {
                *m = sign;
            } else if *m != sign {
                *m = sign;
                changed = true;
            }
        }
        changed
    }

    /// After the argument of mode `i` crossed zero in direction `dir`; true when the branch
    /// changed.
    pub fn set_mode(&mut self, i: usize, dir: i32) -> bool {
        if self.owned.get(i).copied().unwrap_or(false) {
            return false;
        }
        let Some(m) = self.modes.get_mut(i) else {
            return false;
        };
        let new = if dir > 0 { 1.0 } else { -1.0 };
        let changed = *m != new;
        *m = new;
        changed
    }

    /// The number of hybrid elements (stick-slip frictions).
    pub fn hybrid_count(&self) -> usize {
        self.hybrid_mode.len()
    }

    /// Whether some hybrid element is stuck: its holding force, an algebraic unknown, decides
    /// when it breaks away, so the error test must watch the algebraic unknowns too.
    pub fn any_stuck(&self) -> bool {
        self.hybrid_mode.iter().any(|&i| self.modes[i] == 0.0)
    }

    /// The hybrid element that owns mode `i`, if one does.
    pub fn hybrid_of_mode(&self, i: usize) -> Option<usize> {
        self.hybrid_mode.iter().position(|&m| m == i)
    }

    /// Element `k`'s discrete mode: -1 sliding backward, 0 stuck, 1 sliding forward.
    pub fn hybrid_mode(&self, k: usize) -> f64 {
        self.modes[self.hybrid_mode[k]]
    }

    pub fn set_hybrid_mode(&mut self, k: usize, mode: f64) {
        let i = self.hybrid_mode[k];
        self.modes[i] = mode;
    }

    /// Per element, (relative velocity, force, static limit) at a point, in the current modes.
    pub fn hybrid_values(&mut self, t: f64, y: &[f64], yp: &[f64]) -> Vec<[f64; 3]> {
        self.switching
            .eval_in_modes(t, y, yp, &self.modes, &mut self.switch_values);
        self.switch_values
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect()
    }

    /// Element `k`'s switching function: the sliding velocity in the sliding direction, or,
    /// stuck, the margin of the static limit over the holding force. It falls through zero
    /// when the mode must change, and is positive while it holds.
    pub fn switching_function(mode: f64, [velocity, force, limit]: [f64; 3]) -> f64 {
        if mode != 0.0 {
            mode * velocity
        } else {
            limit - force.abs()
        }
    }

    /// The Jacobian entries that are expressions, into the front of `jac_values`.
    fn eval_jacobian_tape(&mut self, t: f64, y: &[f64], yp: &[f64]) {
        let expressions = self.jac.len();
        self.jac
            .eval_in_modes(t, y, yp, &self.modes, &mut self.jac_values[..expressions]);
    }

    /// `dF/dy + cj*dF/dy'` of one nonzero, once the tape has been evaluated.
    fn entry_value(&self, e: &Nonzero, cj: f64) -> f64 {
        self.jac_values[e.dy as usize] + cj * self.jac_values[e.dyp as usize]
    }

    pub fn residual_ops(&self) -> usize {
        self.residual.op_count()
    }
    pub fn jacobian_nonzeros(&self) -> usize {
        self.layout.len()
    }

    /// `dF/dy` and `dF/dy'` at a point, dense and column-major (linear analysis).
    pub fn jacobian_dense_parts(
        &mut self,
        t: f64,
        y: &[f64],
        yp: &[f64],
        dy: &mut [f64],
        dyp: &mut [f64],
    ) {
        self.jacobian_parts(t, y, yp, dy, dyp)
    }

    /// `dF/dy` and `dF/dy'` at a point, one (row, column, dy, dy') per nonzero of the pattern,
    /// in (row, column) order (sparse linear analysis).
    pub fn jacobian_entries(
        &mut self,
        t: f64,
        y: &[f64],
        yp: &[f64],
    ) -> Vec<(usize, usize, f64, f64)> {
        self.eval_jacobian_tape(t, y, yp);
        self.layout
            .iter()
            .map(|e| {
                (
                    e.row as usize,
                    e.col as usize,
                    self.jac_values[e.dy as usize],
                    self.jac_values[e.dyp as usize],
                )
            })
            .collect()
    }

    /// Fills `dy` and `dyp` (dense, column-major n*n) with the two parts of the Jacobian.
    fn jacobian_parts(&mut self, t: f64, y: &[f64], yp: &[f64], dy: &mut [f64], dyp: &mut [f64]) {
        self.eval_jacobian_tape(t, y, yp);
        dy.fill(0.0);
        dyp.fill(0.0);
        let n = self.n;
        for e in &self.layout {
            let at = e.col as usize * n + e.row as usize;
            dy[at] = self.jac_values[e.dy as usize];
            dyp[at] = self.jac_values[e.dyp as usize];
        }
    }

    /// Solves `F(t, y, y') = 0` for the algebraic entries of `y` and the derivatives of the
    /// states, the states held fixed: Newton with the exact Jacobian, refactored only when the
    /// chord iteration stops contracting. Returns the residual norm before the last Newton step
    /// (a bound on the final one), or None when the iteration failed.
    pub fn project(&mut self, t: f64, y: &mut [f64], yp: &mut [f64]) -> Option<f64> {
        self.resize_projection();
        // The previous sample's factorization, used again (a chord iteration), or, for a
        // small system whose last solve took more than three residuals with it, a new one at
        // this point: on the clipper's 0.6 s run the previous sample's, a few degrees of crank
        // earlier, contracted by about 0.1 an iteration (4 residuals a sample, against 2 with
        // a fresh one; 6 % of the run), while at rtol 1e-8 (the study's runs) it contracts
        // fast. A sparse LU costs many residuals and is kept. Either goes on to Newton proper
        // from its best iterate when the chord stops contracting.
        if self.projection.sparse.is_none() && self.projection.last_residuals > 3 {
            self.projection.invalidate();
        }
        self.newton(t, y, yp, false)
    }

    /// [`CompiledDae::project`] for an output sample, with the samples' own factorization:
    /// what it leaves behind never reaches the run's starts and restarts.
    pub fn project_sample(&mut self, t: f64, y: &mut [f64], yp: &mut [f64]) -> Option<f64> {
        std::mem::swap(&mut self.projection, &mut self.sample_projection);
        let result = self.project(t, y, yp);
        std::mem::swap(&mut self.projection, &mut self.sample_projection);
        result
    }

    /// [`CompiledDae::project`], failing also when the equations are singular or nearly so at
    /// the point (a pivot below 1e-10 of the largest): a stuck friction whose holding force
    /// the network does not determine (a guard at the Scotch-yoke's dead centre). A fresh
    /// factorization at the point, then the chord, Newton proper only when the chord stops
    /// contracting fivefold; the pivots are the last factorization's. A fresh Jacobian at
    /// every iteration cost the clipper's 0.6 s run 2 % more instructions (598 event-iteration
    /// solves) for the same samples.
    pub fn project_regular(&mut self, t: f64, y: &mut [f64], yp: &mut [f64]) -> Option<f64> {
        self.resize_projection();
        self.projection.invalidate();
        let norm = self.newton(t, y, yp, false)?;
        let (lo, hi) = match &self.projection.sparse {
            Some(s) => s.pivot_range(),
            None => {
                let d = &self.projection.lu;
                (0..d.n).fold((f64::INFINITY, 0.0f64), |(lo, hi), i| {
                    let u = d.diagonal(i).abs();
                    (lo.min(u), hi.max(u))
                })
            }
        };
        (self.n == 0 || lo > 1e-10 * hi).then_some(norm)
    }

    /// Chooses the projection's factorization: Some(true) sparse, Some(false) dense, None by
    /// size (the tests compare the two).
    pub fn set_sparse_projection(&mut self, sparse: Option<bool>) {
        self.sparse_projection = sparse;
        self.projection = ProjectionBuffers::default();
        self.sample_projection = ProjectionBuffers::default();
    }

    /// How close the projection takes its unknowns to the consistent point: a step below
    /// `tolerance` of each unknown (plus 1e-6) is the last (not below
    /// [`PROJECTION_TOLERANCE_FLOOR`]).
    pub fn set_projection_tolerance(&mut self, tolerance: f64) {
        self.projection_tolerance = if tolerance.is_finite() {
            tolerance.max(PROJECTION_TOLERANCE_FLOOR)
        } else {
            PROJECTION_TOLERANCE_FLOOR
        };
    }

    fn resize_projection(&mut self) {
        let sparse = self
            .sparse_projection
            .unwrap_or(self.n >= SPARSE_PROJECTION_FROM);
        let pattern = sparse.then_some((&self.csc_col_ptr[..], &self.csc_row_idx[..]));
        self.projection.resize(self.n, pattern);
    }

    /// Newton on the consistent-point equations. `refactor`: a fresh Jacobian at every
    /// iteration; otherwise the stored factorization first (a chord iteration), and Newton
    /// proper from the best iterate as soon as the chord fails to cut the residual fivefold.
    fn newton(&mut self, t: f64, y: &mut [f64], yp: &mut [f64], refactor: bool) -> Option<f64> {
        let n = self.n;
        let mut p = std::mem::take(&mut self.projection);
        // `fresh`: Newton proper (a new Jacobian at every iteration). Otherwise the stored
        // factorization, made here at the first iterate when there is none.
        let mut fresh = refactor;
        let mut result = None;
        let (mut last_norm, mut last_step) = (f64::INFINITY, f64::INFINITY);
        // The iterate before the last step, to return to when a chord step made things worse.
        let (mut y_prev, mut yp_prev) = (Vec::new(), Vec::new());
        let mut it = 0;
        while it < 12 {
            it += 1;
            self.residual.eval_in_modes(t, y, yp, &self.modes, &mut p.r);
            let norm = p.r.iter().fold(0.0f64, |a, b| a.max(b.abs()));
            if norm == 0.0 {
                result = Some(0.0);
                break;
            }
            let ratio = norm / last_norm;
            // False for NaN too: a non-finite residual is no contraction.
            let (fast, contracting, better) = (ratio <= 0.2, ratio <= 0.5, norm < last_norm);
            if !fresh && !fast && !y_prev.is_empty() {
                // A stale factorization must contract quickly to be worth keeping: Newton
                // proper from here, or from the iterate before when this one is worse.
                if !better {
                    y.copy_from_slice(&y_prev);
                    yp.copy_from_slice(&yp_prev);
                }
                fresh = true;
                last_norm = f64::INFINITY;
                continue;
            }
            if !norm.is_finite() {
                break;
            }
            if !contracting {
                // Not contracting: at rounding level after tiny steps, or failing.
                if last_step < 1e-8 {
                    result = Some(norm.min(last_norm));
                }
                break;
            }
            last_norm = norm;
            let chord_from_here = !fresh && !p.factored();
            if fresh || chord_from_here {
                if let Some(lu) = p.sparse.as_mut() {
                    self.eval_jacobian_tape(t, y, yp);
                    for (e, &at) in self.layout.iter().zip(&self.csc_position) {
                        let part = if self.differential[e.col as usize] {
                            e.dyp
                        } else {
                            e.dy
                        };
                        p.values[at as usize] = self.jac_values[part as usize];
                    }
                    if lu.factor(&p.values).is_err() {
                        break;
                    }
                } else {
                    self.jacobian_parts(t, y, yp, &mut p.dy, &mut p.dyp);
                    let (dy, dyp, differential) = (&p.dy, &p.dyp, &self.differential);
                    // Column j of the matrix: dF/dy' for a state (its derivative is solved
                    // for), dF/dy for an algebraic unknown.
                    p.lu.factor(|j| {
                        let part = if differential[j] { dyp } else { dy };
                        &part[j * n..(j + 1) * n]
                    });
                }
            }
            for (d, r) in p.delta.iter_mut().zip(&p.r) {
                *d = -r;
            }
            if let Some(lu) = p.sparse.as_mut() {
                if !lu.solve(&mut p.delta) {
                    p.invalidate();
                    break;
                }
            } else {
                p.lu.solve(&mut p.delta);
            }
            if !fresh {
                y_prev.clear();
                y_prev.extend_from_slice(y);
                yp_prev.clear();
                yp_prev.extend_from_slice(yp);
            }
            let mut step = 0.0f64;
            let mut finite = true;
            for (((&d, &differential), y), yp) in p
                .delta
                .iter()
                .zip(&self.differential)
                .zip(y.iter_mut())
                .zip(yp.iter_mut())
            {
                finite &= d.is_finite();
                let z = if differential { yp } else { y };
                step = step.max(d.abs() / (z.abs() + 1e-6));
                *z += d;
            }
            if !finite {
                p.invalidate();
                break;
            }
            last_step = step;
            // Converged: a step this small (or, for a contracting chord, the next one it
            // predicts) leaves the residual at rounding level, so it is not evaluated again;
            // the norm before the step bounds it.
            let next = if fresh || chord_from_here || !(ratio > 0.0 && ratio.is_finite()) {
                // Newton proper, or the chord's first step (no rate yet).
                step
            } else {
                step * ratio
            };
            if next < self.projection_tolerance {
                result = Some(norm);
                break;
            }
        }
        p.last_residuals = it;
        self.projection = p;
        result
    }

    pub fn residual_into(&mut self, t: f64, y: &[f64], yp: &[f64], r: &mut [f64]) {
        self.residual.eval_in_modes(t, y, yp, &self.modes, r);
    }
}

struct ProjectionBuffers {
    lu: DenseLu,
    /// Instead of `lu` from [`SPARSE_PROJECTION_FROM`] unknowns, with its values in CSC order.
    sparse: Option<super::sparse::SparseLu>,
    values: Vec<f64>,
    /// Residuals the last solve evaluated.
    last_residuals: usize,
    delta: Vec<f64>,
    r: Vec<f64>,
    dy: Vec<f64>,
    dyp: Vec<f64>,
}

impl Default for ProjectionBuffers {
    fn default() -> Self {
        ProjectionBuffers {
            lu: DenseLu::new(0),
            sparse: None,
            values: Vec::new(),
            last_residuals: 0,
            delta: Vec::new(),
            r: Vec::new(),
            dy: Vec::new(),
            dyp: Vec::new(),
        }
    }
}

impl ProjectionBuffers {
    fn factored(&self) -> bool {
        match &self.sparse {
            Some(s) => s.is_factored(),
            None => self.lu.factored,
        }
    }
    fn invalidate(&mut self) {
        self.lu.factored = false;
        if let Some(s) = self.sparse.as_mut() {
            s.invalidate();
        }
    }
    /// Buffers for `n` unknowns: dense, or sparse on `pattern` (CSC column pointers and rows).
    fn resize(&mut self, n: usize, pattern: Option<(&[usize], &[usize])>) {
        match pattern {
            Some((col_ptr, row_idx)) => {
                if self.sparse.as_ref().is_none_or(|s| s.size() != n) {
                    // An ordering that fails leaves the dense path, which reports singularity
                    // in the usual way.
                    self.sparse =
                        super::sparse::SparseLu::new(n, col_ptr.to_vec(), row_idx.to_vec()).ok();
                    self.values = vec![0.0; row_idx.len()];
                }
            }
            None => self.sparse = None,
        }
        if self.sparse.is_none() {
            if self.lu.n != n {
                self.lu = DenseLu::new(n);
            }
            self.dy.resize(n * n, 0.0);
            self.dyp.resize(n * n, 0.0);
        }
        self.r.resize(n, 0.0);
        self.delta.resize(n, 0.0);
    }
}

/// A dense LU with partial pivoting, written out for the projection's small systems (the
/// clipper's 8 unknowns): it factors and solves thousands of them per run, where faer's general
/// blocked LU spent most of its time in set-up (its 8 x 8 factor cost 14 times the
/// arithmetic). Every buffer is allocated once; `lu` is column-major and holds L (unit lower)
/// and U together.
struct DenseLu {
    n: usize,
    lu: Vec<f64>,
    /// Row `perm[k]` of the matrix is row k of the factor.
    perm: Vec<usize>,
    work: Vec<f64>,
    factored: bool,
}

impl Default for DenseLu {
    fn default() -> Self {
        DenseLu::new(0)
    }
}

impl DenseLu {
    fn new(n: usize) -> DenseLu {
        DenseLu {
            n,
            lu: vec![0.0; n * n],
            perm: (0..n).collect(),
            work: vec![0.0; n],
            factored: false,
        }
    }

    /// Factors the matrix whose column j is `column(j)` (n entries).
    fn factor<'c>(&mut self, column: impl Fn(usize) -> &'c [f64]) {
        let n = self.n;
        let lu = &mut self.lu;
        for (j, dst) in lu.chunks_exact_mut(n.max(1)).enumerate().take(n) {
            dst.copy_from_slice(column(j));
        }
        for (k, p) in self.perm.iter_mut().enumerate() {
            *p = k;
        }
        for k in 0..n {
            // The largest entry of column k at or below the diagonal is the pivot (NaN never
            // wins, so a NaN column leaves a NaN pivot that the caller's checks see).
            let mut p = k;
            let mut best = lu[k * n + k].abs();
            for i in k + 1..n {
                let v = lu[k * n + i].abs();
                if v > best {
                    best = v;
                    p = i;
                }
            }
            if p != k {
                self.perm.swap(k, p);
                for j in 0..n {
                    lu.swap(j * n + k, j * n + p);
                }
            }
            let pivot = lu[k * n + k];
            if pivot == 0.0 {
                // A singular column: the solve divides by zero and gives non-finite values,
                // which Newton rejects.
                continue;
            }
            let inv = 1.0 / pivot;
            for i in k + 1..n {
                lu[k * n + i] *= inv;
            }
            for j in k + 1..n {
                let u = lu[j * n + k];
                if u != 0.0 {
                    let (left, right) = lu.split_at_mut(j * n);
                    let lcol = &left[k * n + k + 1..k * n + n];
                    for (x, l) in right[k + 1..n].iter_mut().zip(lcol) {
                        *x -= l * u;
                    }
                }
            }
        }
        self.factored = true;
    }

    /// Solves `A x = b` in place.
    fn solve(&mut self, b: &mut [f64]) {
        let n = self.n;
        let lu = &self.lu;
        let x = &mut self.work;
        for (xk, &p) in x.iter_mut().zip(&self.perm) {
            *xk = b[p];
        }
        // L (unit lower), then U, a column at a time: slices, so that the inner loops carry
        // no index checks.
        for (j, col) in lu.chunks_exact(n.max(1)).enumerate().take(n) {
            let (head, tail) = x.split_at_mut(j + 1);
            let xj = head[j];
            if xj != 0.0 {
                for (xi, l) in tail.iter_mut().zip(&col[j + 1..]) {
                    *xi -= l * xj;
                }
            }
        }
        for (j, col) in lu.chunks_exact(n.max(1)).enumerate().take(n).rev() {
            let (head, tail) = x.split_at_mut(j);
            tail[0] /= col[j];
            let xj = tail[0];
            if xj != 0.0 {
                for (xi, u) in head.iter_mut().zip(&col[..j]) {
                    *xi -= u * xj;
                }
            }
        }
        b.copy_from_slice(x);
    }

    fn diagonal(&self, i: usize) -> f64 {
        self.lu[i * self.n + i]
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
        self.residual.eval_in_modes(t, y, yp, &self.modes, r);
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
        self.eval_jacobian_tape(t, y, yp);
        jac.fill(0.0);
        let n = self.n;
        for e in &self.layout {
            jac[e.col as usize * n + e.row as usize] = self.entry_value(e, cj);
        }
        if jac.iter().all(|x| x.is_finite()) {
            Some(Ok(()))
        } else {
            Some(Err(Recoverable))
        }
    }
    fn sparsity(&self) -> Option<(Vec<usize>, Vec<usize>)> {
        Some((self.csc_col_ptr.clone(), self.csc_row_idx.clone()))
    }
    fn jacobian_csc(
        &mut self,
        t: f64,
        cj: f64,
        y: &[f64],
        yp: &[f64],
        values: &mut [f64],
    ) -> Result<(), Recoverable> {
        self.eval_jacobian_tape(t, y, yp);
        for (e, &at) in self.layout.iter().zip(&self.csc_position) {
            values[at as usize] = self.entry_value(e, cj);
        }
        Ok(())
    }
    fn root_count(&self) -> usize {
        self.modes.len() + self.events.len()
    }
    fn roots(&mut self, t: f64, y: &[f64], yp: &[f64], g: &mut [f64]) {
        let m = self.modes.len();
        self.mode_arguments.eval(t, y, yp, &mut g[..m]);
        if !self.hybrid_mode.is_empty() {
            self.switching
                .eval_in_modes(t, y, yp, &self.modes, &mut self.switch_values);
            for (k, &i) in self.hybrid_mode.iter().enumerate() {
                let v = &self.switch_values[3 * k..3 * k + 3];
                g[i] = Self::switching_function(self.modes[i], [v[0], v[1], v[2]]);
            }
        }
        self.events.eval(t, y, yp, &mut g[m..]);
    }
    fn root_directions(&self) -> Vec<i32> {
        if self.hybrid_mode.is_empty() {
            return Vec::new();
        }
        // A hybrid element's switching function matters only when it falls: rising, it is
        // leaving zero after its own switch.
        let mut d = vec![0; self.root_count()];
        for &i in &self.hybrid_mode {
            d[i] = -1;
        }
        d
    }
}

//! The eigenvalues of the linearized pencil `F_y v + lambda F_y' v = 0` nearest a shift
//! `sigma`, for models too large for a dense eigensolver: shift-invert on the sparse pencil.
//!
//! Contract: the operator is `K x = [(F_y + sigma F_y')^-1 F_y' x]_states`, over the states
//! alone (`F_y'` is zero outside the states' columns), one sparse LU (faer's, as the
//! response uses) of `F_y + sigma F_y'`: real of size n for a real shift, the real form
//! `[[A, -wB], [wB, A]]` of size 2n for `sigma = s + jw`. For an index-1 system K has exactly
//! the states' count of eigenvalues, `theta = 1 / (sigma - lambda)`, none of them zero, and
//! its eigenvectors are the dense path's (the states' part of the pencil's): the algebraic
//! constraints' infinite eigenvalues never enter. Those with the largest |theta|, nearest
//! sigma, come from faer's Krylov-Schur (`faer::matrix_free::eigen::partial_eigen`: restarted
//! Arnoldi with locking), to a residual of [`RESIDUAL`] of the operator's scale. A shift at an
//! eigenvalue (a free body at sigma = 0 makes `F_y` singular) moves once by a small real amount.
//! Memory: the LU, and a Krylov basis of at most `max(64, 4 count)` vectors over the states,
//! refused beyond [`MAX_KRYLOV_BYTES`]. Deterministic: a fixed start vector, one thread.

use crate::solver::sparse::SparseLu;
use faer::c64;
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::matrix_free::eigen::{partial_eigen, partial_eigen_scratch, PartialEigenParams};
use faer::matrix_free::LinOp;
use faer::{MatMut, MatRef, Par};
use std::sync::Mutex;

/// A Ritz pair is converged when its residual is below this fraction of the operator's scale
/// (its largest eigenvalue's magnitude, estimated): a few hundred times the rounding of one
/// application, and so the eigenvalues nearest the shift to about 1e-13 of their size.
pub const RESIDUAL: f64 = 1e-13;

/// The most memory the Krylov basis and its work may take (1 GiB): at 20 modes that is about
/// 5.5 * 10^5 states (a chain of 2.7 * 10^5 masses) with a real shift, 3.3 * 10^5 with a
/// complex one (about 1.9 and 3.2 kB a state).
pub const MAX_KRYLOV_BYTES: usize = 1 << 30;

/// Restarts of the Krylov-Schur iteration before it gives up.
const MAX_RESTARTS: usize = 300;

/// One eigenpair of the pencil: lambda, the states' part of its vector, and every unknown's
/// amplitude in it (an algebraic unknown's value, a state's derivative: lambda times it), as
/// the dense path's reduction gives them.
pub(crate) struct Eigenpair {
    pub lambda: c64,
    pub states: Vec<c64>,
    pub full: Vec<c64>,
}

/// The pencil at the operating point, factored at the shift.
struct ShiftInvert {
    n: usize,
    /// The `y` index of each state, and each unknown's position among the states.
    states: Vec<usize>,
    position: Vec<Option<usize>>,
    /// F_y' entries of the states' columns: (row, state, value).
    mass: Vec<(usize, usize, f64)>,
    sigma: c64,
    /// Of `F_y + sigma F_y'` (n) or its real form (2n), behind a lock because faer's operators
    /// apply through `&self`; the solve's buffers are its own.
    lu: Mutex<SparseLu>,
}

impl std::fmt::Debug for ShiftInvert {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "ShiftInvert(n = {}, states = {}, sigma = {})",
            self.n,
            self.states.len(),
            self.sigma
        )
    }
}

impl ShiftInvert {
    fn complex(&self) -> bool {
        self.sigma.im != 0.0
    }

    /// `z = (F_y + sigma F_y')^-1 F_y' x` over every unknown, x over the states.
    fn solve(&self, x: &[c64]) -> Result<Vec<c64>, String> {
        let n = self.n;
        let mut lu = self
            .lu
            .lock()
            .map_err(|_| "the eigensolver's factorization was lost".to_string())?;
        let mut out = vec![c64::new(0.0, 0.0); n];
        if self.complex() {
            let mut b = vec![0.0; 2 * n];
            for &(row, k, v) in &self.mass {
                b[row] += v * x[k].re;
                b[n + row] += v * x[k].im;
            }
            if !lu.solve(&mut b) {
                return Err("the shifted pencil's solve failed".into());
            }
            for (i, o) in out.iter_mut().enumerate() {
                *o = c64::new(b[i], b[n + i]);
            }
        } else {
            // A real matrix: the real and imaginary parts apart (skipped when zero).
            for part in 0..2 {
                let pick = |c: c64| if part == 0 { c.re } else { c.im };
                if x.iter().all(|&c| pick(c) == 0.0) {
                    continue;
                }
                let mut b = vec![0.0; n];
                for &(row, k, v) in &self.mass {
                    b[row] += v * pick(x[k]);
                }
                if !lu.solve(&mut b) {
                    return Err("the shifted pencil's solve failed".into());
                }
                for (o, &v) in out.iter_mut().zip(&b) {
                    if part == 0 {
                        o.re = v;
                    } else {
                        o.im = v;
                    }
                }
            }
        }
        Ok(out)
    }

    fn apply_states(&self, x: &[c64]) -> Vec<c64> {
        match self.solve(x) {
            Ok(z) => self.states.iter().map(|&i| z[i]).collect(),
            // The LU was checked when factored; a failed solve poisons the iteration with NaN,
            // which `nearest` reports.
            Err(_) => vec![c64::new(f64::NAN, f64::NAN); self.states.len()],
        }
    }
}

impl LinOp<f64> for ShiftInvert {
    fn apply_scratch(&self, _: usize, _: Par) -> StackReq {
        StackReq::EMPTY
    }
    fn nrows(&self) -> usize {
        self.states.len()
    }
    fn ncols(&self) -> usize {
        self.states.len()
    }
    fn apply(&self, mut out: MatMut<'_, f64>, rhs: MatRef<'_, f64>, _: Par, _: &mut MemStack) {
        for j in 0..rhs.ncols() {
            let x: Vec<c64> = (0..rhs.nrows())
                .map(|i| c64::new(rhs[(i, j)], 0.0))
                .collect();
            for (i, v) in self.apply_states(&x).into_iter().enumerate() {
                out[(i, j)] = v.re;
            }
        }
    }
    fn conj_apply(&self, out: MatMut<'_, f64>, rhs: MatRef<'_, f64>, par: Par, s: &mut MemStack) {
        self.apply(out, rhs, par, s)
    }
}

impl LinOp<c64> for ShiftInvert {
    fn apply_scratch(&self, _: usize, _: Par) -> StackReq {
        StackReq::EMPTY
    }
    fn nrows(&self) -> usize {
        self.states.len()
    }
    fn ncols(&self) -> usize {
        self.states.len()
    }
    fn apply(&self, mut out: MatMut<'_, c64>, rhs: MatRef<'_, c64>, _: Par, _: &mut MemStack) {
        for j in 0..rhs.ncols() {
            let x: Vec<c64> = (0..rhs.nrows()).map(|i| rhs[(i, j)]).collect();
            for (i, v) in self.apply_states(&x).into_iter().enumerate() {
                out[(i, j)] = v;
            }
        }
    }
    fn conj_apply(&self, mut out: MatMut<'_, c64>, rhs: MatRef<'_, c64>, _: Par, _: &mut MemStack) {
        // conj(K) x = conj(K conj(x)).
        for j in 0..rhs.ncols() {
            let x: Vec<c64> = (0..rhs.nrows()).map(|i| rhs[(i, j)].conj()).collect();
            for (i, v) in self.apply_states(&x).into_iter().enumerate() {
                out[(i, j)] = v.conj();
            }
        }
    }
}

/// The CSC pattern and values of `F_y + sigma F_y'` (real sigma, n) or of its real form (2n).
fn shifted_matrix(
    n: usize,
    entries: &[(usize, usize, f64, f64)],
    sigma: c64,
) -> (usize, Vec<usize>, Vec<usize>, Vec<f64>) {
    let size = if sigma.im != 0.0 { 2 * n } else { n };
    let mut columns: Vec<Vec<(usize, f64)>> = vec![Vec::new(); size];
    for &(i, j, a, b) in entries {
        let diagonal = a + sigma.re * b;
        columns[j].push((i, diagonal));
        if sigma.im != 0.0 {
            let w = sigma.im * b;
            columns[j].push((n + i, w));
            columns[n + j].push((i, -w));
            columns[n + j].push((n + i, diagonal));
        }
    }
    let (mut col_ptr, mut row_idx, mut values) = (vec![0usize], Vec::new(), Vec::new());
    for c in &mut columns {
        c.sort_unstable_by_key(|e| e.0);
        for &(i, v) in c.iter() {
            row_idx.push(i);
            values.push(v);
        }
        col_ptr.push(row_idx.len());
    }
    (size, col_ptr, row_idx, values)
}

/// Bytes of the Krylov-Schur work for `wanted` eigenvalues of an operator on `states`, with a
/// complex (16 bytes a number) or a real (8) operator, and its output vectors.
pub fn krylov_bytes(states: usize, wanted: usize, complex: bool) -> usize {
    let wanted = wanted.min(states);
    let dim = (2 * wanted).max(64).min(states);
    let number = if complex { 16 } else { 8 };
    // The basis (dim + 1 vectors), one more block of dim for its restarts, the eigenvectors.
    states.saturating_mul(2 * dim + 1).saturating_mul(number)
        + states.saturating_mul(wanted).saturating_mul(16)
}

/// The `wanted` eigenpairs of the pencil `(F_y, F_y')` (`entries` as the Jacobian gives them)
/// nearest `sigma`, nearest first; `differential` marks the states.
pub(crate) fn nearest(
    n: usize,
    entries: &[(usize, usize, f64, f64)],
    differential: &[bool],
    sigma: c64,
    wanted: usize,
) -> Result<Vec<Eigenpair>, String> {
    let states: Vec<usize> = (0..n).filter(|&i| differential[i]).collect();
    let ns = states.len();
    let wanted = wanted.min(ns);
    if wanted == 0 {
        return Ok(Vec::new());
    }
    let mut position = vec![None; n];
    for (k, &i) in states.iter().enumerate() {
        position[i] = Some(k);
    }
    let mass: Vec<(usize, usize, f64)> = entries
        .iter()
        .filter(|e| e.3 != 0.0)
        .filter_map(|&(i, j, _, b)| position[j].map(|k| (i, k, b)))
        .collect();
    let bytes = krylov_bytes(ns, wanted, sigma.im != 0.0);
    if bytes > MAX_KRYLOV_BYTES {
        return Err(format!(
            "the {wanted} eigenvalues nearest the shift of a model with {ns} states need a Krylov basis of {:.0} MiB, more than the {} MiB `modes` takes: ask for fewer (`--count`), or study the frequency response (`bondsim response`, sparse) or the time response (`bondsim run`)",
            bytes as f64 / (1u64 << 20) as f64,
            MAX_KRYLOV_BYTES >> 20
        ));
    }
    let factor = |sigma: c64| -> Result<SparseLu, String> {
        let (size, col_ptr, row_idx, values) = shifted_matrix(n, entries, sigma);
        let mut lu = SparseLu::new(size, col_ptr, row_idx)?;
        lu.factor(&values)?;
        Ok(lu)
    };
    let (sigma, lu) = match factor(sigma) {
        Ok(lu) => (sigma, lu),
        Err(_) => {
            // The shift is an eigenvalue (a free body at 0): move it by a millionth of the
            // pencil's scale, the ratio of the sizes of F_y's and F_y''s entries.
            let (sa, sb) = entries
                .iter()
                .fold((0.0, 0.0), |(sa, sb), e| (sa + e.2.abs(), sb + e.3.abs()));
            let scale = if sb > 0.0 && sa > 0.0 { sa / sb } else { 1.0 };
            let moved = sigma - c64::new(1e-6 * scale, 0.0);
            let lu = factor(moved).map_err(|e| {
                format!("the linearized model is singular near the shift (also {moved} 1/s): {e}")
            })?;
            (moved, lu)
        }
    };
    let op = ShiftInvert {
        n,
        states,
        position,
        mass,
        sigma,
        lu: Mutex::new(lu),
    };
    // A fixed start, then a few power steps: the vector leans toward the wanted modes and its
    // growth estimates the operator's scale, which the residual test is relative to.
    let mut x: Vec<c64> = (0..ns)
        .map(|i| {
            let h = (i as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 11;
            c64::new(0.5 + (h as f64) / (1u64 << 53) as f64, 0.0)
        })
        .collect();
    let mut scale = 0.0;
    for _ in 0..3 {
        let norm = x.iter().map(|c| c.norm_sqr()).sum::<f64>().sqrt();
        x.iter_mut().for_each(|c| *c /= norm);
        let y = op.apply_states(&x);
        scale = y.iter().map(|c| c.norm_sqr()).sum::<f64>().sqrt();
        if !(scale.is_finite() && scale > 0.0) {
            return Err(
                "the shifted pencil could not be solved (its solution is not finite)".into(),
            );
        }
        x = y;
    }
    let tolerance = RESIDUAL * scale;
    let params = PartialEigenParams {
        max_restarts: MAX_RESTARTS,
        ..Default::default()
    };
    let par = Par::Seq;
    let mut vectors = faer::Mat::<c64>::zeros(ns, wanted);
    let mut thetas = vec![c64::new(0.0, 0.0); wanted];
    let converged = if op.complex() {
        let v0 = faer::Col::<c64>::from_fn(ns, |i| x[i]);
        let req = partial_eigen_scratch::<c64>(&op, wanted, par, params);
        let mut mem =
            MemBuffer::try_new(req).map_err(|e| format!("the eigensolver's work: {e:?}"))?;
        partial_eigen::<c64>(
            vectors.as_mut(),
            &mut thetas,
            &op,
            v0.as_ref(),
            tolerance,
            par,
            MemStack::new(&mut mem),
            params,
        )
        .n_converged_eigen
    } else {
        let v0 = faer::Col::<f64>::from_fn(ns, |i| x[i].re);
        let req = partial_eigen_scratch::<f64>(&op, wanted, par, params);
        let mut mem =
            MemBuffer::try_new(req).map_err(|e| format!("the eigensolver's work: {e:?}"))?;
        partial_eigen::<f64>(
            vectors.as_mut(),
            &mut thetas,
            &op,
            v0.as_ref(),
            tolerance,
            par,
            MemStack::new(&mut mem),
            params,
        )
        .n_converged_eigen
    };
    if converged < wanted {
        return Err(format!(
            "the sparse eigensolver found {converged} of the {wanted} eigenvalues nearest the shift after {MAX_RESTARTS} restarts: ask for fewer (`--count`) or another shift (`--near`)"
        ));
    }
    let mut out = Vec::with_capacity(wanted);
    for (k, &theta) in thetas.iter().enumerate().take(converged.min(wanted)) {
        if !(theta.norm() > 0.0 && theta.re.is_finite() && theta.im.is_finite()) {
            return Err("the sparse eigensolver returned a non-finite eigenvalue".into());
        }
        let lambda = sigma - theta.inv();
        let col: Vec<c64> = (0..ns).map(|i| vectors[(i, k)]).collect();
        // Every unknown's amplitude: z = K's full solution is theta times the pencil's vector.
        let z = op.solve(&col)?;
        let full: Vec<c64> = (0..n)
            .map(|i| match op.position[i] {
                Some(s) => lambda * col[s],
                None => z[i] / theta,
            })
            .collect();
        out.push(Eigenpair {
            lambda,
            states: col,
            full,
        });
    }
    out.sort_by(|a, b| {
        (a.lambda - sigma)
            .norm()
            .total_cmp(&(b.lambda - sigma).norm())
    });
    Ok(out)
}

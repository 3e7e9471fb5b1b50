//! Linear analysis about an operating point: modes (natural frequencies, damping ratios, mode
//! shapes) and frequency responses, from the exact Jacobians of the reduced DAE.
//!
//! Contract: the operating point is a consistent point (the model's start point, or where a
//! transient ended). Linearizing `F(t, y, y') = 0` gives `F_y dy + F_y' dy' = 0`; modes are the
//! eigenvalues of the states' block once the algebraic unknowns are solved for: every one by
//! faer's dense eigensolver below [`SPARSE_MODES_FROM`] unknowns, above it the few nearest a
//! shift (the lowest, by default) by shift-invert on the sparse pencil (`eigen.rs`), the two
//! giving the same modes, shapes and normalisation ([`modes_with`]). A frequency response
//! solves `(F_y + jw F_y') Y = e` for a unit change of a source's value, one solve per
//! frequency, no time simulation: complex dense LU below [`SPARSE_RESPONSE_FROM`] unknowns,
//! above it one sparse LU a frequency of the equivalent real system of twice the size (faer),
//! near linear in a network's size. The dense analyses refuse beyond [`DENSE_LIMIT`] unknowns.
//! This module does not print.
//!
//! `operating_point.rs` finds the points (the start, a transient's end or its state at a time),
//! `modes.rs` the modes, `response.rs` the frequency responses and `notes.rs` what linearizing did
//! to each non-smooth law; `mod.rs` holds what they share: the dense Jacobians at the point, the
//! states' reduction and the gradients of expressions.

mod modes;
mod notes;
mod operating_point;
mod response;

pub use modes::{
    modes, modes_with, Amplitude, Mode, ModeSet, ModeSolver, ModesRequest, Normalisation,
    MAX_KRYLOV_BYTES, SPARSE_MODES_COUNT, SPARSE_MODES_FROM,
};
pub use notes::{linearization_notes, Note};
pub(crate) use operating_point::compiled_at;
pub use operating_point::{end_point, start_point, time_point, transient_named, OperatingPoint};
pub use response::{
    frequency_response, frequency_response_with, ResponsePoint, SPARSE_RESPONSE_FROM,
};

use super::Prepared;
use crate::equations::tape::{Slot, Tape};
use faer::linalg::solvers::Solve;

/// The most unknowns the dense linear analyses take (the state-space model of `linearize`,
/// and `modes` when asked to be dense): their matrices are n*n (32 MB at 2000), their work
/// n^3. Beyond it they refuse, naming the size, instead of asking for gigabytes (10^4 masses
/// wanted one 3.2 GB block and aborted). `modes` goes sparse from [`SPARSE_MODES_FROM`] and
/// frequency responses from [`SPARSE_RESPONSE_FROM`].
pub const DENSE_LIMIT: usize = 2000;

fn dense_size_allowed(p: &Prepared) -> Result<(), String> {
    let n = p.reduced.y_vars.len();
    if n > DENSE_LIMIT {
        return Err(format!(
            "the model has {n} unknowns after index reduction; the state-space model uses dense {n} x {n} matrices ({:.0} MB each, work growing as n^3) and takes at most {DENSE_LIMIT}: study a smaller part of the network, its lowest modes (`bondsim modes`, sparse), its frequency response (`bondsim response`, sparse), or its time response with `bondsim run`",
            (n * n * 8) as f64 / 1e6
        ));
    }
    Ok(())
}

fn dense_parts(p: &Prepared, op: &OperatingPoint) -> Result<(usize, Vec<f64>, Vec<f64>), String> {
    dense_size_allowed(p)?;
    let mut sys = compiled_at(p, op)?;
    let n = p.reduced.y_vars.len();
    let (mut dy, mut dyp) = (vec![0.0; n * n], vec![0.0; n * n]);
    sys.jacobian_dense_parts(op.t, &op.y, &op.yp, &mut dy, &mut dyp);
    Ok((n, dy, dyp))
}

/// The linearized DAE solved for the states' derivatives and the algebraic unknowns.
///
/// The derivatives appear only in the states' columns, and at an index-1 system the matrix
/// `M = [dF/dy' of the states | dF/dy of the algebraic unknowns]` is nonsingular (it is the
/// one the consistent-point projection factors). So `F_y dy + F_y' dy' = 0` gives
/// `[dx'; da] = -M^-1 F_x dx`: `per_state` is that n x ns matrix (row i: unknown i's
/// derivative when it is a state, else its value).
pub(crate) struct Reduction {
    pub n: usize,
    /// The `y` index of each state, in order.
    pub states: Vec<usize>,
    pub per_state: faer::Mat<f64>,
    /// M's factors, for the sources' columns.
    pub lu: faer::linalg::solvers::PartialPivLu<f64>,
}

pub(crate) fn reduction(p: &Prepared, op: &OperatingPoint) -> Result<Reduction, String> {
    let (n, dy, dyp) = dense_parts(p, op)?;
    let r = &p.reduced;
    let states: Vec<usize> = (0..n).filter(|&i| r.differential[i]).collect();
    let ns = states.len();
    let m = faer::Mat::<f64>::from_fn(n, n, |i, j| {
        if r.differential[j] {
            dyp[j * n + i]
        } else {
            dy[j * n + i]
        }
    });
    let lu = m.partial_piv_lu();
    let mut per_state = faer::Mat::<f64>::from_fn(n, ns, |i, k| -dy[states[k] * n + i]);
    lu.solve_in_place(&mut per_state);
    if (0..n).any(|i| (0..ns).any(|k| !per_state[(i, k)].is_finite())) {
        return Err(
            "the linearized model is singular at this point (its algebraic part cannot be solved)"
                .into(),
        );
    }
    Ok(Reduction {
        n,
        states,
        per_state,
        lu,
    })
}

/// An expression's gradient at the point: (slot, d expr / d slot) per variable it reads.
pub(crate) fn gradient(
    p: &Prepared,
    op: &OperatingPoint,
    e: &crate::expr::Expr,
) -> Result<Vec<(Slot, f64)>, String> {
    use crate::equations::symbolic::{diff, vars_of, Wrt};
    let r = &p.reduced;
    let slot_of = |j: usize| r.slots.get(j).copied().unwrap_or(Slot::Const(f64::NAN));
    let mut grad = Vec::new();
    for k in vars_of(e) {
        let d = diff(e, Wrt::Var(k));
        let mut tape = Tape::compile(&[d], &slot_of)?;
        let mut v = [0.0];
        tape.eval(op.t, &op.y, &op.yp, &mut v);
        grad.push((r.slots.get(k).copied().unwrap_or(Slot::Const(0.0)), v[0]));
    }
    Ok(grad)
}

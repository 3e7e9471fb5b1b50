//! Linear analysis about an operating point: modes (natural frequencies, damping ratios, mode
//! shapes) and frequency responses, from the exact Jacobians of the reduced DAE.
//!
//! Contract: the operating point is a consistent point (the model's start point, or where a
//! transient ended). Linearizing `F(t, y, y') = 0` gives `F_y dy + F_y' dy' = 0`; modes are the
//! eigenvalues of the states' block once the algebraic unknowns are solved for (faer's
//! eigensolver on the states alone, dense: up to [`DENSE_LIMIT`] unknowns; see [`modes`]). A
//! frequency response solves `(F_y + jw F_y') Y = e` for a unit change of a source's value, one
//! solve per frequency, no time simulation: complex dense LU below [`SPARSE_RESPONSE_FROM`]
//! unknowns, above it one sparse LU a frequency of the equivalent real system of twice the size
//! (faer), near linear in a network's size. This module does not print.

use super::Prepared;
use crate::equations::tape::{Slot, Tape};
use crate::equations::EqOrigin;
use crate::solver::system::CompiledDae;
use faer::c64;
use faer::linalg::solvers::Solve;

/// A consistent operating point.
pub struct OperatingPoint {
    pub t: f64,
    pub y: Vec<f64>,
    pub yp: Vec<f64>,
}

/// The start point of the model (its components' start values, the rest at rest), made
/// consistent.
pub fn start_point(p: &Prepared) -> Result<OperatingPoint, String> {
    let mut sys = CompiledDae::new(&p.reduced, &[])?;
    let s = p.start_point();
    let (mut y, mut yp) = (s.y, s.yp);
    let t = p.model.analyses.first().map(|a| a.start).unwrap_or(0.0);
    sys.init_modes(t, &y, &yp);
    if sys.hybrid_count() > 0 {
        // Stick-slip frictions decide their modes at a consistent point first.
        let (mut y1, mut yp1) = (y.clone(), yp.clone());
        if sys.project(t, &mut y1, &mut yp1).is_some() {
            super::hybrid::start(&mut sys, t, &y1, &yp1);
        }
    }
    sys.project(t, &mut y, &mut yp)
        .ok_or("the start point could not be made consistent")?;
    Ok(OperatingPoint { t, y, yp })
}

/// Where the analysis `name` (a transient) ends: at periodic steady state when it has a
/// `periodic` spec, else at its stop time; made consistent there.
pub fn end_point(p: &Prepared, name: &str) -> Result<OperatingPoint, String> {
    let a = p
        .model
        .analyses
        .iter()
        .find(|a| a.name == name)
        .ok_or_else(|| {
            let known: Vec<String> = p
                .model
                .analyses
                .iter()
                .map(|a| format!("`{}`", a.name))
                .collect();
            format!(
                "the model has no analysis `{name}`; it has {}",
                if known.is_empty() {
                    "none".to_string()
                } else {
                    known.join(", ")
                }
            )
        })?;
    if a.sweep.is_some() || a.target.is_some() {
        return Err(format!(
            "`{name}` is a study; linearize about a transient analysis"
        ));
    }
    let settings = super::transient::Settings::of(a);
    let o = super::transient::run_analysis(p, a, &settings, true, &mut |_| {})?;
    if let Some(f) = &o.failure {
        return Err(format!("`{name}` stopped early: {f}"));
    }
    let t = o.times.last().copied().unwrap_or(settings.stop);
    let mut sys = CompiledDae::new(&p.reduced, &[])?;
    let mut y = o.final_state.clone();
    let mut yp = vec![0.0; y.len()];
    sys.init_modes(t, &y, &yp);
    sys.project(t, &mut y, &mut yp)
        .ok_or_else(|| format!("the end of `{name}` could not be made consistent"))?;
    Ok(OperatingPoint { t, y, yp })
}

/// One mode: an eigenvalue `lambda` of the linearized model, and its shape over the states.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Mode {
    pub re: f64,
    pub im: f64,
    /// |lambda| / (2 pi): the undamped natural frequency of an oscillating mode [Hz].
    pub natural_hz: f64,
    /// -Re(lambda) / |lambda|.
    pub damping_ratio: f64,
    /// Im(lambda) / (2 pi) [Hz]; 0 for a real (non-oscillating) mode.
    pub damped_hz: f64,
    /// The shape: (variable, magnitude relative to the largest, phase in rad), largest first.
    pub shape: Vec<(String, f64, f64)>,
}

/// The most unknowns `modes` takes: its matrices are dense, n*n (32 MB at 2000), and its work
/// n^3. Beyond it, it refuses, naming the size, instead of asking for gigabytes (10^4 masses
/// wanted one 3.2 GB block and aborted). Frequency responses go sparse instead
/// ([`SPARSE_RESPONSE_FROM`]).
pub const DENSE_LIMIT: usize = 2000;

/// From this many unknowns a frequency response solves each frequency with one sparse LU (of
/// the real 2n x 2n form of `F_y + jw F_y'`), below it with a dense complex one.
pub const SPARSE_RESPONSE_FROM: usize = 200;

fn dense_size_allowed(p: &Prepared) -> Result<(), String> {
    let n = p.reduced.y_vars.len();
    if n > DENSE_LIMIT {
        return Err(format!(
            "the model has {n} unknowns after index reduction; modes use dense {n} x {n} matrices ({:.0} MB each, work growing as n^3) and take at most {DENSE_LIMIT}: study a smaller part of the network, its frequency response (`bondsim response`, sparse), or its time response with `bondsim run`",
            (n * n * 8) as f64 / 1e6
        ));
    }
    Ok(())
}

fn dense_parts(p: &Prepared, op: &OperatingPoint) -> Result<(usize, Vec<f64>, Vec<f64>), String> {
    dense_size_allowed(p)?;
    let mut sys = CompiledDae::new(&p.reduced, &[])?;
    sys.init_modes(op.t, &op.y, &op.yp);
    let n = p.reduced.y_vars.len();
    let (mut dy, mut dyp) = (vec![0.0; n * n], vec![0.0; n * n]);
    sys.jacobian_dense_parts(op.t, &op.y, &op.yp, &mut dy, &mut dyp);
    Ok((n, dy, dyp))
}

/// The modes at an operating point, oscillating ones once each (Im > 0), sorted by frequency.
///
/// The derivatives appear only in the states' columns, and at an index-1 system the matrix
/// `M = [dF/dy' of the states | dF/dy of the algebraic unknowns]` is nonsingular (it is the
/// one the consistent-point projection factors). So `F_y dy + F_y' dy' = 0` gives
/// `[dx'; da] = -M^-1 F_x dx`, and the modes are the eigenvalues of the states' block of
/// `-M^-1 F_x`: a standard eigenproblem on the states alone.
pub fn modes(p: &Prepared, op: &OperatingPoint) -> Result<Vec<Mode>, String> {
    let (n, dy, dyp) = dense_parts(p, op)?;
    let r = &p.reduced;
    let states: Vec<usize> = (0..n).filter(|&i| r.differential[i]).collect();
    let ns = states.len();
    if ns == 0 {
        return Ok(Vec::new());
    }
    let m = faer::Mat::<f64>::from_fn(n, n, |i, j| {
        if r.differential[j] {
            dyp[j * n + i]
        } else {
            dy[j * n + i]
        }
    });
    let mut rhs = faer::Mat::<f64>::from_fn(n, ns, |i, k| -dy[states[k] * n + i]);
    m.partial_piv_lu().solve_in_place(&mut rhs);
    let a = faer::Mat::<f64>::from_fn(ns, ns, |i, k| rhs[(states[i], k)]);
    if (0..ns).any(|i| (0..ns).any(|k| !a[(i, k)].is_finite())) {
        return Err(
            "the linearized model is singular at this point (its algebraic part cannot be solved)"
                .into(),
        );
    }
    let eig = std::panic::catch_unwind(|| a.eigen())
        .map_err(|_| "the eigensolver failed".to_string())?
        .map_err(|e| format!("the eigensolver failed: {e:?}"))?;
    let (vals, vecs) = (eig.S(), eig.U());
    let mut out = Vec::new();
    for k in 0..ns {
        let lambda = vals[k];
        if !(lambda.re.is_finite() && lambda.im.is_finite()) || lambda.im < -1e-12 * lambda.norm() {
            continue;
        }
        let mag = lambda.norm();
        let col: Vec<c64> = (0..ns).map(|i| vecs[(i, k)]).collect();
        let biggest = col
            .iter()
            .map(|c| c.norm())
            .fold(0.0f64, f64::max)
            .max(1e-300);
        let mut shape: Vec<(String, f64, f64)> = (0..ns)
            .filter(|&i| col[i].norm() > 1e-6 * biggest)
            .map(|i| {
                let name = r.dae.variables[r.y_vars[states[i]]].name.clone();
                (name, col[i].norm() / biggest, col[i].arg())
            })
            .collect();
        shape.sort_by(|x, y| y.1.total_cmp(&x.1));
        out.push(Mode {
            re: lambda.re,
            im: lambda.im.max(0.0),
            natural_hz: mag / (2.0 * std::f64::consts::PI),
            damping_ratio: if mag > 0.0 { -lambda.re / mag } else { 0.0 },
            damped_hz: lambda.im.max(0.0) / (2.0 * std::f64::consts::PI),
            shape,
        });
    }
    out.sort_by(|x, y| x.natural_hz.total_cmp(&y.natural_hz));
    Ok(out)
}

/// One point of a frequency response: the output's complex amplitude per unit input.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ResponsePoint {
    pub hz: f64,
    pub re: f64,
    pub im: f64,
    pub magnitude: f64,
    pub phase_deg: f64,
}

/// The response of `output` (a `comp.var`) to a unit change of the value of the source
/// component `source`, at each frequency (Hz).
pub fn frequency_response(
    p: &Prepared,
    op: &OperatingPoint,
    source: &str,
    output: &str,
    hz: &[f64],
) -> Result<Vec<ResponsePoint>, String> {
    frequency_response_with(p, op, source, output, hz, None)
}

/// [`frequency_response`], `sparse` choosing the solver (None: by size; the tests compare).
pub fn frequency_response_with(
    p: &Prepared,
    op: &OperatingPoint,
    source: &str,
    output: &str,
    hz: &[f64],
    sparse: Option<bool>,
) -> Result<Vec<ResponsePoint>, String> {
    let (ci, c) = p
        .model
        .component(source)
        .ok_or_else(|| format!("no component `{source}`"))?;
    if !c.kind.is_source() {
        return Err(format!("`{source}` ({}) is not a source", c.kind.type_name));
    }
    let r = &p.reduced;
    // The source's own equation `value(source) = u`: its residual moves by -du.
    let row = r
        .equations
        .iter()
        .position(|&e| matches!(r.dae.equations[e].origin, EqOrigin::Component { comp, .. } if comp == ci))
        .ok_or_else(|| format!("`{source}`'s equation was eliminated; it cannot be driven"))?;
    let n = r.y_vars.len();
    let sparse = sparse.unwrap_or(n >= SPARSE_RESPONSE_FROM);
    // The output as a linear combination of y and y' entries, from its gradient.
    let e = p.expr_of(output)?;
    let mut grad = Vec::new();
    for k in crate::equations::symbolic::vars_of(&e) {
        let d = crate::equations::symbolic::diff(&e, crate::equations::symbolic::Wrt::Var(k));
        let slot = r.slots.get(k).copied().unwrap_or(Slot::Const(0.0));
        let slot_of = |j: usize| r.slots.get(j).copied().unwrap_or(Slot::Const(f64::NAN));
        let mut tape = Tape::compile(&[d], &slot_of)?;
        let mut v = [0.0];
        tape.eval(op.t, &op.y, &op.yp, &mut v);
        grad.push((slot, v[0]));
    }
    let solutions = if sparse {
        sparse_solutions(p, op, row, hz)?
    } else {
        dense_solutions(p, op, row, hz)?
    };
    let mut out = Vec::new();
    for (&f, x) in hz.iter().zip(&solutions) {
        let w = 2.0 * std::f64::consts::PI * f;
        let mut h = c64::new(0.0, 0.0);
        for (slot, g) in &grad {
            match slot {
                Slot::Y(i) => h += x[*i] * *g,
                Slot::Yp(i) => h += x[*i] * c64::new(0.0, w) * *g,
                Slot::Const(_) => {}
            }
        }
        out.push(ResponsePoint {
            hz: f,
            re: h.re,
            im: h.im,
            magnitude: h.norm(),
            phase_deg: h.arg().to_degrees(),
        });
    }
    Ok(out)
}

/// `(F_y + jw F_y') x = e_row` at each frequency, by dense complex LU.
fn dense_solutions(
    p: &Prepared,
    op: &OperatingPoint,
    row: usize,
    hz: &[f64],
) -> Result<Vec<Vec<c64>>, String> {
    let (n, dy, dyp) = dense_parts(p, op)?;
    Ok(hz
        .iter()
        .map(|&f| {
            let w = 2.0 * std::f64::consts::PI * f;
            let a =
                faer::Mat::<c64>::from_fn(n, n, |i, j| c64::new(dy[j * n + i], w * dyp[j * n + i]));
            let mut rhs = faer::Mat::<c64>::from_fn(n, 1, |i, _| {
                c64::new(if i == row { 1.0 } else { 0.0 }, 0.0)
            });
            a.partial_piv_lu().solve_in_place(&mut rhs);
            (0..n).map(|i| rhs[(i, 0)]).collect()
        })
        .collect())
}

/// The same by one sparse LU a frequency of the real form `[[A, -wB], [wB, A]] [xr; xi] =
/// [e; 0]` (A = F_y, B = F_y'): the pattern, and so its fill-reducing ordering, is the same at
/// every frequency, and the network's few entries a column stay few.
fn sparse_solutions(
    p: &Prepared,
    op: &OperatingPoint,
    row: usize,
    hz: &[f64],
) -> Result<Vec<Vec<c64>>, String> {
    let r = &p.reduced;
    let n = r.y_vars.len();
    let mut sys = CompiledDae::new(r, &[])?;
    sys.init_modes(op.t, &op.y, &op.yp);
    let entries = sys.jacobian_entries(op.t, &op.y, &op.yp);
    // Per column of the 2n form, its entries: (row, which value) with the value's kind
    // 0: a, 1: -w*b, 2: +w*b; columns 0..n take [A; wB], columns n..2n take [-wB; A].
    let mut columns: Vec<Vec<(usize, u8, usize)>> = vec![Vec::new(); 2 * n];
    for (k, &(i, j, _, _)) in entries.iter().enumerate() {
        columns[j].push((i, 0, k));
        columns[j].push((n + i, 2, k));
        columns[n + j].push((i, 1, k));
        columns[n + j].push((n + i, 0, k));
    }
    let mut col_ptr = vec![0usize];
    let mut row_idx = Vec::new();
    let mut source = Vec::new();
    for c in &mut columns {
        c.sort_unstable_by_key(|e| e.0);
        for &(i, kind, k) in c.iter() {
            row_idx.push(i);
            source.push((kind, k));
        }
        col_ptr.push(row_idx.len());
    }
    let mut lu = crate::solver::sparse::SparseLu::new(2 * n, col_ptr, row_idx)?;
    let mut values = vec![0.0; source.len()];
    let mut out = Vec::with_capacity(hz.len());
    for &f in hz {
        let w = 2.0 * std::f64::consts::PI * f;
        for (v, &(kind, k)) in values.iter_mut().zip(&source) {
            let (_, _, a, b) = entries[k];
            *v = match kind {
                0 => a,
                1 => -w * b,
                _ => w * b,
            };
        }
        lu.factor(&values)
            .map_err(|e| format!("the linearized model is singular at {f} Hz: {e}"))?;
        let mut x = vec![0.0; 2 * n];
        x[row] = 1.0;
        if !lu.solve(&mut x) {
            return Err(format!("the linearized model is singular at {f} Hz"));
        }
        out.push((0..n).map(|i| c64::new(x[i], x[n + i])).collect());
    }
    Ok(out)
}

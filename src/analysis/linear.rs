//! Linear analysis about an operating point: modes (natural frequencies, damping ratios, mode
//! shapes) and frequency responses, from the exact Jacobians of the reduced DAE.
//!
//! Contract: the operating point is a consistent point (the model's start point, or where a
//! transient ended). Linearizing `F(t, y, y') = 0` gives `F_y dy + F_y' dy' = 0`; modes are the
//! eigenvalues of the states' block once the algebraic unknowns are solved for (faer's
//! eigensolver on the states alone; see [`modes`]). A frequency response solves `(F_y + jw F_y') Y = e`
//! for a unit change of a source's value, by complex dense LU (faer), one solve per frequency:
//! no time simulation. Dense: meant for models of up to a few hundred unknowns. This module
//! does not print.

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
    dense_size_allowed(p)?;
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
    dense_size_allowed(p)?;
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

/// The most unknowns the dense linear analyses take: their matrices are n*n (32 MB at 2000)
/// and their work n^3 per point. Beyond it they refuse, naming the size, instead of asking for
/// gigabytes (10^4 masses wanted one 3.2 GB block and aborted).
pub const DENSE_LIMIT: usize = 2000;

fn dense_size_allowed(p: &Prepared) -> Result<(), String> {
    let n = p.reduced.y_vars.len();
    if n > DENSE_LIMIT {
        return Err(format!(
            "the model has {n} unknowns after index reduction; modes and frequency responses use dense {n} x {n} matrices ({:.0} MB each, work growing as n^3) and take at most {DENSE_LIMIT}: study a smaller part of the network, or its time response with `bondsim run`",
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
    let (n, dy, dyp) = dense_parts(p, op)?;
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
    let mut out = Vec::new();
    for &f in hz {
        let w = 2.0 * std::f64::consts::PI * f;
        let a = faer::Mat::<c64>::from_fn(n, n, |i, j| c64::new(dy[j * n + i], w * dyp[j * n + i]));
        let mut rhs = faer::Mat::<c64>::from_fn(n, 1, |i, _| {
            if i == row {
                c64::new(1.0, 0.0)
            } else {
                c64::new(0.0, 0.0)
            }
        });
        a.partial_piv_lu().solve_in_place(&mut rhs);
        let mut h = c64::new(0.0, 0.0);
        for (slot, g) in &grad {
            match slot {
                Slot::Y(i) => h += rhs[(*i, 0)] * *g,
                Slot::Yp(i) => h += rhs[(*i, 0)] * c64::new(0.0, w) * *g,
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

//! The modes at an operating point: the eigenvalues of the states' block, every one by faer's
//! dense eigensolver below [`SPARSE_MODES_FROM`] unknowns, the few nearest a shift by
//! shift-invert on the sparse pencil (`eigen.rs`) from there.
//!
//! Contract: the two solvers give the same modes, shapes and normalisation ([`modes_with`]).

use super::{compiled_at, gradient, reduction, OperatingPoint};
use crate::analysis::Prepared;
use crate::equations::tape::Slot;
use faer::c64;

/// One mode: an eigenvalue `lambda` of the linearized model, and its shape.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Mode {
    pub re: f64,
    pub im: f64,
    /// |lambda| / (2 pi): the undamped natural frequency of an oscillating mode [Hz].
    pub natural_hz: f64,
    /// zeta = -Re(lambda) / |lambda|.
    pub damping_ratio: f64,
    /// Q = 1 / (2 zeta) of an oscillating mode; None for a real mode and an undamped one
    /// (infinite).
    pub quality_factor: Option<f64>,
    /// Im(lambda) / (2 pi) [Hz]; 0 for a real (non-oscillating) mode.
    pub damped_hz: f64,
    /// The shape: (state, magnitude relative to the largest, phase in rad), largest first.
    pub shape: Vec<(String, f64, f64)>,
    /// What [`Mode::amplitudes`] are scaled to: [`Normalisation`].
    pub normalised: Normalisation,
    /// The shape per energy-storing component, in its own units, scaled as `normalised` says.
    pub amplitudes: Vec<Amplitude>,
}

/// How a mode's amplitudes are scaled.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Normalisation {
    /// The peak kinetic energy of the mobility analog's capacitors (masses, inertias,
    /// capacitors), 1/2 sum C |v|^2, is 1 J.
    KineticEnergy,
    /// No capacitor moves in the mode (a real mode of springs and dampers): the peak potential
    /// energy of the inductors (springs, inductors), 1/2 sum L |i|^2, is 1 J.
    PotentialEnergy,
    /// No storage element shows in the mode: the largest amplitude is 1.
    Largest,
}

/// A component's amplitude in a mode: its storage variable (a mass's or an inertia's velocity,
/// a spring's force, a capacitor's voltage, an inductor's current).
#[derive(Clone, Debug, serde::Serialize)]
pub struct Amplitude {
    pub component: String,
    pub variable: String,
    pub unit: String,
    pub magnitude: f64,
    /// Relative to the component with the largest energy in the mode [deg].
    pub phase_deg: f64,
    /// Its peak energy in the mode as scaled, 1/2 C |v|^2 or 1/2 L |i|^2 [J].
    pub energy: f64,
}

/// The energy-storage parameter and variable of a component, as the mobility analogy sees
/// it: (true for a capacitor, false for an inductor, the variable, C or L).
fn storage(c: &crate::validate::Component) -> Vec<(bool, &'static str, f64)> {
    let constant = |name: &str| match c.param(name).map(|x| &x.value) {
        Some(crate::validate::PValue::Const(v)) => Some(*v),
        _ => None,
    };
    let has = |v: &str| c.kind.variable(v).is_some();
    let mobility = c.kind.analogy.mobility;
    let one = || -> Option<(bool, &'static str, f64)> {
        if mobility.starts_with("capacitor") {
            let value = ["m", "J", "C"].iter().find_map(|n| constant(n))?;
            let var = ["v", "w"].into_iter().find(|v| has(v))?;
            Some((true, var, value))
        } else if mobility.starts_with("inductor") {
            let var = ["f", "tau", "i"].into_iter().find(|v| has(v))?;
            let inductance = constant("L").or_else(|| constant("k").map(|k| 1.0 / k))?;
            Some((false, var, inductance))
        } else {
            None
        }
    };
    if let Some(s) = one() {
        return vec![s];
    }
    // A machine holds its rotor's kinetic energy (J, w) and its winding's magnetic energy
    // (L, i): both count, or a motor's modes would be scaled by the load's energy alone.
    let mut out = Vec::new();
    if let (Some(j), true) = (constant("J"), has("w")) {
        out.push((true, "w", j));
    }
    if let (Some(l), true) = (constant("L"), has("i")) {
        out.push((false, "i", l));
    }
    out
}

/// How `modes` solves the eigenproblem.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ModeSolver {
    /// faer's dense eigensolver on the states' block: every mode.
    Dense,
    /// Shift-invert on the sparse pencil: the modes nearest the shift.
    Sparse,
}

/// What `modes` is asked for.
#[derive(Clone, Copy, Debug, Default)]
pub struct ModesRequest {
    /// How many modes (an oscillating pair counts once), nearest the shift; None: every mode
    /// on the dense path, [`SPARSE_MODES_COUNT`] on the sparse one.
    pub count: Option<usize>,
    /// The shift, a frequency [Hz]: the modes whose eigenvalues lie nearest `j 2 pi near_hz`
    /// (0: the lowest).
    pub near_hz: f64,
    /// None: dense below [`SPARSE_MODES_FROM`] unknowns, sparse from there (the tests compare).
    pub solver: Option<ModeSolver>,
}

/// The modes found, and how.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ModeSet {
    pub modes: Vec<Mode>,
    pub solver: ModeSolver,
    /// The model's states (twice the oscillating modes plus the real ones, in all).
    pub states: usize,
    /// Whether `modes` holds every mode of the model, or the `count` nearest the shift.
    pub complete: bool,
}

/// From this many unknowns `modes` goes sparse. The dense path's work grows as n^3: on this
/// 2-core machine (loaded) a chain of 200 masses (402 unknowns) took 0.47 s, of 500 masses 6.8 s,
/// of 1000 masses 35 s, where the sparse path finds a 10^4-mass chain's lowest 20 modes in
/// seconds. Below it a model's every mode comes at once, in about a second at most.
pub const SPARSE_MODES_FROM: usize = 500;

/// How many modes the sparse path finds unless asked (`--count`).
pub const SPARSE_MODES_COUNT: usize = 20;

pub use crate::analysis::eigen::MAX_KRYLOV_BYTES;

/// Each storage component's variable as a gradient over the unknowns: (name, variable, unit,
/// capacitor or not, C or L, gradient).
type Store = (String, &'static str, String, bool, f64, Vec<(Slot, f64)>);

fn stores(p: &Prepared, op: &OperatingPoint) -> Result<Vec<Store>, String> {
    // Each component's observables, gathered in one pass: a lookup by name per component
    // (`Prepared::expr_of`) was quadratic, 3 s of a 10^4-mass chain's modes.
    let mut observables: Vec<Vec<&crate::equations::Observable>> =
        vec![Vec::new(); p.model.components.len()];
    for o in &p.reduced.dae.observables {
        if let Some(list) = observables.get_mut(o.comp) {
            list.push(o);
        }
    }
    let mut stores = Vec::new();
    for (ci, c) in p.model.components.iter().enumerate() {
        for (capacitor, var, value) in storage(c) {
            let Some(o) = observables[ci].iter().find(|o| o.name == var) else {
                continue;
            };
            let e = p.reduced.substitute_aliases(&o.expr);
            let unit = crate::output::unit_of(c.variable_dim(var));
            stores.push((
                c.name.clone(),
                var,
                unit,
                capacitor,
                value,
                gradient(p, op, &e)?,
            ));
        }
    }
    Ok(stores)
}

/// The modes at an operating point, oscillating ones once each (Im > 0), sorted by frequency:
/// every mode for a model below [`SPARSE_MODES_FROM`] unknowns, the lowest
/// [`SPARSE_MODES_COUNT`] above ([`modes_with`]).
pub fn modes(p: &Prepared, op: &OperatingPoint) -> Result<Vec<Mode>, String> {
    Ok(modes_with(p, op, &ModesRequest::default())?.modes)
}

/// The modes as `request` asks, sorted by frequency. Dense: the eigenvalues of the states'
/// block of [`Reduction::per_state`], a standard eigenproblem on the states alone; sparse: the
/// pencil's eigenvalues nearest the shift by shift-invert (`eigen.rs`). Either way each mode's
/// shape is given per energy-storing component, with every unknown of the eigenvector (the
/// algebraic ones solved for), scaled to 1 J, and its states' part rotated so that its largest
/// entry has phase 0; with a count, the modes kept are those nearest the shift.
///
/// [`Reduction::per_state`]: super::Reduction::per_state
pub fn modes_with(
    p: &Prepared,
    op: &OperatingPoint,
    request: &ModesRequest,
) -> Result<ModeSet, String> {
    let r = &p.reduced;
    let n = r.y_vars.len();
    let ns = r.differential.iter().filter(|&&d| d).count();
    let solver = request.solver.unwrap_or(if n >= SPARSE_MODES_FROM {
        ModeSolver::Sparse
    } else {
        ModeSolver::Dense
    });
    if !(request.near_hz.is_finite() && request.near_hz >= 0.0) {
        return Err(format!(
            "the shift must be a frequency of 0 Hz or more, not {}",
            request.near_hz
        ));
    }
    let sigma = c64::new(0.0, 2.0 * std::f64::consts::PI * request.near_hz);
    let count = match (request.count, solver) {
        (Some(k), _) => k,
        (None, ModeSolver::Dense) => ns,
        (None, ModeSolver::Sparse) => SPARSE_MODES_COUNT,
    };
    if ns == 0 || count == 0 {
        return Ok(ModeSet {
            modes: Vec::new(),
            solver,
            states: ns,
            complete: ns == 0,
        });
    }
    let stores = stores(p, op)?;
    let mut found = Vec::new();
    match solver {
        ModeSolver::Dense => {
            let red = reduction(p, op)?;
            let a = faer::Mat::<f64>::from_fn(ns, ns, |i, k| red.per_state[(red.states[i], k)]);
            let eig = std::panic::catch_unwind(|| a.eigen())
                .map_err(|_| "the eigensolver failed".to_string())?
                .map_err(|e| format!("the eigensolver failed: {e:?}"))?;
            let (vals, vecs) = (eig.S(), eig.U());
            for k in 0..ns {
                let lambda = vals[k];
                if !(lambda.re.is_finite() && lambda.im.is_finite())
                    || lambda.im < -1e-12 * lambda.norm()
                {
                    continue;
                }
                let col: Vec<c64> = (0..ns).map(|i| vecs[(i, k)]).collect();
                // Every unknown's amplitude, and every state derivative's (lambda times the state).
                let full: Vec<c64> = (0..red.n)
                    .map(|i| {
                        (0..ns).fold(c64::new(0.0, 0.0), |s, j| {
                            s + col[j] * red.per_state[(i, j)]
                        })
                    })
                    .collect();
                found.push((lambda, col, full));
            }
        }
        ModeSolver::Sparse => {
            let mut sys = compiled_at(p, op)?;
            let entries = sys.jacobian_entries(op.t, &op.y, &op.yp);
            // An oscillating mode is two eigenvalues; with a real shift they are equally near,
            // so twice the count always holds `count` modes.
            let wanted = (2 * count).min(ns);
            let bytes = crate::analysis::eigen::krylov_bytes(ns, wanted, sigma.im != 0.0);
            if bytes > MAX_KRYLOV_BYTES {
                let which = if request.near_hz > 0.0 {
                    format!("{count} modes nearest {} Hz", request.near_hz)
                } else {
                    format!("{count} lowest modes")
                };
                return Err(format!(
                    "the {which} of a model with {ns} states need a Krylov basis of {:.0} MiB, more than the {} MiB `modes` takes: ask for fewer (`--count`), or study the frequency response (`bondsim response`, sparse) or the time response (`bondsim run`)",
                    bytes as f64 / (1u64 << 20) as f64,
                    MAX_KRYLOV_BYTES >> 20
                ));
            }
            for e in crate::analysis::eigen::nearest(n, &entries, &r.differential, sigma, wanted)? {
                let mut lambda = e.lambda;
                // A complex shift leaves a real mode rounding noise of imaginary part.
                if sigma.im != 0.0 && lambda.im.abs() <= 1e-10 * lambda.norm() {
                    lambda.im = 0.0;
                }
                if lambda.im < -1e-12 * lambda.norm() {
                    continue;
                }
                found.push((lambda, e.states, e.full));
            }
        }
    }
    if count < found.len() {
        found.sort_by(|a, b| (a.0 - sigma).norm().total_cmp(&(b.0 - sigma).norm()));
        found.truncate(count);
    }
    // Every state's eigenvalue is among those kept (an oscillating mode stands for two).
    let eigenvalues: usize = found.iter().map(|m| if m.0.im > 0.0 { 2 } else { 1 }).sum();
    let complete = eigenvalues == ns;
    let mut out: Vec<Mode> = found
        .into_iter()
        .map(|(lambda, col, full)| mode_of(p, &stores, lambda, col, full))
        .collect();
    out.sort_by(|x, y| x.natural_hz.total_cmp(&y.natural_hz));
    Ok(ModeSet {
        modes: out,
        solver,
        states: ns,
        complete,
    })
}

/// One mode from its eigenvalue, its vector over the states (`col`) and every unknown's
/// amplitude in it (`full`: an algebraic unknown's value, a state's derivative).
fn mode_of(
    p: &Prepared,
    stores: &[Store],
    lambda: c64,
    mut col: Vec<c64>,
    mut full: Vec<c64>,
) -> Mode {
    let r = &p.reduced;
    let states: Vec<usize> = (0..r.y_vars.len()).filter(|&i| r.differential[i]).collect();
    let mag = lambda.norm();
    let biggest = col
        .iter()
        .map(|c| c.norm())
        .fold(0.0f64, f64::max)
        .max(1e-300);
    // The phase reference: the first state within 1e-6 of the largest (a symmetric network
    // ties several to rounding), so that the two solvers' vectors, each of arbitrary phase,
    // print alike.
    if let Some(reference) = col.iter().find(|c| c.norm() >= (1.0 - 1e-6) * biggest) {
        let turn = reference.conj() / reference.norm();
        col.iter_mut().for_each(|c| *c *= turn);
        full.iter_mut().for_each(|c| *c *= turn);
    }
    let mut shape: Vec<(String, f64, f64)> = (0..col.len())
        .filter(|&i| col[i].norm() > 1e-6 * biggest)
        .map(|i| {
            let name = r.dae.variables[r.y_vars[states[i]]].name.clone();
            (name, col[i].norm() / biggest, col[i].arg())
        })
        .collect();
    shape.sort_by(|x, y| y.1.total_cmp(&x.1));
    let value_of = |slot: &Slot| match *slot {
        Slot::Y(i) if r.differential[i] => {
            let pos = states.binary_search(&i).unwrap_or(0);
            col[pos]
        }
        Slot::Y(i) => full[i],
        Slot::Yp(i) if r.differential[i] => full[i],
        _ => c64::new(0.0, 0.0),
    };
    let raw: Vec<c64> = stores
        .iter()
        .map(|s| {
            s.5.iter().fold(c64::new(0.0, 0.0), |acc, (slot, g)| {
                acc + value_of(slot) * *g
            })
        })
        .collect();
    let energy = |capacitor: bool| -> f64 {
        stores
            .iter()
            .zip(&raw)
            .filter(|(s, _)| s.3 == capacitor)
            .map(|(s, v)| 0.5 * s.4 * v.norm_sqr())
            .sum()
    };
    let (kinetic, potential) = (energy(true), energy(false));
    let largest = raw.iter().map(|v| v.norm()).fold(0.0, f64::max);
    // A free (rigid-body) mode, zero to rounding (1e-18 rad/s is what one comes out at), moves
    // without storing energy in proportion to its shape: scaled to 1 J it would print
    // meaningless magnitudes.
    let free = mag < 1e-9;
    let (normalised, scale) = if free {
        (Normalisation::Largest, 1.0 / largest.max(1e-300))
    } else if kinetic > 1e-300 {
        (Normalisation::KineticEnergy, 1.0 / kinetic.sqrt())
    } else if potential > 1e-300 {
        (Normalisation::PotentialEnergy, 1.0 / potential.sqrt())
    } else {
        (Normalisation::Largest, 1.0 / largest.max(1e-300))
    };
    // Phases relative to the component holding the most energy: the first in the model's
    // order within 1e-6 of it, as for the states.
    let energies: Vec<f64> = stores
        .iter()
        .zip(&raw)
        .map(|(s, v)| 0.5 * s.4 * v.norm_sqr())
        .collect();
    let most = energies.iter().copied().fold(0.0, f64::max);
    let reference = energies
        .iter()
        .position(|&e| e >= (1.0 - 1e-6) * most)
        .map(|i| raw[i].arg())
        .unwrap_or(0.0);
    let amplitudes = stores
        .iter()
        .zip(&raw)
        .filter(|(_, v)| v.norm() > 1e-9 * largest)
        .map(|(s, v)| Amplitude {
            component: s.0.clone(),
            variable: s.1.to_string(),
            unit: s.2.clone(),
            magnitude: v.norm() * scale,
            phase_deg: wrap_degrees((v.arg() - reference).to_degrees()),
            energy: 0.5 * s.4 * (v.norm() * scale).powi(2),
        })
        .collect();
    let zeta = if mag > 0.0 { -lambda.re / mag } else { 0.0 };
    let oscillating = lambda.im > 0.0;
    Mode {
        re: lambda.re,
        im: lambda.im.max(0.0),
        natural_hz: mag / (2.0 * std::f64::consts::PI),
        damping_ratio: zeta,
        quality_factor: (oscillating && zeta > 0.0).then(|| 1.0 / (2.0 * zeta)),
        damped_hz: lambda.im.max(0.0) / (2.0 * std::f64::consts::PI),
        shape,
        normalised,
        amplitudes,
    }
}

/// An angle in (-180, 180] degrees; rounding noise near 0 shows as 0.
fn wrap_degrees(d: f64) -> f64 {
    let w = d - 360.0 * (d / 360.0).round();
    let w = if w <= -180.0 { w + 360.0 } else { w };
    if w.abs() < 1e-9 {
        0.0
    } else {
        w
    }
}

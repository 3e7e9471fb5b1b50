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
    /// Each stick-slip friction's mode there (-1, 0 stuck, 1): the linearization keeps it.
    pub hybrid: Vec<f64>,
}

/// A compiled system at the operating point, every mode as the point has it: the branches of
/// abs/sign/min/max from the signs of their arguments, the frictions' stick-slip modes from
/// the point.
pub(crate) fn compiled_at(p: &Prepared, op: &OperatingPoint) -> Result<CompiledDae, String> {
    let mut sys = CompiledDae::new(&p.reduced, &[])?;
    sys.init_modes(op.t, &op.y, &op.yp);
    for (k, &m) in op.hybrid.iter().enumerate().take(sys.hybrid_count()) {
        sys.set_hybrid_mode(k, m);
    }
    Ok(sys)
}

/// Decides the stick-slip modes at a point (as a run's start does) and makes it consistent.
fn settled_point(
    sys: &mut CompiledDae,
    t: f64,
    mut y: Vec<f64>,
    mut yp: Vec<f64>,
    what: &str,
) -> Result<OperatingPoint, String> {
    sys.init_modes(t, &y, &yp);
    if sys.hybrid_count() > 0 {
        // Stick-slip frictions decide their modes at a consistent point first.
        let (mut y1, mut yp1) = (y.clone(), yp.clone());
        if sys.project(t, &mut y1, &mut yp1).is_some() {
            super::hybrid::start(sys, t, &y1, &yp1);
        }
    }
    sys.project(t, &mut y, &mut yp)
        .ok_or_else(|| format!("{what} could not be made consistent"))?;
    let hybrid = (0..sys.hybrid_count())
        .map(|k| sys.hybrid_mode(k))
        .collect();
    Ok(OperatingPoint { t, y, yp, hybrid })
}

/// The start point of the model (its components' start values, the rest at rest), made
/// consistent.
pub fn start_point(p: &Prepared) -> Result<OperatingPoint, String> {
    let mut sys = CompiledDae::new(&p.reduced, &[])?;
    let s = p.start_point();
    let t = p.model.analyses.first().map(|a| a.start).unwrap_or(0.0);
    settled_point(&mut sys, t, s.y, s.yp, "the start point")
}

/// Where the analysis `name` (a transient) ends: at periodic steady state when it has a
/// `periodic` spec, else at its stop time; made consistent there.
pub fn end_point(p: &Prepared, name: &str) -> Result<OperatingPoint, String> {
    let a = transient_named(p, name)?;
    let settings = super::transient::Settings::of(a);
    let o = super::transient::run_analysis(p, a, &settings, true, &mut |_| {})?;
    if let Some(f) = &o.failure {
        return Err(format!("`{name}` stopped early: {f}"));
    }
    let t = o.times.last().copied().unwrap_or(settings.stop);
    at_state(p, t, o.final_state.clone(), &format!("the end of `{name}`"))
}

/// The transient `name`'s state at time `at` (s): the run stopped there, made consistent.
pub fn time_point(p: &Prepared, name: &str, at: f64) -> Result<OperatingPoint, String> {
    let a = transient_named(p, name)?;
    let mut settings = super::transient::Settings::of(a);
    if !(at.is_finite() && at >= a.start) {
        return Err(format!(
            "--at {at} s is before the start of `{name}` ({} s)",
            a.start
        ));
    }
    if at > settings.stop {
        return Err(format!(
            "--at {at} s is after the end of `{name}` ({} s): use `--at steady`, or a time within the run",
            settings.stop
        ));
    }
    if at == a.start {
        return start_point(p);
    }
    settings.stop = at;
    // A periodic analysis's settling stop is not wanted here: the run goes to `at`, no further.
    let req = super::transient::Request {
        outputs: &[],
        events: &[],
        measures: &[],
        periodic: None,
        keep_samples: false,
        warm_start: None,
        warm_return_map: None,
        revolutions: None,
        starts_on_section: false,
        sample_states: false,
    };
    let o = super::transient::run_request(p, &settings, &req, &mut |_| {})?;
    if let Some(f) = &o.failure {
        return Err(format!("`{name}` stopped early: {f}"));
    }
    at_state(p, at, o.final_state.clone(), &format!("`{name}` at {at} s"))
}

fn at_state(p: &Prepared, t: f64, y: Vec<f64>, what: &str) -> Result<OperatingPoint, String> {
    let mut sys = CompiledDae::new(&p.reduced, &[])?;
    let yp = vec![0.0; y.len()];
    settled_point(&mut sys, t, y, yp, what)
}

/// The model's analysis `name`, which must be a transient (not a study).
pub fn transient_named<'a>(
    p: &'a Prepared,
    name: &str,
) -> Result<&'a crate::validate::Analysis, String> {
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
    Ok(a)
}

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

/// The most unknowns the dense linear analyses take (the state-space model of `linearize`,
/// and `modes` when asked to be dense): their matrices are n*n (32 MB at 2000), their work
/// n^3. Beyond it they refuse, naming the size, instead of asking for gigabytes (10^4 masses
/// wanted one 3.2 GB block and aborted). `modes` goes sparse from [`SPARSE_MODES_FROM`] and
/// frequency responses from [`SPARSE_RESPONSE_FROM`].
pub const DENSE_LIMIT: usize = 2000;

/// From this many unknowns a frequency response solves each frequency with one sparse LU (of
/// the real 2n x 2n form of `F_y + jw F_y'`), below it with a dense complex one.
pub const SPARSE_RESPONSE_FROM: usize = 200;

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

pub use super::eigen::MAX_KRYLOV_BYTES;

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
            let bytes = super::eigen::krylov_bytes(ns, wanted, sigma.im != 0.0);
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
            for e in super::eigen::nearest(n, &entries, &r.differential, sigma, wanted)? {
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
    let grad = gradient(p, op, &e)?;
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
    let mut sys = compiled_at(p, op)?;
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

/// What the linearization did to one component's non-smooth law, with the value it used.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Note {
    pub component: String,
    pub note: String,
}

/// Values of expressions over the DAE's variables at the point, with every non-smooth
/// function on the branch the linearization takes: the modes set as [`compiled_at`] sets them
/// (each from the sign of its argument, a zero argument leaving the function as written, and
/// each friction's stick-slip mode from the point).
fn eval_as_linearized(
    p: &Prepared,
    op: &OperatingPoint,
    exprs: &[crate::expr::Expr],
) -> Result<Vec<f64>, String> {
    let r = &p.reduced;
    let slot_of = |j: usize| r.slots.get(j).copied().unwrap_or(Slot::Const(f64::NAN));
    let exprs: Vec<_> = exprs.iter().map(|e| r.substitute_aliases(e)).collect();
    let mut table = crate::equations::tape::ModeTable::default();
    let mut tape = Tape::compile_locked(&exprs, &slot_of, &mut table)?;
    let mut args = vec![0.0; table.arguments.len()];
    Tape::compile(&table.arguments, &slot_of)?.eval(op.t, &op.y, &op.yp, &mut args);
    table.hybrid.resize(args.len(), None);
    let modes: Vec<f64> = args
        .iter()
        .zip(&table.hybrid)
        .map(|(&x, h)| match h {
            Some(k) => op.hybrid.get(*k).copied().unwrap_or(1.0),
            None => crate::expr::Func::Sign.apply(x, 0.0),
        })
        .collect();
    let mut out = vec![0.0; exprs.len()];
    tape.eval_in_modes(op.t, &op.y, &op.yp, &modes, &mut out);
    Ok(out)
}

/// Every call of a non-smooth function (abs, sign, step, min, max) of unknowns in `e`, outside
/// `noEvent`, and whether `e` reads a friction's mode or a tanh.
fn kinks(e: &crate::expr::Expr, out: &mut Vec<crate::expr::Expr>, tanh: &mut bool) {
    use crate::expr::{Expr, Func};
    match e {
        Expr::Neg(a) => kinks(a, out, tanh),
        Expr::Bin(_, ab) => {
            let [a, b] = &**ab;
            kinks(a, out, tanh);
            kinks(b, out, tanh);
        }
        Expr::Shared(s) => kinks(s, out, tanh),
        Expr::Call(Func::NoEvent, _) => {}
        Expr::Call(f, args) => {
            let of_unknowns = args
                .iter()
                .any(|a| !crate::equations::symbolic::vars_of(a).is_empty());
            if of_unknowns
                && matches!(
                    f,
                    Func::Abs | Func::Sign | Func::Step | Func::Min | Func::Max
                )
                && !out.contains(e)
            {
                out.push(e.clone());
            }
            *tanh |= *f == Func::Tanh && of_unknowns;
            args.iter().for_each(|a| kinks(a, out, tanh));
        }
        _ => {}
    }
}

/// The incremental slope d(force)/d(velocity) of a component's law `R(force, velocity) = 0`
/// at the point, as linearized: -(dR/dv) / (dR/df), over the first variable of each whose
/// coefficient in it is positive.
fn slope(
    p: &Prepared,
    op: &OperatingPoint,
    residual: &crate::expr::Expr,
    force: &crate::expr::Expr,
    velocity: &crate::expr::Expr,
) -> Option<(f64, String)> {
    use crate::equations::symbolic::{diff, vars_of, Wrt};
    let first_positive = |e: &crate::expr::Expr| -> Option<(usize, f64)> {
        vars_of(e).into_iter().find_map(|k| {
            let g = eval_as_linearized(p, op, &[diff(e, Wrt::Var(k))]).ok()?[0];
            (g > 0.0).then_some((k, g))
        })
    };
    let (kf, gf) = first_positive(force)?;
    let (kv, gv) = first_positive(velocity)?;
    let d = eval_as_linearized(
        p,
        op,
        &[diff(residual, Wrt::Var(kf)), diff(residual, Wrt::Var(kv))],
    )
    .ok()?;
    let value = -(d[1] / gv) / (d[0] / gf);
    let vars = &p.reduced.dae.variables;
    let unit = match (vars[kf].dim, vars[kv].dim) {
        (Some(f), Some(v)) => crate::output::unit_of(Some(f.div(v))),
        _ => String::new(),
    };
    value.is_finite().then_some((value, unit))
}

/// Per component, what the linearization made of its non-smooth or nonlinear-by-branch law:
/// a stick-slip friction stuck (a rigid lock) or sliding (its Coulomb force constant, so a
/// damper of its viscous and Stribeck slope), a smooth friction as the damper of its tanh's
/// slope (Fc/v_th at rest), and every abs/sign/step/min/max (a table is a sum of them) on the
/// branch the point is on, at the slope of that branch; the kink itself (argument exactly 0)
/// evaluates as written, so `abs` and `sign` there contribute slope 0: switched off.
pub fn linearization_notes(p: &Prepared, op: &OperatingPoint) -> Result<Vec<Note>, String> {
    use crate::equations::symbolic::sub;
    use crate::expr::{Expr, Func};
    let dae = &p.reduced.dae;
    let mut notes = Vec::new();
    let fmt = |v: f64, unit: &str| crate::output::format_sig(v, unit, 4);
    // Each component's own equations, gathered in one pass (a pass per component was
    // quadratic: minutes at 10^4 masses).
    let mut own_equations: Vec<Vec<&crate::equations::Equation>> =
        vec![Vec::new(); p.model.components.len()];
    for e in &dae.equations[..p.assembled_equations.min(dae.equations.len())] {
        if let crate::equations::EqOrigin::Component { comp, .. } = e.origin {
            if let Some(list) = own_equations.get_mut(comp) {
                list.push(e);
            }
        }
    }
    for (ci, c) in p.model.components.iter().enumerate() {
        let equations = &own_equations[ci];
        let mut reported_friction = false;
        for (k, h) in dae.hybrid.iter().enumerate().filter(|(_, h)| h.comp == ci) {
            reported_friction = true;
            let mode = op.hybrid.get(k).copied().unwrap_or(1.0);
            let values = eval_as_linearized(
                p,
                op,
                &[h.velocity.clone(), h.force.clone(), h.limit.clone()],
            )?;
            let (fu, vu) = (dim_unit(dae, &h.force), dim_unit(dae, &h.velocity));
            if mode == 0.0 {
                notes.push(Note {
                    component: c.name.clone(),
                    note: format!(
                        "stick-slip friction stuck at the point (holding {} of at most {}): linearized as a rigid lock, no relative motion",
                        fmt(values[1], &fu),
                        fmt(values[2], &fu)
                    ),
                });
                continue;
            }
            let own = equations.iter().find(|e| {
                let mut found = false;
                visit_calls(&e.lhs, &mut |f, a| {
                    found |= f == Func::Mode
                        && a.first().and_then(crate::equations::symbolic::as_num) == Some(k as f64)
                });
                found
            });
            let damper = own
                .and_then(|e| {
                    slope(
                        p,
                        op,
                        &sub(e.lhs.clone(), e.rhs.clone()),
                        &h.force,
                        &h.velocity,
                    )
                })
                .map(|(s, u)| format!("a damper d(force)/d(velocity) = {}", fmt(s, &u)))
                .unwrap_or_else(|| "its viscous part alone".into());
            notes.push(Note {
                component: c.name.clone(),
                note: format!(
                    "stick-slip friction sliding {} at {}: its Coulomb force is constant there, linearized as {damper} (the viscous and Stribeck parts)",
                    if mode > 0.0 { "forward" } else { "backward" },
                    fmt(values[0], &vu)
                ),
            });
        }
        let mut kinked = Vec::new();
        for e in equations {
            let mut tanh = false;
            kinks(&e.lhs, &mut kinked, &mut tanh);
            kinks(&e.rhs, &mut kinked, &mut tanh);
            let smooth_friction = tanh
                && !reported_friction
                && matches!(c.param("law").map(|x| &x.value), Some(crate::validate::PValue::Const(v)) if *v == 1.0);
            if smooth_friction {
                let argument = crate::equations::symbolic::vars_of(
                    &tanh_argument(&e.rhs).unwrap_or(Expr::num(0.0)),
                );
                // The component's relative velocity: its variable read by the tanh.
                let velocity = c
                    .kind
                    .variables
                    .iter()
                    .filter_map(|v| dae.observable(ci, v.name))
                    .find(|o| {
                        let vars = crate::equations::symbolic::vars_of(o);
                        !vars.is_empty() && vars.iter().all(|k| argument.contains(k))
                    })
                    .cloned()
                    .unwrap_or(Expr::num(0.0));
                if let Some((s, u)) =
                    slope(p, op, &sub(e.lhs.clone(), e.rhs.clone()), &e.lhs, &velocity)
                {
                    notes.push(Note {
                        component: c.name.clone(),
                        note: format!(
                            "Coulomb friction smoothed by tanh, linearized as a damper d(force)/d(velocity) = {} (Fc/v_th at rest, plus any viscous part)",
                            fmt(s, &u)
                        ),
                    });
                }
            }
        }
        const SHOWN: usize = 3;
        let total = kinked.len();
        let mut lines = Vec::new();
        for kink in kinked.iter().take(SHOWN) {
            let Expr::Call(f, args) = kink else { continue };
            let arg = match (f, args.get(1)) {
                (Func::Min | Func::Max, Some(b)) => sub(args[0].clone(), b.clone()),
                _ => args[0].clone(),
            };
            let x = eval_as_linearized(p, op, std::slice::from_ref(&arg))?[0];
            let shown = dae.show_short(kink);
            let branch = match (f, x.partial_cmp(&0.0)) {
                (_, None) => "its argument is not a number at the point".to_string(),
                (Func::Abs, Some(std::cmp::Ordering::Equal)) => {
                    "at its kink (argument 0): evaluated as written, slope 0, switched off".into()
                }
                (Func::Abs, Some(o)) => format!(
                    "on its {} branch, slope {}",
                    if o.is_gt() { "+" } else { "-" },
                    if o.is_gt() { "+1" } else { "-1" }
                ),
                (Func::Sign | Func::Step, _) => format!(
                    "a constant {} (argument {})",
                    Func::apply(*f, x, 0.0),
                    crate::output::format_sig(x, "", 4)
                ),
                (Func::Min, Some(o)) => format!(
                    "on its {} branch",
                    if o.is_gt() { "second" } else { "first" }
                ),
                (Func::Max, Some(o)) => format!(
                    "on its {} branch",
                    if o.is_lt() { "second" } else { "first" }
                ),
                _ => continue,
            };
            lines.push(format!("{shown} {branch}"));
        }
        if total > 0 {
            let more = if total > SHOWN {
                format!("; and {} more (a table or piecewise law: taken at the slope of the segment the point is on)", total - SHOWN)
            } else {
                String::new()
            };
            notes.push(Note {
                component: c.name.clone(),
                note: format!("{}{more}", lines.join("; ")),
            });
        }
    }
    Ok(notes)
}

fn dim_unit(dae: &crate::equations::Dae, e: &crate::expr::Expr) -> String {
    crate::equations::symbolic::vars_of(e)
        .first()
        .and_then(|&k| dae.variables.get(k))
        .map(|v| crate::output::unit_of(v.dim))
        .unwrap_or_default()
}

fn visit_calls(e: &crate::expr::Expr, f: &mut impl FnMut(crate::expr::Func, &[crate::expr::Expr])) {
    use crate::expr::Expr;
    match e {
        Expr::Neg(a) => visit_calls(a, f),
        Expr::Bin(_, ab) => {
            let [a, b] = &**ab;
            visit_calls(a, f);
            visit_calls(b, f);
        }
        Expr::Shared(s) => visit_calls(s, f),
        Expr::Call(func, args) => {
            f(*func, args);
            args.iter().for_each(|a| visit_calls(a, f));
        }
        _ => {}
    }
}

/// The argument of the first tanh in `e` (a smooth friction's v/v_th).
fn tanh_argument(e: &crate::expr::Expr) -> Option<crate::expr::Expr> {
    let mut found = None;
    visit_calls(e, &mut |f, args| {
        if f == crate::expr::Func::Tanh && found.is_none() {
            found = args.first().cloned();
        }
    });
    found
}

//! The operating points a linear analysis is taken about: the model's start, where a transient
//! ends (at periodic steady state when it has a `periodic` spec) or its state at a time.
//!
//! Contract: every point is consistent, its stick-slip modes decided as a run's start decides
//! them; [`compiled_at`] compiles the system with every mode as the point has it.

use crate::analysis::Prepared;
use crate::solver::system::CompiledDae;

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
            crate::analysis::hybrid::start(sys, t, &y1, &yp1);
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
    let settings = crate::analysis::transient::Settings::of(a);
    let o = crate::analysis::transient::run_analysis(p, a, &settings, true, &mut |_| {})?;
    if let Some(f) = &o.failure {
        return Err(format!("`{name}` stopped early: {f}"));
    }
    let t = o.times.last().copied().unwrap_or(settings.stop);
    at_state(p, t, o.final_state.clone(), &format!("the end of `{name}`"))
}

/// The transient `name`'s state at time `at` (s): the run stopped there, made consistent.
pub fn time_point(p: &Prepared, name: &str, at: f64) -> Result<OperatingPoint, String> {
    let a = transient_named(p, name)?;
    let mut settings = crate::analysis::transient::Settings::of(a);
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
    let req = crate::analysis::transient::Request {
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
        in_study: false,
    };
    let o = crate::analysis::transient::run_request(p, &settings, &req, &mut |_| {})?;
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

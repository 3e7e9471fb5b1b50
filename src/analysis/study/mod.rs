//! Studies: `target` (find the parameter value that makes a measure reach a value), here, and
//! `sweep` (run an analysis over a grid of parameter values and variants, in parallel, in
//! `sweep.rs`).
//!
//! Contract: every evaluation compiles the model afresh with its variant and parameter values
//! (parameters are folded into constants at validation), so runs are independent and a sweep's
//! table is identical whatever the number of threads. A target brackets its root first and
//! fails with the measured ends when the bracket does not contain it; it uses the Illinois
//! variant of regula falsi, which keeps the bracket. This module does not print; progress goes
//! through a callback.

mod sweep;

use super::transient::{self, MeasureValue, Outcome, Settings};
use crate::validate::{Analysis, TargetSpec};
pub use sweep::{
    grid, reported_measures, row_value, run_sweep, run_sweep_shard, study_points, study_size,
    GridPoint, Shard, SweepRow,
};

/// One evaluation of the target's analysis.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Iteration {
    pub parameter: f64,
    pub measure: f64,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct TargetResult {
    pub variant: Option<String>,
    pub parameter: String,
    /// The parameter value found (SI), NaN when not converged.
    pub value: f64,
    pub measure: String,
    pub goal: f64,
    pub converged: bool,
    pub iterations: Vec<Iteration>,
    /// Every measure of the inner analysis at the value found.
    pub measures: Vec<MeasureValue>,
    /// Why it did not converge, in the model's terms.
    pub problem: Option<String>,
    /// Warnings of the run at the value found (see [`Outcome::warnings`]).
    pub warnings: Vec<String>,
    /// Where the run at the value found ended (a warm start for a neighbouring target).
    #[serde(skip)]
    pub final_state: transient::WarmStart,
    /// How the cycle's state moved with the parameter between the last two runs (per unit of
    /// the parameter), when both were periodic runs continued on the same section.
    #[serde(skip)]
    pub state_slope: Option<Vec<f64>>,
}

/// What a chain's previous target hands the next one.
#[derive(Clone, Debug, Default)]
pub struct Hint {
    /// The first guess at the parameter.
    pub value: f64,
    /// Where the first run starts.
    pub state: transient::WarmStart,
    /// The measure's slope in the parameter, from the neighbour's last two runs.
    pub slope: Option<f64>,
    /// The cycle's state's slope in the parameter, from the neighbour's last two runs.
    pub state_slope: Option<Vec<f64>>,
}

/// The slope of the cycle's state in the parameter between runs at `xa` and `xb`: None unless
/// both ended on a cycle with a return map over the same unknowns.
fn state_slope(
    (xa, a): (f64, &transient::WarmStart),
    (xb, b): (f64, &transient::WarmStart),
) -> Option<Vec<f64>> {
    let (ma, mb) = (a.return_map.as_ref()?, b.return_map.as_ref()?);
    let d = xb - xa;
    let usable = ma.unknowns == mb.unknowns && a.state.len() == b.state.len();
    (usable && d != 0.0 && d.is_finite()).then(|| {
        a.state
            .iter()
            .zip(&b.state)
            .map(|(p, q)| (q - p) / d)
            .collect()
    })
}

/// `start` moved by `by` units of the parameter along `slope`, in the Newton unknowns of its
/// return map only (the section's angle stays); `start` itself when the sizes disagree.
fn shifted(start: transient::WarmStart, by: f64, slope: &[f64]) -> transient::WarmStart {
    let Some(map) = start.return_map.as_ref() else {
        return start;
    };
    if slope.len() != start.state.len() || !by.is_finite() {
        return start;
    }
    let mut state = start.state.clone();
    for &i in &map.unknowns {
        if let (Some(v), Some(s)) = (state.get_mut(i), slope.get(i)) {
            let moved = *v + by * s;
            if moved.is_finite() {
                *v = moved;
            }
        }
    }
    transient::WarmStart {
        state,
        return_map: start.return_map.clone(),
    }
}

/// Compiles the model with a variant and parameter values, and runs one of its transients.
pub fn evaluate<'a>(
    source: impl Into<crate::ModelText<'a>>,
    variant: Option<&str>,
    sets: &[(String, String)],
    analysis: &str,
) -> Result<Outcome, String> {
    let source: crate::ModelText = source.into();
    evaluate_from(source, variant, sets, analysis, None, None)
}

/// [`evaluate`] from a warm start (a previous run's final state).
pub fn evaluate_from<'a>(
    source: impl Into<crate::ModelText<'a>>,
    variant: Option<&str>,
    sets: &[(String, String)],
    analysis: &str,
    warm: Option<&transient::WarmStart>,
    only: Option<&[String]>,
) -> Result<Outcome, String> {
    evaluate_to(source.into(), variant, sets, analysis, warm, only, None)
}

/// [`evaluate_from`], a periodic analysis's measures asked to `accuracy` (a relative error)
/// only, when that is looser than its `periodic.rtol`: its periodic rtol becomes `accuracy`,
/// and the solver's tolerances loosen by the same factor (no looser than the accuracy rule
/// gives for it). For a sweep's checks from rest, which compare measures at 100 times
/// `periodic.rtol`: the whole run is spent on the question which cycle rest reaches.
pub(super) fn evaluate_at_accuracy(
    source: crate::ModelText<'_>,
    variant: Option<&str>,
    sets: &[(String, String)],
    analysis: &str,
    warm: Option<&transient::WarmStart>,
    only: Option<&[String]>,
    accuracy: f64,
) -> Result<Outcome, String> {
    evaluate_to(source, variant, sets, analysis, warm, only, Some(accuracy))
}

fn evaluate_to(
    source: crate::ModelText<'_>,
    variant: Option<&str>,
    sets: &[(String, String)],
    analysis: &str,
    warm: Option<&transient::WarmStart>,
    only: Option<&[String]>,
    accuracy: Option<f64>,
) -> Result<Outcome, String> {
    let c = crate::compile_source(source, variant, sets);
    let Some(p) = c.prepared else {
        let first = c
            .report
            .items
            .iter()
            .find(|d| d.is_error())
            .map(|d| d.message.clone())
            .unwrap_or_else(|| "the model does not compile".into());
        return Err(first);
    };
    let a = p
        .model
        .analyses
        .iter()
        .find(|a| a.name == analysis)
        .ok_or_else(|| format!("no analysis `{analysis}`"))?;
    let mut s = Settings::of(a);
    // A study computes only the measures it reports: each mean is one more integrated state.
    let mut a = a.clone();
    if let Some(keep) = only {
        a.measures.retain(|m| keep.contains(&m.name));
    }
    if let (Some(want), Some(per)) = (accuracy, a.periodic.as_mut()) {
        loosen(&mut s, per, want);
    }
    let o = transient::run_study_analysis(&p, &a, &s, warm, &mut |_| {})?;
    if let Some(f) = &o.failure {
        return Err(format!("the run of `{analysis}` failed: {f}"));
    }
    Ok(o)
}

/// A periodic analysis's tolerances for measures right to `want` only, when that is looser
/// than its `periodic.rtol`: that rtol becomes `want`, and the solver's rtol and atol grow by
/// the same factor, up to what the accuracy rule gives for `want` (a solver already looser
/// is left alone).
fn loosen(s: &mut Settings, per: &mut crate::validate::Periodic, want: f64) {
    if want > per.rtol {
        let rule = want / transient::PERIODIC_TOLERANCE_RATIO;
        let factor = (rule / s.rtol).clamp(1.0, want / per.rtol);
        s.rtol *= factor;
        s.atol *= factor;
        per.rtol = want;
    }
}

/// The dimension of each top-level parameter, to write swept values back in their units.
fn parameter_dims(
    source: crate::ModelText<'_>,
    variant: Option<&str>,
    sets: &[(String, String)],
) -> Vec<(String, Option<crate::units::Dim>)> {
    crate::validate_source(source, variant, sets)
        .as_ref()
        .map(dims_of)
        .unwrap_or_default()
}

fn dims_of(m: &crate::validate::Checked) -> Vec<(String, Option<crate::units::Dim>)> {
    m.parameters
        .iter()
        .map(|x| (x.name.clone(), x.dim.known()))
        .collect()
}

/// An analysis of the model as validated with a variant and parameter values.
fn analysis_named(
    source: crate::ModelText<'_>,
    variant: Option<&str>,
    sets: &[(String, String)],
    name: &str,
) -> Option<Analysis> {
    crate::validate_source(source, variant, sets)
        .and_then(|m| m.analyses.into_iter().find(|a| a.name == name))
}

fn with_set(
    sets: &[(String, String)],
    dims: &[(String, Option<crate::units::Dim>)],
    name: &str,
    value: f64,
) -> Vec<(String, String)> {
    let mut out: Vec<(String, String)> = sets.iter().filter(|(n, _)| n != name).cloned().collect();
    let text = match dims.iter().find(|d| d.0 == name).and_then(|d| d.1) {
        Some(d) => d.si_text(value),
        None => format!("{value:e}"),
    };
    out.push((name.to_string(), text));
    out
}

/// Solves for the parameter value at which the measure equals the goal.
pub fn run_target<'a>(
    source: impl Into<crate::ModelText<'a>>,
    sets: &[(String, String)],
    spec: &TargetSpec,
    variant: Option<&str>,
) -> TargetResult {
    let source: crate::ModelText = source.into();
    run_target_from(source, sets, spec, variant, None, None)
}

/// [`run_target`] from a neighbouring solution: its parameter value is the first guess and its
/// final state the first run's start.
pub fn run_target_from<'a>(
    source: impl Into<crate::ModelText<'a>>,
    sets: &[(String, String)],
    spec: &TargetSpec,
    variant: Option<&str>,
    hint: Option<Hint>,
    only: Option<&[String]>,
) -> TargetResult {
    // Every run compiles the model: the file is read once.
    crate::read_once(source.into(), |source| {
        let base = crate::validate_source(source, variant, sets);
        run_target_on(source, sets, spec, variant, hint, only, base.as_ref())
    })
}

/// [`run_target_from`] with the model already validated at `sets` (`base`; None: it does not
/// validate there), from which the parameters' dimensions, the inner analysis and the
/// parameter's own value are read: one validation per target instead of one per question.
fn run_target_on(
    source: crate::ModelText<'_>,
    sets: &[(String, String)],
    spec: &TargetSpec,
    variant: Option<&str>,
    hint: Option<Hint>,
    only: Option<&[String]>,
    base: Option<&crate::validate::Checked>,
) -> TargetResult {
    let mut result = TargetResult {
        variant: variant.map(str::to_string),
        parameter: spec.parameter.clone(),
        value: f64::NAN,
        measure: spec.measure.clone(),
        goal: spec.value,
        converged: false,
        iterations: Vec::new(),
        measures: Vec::new(),
        problem: None,
        warnings: Vec::new(),
        final_state: transient::WarmStart::default(),
        state_slope: None,
    };
    let dims = base.map(dims_of).unwrap_or_default();
    let hint_x = hint.as_ref().map(|h| h.value);
    let hint_slope = hint.as_ref().and_then(|h| h.slope);
    let hint_state_slope = hint.as_ref().and_then(|h| h.state_slope.clone());
    // A periodic analysis: each run starts from where the nearest earlier one ended (the
    // periodic state moves little with the parameter, so the transient to steady state is
    // short). A plain transient: every run from the model's initial values, as `bondsim run`.
    let warm_ok = base
        .and_then(|m| m.analyses.iter().find(|a| a.name == spec.analysis))
        .is_some_and(|inner| crate::validate::warm_starts(spec.continuation, inner));
    // The neighbour's state starts the first run only: its parameter value is not the first
    // guess's (a chain extrapolates that), so it is keyed by NaN, which sorts after every
    // distance of this target's own runs.
    let mut warm: Vec<(f64, transient::WarmStart)> = hint
        .into_iter()
        .filter(|_| warm_ok)
        .map(|h| (f64::NAN, h.state))
        .collect();
    let mut eval = |x: f64,
                    result: &mut TargetResult|
     -> Result<(f64, Vec<MeasureValue>), String> {
        // From the nearest run's cycle, moved to this value along the cycle's slope in the
        // parameter: this target's last two runs', else the neighbour's (on the clipper's
        // `sweep_frequency` the second run's first residual fell from 5e-6 to 7e-6 of the
        // states' sizes to 1e-8 to 4e-6, and the sweep took 20 % fewer instructions).
        let start = warm
            .iter()
            .min_by(|a, b| (a.0 - x).abs().total_cmp(&(b.0 - x).abs()))
            .map(|(xn, w)| {
                let own: Vec<&(f64, transient::WarmStart)> =
                    warm.iter().filter(|w| w.0.is_finite()).collect();
                let slope = match own[..] {
                    [.., a, b] => state_slope((a.0, &a.1), (b.0, &b.1)),
                    _ => hint_state_slope.clone(),
                };
                match slope {
                    Some(slope) if xn.is_finite() => shifted(w.clone(), x - xn, &slope),
                    _ => w.clone(),
                }
            });
        let o = evaluate_from(
            source,
            variant,
            &with_set(sets, &dims, &spec.parameter, x),
            &spec.analysis,
            start.as_ref(),
            only,
        )?;
        if warm_ok {
            warm.push((x, o.warm_start()));
            if let [.., a, b] = &warm[..] {
                if a.0.is_finite() {
                    result.state_slope = state_slope((a.0, &a.1), (b.0, &b.1));
                }
            }
        }
        result.final_state = o.warm_start();
        result.warnings = o.warnings.clone();
        let m = o
            .measure(&spec.measure)
            .ok_or_else(|| format!("`{}` reports no measure `{}`", spec.analysis, spec.measure))?;
        result.iterations.push(Iteration {
            parameter: x,
            measure: m,
        });
        if !m.is_finite() {
            return Err(format!(
                "measure `{}` has no value at {} = {x} (its window never completed: is `stop` long enough?)",
                spec.measure, spec.parameter
            ));
        }
        Ok((m - spec.value, o.measures))
    };
    let goal_scale = spec.value.abs().max(f64::MIN_POSITIVE);
    let close = |f: f64| f.abs() <= spec.tol * goal_scale;
    let (lo, hi) = spec.bracket;
    // First the secant method from the model's own value of the parameter: near the answer,
    // warm-started runs are short. The bracket catches what it cannot do.
    let own = base.and_then(|m| {
        m.parameters
            .iter()
            .find(|x| x.name == spec.parameter)
            .map(|x| x.value)
    });
    let x0 = hint_x
        .or(own)
        .filter(|v| *v > lo && *v < hi)
        .unwrap_or(0.5 * (lo + hi));
    let mut secant: Option<(f64, Vec<MeasureValue>)> = None;
    let mut seen: Vec<(f64, f64)> = Vec::new();
    'secant: {
        let (f0, ms0) = match eval(x0, &mut result) {
            Ok(v) => v,
            Err(e) => {
                result.problem = Some(e);
                return result;
            }
        };
        seen.push((x0, f0));
        if close(f0) {
            secant = Some((x0, ms0));
            break 'secant;
        }
        // The second point: the neighbour's slope predicts the answer; else a small step.
        let h = 0.01 * (hi - lo);
        let predicted = hint_slope
            .filter(|s| s.is_finite() && *s != 0.0)
            .map(|s| x0 - f0 / s)
            .filter(|x| *x > lo && *x < hi && *x != x0);
        let x1 = predicted.unwrap_or(if x0 + h < hi { x0 + h } else { x0 - h });
        let (mut xa, mut fa, mut xb) = (x0, f0, x1);
        for _ in 0..spec.max_iter.min(10) {
            let (fb, ms) = match eval(xb, &mut result) {
                Ok(v) => v,
                Err(_) => break 'secant,
            };
            seen.push((xb, fb));
            if close(fb) {
                secant = Some((xb, ms));
                break 'secant;
            }
            let slope = (fb - fa) / (xb - xa);
            if !slope.is_finite() || slope == 0.0 {
                break 'secant;
            }
            let next = xb - fb / slope;
            if !(next > lo && next < hi) {
                break 'secant;
            }
            (xa, fa, xb) = (xb, fb, next);
        }
    }
    if let Some((x, ms)) = secant {
        result.converged = true;
        result.value = x;
        result.measures = ms;
        return result;
    }
    let (mut a, mut b) = spec.bracket;
    let (mut fa, mut fb);
    let mut best;
    match (eval(a, &mut result), eval(b, &mut result)) {
        (Ok(x), Ok(y)) => {
            fa = x.0;
            fb = y.0;
            best = if x.0.abs() < y.0.abs() {
                (a, x.1)
            } else {
                (b, y.1)
            };
        }
        (Err(e), _) | (_, Err(e)) => {
            result.problem = Some(e);
            return result;
        }
    }
    if fa * fb > 0.0 {
        result.problem = Some(format!(
            "the bracket does not contain the goal: {} = {} gives {} = {}, and {} = {} gives {}; widen `bracket`",
            spec.parameter,
            a,
            spec.measure,
            fa + spec.value,
            spec.parameter,
            b,
            fb + spec.value
        ));
        return result;
    }
    for _ in 0..spec.max_iter {
        if fa.abs() <= spec.tol * goal_scale {
            best = (a, best.1);
            result.converged = true;
            break;
        }
        if fb.abs() <= spec.tol * goal_scale {
            best = (b, best.1);
            result.converged = true;
            break;
        }
        let c = (a * fb - b * fa) / (fb - fa);
        let c = if c.is_finite() && c > a.min(b) && c < a.max(b) {
            c
        } else {
            0.5 * (a + b)
        };
        let (fc, ms) = match eval(c, &mut result) {
            Ok(v) => v,
            Err(e) => {
                result.problem = Some(e);
                return result;
            }
        };
        best = (c, ms);
        if fc.abs() <= spec.tol * goal_scale {
            result.converged = true;
            break;
        }
        if fc * fb < 0.0 {
            a = b;
            fa = fb;
            b = c;
            fb = fc;
        } else {
            // Illinois: halve the stale end's value so the bracket shrinks from both sides.
            b = c;
            fb = fc;
            fa *= 0.5;
        }
    }
    if result.converged {
        result.value = best.0;
        result.measures = best.1;
    } else if result.problem.is_none() {
        result.problem = Some(format!(
            "no convergence in {} (tol {:e}); the last {} was {}",
            crate::output::counted(spec.max_iter, "iteration"),
            spec.tol,
            spec.parameter,
            best.0
        ));
    }
    result
}

#[cfg(test)]
mod tests {
    use super::{loosen, shifted, state_slope};
    use crate::analysis::shooting::ReturnMap;
    use crate::analysis::transient::WarmStart;
    use std::sync::Arc;

    fn cycle(state: Vec<f64>, unknowns: Vec<usize>) -> WarmStart {
        WarmStart {
            state,
            return_map: Some(Arc::new(ReturnMap {
                unknowns,
                jacobian: faer::Mat::zeros(2, 2),
                period: 0.01,
                scale: vec![1.0, 1.0],
            })),
        }
    }

    /// A target's later run starts from the nearest cycle moved along the cycle's slope in the
    /// parameter, in the Newton unknowns only (the section's angle, state 1, stays).
    #[test]
    fn a_targets_next_run_starts_from_the_nearest_cycle_moved_along_its_slope() {
        let (a, b) = (
            cycle(vec![1.0, 6.0, -2.0], vec![0, 2]),
            cycle(vec![1.5, 12.0, -1.0], vec![0, 2]),
        );
        let slope = state_slope((2.0, &a), (2.5, &b)).expect("two cycles, one section");
        assert_eq!(slope, vec![1.0, 12.0, 2.0]);
        let next = shifted(b.clone(), 0.25, &slope);
        assert_eq!(next.state, vec![1.75, 12.0, -0.5]);
        // The same value twice, different unknowns, or no return map: no slope.
        assert!(state_slope((2.0, &a), (2.0, &b)).is_none());
        assert!(state_slope((2.0, &a), (2.5, &cycle(vec![1.5, 12.0, -1.0], vec![0]))).is_none());
        let plain = WarmStart {
            state: vec![1.0, 2.0, 3.0],
            return_map: None,
        };
        assert!(state_slope((2.0, &a), (2.5, &plain)).is_none());
        assert_eq!(shifted(plain.clone(), 1.0, &slope).state, plain.state);
    }

    /// The clipper's steady analysis (periodic.rtol 1e-5, solver 1e-8 and 1e-11) asked for
    /// 1e-4: ten times looser throughout; a solver already at the rule's tolerance, or an
    /// accuracy tighter than asked already, changes nothing.
    #[test]
    fn a_check_loosens_the_tolerances_with_the_accuracy_it_asks() {
        use crate::analysis::transient::Settings;
        let settings = |rtol: f64, atol: f64| Settings {
            start: 0.0,
            stop: 1.0,
            step: 1e-3,
            rtol,
            atol,
            max_step: None,
            error_test_all: false,
            sparse: None,
            vector_threads: None,
        };
        let periodic = |rtol: f64| crate::validate::Periodic {
            angle_text: "yoke.angle".into(),
            angle: crate::expr::Expr::Time,
            rtol,
            periods: 5,
        };
        let (mut s, mut per) = (settings(1e-8, 1e-11), periodic(1e-5));
        loosen(&mut s, &mut per, 1e-4);
        assert!((s.rtol / 1e-7 - 1.0).abs() < 1e-12 && (s.atol / 1e-10 - 1.0).abs() < 1e-12);
        assert_eq!(per.rtol, 1e-4);
        let (mut s, mut per) = (settings(1e-7, 1e-10), periodic(1e-5));
        loosen(&mut s, &mut per, 1e-4);
        assert!((s.rtol / 1e-7 - 1.0).abs() < 1e-12 && (s.atol / 1e-10 - 1.0).abs() < 1e-12);
        assert_eq!(per.rtol, 1e-4);
        let (mut s, mut per) = (settings(1e-6, 1e-9), periodic(1e-5));
        loosen(&mut s, &mut per, 1e-4);
        assert_eq!((s.rtol, s.atol, per.rtol), (1e-6, 1e-9, 1e-4));
        let (mut s, mut per) = (settings(1e-8, 1e-11), periodic(1e-5));
        loosen(&mut s, &mut per, 1e-6);
        assert_eq!((s.rtol, s.atol, per.rtol), (1e-8, 1e-11, 1e-5));
    }
}

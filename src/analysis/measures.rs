//! Measures from a run's records: the integrals and angles at marks (the start, each revolution,
//! a window's edge, the end) and the pointwise samples, turned into means, RMS values,
//! frequencies, extremes and final values over each measure's window.
//!
//! Contract: a window that never completed gives NaN (JSON null); a NaN sample makes min, max and
//! peak-to-peak NaN, with a warning naming the measure (never a sample skipped).

use super::transient::{MeasureValue, Request};
use super::Prepared;
use crate::validate::{Measure, Stat, Window};

/// A point where the run records the integrals and the angles: the start, a revolution of an
/// angle, a window's edge, the end.
#[derive(Clone, Debug)]
pub(super) struct Mark {
    pub(super) t: f64,
    pub(super) q: Vec<f64>,
    pub(super) angles: Vec<f64>,
    /// Some(a): the end of a revolution of angle a.
    pub(super) revolution_of: Option<usize>,
}

/// The measures' plan: which integral, angle and pointwise expression each uses.
pub(super) struct Plan {
    /// Per measure: index of its integral (mean, rms), angle (frequency, periods window), and
    /// pointwise expression (min, max, peak-to-peak, final).
    pub(super) quad: Vec<Option<usize>>,
    /// The angle bounding the window (revolution windows).
    pub(super) angle: Vec<Option<usize>>,
    /// The angle whose frequency is measured.
    pub(super) freq: Vec<Option<usize>>,
    pub(super) point: Vec<Option<usize>>,
    /// The periodic angle's index.
    pub(super) periodic_angle: Option<usize>,
}

/// The marks that bound the last `n` whole revolutions of angle `a` (None when fewer exist).
pub(super) fn last_revolutions(marks: &[Mark], a: usize, n: usize) -> Option<(&Mark, &Mark)> {
    let ends: Vec<&Mark> = marks
        .iter()
        .filter(|m| m.revolution_of == Some(a))
        .collect();
    if ends.len() < n + 1 {
        return None;
    }
    Some((ends[ends.len() - 1 - n], ends[ends.len() - 1]))
}

/// Each measure over the latest revolution of the periodic angle `a`.
pub(super) fn per_revolution(
    measures: &[Measure],
    plan: &Plan,
    marks: &[Mark],
    trace: &[(f64, Vec<f64>)],
    a: usize,
) -> Vec<f64> {
    let Some((m0, m1)) = last_revolutions(marks, a, 1) else {
        return vec![f64::NAN; measures.len()];
    };
    measures
        .iter()
        .enumerate()
        .map(|(i, m)| value_between(m, plan, i, m0, m1, trace, a))
        .collect()
}

/// A measure between two marks.
pub(super) fn value_between(
    m: &Measure,
    plan: &Plan,
    i: usize,
    m0: &Mark,
    m1: &Mark,
    trace: &[(f64, Vec<f64>)],
    default_angle: usize,
) -> f64 {
    let dt = m1.t - m0.t;
    match m.stat {
        Stat::Mean | Stat::Rms => {
            let Some(q) = plan.quad[i] else {
                return f64::NAN;
            };
            let mean = (m1.q[q] - m0.q[q]) / dt;
            if m.stat == Stat::Rms {
                mean.max(0.0).sqrt()
            } else {
                mean
            }
        }
        Stat::Frequency => {
            let a = plan.freq[i].unwrap_or(default_angle);
            (m1.angles[a] - m0.angles[a]) / (2.0 * std::f64::consts::PI * dt)
        }
        Stat::Min | Stat::Max | Stat::PeakToPeak | Stat::Final => {
            let Some(pt) = plan.point[i] else {
                return f64::NAN;
            };
            let vals = trace
                .iter()
                .filter(|(t, _)| *t >= m0.t - 1e-15 && *t <= m1.t + 1e-15)
                .map(|(_, v)| v[pt]);
            match m.stat {
                Stat::Min => vals.fold(f64::INFINITY, nan_min),
                Stat::Max => vals.fold(f64::NEG_INFINITY, nan_max),
                Stat::PeakToPeak => {
                    let (lo, hi) = vals.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                        (nan_min(lo, v), nan_max(hi, v))
                    });
                    hi - lo
                }
                _ => vals.fold(f64::NAN, |_, v| v),
            }
        }
    }
}

/// The smaller of two values, NaN when either is: f64::min skips a NaN, and a NaN sample must
/// make a minimum NaN, not vanish from it.
pub fn nan_min(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.min(b)
    }
}

/// The larger of two values, NaN when either is (see [`nan_min`]).
pub fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

pub(super) fn final_measures(
    req: &Request,
    plan: &Plan,
    marks: &[Mark],
    trace: &[(f64, Vec<f64>)],
    t0: f64,
    r: &crate::structure::Reduced,
    p: &Prepared,
) -> Vec<MeasureValue> {
    let _ = r;
    let (Some(first), Some(last)) = (marks.first(), marks.last()) else {
        return Vec::new();
    };
    let default_periods = req.periodic.map(|x| x.periods).unwrap_or(1);
    req.measures
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let window: Option<(&Mark, &Mark)> = match &m.window {
                Window::Time { from, to } => {
                    let at = |x: f64| {
                        marks
                            .iter()
                            .min_by(|a, b| (a.t - x).abs().total_cmp(&(b.t - x).abs()))
                    };
                    // A window that reaches past the end of the run (or starts before it) never
                    // completed: its value is unknown, not the value over what was run.
                    let slack = 1e-9 * (1.0 + last.t.abs());
                    let inside = *from >= first.t - slack && to.is_none_or(|x| x <= last.t + slack);
                    match (at(*from), to.map(at).unwrap_or(Some(last))) {
                        (Some(a), Some(b)) if b.t > a.t && inside => Some((a, b)),
                        _ => None,
                    }
                }
                Window::Periods { n, .. } => {
                    plan.angle[i].and_then(|a| last_revolutions(marks, a, *n))
                }
                Window::Default => match (req.periodic.is_some(), plan.periodic_angle) {
                    (true, Some(a)) => last_revolutions(marks, a, default_periods),
                    _ => Some((first, last)),
                },
            };
            let complete = window.is_some();
            let (value, from, to) = match window {
                Some((a, b)) => (
                    value_between(
                        m,
                        plan,
                        i,
                        a,
                        b,
                        trace,
                        plan.angle[i].or(plan.periodic_angle).unwrap_or(0),
                    ),
                    a.t,
                    b.t,
                ),
                None => (f64::NAN, t0, last.t),
            };
            let unit = match m.stat {
                Stat::Frequency => "Hz".to_string(),
                _ => crate::output::unit_of(m.dim),
            };
            let _ = p;
            MeasureValue {
                name: m.name.clone(),
                stat: m.stat,
                value,
                unit,
                from,
                to,
                complete,
            }
        })
        .collect()
}

/// A warning for each measure whose window completed but whose value is not a finite number
/// (the quantity itself was NaN or infinite somewhere in the window), and for each time window
/// the run did not cover. (A periodic run that did not settle says so on its own.)
pub(super) fn nonfinite_warnings(
    measures: &[MeasureValue],
    req: &Request,
    end: f64,
) -> Vec<String> {
    let incomplete = measures.iter().zip(req.measures).filter_map(|(m, decl)| {
        match decl.window {
            Window::Time { from, to } if !m.complete => Some(format!(
                "measure `{}` has no value: its window t = {} .. {} s is not inside the run (t = {} .. {} s)",
                m.name,
                from,
                to.map_or("end".to_string(), |x| x.to_string()),
                m.from,
                end
            )),
            _ => None,
        }
    });
    let nonfinite = measures
        .iter()
        .filter(|m| m.complete && !m.value.is_finite())
        .map(|m| {
            format!(
                "measure `{}` is {} over t = {} .. {} s: the quantity it takes the {} of was not a finite number there",
                m.name,
                crate::output::nonfinite_name(m.value),
                m.from,
                m.to,
                m.stat.name().replace('_', "-")
            )
        });
    incomplete.chain(nonfinite).collect()
}

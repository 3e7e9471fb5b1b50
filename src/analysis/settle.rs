//! Settling: when a periodic run's measures have stopped changing, the fallback of the
//! shooting method ([`super::shooting`]) and what a run without shooting uses.
//!
//! Contract: pure functions of the per-revolution history of the measures (one row per
//! revolution, one column per measure); no I/O, no solver.

use crate::validate::{Measure, Periodic, Stat};

/// Settled: over the last `periods` revolutions each mean, RMS and frequency changed by less
/// than `rtol` of its size from one revolution to the next (its size: the largest magnitude it
/// has had, so that a measure near zero is judged against its own scale), and the change still
/// to come is below `rtol` too. A transient that contracts by a factor mu per period
/// (mu = d_(k+1)/d_k from the last changes, when they fall steadily) has mu*d/(1 - mu) left
/// after a change d: a slow transient (mu near 1) changes little per period long before it has
/// settled. Minima, maxima and final values are sampled every `step`, not located exactly, so
/// they do not take part.
pub fn is_settled(history: &[Vec<f64>], per: &Periodic, measures: &[Measure]) -> bool {
    let n = per.periods;
    if history.len() < n + 1 {
        return false;
    }
    let recent = &history[history.len() - n - 1..];
    settling_columns(recent, measures).all(|j| {
        let scale = measure_scale(history, j);
        let small = recent.windows(2).all(|w| {
            let (a, b) = (w[0][j], w[1][j]);
            a.is_finite() && b.is_finite() && (a - b).abs() <= per.rtol * scale
        });
        small && still_to_come(recent, j) <= per.rtol * scale
    })
}

/// The columns of `history` that take part in the settling test.
fn settling_columns<'a>(
    recent: &'a [Vec<f64>],
    measures: &'a [Measure],
) -> impl Iterator<Item = usize> + 'a {
    let width = recent.first().map_or(0, Vec::len);
    (0..width).filter(|&j| {
        measures[j].settles && matches!(measures[j].stat, Stat::Mean | Stat::Rms | Stat::Frequency)
    })
}

fn measure_scale(history: &[Vec<f64>], j: usize) -> f64 {
    history
        .iter()
        .map(|h| h[j].abs())
        .filter(|x| x.is_finite())
        .fold(0.0f64, f64::max)
        .max(f64::MIN_POSITIVE)
}

/// The change of column `j` still to come, extrapolated from the last changes when they fall
/// steadily (a geometric contraction); 0 when they do not (noise, not a transient).
fn still_to_come(recent: &[Vec<f64>], j: usize) -> f64 {
    let d: Vec<f64> = recent
        .windows(2)
        .map(|w| (w[1][j] - w[0][j]).abs())
        .collect();
    let falling = d.len() >= 2 && d.windows(2).all(|w| w[1] < w[0]);
    match (falling, d.last(), d.len().checked_sub(2).map(|k| d[k])) {
        (true, Some(&last), Some(prev)) if prev > 0.0 => {
            let mu = (last / prev).min(0.999);
            mu * last / (1.0 - mu)
        }
        _ => 0.0,
    }
}

/// The largest change still to come over the settling measures, relative to their sizes.
pub fn settling_error(history: &[Vec<f64>], per: &Periodic, measures: &[Measure]) -> Option<f64> {
    let n = per.periods;
    if history.len() < n.max(2) + 1 {
        return None;
    }
    let recent = &history[history.len() - n.max(2) - 1..];
    settling_columns(recent, measures)
        .map(|j| {
            let last = recent.len() - 1;
            let d = (recent[last][j] - recent[last - 1][j]).abs();
            (d + still_to_come(recent, j)) / measure_scale(history, j)
        })
        .reduce(f64::max)
}

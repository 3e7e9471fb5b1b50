//! Sweeps: an analysis (a transient or a target) over a grid of parameter values and variants.
//!
//! Contract: rows come in grid order (variants outermost, then the parameters in the order
//! declared, the last varying fastest), whatever the number of threads: a chain of points is
//! evaluated in order, each warm-started from its neighbours under continuation (the parabola
//! through the last three cycles and answers), and chains run in parallel. A study's points and
//! chains for one part of it (`Shard`) are the whole study's, so parts run apart add up to it.
//! Points continued from a neighbour are checked from rest where a measure jumps, at the middle
//! and at the end of each chain.

use super::transient::{self, MeasureValue};
use super::{
    analysis_named, evaluate_at_accuracy, evaluate_from, parameter_dims, run_target_from,
    run_target_on, with_set, Hint, TargetResult,
};
use crate::validate::{Analysis, SweepSpec, TargetSpec};
use rayon::prelude::*;

/// One row of a sweep: a variant, the parameter values, and the measures (plus the target's
/// solution when the sweep runs a target).
#[derive(Clone, Debug, serde::Serialize)]
pub struct SweepRow {
    pub variant: Option<String>,
    pub parameters: Vec<(String, f64)>,
    pub target: Option<TargetResult>,
    pub measures: Vec<MeasureValue>,
    pub problem: Option<String>,
    /// What the reader must know about this row's numbers.
    pub warnings: Vec<String>,
    /// The measures a start from rest gives, when they differ from the continued ones (two
    /// periodic solutions coexist at this point).
    pub from_rest: Option<Vec<MeasureValue>>,
}

/// The measures a study's table shows: the study's `measures`, or else every measure its rows
/// computed, in the order first met.
pub fn reported_measures(spec: &SweepSpec, rows: &[SweepRow]) -> Vec<String> {
    if !spec.measures.is_empty() {
        return spec.measures.clone();
    }
    let mut names: Vec<String> = Vec::new();
    for m in rows.iter().flat_map(|r| &r.measures) {
        if !names.contains(&m.name) {
            names.push(m.name.clone());
        }
    }
    names
}

/// One cell of a study's table and its unit: the value a target found (the column named after
/// its parameter, `target_param`; its unit is the parameter's) or a measure.
pub fn row_value(r: &SweepRow, name: &str, target_param: Option<&str>) -> Option<(f64, String)> {
    if Some(name) == target_param {
        return r.target.as_ref().map(|t| (t.value, String::new()));
    }
    r.measures
        .iter()
        .find(|m| m.name == name)
        .map(|m| (m.value, m.unit.clone()))
}

/// A point of a sweep's grid: a variant and a value for each swept parameter.
pub type GridPoint = (Option<String>, Vec<(String, f64)>);

/// The grid of a sweep, in order: variants outermost, the last parameter fastest.
pub fn grid(spec: &SweepSpec) -> Vec<GridPoint> {
    let mut points: Vec<Vec<(String, f64)>> = vec![Vec::new()];
    for (name, values) in &spec.parameters {
        let mut next = Vec::new();
        for pt in &points {
            for v in values {
                let mut q = pt.clone();
                q.push((name.clone(), *v));
                next.push(q);
            }
        }
        points = next;
    }
    spec.variants
        .iter()
        .flat_map(|v| points.iter().map(move |p| (v.clone(), p.clone())))
        .collect()
}

/// Which part of a study to run: part `index` (counted from 1) of `count`
/// (`bondsim run --shard 3/10`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// Reads `I/N` (1 <= I <= N).
    pub fn parse(text: &str) -> Result<Shard, String> {
        let bad = || {
            format!("--shard {text}: expected I/N, part I of N counted from 1, such as --shard 1/4 ... --shard 4/4")
        };
        let (i, n) = text.split_once('/').ok_or_else(bad)?;
        let (index, count) = (
            i.trim().parse::<usize>().map_err(|_| bad())?,
            n.trim().parse::<usize>().map_err(|_| bad())?,
        );
        if count == 0 || index == 0 || index > count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }

    /// This part's share of `n` items: contiguous, in order, the parts together all of them,
    /// their sizes within one of each other.
    pub fn range(self, n: usize) -> std::ops::Range<usize> {
        let at = |k: usize| ((k as u128 * n as u128) / self.count as u128) as usize;
        at(self.index - 1)..at(self.index)
    }
}

/// The points a study runs, in table order, and its chains (runs made in order, each from its
/// predecessor's final state when the study warm-starts), as indices into the points.
///
/// A sweep's points are its grid, its chains the points that differ only in the last
/// parameter; a Monte Carlo study's points are its samples for each variant (the same samples
/// for every variant), each its own chain. A shard takes a contiguous part of the chains, so
/// every point of it is computed as in the whole study; only its points are drawn.
pub fn study_points(spec: &SweepSpec, shard: Option<Shard>) -> (Vec<GridPoint>, Vec<Vec<usize>>) {
    if let Some(mc) = &spec.monte_carlo {
        let total = spec.variants.len() * mc.samples;
        let range = shard.map_or(0..total, |s| s.range(total));
        let points: Vec<GridPoint> = range
            .map(|k| {
                (
                    spec.variants[k / mc.samples].clone(),
                    crate::analysis::montecarlo::sample(mc, k % mc.samples),
                )
            })
            .collect();
        let chains = (0..points.len()).map(|i| vec![i]).collect();
        return (points, chains);
    }
    let points = grid(spec);
    let mut chains: Vec<Vec<usize>> = Vec::new();
    for (i, (v, params)) in points.iter().enumerate() {
        let key = |j: usize| {
            let (vj, pj) = &points[j];
            (vj.clone(), pj[..pj.len().saturating_sub(1)].to_vec())
        };
        match chains.last_mut() {
            Some(c)
                if key(c[0]) == (v.clone(), params[..params.len().saturating_sub(1)].to_vec()) =>
            {
                c.push(i)
            }
            _ => chains.push(vec![i]),
        }
    }
    let Some(shard) = shard else {
        return (points, chains);
    };
    let mine = &chains[shard.range(chains.len())];
    let (Some(first), Some(last)) = (mine.first(), mine.last()) else {
        return (Vec::new(), Vec::new());
    };
    let (p0, p1) = (first[0], last[last.len() - 1] + 1);
    let local: Vec<Vec<usize>> = mine
        .iter()
        .map(|c| c.iter().map(|i| i - p0).collect())
        .collect();
    (points[p0..p1].to_vec(), local)
}

/// How many points a study has in all (every shard's together).
pub fn study_size(spec: &SweepSpec) -> usize {
    match &spec.monte_carlo {
        Some(mc) => spec.variants.len() * mc.samples,
        None => grid(spec).len(),
    }
}

/// Runs a sweep over `inner` (a transient or a target of the same model) on all cores.
///
/// Points that differ only in the last (fastest) parameter form a chain, run in order; chains
/// run in parallel. Over a periodic analysis (or with `"continuation": true`) each point is
/// warm-started from its predecessor's solution; over a plain transient every point starts from
/// the model's initial values, so that it equals `bondsim run` with the same parameters. The
/// chains do not depend on the number of threads, so neither do the results. A Monte Carlo
/// study runs the same way, each sample from the model's start values.
pub fn run_sweep<'a>(
    source: impl Into<crate::ModelText<'a>>,
    sets: &[(String, String)],
    spec: &SweepSpec,
    inner: &Analysis,
    progress: &(dyn Fn() + Sync),
) -> Vec<SweepRow> {
    run_sweep_shard(source, sets, spec, inner, None, progress)
}

/// [`run_sweep`] of one shard's points only (all of them for None): its rows are exactly those
/// rows of the whole study's table.
pub fn run_sweep_shard<'a>(
    source: impl Into<crate::ModelText<'a>>,
    sets: &[(String, String)],
    spec: &SweepSpec,
    inner: &Analysis,
    shard: Option<Shard>,
    progress: &(dyn Fn() + Sync),
) -> Vec<SweepRow> {
    // Every point compiles the model: the file is read once.
    crate::read_once(source.into(), |source| {
        sweep_points(source, sets, spec, inner, shard, progress)
    })
}

fn sweep_points(
    source: crate::ModelText<'_>,
    sets: &[(String, String)],
    spec: &SweepSpec,
    inner: &Analysis,
    shard: Option<Shard>,
    progress: &(dyn Fn() + Sync),
) -> Vec<SweepRow> {
    let (points, chains) = study_points(spec, shard);
    let dims = parameter_dims(source, None, sets);
    // Whether a point starts from its predecessor's final state: the transient that each point
    // finally runs decides (see `validate::warm_starts`).
    let transient_name = inner.target.as_ref().map_or(&inner.name, |t| &t.analysis);
    let warm_ok = analysis_named(source, None, sets, transient_name)
        .is_some_and(|a| crate::validate::warm_starts(spec.continuation, &a));
    // The measures the table shows, and the one a target solves for.
    // Every point computes all the measures of its analysis, as `bondsim run` does: a measure
    // fewer is an integrated state fewer, which changes the steps and so the last digits.
    let needed: Option<Vec<String>> = None;
    let mut rows: Vec<(usize, SweepRow)> = chains
        .par_iter()
        .flat_map_iter(|chain| {
            let mut out = Vec::new();
            let mut previous: Option<Hint> = None;
            // The chain's answers of a target, with their points' parameters.
            let mut answers: Vec<(&[(String, f64)], f64)> = Vec::new();
            // The slope of each answer's measure in its parameter, at the answer.
            let mut slopes: Vec<(&[(String, f64)], f64)> = Vec::new();
            // The chain's last three cycles, with their points' parameters.
            let mut cycles: Vec<(&[(String, f64)], transient::WarmStart)> = Vec::new();
            for &i in chain {
                let (variant, params) = &points[i];
                let mut s: Vec<(String, String)> = sets.to_vec();
                for (name, v) in params {
                    s = with_set(&s, &dims, name, *v);
                }
                let row = match &inner.target {
                    Some(t) => {
                        // The target's own settings may depend on the swept parameters
                        // (`"value": "f_drive"`): read them from the model as set for this point.
                        let base = crate::validate_source(source, variant.as_deref(), &s);
                        let here = base
                            .as_ref()
                            .and_then(|m| {
                                m.analyses
                                    .iter()
                                    .find(|a| a.name == inner.name)
                                    .and_then(|a| a.target.clone())
                            })
                            .unwrap_or_else(|| t.clone());
                        // The neighbour's answer is always a good first guess for the
                        // parameter; its final state is a start only under continuation.
                        // The measure's slope moves along the chain too: the line through the
                        // last two carries it (on `sweep_frequency` the slope changes 0.4 % a
                        // point, which a second run's guess missed the goal by).
                        let slope = {
                            let points: Vec<&[(String, f64)]> =
                                slopes.iter().map(|s| s.0).collect();
                            weights(&points, params, 2).map(|w| {
                                let last = &slopes[slopes.len() - w.len()..];
                                w.iter().zip(last).map(|(w, (_, s))| w * s).sum::<f64>()
                            })
                        };
                        let hint = previous.take().map(|h| Hint {
                            value: extrapolated(&answers, params).unwrap_or(h.value),
                            slope: slope.filter(|s| s.is_finite() && *s != 0.0).or(h.slope),
                            state: if warm_ok {
                                predicted(&cycles, params).unwrap_or(h.state)
                            } else {
                                Default::default()
                            },
                            ..h
                        });
                        let tr = run_target_on(
                            source,
                            &s,
                            &here,
                            variant.as_deref(),
                            hint,
                            needed.as_deref(),
                            base.as_ref(),
                        );
                        if tr.converged {
                            let slope = tr.iterations.len().checked_sub(2).and_then(|k| {
                                let (a, b) = (&tr.iterations[k], &tr.iterations[k + 1]);
                                let d = (b.measure - a.measure) / (b.parameter - a.parameter);
                                d.is_finite().then_some(d)
                            });
                            previous = Some(Hint {
                                value: tr.value,
                                state: tr.final_state.clone(),
                                slope,
                                state_slope: tr.state_slope.clone(),
                            });
                            answers.push((&params[..], tr.value));
                            if let Some(d) = slope {
                                slopes.push((&params[..], d));
                            }
                            keep_last_three(&mut cycles, (&params[..], tr.final_state.clone()));
                        } else {
                            answers.clear();
                            slopes.clear();
                            cycles.clear();
                        }
                        SweepRow {
                            variant: variant.clone(),
                            parameters: params.clone(),
                            measures: tr.measures.clone(),
                            problem: tr.problem.clone(),
                            warnings: tr.warnings.clone(),
                            from_rest: None,
                            target: Some(tr),
                        }
                    }
                    None => {
                        let warm = previous
                            .take()
                            .map(|p| predicted(&cycles, params).unwrap_or(p.state))
                            .filter(|_| warm_ok);
                        match evaluate_from(
                            source,
                            variant.as_deref(),
                            &s,
                            &inner.name,
                            warm.as_ref(),
                            needed.as_deref(),
                        ) {
                            Ok(o) => {
                                previous = Some(Hint {
                                    state: o.warm_start(),
                                    ..Hint::default()
                                });
                                keep_last_three(&mut cycles, (&params[..], o.warm_start()));
                                SweepRow {
                                    variant: variant.clone(),
                                    parameters: params.clone(),
                                    target: None,
                                    measures: o.measures,
                                    problem: None,
                                    warnings: o.warnings,
                                    from_rest: None,
                                }
                            }
                            Err(e) => {
                                cycles.clear();
                                SweepRow {
                                    variant: variant.clone(),
                                    parameters: params.clone(),
                                    target: None,
                                    measures: Vec::new(),
                                    problem: Some(e),
                                    warnings: Vec::new(),
                                    from_rest: None,
                                }
                            }
                        }
                    }
                };
                progress();
                out.push((i, row));
            }
            out
        })
        .collect();
    rows.sort_by_key(|r| r.0);
    let mut rows: Vec<SweepRow> = rows.into_iter().map(|r| r.1).collect();
    if warm_ok {
        let spread = analysis_named(source, None, sets, transient_name)
            .and_then(|a| a.periodic.map(|p| p.rtol))
            .map_or(1e-3, |rtol| (100.0 * rtol).max(1e-4));
        check_from_rest(
            source,
            sets,
            &dims,
            &points,
            &chains,
            &mut rows,
            inner,
            needed.as_deref(),
            spread,
        );
    }
    rows
}

/// A target's first guess at the next point of a chain: the parabola through the last three
/// answers, or the line through the last two ([`weights`]). On the clipper's `sweep_frequency`
/// the line's guess missed the goal by a median 1.6e-4 of it, the parabola's by 1.1e-5 (both
/// by up to 1e-3 where the friction's regime changes). None: fewer than two answers, or no
/// such line.
fn extrapolated(answers: &[(&[(String, f64)], f64)], next: &[(String, f64)]) -> Option<f64> {
    let points: Vec<&[(String, f64)]> = answers.iter().map(|a| a.0).collect();
    let w = weights(&points, next, 3)?;
    let last = &answers[answers.len() - w.len()..];
    Some(w.iter().zip(last).map(|(w, (_, x))| w * x).sum())
}

/// The weights that carry values at a chain's last points to `next` along the one parameter
/// that changes between them (the chain's), when `next` lies no further on than twice the last
/// step: Lagrange's for the parabola through the last three points when `at_most` allows three
/// and the three lie on that line, else the line through the last two. One weight for each of
/// the last points used, oldest first. None: fewer than two points, or no such line.
fn weights(
    points: &[&[(String, f64)]],
    next: &[(String, f64)],
    at_most: usize,
) -> Option<Vec<f64>> {
    let [.., a, b] = points else {
        return None;
    };
    let ratio = extrapolation(a, b, next)?;
    let line = vec![-ratio, 1.0 + ratio];
    let [.., z, _, _] = points else {
        return Some(line);
    };
    if at_most < 3 {
        return Some(line);
    }
    // The parameter that moves, and its values at the three points and the next.
    let Some(k) = (0..b.len()).find(|&k| a.get(k).map(|p| p.1) != Some(b[k].1)) else {
        return Some(line);
    };
    let on_line = z.len() == b.len() && (0..b.len()).all(|j| j == k || z[j].1 == b[j].1);
    let (pz, pa, pb, pn) = (
        z.get(k).map_or(f64::NAN, |p| p.1),
        a[k].1,
        b[k].1,
        next[k].1,
    );
    if !on_line || pz == pa || pz == pb || !pz.is_finite() {
        return Some(line);
    }
    Some(vec![
        (pn - pa) * (pn - pb) / ((pz - pa) * (pz - pb)),
        (pn - pz) * (pn - pb) / ((pa - pz) * (pa - pb)),
        (pn - pz) * (pn - pa) / ((pb - pz) * (pb - pa)),
    ])
}

/// How far on the line from point `a` through point `b` the point `next` lies, in units of
/// their distance, along the one parameter that changes between them; None when another
/// changes too, or `next` lies further on than twice their distance.
fn extrapolation(a: &[(String, f64)], b: &[(String, f64)], next: &[(String, f64)]) -> Option<f64> {
    let k = (0..b.len()).find(|&k| a.get(k).map(|p| p.1) != Some(b[k].1))?;
    let (pa, pb, pn) = (a.get(k)?.1, b[k].1, next.get(k)?.1);
    let same_elsewhere = (0..b.len()).all(|j| j == k || next.get(j).map(|p| p.1) == Some(b[j].1));
    let ratio = (pn - pb) / (pb - pa);
    (same_elsewhere && ratio.is_finite() && ratio.abs() <= 2.0).then_some(ratio)
}

/// The next point's start on a chain of periodic points: the last cycle's state with its
/// Newton unknowns (the states shooting solves for) moved to the next point along the chain's
/// last cycles, as [`extrapolated`] moves a target's answer (the parabola through three, or the
/// line through two), and the last cycle's return map. The other states (the periodic angle on
/// its section) stay the last cycle's. On the clipper's sweeps the line took the first shot's
/// residual at a new point from 7e-2 to 8e-2 of the states' sizes to 1e-4 to 2e-3, and the
/// shots from 661 to 374.
/// None: fewer than two cycles, no such line, or cycles without comparable return maps.
fn predicted(
    cycles: &[(&[(String, f64)], transient::WarmStart)],
    next: &[(String, f64)],
) -> Option<transient::WarmStart> {
    // The parabola through three comparable cycles, else the line through the last two.
    [3, 2]
        .into_iter()
        .find_map(|at_most| predicted_from(cycles, next, at_most))
}

fn predicted_from(
    cycles: &[(&[(String, f64)], transient::WarmStart)],
    next: &[(String, f64)],
    at_most: usize,
) -> Option<transient::WarmStart> {
    let points: Vec<&[(String, f64)]> = cycles.iter().map(|c| c.0).collect();
    let w = weights(&points, next, at_most)?;
    let used = &cycles[cycles.len() - w.len()..];
    let (_, last) = used.last()?;
    let map = last.return_map.as_ref()?;
    for (_, c) in used {
        let m = c.return_map.as_ref()?;
        if m.unknowns != map.unknowns || c.state.len() != last.state.len() {
            return None;
        }
    }
    let mut state = last.state.clone();
    for &i in &map.unknowns {
        let mut v = 0.0;
        for (w, (_, c)) in w.iter().zip(used) {
            v += w * c.state.get(i)?;
        }
        if !v.is_finite() {
            return None;
        }
        *state.get_mut(i)? = v;
    }
    Some(transient::WarmStart {
        state,
        return_map: last.return_map.clone(),
    })
}

/// Keeps the last three of a chain's cycles.
fn keep_last_three<T>(list: &mut Vec<T>, item: T) {
    if list.len() == 3 {
        list.remove(0);
    }
    list.push(item);
}

/// The points of each warm-started chain that are run again from the model's start values:
/// every point where a measure jumps (a change more than five times the chain's median
/// change, and more than 1e-3), the middle one and the last (each check is a whole run, or a
/// whole target, from rest: the sample is kept small). The first point of a chain
/// started from rest already.
fn points_to_check(chain: &[usize], rows: &[SweepRow]) -> Vec<usize> {
    let value = |i: usize, k: usize| rows[i].measures.get(k).map(|m| m.value);
    let width = chain.first().map_or(0, |&i| rows[i].measures.len());
    let change = |a: usize, b: usize| {
        (0..width)
            .filter_map(|k| match (value(a, k), value(b, k)) {
                (Some(x), Some(y)) if x.is_finite() && y.is_finite() => {
                    Some((x - y).abs() / x.abs().max(y.abs()).max(f64::MIN_POSITIVE))
                }
                _ => None,
            })
            .fold(0.0, f64::max)
    };
    let changes: Vec<f64> = chain.windows(2).map(|w| change(w[0], w[1])).collect();
    let mut sorted = changes.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted.get(sorted.len() / 2).copied().unwrap_or(0.0);
    let mut out: Vec<usize> = Vec::new();
    for (k, &i) in chain.iter().enumerate().skip(1) {
        let jumped = changes[k - 1] > 5.0 * median && changes[k - 1] > 1e-3;
        if jumped || k == chain.len() / 2 || k == chain.len() - 1 {
            out.push(i);
        }
    }
    out
}

/// Runs some warm-started points of a periodic sweep again from the model's start values, and
/// flags each whose answer differs by more than `spread` (relative, in any measure or the
/// target's value): two periodic solutions coexist there (or the continued one was reached by
/// a jump), and the table's value is the one continuation found. Both are kept.
#[allow(clippy::too_many_arguments)]
fn check_from_rest(
    source: crate::ModelText<'_>,
    sets: &[(String, String)],
    dims: &[(String, Option<crate::units::Dim>)],
    points: &[GridPoint],
    chains: &[Vec<usize>],
    rows: &mut [SweepRow],
    inner: &Analysis,
    needed: Option<&[String]>,
    spread: f64,
) {
    let picked: Vec<usize> = chains
        .iter()
        .flat_map(|c| points_to_check(c, rows))
        .filter(|&i| rows[i].problem.is_none())
        .collect();
    // Per point checked: the target's value (a target sweep) and the measures, from rest.
    type FromRest = Option<(Option<f64>, Vec<MeasureValue>)>;
    let differs = |a: f64, b: f64| {
        a.is_finite() && b.is_finite() && (a - b).abs() > spread * a.abs().max(b.abs())
    };
    let continued: &[SweepRow] = rows;
    let cold: Vec<(usize, FromRest)> = picked
        .par_iter()
        .map(|&i| {
            let (variant, params) = &points[i];
            let mut s: Vec<(String, String)> = sets.to_vec();
            for (name, v) in params {
                s = with_set(&s, dims, name, *v);
            }
            let answer = match &inner.target {
                Some(t) => {
                    let here = analysis_named(source, variant.as_deref(), &s, &inner.name)
                        .and_then(|a| a.target)
                        .unwrap_or_else(|| t.clone());
                    // One run from rest at the continued answer first: when it reaches the
                    // same cycle, so would the target from rest (the same cycle meets the goal
                    // at the same value), and its few runs are spared.
                    if let Some(tr) = &continued[i].target {
                        let at = with_set(&s, dims, &tr.parameter, tr.value);
                        // From rest, with the continued cycle's return map as Newton's first
                        // Jacobian (renewed if the cycle rest reaches is another).
                        let jacobian = transient::WarmStart {
                            state: Vec::new(),
                            return_map: tr.final_state.return_map.clone(),
                        };
                        // Its measures are compared at `spread`: asked to a tenth of that.
                        let here_from_rest = evaluate_at_accuracy(
                            source,
                            variant.as_deref(),
                            &at,
                            &here.analysis,
                            Some(&jacobian),
                            needed,
                            0.1 * spread,
                        );
                        if let Ok(o) = here_from_rest {
                            let same = o.measures.iter().all(|m| {
                                continued[i]
                                    .measures
                                    .iter()
                                    .find(|x| x.name == m.name)
                                    .is_none_or(|c| !differs(c.value, m.value))
                            });
                            if same {
                                return (i, None);
                            }
                        }
                    }
                    let cold = TargetSpec {
                        continuation: Some(false),
                        ..here
                    };
                    let tr = run_target_from(source, &s, &cold, variant.as_deref(), None, needed);
                    tr.converged.then_some((Some(tr.value), tr.measures))
                }
                None => evaluate_at_accuracy(
                    source,
                    variant.as_deref(),
                    &s,
                    &inner.name,
                    None,
                    needed,
                    0.1 * spread,
                )
                .ok()
                .map(|o| (None, o.measures)),
            };
            (i, answer)
        })
        .collect();
    for (i, answer) in cold {
        let Some((value, measures)) = answer else {
            continue;
        };
        let row = &mut rows[i];
        let mut parts = Vec::new();
        if let (Some(v), Some(t)) = (value, &row.target) {
            if differs(v, t.value) {
                parts.push(format!(
                    "{} = {} (continued) or {} (from rest)",
                    t.parameter, t.value, v
                ));
            }
        }
        for m in &measures {
            if let Some(c) = row.measures.iter().find(|x| x.name == m.name) {
                if differs(c.value, m.value) {
                    parts.push(format!(
                        "{} = {} (continued) or {} (from rest)",
                        m.name, c.value, m.value
                    ));
                }
            }
        }
        if !parts.is_empty() {
            row.warnings.push(format!(
                "two periodic solutions: continuing from the neighbouring point and starting from rest reach different cycles: {}; the table shows the continued one",
                parts.join(", ")
            ));
            row.from_rest = Some(measures);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{extrapolated, predicted, weights};
    use crate::analysis::shooting::ReturnMap;
    use crate::analysis::transient::WarmStart;
    use std::sync::Arc;

    fn point(values: &[f64]) -> Vec<(String, f64)> {
        ["a", "b"]
            .iter()
            .zip(values)
            .map(|(n, v)| (n.to_string(), *v))
            .collect()
    }

    #[test]
    fn a_targets_first_guess_follows_the_line_through_the_chains_last_two_answers() {
        let (p1, p2) = (point(&[1.0, 0.1]), point(&[1.0, 0.2]));
        let answers = [(&p1[..], 5.0), (&p2[..], 5.5)];
        // Uneven steps along the changing parameter scale the line.
        assert_eq!(extrapolated(&answers, &point(&[1.0, 0.4])), Some(6.5));
        // Fewer than two answers, a step more than twice theirs, or another parameter changed.
        assert_eq!(extrapolated(&answers[1..], &point(&[1.0, 0.3])), None);
        assert_eq!(extrapolated(&answers, &point(&[1.0, 0.6])), None);
        assert_eq!(extrapolated(&answers, &point(&[2.0, 0.3])), None);
    }

    /// Three answers on the chain's line: the parabola through them, which carries a quadratic
    /// answer exactly (x = p^2 here), at any spacing; three not on one line fall back to the
    /// line through the last two.
    #[test]
    fn a_targets_first_guess_follows_the_parabola_through_the_chains_last_three_answers() {
        let (p0, p1, p2) = (point(&[1.0, 1.0]), point(&[1.0, 2.0]), point(&[1.0, 4.0]));
        let answers = [(&p0[..], 1.0), (&p1[..], 4.0), (&p2[..], 16.0)];
        let x = extrapolated(&answers, &point(&[1.0, 5.0])).expect("a parabola");
        assert!((x - 25.0).abs() < 1e-12, "{x}");
        // The line through the last two alone would say 22.
        assert_eq!(extrapolated(&answers[1..], &point(&[1.0, 5.0])), Some(22.0));
        let off = point(&[3.0, 1.0]);
        let bent = [(&off[..], 1.0), (&p1[..], 4.0), (&p2[..], 16.0)];
        assert_eq!(extrapolated(&bent, &point(&[1.0, 5.0])), Some(22.0));
        // Two weights when at most two are asked for, summing to one either way.
        let pts = [&p0[..], &p1[..], &p2[..]];
        let two = weights(&pts, &point(&[1.0, 5.0]), 2).expect("a line");
        let three = weights(&pts, &point(&[1.0, 5.0]), 3).expect("a parabola");
        assert_eq!(two.len(), 2);
        assert_eq!(three.len(), 3);
        assert!((two.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!((three.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_chains_next_start_moves_the_newton_unknowns_along_the_line_through_its_last_two_cycles() {
        let map = |unknowns: Vec<usize>| {
            Some(Arc::new(ReturnMap {
                unknowns,
                jacobian: faer::Mat::zeros(2, 2),
                period: 0.01,
                scale: vec![1.0, 1.0],
            }))
        };
        let cycle = |state: Vec<f64>| WarmStart {
            state,
            return_map: map(vec![0, 2]),
        };
        let (p1, p2) = (point(&[1.0, 0.1]), point(&[1.0, 0.2]));
        // State 1 is the section's angle, which is not a Newton unknown: it stays the last one's.
        let cycles = [
            (&p1[..], cycle(vec![1.0, 6.0, -2.0])),
            (&p2[..], cycle(vec![1.5, 12.0, -1.0])),
        ];
        let next = predicted(&cycles, &point(&[1.0, 0.4])).expect("a line through two cycles");
        assert_eq!(next.state, vec![2.5, 12.0, 1.0]);
        // Three cycles: the parabola through them (state 0 is 1 + 50 p^2 here, state 2 linear).
        let p0 = point(&[1.0, 0.0]);
        let three = [
            (&p0[..], cycle(vec![1.0, 3.0, -3.0])),
            (&p1[..], cycle(vec![1.5, 6.0, -2.0])),
            (&p2[..], cycle(vec![3.0, 12.0, -1.0])),
        ];
        let next = predicted(&three, &point(&[1.0, 0.3])).expect("a parabola through three");
        assert!((next.state[0] - 5.5).abs() < 1e-12 && (next.state[2] - 0.0).abs() < 1e-12);
        assert_eq!(next.state[1], 12.0);
        // The oldest of three not comparable (another return map): the line through the two.
        let mixed = [
            (
                &p0[..],
                WarmStart {
                    state: vec![1.0, 3.0, -3.0],
                    return_map: map(vec![0]),
                },
            ),
            (&p1[..], cycle(vec![1.5, 6.0, -2.0])),
            (&p2[..], cycle(vec![3.0, 12.0, -1.0])),
        ];
        let next = predicted(&mixed, &point(&[1.0, 0.3])).expect("the line through two");
        let want = [4.5, 12.0, 0.0];
        assert!(
            next.state
                .iter()
                .zip(want)
                .all(|(a, b)| (a - b).abs() < 1e-12),
            "{:?}",
            next.state
        );
        assert!(next.return_map.is_some());
        // One cycle, another parameter changed, or return maps over different unknowns: none.
        assert!(predicted(&cycles[1..], &point(&[1.0, 0.3])).is_none());
        assert!(predicted(&cycles, &point(&[2.0, 0.3])).is_none());
        let other = [
            (&p1[..], cycle(vec![1.0, 6.0, -2.0])),
            (
                &p2[..],
                WarmStart {
                    state: vec![1.5, 12.0, -1.0],
                    return_map: map(vec![0]),
                },
            ),
        ];
        assert!(predicted(&other, &point(&[1.0, 0.3])).is_none());
    }
}

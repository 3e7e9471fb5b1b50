//! Periodic steady state by shooting: Newton on the return map of the periodic angle.
//!
//! Contract: [`run`] answers every `periodic` analysis. When the return map is well defined
//! (the periodic angle is a state of a system that does not depend on time, like a motor
//! turning a crank; or a function of time alone, like a drive's phase `2*pi*f*t`) it finds the
//! cycle by Newton on the return map of the section "angle = 2*pi*k": the unknowns are the
//! other states at the section; the Jacobian comes from finite differences, one revolution per
//! state, and is kept while the residual falls fast (the chord method); the start is the state
//! after a short run-in from the start point (or from the warm start a sweep gives). The
//! reported run is then `periods` revolutions from the cycle found, so every measure is taken
//! on the cycle itself. It reports the cycle's Floquet multipliers (the eigenvalues of the
//! return map's Jacobian), the distance to the cycle that the last Newton step estimates, and
//! every revolution integrated. Where shooting does not apply, or Newton fails, the answer is
//! the settling run of [`transient::run_request`], and [`Settle::note`] says why. Never panics
//! on a model that `prepare` accepted.

use super::transient::{self, Outcome, Request, Settings, Settle};
use super::Prepared;
use crate::equations::symbolic as sym;
use crate::equations::tape::Slot;
use crate::expr::Expr;
use faer::linalg::solvers::Solve;

/// At most this many Newton iterations (each one revolution, plus a Jacobian when it is
/// renewed).
const MAX_NEWTON: usize = 15;

/// Newton starts once one revolution changes no state by more than this fraction of its size.
const FAR: f64 = 1e-2;

/// At most this many revolutions of run-in beyond the first ones, to come within [`FAR`].
const MAX_EXTRA_RUN_IN: usize = 50;

/// Shooting with finite differences costs a revolution per state: beyond this many states the
/// settling run is used.
const MAX_SHOOTING_STATES: usize = 40;

/// How the section is crossed: by a state angle of an autonomous system, or by time.
#[derive(Clone, Copy, Debug)]
enum Section {
    /// The angle is state `i` of IDA's `y`; it is left out of the Newton unknowns.
    State(usize),
    /// The angle is a function of time alone: every state is an unknown, and each shot starts
    /// at the same section time.
    Time,
}

/// The return map's Jacobian `J = dP/dz - I` at a cycle, over the states `unknowns` (IDA's
/// indices): kept in a run's outcome so that a neighbouring run of a study starts Newton with
/// it instead of finite differences, a revolution per state.
#[derive(Debug)]
pub struct ReturnMap {
    pub unknowns: Vec<usize>,
    pub jacobian: faer::Mat<f64>,
    /// The cycle's period, and each unknown's size over it (Newton's weights).
    pub period: f64,
    pub scale: Vec<f64>,
}

/// One revolution from a state, counting it.
type ShotFn<'a> = dyn FnMut(&[f64], &mut usize) -> Result<Shot, String> + 'a;

/// What one shot gave.
struct Shot {
    outcome: Outcome,
    /// The state where the last revolution ended.
    end: Vec<f64>,
}

pub fn run(
    p: &Prepared,
    s: &Settings,
    req: &Request,
    progress: &mut dyn FnMut(f64),
) -> Result<Outcome, String> {
    let Some(per) = req.periodic else {
        return transient::run_request(p, s, req, progress);
    };
    let unknowns = match section(p, per, req) {
        Ok(sec) => sec,
        Err(why) => return settle(p, s, req, progress, why),
    };
    match shoot(p, s, req, unknowns, progress) {
        Ok(o) => Ok(o),
        Err(why) => {
            let mut o = settle(p, s, req, progress, why)?;
            // Settling's estimate extrapolates the change per revolution; on a slow transient
            // with a noisy return map it under-reported the error eightfold (the clipper's slow
            // set at periodic.rtol 1e-4: estimate 1.1e-4, error 8e-4). Only a small estimate
            // (below half the accuracy asked) is taken on trust.
            let estimate = o.settle.as_ref().and_then(|st| st.estimated_error);
            if let Some(e) = estimate.filter(|e| e.is_nan() || *e > 0.5 * per.rtol) {
                o.warnings.push(format!(
                    "shooting did not converge, and settling answered with an estimated error of {e:.1e}, which its extrapolation can under-report several times over on a slow transient: tighten `periodic.rtol` (the accuracy rule tightens the solver with it) or check with --verify"
                ));
            }
            Ok(o)
        }
    }
}

/// The settling run, with the reason shooting was not used.
fn settle(
    p: &Prepared,
    s: &Settings,
    req: &Request,
    progress: &mut dyn FnMut(f64),
    why: String,
) -> Result<Outcome, String> {
    // Landings every `step` whether or not samples are kept, as for shooting's runs.
    let req = Request {
        sample_states: true,
        ..*req
    };
    let mut o = transient::run_request(p, s, &req, progress)?;
    if let Some(st) = &mut o.settle {
        st.note = Some(why);
    }
    Ok(o)
}

fn mentions_time(e: &Expr) -> bool {
    match e {
        Expr::Time => true,
        Expr::Neg(a) => mentions_time(a),
        Expr::Bin(_, ab) => ab.iter().any(mentions_time),
        Expr::Call(_, args) => args.iter().any(mentions_time),
        Expr::Shared(s) => mentions_time(s),
        _ => false,
    }
}

/// Which section the periodic angle defines, or why shooting does not apply.
fn section(
    p: &Prepared,
    per: &crate::validate::Periodic,
    req: &Request,
) -> Result<(Section, Vec<usize>), String> {
    let r = &p.reduced;
    let n_model = r.y_vars.len();
    let angle = r.substitute_aliases(&p.resolve(&per.angle)?);
    let time_dependent = r.residuals.iter().any(mentions_time);
    if req
        .measures
        .iter()
        .any(|m| matches!(m.window, crate::validate::Window::Time { .. }))
    {
        return Err(
            "a measure has a time window (`from`/`to`), which depends on the whole transient"
                .into(),
        );
    }
    let states: Vec<usize> = (0..n_model).filter(|&i| r.differential[i]).collect();
    let vars = sym::vars_of(&angle);
    let sec = match vars.as_slice() {
        [] if mentions_time(&angle) => Section::Time,
        [k] => match r.slots.get(*k) {
            Some(Slot::Y(i)) if r.differential[*i] && !mentions_time(&angle) => {
                if time_dependent {
                    return Err(format!(
                        "the model depends on time (a waveform) while the periodic angle `{}` is a state: the return map of the angle is not periodic",
                        per.angle_text
                    ));
                }
                Section::State(*i)
            }
            _ => {
                return Err(format!(
                    "the periodic angle `{}` is not a state after index reduction",
                    per.angle_text
                ))
            }
        },
        _ => {
            return Err(format!(
                "the periodic angle `{}` is not one state or a function of time alone",
                per.angle_text
            ))
        }
    };
    let unknowns: Vec<usize> = states
        .into_iter()
        .filter(|&i| !matches!(sec, Section::State(a) if a == i))
        .collect();
    if unknowns.is_empty() || unknowns.len() > MAX_SHOOTING_STATES {
        return Err(format!(
            "shooting needs between 1 and {MAX_SHOOTING_STATES} states besides the angle; this model has {}",
            unknowns.len()
        ));
    }
    Ok((sec, unknowns))
}

/// What a run of [`revolve`] is for. Only the reported run carries the measures (each one an
/// integral more under IDA's error control, which would change the steps); the run-in and the
/// reported run land every `step`, whether or not samples are kept, so that a sweep's point
/// (no samples) equals `bondsim run` (samples): each landing checks the non-smooth functions'
/// branches, and landings move the numbers at the solver's tolerance.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Role {
    RunIn,
    Shot,
    Report,
}

/// Runs `revolutions` revolutions of the periodic angle from `start` (None: the start point)
/// at time `t0`.
#[allow(clippy::too_many_arguments)]
fn revolve(
    p: &Prepared,
    s: &Settings,
    req: &Request,
    start: Option<&[f64]>,
    t0: f64,
    budget: f64,
    revolutions: usize,
    role: Role,
    progress: &mut dyn FnMut(f64),
) -> Result<Shot, String> {
    let report = role == Role::Report;
    let samples = role != Role::Shot && req.keep_samples;
    let settings = Settings {
        start: t0,
        stop: t0 + budget,
        ..s.clone()
    };
    let sub = Request {
        outputs: if samples { req.outputs } else { &[] },
        events: req.events,
        measures: if report { req.measures } else { &[] },
        periodic: req.periodic,
        keep_samples: samples,
        warm_start: start.or(req.warm_start.filter(|_| t0 == s.start)),
        warm_return_map: None,
        revolutions: Some(revolutions),
        starts_on_section: start.is_some(),
        // The run-in also measures the states' sizes, which weigh Newton's residual and steps.
        sample_states: role != Role::Shot,
        in_study: req.in_study,
    };
    let outcome = transient::run_request(p, &settings, &sub, progress)?;
    if let Some(f) = &outcome.failure {
        return Err(format!("a revolution from t = {t0:.6e} s failed: {f}"));
    }
    let done = outcome.settle.as_ref().map_or(0, |st| st.periods);
    if done < revolutions {
        return Err(format!(
            "the periodic angle completed {done} of {} in {budget:.3e} s from t = {t0:.6e} s",
            crate::output::counted(revolutions, "revolution")
        ));
    }
    let end = outcome.final_state.clone();
    Ok(Shot { outcome, end })
}

/// Each Newton unknown's size: the largest magnitude its state had over a revolution, and at
/// least `floor` (atol / rtol).
fn scale_of(state_scale: &[f64], unknowns: &[usize], floor: f64) -> Vec<f64> {
    unknowns
        .iter()
        .map(|&i| state_scale.get(i).copied().unwrap_or(0.0).max(floor))
        .collect()
}

fn weighted_max(v: &[f64], scale: &[f64]) -> f64 {
    v.iter()
        .zip(scale)
        .map(|(x, s)| (x / s).abs())
        .fold(0.0, f64::max)
}

fn shoot(
    p: &Prepared,
    s: &Settings,
    req: &Request,
    (section, unknowns): (Section, Vec<usize>),
    progress: &mut dyn FnMut(f64),
) -> Result<Outcome, String> {
    let per = req.periodic.ok_or("not periodic")?;
    let nz = unknowns.len();
    let mut integrated = 0usize;
    let mut stats = crate::solver::Stats::default();
    let mut mode_switches = 0usize;
    let mut noop = |_: f64| {};
    let floor = (s.atol / s.rtol).max(f64::MIN_POSITIVE);
    // A neighbour's cycle (a study's previous point) ended on the section of a state angle:
    // Newton starts there, with the neighbour's period and state sizes, and no run-in.
    let neighbour = req
        .warm_return_map
        .filter(|m| m.unknowns == unknowns && m.scale.len() == nz)
        .filter(|_| matches!(section, Section::State(_)) && !req.keep_samples);
    let (first, t_section, period, scale, mut x) = match (
        neighbour,
        req.warm_start
            .filter(|w| w.len() > unknowns.iter().max().copied().unwrap_or(0)),
    ) {
        (Some(m), Some(w)) => (None, s.start, m.period, m.scale.clone(), w.to_vec()),
        _ => {
            // Run-in: a few revolutions bring the state near the cycle (one from a
            // neighbour's cycle).
            let run_in = if req.warm_start.is_some() {
                1
            } else {
                per.periods.clamp(2, 5)
            };
            let first = revolve(
                p,
                s,
                req,
                None,
                s.start,
                s.stop - s.start,
                run_in,
                Role::RunIn,
                progress,
            )?;
            integrated += run_in;
            stats = stats.plus(&first.outcome.stats);
            mode_switches += first.outcome.mode_switches;
            let t_section = first.outcome.settle.as_ref().map_or(s.start, |st| st.time);
            // The last revolution's duration: a shot may take a few times as long before
            // it is cut.
            let period = first
                .outcome
                .settle
                .as_ref()
                .map(|st| (st.time - s.start) / st.periods.max(1) as f64)
                .unwrap_or(s.stop - s.start);
            let scale = scale_of(&first.outcome.state_scale, &unknowns, floor);
            let x = first.end.clone();
            (Some(first), t_section, period, scale, x)
        }
    };
    let budget = (4.0 * period).min(s.stop - s.start).max(period);
    // Every shot starts at the section time: for a time section that is the phase of the
    // drive; for a state section time does not matter.
    let mut shot = |x: &[f64], integrated: &mut usize| -> Result<Shot, String> {
        let sh = revolve(
            p,
            s,
            req,
            Some(x),
            t_section,
            budget,
            1,
            Role::Shot,
            &mut noop,
        )?;
        *integrated += 1;
        stats = stats.plus(&sh.outcome.stats);
        mode_switches += sh.outcome.mode_switches;
        Ok(sh)
    };
    let residual_of =
        |x: &[f64], end: &[f64]| -> Vec<f64> { unknowns.iter().map(|&i| end[i] - x[i]).collect() };
    let mut end = shot(&x, &mut integrated)?.end;
    let mut r = residual_of(&x, &end);
    // Far from the cycle the transient itself moves on: revolutions from where the last one
    // ended, until the residual is small. They keep every conserved quantity exactly, which
    // Newton can only recognise near the cycle (a conserved quantity that is nonlinear in the
    // states, like a Duffing spring's force minus its law, has a gradient that changes with
    // the state, so J has no exact null direction away from the cycle), and a Newton step far
    // away would move it.
    //
    // Continuing from a neighbour whose cycle conserves nothing, Newton starts at once: its
    // Jacobian knows the cycle's directions, and on the clipper's sweeps the residual of 8e-2
    // a parameter step leaves falls to 5e-3 in its first step, where two or three free
    // revolutions took it to 7e-3.
    let mut extra = 0;
    let h_rel = s.rtol.cbrt().clamp(1e-5, 1e-2);
    // A row of the Jacobian below `cut` is a conserved state (see `newton_step`), which Newton
    // leaves where the run-in put it. The differences' noise is about h_rel, and more far from
    // the cycle. A mode slower than about 50 revolutions (multiplier above 0.98) confined to
    // one state would be taken for a conserved one: docs/engine.md says so.
    let cut = (10.0 * h_rel).max(0.02);
    let newton_at_once = neighbour.is_some_and(|m| {
        conserved(&m.jacobian, &scale, cut).is_some_and(|(_, held)| held.is_empty())
    });
    while !newton_at_once && weighted_max(&r, &scale) > FAR && extra < MAX_EXTRA_RUN_IN {
        x = end;
        end = shot(&x, &mut integrated)?.end;
        r = residual_of(&x, &end);
        extra += 1;
    }
    let newton_start = x.clone();
    // A neighbour's Jacobian (a study's previous point) is Newton's first, kept as long as it
    // cuts the residual fivefold a step, as a Jacobian of this run's own would be.
    let mut jacobian: Option<faer::Mat<f64>> = req
        .warm_return_map
        .filter(|m| m.unknowns == unknowns && m.jacobian.nrows() == nz && m.jacobian.ncols() == nz)
        .map(|m| m.jacobian.clone());
    let mut neighbours = jacobian.is_some();
    let mut jacobian_at: Vec<f64> = if neighbours { x.clone() } else { Vec::new() };
    // dP/dz by forward differences, one revolution per state: J = dP/dz - I.
    let fd_jacobian = |x: &[f64],
                       end: &[f64],
                       shot: &mut ShotFn,
                       integrated: &mut usize|
     -> Result<faer::Mat<f64>, String> {
        let mut j = faer::Mat::<f64>::zeros(nz, nz);
        for (c, &i) in unknowns.iter().enumerate() {
            let h = h_rel * scale[c];
            let mut xp = x.to_vec();
            xp[i] += h;
            let ep = shot(&xp, integrated)?.end;
            for (row, &k) in unknowns.iter().enumerate() {
                j[(row, c)] = (ep[k] - end[k]) / h - if row == c { 1.0 } else { 0.0 };
            }
        }
        Ok(j)
    };
    // Newton's step is the distance to the cycle (to first order): converged when it is well
    // below the accuracy asked of the measures.
    let tol = 0.1 * per.rtol;
    let mut held_count = 0usize;
    let (end_start, r_start) = (end.clone(), r.clone());
    let mut forced: Vec<Vec<f64>> = Vec::new();
    let mut iterations = 0;
    let (x, distance, held, multipliers, at_cycle) = 'attempts: loop {
        let mut converged = None;
        let mut last_step = f64::INFINITY;
        // The Jacobian was corrected by Broyden's update after the last step.
        let mut corrected = false;
        while iterations < MAX_NEWTON {
            iterations += 1;
            let fresh = jacobian.is_none();
            if fresh {
                jacobian = Some(fd_jacobian(&x, &end, &mut shot, &mut integrated)?);
                jacobian_at = x.clone();
                neighbours = false;
            }
            let Some(j) = &jacobian else { break };
            let Some((dz, neutral)) = newton_step(j, &r, &scale, cut, &forced) else {
                return Err("the return map's Jacobian could not be decomposed".into());
            };
            held_count = neutral;
            let step = weighted_max(&dz, &scale);
            let before = weighted_max(&r, &scale);
            // Damped: halve the step until the residual falls.
            let mut lambda = 1.0;
            let mut accepted = None;
            for _ in 0..5 {
                let mut xn = x.clone();
                for (c, &i) in unknowns.iter().enumerate() {
                    xn[i] += lambda * dz[c];
                }
                if step * lambda <= tol {
                    accepted = Some((xn, None));
                    break;
                }
                let en = shot(&xn, &mut integrated)?.end;
                let rn = residual_of(&xn, &en);
                if weighted_max(&rn, &scale) < before {
                    accepted = Some((xn, Some((en, rn))));
                    break;
                }
                lambda *= 0.5;
            }
            match accepted {
                Some((xn, None)) => {
                    x = xn;
                    converged = Some(step);
                    break;
                }
                Some((xn, Some((en, rn)))) => {
                    let after = weighted_max(&rn, &scale);
                    // Every full step corrects the Jacobian along itself (Broyden's update:
                    // no revolution: on the clipper's sweeps a neighbour's Jacobian cut the
                    // residual 30 times a step, and with the update 17, 48, then 3600 times). A
                    // Jacobian that fails to cut the residual fivefold twice running, or needs
                    // a damped step, is renewed (a stale one still halving it would converge,
                    // but slowly, and make the step underestimate the distance to the cycle).
                    let poor = after > 0.2 * before || lambda < 1.0;
                    match jacobian.as_mut() {
                        Some(_) if poor && (corrected || lambda < 1.0) => jacobian = None,
                        Some(j) => {
                            broyden_update(j, &dz, &r, &rn, &scale);
                            corrected = poor;
                        }
                        None => {}
                    }
                    x = xn;
                    end = en;
                    r = rn;
                }
                None => {
                    // The residual no longer falls: the return map's own noise (the integration's
                    // error) is reached. The step is then the distance to the cycle that can be
                    // known; accept it when it is within the accuracy asked of the measures.
                    if step <= per.rtol {
                        converged = Some(step);
                        break;
                    }
                    if fresh {
                        return Err(format!(
                        "Newton on the return map does not reduce its residual ({before:.2e} of the states' sizes; step {step:.2e})"
                    ));
                    }
                    // A stale Jacobian: renew it here and try again.
                    jacobian = None;
                }
            }
            last_step = step;
        }
        if converged.is_none() && last_step <= per.rtol {
            converged = Some(last_step);
        }
        let Some(distance) = converged else {
            return Err(format!(
            "Newton on the return map did not converge in {MAX_NEWTON} iterations (residual {:.2e} of the states' sizes)",
            weighted_max(&r, &scale)
        ));
        };
        // The multipliers are the cycle's: from a Jacobian at the cycle, renewed when the last one
        // was taken far from it (the run-in's end, for a slow transient).
        let moved = unknowns
            .iter()
            .zip(&scale)
            .map(|(&i, sc)| ((x[i] - jacobian_at.get(i).copied().unwrap_or(f64::NAN)) / sc).abs())
            .fold(0.0, f64::max);
        // A neighbour's Jacobian that Newton converged with is taken as this cycle's: the
        // study's points are close, and a fresh one costs a revolution per state.
        let at_cycle = match jacobian {
            Some(j) if moved <= 1e-3 || neighbours => j,
            _ => {
                let end = shot(&x, &mut integrated)?.end;
                fd_jacobian(&x, &end, &mut shot, &mut integrated)?
            }
        };
        let (multipliers, held) = floquet(&at_cycle, &scale, cut);
        // A conserved quantity Newton moved (it recognises one only near the cycle): the cycle
        // found is another member of the family than the start values give. Once, Newton starts
        // again holding the quantities found at the cycle from its first step; then settling
        // answers instead.
        let us = conserved(&at_cycle, &scale, cut)
            .map(|c| c.1)
            .unwrap_or_default();
        let moved = us
            .iter()
            .map(|u| {
                unknowns
                    .iter()
                    .enumerate()
                    .map(|(c, &i)| u[c] * (x[i] - newton_start[i]) / scale[c])
                    .sum::<f64>()
                    .abs()
            })
            .fold(0.0, f64::max);
        // A direction found by finite differences is itself known to about h_rel: over a
        // Newton path of length |dx| that alone reads as a movement of h_rel*|dx|.
        let path = unknowns
            .iter()
            .enumerate()
            .map(|(c, &i)| ((x[i] - newton_start[i]) / scale[c]).abs())
            .fold(0.0, f64::max);
        if moved <= 10.0 * tol + 2.0 * h_rel * path {
            break 'attempts (x, distance, held, multipliers, at_cycle);
        }
        if !forced.is_empty() {
            return Err(format!(
            "Newton moved a conserved quantity of the return map by {moved:.1e} of its size: the cycle it found is not the one the start values lead to"
        ));
        }
        forced = us;
        x = newton_start.clone();
        end = end_start.clone();
        r = r_start.clone();
        jacobian = None;
        neighbours = false;
        iterations = 0;
    };
    // The reported run: the measures' periods on the cycle found. A study's point continued
    // from its neighbour (it came with the neighbour's return map) takes its default windows
    // over one revolution instead of `periods`: on a cycle found to 0.1 periodic.rtol the
    // revolutions agree to that, and the four more were half the point's cost. So does every
    // run of a study (a chain's first point's first run reported five: 4 % of the clipper's
    // sweeps). A single run reports `periods` revolutions.
    let continued = req.warm_return_map.is_some() || req.in_study;
    let default_periods = if continued { 1 } else { per.periods };
    let per_report = crate::validate::Periodic {
        periods: default_periods,
        ..per.clone()
    };
    let report_req = Request {
        periodic: Some(&per_report),
        ..*req
    };
    let periods = req
        .measures
        .iter()
        .filter_map(|m| match m.window {
            crate::validate::Window::Periods { n, .. } => Some(n),
            _ => None,
        })
        .chain([default_periods])
        .max()
        .unwrap_or(default_periods);
    let last = revolve(
        p,
        s,
        &report_req,
        Some(&x),
        t_section,
        budget * periods as f64,
        periods,
        Role::Report,
        progress,
    )?;
    integrated += periods;
    // Held directions must really be conserved: on a cycle the reported revolutions end where
    // they started. A slow mode taken for a conserved quantity (its multiplier within the
    // cut of 1) drifts instead; measured on a clipper set with multiplier 0.92 at rtol 1e-6,
    // where P came out 38 % off with a small Newton step.
    if held > 0 && last.end.len() >= x.len() {
        let drift = unknowns
            .iter()
            .zip(&scale)
            .map(|(&i, sc)| ((last.end[i] - x[i]) / sc).abs())
            .fold(0.0, f64::max);
        // Over fewer revolutions than `periods` a slow mode drifts less: the bound shrinks
        // with them, so that one revolution is as strict a test as five.
        let share = (periods as f64 / per.periods.max(1) as f64).min(1.0);
        if drift.is_nan() || drift > 10.0 * per.rtol * share {
            return Err(format!(
                "the cycle found drifts by {drift:.1e} of the states' sizes over the {} reported: a slow motion was taken for a conserved quantity",
                crate::output::counted(periods, "revolution")
            ));
        }
    }
    let mut out = last.outcome;
    let cycle_period = out
        .settle
        .as_ref()
        .map(|st| (st.time - t_section) / st.periods.max(1) as f64)
        .filter(|x| x.is_finite() && *x > 0.0)
        .unwrap_or(period);
    out.return_map = Some(std::sync::Arc::new(ReturnMap {
        unknowns: unknowns.clone(),
        jacobian: at_cycle,
        period: cycle_period,
        scale: scale_of(&out.state_scale, &unknowns, floor),
    }));
    out.stats = out.stats.plus(&stats);
    out.mode_switches += mode_switches;
    if let Some(first) = first {
        if req.keep_samples {
            // The run-in's samples first, then the cycle's: the samples show how the run
            // began, and then the steady state (the rest of the transient is what shooting
            // skipped).
            let mut times = first.outcome.times;
            let mut rows = first.outcome.rows;
            times.append(&mut out.times);
            rows.append(&mut out.rows);
            out.times = times;
            out.rows = rows;
        }
        let mut events = first.outcome.events;
        events.append(&mut out.events);
        out.events = events;
        out.unrefined_samples += first.outcome.unrefined_samples;
    }
    let time = out.settle.as_ref().map_or(t_section, |st| st.time);
    out.settle = Some(Settle {
        settled: true,
        time,
        periods,
        method: "shooting",
        residual: Some(distance),
        newton_iterations: iterations,
        periods_integrated: integrated,
        floquet_multipliers: multipliers.clone(),
        estimated_error: None,
        note: (held_count > 0).then(|| {
            format!(
                "{} conserved by the return map (a Floquet multiplier at 1): fixed by the start values, not changed by Newton",
                crate::output::counted(held_count, "state")
            )
        }),
    });
    // Stability from the multipliers that are not conserved states'.
    if let Some(mu) = multipliers.get(held) {
        let mag = mu[0].hypot(mu[1]);
        if mag >= 1.0 {
            out.warnings.push(format!(
                "the periodic solution found is unstable (largest Floquet multiplier {mag:.4}): a transient started near it leaves it, so the motion this model settles to is another one"
            ));
        }
    }
    Ok(out)
}

/// The conserved directions of the return map: where `J = dP/dz - I`, in the states' scaled
/// units (`Js = D^-1 J D`), has a singular value below `cut`, its left singular vector u is a
/// combination of states that one revolution does not change whatever the start (u^T Js = 0):
/// a conserved quantity, such as the clipper's spring force at the section (k*r*sin(angle) plus
/// a preload the start values set) or a Duffing spring's force minus its law of the deflection.
/// The cycle is then one of a family. Returns the scaled Jacobian with each such direction made
/// exactly singular (sigma u v^T removed: the noise of finite differences gone), and the u's.
fn conserved(
    j: &faer::Mat<f64>,
    scale: &[f64],
    cut: f64,
) -> Option<(faer::Mat<f64>, Vec<Vec<f64>>)> {
    let n = j.nrows();
    let mut js = faer::Mat::<f64>::from_fn(n, n, |i, k| j[(i, k)] * scale[k] / scale[i]);
    if (0..n).any(|i| (0..n).any(|k| !js[(i, k)].is_finite())) {
        return None;
    }
    let svd = std::panic::catch_unwind(|| js.svd()).ok()?.ok()?;
    let (u, sv, v) = (svd.U(), svd.S().column_vector(), svd.V());
    let mut held = Vec::new();
    for k in 0..n {
        let sigma = sv[k];
        if !sigma.is_finite() {
            return None;
        }
        if sigma >= cut {
            continue;
        }
        for a in 0..n {
            for b in 0..n {
                js[(a, b)] -= sigma * u[(a, k)] * v[(b, k)];
            }
        }
        held.push((0..n).map(|a| u[(a, k)]).collect());
    }
    Some((js, held))
}

/// Broyden's update of the return map's Jacobian `j` after the step `dz` took the residual
/// from `r` to `rn`: the least change (in the states' scaled sizes) that makes `j dz` the
/// change the step made, `rn - r`.
fn broyden_update(j: &mut faer::Mat<f64>, dz: &[f64], r: &[f64], rn: &[f64], scale: &[f64]) {
    let n = dz.len();
    let norm: f64 = dz.iter().zip(scale).map(|(d, s)| (d / s).powi(2)).sum();
    if !(norm > 0.0 && norm.is_finite()) {
        return;
    }
    for row in 0..n {
        let predicted: f64 = (0..n).map(|c| j[(row, c)] * dz[c]).sum();
        let miss = (rn[row] - r[row]) - predicted;
        for c in 0..n {
            j[(row, c)] += miss * dz[c] / (scale[c] * scale[c] * norm);
        }
    }
}

/// The Newton step, holding the conserved quantities: those [`conserved`] finds in this
/// Jacobian and the `forced` ones (found at the cycle by an earlier attempt). Newton's
/// equations say nothing about them (that part of the residual is noise), and a least-squares
/// step would spend them to cancel the other residuals, moving the motion to another member of
/// the family of cycles (the clipper's preload moved by 0.4 N on one parameter set, its power
/// by 8 %). So the equations along each held direction u (orthonormal, U) become u . dz = 0:
/// J' = (I - U U^T) J + U U^T, R' = (I - U U^T) R. Returns the step and how many quantities
/// were held.
fn newton_step(
    j: &faer::Mat<f64>,
    r: &[f64],
    scale: &[f64],
    cut: f64,
    forced: &[Vec<f64>],
) -> Option<(Vec<f64>, usize)> {
    let n = j.nrows();
    let (_, found) = conserved(j, scale, cut)?;
    // Gram-Schmidt over the found and the forced directions.
    let mut basis: Vec<Vec<f64>> = Vec::new();
    for u in found.iter().chain(forced) {
        let mut w = u.clone();
        for b in &basis {
            let d: f64 = w.iter().zip(b).map(|(x, y)| x * y).sum();
            w.iter_mut().zip(b).for_each(|(x, y)| *x -= d * y);
        }
        let norm = w.iter().map(|x| x * x).sum::<f64>().sqrt();
        if norm > 0.1 {
            basis.push(w.iter().map(|x| x / norm).collect());
        }
    }
    let js = faer::Mat::<f64>::from_fn(n, n, |i, k| j[(i, k)] * scale[k] / scale[i]);
    let rs: Vec<f64> = r.iter().zip(scale).map(|(x, s)| -x / s).collect();
    let project = |v: &[f64]| -> Vec<f64> {
        let mut w = v.to_vec();
        for b in &basis {
            let d: f64 = w.iter().zip(b).map(|(x, y)| x * y).sum();
            w.iter_mut().zip(b).for_each(|(x, y)| *x -= d * y);
        }
        w
    };
    let mut jp = faer::Mat::<f64>::zeros(n, n);
    for k in 0..n {
        let col: Vec<f64> = (0..n).map(|i| js[(i, k)]).collect();
        let pc = project(&col);
        for i in 0..n {
            jp[(i, k)] = pc[i] + basis.iter().map(|b| b[i] * b[k]).sum::<f64>();
        }
    }
    let rp = project(&rs);
    let mut rhs = faer::Mat::<f64>::from_fn(n, 1, |i, _| rp[i]);
    jp.partial_piv_lu().solve_in_place(&mut rhs);
    let dz: Vec<f64> = (0..n).map(|i| rhs[(i, 0)] * scale[i]).collect();
    dz.iter()
        .all(|x| x.is_finite())
        .then_some((dz, basis.len()))
}

/// The return map's multipliers: 1 for each conserved quantity first, then the other
/// eigenvalues of `Js + I` (its conserved directions made exactly singular, so that their
/// noise does not reach the others), largest magnitude first. The eigenvalues of the scaled
/// Jacobian are those of the Jacobian.
fn floquet(j: &faer::Mat<f64>, scale: &[f64], cut: f64) -> (Vec<[f64; 2]>, usize) {
    let Some((js, held)) = conserved(j, scale, cut) else {
        return (Vec::new(), 0);
    };
    let n = js.nrows();
    let m = faer::Mat::<f64>::from_fn(n, n, |r, c| js[(r, c)] + if r == c { 1.0 } else { 0.0 });
    let Ok(Ok(eig)) = std::panic::catch_unwind(|| m.eigen()) else {
        return (Vec::new(), held.len());
    };
    let vals = eig.S();
    let mut all: Vec<[f64; 2]> = (0..n).map(|k| [vals[k].re, vals[k].im]).collect();
    // The held directions' multipliers are the ones nearest 1 (exactly 1 up to rounding).
    all.sort_by(|a, b| {
        (a[0] - 1.0)
            .hypot(a[1])
            .total_cmp(&(b[0] - 1.0).hypot(b[1]))
    });
    let mut rest = all.split_off(held.len().min(all.len()));
    rest.sort_by(|a, b| b[0].hypot(b[1]).total_cmp(&a[0].hypot(a[1])));
    let mut out = vec![[1.0, 0.0]; all.len()];
    out.extend(rest);
    (out, held.len())
}

#[cfg(test)]
mod tests {
    use super::broyden_update;

    /// After the update the Jacobian predicts the change the step made, and along any direction
    /// orthogonal to the step (in the states' scaled sizes) it is as before.
    #[test]
    fn broydens_update_meets_the_secant_condition_and_changes_nothing_across_the_step() {
        let scale = [2.0, 0.5, 1.0];
        let old = faer::Mat::<f64>::from_fn(3, 3, |i, k| (i * 3 + k) as f64 * 0.1 - 0.4);
        let mut j = old.clone();
        let dz = [0.2, -0.1, 0.05];
        let (r, rn) = ([1.0, -0.5, 0.25], [0.1, 0.2, -0.3]);
        broyden_update(&mut j, &dz, &r, &rn, &scale);
        for row in 0..3 {
            let predicted: f64 = (0..3).map(|c| j[(row, c)] * dz[c]).sum();
            assert!(
                (predicted - (rn[row] - r[row])).abs() < 1e-14,
                "row {row}: {predicted}"
            );
        }
        // v with sum(v_c dz_c / scale_c^2) = 0.
        let v = [
            0.5,
            0.25,
            -(0.5 * 0.2 / 4.0 - 0.25 * 0.1 / 0.25) / (0.05 / 1.0),
        ];
        let w: f64 = (0..3).map(|c| v[c] * dz[c] / (scale[c] * scale[c])).sum();
        assert!(w.abs() < 1e-15);
        for row in 0..3 {
            let (a, b): (f64, f64) = (0..3)
                .map(|c| (j[(row, c)] * v[c], old[(row, c)] * v[c]))
                .fold((0.0, 0.0), |s, x| (s.0 + x.0, s.1 + x.1));
            assert!((a - b).abs() < 1e-14, "row {row}: {a} against {b}");
        }
        // A zero step changes nothing.
        let before = j.clone();
        broyden_update(&mut j, &[0.0; 3], &r, &rn, &scale);
        assert_eq!(j, before);
    }
}

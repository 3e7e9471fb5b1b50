//! Transient analysis: IDA from the start point to the stop time, sampled every `step`, with the
//! analysis's measures and, when asked, a stop at periodic steady state.
//!
//! Contract: the run starts from a consistent point (the states from [`Prepared::start_point`],
//! the rest solved, then IDACalcIC), stops exactly at every waveform breakpoint and restarts
//! there with fresh consistent values (a staircase step is not smeared), and samples at
//! consistent points. Means and RMS values are integrals that IDA carries as extra states under
//! its own error control, read at the exact instants a window starts and ends (a revolution is
//! located by root-finding on the angle), so they do not depend on the sampling step. A
//! `periodic` run stops when every measure, taken per revolution, has changed by less than its
//! `rtol` over `periods` consecutive revolutions, or at `stop`, whichever comes first, and says
//! which. When IDA fails the outcome keeps every sample taken so far and says when, and which
//! equation went non-finite if one did. Never panics on a model that `prepare` accepted.

use super::measures::{final_measures, nonfinite_warnings, per_revolution, Mark, Plan};
pub use super::measures::{nan_max, nan_min};
use super::settle::{is_settled, settling_error};
use super::Prepared;
use crate::equations::symbolic as sym;
use crate::equations::tape::{Slot, Tape};
use crate::expr::{Expr, Func};
use crate::solver::system::CompiledDae;
use crate::solver::{Ida, IdaError, Options, Stats};
use crate::validate::{Analysis, Stat, Window};

mod outcome;
mod request;
mod restart;
pub use outcome::{Failure, MeasureValue, Outcome, Settle, WarmStart};
pub use request::{Request, Settings, DEFAULT_ATOL, DEFAULT_RTOL, PERIODIC_TOLERANCE_RATIO};
use restart::Restarts;

/// How close a run's consistent points (its samples, its restarts) are taken to the equations,
/// as a share of `rtol`: the projection's last step is below 1e-2 rtol of each unknown, 30
/// times tighter than IDA's own corrector (0.33 of the error weights), while the states it
/// starts from are right to rtol. 1e-11, as before, cost the clipper's 0.6 s run 10 % more
/// instructions (356 M against 320 M, callgrind) for the same measures to 1e-11.
const PROJECTION_SHARE_OF_RTOL: f64 = 1e-2;

/// A run that needs more IDA steps than this, over all its restarts, is stopped: a model with
/// absurd values would otherwise restart at every event for ever (the clipper needs 10^4).
pub const MAX_RUN_STEPS: i64 = 2_000_000;

/// From this many unknowns on, `linear_solver: "auto"` picks faer's sparse LU.
pub const SPARSE_FROM: usize = 64;

/// Projection costs n^3 per sample; beyond this size samples use IDA's interpolated values.
const PROJECT_LIMIT: usize = 400;

/// Runs one transient with outputs and events only (no measures).
pub fn run(
    p: &Prepared,
    s: &Settings,
    outputs: &[String],
    events: &[Expr],
    progress: &mut dyn FnMut(f64),
) -> Result<Outcome, String> {
    let req = Request {
        outputs,
        events,
        keep_samples: true,
        ..Request::default()
    };
    run_request(p, s, &req, progress)
}

/// Runs the analysis as the model declares it: its outputs, measures and periodic stop.
pub fn run_analysis(
    p: &Prepared,
    a: &Analysis,
    s: &Settings,
    keep_samples: bool,
    progress: &mut dyn FnMut(f64),
) -> Result<Outcome, String> {
    run_analysis_from(p, a, s, keep_samples, None, progress)
}

/// [`run_analysis`] from a warm start.
pub fn run_analysis_from(
    p: &Prepared,
    a: &Analysis,
    s: &Settings,
    keep_samples: bool,
    warm_start: Option<&[f64]>,
    progress: &mut dyn FnMut(f64),
) -> Result<Outcome, String> {
    let warm = warm_start.map(|w| WarmStart {
        state: w.to_vec(),
        return_map: None,
    });
    run_analysis_warm(p, a, s, keep_samples, warm.as_ref(), progress)
}

/// [`run_analysis`] from where a neighbouring run ended ([`Outcome::warm_start`]).
pub fn run_analysis_warm(
    p: &Prepared,
    a: &Analysis,
    s: &Settings,
    keep_samples: bool,
    warm: Option<&WarmStart>,
    progress: &mut dyn FnMut(f64),
) -> Result<Outcome, String> {
    run_analysis_as(p, a, s, keep_samples, warm, false, progress)
}

/// [`run_analysis_warm`] as one run of a study ([`Request::in_study`]).
pub fn run_study_analysis(
    p: &Prepared,
    a: &Analysis,
    s: &Settings,
    warm: Option<&WarmStart>,
    progress: &mut dyn FnMut(f64),
) -> Result<Outcome, String> {
    run_analysis_as(p, a, s, false, warm, true, progress)
}

fn run_analysis_as(
    p: &Prepared,
    a: &Analysis,
    s: &Settings,
    keep_samples: bool,
    warm: Option<&WarmStart>,
    in_study: bool,
    progress: &mut dyn FnMut(f64),
) -> Result<Outcome, String> {
    // A return map alone (a check from rest that borrows a neighbour's Jacobian) is no state.
    let warm_start = warm.map(|w| &w.state[..]).filter(|s| !s.is_empty());
    let warm_return_map = warm.and_then(|w| w.return_map.as_deref());
    let outputs: Vec<String> = a.outputs.iter().map(|o| o.0.clone()).collect();
    let req = Request {
        outputs: &outputs,
        events: &[],
        measures: &a.measures,
        periodic: a.periodic.as_ref(),
        keep_samples,
        warm_start,
        warm_return_map,
        revolutions: None,
        starts_on_section: false,
        sample_states: false,
        in_study,
    };
    if a.periodic.is_some() {
        return super::shooting::run(p, s, &req, progress);
    }
    run_request(p, s, &req, progress)
}

pub fn run_request(
    p: &Prepared,
    s: &Settings,
    req: &Request,
    progress: &mut dyn FnMut(f64),
) -> Result<Outcome, String> {
    let clock = std::time::Instant::now();
    // ----- the measures' plan -----
    let mut integrands: Vec<Expr> = Vec::new();
    let mut integrand_names: Vec<String> = Vec::new();
    let mut angles: Vec<Expr> = Vec::new();
    let mut points: Vec<Expr> = Vec::new();
    let mut plan = Plan {
        quad: Vec::new(),
        angle: Vec::new(),
        freq: Vec::new(),
        point: Vec::new(),
        periodic_angle: None,
    };
    let angle_index = |e: Expr, angles: &mut Vec<Expr>| match angles.iter().position(|a| *a == e) {
        Some(i) => i,
        None => {
            angles.push(e);
            angles.len() - 1
        }
    };
    if let Some(per) = req.periodic {
        let a = p.resolve(&per.angle)?;
        plan.periodic_angle = Some(angle_index(a, &mut angles));
    }
    for m in req.measures {
        let e = p.resolve(&m.expr)?;
        let (mut q, mut a, mut pt) = (None, None, None);
        match m.stat {
            Stat::Mean | Stat::Rms => {
                let f = if m.stat == Stat::Rms {
                    sym::mul(e.clone(), e)
                } else {
                    e
                };
                integrands.push(f);
                integrand_names.push(m.name.clone());
                q = Some(integrands.len() - 1);
            }
            Stat::Frequency => a = Some(angle_index(e, &mut angles)),
            Stat::Min | Stat::Max | Stat::PeakToPeak | Stat::Final => {
                points.push(e);
                pt = Some(points.len() - 1);
            }
        }
        // The angle whose revolutions bound the window.
        let window_angle = match &m.window {
            Window::Periods { angle: Some(x), .. } => {
                let x = p.resolve(x)?;
                Some(angle_index(x, &mut angles))
            }
            Window::Periods { angle: None, .. } => plan.periodic_angle,
            Window::Default if req.periodic.is_some() => plan.periodic_angle,
            _ => None,
        };
        plan.freq.push(a);
        a = window_angle;
        plan.quad.push(q);
        plan.angle.push(a);
        plan.point.push(pt);
    }
    let base = &p.reduced;
    let owned;
    let r = if integrands.is_empty() {
        base
    } else {
        owned = base.with_quadratures(&integrand_names, &integrands);
        &owned
    };
    let n_model = base.y_vars.len();
    let quad_cols: Vec<usize> = (0..integrands.len()).map(|k| n_model + k).collect();

    // ----- compile -----
    let exprs = req
        .outputs
        .iter()
        .map(|o| p.expr_of(o))
        .collect::<Result<Vec<_>, _>>()?;
    let slot = |k: usize| r.slots.get(k).copied().unwrap_or(Slot::Const(f64::NAN));
    let angle_exprs: Vec<Expr> = angles.iter().map(|a| r.substitute_aliases(a)).collect();
    let point_exprs: Vec<Expr> = points.iter().map(|a| r.substitute_aliases(a)).collect();
    // What a sample records, read off the states when the unknowns it needs are explicit
    // functions of them (the clipper's: the supply's voltage, the cutter's velocity through
    // the yoke): the consistent point's values without solving for it (the projection was
    // 28 % of the clipper's 0.6 s run).
    let recorded: Vec<Expr> = [&exprs, &angle_exprs, &point_exprs]
        .into_iter()
        .flatten()
        .cloned()
        .collect();
    let over_states = (r.y_vars.len() <= PROJECT_LIMIT)
        .then(|| r.over_states(&recorded))
        .flatten();
    let (exprs, angle_exprs, point_exprs) = match &over_states {
        Some(all) => {
            let (a, rest) = all.split_at(exprs.len());
            let (b, c) = rest.split_at(angle_exprs.len());
            (a.to_vec(), b.to_vec(), c.to_vec())
        }
        None => (exprs, angle_exprs, point_exprs),
    };
    let mut out_tape = Tape::compile(&exprs, &slot)?;
    let mut angle_tape = Tape::compile(&angle_exprs, &slot)?;
    let mut point_tape = Tape::compile(&point_exprs, &slot)?;
    // Revolutions: sin(angle/2) crosses zero at every multiple of 2*pi.
    let mut events: Vec<Expr> = req.events.to_vec();
    let user_events = events.len();
    for a in &angles {
        events.push(Expr::Call(
            Func::Sin,
            thin_vec::thin_vec![sym::mul(sym::num(0.5), a.clone())],
        ));
    }
    // The model's own events (state resets): their conditions after the angles, their new
    // values on one tape, each reset written to its state's place in `y`.
    let first_reset_event = events.len();
    events.extend(r.dae.events.iter().map(|e| e.condition.clone()));
    let reset_values: Vec<Expr> = r
        .dae
        .events
        .iter()
        .flat_map(|e| e.resets.iter().map(|(_, v)| r.substitute_aliases(v)))
        .collect();
    let mut reset_tape = Tape::compile(&reset_values, &slot)?;
    let mut reset_plan: Vec<(i32, Vec<(usize, usize)>)> = Vec::new();
    let mut next_value = 0;
    for e in &r.dae.events {
        let mut places = Vec::new();
        for &(k, _) in &e.resets {
            if let Slot::Y(i) = slot(k) {
                places.push((i, next_value));
            }
            next_value += 1;
        }
        reset_plan.push((e.direction, places));
    }
    let mut system = CompiledDae::new(r, &events)?;
    system.set_projection_tolerance(PROJECTION_SHARE_OF_RTOL * s.rtol);
    let n = r.y_vars.len();
    let start = p.start_point();
    let (mut y, mut yp) = (start.y, start.yp);
    if let Some(w) = req.warm_start.filter(|w| w.len() == n_model) {
        y[..n_model].copy_from_slice(w);
    }
    y.resize(n, 0.0);
    yp.resize(n, 0.0);
    let t0 = s.start;
    let mut unrefined = 0;
    // Branches of abs/sign/min/max from the start point, made consistent, then checked again.
    system.init_modes(t0, &y, &yp);
    if n <= PROJECT_LIMIT || system.hybrid_count() > 0 {
        if system.project(t0, &mut y, &mut yp).is_none() {
            unrefined += 1;
        }
        system.init_modes(t0, &y, &yp);
        // Stick-slip frictions, from the relative velocities at a consistent point: stuck where
        // it is zero and the force needed stays within the static limit, else sliding.
        super::hybrid::start(&mut system, t0, &y, &yp);
        let (y0, yp0) = (y.clone(), yp.clone());
        if system.project(t0, &mut y, &mut yp).is_none() {
            // A failed projection leaves its last iterate (possibly not finite): IDACalcIC
            // starts from the point before it instead.
            (y, yp) = (y0, yp0);
        }
    }
    let modes = system.mode_count();
    let mut opts = Options::new(n, s.rtol, s.atol);
    opts.max_step = s.max_step;
    opts.suppress_algebraic = !s.error_test_all;
    opts.sparse = s.sparse.unwrap_or(n > SPARSE_FROM);
    let vector_threads = match s.vector_threads {
        Some(t) => crate::threads::VectorThreads::Asked(t),
        None => crate::threads::vector_threads_for(n),
    };
    opts.vector_threads = vector_threads.threads();
    // Angles wind up to thousands of radians; their error is measured against one radian.
    // Integrals grow without bound; their error is relative.
    opts.scale = r
        .y_vars
        .iter()
        .zip(&r.differential)
        .enumerate()
        .map(|(i, (&k, &state))| {
            (state && i < n_model && r.dae.variables[k].dim == Some(crate::units::Dim::NONE))
                .then_some(1.0)
        })
        .collect();
    // The audit's integrals are judged against the largest of them (the energy supplied).
    opts.scale_group = (0..n)
        .map(|i| {
            let k = i.checked_sub(n_model)?;
            integrand_names
                .get(k)
                .filter(|name| name.starts_with("audit:"))
                .map(|_| 0)
        })
        .collect();
    let first_out = (t0 + s.step).min(s.stop);
    let mut ida =
        Ida::new(system, t0, &y, &yp, &r.differential, &opts, true).map_err(|e| e.to_string())?;
    let describe_row = |row: usize| {
        r.equations
            .get(row)
            .map(|&e| r.dae.describe_origin(&r.dae.equations[e].origin))
            .unwrap_or_else(|| format!("row {row}"))
    };
    let mut outcome = Outcome {
        columns: req.outputs.to_vec(),
        times: Vec::new(),
        rows: Vec::new(),
        stats: Stats::default(),
        events: Vec::new(),
        failure: None,
        unrefined_samples: 0,
        mode_switches: 0,
        resets: 0,
        hybrid_switches: 0,
        measures: Vec::new(),
        settle: None,
        final_state: Vec::new(),
        return_map: None,
        state_scale: Vec::new(),
        timings: vec![("tapes, start point, IDA set-up", clock.elapsed())],
        warnings: Vec::new(),
    };
    let clock = std::time::Instant::now();
    let fail = |ida: &mut Ida<CompiledDae>, error: IdaError, outcome: &mut Outcome, t_last: f64| {
        let nonfinite = ida
            .system()
            .nonfinite
            .map(|(t, row)| (t, describe_row(row)));
        let limiting = ida
            .worst_local_error()
            .and_then(|i| r.y_vars.get(i))
            .map(|&k| r.dae.variables[k].name.clone());
        outcome.failure = Some(Failure {
            error,
            last_good: outcome.times.last().copied().unwrap_or(t_last),
            nonfinite,
            limiting,
        });
        outcome.stats = outcome.stats.plus(&ida.stats());
    };
    if let Err(e) = ida.calc_ic(first_out) {
        fail(&mut ida, e, &mut outcome, t0);
        return Ok(outcome);
    }
    // While a friction is stuck its holding force (algebraic) decides when it breaks away: the
    // error test watches it, or IDA's long steps through a stuck phase would interpolate it
    // and find the break-away late (measured: 4 ms late on models/friction/brake.json).
    let mut restarts = Restarts::new(opts.suppress_algebraic);
    restarts.watch_holding_forces(&mut ida);

    // ----- recording -----
    // Samples every `step`: for the rows asked for, and for minima and maxima.
    let sampling = req.keep_samples || req.sample_states || plan.point.iter().any(Option::is_some);
    let keep_rows = req.keep_samples;
    let mut values = vec![0.0; req.outputs.len()];
    let mut angle_vals = vec![0.0; angles.len()];
    let mut point_vals = vec![0.0; points.len()];
    // (t, pointwise values) at every sample and mark, for min/max/peak-to-peak/final.
    let mut trace: Vec<(f64, Vec<f64>)> = Vec::new();
    let mut marks: Vec<Mark> = Vec::new();
    // A consistent point at the integrator's current state.
    // Into buffers kept for the whole run: a fresh copy of y per sample was 3 MB of new memory
    // per sample at 10^5 masses.
    //
    // When every quantity a sample records is a function of the states and time alone (as
    // written, or through the explicit solutions above), the projection, which holds the
    // states, cannot change them: the sample is IDA's point as it is.
    let states_suffice = [&out_tape, &angle_tape, &point_tape]
        .iter()
        .all(|tape| tape.reads_only(&r.differential));
    let consistent = |ida: &mut Ida<CompiledDae>,
                      t: f64,
                      unrefined: &mut usize,
                      ys: &mut Vec<f64>,
                      yps: &mut Vec<f64>| {
        ys.clear();
        ys.extend_from_slice(ida.y());
        yps.clear();
        yps.extend_from_slice(ida.yp());
        if n <= PROJECT_LIMIT
            && !states_suffice
            && ida.system().project_sample(t, ys, yps).is_none()
        {
            // IDA's point as it is, counted.
            ys.clear();
            ys.extend_from_slice(ida.y());
            yps.clear();
            yps.extend_from_slice(ida.yp());
            *unrefined += 1;
        }
    };
    let (mut sample_y, mut sample_yp) = (Vec::new(), Vec::new());
    let track_scale = req.periodic.is_some();
    let mut record = |ida: &mut Ida<CompiledDae>,
                      t: f64,
                      revolution_of: Option<usize>,
                      sample_row: bool,
                      outcome: &mut Outcome,
                      marks: &mut Vec<Mark>,
                      trace: &mut Vec<(f64, Vec<f64>)>| {
        consistent(
            ida,
            t,
            &mut outcome.unrefined_samples,
            &mut sample_y,
            &mut sample_yp,
        );
        let (ys, yps) = (&sample_y, &sample_yp);
        if track_scale {
            outcome.state_scale.resize(n_model, 0.0);
            for (s, y) in outcome.state_scale.iter_mut().zip(ys) {
                *s = s.max(y.abs());
            }
        }
        if sample_row && keep_rows {
            out_tape.eval(t, ys, yps, &mut values);
            outcome.times.push(t);
            outcome.rows.push(values.clone());
        }
        if !points.is_empty() {
            point_tape.eval(t, ys, yps, &mut point_vals);
            trace.push((t, point_vals.clone()));
        }
        if !sample_row || revolution_of.is_some() || marks.is_empty() {
            angle_tape.eval(t, ys, yps, &mut angle_vals);
            marks.push(Mark {
                t,
                q: quad_cols.iter().map(|&c| ys[c]).collect(),
                angles: angle_vals.clone(),
                revolution_of,
            });
        }
    };
    // A run that starts on the periodic angle's section (a shot of the shooting method) starts
    // a revolution: the first one ends a whole period later.
    let start_mark = if req.starts_on_section {
        plan.periodic_angle
    } else {
        None
    };
    record(
        &mut ida,
        t0,
        start_mark,
        true,
        &mut outcome,
        &mut marks,
        &mut trace,
    );
    outcome.unrefined_samples += unrefined;

    // Where the integrator must stop exactly: waveform breakpoints (with a restart) and window
    // edges (without).
    let mut stops: Vec<(f64, bool)> = r
        .dae
        .breakpoints
        .iter()
        .map(|&b| (b, true))
        .chain(req.measures.iter().flat_map(|m| {
            match m.window {
                Window::Time { from, to } => vec![(from, false)]
                    .into_iter()
                    .chain(to.map(|x| (x, false)))
                    .collect::<Vec<_>>(),
                _ => Vec::new(),
            }
        }))
        .filter(|&(b, _)| b > t0 && b < s.stop)
        .collect();
    stops.sort_by(|a, b| a.0.total_cmp(&b.0));
    stops.dedup_by(|a, b| {
        a.0 == b.0 && {
            b.1 |= a.1;
            true
        }
    });
    let mut next_stop = 0;
    let (mut burst, mut last_switch) = (0usize, f64::NEG_INFINITY);
    let (mut reset_burst, mut last_reset) = (0usize, f64::NEG_INFINITY);
    let mut close_roots = 0usize;
    // The friction that switched last (for a chattering message), and per friction the largest
    // velocity and static limit seen (the scale of a missed crossing).
    let mut last_hybrid: Option<usize> = None;
    let mut seen_fails = 0i64;
    let mut fails_by_unknown: std::collections::BTreeMap<usize, i64> = Default::default();
    let mut hybrid_scale: Vec<f64> = Vec::new();
    let steps = ((s.stop - t0) / s.step).round().max(1.0) as usize;
    let mut t = t0;
    let mut k = 0usize;
    let mut settled = false;
    let mut history: Vec<Vec<f64>> = Vec::new();
    let mut revolutions = 0usize;
    let mut last_revolution_scale: Vec<f64> = Vec::new();
    'run: while t < s.stop && !settled {
        if crate::interrupt::requested() {
            let e = IdaError::stopped("interrupted", "stopped on request (SIGINT or SIGTERM)", t);
            fail(&mut ida, e, &mut outcome, t);
            break 'run;
        }
        // The next landing: a sample time (when sampling) or the end.
        let tout = if sampling {
            k += 1;
            if k >= steps {
                s.stop
            } else {
                t0 + k as f64 * s.step
            }
        } else {
            s.stop
        };
        while t < tout {
            let stop_at = stops.get(next_stop).copied().filter(|&(b, _)| b <= tout);
            // The stop time is the next breakpoint even beyond this landing: IDA steps past
            // `tout` and interpolates back, and a stop time set later, once the breakpoint is
            // the landing, would be behind its internal time already.
            let next_breakpoint = stops.get(next_stop).map(|x| x.0).unwrap_or(s.stop);
            ida.set_stop_time(next_breakpoint.min(s.stop));
            // An event a rounding error before the landing (a clutch's release just before the
            // breakpoint that causes it): IDA cannot step that little, and the states are those
            // of the landing already.
            let landing = tout.min(next_breakpoint);
            let solved = if landing - t <= 4.0 * f64::EPSILON * (t.abs() + landing.abs()) {
                Ok(crate::solver::ida::Reached {
                    t: landing,
                    root: false,
                })
            } else {
                ida.solve_until(tout)
            };
            let reached = match solved {
                Ok(reached) => {
                    close_roots = 0;
                    restarts.warm = None;
                    reached
                }
                // A restart's first step, taken from the step before it, failed: the same
                // restart again with the first step IDA chooses.
                Err(IdaError::Failed { .. }) if restarts.warm.is_some() => {
                    let Some(w) = restarts.warm.take() else {
                        continue;
                    };
                    outcome.stats = outcome.stats.plus(&ida.stats());
                    ida.set_init_step(0.0);
                    if let Err(e) = ida.reinit(w.t, &w.y, &w.yp) {
                        fail(&mut ida, e, &mut outcome, t);
                        break 'run;
                    }
                    continue;
                }
                // IDA refuses to go on when an event function is still zero just after the
                // root it returned (IDA_ILL_INPUT, "root found at and very near"): a kink
                // whose argument stays at zero, as `min(x, 0)` with x held at 0 by the other
                // branch of an `if`. A restart from the same point lets IDA set such a function
                // aside until it moves off zero; a second refusal at once is a failure.
                Err(IdaError::Failed { ref flag, .. })
                    if flag == "IDA_ILL_INPUT" && close_roots < 2 && t > t0 =>
                {
                    close_roots += 1;
                    let (y, yp) = (ida.y().to_vec(), ida.yp().to_vec());
                    let tout1 = tout.max(t + 1e-9 * s.step);
                    if let Err(e) =
                        restarts.at(&mut ida, &mut outcome.stats, t, y, yp, tout1, false)
                    {
                        fail(&mut ida, e, &mut outcome, t);
                        break 'run;
                    }
                    continue;
                }
                Err(e) => {
                    fail(&mut ida, e, &mut outcome, t);
                    break 'run;
                }
            };
            t = reached.t;
            // Error-test failures since the last look, charged to the unknown whose local error
            // was the largest (after a failure, the one that forced the step down).
            let fails = ida.stats().error_test_fails;
            let new_fails = if fails < seen_fails {
                fails
            } else {
                fails - seen_fails
            };
            seen_fails = fails;
            if new_fails > 0 {
                if let Some(i) = ida.worst_local_error() {
                    *fails_by_unknown.entry(i).or_insert(0) += new_fails;
                }
            }
            if !reached.root && stop_at.is_none() {
                // `solve_until` returns at tout unless a stop or a root came first.
                t = t.max(tout);
            }
            if reached.root {
                let mut switched = false;
                let mut turned: Vec<usize> = Vec::new();
                let mut fired: Vec<usize> = Vec::new();
                let mut resets: Vec<usize> = Vec::new();
                for (i, dir) in ida.root_info().into_iter().enumerate() {
                    if dir == 0 {
                        continue;
                    }
                    if i < modes {
                        if let Some(k) = ida.system().hybrid_of_mode(i) {
                            fired.push(k);
                            continue;
                        }
                        // Right after a restart the argument can sit a rounding error on the old
                        // side and cross again: the branch is already right, nothing to do.
                        if ida.system().set_mode(i, dir) {
                            switched = true;
                        }
                    } else if i - modes < user_events {
                        outcome.events.push((t, i - modes, dir));
                    } else if i - modes < first_reset_event {
                        turned.push(i - modes - user_events);
                    } else {
                        let e = i - modes - first_reset_event;
                        // Only the crossing that makes the condition true is the event.
                        if reset_plan.get(e).is_some_and(|(d, _)| *d == 0 || *d == dir) {
                            resets.push(e);
                        }
                    }
                }
                if !fired.is_empty() {
                    let (y, yp) = (ida.y().to_vec(), ida.yp().to_vec());
                    let switches = super::hybrid::settle(ida.system(), t, &y, &yp, &fired);
                    if !switches.changed.is_empty() || switches.branches_changed {
                        switched = true;
                        outcome.hybrid_switches += switches.changed.len();
                        last_hybrid = switches.changed.first().map(|c| c.0);
                    }
                }
                for a in turned {
                    record(
                        &mut ida,
                        t,
                        Some(a),
                        false,
                        &mut outcome,
                        &mut marks,
                        &mut trace,
                    );
                    if Some(a) == plan.periodic_angle {
                        revolutions += 1;
                        // The states' sizes over the revolution just ended; the next one
                        // starts afresh (a spin-up's peak is not the cycle's size).
                        if track_scale {
                            last_revolution_scale = std::mem::take(&mut outcome.state_scale);
                        }
                        if let Some(per) = req.periodic.filter(|_| req.revolutions.is_none()) {
                            history.push(per_revolution(req.measures, &plan, &marks, &trace, a));
                            settled = is_settled(&history, per, req.measures);
                        }
                        if req.revolutions.is_some_and(|n| revolutions >= n) {
                            settled = true;
                        }
                    }
                }
                if !resets.is_empty() {
                    // The new values from the values just before (`pre`), all at once.
                    let (mut y, yp) = (ida.y().to_vec(), ida.yp().to_vec());
                    let mut values = vec![0.0; reset_values.len()];
                    reset_tape.eval(t, &y, &yp, &mut values);
                    for &e in &resets {
                        for &(i, v) in &reset_plan[e].1 {
                            y[i] = values[v];
                        }
                    }
                    outcome.resets += resets.len();
                    reset_burst = if t - last_reset < 1e-12 * (1.0 + t.abs()) {
                        reset_burst + 1
                    } else {
                        0
                    };
                    last_reset = t;
                    if reset_burst > 100 || outcome.stats.steps + ida.stats().steps > MAX_RUN_STEPS
                    {
                        let e = IdaError::stopped(
                            "chattering",
                            "an event keeps resetting its states at the same instant (a bouncing contact whose bounces have shrunk to nothing: Zeno behaviour)",
                            t,
                        );
                        fail(&mut ida, e, &mut outcome, t);
                        break 'run;
                    }
                    let tout1 = tout.max(t + 1e-9 * s.step);
                    if let Err(e) =
                        restarts.at(&mut ida, &mut outcome.stats, t, y, yp, tout1, false)
                    {
                        fail(&mut ida, e, &mut outcome, t);
                        break 'run;
                    }
                    // The restart took any branch switched at this event with it.
                    if switched {
                        outcome.mode_switches += 1;
                        switched = false;
                    }
                }
                if switched {
                    outcome.mode_switches += 1;
                    burst = if t - last_switch < 1e-12 * (1.0 + t.abs()) {
                        burst + 1
                    } else {
                        0
                    };
                    last_switch = t;
                    let stop_reason = if outcome.stats.steps + ida.stats().steps > MAX_RUN_STEPS {
                        Some(("too much work", "the run took more steps than any run should (events restarting IDA at a very high rate): check the model's values"))
                    } else if burst > 100 {
                        Some((
                            "chattering",
                            if last_hybrid.is_some() {
                                "a friction keeps switching between stuck and sliding at the same instant"
                            } else {
                                "a non-smooth function (abs, sign, min, max) keeps switching at the same instant"
                            },
                        ))
                    } else {
                        None
                    };
                    if let Some((flag, meaning)) = stop_reason {
                        let e = IdaError::stopped(flag, meaning, t);
                        fail(&mut ida, e, &mut outcome, t);
                        break 'run;
                    }
                    // Restart on the new branch: fresh algebraic values and derivatives.
                    let (y, yp) = (ida.y().to_vec(), ida.yp().to_vec());
                    let tout1 = tout.max(t + 1e-9 * s.step);
                    if let Err(e) = restarts.at(&mut ida, &mut outcome.stats, t, y, yp, tout1, true)
                    {
                        fail(&mut ida, e, &mut outcome, t);
                        break 'run;
                    }
                }
                if settled {
                    break 'run;
                }
                continue;
            }
            if let Some((b, jump)) = stop_at {
                if t >= b {
                    next_stop += 1;
                    // Integrals and angles are continuous: the mark holds on both sides.
                    record(
                        &mut ida,
                        b,
                        None,
                        false,
                        &mut outcome,
                        &mut marks,
                        &mut trace,
                    );
                    if jump {
                        // The input jumps here: restart from the states with fresh algebraic values.
                        let (y, yp) = (ida.y().to_vec(), ida.yp().to_vec());
                        let next = (b + s.step).min(s.stop.max(b + s.step));
                        ida.system().init_modes(b, &y, &yp);
                        // A stuck friction may not hold the new input.
                        let switches = super::hybrid::settle(ida.system(), b, &y, &yp, &[]);
                        outcome.hybrid_switches += switches.changed.len();
                        if let Err(e) =
                            restarts.at(&mut ida, &mut outcome.stats, b, y, yp, next, false)
                        {
                            fail(&mut ida, e, &mut outcome, t);
                            break 'run;
                        }
                    }
                    t = b;
                }
            }
            // A branch that disagrees with its argument (a crossing the root finder missed, or
            // a function that started at its kink) is corrected at every landing.
            let (y, yp) = (ida.y().to_vec(), ida.yp().to_vec());
            let mut hybrid_missed = false;
            if ida.system().hybrid_count() > 0 {
                let values = ida.system().hybrid_values(t, &y, &yp);
                hybrid_scale.resize(values.len(), 0.0);
                for (scale, [v, _, limit]) in hybrid_scale.iter_mut().zip(&values) {
                    *scale = scale.max(v.abs()).max(limit.abs());
                }
                let (rtol, atol) = (s.rtol, s.atol);
                let scales = &hybrid_scale;
                let tolerance = |k: usize, _: [f64; 3]| 10.0 * (atol + rtol * scales[k]);
                let missed = super::hybrid::missed(ida.system(), &values, &tolerance);
                if !missed.is_empty() {
                    let switches = super::hybrid::settle(ida.system(), t, &y, &yp, &missed);
                    outcome.hybrid_switches += switches.changed.len();
                    hybrid_missed = !switches.changed.is_empty() || switches.branches_changed;
                }
            }
            if ida.system().check_modes(t, &y, &yp) || hybrid_missed {
                outcome.mode_switches += 1;
                let tout1 = t + s.step;
                if let Err(e) = restarts.at(&mut ida, &mut outcome.stats, t, y, yp, tout1, true) {
                    fail(&mut ida, e, &mut outcome, t);
                    break 'run;
                }
            }
        }
        if t >= tout && sampling {
            record(
                &mut ida,
                tout,
                None,
                true,
                &mut outcome,
                &mut marks,
                &mut trace,
            );
        }
        progress(t);
    }
    if outcome.failure.is_none() {
        outcome.stats = outcome.stats.plus(&ida.stats());
        if marks.last().is_none_or(|m| m.t < t) || sampling {
            record(
                &mut ida,
                t,
                None,
                false,
                &mut outcome,
                &mut marks,
                &mut trace,
            );
        }
    }
    // Statistics that say the run is not to be trusted to its tolerance, in the model's names.
    let name_of = |i: usize| {
        r.y_vars
            .get(i)
            .map(|&k| r.dae.variables[k].name.clone())
            .unwrap_or_else(|| format!("unknown {i}"))
    };
    let st = &outcome.stats;
    if st.steps >= 100 && st.error_test_fails * 5 >= st.steps {
        let worst = fails_by_unknown.iter().max_by_key(|(_, &c)| c);
        outcome.warnings.push(format!(
            "IDA's local error test failed in {} of {} steps{}: the step size is fighting a switch or a steep stretch there, and the results may be less accurate than rtol; `--verify` estimates by how much",
            st.error_test_fails,
            st.steps,
            worst
                .map(|(&i, &c)| format!(", {c} of them limited by `{}`", name_of(i)))
                .unwrap_or_default()
        ));
    }
    if st.steps >= 100 && st.nonlinear_conv_fails * 5 >= st.steps {
        outcome.warnings.push(format!(
            "IDA's Newton iteration failed to converge in {} of {} steps: the equations are stiff or nearly singular along the run; `--verify` estimates the effect",
            st.nonlinear_conv_fails, st.steps
        ));
    }
    if st.steps >= 100 && outcome.mode_switches * 4 >= st.steps as usize {
        outcome.warnings.push(format!(
            "the run restarted {} times in {} steps at switches (abs, sign, min, max or a friction's stick and slip): a mode is chattering; `--verify` estimates the effect",
            outcome.mode_switches, st.steps
        ));
    }
    if req.periodic.is_some() {
        outcome.settle = Some(Settle {
            settled,
            time: t,
            periods: revolutions,
            method: "settling",
            residual: None,
            newton_iterations: 0,
            periods_integrated: revolutions,
            floquet_multipliers: Vec::new(),
            estimated_error: req
                .periodic
                .and_then(|per| settling_error(&history, per, req.measures)),
            note: None,
        });
    }
    outcome.measures = final_measures(req, &plan, &marks, &trace, t0, r, p);
    outcome
        .warnings
        .extend(nonfinite_warnings(&outcome.measures, req, t));
    outcome.final_state = ida.y()[..n_model].to_vec();
    if !last_revolution_scale.is_empty() {
        outcome.state_scale = last_revolution_scale;
    }
    outcome
        .timings
        .push((vector_threads.integrate_label(), clock.elapsed()));
    Ok(outcome)
}

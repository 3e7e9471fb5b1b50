//! Transient analysis: IDA from the start point to the stop time, sampled every `step`.
//!
//! Contract: the run starts from a consistent point (the states from [`Prepared::start_point`],
//! the rest solved, then IDACalcIC), stops exactly at every waveform breakpoint and restarts
//! there with fresh consistent values (a staircase step is not smeared), and samples the
//! outputs at consistent points. When IDA fails the outcome keeps every sample taken so far
//! and says when, and which equation went non-finite if one did. Never panics on a model that
//! `prepare` accepted.

use super::Prepared;
use crate::equations::tape::{Slot, Tape};
use crate::expr::Expr;
use crate::solver::system::CompiledDae;
use crate::solver::{Ida, IdaError, Options, Stats};
use crate::validate::Analysis;

/// Integration settings of one transient run, in SI units.
#[derive(Clone, Debug, PartialEq)]
pub struct Settings {
    pub start: f64,
    pub stop: f64,
    pub step: f64,
    pub rtol: f64,
    pub atol: f64,
    pub max_step: Option<f64>,
    /// Algebraic unknowns in IDA's local error test too (default: only the states; outputs are
    /// recomputed from the states at consistent points, and friction switches in algebraic
    /// unknowns would otherwise dictate the step size).
    pub error_test_all: bool,
}

pub const DEFAULT_RTOL: f64 = 1e-6;
pub const DEFAULT_ATOL: f64 = 1e-9;

impl Settings {
    pub fn of(a: &Analysis) -> Settings {
        Settings {
            start: a.start,
            stop: a.stop,
            step: a.step,
            rtol: a.rtol.unwrap_or(DEFAULT_RTOL),
            atol: a.atol.unwrap_or(DEFAULT_ATOL),
            max_step: a.max_step,
            error_test_all: a.error_test_all,
        }
    }
}

/// Why a run ended early.
#[derive(Clone, Debug)]
pub struct Failure {
    pub error: IdaError,
    /// Time of the last sample kept.
    pub last_good: f64,
    /// The equation whose residual was first non-finite, and when.
    pub nonfinite: Option<(f64, String)>,
    /// The unknown with the largest local error estimate when IDA gave up.
    pub limiting: Option<String>,
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.error)?;
        if let Some((t, eq)) = &self.nonfinite {
            write!(
                f,
                "; the residual of `{eq}` was not finite at t = {t:.6e} s"
            )?;
        }
        write!(f, "; samples up to t = {:.6e} s are kept", self.last_good)
    }
}

#[derive(Clone, Debug)]
pub struct Outcome {
    pub columns: Vec<String>,
    pub times: Vec<f64>,
    /// One row per sample time, one value per column.
    pub rows: Vec<Vec<f64>>,
    pub stats: Stats,
    /// (time, event index, direction) of every event function zero crossing.
    pub events: Vec<(f64, usize, i32)>,
    pub failure: Option<Failure>,
    /// Samples whose consistent point could not be refined (IDA's interpolated values used).
    pub unrefined_samples: usize,
    /// Restarts where a non-smooth function (abs, min, max...) changed branch.
    pub mode_switches: usize,
}

/// Restarts IDA at `t` from the states in `y`: the algebraic unknowns and the derivatives are
/// solved by the projection (robust at sharp friction switches), IDACalcIC only if that fails.
fn restart(
    ida: &mut Ida<CompiledDae>,
    t: f64,
    mut y: Vec<f64>,
    mut yp: Vec<f64>,
    tout1: f64,
) -> Result<(), IdaError> {
    let projected = ida.system().project(t, &mut y, &mut yp).is_some();
    ida.reinit(t, &y, &yp)?;
    if projected {
        Ok(())
    } else {
        ida.calc_ic(tout1)
    }
}

/// Projection costs n^3 per sample; beyond this size samples use IDA's interpolated values.
const PROJECT_LIMIT: usize = 400;

/// Runs one transient. `outputs` are dotted names (`cutter.v`); `events` are expressions whose
/// zero crossings are located and reported; `progress` is called with the time reached.
pub fn run(
    p: &Prepared,
    s: &Settings,
    outputs: &[String],
    events: &[Expr],
    progress: &mut dyn FnMut(f64),
) -> Result<Outcome, String> {
    let r = &p.reduced;
    let exprs = outputs
        .iter()
        .map(|o| p.expr_of(o))
        .collect::<Result<Vec<_>, _>>()?;
    let slot = |k: usize| r.slots.get(k).copied().unwrap_or(Slot::Const(f64::NAN));
    let mut out_tape = Tape::compile(&exprs, &slot)?;
    let mut system = CompiledDae::new(r, events)?;
    let n = r.y_vars.len();
    let start = p.start_point();
    let (mut y, mut yp) = (start.y, start.yp);
    let t0 = s.start;
    let mut unrefined = 0;
    // Branches of abs/sign/min/max from the start point, made consistent, then checked again.
    system.init_modes(t0, &y, &yp);
    if system.project(t0, &mut y, &mut yp).is_none() {
        unrefined += 1;
    }
    system.init_modes(t0, &y, &yp);
    let _ = system.project(t0, &mut y, &mut yp);
    let modes = system.mode_count();
    let mut opts = Options::new(n, s.rtol, s.atol);
    opts.max_step = s.max_step;
    opts.suppress_algebraic = !s.error_test_all;
    // Angles wind up to thousands of radians; their error is measured against one radian.
    opts.scale = r
        .y_vars
        .iter()
        .zip(&r.differential)
        .map(|(&k, &state)| {
            (state && r.dae.variables[k].dim == Some(crate::units::Dim::NONE)).then_some(1.0)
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
        columns: outputs.to_vec(),
        times: Vec::new(),
        rows: Vec::new(),
        stats: Stats::default(),
        events: Vec::new(),
        failure: None,
        unrefined_samples: 0,
        mode_switches: 0,
    };
    let fail = |ida: &mut Ida<CompiledDae>, error: IdaError, outcome: &mut Outcome| {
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
            last_good: outcome.times.last().copied().unwrap_or(t0),
            nonfinite,
            limiting,
        });
        outcome.stats = outcome.stats.plus(&ida.stats());
    };
    if let Err(e) = ida.calc_ic(first_out) {
        fail(&mut ida, e, &mut outcome);
        return Ok(outcome);
    }
    let mut values = vec![0.0; outputs.len()];
    let mut sample = |ida: &mut Ida<CompiledDae>, t: f64, outcome: &mut Outcome| {
        let (mut ys, mut yps) = (ida.y().to_vec(), ida.yp().to_vec());
        if n <= PROJECT_LIMIT {
            let (y0, yp0) = (ys.clone(), yps.clone());
            if ida.system().project(t, &mut ys, &mut yps).is_none() {
                ys = y0;
                yps = yp0;
                outcome.unrefined_samples += 1;
            }
        }
        out_tape.eval(t, &ys, &yps, &mut values);
        outcome.times.push(t);
        outcome.rows.push(values.clone());
    };
    sample(&mut ida, t0, &mut outcome);
    outcome.unrefined_samples += unrefined;
    let breakpoints: Vec<f64> = r
        .dae
        .breakpoints
        .iter()
        .copied()
        .filter(|&b| b > t0 && b <= s.stop)
        .collect();
    let mut next_bp = 0;
    let (mut burst, mut last_switch) = (0usize, f64::NEG_INFINITY);
    let steps = ((s.stop - t0) / s.step).round().max(1.0) as usize;
    let mut t = t0;
    for k in 1..=steps {
        let tout = if k == steps {
            s.stop
        } else {
            t0 + k as f64 * s.step
        };
        while t < tout {
            let stop_at = breakpoints.get(next_bp).copied().filter(|&b| b <= tout);
            ida.set_stop_time(stop_at.unwrap_or(s.stop));
            let reached = match ida.solve_until(tout) {
                Ok(reached) => reached,
                Err(e) => {
                    fail(&mut ida, e, &mut outcome);
                    return Ok(outcome);
                }
            };
            t = reached.t;
            if !reached.root && stop_at.is_none() {
                // IDA_NORMAL returns at tout unless a stop or a root came first.
                t = t.max(tout);
            }
            if reached.root {
                let mut switched = false;
                for (i, dir) in ida.root_info().into_iter().enumerate() {
                    if dir == 0 {
                        continue;
                    }
                    if i < modes {
                        ida.system().set_mode(i, dir);
                        switched = true;
                    } else {
                        outcome.events.push((t, i - modes, dir));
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
                    if burst > 100 {
                        let e = IdaError::Failed {
                            flag: "chattering".into(),
                            meaning: "a non-smooth function (abs, sign, min, max) keeps switching at the same instant",
                            t,
                            h: 0.0,
                        };
                        fail(&mut ida, e, &mut outcome);
                        return Ok(outcome);
                    }
                    // Restart on the new branch: fresh algebraic values and derivatives.
                    let (y, yp) = (ida.y().to_vec(), ida.yp().to_vec());
                    outcome.stats = outcome.stats.plus(&ida.stats());
                    let restarted = restart(&mut ida, t, y, yp, tout.max(t + 1e-9 * s.step));
                    if let Err(e) = restarted {
                        fail(&mut ida, e, &mut outcome);
                        return Ok(outcome);
                    }
                }
                continue;
            }
            if let Some(b) = stop_at {
                if t >= b {
                    next_bp += 1;
                    // The input jumps here: restart from the states with fresh algebraic values.
                    let (y, yp) = (ida.y().to_vec(), ida.yp().to_vec());
                    let next = (b + s.step).min(s.stop.max(b + s.step));
                    ida.system().init_modes(b, &y, &yp);
                    outcome.stats = outcome.stats.plus(&ida.stats());
                    let restarted = restart(&mut ida, b, y, yp, next);
                    if let Err(e) = restarted {
                        fail(&mut ida, e, &mut outcome);
                        return Ok(outcome);
                    }
                    t = b;
                }
            }
        }
        // A branch that disagrees with its argument (a crossing the root finder missed, or a
        // function that started at its kink) is corrected before the sample is taken.
        let (y, yp) = (ida.y().to_vec(), ida.yp().to_vec());
        if ida.system().check_modes(tout, &y, &yp) {
            outcome.mode_switches += 1;
            outcome.stats = outcome.stats.plus(&ida.stats());
            if let Err(e) = restart(&mut ida, tout, y, yp, tout + s.step) {
                fail(&mut ida, e, &mut outcome);
                return Ok(outcome);
            }
        }
        sample(&mut ida, tout, &mut outcome);
        progress(tout);
    }
    outcome.stats = outcome.stats.plus(&ida.stats());
    Ok(outcome)
}

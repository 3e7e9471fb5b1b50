//! Restarting IDA within a run: after an event changes a branch, an input jumps or states are
//! reset, from a consistent point, with a first step that the kind of restart decides.
//!
//! Contract: [`Restarts::at`] adds IDA's counts so far to the run's, leaves IDA reinitialized
//! at `t` on a consistent point (the projection, else IDACalcIC), sets whether the error test
//! watches the stuck frictions' holding forces, and keeps a [`WarmRestart`] when the first step
//! came from the step before, so that the run can make the same restart again with IDA's own
//! first step when that one fails.

use super::PROJECT_LIMIT;
use crate::solver::system::CompiledDae;
use crate::solver::{Ida, IdaError, Stats};

/// Restarts IDA at `t` from the states in `y`: the algebraic unknowns and the derivatives are
/// solved by the projection (robust at sharp friction switches), IDACalcIC only if that fails.
///
/// `warm_step`: only a branch changed (a sign, a friction's direction), and the states and
/// their time scales go on as before, so IDA's first step is a fraction of the last one instead
/// of its own guess from the derivatives (0.001 of the distance to the next output, cut to
/// `0.5 / |y'|`): on the clipper that guess was 10^3 times too small, and each of its four
/// restarts a revolution spent about a dozen steps doubling back to its size. After an input's
/// jump or a reset of the states the old step says nothing, and IDA chooses.
fn restart(
    ida: &mut Ida<CompiledDae>,
    t: f64,
    mut y: Vec<f64>,
    mut yp: Vec<f64>,
    tout1: f64,
    warm_step: bool,
    warm: &mut Option<WarmRestart>,
) -> Result<(), IdaError> {
    let projected = y.len() <= PROJECT_LIMIT && ida.system().project(t, &mut y, &mut yp).is_some();
    let h = if warm_step {
        RESTART_STEP_FRACTION * ida.last_step().abs()
    } else {
        0.0
    };
    let h = if h.is_finite() { h } else { 0.0 };
    ida.set_init_step(h);
    ida.reinit(t, &y, &yp)?;
    if !projected {
        ida.calc_ic(tout1)?;
    }
    *warm = (h > 0.0).then(|| WarmRestart {
        t,
        y: ida.y().to_vec(),
        yp: ida.yp().to_vec(),
    });
    Ok(())
}

/// A restart whose first step came from the step before it, kept until IDA returns from it:
/// when IDA fails there (the error test failing ten times from that step: a fast transient the
/// old step size knew nothing of), the same restart is made again with IDA's own first step.
pub(super) struct WarmRestart {
    pub t: f64,
    pub y: Vec<f64>,
    pub yp: Vec<f64>,
}

/// The first step after a restart at a branch change, as a fraction of the last step before it.
/// Order 1 on a step the higher orders took fails the error test, and an accepted long first
/// step carries its order-1 error on: measured on the clipper's 0.6 s run (callgrind, and
/// `--verify`'s estimate of the sampled cutter speed's error, of its range), 0.25 took 339 M
/// instructions (1.8e-4), 0.03 324 M (9.3e-5), 0.01 331 M (4.4e-5), 0.003 333 M (9.5e-5), and
/// IDA's own guess, with the rest unchanged, far more (the previous binary: 509 M, 2.8e-5);
/// 0.01 also took the fewest on the ch5 steady run and on a sweep at rtol 1e-8.
const RESTART_STEP_FRACTION: f64 = 0.01;

/// A run's restarts: the one whose first step came from the step before (until IDA returns
/// from it), and whether the error test leaves algebraic unknowns out.
pub(super) struct Restarts {
    pub warm: Option<WarmRestart>,
    suppress_algebraic: bool,
}

impl Restarts {
    pub fn new(suppress_algebraic: bool) -> Restarts {
        Restarts {
            warm: None,
            suppress_algebraic,
        }
    }

    /// IDA's counts so far added to `stats` (IDAReInit starts them again), then [`restart`],
    /// then the holding forces watched.
    #[allow(clippy::too_many_arguments)]
    pub fn at(
        &mut self,
        ida: &mut Ida<CompiledDae>,
        stats: &mut Stats,
        t: f64,
        y: Vec<f64>,
        yp: Vec<f64>,
        tout1: f64,
        warm_step: bool,
    ) -> Result<(), IdaError> {
        *stats = stats.plus(&ida.stats());
        restart(ida, t, y, yp, tout1, warm_step, &mut self.warm)?;
        self.watch_holding_forces(ida);
        Ok(())
    }

    /// While a friction is stuck its holding force (algebraic) decides when it breaks away:
    /// the error test watches it, or IDA's long steps through a stuck phase would interpolate
    /// it and find the break-away late (measured: 4 ms late on models/friction/brake.json).
    pub fn watch_holding_forces(&self, ida: &mut Ida<CompiledDae>) {
        if self.suppress_algebraic {
            let stuck = ida.system().any_stuck();
            ida.set_suppress_algebraic(!stuck);
        }
    }
}

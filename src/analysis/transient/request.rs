//! What a transient run is asked: its integration settings (with the accuracy rule that
//! derives a periodic analysis's tolerances from its `periodic.rtol`) and the request (outputs,
//! events, measures, the periodic stop, a warm start, what a study or shooting needs).
//!
//! Contract: plain data and the rule; nothing here runs anything.

use crate::expr::Expr;
use crate::validate::{Analysis, Measure, Periodic};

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
    /// Some(true): faer's sparse LU; Some(false): SUNDIALS' dense LU; None: by size.
    pub sparse: Option<bool>,
    /// Threads for IDA's vector operations (1 or 2); None: by size, the thread budget and
    /// the machine's load ([`crate::threads::vector_threads_for`]).
    pub vector_threads: Option<usize>,
}

pub const DEFAULT_RTOL: f64 = 1e-6;
pub const DEFAULT_ATOL: f64 = 1e-9;

/// The accuracy rule: a periodic analysis that leaves `rtol` out integrates at
/// `periodic.rtol / PERIODIC_TOLERANCE_RATIO`, and `atol` at 1e-3 of that (in SI units), so that
/// its measures are right to `periodic.rtol`. Measured on the 26 independent clipper sets
/// (docs/engine.md, "The accuracy rule"): at periodic.rtol 1e-5, solver rtol 1e-8 gives P, f and
/// I within 3.6e-7; rtol 3.3e-7 left one slow set (multiplier 0.92) 1e-4 off.
pub const PERIODIC_TOLERANCE_RATIO: f64 = 1000.0;

impl Settings {
    /// The solver rtol an analysis gets: its own, else the accuracy rule's for a periodic one,
    /// else the default.
    pub fn rtol_for(a: &Analysis) -> f64 {
        match (a.rtol, &a.periodic) {
            (Some(r), _) => r,
            (None, Some(per)) => (per.rtol / PERIODIC_TOLERANCE_RATIO).min(DEFAULT_RTOL),
            (None, None) => DEFAULT_RTOL,
        }
    }
    pub fn atol_for(a: &Analysis) -> f64 {
        match (a.atol, &a.periodic) {
            (Some(x), _) => x,
            (None, Some(_)) => (Self::rtol_for(a) * 1e-3).min(DEFAULT_ATOL),
            (None, None) => DEFAULT_ATOL,
        }
    }
    /// Whether the tolerances come from the accuracy rule (said in the report).
    pub fn from_accuracy_rule(a: &Analysis) -> bool {
        a.periodic.is_some() && (a.rtol.is_none() || a.atol.is_none())
    }

    pub fn of(a: &Analysis) -> Settings {
        Settings {
            start: a.start,
            stop: a.stop,
            step: a.step,
            rtol: a.rtol.unwrap_or_else(|| Self::rtol_for(a)),
            atol: a.atol.unwrap_or_else(|| Self::atol_for(a)),
            max_step: a.max_step,
            error_test_all: a.error_test_all,
            sparse: a.sparse,
            vector_threads: None,
        }
    }
}

/// What a run computes besides integrating.
#[derive(Clone, Copy, Default)]
pub struct Request<'a> {
    /// Dotted names sampled every `step` into `rows`.
    pub outputs: &'a [String],
    /// Expressions over the reduced system's variables whose zero crossings are reported.
    pub events: &'a [Expr],
    pub measures: &'a [Measure],
    pub periodic: Option<&'a Periodic>,
    /// Sample every `step` even without outputs (false: only what the measures need).
    pub keep_samples: bool,
    /// Start from this state (a previous run's `final_state` of the same model, perhaps with
    /// other parameter values) instead of the components' start values.
    pub warm_start: Option<&'a [f64]>,
    /// The neighbouring run's return map: shooting's first Jacobian instead of finite
    /// differences (a revolution per state).
    pub warm_return_map: Option<&'a crate::analysis::shooting::ReturnMap>,
    /// Stop at the end of this many revolutions of the periodic angle, settled or not (the
    /// shooting method's return map).
    pub revolutions: Option<usize>,
    /// The warm start lies on the periodic angle's section (where a revolution ends).
    pub starts_on_section: bool,
    /// Visit every `step` even without outputs, so that [`Outcome::state_scale`] sees the
    /// states' sizes over the whole revolution, not only at its ends.
    pub sample_states: bool,
    /// A run of a study (a target's or a sweep's): a periodic analysis's measures take their
    /// default windows over one revolution of the cycle found, as a continued point's do,
    /// instead of `periods`.
    pub in_study: bool,
}

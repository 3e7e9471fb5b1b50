//! What a transient run gives: its samples, measures, statistics, how a periodic run ended,
//! why a run failed, and where it ended (a warm start for a neighbouring run).
//!
//! Contract: plain data with their JSON forms; a measure's value serializes NaN as "NaN" and
//! a window that never completed as `null`. Nothing here runs or prints.

use crate::solver::{IdaError, Stats};
use crate::validate::Stat;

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

impl Failure {
    /// Whether the run was stopped from outside (SIGINT, SIGTERM) rather than by the solver.
    pub fn interrupted(&self) -> bool {
        matches!(&self.error, IdaError::Failed { flag, .. } if flag == "interrupted")
    }
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if let (true, IdaError::Failed { t, .. }) = (self.interrupted(), &self.error) {
            return write!(
                f,
                "interrupted at t = {t:.6e} s (SIGINT or SIGTERM); samples up to t = {:.6e} s are kept",
                self.last_good
            );
        }
        write!(f, "{}", self.error)?;
        if let Some((t, eq)) = &self.nonfinite {
            write!(
                f,
                "; the residual of `{eq}` was not finite at t = {t:.6e} s"
            )?;
        }
        if let Some(v) = &self.limiting {
            write!(f, "; the step was limited by the local error of `{v}`")?;
        }
        write!(f, "; samples up to t = {:.6e} s are kept", self.last_good)
    }
}

/// A measure's value at the end of a run.
#[derive(Clone, Debug)]
pub struct MeasureValue {
    pub name: String,
    pub stat: Stat,
    /// In SI units (Hz for a frequency); NaN when its window was never complete, and NaN or
    /// infinite when the quantity was (never a NaN sample skipped).
    pub value: f64,
    /// Display unit of the value.
    pub unit: String,
    /// The window it was taken over, in seconds.
    pub from: f64,
    pub to: f64,
    /// False: the window never completed (JSON `null`, as opposed to "NaN" for a value that
    /// was computed and is not a number).
    pub complete: bool,
}

impl serde::Serialize for MeasureValue {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let mut st = s.serialize_struct("MeasureValue", 7)?;
        st.serialize_field("name", &self.name)?;
        st.serialize_field("stat", &self.stat)?;
        st.serialize_field(
            "value",
            &crate::output::json_measure(self.value, self.complete),
        )?;
        st.serialize_field("unit", &self.unit)?;
        st.serialize_field("from", &self.from)?;
        st.serialize_field("to", &self.to)?;
        st.serialize_field("complete", &self.complete)?;
        st.end()
    }
}

/// How a periodic run ended.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Settle {
    /// False: `stop` came first.
    pub settled: bool,
    /// When the run stopped.
    pub time: f64,
    /// Whole revolutions of the periodic angle completed in the reported run.
    pub periods: usize,
    /// Which method found the steady state: "shooting" (Newton on the return map) or
    /// "settling" (a transient run until the measures stop changing).
    pub method: &'static str,
    /// Shooting: the estimated distance of the reported cycle from the true one, the largest
    /// over the states of |Newton step| / the state's size.
    pub residual: Option<f64>,
    /// Shooting: Newton iterations on the return map.
    pub newton_iterations: usize,
    /// Revolutions integrated in all (run-in, Newton, Jacobians, the reported periods).
    pub periods_integrated: usize,
    /// Shooting: the cycle's Floquet multipliers (re, im), largest magnitude first. The cycle
    /// is stable when every magnitude is below 1.
    pub floquet_multipliers: Vec<[f64; 2]>,
    /// Settling: the change that the contraction between periods says is still to come,
    /// relative to each measure's size (the largest over the measures).
    pub estimated_error: Option<f64>,
    /// Why shooting was not used, or failed, when the answer is by settling.
    pub note: Option<String>,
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
    /// Mode changes of the stick-slip frictions (each friction counted once per event).
    pub hybrid_switches: usize,
    /// Events of the model's components that reset states (`events` of a definition).
    pub resets: usize,
    pub measures: Vec<MeasureValue>,
    pub settle: Option<Settle>,
    /// The model's unknowns (IDA's `y`, without the measures' integrals) where the run ended:
    /// a warm start for a neighbouring run.
    pub final_state: Vec<f64>,
    /// Shooting: the return map's Jacobian at the cycle found, the first Jacobian of a
    /// neighbouring run that starts from [`Outcome::warm_start`].
    pub return_map: Option<std::sync::Arc<crate::analysis::shooting::ReturnMap>>,
    /// Per model unknown, the largest magnitude it had at the samples and marks of the last
    /// whole revolution (of the whole run when none completed; filled only for a periodic
    /// run): the scale the shooting method weighs its residual with.
    pub state_scale: Vec<f64>,
    /// Wall time of the run's stages (tapes and start point, integration).
    pub timings: Vec<(&'static str, std::time::Duration)>,
    /// What the reader must know about the numbers (a measure that is not a number, ...), in
    /// the model's terms.
    pub warnings: Vec<String>,
}

impl Outcome {
    /// Where this run ended, to start a neighbouring run from.
    pub fn warm_start(&self) -> WarmStart {
        WarmStart {
            state: self.final_state.clone(),
            return_map: self.return_map.clone(),
        }
    }

    pub fn measure(&self, name: &str) -> Option<f64> {
        self.measures
            .iter()
            .find(|m| m.name == name)
            .map(|m| m.value)
    }
}

/// Where a neighbouring run ended (a sweep's previous point, a target's nearest iteration):
/// its state, and for a periodic run the return map's Jacobian at its cycle.
#[derive(Clone, Debug, Default)]
pub struct WarmStart {
    pub state: Vec<f64>,
    pub return_map: Option<std::sync::Arc<crate::analysis::shooting::ReturnMap>>,
}

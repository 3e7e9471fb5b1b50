//! How many threads bondsim may use: one setting for all its parallelism.
//!
//! Contract: the budget comes from, in order, `--threads N` (the CLI passes it to
//! [`configure`]), `BONDSIM_THREADS`, `RAYON_NUM_THREADS`, `OMP_NUM_THREADS`, and otherwise the
//! machine's cores; a value that is not a whole number from 1 is an error naming the variable
//! (`RAYON_NUM_THREADS=0` keeps rayon's meaning, "the default"). A sweep's points run on the
//! budget's threads, and then each solve's vector operations run on one: parallelism across
//! points comes first. A single solve of [`THREADED_VECTORS_FROM`] unknowns or more runs its vector
//! operations on two threads when the budget was set to two or more, or, with no setting, when
//! the machine looks idle (its load average under half a core): two OpenMP threads on a
//! loaded machine made a 10^4-mass chain 4 to 35 times slower than one.

use std::sync::OnceLock;

/// From this many unknowns on, IDA's vector operations may run on two threads: measured on the
/// chain on an idle machine, 6000 unknowns break even, 20 000 integrate 14 % faster and 200 000
/// about 25 % (benches/README.md).
pub const THREADED_VECTORS_FROM: usize = 10_000;

/// Where the budget came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Source {
    Flag,
    Env(&'static str),
    Machine,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Budget {
    pub threads: usize,
    pub source: Source,
}

static BUDGET: OnceLock<Budget> = OnceLock::new();

/// The variables read, in order of precedence.
const VARIABLES: [&str; 3] = ["BONDSIM_THREADS", "RAYON_NUM_THREADS", "OMP_NUM_THREADS"];

/// The budget from a flag (None: not given) and the environment.
pub fn resolve(
    flag: Option<usize>,
    env: impl Fn(&str) -> Option<String>,
) -> Result<Budget, String> {
    if let Some(n) = flag {
        if n == 0 {
            return Err("--threads must be at least 1".into());
        }
        return Ok(Budget {
            threads: n,
            source: Source::Flag,
        });
    }
    for var in VARIABLES {
        let Some(text) = env(var) else { continue };
        let text = text.trim();
        match text.parse::<usize>() {
            Ok(0) if var == "RAYON_NUM_THREADS" => continue,
            Ok(n) if n >= 1 => {
                return Ok(Budget {
                    threads: n,
                    source: Source::Env(var),
                })
            }
            _ => {
                return Err(format!(
                    "{var}={text:?} is not a number of threads: give a whole number from 1 \
                     (or unset it)"
                ))
            }
        }
    }
    Ok(Budget {
        threads: std::thread::available_parallelism().map_or(1, |c| c.get()),
        source: Source::Machine,
    })
}

/// Sets the budget once, before any parallel work (the CLI, after reading its flags).
pub fn configure(flag: Option<usize>) -> Result<Budget, String> {
    let b = resolve(flag, |v| std::env::var(v).ok())?;
    Ok(*BUDGET.get_or_init(|| b))
}

/// The budget: as configured, or from the environment (an invalid variable counts as unset
/// here; the CLI reports it through [`configure`]).
pub fn budget() -> Budget {
    *BUDGET.get_or_init(|| {
        resolve(None, |v| std::env::var(v).ok()).unwrap_or(Budget {
            threads: 1,
            source: Source::Machine,
        })
    })
}

/// How many threads one solve gives IDA's vector operations, and why.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VectorThreads {
    /// Fewer than [`THREADED_VECTORS_FROM`] unknowns: one.
    Small,
    /// Set by the caller (`Settings::vector_threads`).
    Asked(usize),
    /// A sweep's points already run in parallel: one each.
    InSweep,
    /// The thread budget is one.
    BudgetOne,
    /// No thread setting, and the machine is busy: one.
    Busy,
    Two,
}

impl VectorThreads {
    pub fn threads(self) -> usize {
        match self {
            VectorThreads::Asked(n) => n.clamp(1, 2),
            VectorThreads::Two => 2,
            _ => 1,
        }
    }

    /// The integration's line in `bondsim run --timings`.
    pub fn integrate_label(self) -> &'static str {
        match self {
            _ if self.threads() == 2 => {
                "integrate (IDA, vector operations on 2 threads) and sample"
            }
            VectorThreads::InSweep => {
                "integrate (IDA, vector operations on 1 thread: the sweep's points run in parallel) and sample"
            }
            VectorThreads::BudgetOne => {
                "integrate (IDA, vector operations on 1 thread: the thread budget is 1) and sample"
            }
            VectorThreads::Busy => {
                "integrate (IDA, vector operations on 1 thread: the machine is busy; --threads 2 insists) and sample"
            }
            _ => "integrate (IDA) and sample",
        }
    }
}

/// The threads one solve of `n` unknowns should give IDA's vector operations.
pub fn vector_threads_for(n: usize) -> VectorThreads {
    if n < THREADED_VECTORS_FROM {
        return VectorThreads::Small;
    }
    if rayon::current_thread_index().is_some() {
        return VectorThreads::InSweep;
    }
    let b = budget();
    if b.threads < 2 {
        return VectorThreads::BudgetOne;
    }
    if b.source == Source::Machine && !machine_is_idle() {
        return VectorThreads::Busy;
    }
    VectorThreads::Two
}

/// The 1-minute load average below half a core: nobody else wants the second one.
fn machine_is_idle() -> bool {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<f64>().ok())
        .is_some_and(|load| load < 0.5)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env<'a>(vars: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |v| {
            vars.iter()
                .find(|(k, _)| *k == v)
                .map(|(_, x)| x.to_string())
        }
    }

    #[test]
    fn the_flag_then_the_variables_in_order() {
        let all = [
            ("BONDSIM_THREADS", "3"),
            ("RAYON_NUM_THREADS", "5"),
            ("OMP_NUM_THREADS", "7"),
        ];
        assert_eq!(resolve(Some(2), env(&all)).unwrap().threads, 2);
        let b = resolve(None, env(&all)).unwrap();
        assert_eq!((b.threads, b.source), (3, Source::Env("BONDSIM_THREADS")));
        assert_eq!(resolve(None, env(&all[1..])).unwrap().threads, 5);
        assert_eq!(resolve(None, env(&all[2..])).unwrap().threads, 7);
        // Rayon's 0 is "the default": the next variable decides.
        let b = resolve(
            None,
            env(&[("RAYON_NUM_THREADS", "0"), ("OMP_NUM_THREADS", "1")]),
        )
        .unwrap();
        assert_eq!((b.threads, b.source), (1, Source::Env("OMP_NUM_THREADS")));
        assert_eq!(resolve(None, env(&[])).unwrap().source, Source::Machine);
    }

    #[test]
    fn a_value_that_is_not_a_count_is_an_error_naming_it() {
        for bad in ["0", "two", "-1", ""] {
            let e = resolve(None, env(&[("BONDSIM_THREADS", bad)])).unwrap_err();
            assert!(e.starts_with("BONDSIM_THREADS="), "{e}");
        }
        assert!(resolve(Some(0), env(&[])).is_err());
    }
}

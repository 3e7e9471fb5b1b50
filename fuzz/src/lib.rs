//! Shared by the fuzz targets: the big-stack runner, the checks every target makes of a report,
//! and the structure-aware model generator ([`gen`]).

pub mod exprcheck;
pub mod gen;

/// The CLI's work-thread stack (`src/main.rs`): expression trees are walked recursively, and a
/// library caller with deep trees needs a stack as large (ARCHITECTURE.md, "Invariants").
pub const STACK: usize = 256 << 20;

type Job = Box<dyn FnOnce() + Send>;

/// Runs `f(input)` on a worker thread with the CLI's stack (one thread for the whole run: a
/// thread per input spent 90 us in mmap), with rayon's pool built the way the CLI builds it.
/// A panic there aborts the process through libFuzzer's panic hook, with the worker's backtrace.
pub fn on_big_stack<T: Send + 'static, R: Send + 'static>(input: T, f: fn(T) -> R) -> R {
    use std::sync::{mpsc, Mutex, OnceLock};
    static WORKER: OnceLock<Mutex<mpsc::Sender<Job>>> = OnceLock::new();
    let worker = WORKER.get_or_init(|| {
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .stack_size(STACK)
            .build_global();
        let (tx, rx) = mpsc::channel::<Job>();
        std::thread::Builder::new()
            .name("bondsim-fuzz-work".into())
            .stack_size(STACK)
            .spawn(move || {
                for job in rx {
                    job();
                }
            })
            .expect("spawn the work thread");
        Mutex::new(tx)
    });
    let (done_tx, done_rx) = mpsc::sync_channel(1);
    let job: Job = Box::new(move || {
        let _ = done_tx.send(f(input));
    });
    worker
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .send(job)
        .expect("the work thread runs");
    done_rx.recv().expect("the work thread answers")
}

/// Text that reaches the terminal: no control character but newline and tab.
pub fn assert_no_controls(what: &str, s: &str) {
    if let Some(c) = s
        .chars()
        .find(|&c| c.is_control() && c != '\n' && c != '\t')
    {
        panic!(
            "{what}: control character U+{:04X} unescaped in {s:?}",
            c as u32
        );
    }
}

/// Renders a report as `bondsim check` does (text, then the `--json` form).
pub fn render_report(report: &bondsim::diagnostics::Report, source: &str) {
    let text = report.render("model.json", source);
    assert_no_controls("rendered report", &text);
    for d in &report.items {
        let _ = d.to_json(source).to_string();
    }
}

/// `bondsim check` on a text: check, then render every diagnostic.
pub fn check_and_render(text: &str) {
    let outcome = bondsim::check_source(text);
    if !outcome.report.has_errors() {
        assert!(
            outcome.base.is_some(),
            "no error, but no checked base model"
        );
    }
    render_report(&outcome.report, text);
}

/// What compiling a generated model came to, for the statistics of `examples/gen_stats.rs`.
#[derive(Clone, Debug, Default)]
pub struct CompileOutcome {
    /// The base model compiled (`bondsim run` would start).
    pub compiled: bool,
    /// `check` found no error.
    pub checked: bool,
    /// The error codes of the base model's compile (empty when it compiled).
    pub errors: Vec<&'static str>,
    /// The short transient ran (Some(true): to the end; Some(false): the solver failed).
    pub simulated: Option<bool>,
}

/// `BONDSIM_FUZZ_SIMULATE=0` leaves the transients out (compile only): a campaign past a known
/// slow-solver finding.
fn simulation_on() -> bool {
    static ON: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *ON.get_or_init(|| std::env::var("BONDSIM_FUZZ_SIMULATE").map_or(true, |v| v != "0"))
}

/// The `compile_model` target on one generated model: `check` and render, compile the base model,
/// compile each variant with the `--set` overrides, and when asked run the first transient.
pub fn compile_generated(m: &gen::GenModel) -> CompileOutcome {
    let mut out = CompileOutcome::default();
    let checked = bondsim::check_source(&m.json);
    out.checked = !checked.report.has_errors();
    if out.checked {
        assert!(
            checked.base.is_some(),
            "no error, but no checked base model"
        );
    }
    render_report(&checked.report, &m.json);
    let c = bondsim::compile_source(&m.json, None, &[]);
    render_report(&c.report, &m.json);
    out.errors = c
        .report
        .items
        .iter()
        .filter(|d| d.is_error())
        .map(|d| d.code.id())
        .collect();
    if let Some(p) = &c.prepared {
        out.compiled = true;
        assert!(
            !c.report.has_errors(),
            "compiled with errors: {}",
            c.report.render("model.json", &m.json)
        );
        let _ = p.start_point();
        if m.simulate && simulation_on() {
            if let Some(a) = p.model.analyses.iter().find(|a| a.kind == "transient") {
                let s = bondsim::analysis::transient::Settings::of(a);
                let r = bondsim::analysis::transient::run_analysis(p, a, &s, true, &mut |_| {});
                out.simulated = Some(r.is_ok_and(|o| o.failure.is_none()));
            }
        }
    } else {
        assert!(
            c.report.has_errors(),
            "neither compiled nor an error: {}",
            c.report.render("model.json", &m.json)
        );
    }
    // Check and compile agree on the base model: what checks clean, compiles (check runs
    // the same stages on it, and on the variants too).
    if out.checked {
        assert!(
            out.compiled,
            "check finds no error, but the compile does: {}",
            c.report.render("model.json", &m.json)
        );
    }
    for v in &m.variants {
        let c = bondsim::compile_source(&m.json, Some(v), &m.sets);
        render_report(&c.report, &m.json);
    }
    out
}

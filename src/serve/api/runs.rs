//! Runs: `POST /api/run` starts one analysis over its variants on a thread of its own; its
//! progress streams as server-sent events, and its result is kept for the page to fetch.
//!
//! Contract: at most `MAX_RUNS` at once (503 beyond), the count given back however a run ends;
//! each run has its own stop request (`interrupt::with_cancel`), and its result holds the
//! transient's samples, measures and energy audit as the library computes them for the CLI.

use super::files::model_dir;
use super::{Answer, Refusal, Reply, State, KEPT_RUNS, MAX_DRAWN, MAX_RUNS};
use crate::analysis::transient::{self, Outcome, Settings};
use crate::analysis::Prepared;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct RunRequest {
    text: String,
    #[serde(default)]
    file: Option<String>,
    analysis: String,
    /// None or empty: the base model.
    #[serde(default)]
    variants: Vec<String>,
    /// Top-level parameters set as `--set` sets them, after each variant's own settings.
    #[serde(default)]
    set: BTreeMap<String, String>,
}

/// One run of one analysis over its variants.
pub struct Run {
    id: u64,
    pub(super) cancel: Arc<AtomicBool>,
    progress: Mutex<Progress>,
    changed: Condvar,
}

#[derive(Default)]
struct Progress {
    /// Of the whole run, 0 to 1.
    fraction: f64,
    variant: Option<String>,
    result: Option<Value>,
}

impl Run {
    fn update(&self, f: impl FnOnce(&mut Progress)) {
        if let Ok(mut p) = self.progress.lock() {
            f(&mut p);
        }
        self.changed.notify_all();
    }

    pub(super) fn result_json(&self) -> Value {
        let p = self.progress.lock();
        match p.as_deref() {
            Ok(Progress {
                result: Some(r), ..
            }) => r.clone(),
            Ok(p) => {
                json!({ "id": self.id, "state": "running", "fraction": p.fraction, "variant": p.variant })
            }
            Err(_) => json!({ "id": self.id, "state": "failed", "error": "the run failed" }),
        }
    }

    /// Server-sent events until the run ends: `progress` (`{fraction, variant}`) as it moves,
    /// then `done` (`{id, state}`; the result is at `/api/run/ID`).
    pub(super) fn stream(&self, request: tiny_http::Request) {
        // The answer is written by hand: tiny_http's own would buffer the events.
        let mut w = request.into_writer();
        let head = "HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n";
        if w.write_all(head.as_bytes())
            .and_then(|_| w.flush())
            .is_err()
        {
            return;
        }
        let mut sent = f64::NAN;
        let Ok(mut p) = self.progress.lock() else {
            return;
        };
        loop {
            if let Some(r) = &p.result {
                let event = json!({ "id": self.id, "state": r["state"] });
                let _ = write!(w, "event: done\ndata: {event}\n\n").and_then(|_| w.flush());
                return;
            }
            if p.fraction != sent {
                sent = p.fraction;
                let event = json!({ "fraction": p.fraction, "variant": p.variant });
                if write!(w, "event: progress\ndata: {event}\n\n")
                    .and_then(|_| w.flush())
                    .is_err()
                {
                    return;
                }
            }
            p = match self.changed.wait_timeout(p, Duration::from_millis(100)) {
                Ok((guard, _)) => guard,
                Err(_) => return,
            };
        }
    }
}

pub(super) fn start_run(state: &Arc<State>, body: &str) -> Answer {
    let req: RunRequest = serde_json::from_str(body).map_err(|e| {
        Refusal(
            400,
            format!("a run is `{{\"text\": MODEL, \"analysis\": NAME, \"variants\": [...], \"set\": {{NAME: VALUE}}}}`: {e}"),
        )
    })?;
    let query: BTreeMap<String, String> = req
        .file
        .iter()
        .map(|f| ("file".to_string(), f.clone()))
        .collect();
    let dir = model_dir(state, &query)?;
    if state.running.fetch_add(1, Ordering::SeqCst) >= MAX_RUNS {
        state.running.fetch_sub(1, Ordering::SeqCst);
        return Err(Refusal(
            503,
            format!("{MAX_RUNS} runs are going already; wait for one to end, or cancel one"),
        ));
    }
    let id = state.next_run.fetch_add(1, Ordering::SeqCst);
    let run = Arc::new(Run {
        id,
        cancel: Arc::new(AtomicBool::new(false)),
        progress: Mutex::new(Progress::default()),
        changed: Condvar::new(),
    });
    if let Ok(mut runs) = state.runs.lock() {
        runs.insert(id, Arc::clone(&run));
        // Forget the oldest finished runs.
        let finished: Vec<u64> = runs
            .iter()
            .filter(|(_, r)| r.progress.lock().is_ok_and(|p| p.result.is_some()))
            .map(|(k, _)| *k)
            .collect();
        for k in finished
            .iter()
            .take(finished.len().saturating_sub(KEPT_RUNS))
        {
            runs.remove(k);
        }
    }
    let worker = Arc::clone(&run);
    // The counter is given back however the run ends.
    struct Slot(Arc<State>);
    impl Drop for Slot {
        fn drop(&mut self) {
            self.0.running.fetch_sub(1, Ordering::SeqCst);
        }
    }
    let slot = Slot(Arc::clone(state));
    let spawned = crate::serve::spawn("bondsim-run", move || {
        let _slot = slot;
        let cancel = Arc::clone(&worker.cancel);
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            crate::interrupt::with_cancel(cancel, || run_all(&worker, &req, &dir))
        }))
        .unwrap_or_else(|_| json!({ "state": "failed", "error": "the run failed inside bondsim" }));
        worker.update(|p| {
            p.fraction = 1.0;
            p.result = Some(outcome);
        });
    });
    if let Err(e) = spawned {
        // The closure, and the slot in it, was dropped: the counter is back.
        return Err(Refusal(500, format!("cannot start the run: {e}")));
    }
    Ok(Reply::Json(200, json!({ "id": id })))
}

/// Each node and the sampled column that is its across value (its velocity, speed or
/// potential against ground), for the animation: a component with no other port off ground
/// whose `v` or `w` it is, else the `w` of a shaft on it. Null when none is sampled.
fn node_across(p: &Prepared, outputs: &[(String, usize, String)]) -> Vec<Value> {
    use crate::validate::NodeRef;
    let sampled = |name: &str| outputs.iter().any(|o| o.0 == name);
    p.model
        .nodes
        .iter()
        .enumerate()
        .map(|(i, n)| {
            let on =
                |c: &crate::validate::Component| c.ports.iter().any(|x| x.node == NodeRef::Node(i));
            let alone = p.model.components.iter().filter(|c| on(c)).find_map(|c| {
                let off_ground = c.ports.iter().filter(|x| x.node != NodeRef::Ground).count();
                (off_ground == 1)
                    .then(|| {
                        ["v", "w"]
                            .iter()
                            .map(|v| format!("{}.{v}", c.name))
                            .find(|x| sampled(x))
                    })
                    .flatten()
            });
            let shaft = || {
                p.model.components.iter().find_map(|c| {
                    let name = format!("{}.w", c.name);
                    (c.ports
                        .iter()
                        .any(|x| x.port == "shaft" && x.node == NodeRef::Node(i))
                        && sampled(&name))
                    .then_some(name)
                })
            };
            json!({ "name": n.name, "across": alone.or_else(shaft) })
        })
        .collect()
}

/// Every variant of the request, one after another: the result JSON.
fn run_all(run: &Run, req: &RunRequest, dir: &Path) -> Value {
    let variants: Vec<Option<&str>> = if req.variants.is_empty() {
        vec![None]
    } else {
        req.variants.iter().map(|v| Some(v.as_str())).collect()
    };
    let sets: Vec<(String, String)> = req
        .set
        .iter()
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect();
    let n = variants.len() as f64;
    let started = Instant::now();
    let mut results = Vec::new();
    let mut state = "done";
    for (i, variant) in variants.iter().enumerate() {
        run.update(|p| {
            p.fraction = i as f64 / n;
            p.variant = variant.map(str::to_string);
        });
        let r = run_variant(run, req, dir, *variant, &sets, &|f| i as f64 / n + f / n);
        let r_state = r["state"].as_str().unwrap_or("failed");
        if r_state != "done" {
            state = if r_state == "cancelled" {
                "cancelled"
            } else {
                "failed"
            };
        }
        results.push(r);
        if run.cancel.load(Ordering::SeqCst) {
            state = "cancelled";
            break;
        }
    }
    json!({
        "id": run.id,
        "state": state,
        "analysis": req.analysis,
        "set": req.set,
        "wall_time_s": started.elapsed().as_secs_f64(),
        "variants": results,
    })
}

fn run_variant(
    run: &Run,
    req: &RunRequest,
    dir: &Path,
    variant: Option<&str>,
    sets: &[(String, String)],
    overall: &dyn Fn(f64) -> f64,
) -> Value {
    let file = req.file.as_deref().unwrap_or("model.json");
    let compiled = crate::compile_source(
        crate::ModelText {
            text: &req.text,
            dir: Some(dir),
            edits: None,
            read: None,
        },
        variant,
        sets,
    );
    let Some(p) = compiled.prepared else {
        return json!({
            "variant": variant, "state": "failed",
            "error": "the model does not compile; see its diagnostics",
            "check": compiled.report.to_json(file, &req.text),
        });
    };
    let Some(analysis) = p.model.analyses.iter().find(|a| a.name == req.analysis) else {
        let names: Vec<&str> = p.model.analyses.iter().map(|a| a.name.as_str()).collect();
        return json!({
            "variant": variant, "state": "failed",
            "error": format!("the model has no analysis `{}`; its analyses: {}", req.analysis, names.join(", ")),
        });
    };
    if analysis.target.is_some() || analysis.sweep.is_some() {
        return json!({
            "variant": variant, "state": "failed",
            "error": format!("`{}` is a {}: the workbench runs transients (a target or sweep runs with `bondsim run --analysis {}`)",
                analysis.name, if analysis.target.is_some() { "target" } else { "sweep" }, analysis.name),
        });
    }
    transient_json(run, &p, analysis, variant, overall)
}

/// One transient with the audit's measures, and every component's variables sampled too
/// (for the animation), as JSON.
fn transient_json(
    run: &Run,
    p: &Prepared,
    analysis: &crate::validate::Analysis,
    variant: Option<&str>,
    overall: &dyn Fn(f64) -> f64,
) -> Value {
    let settings = Settings::of(analysis);
    let mut with_extras = analysis.clone();
    with_extras
        .measures
        .extend(crate::analysis::audit::measures(p, analysis));
    let declared = analysis.outputs.len();
    if p.model.components.len() <= MAX_DRAWN {
        for (ci, c) in p.model.components.iter().enumerate() {
            for v in c.kind.variables {
                let name = format!("{}.{}", c.name, v.name);
                if with_extras.outputs.iter().any(|o| o.0 == name) || p.expr_of(&name).is_err() {
                    continue;
                }
                with_extras.outputs.push((name, ci, v.name.to_string()));
            }
        }
    }
    let nodes = node_across(p, &with_extras.outputs);
    let span = (settings.stop - settings.start).max(f64::MIN_POSITIVE);
    let mut last = -1.0;
    let started = Instant::now();
    let result = transient::run_analysis(p, &with_extras, &settings, true, &mut |t| {
        let f = ((t - settings.start) / span).clamp(0.0, 1.0);
        if f - last >= 0.005 {
            last = f;
            run.update(|pr| pr.fraction = overall(f));
        }
    });
    let wall = started.elapsed().as_secs_f64();
    let mut outcome: Outcome = match result {
        Ok(o) => o,
        Err(e) => {
            return json!({ "variant": variant, "state": "failed", "error": format!("the run could not be set up: {e}") })
        }
    };
    let audit = crate::analysis::audit::audit(p, &mut outcome, analysis);
    let columns: Vec<Value> = outcome
        .columns
        .iter()
        .enumerate()
        .map(|(i, name)| {
            json!({ "name": name, "unit": p.output_unit(name).unwrap_or_default(), "declared": i < declared })
        })
        .collect();
    let values: Vec<Vec<f64>> = (0..outcome.columns.len())
        .map(|c| outcome.rows.iter().map(|r| r[c]).collect())
        .collect();
    let cancelled = outcome.failure.as_ref().is_some_and(|f| f.interrupted());
    let failure = outcome.failure.as_ref().map(|f| {
        if cancelled {
            format!(
                "cancelled; samples up to t = {} are kept",
                crate::output::format_si(f.last_good, "s")
            )
        } else {
            f.to_string()
        }
    });
    json!({
        "variant": variant,
        "state": if cancelled { "cancelled" } else if failure.is_some() { "failed" } else { "done" },
        "model": p.model.name,
        "settings": { "start": settings.start, "stop": settings.stop, "step": settings.step, "rtol": settings.rtol, "atol": settings.atol },
        "columns": columns,
        "nodes": nodes,
        "times": outcome.times,
        "values": values,
        "measures": outcome.measures,
        "audit": audit,
        "periodic": outcome.settle,
        "failure": failure,
        "warnings": outcome.warnings,
        "wall_time_s": wall,
    })
}

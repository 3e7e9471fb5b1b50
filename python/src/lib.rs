//! `bondsim._bondsim`: the native half of the Python package (`python/bondsim/__init__.py` is
//! the other, and the one users call).
//!
//! Contract: every entry point is a thin call into the `bondsim` library along the path the
//! CLI takes for the same request (`bondsim run`, `check`, `modes`, `response`, `equations`,
//! `draw`, a target or a sweep), so its numbers are the CLI's to the last digit. Results cross
//! into Python as JSON text (numbers written as their shortest exact decimal, so a float reads
//! back bit for bit) and a transient's samples as raw little-endian f64 bytes (NumPy reads them
//! without a copy of each value). The GIL is released while the library works, which it does on
//! a thread with the CLI's 256 MB stack (deep expression trees; ARCHITECTURE.md). A model's
//! mistake is raised as `bondsim.ModelError` with its diagnostics; a panic (a bondsim bug) as
//! `RuntimeError`, never a crash of the interpreter. Nothing here prints.

use bondsim::analysis::audit;
use bondsim::analysis::compiled::CompiledAnalysis;
use bondsim::analysis::linear;
use bondsim::analysis::study;
use bondsim::analysis::transient::{self, MeasureValue, Outcome, Settings};
use bondsim::analysis::Prepared;
use bondsim::diagnostics::{Code, Diagnostic, Report};
use bondsim::model::edits::ModelEdits;
use bondsim::units::Dim;
use bondsim::validate::Analysis;
use bondsim::ModelText;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyBytes;
use serde_json::{json, Value};
use std::path::PathBuf;
use std::sync::OnceLock;

/// The stack of the thread each call works on: the CLI's (`src/cli/mod.rs`).
const STACK: usize = 256 << 20;

/// The largest model file read (the CLI's limit, `src/cli/mod.rs`).
const MAX_MODEL_BYTES: u64 = 512 << 20;

/// Runs `work` without the GIL on a thread with the CLI's stack. A panic in it is a bondsim bug,
/// raised as RuntimeError. Python's signals are looked at every 100 ms: Ctrl-C asks the work to
/// stop at its next landing (`bondsim::interrupt`, as the CLI's SIGINT does), waits for it, and
/// raises KeyboardInterrupt; the request is then withdrawn, so the next call runs in full.
fn solve<T: Send>(py: Python<'_>, work: impl FnOnce() -> T + Send) -> PyResult<T> {
    let (done, mut result) = std::sync::mpsc::channel();
    std::thread::scope(|s| {
        let handle = std::thread::Builder::new()
            .name("bondsim".into())
            .stack_size(STACK)
            .spawn_scoped(s, move || {
                let _ = done.send(work());
            })
            .map_err(|e| PyRuntimeError::new_err(format!("cannot start the work thread: {e}")))?;
        let mut interrupted: Option<PyErr> = None;
        let outcome = loop {
            let wait = std::time::Duration::from_millis(100);
            // The receiver goes into the GIL-free closure and back: it is Send, not Sync.
            let (rx, got) = py.detach(move || {
                let got = result.recv_timeout(wait);
                (result, got)
            });
            result = rx;
            match got {
                Ok(value) => break Some(value),
                Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break None,
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                    if interrupted.is_none() {
                        if let Err(e) = py.check_signals() {
                            bondsim::interrupt::request();
                            interrupted = Some(e);
                        }
                    }
                }
            }
        };
        let joined = py.detach(move || handle.join());
        if let Some(e) = interrupted {
            bondsim::interrupt::clear();
            return Err(e);
        }
        match (outcome, joined) {
            (Some(value), _) => Ok(value),
            (None, Err(p)) => {
                let text = p
                    .downcast_ref::<String>()
                    .map(String::as_str)
                    .or_else(|| p.downcast_ref::<&str>().copied())
                    .unwrap_or("(no message)");
                Err(PyRuntimeError::new_err(format!(
                    "bondsim panicked (a bug; please report it with the model): {text}"
                )))
            }
            (None, Ok(())) => Err(PyRuntimeError::new_err(
                "the work thread ended without a result",
            )),
        }
    })
}

/// A value given for a parameter: text as `--set` takes it (`"5 V"`), or a number in SI units.
#[derive(FromPyObject)]
enum SetValue {
    Text(String),
    Number(f64),
}

/// `bondsim.ModelError(message, diagnostics)`, built by the Python half so that users catch one
/// class. `diagnostics` is each diagnostic as `bondsim check --json` writes it.
fn model_error(py: Python<'_>, message: &str, diagnostics: Vec<Value>) -> PyErr {
    let made = (|| -> PyResult<PyErr> {
        let module = py.import("bondsim")?;
        let json = Value::Array(diagnostics).to_string();
        let err = module.getattr("_model_error")?.call1((message, json))?;
        Ok(PyErr::from_value(err))
    })();
    made.unwrap_or_else(|e| e)
}

fn report_error(py: Python<'_>, file: &str, text: &str, report: &Report) -> PyErr {
    let diagnostics = report.items.iter().map(|d| d.to_json(text)).collect();
    let errors = report.errors();
    let first = report
        .items
        .iter()
        .find(|d| d.is_error())
        .map(|d| format!("{}: {}", d.code.id(), d.message))
        .unwrap_or_else(|| "the model does not compile".into());
    let message = if errors > 1 {
        format!("{file}: {first} (and {} more errors)", errors - 1)
    } else {
        format!("{file}: {first}")
    };
    model_error(py, &message, diagnostics)
}

/// A mistake that is not at a place in the file (an unknown analysis, a run that failed).
fn plain_error(py: Python<'_>, code: Code, message: String, help: Option<String>) -> PyErr {
    let mut d = Diagnostic::error(code, message.clone());
    if let Some(h) = help {
        d = d.help(h);
    }
    model_error(py, &message, vec![d.to_json("")])
}

/// Each measure by name: `null` when its window never completed, "NaN"/"inf" for a value that is
/// not finite (as `bondsim run --json` writes them), with its unit and window.
fn measures_json(ms: &[MeasureValue]) -> Value {
    Value::Array(
        ms.iter()
            .map(|m| {
                json!({
                    "name": m.name,
                    "value": bondsim::output::json_measure(m.value, m.complete),
                    "unit": m.unit,
                    "stat": m.stat.name(),
                    "from": m.from,
                    "to": m.to,
                    "complete": m.complete,
                })
            })
            .collect(),
    )
}

/// A transient's samples as little-endian f64 bytes: the times, and the rows one after another.
fn sample_bytes<'py>(py: Python<'py>, o: &Outcome) -> (Bound<'py, PyBytes>, Bound<'py, PyBytes>) {
    let times: Vec<u8> = o.times.iter().flat_map(|t| t.to_le_bytes()).collect();
    let rows: Vec<u8> = o
        .rows
        .iter()
        .flat_map(|r| r.iter().flat_map(|v| v.to_le_bytes()))
        .collect();
    (PyBytes::new(py, &times), PyBytes::new(py, &rows))
}

/// What a transient gives besides its samples, as JSON text.
fn outcome_json(
    o: &Outcome,
    units: &[String],
    analysis: &Analysis,
    settings: &Settings,
    variant: Option<&str>,
    audit: Option<&audit::Audit>,
) -> String {
    json!({
        "analysis": {
            "name": analysis.name, "type": analysis.kind, "start": settings.start,
            "stop": settings.stop, "step": settings.step, "rtol": settings.rtol,
            "atol": settings.atol, "max_step": settings.max_step,
        },
        "variant": variant,
        "columns": o.columns,
        "units": units,
        "measures": measures_json(&o.measures),
        "audit": audit,
        "periodic": o.settle,
        "stats": o.stats,
        "samples": o.times.len(),
        "mode_switches": o.mode_switches,
        "resets": o.resets,
        "warnings": o.warnings,
    })
    .to_string()
}

/// The unit of each of the analysis's outputs (as the CLI's CSV header shows them).
fn output_units(p: &Prepared, analysis: &Analysis) -> Vec<String> {
    analysis
        .outputs
        .iter()
        .map(|o| p.output_unit(&o.0).unwrap_or_default())
        .collect()
}

/// `base` is the model as written.
fn as_variant(v: Option<String>) -> Option<String> {
    v.filter(|v| v != bondsim::model::BASE_VARIANT)
}

/// A model file read once; every call compiles it afresh with its variant and parameter values,
/// as the CLI does for each command.
#[pyclass(module = "bondsim._bondsim", frozen)]
struct NativeModel {
    /// The file's name as given (in messages and diagnostics).
    #[pyo3(get)]
    file: String,
    text: String,
    dir: Option<PathBuf>,
    /// Every top-level parameter's dimension (read and validated once, when first needed), to
    /// write a number given in SI units as `--set` text.
    dims: OnceLock<Vec<(String, Option<Dim>)>>,
}

impl NativeModel {
    fn source(&self) -> ModelText<'_> {
        ModelText {
            text: &self.text,
            dir: self.dir.as_deref(),
            edits: None,
            read: None,
        }
    }

    fn dims(&self) -> &[(String, Option<Dim>)] {
        self.dims.get_or_init(|| {
            let mut report = Report::default();
            bondsim::read_model(self.source(), &mut report)
                .and_then(|m| bondsim::validate::validate(&m, None, &mut report))
                .map(|c| {
                    c.parameters
                        .iter()
                        .map(|p| (p.name.clone(), p.dim.known()))
                        .collect()
                })
                .unwrap_or_default()
        })
    }

    /// `--set` pairs from Python's (name, text or SI number) pairs.
    fn sets(&self, sets: Vec<(String, SetValue)>) -> Vec<(String, String)> {
        sets.into_iter()
            .map(|(name, v)| {
                let text = match v {
                    SetValue::Text(t) => t.trim().to_string(),
                    SetValue::Number(x) => match self.dims().iter().find(|d| d.0 == name) {
                        Some((_, Some(d))) => d.si_text(x),
                        _ => format!("{x:e}"),
                    },
                };
                (name.trim().to_string(), text)
            })
            .collect()
    }

    /// The model compiled as `bondsim run --variant V --set ...` compiles it.
    fn compile(
        &self,
        py: Python<'_>,
        variant: Option<&str>,
        sets: &[(String, String)],
    ) -> PyResult<Prepared> {
        let c = solve(py, || {
            let c = bondsim::compile_source(self.source(), variant, sets);
            match c.prepared {
                Some(p) => Ok(p),
                None => Err(c.report),
            }
        })?;
        c.map_err(|report| report_error(py, &self.file, &self.text, &report))
    }

    /// The analysis named (None: the first, as `bondsim run` picks).
    fn analysis(&self, py: Python<'_>, p: &Prepared, name: Option<&str>) -> PyResult<Analysis> {
        let found = match name {
            Some(n) => p.model.analyses.iter().find(|a| a.name == n),
            None => p.model.analyses.first(),
        };
        found.cloned().ok_or_else(|| {
            let known: Vec<String> = p
                .model
                .analyses
                .iter()
                .map(|a| format!("`{}`", a.name))
                .collect();
            let known = if known.is_empty() {
                "none".to_string()
            } else {
                known.join(", ")
            };
            match name {
                Some(n) => plain_error(
                    py,
                    Code::UnknownName,
                    format!("the model has no analysis `{n}`"),
                    Some(format!("its analyses: {known}")),
                ),
                None => plain_error(
                    py,
                    Code::UnknownName,
                    format!("{} declares no analysis", self.file),
                    Some("add one to `analyses`".into()),
                ),
            }
        })
    }
}

/// Which method runs an analysis of this kind.
fn method_for(a: &Analysis) -> &'static str {
    if a.target.is_some() {
        "target"
    } else if a.sweep.is_some() {
        "sweep"
    } else {
        "run"
    }
}

fn wrong_kind(py: Python<'_>, a: &Analysis, called: &str) -> PyErr {
    plain_error(
        py,
        Code::BadAnalysis,
        format!(
            "`{}` is a {}: Model.{called} does not run it",
            a.name, a.kind
        ),
        Some(format!("call Model.{}(\"{}\")", method_for(a), a.name)),
    )
}

#[pymethods]
impl NativeModel {
    /// Reads a model file (at most 512 MiB); its imports are found beside it.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<NativeModel> {
        let file = path.display().to_string();
        let meta = std::fs::metadata(&path).map_err(|e| {
            plain_error(
                py,
                Code::FileUnreadable,
                format!("cannot read {file}: {e}"),
                None,
            )
        })?;
        if meta.len() > MAX_MODEL_BYTES {
            return Err(plain_error(
                py,
                Code::FileTooLarge,
                format!(
                    "{file} is larger than the {} MiB a model file may have",
                    MAX_MODEL_BYTES >> 20
                ),
                None,
            ));
        }
        let text = std::fs::read_to_string(&path).map_err(|e| {
            plain_error(
                py,
                Code::FileUnreadable,
                format!("cannot read {file}: {e}"),
                None,
            )
        })?;
        let dir = path
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .map(PathBuf::from)
            .unwrap_or_else(|| PathBuf::from("."));
        Ok(NativeModel {
            file,
            text,
            dir: Some(dir),
            dims: OnceLock::new(),
        })
    }

    /// A model from its text; `dir` is where its imports are found (the current folder when
    /// None), `file` its name in messages.
    #[staticmethod]
    #[pyo3(signature = (text, dir=None, file="<text>".to_string()))]
    fn from_text(text: String, dir: Option<PathBuf>, file: String) -> NativeModel {
        NativeModel {
            file,
            text,
            dir,
            dims: OnceLock::new(),
        }
    }

    #[getter]
    fn text(&self) -> &str {
        &self.text
    }

    /// Every diagnostic of `bondsim check`, as its `--json` writes them, and whether the model
    /// is valid.
    fn check(&self, py: Python<'_>) -> PyResult<(String, bool)> {
        let report = solve(py, || bondsim::check_source(self.source()).report)?;
        let items: Vec<Value> = report.items.iter().map(|d| d.to_json(&self.text)).collect();
        Ok((Value::Array(items).to_string(), !report.has_errors()))
    }

    /// The model's name, parameters (name, text, unit), variants and analyses (name, kind), as
    /// JSON; a model that does not validate raises its diagnostics.
    fn summary(&self, py: Python<'_>) -> PyResult<String> {
        let checked = solve(py, || {
            let mut report = Report::default();
            let c = bondsim::read_model(self.source(), &mut report)
                .and_then(|m| {
                    let variants: Vec<String> =
                        m.variants.iter().map(|v| v.name.value.clone()).collect();
                    bondsim::validate::validate(&m, None, &mut report).map(|c| (c, variants))
                })
                .filter(|_| !report.has_errors());
            c.ok_or(report)
        })?;
        let (c, variants) =
            checked.map_err(|report| report_error(py, &self.file, &self.text, &report))?;
        Ok(json!({
            "name": c.name,
            "description": c.description,
            "parameters": c.parameters.iter().map(|p| json!({
                "name": p.name,
                "text": p.text,
                "unit": bondsim::output::unit_of(p.dim.known()),
            })).collect::<Vec<_>>(),
            "variants": variants,
            "analyses": c.analyses.iter().map(|a| json!({ "name": a.name, "type": a.kind })).collect::<Vec<_>>(),
        })
        .to_string())
    }

    /// One transient, as `bondsim run --analysis A --variant V --set ... --csv FILE` runs it
    /// (`audit`: with `--audit`, which adds the audit's measures to the run). Returns the JSON
    /// of everything but the samples, the times and the rows.
    #[pyo3(signature = (analysis=None, variant=None, sets=Vec::new(), audit=false))]
    fn run<'py>(
        &self,
        py: Python<'py>,
        analysis: Option<String>,
        variant: Option<String>,
        sets: Vec<(String, SetValue)>,
        audit: bool,
    ) -> PyResult<(String, Bound<'py, PyBytes>, Bound<'py, PyBytes>)> {
        let sets = self.sets(sets);
        let p = self.compile(py, variant.as_deref(), &sets)?;
        let a = self.analysis(py, &p, analysis.as_deref())?;
        if a.kind != "transient" {
            return Err(wrong_kind(py, &a, "run"));
        }
        let settings = Settings::of(&a);
        let result = solve(py, || {
            let mut with_audit = a.clone();
            if audit {
                with_audit.measures.extend(audit::measures(&p, &a));
            }
            let mut o = transient::run_analysis(&p, &with_audit, &settings, true, &mut |_| {})?;
            let table = (audit && o.failure.is_none()).then(|| {
                let mut t = audit::audit(&p, &mut o, &a);
                t.variant = as_variant(variant.clone());
                t
            });
            Ok::<_, String>((o, table))
        })?;
        let (o, table) = result.map_err(|e| {
            plain_error(
                py,
                Code::SolverFailed,
                format!("the run of `{}` could not be set up: {e}", a.name),
                None,
            )
        })?;
        if let Some(f) = &o.failure {
            return Err(plain_error(
                py,
                Code::SolverFailed,
                format!("the run of `{}` stopped early: {f}", a.name),
                Some("look at the equation named above, tighten `rtol`/`atol`, or set `max_step` in the analysis".into()),
            ));
        }
        let units = output_units(&p, &a);
        let meta = outcome_json(
            &o,
            &units,
            &a,
            &settings,
            as_variant(variant).as_deref(),
            table.as_ref(),
        );
        let (times, rows) = sample_bytes(py, &o);
        Ok((meta, times, rows))
    }

    /// A target analysis, as `bondsim run --analysis NAME --json` runs it: one result per
    /// variant (its own list, or `variants`), as JSON.
    #[pyo3(signature = (name, variants=None, sets=Vec::new()))]
    fn target(
        &self,
        py: Python<'_>,
        name: String,
        variants: Option<Vec<String>>,
        sets: Vec<(String, SetValue)>,
    ) -> PyResult<String> {
        let sets = self.sets(sets);
        let first = variants.as_ref().and_then(|v| v.first().cloned());
        let p = self.compile(py, first.as_deref(), &sets)?;
        let a = self.analysis(py, &p, Some(&name))?;
        let Some(spec) = a.target.clone() else {
            return Err(wrong_kind(py, &a, "target"));
        };
        let list: Vec<Option<String>> = match variants {
            Some(v) => v.into_iter().map(|v| as_variant(Some(v))).collect(),
            None => spec.variants.clone(),
        };
        let unit = |param: &str| p.parameter_unit(param);
        let results = solve(py, || {
            use rayon::prelude::*;
            list.par_iter()
                .map(|v| study::run_target(self.source(), &sets, &spec, v.as_deref()))
                .collect::<Vec<_>>()
        })?;
        Ok(json!({
            "parameter": spec.parameter,
            "unit": unit(&spec.parameter),
            "measure": spec.measure,
            "goal": spec.value,
            "results": results.iter().map(|r| json!({
                "variant": r.variant,
                "value": if r.value.is_nan() { Value::Null } else { bondsim::output::json_f64(r.value) },
                "converged": r.converged,
                "iterations": r.iterations,
                "measures": measures_json(&r.measures),
                "problem": r.problem,
                "warnings": r.warnings,
            })).collect::<Vec<_>>(),
        })
        .to_string())
    }

    /// A sweep, as `bondsim run --analysis NAME --out DIR` runs it: the table of its CSV file
    /// (columns, units, rows in grid order), as JSON.
    /// A Monte Carlo study is a sweep over its samples. `shard`: (I, N), part I of N of the
    /// study (`bondsim run --shard I/N`), whose rows are those rows of the whole table.
    #[pyo3(signature = (name, variants=None, sets=Vec::new(), shard=None))]
    fn sweep(
        &self,
        py: Python<'_>,
        name: String,
        variants: Option<Vec<String>>,
        sets: Vec<(String, SetValue)>,
        shard: Option<(usize, usize)>,
    ) -> PyResult<String> {
        let shard = match shard {
            None => None,
            Some((i, n)) => Some(study::Shard::parse(&format!("{i}/{n}")).map_err(|e| {
                plain_error(py, Code::BadAnalysis, e.replace("--shard", "shard"), None)
            })?),
        };
        let sets = self.sets(sets);
        let first = variants.as_ref().and_then(|v| v.first().cloned());
        let p = self.compile(py, first.as_deref(), &sets)?;
        let a = self.analysis(py, &p, Some(&name))?;
        let Some(mut spec) = a.sweep.clone() else {
            return Err(wrong_kind(py, &a, "sweep"));
        };
        if let Some((n, _)) = sets
            .iter()
            .find(|(n, _)| spec.parameters.iter().any(|(q, _)| q == n))
        {
            return Err(plain_error(
                py,
                Code::BadAnalysis,
                format!("set {n}=... sets a parameter that sweep `{name}` varies; the sweep would override it at every point"),
                Some(format!("leave out {n}, or change the sweep's values in the model")),
            ));
        }
        if let Some(v) = variants {
            spec.variants = v.into_iter().map(|v| as_variant(Some(v))).collect();
        }
        let Some(inner) = p.model.analyses.iter().find(|x| x.name == spec.analysis) else {
            return Err(plain_error(
                py,
                Code::UnknownName,
                format!(
                    "sweep `{name}` runs `{}`, which the model lacks",
                    spec.analysis
                ),
                None,
            ));
        };
        let rows = solve(py, || {
            study::run_sweep_shard(self.source(), &sets, &spec, inner, shard, &|| {})
        })?;
        let wanted = study::reported_measures(&spec, &rows);
        let target_param = inner.target.as_ref().map(|t| t.parameter.clone());
        let unit_of_parameter = |n: &str| p.parameter_unit(n);
        // The columns of the CLI's CSV (src/cli/run/studies.rs, `sweep_files`).
        let value_of =
            |r: &study::SweepRow, c: &str| study::row_value(r, c, target_param.as_deref());
        let mut cols: Vec<String> = target_param.iter().cloned().collect();
        cols.extend(wanted.iter().cloned());
        let pnames: Vec<&str> = spec.parameters.iter().map(|x| x.0.as_str()).collect();
        let mut columns: Vec<String> = vec!["variant".into()];
        let mut units: Vec<String> = vec![String::new()];
        for n in &pnames {
            columns.push(n.to_string());
            units.push(unit_of_parameter(n));
        }
        for c in &cols {
            columns.push(c.clone());
            units.push(if Some(c) == target_param.as_ref() {
                unit_of_parameter(c)
            } else {
                rows.iter()
                    .find_map(|r| value_of(r, c))
                    .map(|v| v.1)
                    .unwrap_or_default()
            });
        }
        let table: Vec<Value> = rows
            .iter()
            .map(|r| {
                let mut cells = vec![Value::from(
                    r.variant.as_deref().unwrap_or(bondsim::model::BASE_VARIANT),
                )];
                cells.extend(r.parameters.iter().map(|x| bondsim::output::json_f64(x.1)));
                cells.extend(cols.iter().map(|c| match value_of(r, c) {
                    Some((v, _)) => bondsim::output::json_f64(v),
                    None => Value::Null,
                }));
                Value::Array(cells)
            })
            .collect();
        Ok(json!({
            "columns": columns,
            "units": units,
            "rows": table,
            "problems": rows.iter().map(|r| r.problem.clone()).collect::<Vec<_>>(),
            "warnings": rows.iter().map(|r| r.warnings.clone()).collect::<Vec<_>>(),
        })
        .to_string())
    }

    /// The points a sweep or Monte Carlo study runs (of part `shard` = (I, N) only, when
    /// given), in table order: [variant, {parameter: SI value}] as JSON, the samples drawn as
    /// the CLI draws them.
    #[pyo3(signature = (name, shard=None))]
    fn study_points(
        &self,
        py: Python<'_>,
        name: String,
        shard: Option<(usize, usize)>,
    ) -> PyResult<String> {
        let p = self.compile(py, None, &[])?;
        let a = self.analysis(py, &p, Some(&name))?;
        let Some(spec) = &a.sweep else {
            return Err(wrong_kind(py, &a, "study_points"));
        };
        let shard = match shard {
            None => None,
            Some((i, n)) => Some(study::Shard::parse(&format!("{i}/{n}")).map_err(|e| {
                plain_error(py, Code::BadAnalysis, e.replace("--shard", "shard"), None)
            })?),
        };
        let (points, _) = study::study_points(spec, shard);
        let out: Vec<Value> = points
            .iter()
            .map(|(v, params)| {
                json!([
                    v.as_deref().unwrap_or(bondsim::model::BASE_VARIANT),
                    params
                        .iter()
                        .map(|(n, x)| (n.clone(), bondsim::output::json_f64(*x)))
                        .collect::<serde_json::Map<_, _>>()
                ])
            })
            .collect();
        Ok(Value::Array(out).to_string())
    }

    /// The modes about the start point (or the end of transient `about`), as `bondsim modes
    /// --json` gives them.
    #[pyo3(signature = (variant=None, sets=Vec::new(), about=None, count=None, near=None))]
    fn modes(
        &self,
        py: Python<'_>,
        variant: Option<String>,
        sets: Vec<(String, SetValue)>,
        about: Option<String>,
        count: Option<usize>,
        near: Option<f64>,
    ) -> PyResult<String> {
        if count == Some(0) {
            return Err(PyValueError::new_err("count must be at least 1"));
        }
        if let Some(f) = near {
            if !(f.is_finite() && f >= 0.0) {
                return Err(PyValueError::new_err(format!(
                    "near is a frequency in Hz, 0 or more (got {f})"
                )));
            }
        }
        let sets = self.sets(sets);
        let variant = as_variant(variant);
        let p = self.compile(py, variant.as_deref(), &sets)?;
        let request = linear::ModesRequest {
            count,
            near_hz: near.unwrap_or(0.0),
            solver: None,
        };
        let result = solve(py, || {
            let op = match &about {
                Some(name) => linear::end_point(&p, name),
                None => linear::start_point(&p),
            }?;
            let set = linear::modes_with(&p, &op, &request)?;
            let notes = linear::linearization_notes(&p, &op)?;
            Ok::<_, String>(json!({
                "model": p.model.name,
                "t": op.t,
                "solver": set.solver,
                "states": set.states,
                "complete": set.complete,
                "near_hz": request.near_hz,
                "modes": set.modes,
                "linearization": notes,
            }))
        })?;
        result
            .map(|v| v.to_string())
            .map_err(|e| plain_error(py, Code::BadAnalysis, e, None))
    }

    /// The frequency response of each output to the source `input`, about the start point, at
    /// `points` frequencies from `lo` to `hi` Hz spaced logarithmically (as `bondsim response`).
    #[pyo3(signature = (input, outputs, lo=1.0, hi=1000.0, points=200, variant=None, sets=Vec::new()))]
    #[allow(clippy::too_many_arguments)]
    fn response(
        &self,
        py: Python<'_>,
        input: String,
        outputs: Vec<String>,
        lo: f64,
        hi: f64,
        points: usize,
        variant: Option<String>,
        sets: Vec<(String, SetValue)>,
    ) -> PyResult<String> {
        if !(lo > 0.0 && hi > lo && (2..=100_000).contains(&points)) {
            return Err(PyValueError::new_err(
                "need 0 < lo < hi and 2 <= points <= 100000",
            ));
        }
        if outputs.is_empty() {
            return Err(PyValueError::new_err("name at least one output"));
        }
        let hz: Vec<f64> = (0..points)
            .map(|k| lo * (hi / lo).powf(k as f64 / (points - 1) as f64))
            .collect();
        let sets = self.sets(sets);
        let variant = as_variant(variant);
        let p = self.compile(py, variant.as_deref(), &sets)?;
        let result = solve(py, || {
            let op = linear::start_point(&p)?;
            let (_, source) = bondsim::analysis::statespace::source_row(&p, &input)?;
            let notes = linear::linearization_notes(&p, &op)?;
            let mut curves = Vec::new();
            for o in &outputs {
                let pts = linear::frequency_response(&p, &op, &input, o, &hz)?;
                curves.push(json!({
                    "output": o,
                    "unit": bondsim::analysis::statespace::unit_of_output(&p, o),
                    "points": pts,
                }));
            }
            Ok::<_, String>(json!({
                "input": input,
                "input_unit": source.unit,
                "hz": hz,
                "curves": curves,
                "linearization": notes,
            }))
        })?;
        result
            .map(|v| v.to_string())
            .map_err(|e| plain_error(py, Code::BadAnalysis, e, None))
    }

    /// The equations as `bondsim equations [--reduced]` prints them.
    #[pyo3(signature = (reduced=false, variant=None))]
    fn equations(
        &self,
        py: Python<'_>,
        reduced: bool,
        variant: Option<String>,
    ) -> PyResult<String> {
        let p = self.compile(py, as_variant(variant).as_deref(), &[])?;
        solve(py, || {
            let mut text = bondsim::output::equations::assembled(&p);
            if reduced {
                text.push('\n');
                text.push_str(&bondsim::output::equations::reduced(&p));
            }
            text
        })
    }

    /// The picture `bondsim draw --view VIEW` draws, as SVG text.
    #[pyo3(signature = (view="circuit".to_string(), variant=None, sets=Vec::new()))]
    fn draw(
        &self,
        py: Python<'_>,
        view: String,
        variant: Option<String>,
        sets: Vec<(String, SetValue)>,
    ) -> PyResult<String> {
        use bondsim::output::draw::View;
        let v = match view.as_str() {
            "circuit" => View::Circuit,
            "impedance" => View::Impedance,
            "bondgraph" => View::BondGraph,
            "mechanical" => View::Mechanical,
            other => {
                return Err(PyValueError::new_err(format!(
                    "no view `{other}`: the views are circuit, impedance, bondgraph, mechanical"
                )))
            }
        };
        let sets = self.sets(sets);
        let p = self.compile(py, as_variant(variant).as_deref(), &sets)?;
        // The CLI's limit (src/cli/draw.rs): beyond it a ladder is no longer a picture.
        const MAX_COMPONENTS: usize = 400;
        if p.model.components.len() > MAX_COMPONENTS {
            return Err(plain_error(
                py,
                Code::BadAnalysis,
                format!(
                    "`{}` has {} components; draw makes readable pictures of up to {MAX_COMPONENTS}",
                    p.model.name,
                    p.model.components.len()
                ),
                None,
            ));
        }
        solve(py, || bondsim::output::draw::draw(&p, v))
    }

    /// One transient checked once, to run many times with only parameter values changing.
    #[pyo3(signature = (analysis, variant=None, sets=Vec::new()))]
    fn compile_analysis(
        &self,
        py: Python<'_>,
        analysis: String,
        variant: Option<String>,
        sets: Vec<(String, SetValue)>,
    ) -> PyResult<NativeCompiled> {
        let sets = self.sets(sets);
        let variant = as_variant(variant);
        let made = solve(py, || {
            CompiledAnalysis::new(
                self.text.clone(),
                self.dir.clone(),
                ModelEdits::default(),
                variant.as_deref(),
                &sets,
                &analysis,
            )
        })?;
        let compiled = made.map_err(|r| report_error(py, &self.file, &self.text, &r))?;
        // The outputs' units and the analysis as run, from the compile CompiledAnalysis checked.
        let p = self.compile(py, variant.as_deref(), &sets)?;
        let a = self.analysis(py, &p, Some(&analysis))?;
        let units = output_units(&p, &a);
        Ok(NativeCompiled {
            compiled,
            file: self.file.clone(),
            text: self.text.clone(),
            analysis: a,
            units,
        })
    }
}

/// A transient compiled once ([`CompiledAnalysis`]) and run with parameter values.
#[pyclass(module = "bondsim._bondsim", frozen)]
struct NativeCompiled {
    compiled: CompiledAnalysis,
    /// The model's file name and text, and the compile's own values: a run whose values the
    /// model refuses is compiled again to report the diagnostics with their places.
    file: String,
    text: String,
    analysis: Analysis,
    units: Vec<String>,
}

impl NativeCompiled {
    /// The error of a run: the model's diagnostics when it refuses these values (compiled again,
    /// as the run did, to have them with their places), else the run's failure.
    fn run_error(&self, py: Python<'_>, sets: &[(String, String)], failure: String) -> PyErr {
        let report = solve(py, || self.compiled.compile_at(sets).report);
        match report {
            Ok(r) if r.has_errors() => report_error(py, &self.file, &self.text, &r),
            _ => plain_error(py, Code::SolverFailed, failure, None),
        }
    }
}

#[pymethods]
impl NativeCompiled {
    #[getter]
    fn analysis(&self) -> &str {
        self.compiled.analysis()
    }

    #[getter]
    fn variant(&self) -> Option<&str> {
        self.compiled.variant()
    }

    /// The top-level parameters with the SI unit a bare number is read in (`N/m`), in the
    /// file's order. A frequency's is `1/s` (100.0 is 100 Hz), where the reports say `rad/s`.
    fn parameters(&self) -> Vec<(String, String)> {
        self.compiled
            .parameters()
            .iter()
            .map(|(n, d)| {
                let unit = match d {
                    Some(d) if *d == Dim::FREQUENCY => "1/s".to_string(),
                    _ => bondsim::output::unit_of(*d),
                };
                (n.clone(), unit)
            })
            .collect()
    }

    /// Runs with `sets` (name, text or SI number) after the compile's own; `samples`: keep every
    /// output sample (else only the measures). Returns what `Model.run` returns.
    #[pyo3(signature = (sets, samples=true))]
    fn run<'py>(
        &self,
        py: Python<'py>,
        sets: Vec<(String, SetValue)>,
        samples: bool,
    ) -> PyResult<(String, Bound<'py, PyBytes>, Bound<'py, PyBytes>)> {
        let sets: Vec<(String, String)> = sets
            .into_iter()
            .map(|(n, v)| {
                let n = n.trim().to_string();
                let text = match v {
                    SetValue::Text(t) => t.trim().to_string(),
                    SetValue::Number(x) => self.compiled.si_text(&n, x),
                };
                (n, text)
            })
            .collect();
        let o = match solve(py, || self.compiled.run(&sets, samples))? {
            Ok(o) => o,
            Err(e) => return Err(self.run_error(py, &sets, e)),
        };
        let settings = Settings::of(&self.analysis);
        let meta = outcome_json(
            &o,
            &self.units,
            &self.analysis,
            &settings,
            self.compiled.variant(),
            None,
        );
        let (times, rows) = sample_bytes(py, &o);
        Ok((meta, times, rows))
    }
}

/// The package's version (the crate's).
#[pyfunction]
fn version() -> &'static str {
    env!("CARGO_PKG_VERSION")
}

#[pymodule]
fn _bondsim(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // One thread budget for all of bondsim's parallelism, as the CLI sets it (without --threads:
    // BONDSIM_THREADS, RAYON_NUM_THREADS, OMP_NUM_THREADS, or the cores), and the sweep workers'
    // stacks as large as the CLI's.
    let budget = bondsim::threads::configure(None).map_err(PyValueError::new_err)?;
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(budget.threads)
        .stack_size(STACK)
        .build_global();
    m.add_class::<NativeModel>()?;
    m.add_class::<NativeCompiled>()?;
    m.add_function(wrap_pyfunction!(version, m)?)?;
    Ok(())
}

//! One transient of one model, compiled for many runs in which only parameter values change
//! (the Python API's `m.compile(analysis)` and `c.run(params)`, and any caller that loops).
//!
//! Contract: [`CompiledAnalysis::new`] reads and checks the model once, with its variant, its
//! command-line edits and the base overrides, and fails with the whole report when the model or
//! the analysis is wrong. [`CompiledAnalysis::run`] runs the transient with further parameter
//! values (`NAME = VALUE` as `--set` takes them, units allowed) and gives exactly what
//! `bondsim run --set` gives for the same values: the same equations, the same steps, the same
//! digits. The model is read once; each run still validates it and rebuilds the equations with
//! its values folded in (about 0.5 ms for the clipper, against 5-20 ms of solving); keeping the
//! parameters as runtime inputs of one compiled system is issue 16's remaining work, and it
//! will change only this module's insides. This module does not print.

use super::transient::{self, Outcome, Settings};
use crate::diagnostics::{Code, Diagnostic, Report};
use crate::model::edits::ModelEdits;
use crate::units::Dim;
use crate::ModelText;
use std::path::PathBuf;

/// A transient analysis of a model, ready to run with parameter values.
pub struct CompiledAnalysis {
    text: String,
    dir: Option<PathBuf>,
    edits: ModelEdits,
    variant: Option<String>,
    analysis: String,
    base_sets: Vec<(String, String)>,
    /// Every top-level parameter with its dimension (None: not known), in the file's order.
    parameters: Vec<(String, Option<Dim>)>,
    /// The model as read from the text, folder and edits (None: reading said something, and
    /// every run reads it again to say it): each run compiles from it.
    read: Option<crate::model::Model>,
}

impl CompiledAnalysis {
    /// Checks the model (variant and overrides applied) and that `analysis` is one of its
    /// transients. The report holds every diagnostic when it fails.
    pub fn new(
        text: String,
        dir: Option<PathBuf>,
        edits: ModelEdits,
        variant: Option<&str>,
        base_sets: &[(String, String)],
        analysis: &str,
    ) -> Result<CompiledAnalysis, Report> {
        let compiled = crate::compile_source(
            ModelText {
                text: &text,
                dir: dir.as_deref(),
                edits: Some(&edits),
                read: None,
            },
            variant,
            base_sets,
        );
        let mut report = compiled.report;
        let Some(p) = compiled.prepared else {
            return Err(report);
        };
        match p.model.analyses.iter().find(|a| a.name == analysis) {
            Some(a) if a.target.is_none() && a.sweep.is_none() => {}
            found => {
                let names: Vec<String> = p
                    .model
                    .analyses
                    .iter()
                    .filter(|a| a.target.is_none() && a.sweep.is_none())
                    .map(|a| format!("`{}`", a.name))
                    .collect();
                let what = if found.is_some() {
                    format!(
                        "`{analysis}` is a study, not a transient: compile one of its transients"
                    )
                } else {
                    format!("the model has no analysis `{analysis}`")
                };
                report.push(
                    Diagnostic::error(Code::UnknownName, what)
                        .help(format!("its transients: {}", names.join(", "))),
                );
                return Err(report);
            }
        }
        let parameters = p
            .model
            .parameters
            .iter()
            .map(|x| (x.name.clone(), x.dim.known()))
            .collect();
        let mut said = Report::default();
        let read = crate::read_model(
            ModelText {
                text: &text,
                dir: dir.as_deref(),
                edits: Some(&edits),
                read: None,
            },
            &mut said,
        )
        .filter(|_| said.items.is_empty());
        Ok(CompiledAnalysis {
            text,
            dir,
            edits,
            variant: variant.map(str::to_string),
            analysis: analysis.to_string(),
            base_sets: base_sets.to_vec(),
            parameters,
            read,
        })
    }

    pub fn analysis(&self) -> &str {
        &self.analysis
    }

    pub fn variant(&self) -> Option<&str> {
        self.variant.as_deref()
    }

    /// The model's top-level parameters, with their dimensions when known.
    pub fn parameters(&self) -> &[(String, Option<Dim>)] {
        &self.parameters
    }

    /// A parameter value in SI as the text `--set` takes (`1184 kg*s^-2`): a bare number is
    /// read in SI units, so the unit makes the value's meaning explicit in provenance.
    pub fn si_text(&self, name: &str, value: f64) -> String {
        match self
            .parameters
            .iter()
            .find(|p| p.0 == name)
            .and_then(|p| p.1)
        {
            Some(d) => d.si_text(value),
            None => format!("{value:e}"),
        }
    }

    /// The model compiled with `sets` applied after the base overrides, as [`run`] compiles it:
    /// its report holds the diagnostics of values the model refuses, with their places.
    ///
    /// [`run`]: CompiledAnalysis::run
    pub fn compile_at(&self, sets: &[(String, String)]) -> crate::Compiled {
        let mut all: Vec<(String, String)> = self
            .base_sets
            .iter()
            .filter(|(n, _)| !sets.iter().any(|s| &s.0 == n))
            .cloned()
            .collect();
        all.extend(sets.iter().cloned());
        let source = ModelText {
            text: &self.text,
            dir: self.dir.as_deref(),
            edits: Some(&self.edits),
            read: self.read.as_ref(),
        };
        crate::compile_source(source, self.variant.as_deref(), &all)
    }

    /// Runs the transient with `sets` applied after the base overrides (a later value of the
    /// same name wins). `keep_samples`: keep every output sample (`Outcome::rows`), not only the
    /// measures. Err: the model's mistake at these values, or the run's failure, in the model's
    /// terms.
    pub fn run(&self, sets: &[(String, String)], keep_samples: bool) -> Result<Outcome, String> {
        let c = self.compile_at(sets);
        let Some(p) = c.prepared else {
            let errors: Vec<String> = c
                .report
                .items
                .iter()
                .filter(|d| d.is_error())
                .map(|d| d.message.clone())
                .collect();
            return Err(if errors.is_empty() {
                "the model does not compile at these values".into()
            } else {
                errors.join("; ")
            });
        };
        let a = p
            .model
            .analyses
            .iter()
            .find(|a| a.name == self.analysis)
            .ok_or_else(|| format!("no analysis `{}`", self.analysis))?;
        let s = Settings::of(a);
        let o = transient::run_analysis_from(&p, a, &s, keep_samples, None, &mut |_| {})?;
        if let Some(f) = &o.failure {
            return Err(format!("the run of `{}` failed: {f}", self.analysis));
        }
        Ok(o)
    }
}

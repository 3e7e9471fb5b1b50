//! bondsim: an acausal network / bond-graph modelling engine.
//!
//! The modules follow the pipeline, in the order data flows:
//! [`model`] (the JSON file format) -> [`validate`] (names, units, domains) -> [`network`]
//! (graph and topology checks) -> [`equations`] -> [`structure`] -> [`solver`] -> [`analysis`] ->
//! [`output`].
//! [`components`] holds the component library, one file per kind; [`expr`] the expression
//! language and IR; [`units`] dimensions; [`diagnostics`] every message a user sees.

pub mod analysis;
pub mod components;
pub mod definitions;
pub mod diagnostics;
pub mod docs;
pub mod equations;
pub mod expr;
pub mod interrupt;
pub mod model;
pub mod network;
pub mod output;
pub mod schema;
pub mod serve;
pub mod solver;
pub mod structure;
pub mod threads;
pub mod units;
pub mod validate;
pub mod waveform;

use diagnostics::Report;

/// A model's text and the folder it was read from (where its `import`s are found; the current
/// folder when None).
/// `edits` are the command line's changes (`--remove`, `--sweep`, `--stop`...), made wherever
/// the model is compiled (every point of a study too).
#[derive(Clone, Copy, Debug, Default)]
pub struct ModelText<'a> {
    pub text: &'a str,
    pub dir: Option<&'a std::path::Path>,
    pub edits: Option<&'a model::edits::ModelEdits>,
    /// The model [`read_model`] makes of this text, folder and edits, when it was read
    /// already without a diagnostic: a study compiles the model once a run, and reading the
    /// file was 29 % of each compile ([`read_once`]).
    pub read: Option<&'a model::Model>,
}

impl<'a, T: AsRef<str> + ?Sized> From<&'a T> for ModelText<'a> {
    fn from(text: &'a T) -> ModelText<'a> {
        ModelText {
            text: text.as_ref(),
            ..ModelText::default()
        }
    }
}

/// The model with a variant applied (`None` or `base`: the model as written), then the
/// command line's removals; None when either has errors (in the report).
pub fn select_variant(
    model: model::Model,
    variant: Option<&str>,
    removals: &[String],
    report: &mut Report,
) -> Option<model::Model> {
    let mut m = match variant.filter(|v| *v != model::BASE_VARIANT) {
        Some(v) => {
            if !model.variants.iter().any(|x| x.name.value == v) {
                let known: Vec<String> = std::iter::once(format!("`{}`", model::BASE_VARIANT))
                    .chain(model.variants.iter().map(|x| format!("`{}`", x.name.value)))
                    .collect();
                report.push(
                    diagnostics::Diagnostic::error(
                        diagnostics::Code::UnknownComponentRef,
                        format!("the model has no variant `{v}`"),
                    )
                    .help(format!(
                        "its variants: {} (`base` is the model as written)",
                        known.join(", ")
                    )),
                );
                return None;
            }
            validate::apply_variant(&model, v, report)?
        }
        None => model,
    };
    if !removals.is_empty() {
        let name = format!("--remove {}", removals.join(","));
        // Applying keeps only the variant applied (`apply_variant`): the model's own come back
        // after, so that their names are checked and read as before.
        let variants = m.variants.clone();
        m.variants.push(model::Variant {
            name: model::Spanned {
                value: name.clone(),
                loc: diagnostics::Location::new(name.clone(), 0..0),
            },
            remove: removals
                .iter()
                .map(|r| model::Spanned {
                    value: r.clone(),
                    loc: diagnostics::Location::new(format!("--remove {r}"), 0..0),
                })
                .collect(),
            add: Vec::new(),
            set: Vec::new(),
            description: None,
        });
        m = validate::apply_variant(&m, &name, report)?;
        m.variants = variants;
    }
    if report.has_errors() {
        return None;
    }
    Some(m)
}

/// Reads a model and the definitions of the libraries it imports.
pub fn read_model(source: ModelText, report: &mut Report) -> Option<model::Model> {
    if let Some(m) = source.read {
        return Some(m.clone());
    }
    let mut m = model::read(source.text, report)?;
    if !m.imports.is_empty() {
        definitions::import(&mut m, source.dir, report);
    }
    definitions::shipped::add_needed(&mut m, report);
    if let Some(e) = source.edits {
        model::edits::apply(&mut m, e, report);
    }
    Some(m)
}

/// Runs `f` on the source with its model read once ([`ModelText::read`]), when reading it
/// finds nothing to say; otherwise on the source as it is, so that every compile reports the
/// file's mistakes as before.
pub fn read_once<R>(source: ModelText, f: impl FnOnce(ModelText) -> R) -> R {
    if source.read.is_some() {
        return f(source);
    }
    let mut report = Report::default();
    match read_model(source, &mut report) {
        Some(m) if report.items.is_empty() => f(ModelText {
            read: Some(&m),
            ..source
        }),
        _ => f(source),
    }
}

/// What checking one model file found: all diagnostics, the base model when valid, and the
/// names of the variants that checked clean (each variant's model is freed once checked: a
/// hundred variants of a large network held a hundred checked copies of it).
pub struct Checked {
    pub report: Report,
    pub base: Option<validate::Checked>,
    pub variants: Vec<String>,
}

/// Reads, validates and checks the network of the base model and of every variant, collecting
/// every diagnostic. Never panics.
pub fn check_source<'a>(source: impl Into<ModelText<'a>>) -> Checked {
    let mut report = Report::default();
    let Some(model) = read_model(source.into(), &mut report) else {
        return Checked {
            report,
            base: None,
            variants: Vec::new(),
        };
    };
    let declared: Vec<String> = model.nodes.iter().map(|n| n.name.value.clone()).collect();
    let mut notes = Vec::new();
    let base = validate::validate(&model, None, &mut report);
    // Without variants, the model as written is not needed past validation: free it before the
    // equations are built (at 10^5 masses it is hundreds of MB). The variants are made from it.
    let model = (!model.variants.is_empty()).then_some(model);
    let base = base.and_then(|mut b| {
        notes = validate::default_notes(&b);
        let net = network::Network::build(&b);
        network::check(&b, &net, &declared, &mut report);
        drop(net);
        b.netlist = Vec::new();
        check_structure(b, &mut report)
    });
    let mut variants = Vec::new();
    for (model, v) in model
        .iter()
        .flat_map(|m| m.variants.iter().map(move |v| (m, v)))
    {
        let Some(vm) = validate::apply_variant(model, &v.name.value, &mut report) else {
            continue;
        };
        if let Some(mut c) = validate::validate(&vm, Some(&v.name.value), &mut report) {
            drop(vm);
            let net = network::Network::build(&c);
            network::check(&c, &net, &declared, &mut report);
            drop(net);
            c.netlist = Vec::new();
            if check_structure(c, &mut report).is_some() {
                variants.push(v.name.value.clone());
            }
        }
    }
    for n in notes {
        report.push(n);
    }
    // Errors first, then warnings, then notes; within each, in the order found (file order).
    report.items.sort_by_key(|d| d.severity);
    Checked {
        report,
        base,
        variants,
    }
}

/// Compiles the model's equations when the earlier stages found no error, adding the structural
/// errors and start-value warnings to the report. The model is handed to the compiler and taken
/// back, not copied: at 10^5 masses the copy was 210 MB of the check's 1.39 GB. None when the
/// structure has errors (the model is then not summarised).
fn check_structure(m: validate::Checked, report: &mut Report) -> Option<validate::Checked> {
    if report.has_errors() {
        return Some(m);
    }
    match analysis::prepare(m) {
        Ok(p) => {
            for w in p.start_point().warnings {
                report.push(w);
            }
            Some(p.model)
        }
        Err(diags) => {
            for d in diags {
                report.push(d);
            }
            None
        }
    }
}

/// What compiling one model for a run found.
pub struct Compiled {
    pub report: Report,
    pub prepared: Option<analysis::Prepared>,
    /// Wall time of each stage, in pipeline order (`bondsim run --timings`).
    pub timings: Vec<(&'static str, std::time::Duration)>,
}

/// Reads a model, applies a variant and parameter overrides (`--set NAME=VALUE`, after the
/// variant's own settings), validates, checks the network and compiles the equations.
pub fn compile_source<'a>(
    source: impl Into<ModelText<'a>>,
    variant: Option<&str>,
    sets: &[(String, String)],
) -> Compiled {
    let source = source.into();
    let mut report = Report::default();
    let mut timings: Vec<(&'static str, std::time::Duration)> = Vec::new();
    let done = |report: Report| Compiled {
        report,
        prepared: None,
        timings: Vec::new(),
    };
    let Some((mut checked, declared)) = validated(source, variant, sets, &mut report, &mut timings)
    else {
        return done(report);
    };
    let mut lap = Lap::start();
    let net = network::Network::build(&checked);
    network::check(&checked, &net, &declared, &mut report);
    drop(net);
    checked.netlist = Vec::new();
    if report.has_errors() {
        return done(report);
    }
    lap.done("network checks", &mut timings);
    match analysis::prepare_timed(checked, &mut timings) {
        Ok(p) => {
            let start = std::time::Instant::now();
            for w in p.start_point().warnings {
                report.push(w);
            }
            timings.push(("start values", start.elapsed()));
            Compiled {
                report,
                prepared: Some(p),
                timings,
            }
        }
        Err(diags) => {
            for d in diags {
                report.push(d);
            }
            done(report)
        }
    }
}

/// The wall time of each stage in turn (`bondsim run --timings`).
struct Lap(std::time::Instant);

impl Lap {
    fn start() -> Lap {
        Lap(std::time::Instant::now())
    }
    /// The stage `name` ends now: its time since the last one ended.
    fn done(&mut self, name: &'static str, timings: &mut Vec<(&'static str, std::time::Duration)>) {
        let now = std::time::Instant::now();
        timings.push((name, now - self.0));
        self.0 = now;
    }
}

/// The front of [`compile_source`]: the model read, its variant and overrides applied, and
/// validated (with the names of its declared nodes, which the network checks need). None when
/// the report has errors. Adds the stages' times to `timings`.
fn validated(
    source: ModelText,
    variant: Option<&str>,
    sets: &[(String, String)],
    report: &mut Report,
    timings: &mut Vec<(&'static str, std::time::Duration)>,
) -> Option<(validate::Checked, Vec<String>)> {
    let mut lap = Lap::start();
    let model = read_model(source, report)?;
    lap.done("read (JSON, spans)", timings);
    let declared: Vec<String> = model.nodes.iter().map(|n| n.name.value.clone()).collect();
    let mut m = select_variant(
        model,
        variant,
        source.edits.map_or(&[][..], |e| &e.removals),
        report,
    )?;
    for (name, value) in sets {
        if !validate::set_parameter(&mut m, name, value) {
            let known: Vec<String> = m
                .parameters
                .iter()
                .map(|p| format!("`{}`", p.name.value))
                .collect();
            report.push(
                diagnostics::Diagnostic::error(
                    diagnostics::Code::UnknownName,
                    format!("--set {name}: the model has no top-level parameter `{name}`"),
                )
                .help(format!("its parameters: {}", known.join(", "))),
            );
        }
    }
    if report.has_errors() {
        return None;
    }
    let variant = variant.filter(|v| *v != model::BASE_VARIANT);
    let checked = validate::validate(&m, variant, report)?;
    // The model as written is not needed past validation: free it before the equations are
    // built (at 10^5 masses it is hundreds of MB).
    drop(m);
    lap.done("validate", timings);
    Some((checked, declared))
}

/// The model validated with a variant and parameter overrides, as [`compile_source`] validates
/// it, without its network checks and equations: for what a study reads of a point (its
/// parameters' dimensions, a target's settings), at a third of a compile's cost. None when it
/// does not validate (the compile would say why).
pub fn validate_source(
    source: ModelText,
    variant: Option<&str>,
    sets: &[(String, String)],
) -> Option<validate::Checked> {
    let mut report = Report::default();
    validated(source, variant, sets, &mut report, &mut Vec::new()).map(|v| v.0)
}

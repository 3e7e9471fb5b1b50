//! Analyses: each analysis's settings and outputs, its measures (expressions over the model's
//! variables, windows), `periodic`, and the analysis, measure and variant names that `run
//! --out` makes file names of. Sweeps and targets are `studies.rs`.

use super::{
    resolve_ref, split_ref, valid_file_name, value_text, Analysis, Component, Measure, Periodic,
    Stat, Validator, Window,
};
use crate::diagnostics::{did_you_mean, Code, Diagnostic};
use crate::expr::{self, DimOf, Expr};
use crate::model::{list, Model, Param, Spanned, ValueSrc};
use crate::units::Dim;
use std::collections::BTreeMap;

impl Validator<'_> {
    /// An expression of the model's variables, parameters and time (a measure): parsed, names
    /// and references checked, parameters folded; with its dimension when known.
    fn model_expr(
        &mut self,
        src: &Spanned<ValueSrc>,
        comps: &[Component],
        what: &str,
    ) -> Option<(Expr, Option<Dim>)> {
        let e = self.parse_value(src, what)?;
        if !self.names_known(&e, src, what, true) {
            return None;
        }
        let dims = self.check_refs(&e, src, comps, what)?;
        let got = expr::infer_dim(&e, &mut |n| match n {
            Expr::Ref(r) => dims.get(r.as_str()).map(|d| DimOf::Known(*d)),
            Expr::Time => Some(DimOf::Known(Dim::TIME)),
            Expr::Name(s) if s.as_str() == "t" => Some(DimOf::Known(Dim::TIME)),
            _ => self.name_dim(n),
        });
        let dim = match got {
            Err(err) => {
                self.push(
                    Diagnostic::error(
                        Code::DimensionMismatch,
                        format!("in {what}: {}", err.message),
                    )
                    .at_loc(&src.loc),
                );
                return None;
            }
            Ok(DimOf::Known(d)) => Some(d),
            Ok(DimOf::Free) => None,
        };
        let folded = e.substitute(&mut |n| match n {
            Expr::Name(s) if s.as_str() == "t" => Some(Expr::Time),
            Expr::Name(_) => self.name_value(n).map(Expr::num),
            _ => None,
        });
        Some((folded, dim))
    }

    /// A `comp.var` that is an angle (a dimensionless variable such as `yoke.angle`).
    fn angle_ref(
        &mut self,
        src: &Spanned<ValueSrc>,
        comps: &[Component],
        what: &str,
    ) -> Option<(Expr, String)> {
        let (e, dim) = self.model_expr(src, comps, what)?;
        if dim.is_some_and(|d| !d.is_none()) {
            self.push(
                Diagnostic::error(
                    Code::DimensionMismatch,
                    format!(
                        "{what} should be an angle, but `{}` is {}",
                        value_text(src),
                        dim.map(|d| d.describe()).unwrap_or_default()
                    ),
                )
                .at_loc(&src.loc)
                .help("angles: `yoke.angle`, a transformer's `x1` on a rotational primary"),
            );
            return None;
        }
        Some((e, value_text(src)))
    }

    fn periodic(
        &mut self,
        b: &crate::model::Block,
        analysis: &str,
        comps: &[Component],
    ) -> Option<Periodic> {
        let mut angle = None;
        let mut rtol = 1e-5;
        let mut periods = 5usize;
        let mut ok = true;
        for f in &b.fields {
            let what = format!("`periodic.{}` of analysis `{analysis}`", f.name.value);
            match f.name.value.as_str() {
                "angle" => {
                    angle = self.angle_ref(&f.value, comps, &what);
                    // A wrong angle has had its error; it is not missing as well.
                    ok &= angle.is_some();
                }
                "rtol" => match self.field_value(&f.value, Some(Dim::NONE), &what) {
                    Some(x) if x > 0.0 && x < 1.0 => rtol = x,
                    Some(x) => {
                        ok = false;
                        self.push(
                            Diagnostic::error(
                                Code::BadAnalysis,
                                format!("{what} must be between 0 and 1, not {x}"),
                            )
                            .at_loc(&f.value.loc),
                        );
                    }
                    None => ok = false,
                },
                "periods" => match self.count(&f.value, &what, 1, 1000) {
                    Some(n) => periods = n,
                    None => ok = false,
                },
                _ => {
                    ok = false;
                    let keys = "`periodic` takes `angle` (required), `rtol` (default 1e-5) and `periods` (default 5)";
                    self.push(
                        Diagnostic::error(
                            Code::UnknownKey,
                            format!(
                                "unknown key `{}` in `periodic` of analysis `{analysis}`",
                                f.name.value
                            ),
                        )
                        .at_loc(&f.name.loc)
                        .help(
                            match did_you_mean(&f.name.value, ["angle", "rtol", "periods"]) {
                                Some(s) => format!("{s} ({keys})"),
                                None => keys.to_string(),
                            },
                        ),
                    );
                }
            }
        }
        let Some((angle, angle_text)) = angle else {
            if ok {
                self.push(
                    Diagnostic::error(Code::MissingKey, format!("`periodic` of analysis `{analysis}` has no `angle`"))
                        .at_loc(&b.loc)
                        .help("name the angle whose revolutions are the periods: \"angle\": \"yoke.angle\""),
                );
            }
            return None;
        };
        ok.then_some(Periodic {
            angle_text,
            angle,
            rtol,
            periods,
        })
    }

    /// A whole number between `min` and `max`.
    pub(super) fn count(
        &mut self,
        v: &Spanned<ValueSrc>,
        what: &str,
        min: usize,
        max: usize,
    ) -> Option<usize> {
        let x = self.field_value(v, Some(Dim::NONE), what)?;
        if x.fract() != 0.0 || x < min as f64 || x > max as f64 {
            self.push(
                Diagnostic::error(
                    Code::BadAnalysis,
                    format!("{what} must be a whole number from {min} to {max}, not {x}"),
                )
                .at_loc(&v.loc),
            );
            return None;
        }
        Some(x as usize)
    }

    fn measure(
        &mut self,
        md: &crate::model::MeasureDecl,
        analysis: &str,
        comps: &[Component],
        periodic: bool,
    ) -> Option<Measure> {
        let what = format!("measure `{}` of analysis `{analysis}`", md.name.value);
        let stats: Vec<&Param> = md
            .fields
            .iter()
            .filter(|f| Stat::ALL.iter().any(|s| s.0 == f.name.value))
            .collect();
        let stat_names: Vec<&str> = Stat::ALL.iter().map(|s| s.0).collect();
        if stats.len() != 1 {
            self.push(
                Diagnostic::error(
                    if stats.is_empty() { Code::MissingKey } else { Code::BadAnalysis },
                    format!("{what} needs exactly one of {}", list(&stat_names)),
                )
                .at_loc(&md.loc)
                .help("for example { \"mean\": \"supply.power\" } or { \"frequency\": \"yoke.angle\" }"),
            );
            return None;
        }
        let sp = stats[0];
        let stat = Stat::ALL
            .iter()
            .find(|s| s.0 == sp.name.value)
            .map(|s| s.1)?;
        let (expr, dim) = if stat == Stat::Frequency {
            let (e, _) = self.angle_ref(&sp.value, comps, &what)?;
            (e, Some(Dim::FREQUENCY))
        } else {
            let (e, d) = self.model_expr(&sp.value, comps, &what)?;
            (e, d)
        };
        let mut periods = None;
        let mut of = None;
        let (mut from, mut to) = (None, None);
        let mut ok = true;
        for f in &md.fields {
            let key = f.name.value.as_str();
            let fwhat = format!("`{key}` of {what}");
            match key {
                _ if std::ptr::eq(f, sp) => {}
                "periods" => periods = self.count(&f.value, &fwhat, 1, 100_000),
                "of" => of = self.angle_ref(&f.value, comps, &fwhat).map(|x| x.0),
                "from" => from = self.field_value(&f.value, Some(Dim::TIME), &fwhat),
                "to" => to = self.field_value(&f.value, Some(Dim::TIME), &fwhat),
                _ => {
                    ok = false;
                    let mut known = stat_names.clone();
                    known.extend(["periods", "of", "from", "to"]);
                    let mut d = Diagnostic::error(
                        Code::UnknownKey,
                        format!("unknown key `{key}` in {what}"),
                    )
                    .at_loc(&f.name.loc);
                    d = d.help(match did_you_mean(key, known.iter().copied()) {
                        Some(h) => format!("{h} (measure keys: {})", list(&known)),
                        None => format!("measure keys: {}", list(&known)),
                    });
                    self.push(d);
                }
            }
            if matches!(key, "periods" | "of" | "from" | "to")
                && periods.is_none()
                && of.is_none()
                && from.is_none()
                && to.is_none()
            {
                ok = false;
            }
        }
        if !ok {
            return None;
        }
        let window = match (periods, from, to) {
            (Some(_), Some(_), _) | (Some(_), _, Some(_)) => {
                self.push(
                    Diagnostic::error(Code::BadAnalysis, format!("{what} has both `periods` and a time window"))
                        .at_loc(&md.loc)
                        .help("average over the last N periods (`periods`, `of`) or between two times (`from`, `to`), not both"),
                );
                return None;
            }
            (Some(n), None, None) => {
                match of {
                    Some(angle) => Window::Periods {
                        angle: Some(angle),
                        n,
                    },
                    None if periodic => Window::Periods { angle: None, n },
                    None => {
                        self.push(
                        Diagnostic::error(Code::MissingKey, format!("{what} counts `periods` but of which angle?"))
                            .at_loc(&md.loc)
                            .help("add \"of\": \"yoke.angle\", or give the analysis a `periodic` block"),
                    );
                        return None;
                    }
                }
            }
            (None, None, None) => Window::Default,
            (None, from, to) => {
                if let (Some(a), Some(b)) = (from, to) {
                    if b <= a {
                        self.push(
                            Diagnostic::error(
                                Code::BadAnalysis,
                                format!("{what} ends ({b} s) before it starts ({a} s)"),
                            )
                            .at_loc(&md.loc),
                        );
                        return None;
                    }
                }
                Window::Time {
                    from: from.unwrap_or(0.0),
                    to,
                }
            }
        };
        Some(Measure {
            name: md.name.value.clone(),
            stat,
            text: value_text(&sp.value),
            expr,
            dim,
            window,
            loc: md.loc.clone(),
            settles: true,
        })
    }

    pub(super) fn analyses(&mut self, m: &Model, comps: &[Component]) -> Vec<Analysis> {
        let mut out = self.analyses_each(m, comps);
        self.check_study_links(m, &mut out);
        out
    }

    /// An analysis, measure or variant name that is not a plain name ([`valid_file_name`]).
    fn check_file_name(&mut self, name: &Spanned<String>, what: &str) {
        if valid_file_name(&name.value) {
            return;
        }
        let shown = if name.value.is_empty() {
            format!("{what} name cannot be empty")
        } else {
            format!("`{}` cannot be {what} name", name.value)
        };
        self.push(
            Diagnostic::error(Code::BadExpression, shown)
                .at_loc(&name.loc)
                .help("these names use letters, digits, `_` and `-`, starting with a letter or digit (`bondsim run --out` names files after them)"),
        );
    }

    /// The variants' names, or only the applied variant's when one is (the base model's
    /// validation checks them all, and each variant's would check them all again: with
    /// thousands of variants, `check` was quadratic in them).
    pub(super) fn variant_names(&mut self, m: &Model, variant: Option<&str>) {
        for v in &m.variants {
            if variant.is_none_or(|applied| applied == v.name.value) {
                self.check_file_name(&v.name, "a variant");
            }
        }
    }

    fn analyses_each(&mut self, m: &Model, comps: &[Component]) -> Vec<Analysis> {
        let mut out = Vec::new();
        let mut names: BTreeMap<&str, ()> = BTreeMap::new();
        for a in &m.analyses {
            self.check_file_name(&a.name, "an analysis");
            for md in &a.measures {
                self.check_file_name(&md.name, "a measure");
            }
            if names.insert(a.name.value.as_str(), ()).is_some() {
                self.push(
                    Diagnostic::error(
                        Code::DuplicateName,
                        format!("two analyses are named `{}`", a.name.value),
                    )
                    .at_loc(&a.name.loc),
                );
                continue;
            }
            if matches!(a.kind.value.as_str(), "sweep" | "target" | "monte_carlo") {
                if let Some(x) = self.study(a, m) {
                    out.push(x);
                }
                continue;
            }
            if a.kind.value != "transient" {
                continue;
            }
            let get = |v: &mut Self, key: &str, dim: Dim| -> Option<Option<f64>> {
                let Some(p) = a.settings.iter().find(|p| p.name.value == key) else {
                    return Some(None);
                };
                let what = format!("`{}` of analysis `{}`", key, a.name.value);
                let x = v.field_value(&p.value, Some(dim), &what)?;
                if !(x.is_finite() && (x > 0.0 || key == "start")) || (key == "start" && x < 0.0) {
                    v.push(
                        Diagnostic::error(
                            Code::BadAnalysis,
                            format!(
                                "{what} must be {}, not {x}",
                                if key == "start" {
                                    "zero or more"
                                } else {
                                    "more than zero"
                                }
                            ),
                        )
                        .at_loc(&p.value.loc),
                    );
                    return None;
                }
                Some(Some(x))
            };
            let start = get(self, "start", Dim::TIME);
            let stop = get(self, "stop", Dim::TIME);
            let step = get(self, "step", Dim::TIME);
            let rtol = get(self, "rtol", Dim::NONE);
            let atol = get(self, "atol", Dim::NONE);
            let max_step = get(self, "max_step", Dim::TIME);
            let mut ok = [start, stop, step, rtol, atol, max_step]
                .iter()
                .all(Option::is_some);
            let mut sparse = None;
            if let Some(p) = a.settings.iter().find(|p| p.name.value == "linear_solver") {
                match &p.value.value {
                    ValueSrc::Text(t) if t == "auto" => {}
                    ValueSrc::Text(t) if t == "dense" => sparse = Some(false),
                    ValueSrc::Text(t) if t == "sparse" => sparse = Some(true),
                    _ => {
                        ok = false;
                        self.push(
                            Diagnostic::error(
                                Code::BadAnalysis,
                                format!(
                                    "`linear_solver` of analysis `{}` must be \"auto\", \"dense\" or \"sparse\"",
                                    a.name.value
                                ),
                            )
                            .at_loc(&p.value.loc)
                            .help("\"auto\" (the default) picks SUNDIALS' dense LU for small systems and faer's sparse LU from 64 unknowns on"),
                        );
                    }
                }
            }
            let mut error_test_all = false;
            if let Some(p) = a.settings.iter().find(|p| p.name.value == "error_test") {
                match &p.value.value {
                    ValueSrc::Text(t) if t == "states" => {}
                    ValueSrc::Text(t) if t == "all" => error_test_all = true,
                    _ => {
                        ok = false;
                        self.push(
                            Diagnostic::error(
                                Code::BadAnalysis,
                                format!(
                                    "`error_test` of analysis `{}` must be \"states\" or \"all\"",
                                    a.name.value
                                ),
                            )
                            .at_loc(&p.value.loc)
                            .help("\"states\" (the default) tests only the states' local errors; \"all\" also the algebraic unknowns'"),
                        );
                    }
                }
            }
            let start = start.flatten().unwrap_or(0.0);
            let (stop, step) = (stop.flatten(), step.flatten());
            for (key, v) in [("stop", stop), ("step", step)] {
                if v.is_none() && ok {
                    ok = false;
                    self.push(
                        Diagnostic::error(
                            Code::MissingKey,
                            format!("transient analysis `{}` has no `{key}`", a.name.value),
                        )
                        .at_loc(&a.name.loc)
                        .help(if key == "stop" {
                            "add \"stop\": \"0.6 s\" (the end time)"
                        } else {
                            "add \"step\": \"0.1 ms\" (the output interval)"
                        }),
                    );
                }
            }
            if let (Some(stop), Some(step)) = (stop, step) {
                if stop <= start {
                    ok = false;
                    self.push(
                        Diagnostic::error(
                            Code::BadAnalysis,
                            format!(
                                "analysis `{}` stops ({stop} s) before it starts ({start} s)",
                                a.name.value
                            ),
                        )
                        .at_loc(&a.loc),
                    );
                } else if (stop - start) / step > 1e8 {
                    ok = false;
                    self.push(
                        Diagnostic::error(
                            Code::BadAnalysis,
                            format!(
                                "analysis `{}` asks for {:.0} output points",
                                a.name.value,
                                (stop - start) / step
                            ),
                        )
                        .at_loc(&a.loc)
                        .help("use a larger `step`: at most 1e8 output points"),
                    );
                }
            }
            let mut outputs = Vec::new();
            for o in &a.outputs {
                if self.refers_to_failed_component(&o.value) {
                    ok = false;
                    continue;
                }
                match resolve_ref(&o.value, comps) {
                    Ok((ci, _)) => outputs.push((
                        o.value.clone(),
                        ci,
                        split_ref(&o.value, |n| comps.iter().any(|c| c.name == n))
                            .map(|x| x.1.to_string())
                            .unwrap_or_default(),
                    )),
                    Err((m, help)) => {
                        ok = false;
                        let mut d = Diagnostic::error(
                            Code::UnknownVariable,
                            format!("output `{}` of analysis `{}`: {m}", o.value, a.name.value),
                        )
                        .at_loc(&o.loc);
                        if let Some(h) = help {
                            d = d.help(h);
                        }
                        self.push(d);
                    }
                }
            }
            let periodic = match &a.periodic {
                Some(b) => {
                    let p = self.periodic(b, &a.name.value, comps);
                    ok &= p.is_some();
                    p
                }
                None => None,
            };
            let mut measures = Vec::new();
            for md in &a.measures {
                match self.measure(md, &a.name.value, comps, periodic.is_some()) {
                    Some(x) => measures.push(x),
                    None => ok = false,
                }
            }
            if ok {
                out.push(Analysis {
                    measures,
                    periodic,
                    sweep: None,
                    target: None,
                    name: a.name.value.clone(),
                    kind: a.kind.value.clone(),
                    start,
                    stop: stop.unwrap_or(0.0),
                    step: step.unwrap_or(0.0),
                    rtol: rtol.flatten(),
                    atol: atol.flatten(),
                    max_step: max_step.flatten(),
                    error_test_all,
                    sparse,
                    outputs,
                    loc: a.loc.clone(),
                });
            }
        }
        out
    }
}

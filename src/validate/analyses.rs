//! Analyses: each analysis's settings and outputs, its measures (expressions over the model's
//! variables, windows), `periodic`, sweeps and targets and the analyses they run, and the
//! analysis, measure and variant names that `run --out` makes file names of.

use super::{
    resolve_ref, split_ref, suggest, valid_file_name, value_text, Analysis, Component, Measure,
    Periodic, Stat, SweepSpec, TargetSpec, Validator, Window, MAX_SWEEP_POINTS,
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

    /// A `sweep` or `target` analysis; links to other analyses are checked afterwards.
    fn study(&mut self, a: &crate::model::AnalysisDecl, m: &Model) -> Option<Analysis> {
        let name = &a.name.value;
        let setting = |key: &str| a.settings.iter().find(|p| p.name.value == key);
        let text_of = |key: &str| setting(key).map(|p| value_text(&p.value));
        let mut ok = true;
        let Some(inner) = text_of("analysis") else {
            self.push(
                Diagnostic::error(
                    Code::MissingKey,
                    format!("{} analysis `{name}` has no `analysis`", a.kind.value),
                )
                .at_loc(&a.name.loc)
                .help("name the analysis it runs: \"analysis\": \"steady\""),
            );
            return None;
        };
        let variants: Vec<Option<String>> = match a.lists.iter().find(|l| l.0.value == "variants") {
            Some((_, items)) => items
                .iter()
                .map(|v| {
                    if v.value == crate::model::BASE_VARIANT {
                        return None;
                    }
                    if !m.variants.iter().any(|x| x.name.value == v.value) {
                        ok = false;
                        let known: Vec<&str> = m.variants.iter().map(|x| x.name.value.as_str()).collect();
                        self.push(
                            Diagnostic::error(Code::UnknownComponentRef, format!("analysis `{name}` names variant `{}`, which the model does not have", v.value))
                                .at_loc(&v.loc)
                                .help(if known.is_empty() { "this model declares no variants".to_string() } else { format!("variants: `base` (the model as written), {}", list(&known)) }),
                        );
                    }
                    Some(v.value.clone())
                })
                .collect(),
            None => vec![None],
        };
        let param_exists = |p: &str| m.parameters.iter().any(|x| x.name.value == p);
        let known_params: Vec<&str> = m.parameters.iter().map(|x| x.name.value.as_str()).collect();
        let base = Analysis {
            name: name.clone(),
            kind: a.kind.value.clone(),
            start: 0.0,
            stop: 0.0,
            step: 0.0,
            rtol: None,
            atol: None,
            max_step: None,
            error_test_all: false,
            sparse: None,
            measures: Vec::new(),
            periodic: None,
            sweep: None,
            target: None,
            outputs: Vec::new(),
            loc: a.loc.clone(),
        };
        if a.kind.value == "sweep" {
            let mut parameters = Vec::new();
            if a.sweep.is_empty() {
                ok = false;
                self.push(
                    Diagnostic::error(Code::MissingKey, format!("sweep `{name}` has no `parameters`"))
                        .at_loc(&a.name.loc)
                        .help("\"parameters\": { \"V\": { \"from\": \"4 V\", \"to\": \"6 V\", \"step\": \"0.5 V\" } }"),
                );
            }
            for sp in &a.sweep {
                let pwhat = format!("swept parameter `{}` of `{name}`", sp.name.value);
                if !param_exists(&sp.name.value) {
                    ok = false;
                    let mut d = Diagnostic::error(
                        Code::UnknownName,
                        format!(
                            "sweep `{name}` varies `{}`, which is not a top-level parameter",
                            sp.name.value
                        ),
                    )
                    .at_loc(&sp.name.loc);
                    d = d.help(suggest(&sp.name.value, &known_params, "parameters"));
                    self.push(d);
                    continue;
                }
                let dim = self.params.get(&sp.name.value).and_then(|p| p.1.known());
                let mut values = Vec::new();
                for v in &sp.values {
                    match self.field_value(v, dim, &pwhat) {
                        Some(x) => values.push(x),
                        None => ok = false,
                    }
                }
                if let Some(r) = &sp.range {
                    let get = |v: &mut Self, key: &str| {
                        r.fields.iter().find(|f| f.name.value == key).and_then(|f| {
                            v.field_value(
                                &f.value,
                                if key == "count" { Some(Dim::NONE) } else { dim },
                                &pwhat,
                            )
                        })
                    };
                    let (from, to) = (get(self, "from"), get(self, "to"));
                    let (step, count) = (get(self, "step"), get(self, "count"));
                    // A field whose value or key has had its error: the range is not judged
                    // whole as well.
                    let given = |key: &str| r.fields.iter().any(|f| f.name.value == key);
                    let mut reported =
                        [(from, "from"), (to, "to"), (step, "step"), (count, "count")]
                            .iter()
                            .any(|(value, key)| value.is_none() && given(key));
                    for f in &r.fields {
                        let range_keys = ["from", "to", "step", "count"];
                        if !range_keys.contains(&f.name.value.as_str()) {
                            ok = false;
                            reported = true;
                            let keys = "a range takes `from`, `to`, and `step` or `count`";
                            self.push(
                                Diagnostic::error(
                                    Code::UnknownKey,
                                    format!("unknown key `{}` in {pwhat}", f.name.value),
                                )
                                .at_loc(&f.name.loc)
                                .help(
                                    match did_you_mean(&f.name.value, range_keys) {
                                        Some(s) => format!("{s} ({keys})"),
                                        None => keys.to_string(),
                                    },
                                ),
                            );
                        }
                    }
                    match (from, to, step, count) {
                        (Some(a0), Some(b0), Some(h), None)
                            if h > 0.0 && b0 >= a0 && (b0 - a0) / h <= 10_000.0 =>
                        {
                            let n = ((b0 - a0) / h + 1e-9).floor() as usize;
                            // Rounded to 12 digits: 0.1 + 2*0.1 reads 0.3, not 0.30000000000000004.
                            values.extend((0..=n).map(|i| round12(a0 + i as f64 * h)));
                        }
                        (Some(a0), Some(b0), None, Some(c))
                            if (1.0..=10_000.0).contains(&c) && c.fract() == 0.0 =>
                        {
                            let c = c as usize;
                            values.extend((0..c).map(|i| {
                                if c == 1 {
                                    a0
                                } else {
                                    a0 + (b0 - a0) * i as f64 / (c - 1) as f64
                                }
                            }));
                        }
                        _ if reported => ok = false,
                        _ => {
                            ok = false;
                            self.push(
                                Diagnostic::error(Code::BadAnalysis, format!("{pwhat}: a range needs `from`, `to` (not below `from`) and a positive `step` or a whole `count`, at most 10000 values"))
                                    .at_loc(&r.loc),
                            );
                        }
                    }
                }
                parameters.push((sp.name.value.clone(), values));
            }
            // The grid is the product of the parameters' values: bounded before anything is
            // allocated for it (3 parameters of 3000 values each once passed and ran out of memory).
            let points = parameters
                .iter()
                .fold(1usize, |n, (_, v)| n.saturating_mul(v.len().max(1)));
            if ok && points > MAX_SWEEP_POINTS {
                ok = false;
                let sizes: Vec<String> = parameters
                    .iter()
                    .map(|(name, v)| {
                        format!("{} of `{name}`", crate::output::counted(v.len(), "value"))
                    })
                    .collect();
                self.push(
                    Diagnostic::error(
                        Code::BadAnalysis,
                        format!(
                            "sweep `{}` has {} points ({}), more than the {MAX_SWEEP_POINTS} a sweep may have",
                            a.name.value,
                            if points == usize::MAX { "more than 10^19".to_string() } else { points.to_string() },
                            sizes.join(" x ")
                        ),
                    )
                    .at_loc(&a.name.loc)
                    .help("sweep fewer values (a coarser `step`), or split the study into several sweeps"),
                );
            }
            let measures = a
                .lists
                .iter()
                .find(|l| l.0.value == "measures")
                .map(|(_, items)| items.iter().map(|i| i.value.clone()).collect())
                .unwrap_or_default();
            return ok.then_some(Analysis {
                sweep: Some(SweepSpec {
                    analysis: inner,
                    parameters,
                    variants,
                    measures,
                    continuation: a.continuation.as_ref().map(|c| c.value),
                    monte_carlo: None,
                }),
                ..base
            });
        }
        if a.kind.value == "monte_carlo" {
            return self.monte_carlo(a, m, inner, variants, base, ok);
        }
        // target
        let need = |v: &mut Self, key: &str, example: &str| -> Option<String> {
            match text_of(key) {
                Some(t) => Some(t),
                None => {
                    v.push(
                        Diagnostic::error(
                            Code::MissingKey,
                            format!("target `{name}` has no `{key}`"),
                        )
                        .at_loc(&a.name.loc)
                        .help(format!("for example \"{key}\": {example}")),
                    );
                    None
                }
            }
        };
        let parameter = need(self, "parameter", "\"V\"");
        let measure = need(self, "measure", "\"f\"");
        let value_src = setting("value");
        if value_src.is_none() {
            need(self, "value", "\"100 Hz\"");
        }
        let parameter = parameter?;
        if !param_exists(&parameter) {
            let mut d = Diagnostic::error(
                Code::UnknownName,
                format!("target `{name}` varies `{parameter}`, which is not a top-level parameter"),
            )
            .at_loc(
                &setting("parameter")
                    .map(|p| p.value.loc.clone())
                    .unwrap_or_default(),
            );
            d = d.help(suggest(&parameter, &known_params, "parameters"));
            self.push(d);
            return None;
        }
        let pdim = self.params.get(&parameter).and_then(|p| p.1.known());
        let what = format!("`value` of target `{name}`");
        let value = self.field_value(&value_src?.value, None, &what)?;
        let bracket = match &a.bracket {
            Some((vals, loc)) if vals.len() == 2 => {
                let lo = self.field_value(&vals[0], pdim, &format!("`bracket` of target `{name}`"));
                let hi = self.field_value(&vals[1], pdim, &format!("`bracket` of target `{name}`"));
                match (lo, hi) {
                    (Some(l), Some(h)) if l < h => (l, h),
                    (Some(_), Some(_)) => {
                        self.push(
                            Diagnostic::error(
                                Code::BadAnalysis,
                                format!("`bracket` of target `{name}` must go from low to high"),
                            )
                            .at_loc(loc),
                        );
                        return None;
                    }
                    _ => return None,
                }
            }
            Some((_, loc)) => {
                self.push(
                    Diagnostic::error(
                        Code::BadAnalysis,
                        format!("`bracket` of target `{name}` needs two values, low and high"),
                    )
                    .at_loc(loc),
                );
                return None;
            }
            None => {
                self.push(
                    Diagnostic::error(Code::MissingKey, format!("target `{name}` has no `bracket`"))
                        .at_loc(&a.name.loc)
                        .help("two values of the parameter between which the measure crosses the value: \"bracket\": [\"3 V\", \"8 V\"]"),
                );
                return None;
            }
        };
        let tol = match setting("tol") {
            Some(p) => match self.field_value(
                &p.value,
                Some(Dim::NONE),
                &format!("`tol` of target `{name}`"),
            ) {
                Some(x) if x > 0.0 && x < 0.1 => x,
                Some(x) => {
                    self.push(
                        Diagnostic::error(
                            Code::BadAnalysis,
                            format!("`tol` of target `{name}` must be between 0 and 0.1, not {x}"),
                        )
                        .at_loc(&p.value.loc),
                    );
                    return None;
                }
                None => return None,
            },
            None => 1e-6,
        };
        let max_iter = match setting("max_iter") {
            Some(p) => self.count(&p.value, &format!("`max_iter` of target `{name}`"), 1, 200)?,
            None => 40,
        };
        let measure = measure?;
        ok.then_some(Analysis {
            target: Some(TargetSpec {
                analysis: inner,
                parameter,
                measure,
                value,
                bracket,
                tol,
                max_iter,
                variants,
                continuation: a.continuation.as_ref().map(|c| c.value),
            }),
            ..base
        })
    }

    /// A sweep or target runs another analysis of the same model: it must exist, not be itself,
    /// and a target's measure must be one of that analysis's measures.
    fn check_study_links(&mut self, m: &Model, out: &mut Vec<Analysis>) {
        let snapshot: Vec<(String, String, Vec<String>, bool)> = out
            .iter()
            .map(|a| {
                (
                    a.name.clone(),
                    a.kind.clone(),
                    a.measures.iter().map(|x| x.name.clone()).collect(),
                    a.target.is_some(),
                )
            })
            .collect();
        let mut bad = Vec::new();
        for (i, a) in out.iter().enumerate() {
            let (inner, wanted): (&str, Vec<&str>) = match (&a.sweep, &a.target) {
                (Some(s), _) => (&s.analysis, s.measures.iter().map(String::as_str).collect()),
                (_, Some(t)) => (&t.analysis, vec![t.measure.as_str()]),
                _ => continue,
            };
            let loc = m
                .analyses
                .iter()
                .find(|d| d.name.value == a.name)
                .map(|d| d.loc.clone())
                .unwrap_or_default();
            let names: Vec<&str> = m.analyses.iter().map(|d| d.name.value.as_str()).collect();
            let Some(target) = snapshot.iter().find(|s| s.0 == inner) else {
                bad.push(i);
                if names.contains(&inner) {
                    // It is declared but has mistakes of its own, reported already.
                    continue;
                }
                let mut d = Diagnostic::error(
                    Code::BadAnalysis,
                    format!(
                        "analysis `{}` runs `{inner}`, which is not an analysis of this model",
                        a.name
                    ),
                )
                .at_loc(&loc);
                d = d.help(suggest(inner, &names, "analyses"));
                self.push(d);
                continue;
            };
            if target.0 == a.name
                || (a.target.is_some() && target.1 != "transient")
                || (a.sweep.is_some() && matches!(target.1.as_str(), "sweep" | "monte_carlo"))
            {
                bad.push(i);
                self.push(
                    Diagnostic::error(
                        Code::BadAnalysis,
                        format!(
                            "analysis `{}` cannot run `{inner}` (a {})",
                            a.name, target.1
                        ),
                    )
                    .at_loc(&loc)
                    .help("a target runs a transient; a sweep or a Monte Carlo study runs a transient or a target"),
                );
                continue;
            }
            // A sweep over a target reports the target's measures (its inner transient's).
            let available: Vec<String> = if target.3 {
                let transient = out
                    .iter()
                    .find(|x| x.name == inner)
                    .and_then(|x| x.target.as_ref())
                    .and_then(|t| snapshot.iter().find(|s| s.0 == t.analysis));
                match transient {
                    Some(s) => s.2.clone(),
                    // The target's transient has mistakes of its own, reported already: its
                    // measures are unknown, not missing (no cascade of "does not declare").
                    None => {
                        bad.push(i);
                        continue;
                    }
                }
            } else {
                target.2.clone()
            };
            for w in wanted {
                if !available.iter().any(|x| x == w) {
                    bad.push(i);
                    let av: Vec<&str> = available.iter().map(String::as_str).collect();
                    self.push(
                        Diagnostic::error(Code::BadAnalysis, format!("analysis `{}` uses measure `{w}`, which `{inner}` does not declare", a.name))
                            .at_loc(&loc)
                            .help(if av.is_empty() { format!("`{inner}` declares no measures") } else { format!("measures of `{inner}`: {}", list(&av)) }),
                    );
                }
            }
        }
        bad.sort_unstable();
        bad.dedup();
        for i in bad.into_iter().rev() {
            out.remove(i);
        }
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

    pub(super) fn variant_names(&mut self, m: &Model) {
        for v in &m.variants {
            self.check_file_name(&v.name, "a variant");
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

fn round12(x: f64) -> f64 {
    format!("{x:.11e}").parse().unwrap_or(x)
}

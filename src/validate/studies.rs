//! Studies: a `sweep` (its grid, the values of each swept parameter, within the points a run
//! may hold) or a `target` (its parameter, bracket and goal), and their links to the analyses
//! they run (which must exist, not be themselves, and give the measure a target asks for).

use super::suggest;
use super::{value_text, Analysis, SweepSpec, TargetSpec, Validator, MAX_SWEEP_POINTS};
use crate::diagnostics::{did_you_mean, Code, Diagnostic};
use crate::model::{list, Model};
use crate::units::Dim;

impl Validator<'_> {
    /// A `sweep` or `target` analysis; links to other analyses are checked afterwards.
    pub(super) fn study(&mut self, a: &crate::model::AnalysisDecl, m: &Model) -> Option<Analysis> {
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
        // A set: a study may list thousands of variants.
        let declared: std::collections::BTreeSet<&str> =
            m.variants.iter().map(|x| x.name.value.as_str()).collect();
        let variants: Vec<Option<String>> = match a.lists.iter().find(|l| l.0.value == "variants") {
            Some((_, items)) => items
                .iter()
                .map(|v| {
                    if v.value == crate::model::BASE_VARIANT {
                        return None;
                    }
                    if !declared.contains(v.value.as_str()) {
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
    pub(super) fn check_study_links(&mut self, m: &Model, out: &mut Vec<Analysis>) {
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
}

fn round12(x: f64) -> f64 {
    format!("{x:.11e}").parse().unwrap_or(x)
}

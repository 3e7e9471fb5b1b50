//! Monte Carlo studies (`"type": "monte_carlo"`): each varied parameter's distribution, the
//! sample count, the seed and the histogram bins, checked and converted to SI.
//!
//! A distribution is written as `{ "distribution": "normal", "mean": "1184 N/m", "sd": "20 N/m" }`
//! or with a `tolerance`: a relative half-width such as 0.05 for +-5 %, read as three standard
//! deviations of a normal, the half-width of a uniform, and three standard deviations of ln(x)
//! for a lognormal (so +-5 % spans ln(1.05)). A missing `mean` (normal, uniform with a tolerance)
//! or `median` (lognormal) is the parameter's own value in the model.

use super::{
    suggest, value_text, Analysis, Distribution, MonteCarloSpec, SweepSpec, Validator,
    MAX_MONTE_CARLO_SAMPLES,
};
use crate::diagnostics::{closest, did_you_mean, Code, Diagnostic};
use crate::model::{list, AnalysisDecl, Model};
use crate::units::Dim;

/// The keys each distribution takes, besides `distribution`.
const DISTRIBUTIONS: &[(&str, &[&str])] = &[
    ("normal", &["mean", "sd", "tolerance"]),
    ("uniform", &["from", "to", "mean", "tolerance"]),
    ("lognormal", &["median", "sigma", "tolerance"]),
];

impl Validator<'_> {
    pub(super) fn monte_carlo(
        &mut self,
        a: &AnalysisDecl,
        m: &Model,
        inner: String,
        variants: Vec<Option<String>>,
        base: Analysis,
        mut ok: bool,
    ) -> Option<Analysis> {
        let name = &a.name.value;
        let setting = |key: &str| a.settings.iter().find(|p| p.name.value == key);
        if a.sweep.is_empty() {
            ok = false;
            self.push(
                Diagnostic::error(
                    Code::MissingKey,
                    format!("Monte Carlo study `{name}` has no `parameters`"),
                )
                .at_loc(&a.name.loc)
                .help("\"parameters\": { \"k\": { \"distribution\": \"normal\", \"tolerance\": 0.05 } }"),
            );
        }
        let known_params: Vec<&str> = m.parameters.iter().map(|x| x.name.value.as_str()).collect();
        let mut distributions = Vec::new();
        for sp in &a.sweep {
            let pname = &sp.name.value;
            let what = format!("the distribution of `{pname}` in `{name}`");
            let Some((own, dim)) = self.params.get(pname).map(|p| (p.0, p.1.known())) else {
                ok = false;
                if self.failed.contains(pname) {
                    // Its value's mistake is reported; it is a top-level parameter.
                    continue;
                }
                self.push(
                    Diagnostic::error(
                        Code::UnknownName,
                        format!("Monte Carlo study `{name}` varies `{pname}`, which is not a top-level parameter"),
                    )
                    .at_loc(&sp.name.loc)
                    .help(suggest(pname, &known_params, "parameters")),
                );
                continue;
            };
            let Some(block) = &sp.range else {
                ok = false;
                self.push(
                    Diagnostic::error(Code::BadAnalysis, format!("{what} must be an object, not a list of values"))
                        .at_loc(&sp.loc)
                        .help("{ \"distribution\": \"normal\", \"mean\": \"1184 N/m\", \"sd\": \"20 N/m\" }; a list of values is a sweep's"),
                );
                continue;
            };
            let kinds: Vec<&str> = DISTRIBUTIONS.iter().map(|d| d.0).collect();
            // `distribution` misspelt: reported as the misspelling, and read.
            let misspelt = block.fields.iter().find(|f| {
                f.name.value != "distribution"
                    && closest(&f.name.value, ["distribution"]).is_some()
                    && !DISTRIBUTIONS
                        .iter()
                        .any(|d| d.1.contains(&f.name.value.as_str()))
            });
            let written = block.fields.iter().find(|f| f.name.value == "distribution");
            if let (None, Some(f)) = (written, misspelt) {
                ok = false;
                self.push(
                    Diagnostic::error(
                        Code::UnknownKey,
                        format!("unknown key `{}` in {what}", f.name.value),
                    )
                    .at_loc(&f.name.loc)
                    .help(format!(
                        "did you mean `distribution`? (distributions: {})",
                        list(&kinds)
                    )),
                );
            }
            let Some(kind_field) = written.or(misspelt) else {
                ok = false;
                self.push(
                    Diagnostic::error(Code::MissingKey, format!("{what} has no `distribution`"))
                        .at_loc(&block.loc)
                        .help(format!("distributions: {}", list(&kinds))),
                );
                continue;
            };
            let kind = value_text(&kind_field.value);
            let Some((_, keys)) = DISTRIBUTIONS.iter().find(|d| d.0 == kind) else {
                ok = false;
                let hint = match did_you_mean(&kind, kinds.iter().copied()) {
                    Some(s) => format!("{s} (distributions: {})", list(&kinds)),
                    None => format!("distributions: {}", list(&kinds)),
                };
                self.push(
                    Diagnostic::error(
                        Code::BadAnalysis,
                        format!("unknown distribution `{kind}` in {what}"),
                    )
                    .at_loc(&kind_field.value.loc)
                    .help(hint),
                );
                continue;
            };
            let mut fine = true;
            for f in block
                .fields
                .iter()
                .filter(|f| f.name.value != kind_field.name.value)
            {
                if !keys.contains(&f.name.value.as_str()) {
                    fine = false;
                    let takes = format!("a {kind} distribution takes {}", list(keys));
                    self.push(
                        Diagnostic::error(
                            Code::UnknownKey,
                            format!("unknown key `{}` in {what}", f.name.value),
                        )
                        .at_loc(&f.name.loc)
                        .help(
                            match did_you_mean(&f.name.value, keys.iter().copied()) {
                                Some(s) => format!("{s} ({takes})"),
                                None => takes,
                            },
                        ),
                    );
                }
            }
            let get = |v: &mut Self, key: &str, d: Option<Dim>| -> Option<Option<f64>> {
                match block.fields.iter().find(|f| f.name.value == key) {
                    None => Some(None),
                    Some(f) => match v.field_value(&f.value, d, &what) {
                        Some(x) if x.is_finite() => Some(Some(x)),
                        Some(_) => {
                            v.push(
                                Diagnostic::error(
                                    Code::BadAnalysis,
                                    format!("`{key}` of {what} must be a finite number"),
                                )
                                .at_loc(&f.value.loc),
                            );
                            None
                        }
                        None => None,
                    },
                }
            };
            let tolerance = get(self, "tolerance", Some(Dim::NONE));
            let bad = |v: &mut Self, message: String, help: &str| {
                v.push(
                    Diagnostic::error(Code::BadAnalysis, format!("{what}: {message}"))
                        .at_loc(&block.loc)
                        .help(help.to_string()),
                );
            };
            let tol = match tolerance {
                None => {
                    fine = false;
                    None
                }
                Some(Some(t)) if !(t > 0.0 && t < 1.0) => {
                    let at = block
                        .fields
                        .iter()
                        .find(|f| f.name.value == "tolerance")
                        .map_or(&block.loc, |f| &f.value.loc);
                    self.push(
                        Diagnostic::error(
                            Code::BadAnalysis,
                            format!("{what}: `tolerance` is a relative half-width between 0 and 1, not {t}"),
                        )
                        .at_loc(at)
                        .help("0.05 is +-5 %"),
                    );
                    fine = false;
                    None
                }
                Some(t) => t,
            };
            let given = |_: &mut Self, key: &str| {
                block
                    .fields
                    .iter()
                    .find(|f| f.name.value == key)
                    .map(|_| ())
            };
            // A tolerance is relative: of a parameter that is 0 (`--set Tc=0`), it draws 0 every
            // time. Said, and not an error, so that the model's other analyses still run.
            let no_spread = |v: &mut Self| {
                v.push(
                    Diagnostic::warning(
                        Code::NoSpread,
                        format!("{what}: `{pname}` is 0, so its relative `tolerance` draws 0 in every sample"),
                    )
                    .at_loc(&block.loc)
                    .help("give the spread in the parameter's unit (`sd`, or `from` and `to`) to vary it about 0"),
                );
            };
            let distribution = match kind.as_str() {
                "normal" => {
                    let mean = get(self, "mean", dim);
                    let sd = get(self, "sd", dim);
                    match (mean, sd, tol) {
                        (Some(mean), Some(sd), tol) if fine => {
                            let mean = mean.unwrap_or(own);
                            match (sd, tol) {
                                (Some(sd), None) if sd > 0.0 => {
                                    Some(Distribution::Normal { mean, sd })
                                }
                                (None, Some(t)) if mean != 0.0 => Some(Distribution::Normal {
                                    mean,
                                    sd: t * mean.abs() / 3.0,
                                }),
                                (None, Some(_)) if given(self, "mean").is_none() => {
                                    no_spread(self);
                                    Some(Distribution::Normal { mean, sd: 0.0 })
                                }
                                (Some(_), Some(_)) => {
                                    bad(
                                        self,
                                        "give `sd` or `tolerance`, not both".into(),
                                        "`tolerance` 0.05 is sd = 5 % of the mean / 3",
                                    );
                                    None
                                }
                                (None, Some(_)) => {
                                    bad(
                                        self,
                                        "a `tolerance` is relative to the mean, which is 0".into(),
                                        "give `sd` instead",
                                    );
                                    None
                                }
                                _ => {
                                    bad(self, "needs a positive `sd` or a `tolerance`".into(), "\"sd\": \"20 N/m\", or \"tolerance\": 0.05 for +-5 % at 3 sd");
                                    None
                                }
                            }
                        }
                        _ => None,
                    }
                }
                "uniform" => {
                    let (from, to) = (get(self, "from", dim), get(self, "to", dim));
                    let mean = get(self, "mean", dim);
                    match (from, to, mean, tol) {
                        (Some(from), Some(to), Some(mean), tol) if fine => {
                            match (from, to, mean, tol) {
                                (Some(f), Some(t), None, None) if f < t => {
                                    Some(Distribution::Uniform { from: f, to: t })
                                }
                                (None, None, mean, Some(tol)) => {
                                    let mean = mean.unwrap_or(own);
                                    let half = tol * mean.abs();
                                    if half > 0.0 {
                                        Some(Distribution::Uniform {
                                            from: mean - half,
                                            to: mean + half,
                                        })
                                    } else if given(self, "mean").is_none() {
                                        no_spread(self);
                                        Some(Distribution::Uniform {
                                            from: mean,
                                            to: mean,
                                        })
                                    } else {
                                        bad(
                                            self,
                                            "a `tolerance` is relative to the mean, which is 0"
                                                .into(),
                                            "give `from` and `to` instead",
                                        );
                                        None
                                    }
                                }
                                _ => {
                                    bad(self, "needs `from` below `to`, or a `tolerance` (and optionally a `mean`), not both".into(), "\"from\": \"1 kN/m\", \"to\": \"1.4 kN/m\", or \"tolerance\": 0.05");
                                    None
                                }
                            }
                        }
                        _ => None,
                    }
                }
                _ => {
                    let median = get(self, "median", dim);
                    let sigma = get(self, "sigma", Some(Dim::NONE));
                    match (median, sigma, tol) {
                        (Some(median), Some(sigma), tol) if fine => {
                            let from_model = median.is_none();
                            let median = median.unwrap_or(own);
                            if median == 0.0 && from_model && tol.is_some() && sigma.is_none() {
                                no_spread(self);
                                Some(Distribution::Lognormal { median, sigma: 0.0 })
                            } else if median <= 0.0 {
                                bad(
                                    self,
                                    format!("a lognormal's median must be positive, not {median}"),
                                    "a lognormal draws positive values only",
                                );
                                None
                            } else {
                                match (sigma, tol) {
                                    (Some(s), None) if s > 0.0 => {
                                        Some(Distribution::Lognormal { median, sigma: s })
                                    }
                                    (None, Some(t)) => Some(Distribution::Lognormal {
                                        median,
                                        sigma: (1.0 + t).ln() / 3.0,
                                    }),
                                    _ => {
                                        bad(self, "needs a positive `sigma` (of ln x) or a `tolerance`, not both".into(), "\"tolerance\": 0.05 is +-5 % at 3 sigma of ln x");
                                        None
                                    }
                                }
                            }
                        }
                        _ => None,
                    }
                }
            };
            match distribution {
                Some(d) => distributions.push((pname.clone(), d)),
                None => ok = false,
            }
        }
        let samples = match setting("samples") {
            Some(p) => self.count(
                &p.value,
                &format!("`samples` of `{name}`"),
                1,
                MAX_MONTE_CARLO_SAMPLES,
            ),
            None => {
                self.push(
                    Diagnostic::error(
                        Code::MissingKey,
                        format!("Monte Carlo study `{name}` has no `samples`"),
                    )
                    .at_loc(&a.name.loc)
                    .help("how many runs: \"samples\": 1000"),
                );
                None
            }
        };
        let seed = match setting("seed") {
            Some(p) => self
                .count(&p.value, &format!("`seed` of `{name}`"), 0, 1 << 53)
                .map(|s| s as u64),
            None => {
                self.push(
                    Diagnostic::error(
                        Code::MissingKey,
                        format!("Monte Carlo study `{name}` has no `seed`"),
                    )
                    .at_loc(&a.name.loc)
                    .help("the seed makes the samples reproducible: \"seed\": 1"),
                );
                None
            }
        };
        let bins = match setting("bins") {
            Some(p) => self.count(&p.value, &format!("`bins` of `{name}`"), 1, 1000),
            None => Some(20),
        };
        if a.continuation.is_some() {
            ok = false;
            self.push(
                Diagnostic::error(
                    Code::BadAnalysis,
                    format!("Monte Carlo study `{name}` takes no `continuation`: every sample runs from the model's start values"),
                )
                .at_loc(&a.name.loc),
            );
        }
        let (samples, seed, bins) = (samples?, seed?, bins?);
        let measures = a
            .lists
            .iter()
            .find(|l| l.0.value == "measures")
            .map(|(_, items)| items.iter().map(|i| i.value.clone()).collect())
            .unwrap_or_default();
        ok.then(|| Analysis {
            sweep: Some(SweepSpec {
                analysis: inner,
                parameters: distributions
                    .iter()
                    .map(|(n, _)| (n.clone(), Vec::new()))
                    .collect(),
                variants,
                measures,
                continuation: Some(false),
                monte_carlo: Some(MonteCarloSpec {
                    samples,
                    seed,
                    bins,
                    distributions,
                }),
            }),
            ..base
        })
    }
}

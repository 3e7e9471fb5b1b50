//! Reading an analysis (transient, sweep, Monte Carlo, target): its scalar settings as written,
//! and its structured keys (outputs, measures, periodic, parameters, variants, bracket).
//!
//! Contract: shape only, like the rest of `model`: each type takes the keys [`ANALYSIS_TYPES`]
//! lists; `validate` checks the values.

use super::read::{is_block, join, key_range, range, Reader};
use super::*;
use crate::diagnostics::{closest, did_you_mean, Code, Diagnostic};
use jsonc_parser::ast::Value;

impl Reader<'_> {
    pub(super) fn analysis(&mut self, v: &Value, path: &str) -> Option<AnalysisDecl> {
        let o = self.object(v, path)?;
        let loc = self.loc(path, o.range.start..o.range.end);
        let mut name = None;
        let mut kind = None;
        let mut settings = Vec::new();
        let mut outputs = Vec::new();
        let mut measures = Vec::new();
        let mut periodic = None;
        let mut sweep = Vec::new();
        let mut lists = Vec::new();
        let mut bracket = None;
        let mut continuation = None;
        let props = self.props(o, path);
        for p in &props {
            if p.name.as_str() == "type" {
                kind = self.string(&p.value, &join(path, "type"));
            }
        }
        // `type` misspelt (reported below, with the other misspelt keys): read, so that the
        // analysis is not lost and what runs it not reported as well.
        if kind.is_none() {
            let every_key = ANALYSIS_TYPES
                .iter()
                .flat_map(|(_, keys)| keys.iter().copied());
            let candidates: Vec<&str> = ["name", "type"].into_iter().chain(every_key).collect();
            if let Some(p) = props
                .iter()
                .find(|p| closest(p.name.as_str(), candidates.iter().copied()) == Some("type"))
            {
                kind = self.string(&p.value, &join(path, p.name.as_str()));
            }
        }
        let allowed: &[&str] = kind
            .as_ref()
            .and_then(|k| ANALYSIS_TYPES.iter().find(|(t, _)| *t == k.value))
            .map(|(_, keys)| *keys)
            .unwrap_or(&[]);
        let known: Vec<&str> = ["name", "type"].iter().chain(allowed).copied().collect();
        for &p in &props {
            let written = p.name.as_str();
            let kpath = join(path, written);
            // A misspelt key is reported, then read as the key it suggests when the analysis
            // does not give that one too: what reads it (a measure a sweep names, a `stop`)
            // is then not reported as missing as well.
            let key = if allowed.is_empty() || known.contains(&written) {
                written
            } else {
                let kind_name = kind.as_ref().map(|k| k.value.as_str()).unwrap_or("");
                self.unknown_key(p, path, &known, &format!("{kind_name} analysis"));
                // Only a block for a block, and a name (what the analysis is known by): a
                // scalar setting misspelt is missing once, as the misspelling
                // (`Report::push`), and a stray key near one is not read as it.
                match closest(written, known.iter().copied()) {
                    Some(k)
                        if (STRUCTURED_KEYS.contains(&k) && is_block(&p.value)
                            || k == "name" && matches!(p.value, Value::StringLit(_)))
                            && !props.iter().any(|q| q.name.as_str() == k) =>
                    {
                        k
                    }
                    _ => continue,
                }
            };
            match key {
                "name" => name = self.string(&p.value, &kpath),
                "type" => {}
                "continuation" if allowed.contains(&key) => match &p.value {
                    Value::BooleanLit(b) => {
                        continuation = Some(Spanned {
                            value: b.value,
                            loc: self.loc(kpath.clone(), range(&p.value)),
                        })
                    }
                    other => self.wrong_type(other, &kpath, "true or false"),
                },
                _ if allowed.contains(&key) && STRUCTURED_KEYS.contains(&key) => {
                    let kname = Spanned {
                        value: key.to_string(),
                        loc: self.loc(kpath.clone(), key_range(p)),
                    };
                    match (key, &p.value) {
                        ("outputs", _) | ("variants", _) | ("measures", Value::Array(_)) => {
                            let what = match key {
                                "outputs" => "an array of variable names such as \"cutter.v\"",
                                "variants" => "an array of variant names",
                                _ => "an array of measure names",
                            };
                            let items = self.string_array(&p.value, &kpath, what);
                            if key == "outputs" {
                                outputs = items;
                            } else {
                                lists.push((kname, items));
                            }
                        }
                        ("measures", Value::Object(mo)) => {
                            for q in self.props(mo, &kpath) {
                                let mpath = join(&kpath, q.name.as_str());
                                let mloc = self.loc(mpath.clone(), range(&q.value));
                                let mname = Spanned {
                                    value: q.name.as_str().to_string(),
                                    loc: self.loc(mpath.clone(), key_range(q)),
                                };
                                if matches!(q.value, Value::Object(_)) {
                                    let fields = self.params_object(&q.value, &mpath);
                                    measures.push(MeasureDecl {
                                        name: mname,
                                        fields,
                                        loc: mloc,
                                    });
                                } else {
                                    self.wrong_type(
                                        &q.value,
                                        &mpath,
                                        "a measure object such as { \"mean\": \"supply.power\", \"periods\": 10 }",
                                    );
                                }
                            }
                        }
                        ("measures", other) => self.wrong_type(
                            other,
                            &kpath,
                            "an object of named measures (transient) or an array of measure names (sweep)",
                        ),
                        ("periodic", Value::Object(po)) => {
                            periodic = Some(Block {
                                fields: self.params_object(&p.value, &kpath),
                                loc: self.loc(kpath.clone(), po.range.start..po.range.end),
                            })
                        }
                        ("periodic", other) => self.wrong_type(
                            other,
                            &kpath,
                            "an object such as { \"angle\": \"yoke.angle\", \"rtol\": 1e-5 }",
                        ),
                        ("parameters", Value::Object(so)) => {
                            for q in self.props(so, &kpath) {
                                let ppath = join(&kpath, q.name.as_str());
                                let pname = Spanned {
                                    value: q.name.as_str().to_string(),
                                    loc: self.loc(ppath.clone(), key_range(q)),
                                };
                                let ploc = self.loc(ppath.clone(), range(&q.value));
                                match &q.value {
                                    Value::Object(ro) => sweep.push(SweepParamDecl {
                                        name: pname,
                                        range: Some(Block {
                                            fields: self.params_object(&q.value, &ppath),
                                            loc: self.loc(ppath.clone(), ro.range.start..ro.range.end),
                                        }),
                                        values: Vec::new(),
                                        loc: ploc,
                                    }),
                                    Value::Array(a) => {
                                        let mut values = Vec::new();
                                        for (i, e) in a.elements.iter().enumerate() {
                                            if let Some(v) = self.value_src(e, &format!("{ppath}[{i}]")) {
                                                values.push(v);
                                            }
                                        }
                                        sweep.push(SweepParamDecl {
                                            name: pname,
                                            range: None,
                                            values,
                                            loc: ploc,
                                        });
                                    }
                                    other => self.wrong_type(
                                        other,
                                        &ppath,
                                        "a range { \"from\": ..., \"to\": ..., \"step\": ... } or a list of values",
                                    ),
                                }
                            }
                        }
                        ("parameters", other) => self.wrong_type(
                            other,
                            &kpath,
                            "an object: parameter name -> range or list of values",
                        ),
                        ("bracket", Value::Array(a)) => {
                            let mut values = Vec::new();
                            for (i, e) in a.elements.iter().enumerate() {
                                if let Some(v) = self.value_src(e, &format!("{kpath}[{i}]")) {
                                    values.push(v);
                                }
                            }
                            bracket = Some((
                                values,
                                self.loc(kpath.clone(), a.range.start..a.range.end),
                            ));
                        }
                        (_, other) => self.wrong_type(other, &kpath, "a list of two values, such as [\"3 V\", \"8 V\"]"),
                    }
                }
                _ if allowed.contains(&key) => {
                    let pname = Spanned {
                        value: key.to_string(),
                        loc: self.loc(kpath.clone(), key_range(p)),
                    };
                    if let Some(value) = self.value_src(&p.value, &kpath) {
                        settings.push(Param { name: pname, value });
                    }
                }
                // Reported above.
                _ => {}
            }
        }
        match &kind {
            None => self.err(
                Diagnostic::error(Code::MissingKey, format!("`{path}` has no `type`"))
                    .at_loc(&self.loc(path, o.range.start..o.range.start + 1))
                    .help(format!(
                        "analysis types: {}",
                        list(&ANALYSIS_TYPES.iter().map(|t| t.0).collect::<Vec<_>>())
                    )),
            ),
            Some(k) if allowed.is_empty() => {
                let types: Vec<&str> = ANALYSIS_TYPES.iter().map(|t| t.0).collect();
                let mut d = Diagnostic::error(
                    Code::BadAnalysis,
                    format!("unknown analysis type `{}`", k.value),
                )
                .at_loc(&k.loc);
                d = d.help(match did_you_mean(&k.value, types.iter().copied()) {
                    Some(s) => format!("{s} (analysis types: {})", list(&types)),
                    None => format!("analysis types: {}", list(&types)),
                });
                self.err(d);
            }
            _ => {}
        }
        if name.is_none() && !o.properties.iter().any(|p| p.name.as_str() == "name") {
            self.err(
                Diagnostic::error(Code::MissingKey, format!("`{path}` has no `name`"))
                    .at_loc(&self.loc(path, o.range.start..o.range.start + 1))
                    .help("name it, so that `bondsim run --analysis NAME` can choose it"),
            );
        }
        Some(AnalysisDecl {
            name: name?,
            kind: kind?,
            settings,
            outputs,
            measures,
            periodic,
            sweep,
            lists,
            bracket,
            continuation,
            loc,
        })
    }
}

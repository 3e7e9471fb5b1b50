//! Top-level parameters: names, duplicates, dependency order (cycles named), each folded to a
//! finite SI number of a known dimension. Also what every value check starts from: reading a
//! value as written, and the names (parameters, constants, `t`, references) it may use.

use super::{inner_span, name_span, valid_name, value_text, ParamValue, Validator, CONSTANTS};
use crate::diagnostics::{did_you_mean, Code, Diagnostic};
use crate::expr::{self, DimOf, Expr};
use crate::model::{list, Param, Spanned, ValueSrc};
use std::collections::BTreeMap;

impl Validator<'_> {
    /// Parses a value as written; Number gives a free-dimension literal.
    pub(super) fn parse_value(&mut self, v: &Spanned<ValueSrc>, what: &str) -> Option<Expr> {
        match &v.value {
            ValueSrc::Number(x) => Some(Expr::num(*x)),
            ValueSrc::Text(s) => match expr::parse(s) {
                Ok(e) => Some(e),
                Err(e) if e.limit.is_some() => {
                    let (code, help) = match e.limit {
                        Some(expr::Limit::Depth) => (
                            Code::ValueTooDeep,
                            "flatten it: remove parentheses and signs that change nothing, or compute constant parts in top-level parameters of their own",
                        ),
                        _ => (
                            Code::ValueTooLarge,
                            "split it: compute constant parts in top-level parameters of their own",
                        ),
                    };
                    self.push(
                        Diagnostic::error(code, format!("the value of {what} {}", e.message))
                            .at(v.loc.path.clone(), inner_span(&v.loc, &e.span))
                            .help(help),
                    );
                    None
                }
                Err(e) => {
                    let mut d = Diagnostic::error(
                        Code::BadExpression,
                        format!("cannot read the value of {what}: {}", e.message),
                    )
                    .at(v.loc.path.clone(), inner_span(&v.loc, &e.span));
                    if let Some(h) = e.help {
                        d = d.help(h);
                    }
                    self.push(d);
                    None
                }
            },
            ValueSrc::Waveform(_) => {
                self.push(
                    Diagnostic::error(
                        Code::VariableNotAllowed,
                        format!("{what} takes a number, not a waveform"),
                    )
                    .at_loc(&v.loc)
                    .help("waveforms are for source values (V, I, F, v, T, w)"),
                );
                None
            }
        }
    }

    /// `replaced`: the file's values of the parameters `--set` gave (`Model::replaced`).
    pub(super) fn parameters(&mut self, decls: &[Param], replaced: &[Param]) -> Vec<ParamValue> {
        let mut seen: BTreeMap<&str, &Param> = BTreeMap::new();
        let mut parsed: Vec<(&Param, Expr)> = Vec::new();
        for p in decls {
            let name = p.name.value.as_str();
            if let Some(first) = seen.get(name) {
                let _ = first;
                self.push(
                    Diagnostic::error(
                        Code::DuplicateName,
                        format!("parameter `{name}` is defined twice"),
                    )
                    .at_loc(&p.name.loc),
                );
                continue;
            }
            seen.insert(name, p);
            if !valid_name(name)
                || CONSTANTS.iter().any(|c| c.0 == name)
                || name == "t"
                || expr::Func::from_name(name).is_some()
            {
                self.push(
                    Diagnostic::error(Code::BadExpression, format!("`{name}` cannot be a parameter name"))
                        .at_loc(&p.name.loc)
                        .help("names start with a letter, use letters, digits and `_`, and are not `t`, `pi` or a function name"),
                );
                continue;
            }
            match self.parse_value(&p.value, &format!("parameter `{name}`")) {
                Some(e) => parsed.push((p, e)),
                // Reported: the parameters that read it are not reported again.
                None => {
                    self.failed.insert(name.to_string());
                }
            }
        }
        // Dependency order, with cycles named.
        let index: BTreeMap<&str, usize> = parsed
            .iter()
            .enumerate()
            .map(|(i, (p, _))| (p.name.value.as_str(), i))
            .collect();
        let mut graph = petgraph::Graph::<usize, ()>::new();
        let ids: Vec<_> = (0..parsed.len()).map(|i| graph.add_node(i)).collect();
        for (i, (_, e)) in parsed.iter().enumerate() {
            e.visit_names(&mut |n| {
                if let Expr::Name(n) = n {
                    if let Some(&j) = index.get(n.as_str()) {
                        graph.add_edge(ids[j], ids[i], ());
                    }
                }
            });
        }
        let mut in_cycle = vec![false; parsed.len()];
        // Tarjan gives the strongly connected parts dependents first: reversed, it is an order
        // in which every parameter comes after what it reads, cycles or not (a cycle's members
        // fail together and only what depends on them follows them).
        let sccs = petgraph::algo::tarjan_scc(&graph);
        for scc in &sccs {
            let self_loop = scc.len() == 1 && graph.contains_edge(scc[0], scc[0]);
            if scc.len() > 1 || self_loop {
                let mut members: Vec<usize> = scc.iter().map(|&n| graph[n]).collect();
                members.sort();
                for &m in &members {
                    in_cycle[m] = true;
                }
                let names: Vec<&str> = members
                    .iter()
                    .map(|&m| parsed[m].0.name.value.as_str())
                    .collect();
                let mut chain = names.clone();
                chain.push(names[0]);
                let first = parsed[members[0]].0;
                self.push(
                    Diagnostic::error(
                        Code::ParameterCycle,
                        format!(
                            "parameters defined in terms of each other: {}",
                            chain.join(" -> ")
                        ),
                    )
                    .at_loc(&first.value.loc)
                    .help("give one of them a value that does not depend on the others"),
                );
            }
        }
        let order: Vec<_> = sccs.iter().rev().flatten().copied().collect();
        let mut out = Vec::new();
        let mut failed: Vec<bool> = in_cycle.clone();
        for node in order.iter().map(|&n| graph[n]) {
            let (p, e) = &parsed[node];
            if failed[node] {
                continue;
            }
            // A parameter that depends on a failed one is skipped silently: its cause is reported.
            let mut depends_on_failed = false;
            e.visit_names(&mut |n| {
                if let Expr::Name(n) = n {
                    if let Some(&j) = index.get(n.as_str()) {
                        if failed[j] {
                            depends_on_failed = true;
                        }
                    }
                }
            });
            if depends_on_failed {
                failed[node] = true;
                continue;
            }
            match self.constant(e, &p.value, &format!("parameter `{}`", p.name.value)) {
                Some((_, dim)) if !self.keeps_dimension(p, dim, replaced) => failed[node] = true,
                Some((value, dim)) => {
                    self.params.insert(p.name.value.clone(), (value, dim));
                    out.push(ParamValue {
                        name: p.name.value.clone(),
                        value,
                        dim,
                        text: value_text(&p.value),
                        loc: p.value.loc.clone(),
                    });
                }
                None => failed[node] = true,
            }
        }
        for (i, (p, _)) in parsed.iter().enumerate() {
            if failed[i] {
                self.failed.insert(p.name.value.clone());
            }
        }
        for p in decls {
            if !index.contains_key(p.name.value.as_str()) {
                self.failed.insert(p.name.value.clone());
            }
        }
        // Keep file order for output.
        out.sort_by_key(|p| index.get(p.name.as_str()).copied().unwrap_or(usize::MAX));
        out
    }

    /// Whether `--set NAME=VALUE` (`p`) gives a value of the dimension the file's value has;
    /// when not, says so at the flag, in the file's unit. A bare number adopts it, and a file
    /// value that cannot be read is reported where it is used, if it is.
    fn keeps_dimension(&mut self, p: &Param, dim: DimOf, replaced: &[Param]) -> bool {
        let Some(file) = replaced.iter().find(|r| r.name.value == p.name.value) else {
            return true;
        };
        let DimOf::Known(given) = dim else {
            return true;
        };
        let file_expr = match &file.value.value {
            ValueSrc::Number(x) => Expr::num(*x),
            ValueSrc::Text(s) => match expr::parse(s) {
                Ok(e) => e,
                Err(_) => return true,
            },
            ValueSrc::Waveform(_) => return true,
        };
        let Ok(DimOf::Known(wanted)) = expr::infer_dim(&file_expr, &mut |n| self.name_dim(n))
        else {
            return true;
        };
        if wanted == given {
            return true;
        }
        let name = &p.name.value;
        let text = value_text(&p.value);
        let unit = wanted.unit();
        let example = file_expr
            .eval(&mut |n| self.name_value(n))
            .filter(|x| x.is_finite())
            .map(|x| crate::output::format_si(x, &unit))
            .unwrap_or_else(|| format!("1 {unit}"));
        self.push(
            Diagnostic::error(
                Code::DimensionMismatch,
                format!(
                    "--set {name}={text}: `{name}` is {} in the model (`{}`), but `{text}` is {}",
                    wanted.describe(),
                    value_text(&file.value),
                    given.describe()
                ),
            )
            .at_loc(&p.value.loc)
            .help(format!(
                "give it in {unit}, as in --set {name}=\"{example}\""
            )),
        );
        false
    }

    /// Checks that every name in `e` is a parameter or constant, then evaluates it.
    pub(super) fn constant(
        &mut self,
        e: &Expr,
        src: &Spanned<ValueSrc>,
        what: &str,
    ) -> Option<(f64, DimOf)> {
        if !self.names_known(e, src, what, false) {
            return None;
        }
        let dim = match expr::infer_dim(e, &mut |n| self.name_dim(n)) {
            Ok(d) => d,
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
        };
        let value = e.eval(&mut |n| self.name_value(n))?;
        if !value.is_finite() {
            self.push(
                Diagnostic::error(Code::NotFinite, format!("{what} evaluates to {value}"))
                    .at_loc(&src.loc)
                    .help("check for a division by zero, the log or sqrt of a negative number, or an overflow"),
            );
            return None;
        }
        Some((value, dim))
    }

    pub(super) fn name_dim(&self, n: &Expr) -> Option<DimOf> {
        match n {
            Expr::Name(s) => self.params.get(s.as_str()).map(|p| p.1).or_else(|| {
                CONSTANTS
                    .iter()
                    .any(|c| c.0 == s.as_str())
                    .then_some(DimOf::Free)
            }),
            _ => None,
        }
    }

    pub(super) fn name_value(&self, n: &Expr) -> Option<f64> {
        match n {
            Expr::Name(s) => self
                .params
                .get(s.as_str())
                .map(|p| p.0)
                .or_else(|| CONSTANTS.iter().find(|c| c.0 == s.as_str()).map(|c| c.1)),
            _ => None,
        }
    }

    /// Reports unknown names (and references or `t` where they are not allowed). True when all known.
    // Collapsing the inner `if`s into guards would let `t` and references fall through to the
    // unknown-name arm.
    #[allow(clippy::collapsible_match)]
    pub(super) fn names_known(
        &mut self,
        e: &Expr,
        src: &Spanned<ValueSrc>,
        what: &str,
        allow_time: bool,
    ) -> bool {
        let mut ok = true;
        let mut names: Vec<Expr> = Vec::new();
        e.visit_names(&mut |n| names.push(n.clone()));
        for n in names {
            match &n {
                Expr::Name(s) if s.as_str() == "t" => {
                    if !allow_time {
                        ok = false;
                        self.push(
                            Diagnostic::error(
                                Code::VariableNotAllowed,
                                format!("{what} must be a constant, but it uses time `t`"),
                            )
                            .at_loc(&src.loc),
                        );
                    }
                }
                Expr::Name(s) if self.failed.contains(s.as_str()) => ok = false,
                Expr::Name(s) => {
                    if self.name_dim(&n).is_none() {
                        ok = false;
                        let known: Vec<&str> = self
                            .params
                            .keys()
                            .map(String::as_str)
                            .chain(CONSTANTS.iter().map(|c| c.0))
                            .collect();
                        let mut d = Diagnostic::error(
                            Code::UnknownName,
                            format!("unknown name `{s}` in {what}"),
                        )
                        .at(src.loc.path.clone(), name_span(src, s));
                        d = d.help(match did_you_mean(s, known.iter().copied()) {
                            Some(h) => h,
                            None if crate::units::lookup_unit(s).is_some() => {
                                format!("`{s}` is a unit: write it right after a number, separated by a space (`2 {s}`)")
                            }
                            None if known.is_empty() => "define it under the top-level `parameters`".to_string(),
                            None => format!("parameters: {}", list(&known)),
                        });
                        self.push(d);
                    }
                }
                Expr::Ref(r) => {
                    if !allow_time {
                        ok = false;
                        self.push(
                            Diagnostic::error(Code::VariableNotAllowed, format!("{what} must be a constant, but it refers to the model variable `{r}`"))
                                .at(src.loc.path.clone(), name_span(src, r))
                                .help("only some parameters accept model variables (a friction's `normal`, a transformer's `n`): see docs/components.md"),
                        );
                    }
                }
                _ => {}
            }
        }
        ok
    }
}

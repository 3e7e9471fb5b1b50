//! Component parameter values: unknown, missing and inapplicable parameters, choices, bounds,
//! dimensions, waveforms, and values that depend on time or on model variables (their `comp.var`
//! references checked once every component is known). Also plain numeric fields of a given
//! dimension and reference checks, which the analyses use too.

use super::{
    name_span, resolve_ref, suggest, value_text, CParam, Component, Node, PValue, Pending, PortEnd,
    RawNode, Validator,
};
use crate::components::{Accepts, ParamDef};
use crate::diagnostics::{did_you_mean, Code, Diagnostic};
use crate::expr::{self, DimOf, Expr};
use crate::model::{self, list, Param, Spanned, ValueSrc};
use crate::units::Dim;
use crate::waveform;
use std::collections::BTreeMap;

impl Validator<'_> {
    pub(super) fn component_params(
        &mut self,
        comps: (Vec<Pending>, Vec<RawNode>),
        nodes: &[Node],
    ) -> (Vec<Component>, Vec<PortEnd>) {
        let _ = nodes;
        let mut out = Vec::with_capacity(comps.0.len());
        let mut netlist = Vec::with_capacity(comps.0.iter().map(|c| c.ports.len()).sum());
        for c in comps.0 {
            let cname = c.decl.name.value.clone();
            let kind = c.kind;
            // At most one a parameter of the kind, and exactly sized (below): a network's
            // components are most of the checked model, and a list grown by pushing holds 4.
            let mut params: Vec<CParam> = Vec::with_capacity(kind.params.len());
            let given: Vec<&Param> = c.decl.params.iter().collect();
            // A misspelt parameter whose suggestion is a missing one is reported once, as the typo.
            let mut suggested: Vec<&str> = c.decl.unreadable.iter().map(String::as_str).collect();
            for p in &given {
                if kind.param(&p.name.value).is_none() {
                    if let Some(s) = kind
                        .params
                        .iter()
                        .find(|d| did_you_mean(&p.name.value, [d.name]).is_some())
                    {
                        suggested.push(s.name);
                    }
                }
            }
            for p in &given {
                if kind.param(&p.name.value).is_none() {
                    let pnames: Vec<&str> = kind.params.iter().map(|p| p.name).collect();
                    let describe = |n: &str| {
                        let def = kind.param(n).unwrap();
                        let dim = def
                            .dim
                            .resolve(|g| c.group_domains.get(g as usize).copied().flatten());
                        match dim {
                            Some(d) => format!("`{n}` [{}]", d.unit()),
                            None => format!("`{n}`"),
                        }
                    };
                    let all: Vec<String> = pnames.iter().map(|n| describe(n)).collect();
                    let mut help = format!("{} parameters: {}", kind.type_name, all.join(", "));
                    if let Some(s) = did_you_mean(&p.name.value, pnames.iter().copied()) {
                        help = format!("{help}; {s}");
                    }
                    self.push(
                        Diagnostic::error(
                            Code::UnknownParameter,
                            format!(
                                "unknown parameter `{}` for component `{cname}` ({})",
                                p.name.value, kind.type_name
                            ),
                        )
                        .at_loc(&p.name.loc)
                        .help(help),
                    );
                }
            }
            // one_of: exactly one group given completely.
            if !kind.one_of.is_empty() {
                let is_given = |n: &str| given.iter().any(|p| p.name.value == n);
                let complete: Vec<&&[&str]> = kind
                    .one_of
                    .iter()
                    .filter(|g| g.iter().all(|n| is_given(n)))
                    .collect();
                let partial: Vec<&&[&str]> = kind
                    .one_of
                    .iter()
                    .filter(|g| g.iter().any(|n| is_given(n)) && !g.iter().all(|n| is_given(n)))
                    .collect();
                let join_with = |g: &[&str]| {
                    g.iter()
                        .map(|n| format!("`{n}`"))
                        .collect::<Vec<_>>()
                        .join(" with ")
                };
                let options: Vec<String> = kind.one_of.iter().map(|g| join_with(g)).collect();
                if let ([used], false) = (complete.as_slice(), partial.is_empty()) {
                    // One alternative is complete: the pieces of another are not a missing
                    // parameter but ones that do not apply (`Fc` given, and `mu` too).
                    for g in &partial {
                        for p in given.iter().filter(|p| g.contains(&p.name.value.as_str())) {
                            self.push(
                                Diagnostic::error(
                                    Code::NotApplicable,
                                    format!(
                                        "`{cname}.{}` does not apply: `{cname}` ({}) gives {}",
                                        p.name.value,
                                        kind.type_name,
                                        join_with(used)
                                    ),
                                )
                                .at_loc(&p.name.loc)
                                .help(format!(
                                    "{} is the alternative to {}: remove `{}`, or give {} in place of {}",
                                    join_with(g),
                                    join_with(used),
                                    p.name.value,
                                    join_with(g),
                                    join_with(used)
                                )),
                            );
                        }
                    }
                } else if (complete.len() != 1 || !partial.is_empty())
                    && !completed_by_suggestions(kind.one_of, &|n| {
                        is_given(n) || suggested.contains(&n)
                    })
                {
                    let msg = if complete.len() > 1 {
                        format!(
                            "`{cname}` ({}) gives both {}",
                            kind.type_name,
                            options.join(" and ")
                        )
                    } else if let Some(g) = partial.first() {
                        let missing: Vec<&str> =
                            g.iter().copied().filter(|n| !is_given(n)).collect();
                        format!(
                            "`{cname}` ({}) gives {} without {}",
                            kind.type_name,
                            g.iter()
                                .copied()
                                .filter(|n| is_given(n))
                                .map(|n| format!("`{n}`"))
                                .collect::<Vec<_>>()
                                .join(", "),
                            list(&missing)
                        )
                    } else {
                        format!(
                            "`{cname}` ({}) needs {}",
                            kind.type_name,
                            options.join(" or ")
                        )
                    };
                    self.push(
                        Diagnostic::error(Code::MissingParameter, msg)
                            .at_loc(&c.decl.name.loc)
                            .help(format!("give exactly one of: {}", options.join("; or "))),
                    );
                }
            }
            // The words chosen for settings (`law`), written or defaulted: they decide which
            // other parameters apply.
            let chosen = |name: &str| -> Option<String> {
                let def = kind.param(name)?;
                match given.iter().find(|p| p.name.value == name) {
                    Some(p) => match &p.value.value {
                        ValueSrc::Text(t) => Some(t.trim().to_string()),
                        _ => None,
                    },
                    None => def.default.map(str::to_string),
                }
            };
            for def in kind.params {
                let written = given.iter().find(|p| p.name.value == def.name);
                if let Some((setting, word)) = def.only_with {
                    let current = chosen(setting);
                    if current.as_deref() != Some(word) {
                        if let Some(p) = written {
                            let defaulted = !given.iter().any(|g| g.name.value == setting);
                            let now = current.unwrap_or_default();
                            let tail = if defaulted { " (the default)" } else { "" };
                            self.push(
                                Diagnostic::error(
                                    Code::NotApplicable,
                                    format!(
                                        "`{cname}.{}` does not apply with {setting} `{now}`{tail}",
                                        def.name
                                    ),
                                )
                                .at_loc(&p.name.loc)
                                .help(format!(
                                    "{}: {}; add \"{setting}\": \"{word}\" to use it, or remove `{}`",
                                    def.name, def.doc, def.name
                                )),
                            );
                        }
                        continue;
                    }
                }
                let dim = def
                    .dim
                    .resolve(|g| c.group_domains.get(g as usize).copied().flatten());
                let what = ["`", &cname, ".", def.name, "`"].concat();
                match written {
                    Some(p) => {
                        if let Some(cp) = self.component_param(&c, def, &p.value, dim, &what, false)
                        {
                            params.push(cp);
                        }
                    }
                    None => match def.default {
                        None if suggested.contains(&def.name) => {}
                        None => {
                            let unit = dim.map(|d| format!(" [{}]", d.unit())).unwrap_or_default();
                            self.push(
                                Diagnostic::error(
                                    Code::MissingParameter,
                                    format!(
                                        "`{cname}` ({}) needs parameter `{}`",
                                        kind.type_name, def.name
                                    ),
                                )
                                .at_loc(&c.decl.name.loc)
                                .help(format!("add \"{}\": <{}{unit}>", def.name, def.doc)),
                            );
                        }
                        Some("") => {}
                        Some(text) => {
                            let src = Spanned {
                                value: ValueSrc::Text(text.to_string()),
                                loc: c.decl.name.loc.clone(),
                            };
                            if let Some(cp) = self.component_param(&c, def, &src, dim, &what, true)
                            {
                                params.push(cp);
                            }
                        }
                    },
                }
            }
            params.shrink_to_fit();
            let component = out.len() as u32;
            netlist.extend(c.ports.iter().map(|pc| PortEnd {
                component,
                kind,
                port: pc.port,
                node: pc.node,
            }));
            out.push(Component {
                name: cname,
                kind,
                ports: c.ports,
                group_domains: c.group_domains,
                params,
                loc: c.decl.loc.clone(),
                name_loc: c.decl.name.loc.clone(),
            });
        }
        // References to other components' variables are checked once every component is known.
        for c in &out {
            for p in &c.params {
                // Waveforms were checked field by field; only values that refer to model
                // variables still need their references and dimensions checked.
                let refers = matches!(&p.value, PValue::Expr(e) if { let mut r = false; e.visit_names(&mut |n| r |= matches!(n, Expr::Ref(_))); r });
                if let (true, PValue::Expr(e)) = (refers, &p.value) {
                    let loc = p.loc.clone().unwrap_or_else(|| c.loc.clone());
                    let src = Spanned {
                        value: ValueSrc::Text(p.text.clone()),
                        loc,
                    };
                    let dims = self.check_refs(e, &src, &out, &format!("`{}.{}`", c.name, p.name));
                    if let Some(dims) = dims {
                        let def = c.kind.param(p.name).unwrap();
                        let expected = def
                            .dim
                            .resolve(|g| c.group_domains.get(g as usize).copied().flatten());
                        // The value as written, with its parameters' own dimensions (the
                        // folded one has them as bare numbers, which would pass anything).
                        let written = expr::parse(&p.text).ok();
                        self.check_dim_with_refs(
                            written.as_ref().unwrap_or(e),
                            &dims,
                            expected,
                            &src,
                            &format!("`{}.{}`", c.name, p.name),
                        );
                    }
                }
            }
        }
        (out, netlist)
    }

    fn component_param(
        &mut self,
        c: &Pending,
        def: &'static ParamDef,
        src: &Spanned<ValueSrc>,
        dim: Option<Dim>,
        what: &str,
        defaulted: bool,
    ) -> Option<CParam> {
        let text = value_text(src);
        if !def.choices.is_empty() {
            let word = match &src.value {
                ValueSrc::Text(t) => def.choices.iter().position(|w| *w == t.trim()),
                _ => None,
            };
            let quoted: Vec<String> = def.choices.iter().map(|w| format!("\"{w}\"")).collect();
            let Some(index) = word else {
                self.push(
                    Diagnostic::error(
                        Code::BadChoice,
                        format!(
                            "{what} is \"{text}\", which is not one of {}",
                            quoted.join(", ")
                        ),
                    )
                    .at_loc(&src.loc)
                    .help(format!("{}: {}", def.name, def.doc)),
                );
                return None;
            };
            return Some(CParam {
                name: def.name,
                value: PValue::Const(index as f64),
                text: def.choices[index].to_string(),
                defaulted,
                loc: (!defaulted).then(|| src.loc.clone()),
                breakpoints: vec![],
            });
        }
        if let ValueSrc::Waveform(w) = &src.value {
            if def.accepts < Accepts::Time {
                self.push(
                    Diagnostic::error(
                        Code::VariableNotAllowed,
                        format!("{what} takes a constant, not a waveform"),
                    )
                    .at_loc(&src.loc)
                    .help("waveforms are for source values"),
                );
                return None;
            }
            let built = self.waveform(w, dim?, what)?;
            return Some(CParam {
                name: def.name,
                value: PValue::Expr(built.expr),
                text,
                defaulted,
                loc: Some(src.loc.clone()),
                breakpoints: built.breakpoints,
            });
        }
        let e = self.parse_value(src, what)?;
        if !e.is_time_varying() {
            let (value, vdim) = self.constant(&e, src, what)?;
            if let (DimOf::Known(got), Some(expected)) = (vdim, dim) {
                if got != expected {
                    self.dim_mismatch(what, &text, got, expected, src, c.kind.type_name);
                    return None;
                }
            }
            if let Some(min) = def.min {
                let bad = if def.min_inclusive {
                    value < min
                } else {
                    value <= min
                };
                let at = (src.loc.path.clone(), src.loc.span.start, src.loc.span.end);
                if bad && self.bounds_reported.contains(&at) {
                    // The subsystem's own bound has reported this value.
                    return None;
                }
                if bad {
                    let bound = if def.min_inclusive {
                        "zero or more"
                    } else {
                        "more than zero"
                    };
                    self.push(
                        Diagnostic::error(
                            Code::OutOfBounds,
                            format!(
                                "{what} must be {bound}, but it is {}",
                                crate::output::format_si(
                                    value,
                                    &dim.map(|d| d.unit()).unwrap_or_default()
                                )
                            ),
                        )
                        .at_loc(&src.loc)
                        .help(format!("{}: {}", def.name, def.doc)),
                    );
                    return None;
                }
            }
            return Some(CParam {
                name: def.name,
                value: PValue::Const(value),
                text,
                defaulted,
                loc: (!defaulted).then(|| src.loc.clone()),
                breakpoints: vec![],
            });
        }
        // Time- or variable-dependent.
        let allow = def.accepts >= Accepts::Time;
        let uses_refs = {
            let mut r = false;
            e.visit_names(&mut |n| {
                if matches!(n, Expr::Ref(_)) {
                    r = true
                }
            });
            r
        };
        if !allow || (uses_refs && def.accepts < Accepts::Variables) {
            let mut names = Vec::new();
            e.visit_names(&mut |n| names.push(n.to_string()));
            let culprit = names
                .iter()
                .find(|n| n.contains('.') || *n == "t")
                .cloned()
                .unwrap_or_default();
            let kinds_ok: Vec<&str> = match def.accepts {
                Accepts::Constant => vec!["parameters and constants"],
                Accepts::Time => vec!["parameters, constants and time `t`"],
                Accepts::Variables => vec![],
            };
            self.push(
                Diagnostic::error(Code::VariableNotAllowed, format!("{what} may use only {}, but it uses `{culprit}`", kinds_ok.join("")))
                    .at(src.loc.path.clone(), name_span(src, &culprit))
                    .help("parameters that accept model variables: a friction's `normal`, a rotational_friction's `Tc`, a transformer's `n`, a gyrator's `G`; sources accept `t` and waveforms"),
            );
            return None;
        }
        if !self.names_known(&e, src, what, true) {
            return None;
        }
        // Fold parameters and constants into numbers; keep t and references.
        let folded = e.substitute(&mut |n| match n {
            Expr::Name(s) if s.as_str() == "t" => Some(Expr::Time),
            Expr::Name(_) => self.name_value(n).map(Expr::num),
            _ => None,
        });
        if !uses_refs {
            // Only time: the dimension can be checked now.
            let got = expr::infer_dim(&e, &mut |n| match n {
                Expr::Name(s) if s.as_str() == "t" => Some(DimOf::Known(Dim::TIME)),
                _ => self.name_dim(n),
            });
            match got {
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
                Ok(DimOf::Known(g)) => {
                    if let Some(expected) = dim {
                        if g != expected {
                            self.dim_mismatch(what, &text, g, expected, src, c.kind.type_name);
                            return None;
                        }
                    }
                }
                Ok(DimOf::Free) => {}
            }
        }
        let breakpoints = crate::waveform::time_kinks(&folded);
        Some(CParam {
            name: def.name,
            value: PValue::Expr(folded),
            text,
            defaulted,
            loc: Some(src.loc.clone()),
            breakpoints,
        })
    }

    fn dim_mismatch(
        &mut self,
        what: &str,
        text: &str,
        got: Dim,
        expected: Dim,
        src: &Spanned<ValueSrc>,
        kind: &str,
    ) {
        let mut d = Diagnostic::error(
            Code::DimensionMismatch,
            format!(
                "{what} should be {}, but `{text}` is {}",
                expected.describe(),
                got.describe()
            ),
        )
        .at_loc(&src.loc);
        d = d.help(format!(
            "write it with a unit of {}, e.g. \"1 {}\" (see the {kind} entry of docs/components.md)",
            expected.unit(),
            expected.unit()
        ));
        self.push(d);
    }

    fn waveform(
        &mut self,
        w: &model::Waveform,
        value_dim: Dim,
        what: &str,
    ) -> Option<waveform::Built> {
        let Some(def) = waveform::lookup(&w.kind.value) else {
            let mut d = Diagnostic::error(
                Code::BadWaveform,
                format!("unknown waveform `{}` in {what}", w.kind.value),
            )
            .at_loc(&w.kind.loc);
            d = d.help(suggest(&w.kind.value, waveform::NAMES, "waveforms"));
            self.push(d);
            return None;
        };
        let dim_of = |k: waveform::FieldKind| match k {
            waveform::FieldKind::Value => Some(value_dim),
            waveform::FieldKind::Time => Some(Dim::TIME),
            waveform::FieldKind::Frequency => Some(Dim::FREQUENCY),
            waveform::FieldKind::Angle | waveform::FieldKind::Count => Some(Dim::NONE),
        };
        let mut ok = true;
        let mut values: BTreeMap<&str, f64> = BTreeMap::new();
        // Fields written, valid or not: one whose value was wrong has had its error, and is
        // not missing as well.
        let mut given: Vec<&str> = Vec::new();
        for (name, v) in &w.fields {
            let Some(fd) = def.fields.iter().find(|f| f.name == name.value) else {
                let fnames: Vec<&str> = def.fields.iter().map(|f| f.name).collect();
                self.push(
                    Diagnostic::error(
                        Code::BadWaveform,
                        format!("a {} waveform has no field `{}`", def.name, name.value),
                    )
                    .at_loc(&name.loc)
                    .help(format!(
                        "{} fields: {}{}",
                        def.name,
                        list(&fnames),
                        if def.takes_points {
                            " and `points`"
                        } else {
                            ""
                        }
                    )),
                );
                ok = false;
                continue;
            };
            given.push(fd.name);
            let fwhat = format!("{what} ({} `{}`)", def.name, fd.name);
            match self.field_value(v, dim_of(fd.kind), &fwhat) {
                Some(x) => {
                    values.insert(fd.name, x);
                }
                None => ok = false,
            }
        }
        for fd in def.fields {
            if !given.contains(&fd.name) {
                match fd.default {
                    Some(x) => {
                        values.insert(fd.name, x);
                    }
                    None => {
                        ok = false;
                        self.push(
                            Diagnostic::error(
                                Code::BadWaveform,
                                format!("the {} waveform of {what} needs `{}`", def.name, fd.name),
                            )
                            .at_loc(&w.kind.loc)
                            .help(format!("`{}`: {}", fd.name, fd.doc)),
                        );
                    }
                }
            }
        }
        if !def.takes_points && !w.points.is_empty() {
            ok = false;
            self.push(
                Diagnostic::error(
                    Code::BadWaveform,
                    format!("a {} waveform takes no `points`", def.name),
                )
                .at_loc(&w.kind.loc),
            );
        }
        let mut points = Vec::new();
        let reported_before = self.report.items.len();
        for (t, y) in &w.points {
            let tv = self.field_value(
                t,
                Some(Dim::TIME),
                &format!("a time in the points of {what}"),
            );
            let yv = self.field_value(
                y,
                Some(value_dim),
                &format!("a value in the points of {what}"),
            );
            match (tv, yv) {
                (Some(a), Some(b)) => points.push((a, b)),
                _ => ok = false,
            }
        }
        self.once_per_table(reported_before);
        if !ok {
            return None;
        }
        match waveform::build(def, &|n| values.get(n).copied().unwrap_or(0.0), &points) {
            Ok(b) => Some(b),
            Err(msg) => {
                self.push(
                    Diagnostic::error(Code::BadWaveform, format!("{what}: {msg}"))
                        .at_loc(&w.kind.loc),
                );
                None
            }
        }
    }

    /// The bounds subsystems declare on their parameters (`"min": 0`, `"positive": true`),
    /// checked on each instance's value. Its other mistakes (a name, a unit) are reported
    /// where the subsystem's parts read it, so they are not repeated here.
    pub(super) fn subsystem_bounds(&mut self, bounded: &[crate::model::BoundedValue]) {
        for b in bounded {
            let what = format!("`{}`", b.name);
            let before = self.report.items.len();
            let value = self
                .parse_value(&b.value, &what)
                .and_then(|e| self.constant(&e, &b.value, &what));
            self.report.items.truncate(before);
            let Some((x, dim)) = value else {
                continue;
            };
            let bound = if b.positive && x.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
                "more than zero".to_string()
            } else {
                match b.min {
                    Some(min) if x.partial_cmp(&min).is_none_or(|o| o.is_lt()) => {
                        if min == 0.0 {
                            "zero or more".to_string()
                        } else {
                            format!("at least {}", crate::expr::format_number(min))
                        }
                    }
                    _ => continue,
                }
            };
            let unit = dim.known().map(|d| d.unit()).unwrap_or_default();
            let at = &b.value.loc;
            self.bounds_reported
                .insert((at.path.clone(), at.span.start, at.span.end));
            self.push(
                Diagnostic::error(
                    Code::OutOfBounds,
                    format!(
                        "{what} must be {bound}, but it is {}",
                        crate::output::format_si(x, &unit)
                    ),
                )
                .at_loc(&b.value.loc)
                .help(format!(
                    "`{}` declares the bound on its parameter",
                    b.subsystem
                )),
            );
        }
    }

    /// The same mistake in many points of a table (a parameter misspelt in every value) is
    /// reported at its first point, with how many more have it.
    fn once_per_table(&mut self, from: usize) {
        let Some(items) = self.report.items.get(from..) else {
            return;
        };
        let mut kept: Vec<(Diagnostic, usize)> = Vec::new();
        for d in items {
            match kept
                .iter_mut()
                .find(|(k, _)| k.code == d.code && k.message == d.message)
            {
                Some((_, more)) => *more += 1,
                None => kept.push((d.clone(), 0)),
            }
        }
        self.report.items.truncate(from);
        for (mut d, more) in kept {
            if more > 0 {
                let s = if more == 1 { "" } else { "s" };
                d.notes
                    .push(format!("the same in {more} more point{s} of the table"));
            }
            self.report.items.push(d);
        }
    }

    pub(super) fn field_value(
        &mut self,
        v: &Spanned<ValueSrc>,
        dim: Option<Dim>,
        what: &str,
    ) -> Option<f64> {
        let e = self.parse_value(v, what)?;
        let (x, got) = self.constant(&e, v, what)?;
        if let (DimOf::Known(g), Some(d)) = (got, dim) {
            if g != d {
                self.push(
                    Diagnostic::error(
                        Code::DimensionMismatch,
                        format!(
                            "{what} should be {}, but `{}` is {}",
                            d.describe(),
                            value_text(v),
                            g.describe()
                        ),
                    )
                    .at_loc(&v.loc),
                );
                return None;
            }
        }
        Some(x)
    }

    /// Checks `comp.var` references against the components; returns each reference's dimension.
    pub(super) fn check_refs(
        &mut self,
        e: &Expr,
        src: &Spanned<ValueSrc>,
        comps: &[Component],
        what: &str,
    ) -> Option<BTreeMap<String, Dim>> {
        let mut refs: Vec<String> = Vec::new();
        e.visit_names(&mut |n| {
            if let Expr::Ref(r) = n {
                refs.push(r.to_string());
            }
        });
        let mut dims = BTreeMap::new();
        let mut ok = true;
        for r in refs {
            if self.refers_to_failed_component(&r) {
                ok = false;
                continue;
            }
            match resolve_ref(&r, comps) {
                Ok((_, d)) => {
                    dims.insert(r, d);
                }
                Err(msg) => {
                    ok = false;
                    let (m, help) = msg;
                    let mut d = Diagnostic::error(
                        Code::UnknownVariable,
                        format!("{what} refers to `{r}`: {m}"),
                    )
                    .at(src.loc.path.clone(), name_span(src, &r));
                    if let Some(h) = help {
                        d = d.help(h);
                    }
                    self.push(d);
                }
            }
        }
        ok.then_some(dims)
    }

    fn check_dim_with_refs(
        &mut self,
        e: &Expr,
        dims: &BTreeMap<String, Dim>,
        expected: Option<Dim>,
        src: &Spanned<ValueSrc>,
        what: &str,
    ) {
        let got = expr::infer_dim(e, &mut |n| match n {
            Expr::Ref(r) => dims.get(r.as_str()).map(|d| DimOf::Known(*d)),
            Expr::Time => Some(DimOf::Known(Dim::TIME)),
            Expr::Name(s) if s.as_str() == "t" => Some(DimOf::Known(Dim::TIME)),
            Expr::Name(_) => self.name_dim(n),
            _ => None,
        });
        match got {
            Err(err) => self.push(
                Diagnostic::error(
                    Code::DimensionMismatch,
                    format!("in {what}: {}", err.message),
                )
                .at_loc(&src.loc),
            ),
            Ok(DimOf::Known(g)) => {
                if let Some(x) = expected {
                    if g != x {
                        self.push(
                            Diagnostic::error(
                                Code::DimensionMismatch,
                                format!(
                                    "{what} should be {}, but `{}` is {}",
                                    x.describe(),
                                    value_text(src),
                                    g.describe()
                                ),
                            )
                            .at_loc(&src.loc),
                        );
                    }
                }
            }
            Ok(DimOf::Free) => {}
        }
    }
}

/// Whether, with the misspelt parameters read as the ones they suggest, exactly one of the
/// alternatives is given, whole, and no other in part: the typo is then the one mistake, and
/// it has been reported.
fn completed_by_suggestions(one_of: &[&[&str]], given: &dyn Fn(&str) -> bool) -> bool {
    let whole = one_of.iter().filter(|g| g.iter().all(|n| given(n))).count();
    let part = one_of
        .iter()
        .filter(|g| g.iter().any(|n| given(n)) && !g.iter().all(|n| given(n)))
        .count();
    whole == 1 && part == 0
}

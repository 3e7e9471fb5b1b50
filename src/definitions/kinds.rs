//! Kinds given by equations: a definition's ports, parameters, variables, equations and
//! events checked (names, units, as many equations as unknowns) and turned into an interned
//! [`ComponentKind`] whose `user` payload builds its equations (`components::user`).

use super::text::*;
use super::*;

/// The across and through names of a port in each domain (`p.v`, `p.f`), besides the generic
/// `p.across` and `p.through` every domain has.
pub(super) fn port_names(domain: Option<Domain>) -> (&'static str, &'static str) {
    match domain {
        Some(Domain::Electrical) => ("v", "i"),
        Some(Domain::Translational) => ("v", "f"),
        Some(Domain::Rotational) => ("w", "tau"),
        Some(Domain::Thermal) => ("T", "Q_flow"),
        None => ("across", "through"),
    }
}

/// The dimension a unit text names (`N/m^3`, `1` or empty for a pure number).
pub(super) fn unit_dim(unit: &Spanned<String>) -> Result<Dim, String> {
    let u = unit.value.trim();
    if u.is_empty() || u == "1" {
        return Ok(Dim::NONE);
    }
    match expr::parse(&format!("1 {u}")) {
        Ok(Expr::Num { dim: Some(d), .. }) => Ok(d),
        _ => Err(format!("`{u}` is not a unit bondsim knows")),
    }
}

/// Kinds already built in this process, by the definition's full text (locations included):
/// a program that checks the same model again (a sweep, the planned workbench) reuses them,
/// so the memory they hold is bounded by the distinct definitions seen, not by the checks.
pub(super) static KINDS: Mutex<BTreeMap<String, &'static ComponentKind>> =
    Mutex::new(BTreeMap::new());

/// Builds (or finds) the kind of a definition given by equations; errors go to `report`.
pub(super) fn equation_kind(
    d: &DefinitionDecl,
    report: &mut Report,
) -> Option<&'static ComponentKind> {
    let key = format!("{d:?}");
    if let Ok(kinds) = KINDS.lock() {
        if let Some(k) = kinds.get(&key) {
            return Some(k);
        }
    }
    let mut too_big = false;
    let texts = d
        .equations
        .iter()
        .chain(d.events.iter().map(|e| &e.when))
        .chain(
            d.events
                .iter()
                .flat_map(|e| e.reinit.iter().map(|(_, v)| v)),
        );
    for t in texts {
        if let Err((code, m)) = within_limits(&t.value) {
            too_big = true;
            report.push(
                Diagnostic::error(code, format!("definition `{}`: `{}`... {m}", d.name.value, t.value.chars().take(40).collect::<String>()))
                    .at_loc(&t.loc)
                    .help("split it: give parts of it variables of their own, with equations of their own"),
            );
        }
    }
    if too_big {
        return None;
    }
    let kind = build_kind(d, report)?;
    let kind: &'static ComponentKind = Box::leak(Box::new(kind));
    if let Ok(mut kinds) = KINDS.lock() {
        kinds.insert(key, kind);
    }
    Some(kind)
}

pub(super) struct KindParts {
    ports: Vec<PortDef>,
    user_ports: Vec<UserPort>,
    params: Vec<ParamDef>,
    variables: Vec<VarDef>,
}

pub(super) fn build_kind(d: &DefinitionDecl, report: &mut Report) -> Option<ComponentKind> {
    let dname = d.name.value.as_str();
    let errors = report.errors();
    let bad = |msg: String, loc: &Location| {
        Diagnostic::error(Code::BadDefinition, format!("definition `{dname}`: {msg}")).at_loc(loc)
    };
    let mut symbols: Vec<(String, Symbol)> = Vec::new();
    let mut dims: BTreeMap<String, DimOf> = BTreeMap::new();
    let mut taken: BTreeMap<String, Location> = BTreeMap::new();
    let mut claim = |name: &Spanned<String>, what: &str, report: &mut Report| -> bool {
        let n = name.value.as_str();
        if !valid_name(n)
            || n == "t"
            || n == "pi"
            || expr::Func::from_name(n).is_some()
            || n == "der"
        {
            report.push(bad(format!("`{n}` cannot be the name of a {what}"), &name.loc).help(
                "names start with a letter, use letters, digits and `_`, and are not `t`, `pi`, `der` or a function name",
            ));
            return false;
        }
        if let Some(first) = taken.get(n) {
            report.push(
                Diagnostic::error(
                    Code::DuplicateName,
                    format!("definition `{dname}` uses the name `{n}` twice"),
                )
                .at_loc(&name.loc)
                .with_note(format!("the first is at {}", first.path))
                .help("ports, parameters and variables of a definition need distinct names"),
            );
            return false;
        }
        taken.insert(n.to_string(), name.loc.clone());
        true
    };
    // Ports: a subsystem that also has equations attaches its equation part only to the ports
    // those equations mention.
    let mixed = !d.components.is_empty();
    let mentioned = |port: &str| {
        d.equations
            .iter()
            .any(|e| expr_mentions_port(&e.value, port))
    };
    let mut parts = KindParts {
        ports: Vec::new(),
        user_ports: Vec::new(),
        params: Vec::new(),
        variables: Vec::new(),
    };
    for p in &d.ports {
        if !claim(&p.name, "port", report) {
            continue;
        }
        let domain = match p.domain.value.as_str() {
            "any" => None,
            other => match Domain::from_name(other) {
                Some(dom) => Some(dom),
                None => {
                    let names = ["electrical", "translational", "rotational", "any"];
                    let mut e = Diagnostic::error(
                        Code::UnknownDomain,
                        format!(
                            "unknown domain `{other}` for port `{}` of `{dname}`",
                            p.name.value
                        ),
                    )
                    .at_loc(&p.domain.loc);
                    e = e.help(match did_you_mean(other, names) {
                        Some(h) => format!("{h} (port domains: {})", names.join(", ")),
                        None => format!("port domains: {}", names.join(", ")),
                    });
                    report.push(e);
                    continue;
                }
            },
        };
        if mixed && !mentioned(&p.name.value) {
            continue;
        }
        let k = parts.ports.len();
        let (across, through) = port_names(domain);
        let name = leak(p.name.value.clone());
        parts.ports.push(PortDef {
            name,
            domain: match domain {
                Some(dom) => PortDomain::Fixed(dom),
                None => PortDomain::Group(0),
            },
            optional: p
                .optional
                .then_some(if p.free { Absent::Free } else { Absent::Ground }),
            doc: leak(
                p.description
                    .as_ref()
                    .map(|x| x.value.clone())
                    .unwrap_or_else(|| format!("{} port", p.domain.value)),
            ),
        });
        let through_name = leak(format!("{}.{through}", p.name.value));
        parts.user_ports.push(UserPort {
            name,
            through: through_name,
        });
        let across_dim = domain
            .map(|dd| DimOf::Known(dd.across_dim()))
            .unwrap_or(DimOf::Free);
        let through_dim = domain
            .map(|dd| DimOf::Known(dd.through_dim()))
            .unwrap_or(DimOf::Free);
        for (n, s, dim) in [
            (format!("{name}.{across}"), Symbol::Across(k), across_dim),
            (format!("{name}.across"), Symbol::Across(k), across_dim),
            (format!("{name}.{through}"), Symbol::Through(k), through_dim),
            (format!("{name}.through"), Symbol::Through(k), through_dim),
        ] {
            if !symbols.iter().any(|(x, _)| *x == n) {
                dims.insert(n.clone(), dim);
                symbols.push((n, s));
            }
        }
    }
    for p in &d.parameters {
        if !claim(&p.name, "parameter", report) {
            continue;
        }
        let dim = match &p.unit {
            Some(u) => match unit_dim(u) {
                Ok(dim) => dim,
                Err(m) => {
                    report.push(bad(m, &u.loc).help(
                        "write a unit such as `N/m`, `kg*m^2`, `V/A`, or `1` for a pure number",
                    ));
                    continue;
                }
            },
            None => Dim::NONE,
        };
        let default = match &p.value {
            None => None,
            Some(Spanned {
                value: ValueSrc::Number(x),
                ..
            }) => Some(leak(expr::format_number(*x))),
            Some(Spanned {
                value: ValueSrc::Text(t),
                ..
            }) => Some(leak(t.clone())),
            Some(
                v @ Spanned {
                    value: ValueSrc::Waveform(_),
                    ..
                },
            ) => {
                report.push(bad(
                    format!("the default of `{}` cannot be a waveform", p.name.value),
                    &v.loc,
                ));
                continue;
            }
        };
        let k = parts.params.len();
        let mut def = ParamDef::new(
            leak(p.name.value.clone()),
            DimSpec::fixed(dim),
            leak(
                p.description
                    .as_ref()
                    .map(|x| x.value.clone())
                    .unwrap_or_else(|| format!("parameter `{}` of `{dname}`", p.name.value)),
            ),
        )
        .accepts(Accepts::Time);
        def.default = default;
        if p.optional {
            if let Some(v) = &p.value {
                report.push(bad(format!("parameter `{}` has a default and is optional: an optional parameter has none (what reads it applies only when it is given)", p.name.value), &v.loc));
                continue;
            }
            def = def.optional();
        }
        if p.positive {
            def = def.positive();
        }
        if let Some(min) = &p.min {
            if p.positive {
                report.push(bad(format!("parameter `{}` says both `min` and `positive`", p.name.value), &min.loc).help("keep one: `\"positive\": true` is a lower bound of 0 that 0 itself does not meet"));
                continue;
            }
            def.min = Some(min.value);
            def.min_inclusive = true;
        }
        parts.params.push(def);
        dims.insert(p.name.value.clone(), DimOf::Known(dim));
        symbols.push((p.name.value.clone(), Symbol::Param(k)));
    }
    let mut variables: Vec<(&'static str, Dim)> = Vec::new();
    let mut start_srcs: Vec<(usize, &Spanned<ValueSrc>)> = Vec::new();
    for v in &d.variables {
        if !claim(&v.name, "variable", report) {
            continue;
        }
        let dim = quantity_dim(v, dname, report)?;
        let k = variables.len();
        let name = leak(v.name.value.clone());
        variables.push((name, dim));
        parts.variables.push(VarDef {
            name,
            dim: DimSpec::fixed(dim),
            doc: leak(
                v.description
                    .as_ref()
                    .map(|x| x.value.clone())
                    .unwrap_or_default(),
            ),
        });
        dims.insert(v.name.value.clone(), DimOf::Known(dim));
        symbols.push((v.name.value.clone(), Symbol::Variable(k)));
        if let Some(s) = &v.value {
            start_srcs.push((k, s));
        }
    }
    for (n, s) in [("t", Symbol::Time)].into_iter().chain(
        crate::validate::CONSTANTS
            .iter()
            .map(|(n, v)| (*n, Symbol::Constant(*v))),
    ) {
        dims.insert(
            n.to_string(),
            if n == "t" {
                DimOf::Known(Dim::TIME)
            } else {
                DimOf::Free
            },
        );
        symbols.push((n.to_string(), s));
    }
    for p in &parts.user_ports {
        let dim = parts
            .ports
            .iter()
            .find(|x| x.name == p.name)
            .map(|x| match x.domain {
                PortDomain::Fixed(dd) => DimSpec::fixed(dd.through_dim()),
                PortDomain::Group(_) => components::THROUGH,
            })
            .unwrap_or(components::THROUGH);
        parts.variables.push(VarDef {
            name: p.through,
            dim,
            doc: "through variable into the component at this port",
        });
    }
    if !variables.iter().any(|(n, _)| *n == "power") {
        parts.variables.push(VarDef {
            name: "power",
            dim: DimSpec::fixed(Dim::POWER),
            doc: "power taken from the network through the ports (delivered, for a source)",
        });
    }
    if report.errors() > errors {
        return None;
    }
    let part_names: BTreeSet<&str> = d.components.iter().map(|c| c.name.value.as_str()).collect();
    // Equations: `der(...)` replaced by placeholders, both sides parsed, names and units checked.
    let mut found: Vec<DerFound> = Vec::new();
    let mut sides: Vec<(Expr, Expr, &Spanned<String>)> = Vec::new();
    for eq in &d.equations {
        let text = match rewrite_ifs(&eq.value).and_then(|t| extract_ders(&t, &mut found)) {
            Ok(t) => t,
            Err(m) => {
                report.push(bad(
                    format!("cannot read equation `{}`: {m}", short(&eq.value)),
                    &eq.loc,
                ));
                continue;
            }
        };
        let halves: Vec<&str> = text.split('=').collect();
        if halves.len() != 2 {
            report.push(
                bad(
                    format!("`{}` is not an equation `lhs = rhs`", short(&eq.value)),
                    &eq.loc,
                )
                .help("write one `=` between two expressions, e.g. \"f = k*x\""),
            );
            continue;
        }
        let mut parsed = Vec::new();
        for h in &halves {
            match expr::parse(h) {
                Ok(e) => parsed.push(e),
                Err(e) => {
                    let mut x = bad(
                        format!("cannot read equation `{}`: {}", short(&eq.value), e.message),
                        &eq.loc,
                    );
                    if let Some(h) = e.help {
                        x = x.help(h);
                    }
                    report.push(x);
                }
            }
        }
        if let [l, r] = parsed.as_slice() {
            sides.push((l.clone(), r.clone(), eq));
        }
    }
    let mut derivatives: Vec<(Expr, &'static str, Dim)> = Vec::new();
    for (k, f) in found.iter().enumerate() {
        let e = match expr::parse(&f.inner) {
            Ok(e) => e,
            Err(e) => {
                report.push(bad(
                    format!("cannot read `der({})`: {}", f.inner, e.message),
                    &d.loc,
                ));
                continue;
            }
        };
        derivatives.push((e, leak(format!("der{k}_of")), Dim::NONE));
        symbols.push((format!("_der{k}"), Symbol::Derivative(k)));
    }
    if report.errors() > errors {
        return None;
    }
    // Names: every name an equation reads is known; dotted references name a part.
    let symbol_names: Vec<&str> = symbols
        .iter()
        .map(|(n, _)| n.as_str())
        .filter(|n| !n.starts_with("_der"))
        .collect();
    // The help of an unknown name: the nearest known one, or all of them.
    let names_help = |s: &str| match did_you_mean(s, symbol_names.iter().copied()) {
        Some(h) => h,
        None => format!(
            "names here: {}",
            symbol_names
                .iter()
                .filter(|n| !["t", "pi"].contains(n))
                .map(|n| format!("`{n}`"))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let check_names = |e: &Expr, eq: &Spanned<String>, report: &mut Report| {
        let mut ok = true;
        e.visit_names(&mut |n| {
            let (Expr::Name(s) | Expr::Ref(s)) = n else {
                return;
            };
            if symbols.iter().any(|(x, _)| x == s.as_str()) {
                return;
            }
            if let Some((part, _)) = s.split_once('.') {
                if part_names.contains(part) {
                    return;
                }
            }
            ok = false;
            let help = names_help(s);
            report.push(
                Diagnostic::error(
                    Code::UnknownName,
                    format!(
                        "unknown name `{s}` in equation `{}` of definition `{dname}`",
                        short(&eq.value)
                    ),
                )
                .at_loc(&eq.loc)
                .help(help),
            );
        });
        ok
    };
    for (l, r, eq) in &sides {
        check_names(l, eq, report);
        check_names(r, eq, report);
    }
    for (e, _, _) in &derivatives {
        check_names(e, &d.name, report);
    }
    if report.errors() > errors {
        return None;
    }
    // Dimensions: the derivatives' first (their placeholders' dimensions follow from them).
    let dim_of = |n: &Expr, dims: &BTreeMap<String, DimOf>| -> Option<DimOf> {
        let (Expr::Name(s) | Expr::Ref(s)) = n else {
            return None;
        };
        dims.get(s.as_str()).copied()
    };
    for (k, (e, _, dim)) in derivatives.iter_mut().enumerate() {
        let inner = match expr::infer_dim(e, &mut |n| dim_of(n, &dims)) {
            Ok(x) => x,
            Err(err) => {
                report.push(
                    Diagnostic::error(
                        Code::DimensionMismatch,
                        format!("definition `{dname}`, in der(...): {}", err.message),
                    )
                    .at_loc(&d.loc),
                );
                return None;
            }
        };
        *dim = inner.known().unwrap_or(Dim::NONE);
        dims.insert(
            format!("_der{k}"),
            match inner {
                DimOf::Known(x) => DimOf::Known(x.div(Dim::TIME)),
                DimOf::Free => DimOf::Free,
            },
        );
    }
    for (l, r, eq) in &sides {
        let dl = expr::infer_dim(l, &mut |n| dim_of(n, &dims));
        let dr = expr::infer_dim(r, &mut |n| dim_of(n, &dims));
        match (dl, dr) {
            (Ok(DimOf::Known(a)), Ok(DimOf::Known(b))) if a != b => report.push(
                Diagnostic::error(
                    Code::DimensionMismatch,
                    format!(
                        "equation `{}` of definition `{dname}`: the left side is {} ({}) and the right side {} ({})",
                        short(&eq.value),
                        a.describe(),
                        a.unit(),
                        b.describe(),
                        b.unit()
                    ),
                )
                .at_loc(&eq.loc)
                .help("both sides of an equation need the same dimension: check the units of the parameters and variables"),
            ),
            (Err(e), _) | (_, Err(e)) => report.push(
                Diagnostic::error(
                    Code::DimensionMismatch,
                    format!("equation `{}` of definition `{dname}`: {}", short(&eq.value), e.message),
                )
                .at_loc(&eq.loc),
            ),
            _ => {}
        }
    }
    // Start values: constants of the definition's parameters.
    let mut starts = Vec::new();
    for (k, src) in start_srcs {
        let e = match &src.value {
            ValueSrc::Number(x) => Expr::num(*x),
            ValueSrc::Text(t) => match expr::parse(t) {
                Ok(e) => e,
                Err(e) => {
                    report.push(bad(
                        format!("cannot read the start value `{t}`: {}", e.message),
                        &src.loc,
                    ));
                    continue;
                }
            },
            ValueSrc::Waveform(_) => {
                report.push(bad("a start value cannot be a waveform".into(), &src.loc));
                continue;
            }
        };
        let mut ok = true;
        e.visit_names(&mut |n| {
            if let Expr::Name(s) | Expr::Ref(s) = n {
                if !matches!(
                    symbols.iter().find(|(x, _)| x == s.as_str()),
                    Some((_, Symbol::Param(_) | Symbol::Constant(_)))
                ) {
                    ok = false;
                }
            }
        });
        if !ok {
            report.push(bad(
                format!(
                    "the start value `{}` of `{}` may use only parameters and numbers",
                    crate::validate::value_text(src),
                    variables[k].0
                ),
                &src.loc,
            ));
            continue;
        }
        if let Ok(DimOf::Known(x)) = expr::infer_dim(&e, &mut |n| dim_of(n, &dims)) {
            if x != variables[k].1 {
                report.push(Diagnostic::error(Code::DimensionMismatch, format!("definition `{dname}`: the start value of `{}` is {}, but the variable is {}", variables[k].0, x.describe(), variables[k].1.describe())).at_loc(&src.loc));
                continue;
            }
        }
        starts.push((k, e));
    }
    // Events: a condition crossing zero, and the variables (or port potentials) it resets.
    let mut events = Vec::new();
    for ev in &d.events {
        let names_ok = |e: &Expr, report: &mut Report, what: &str| {
            let mut ok = true;
            e.visit_names(&mut |n| {
                let (Expr::Name(s) | Expr::Ref(s)) = n else {
                    return;
                };
                if !symbols
                    .iter()
                    .any(|(x, _)| x == s.as_str() && !x.starts_with("_der"))
                {
                    ok = false;
                    report.push(
                        Diagnostic::error(
                            Code::UnknownName,
                            format!("unknown name `{s}` in {what} of definition `{dname}`"),
                        )
                        .at_loc(&ev.loc)
                        .help(names_help(s)),
                    );
                }
            });
            ok
        };
        let parsed = rewrite_ifs(&ev.when.value).and_then(|w| {
            let (l, r, dir) = split_condition(&w)?;
            let l = expr::parse(l).map_err(|e| e.message)?;
            let r = expr::parse(r).map_err(|e| e.message)?;
            Ok((l, r, dir))
        });
        let (l, r, direction) = match parsed {
            Ok(x) => x,
            Err(m) => {
                report.push(bad(format!("cannot read the event condition `{}`: {m}", ev.when.value), &ev.when.loc).help("write a comparison, e.g. \"when\": \"x < 0\" (the event happens as it becomes true)"));
                continue;
            }
        };
        let what = format!("the event `{}`", ev.when.value);
        if !(names_ok(&l, report, &what) & names_ok(&r, report, &what)) {
            continue;
        }
        if let (Ok(DimOf::Known(a)), Ok(DimOf::Known(b))) = (
            expr::infer_dim(&l, &mut |n| dim_of(n, &dims)),
            expr::infer_dim(&r, &mut |n| dim_of(n, &dims)),
        ) {
            if a != b {
                report.push(
                    Diagnostic::error(
                        Code::DimensionMismatch,
                        format!(
                            "the event `{}` of definition `{dname}` compares {} with {}",
                            ev.when.value,
                            a.describe(),
                            b.describe()
                        ),
                    )
                    .at_loc(&ev.when.loc),
                );
                continue;
            }
        }
        if ev.reinit.is_empty() {
            report.push(
                bad(
                    format!("the event `{}` resets nothing", ev.when.value),
                    &ev.loc,
                )
                .help("add \"reinit\": { \"<variable>\": \"<new value>\" }"),
            );
            continue;
        }
        let mut resets = Vec::new();
        for (target, value) in &ev.reinit {
            let symbol = symbols
                .iter()
                .find(|(x, _)| *x == target.value)
                .map(|(_, s)| *s);
            let target_dim = match symbol {
                Some(Symbol::Variable(k)) => variables[k].1,
                Some(Symbol::Across(k)) => match parts.ports[k].domain {
                    PortDomain::Fixed(dd) => dd.across_dim(),
                    PortDomain::Group(_) => Dim::NONE,
                },
                _ => {
                    report.push(bad(format!("`reinit` of `{}`: only the definition's variables and its ports' across values (`p.v`) can be reset", target.value), &target.loc));
                    continue;
                }
            };
            let value_expr =
                drop_pre(&value.value).and_then(|t| expr::parse(&t).map_err(|e| e.message));
            let v = match value_expr {
                Ok(v) => v,
                Err(m) => {
                    report.push(bad(
                        format!(
                            "cannot read the new value `{}` of `{}`: {m}",
                            value.value, target.value
                        ),
                        &value.loc,
                    ));
                    continue;
                }
            };
            if !names_ok(&v, report, &format!("the reset of `{}`", target.value)) {
                continue;
            }
            if let Ok(DimOf::Known(x)) = expr::infer_dim(&v, &mut |n| dim_of(n, &dims)) {
                let generic = matches!(symbol, Some(Symbol::Across(k)) if matches!(parts.ports[k].domain, PortDomain::Group(_)));
                if x != target_dim && !generic {
                    report.push(
                        Diagnostic::error(
                            Code::DimensionMismatch,
                            format!(
                                "the event `{}` of definition `{dname}` sets `{}` ({}) to {}",
                                ev.when.value,
                                target.value,
                                target_dim.describe(),
                                x.describe()
                            ),
                        )
                        .at_loc(&value.loc),
                    );
                    continue;
                }
            }
            resets.push((symbol.unwrap_or(Symbol::Time), v));
        }
        events.push(components::user::UserEvent {
            condition: Expr::bin(expr::BinOp::Sub, l, r),
            direction,
            resets,
            text: leak(format!("{dname}: when {}", ev.when.value)),
        });
    }
    // As many equations as unknowns: the variables and one through value per port.
    let unknowns = variables.len() + parts.user_ports.len();
    if report.errors() == errors && sides.len() != unknowns {
        let mut names: Vec<String> = variables.iter().map(|(n, _)| format!("`{n}`")).collect();
        names.extend(parts.user_ports.iter().map(|p| format!("`{}`", p.through)));
        let (what, fix) = if sides.len() < unknowns {
            (
                "too few",
                "add the missing laws; a port that carries no flow needs one too, e.g. `p.i = 0`",
            )
        } else {
            (
                "too many",
                "remove an equation or declare the variable it determines",
            )
        };
        report.push(
            Diagnostic::error(
                Code::UnbalancedDefinition,
                format!(
                    "definition `{dname}` has {} equation{} for {unknowns} unknown{} ({}): {what} equations",
                    sides.len(),
                    if sides.len() == 1 { "" } else { "s" },
                    if unknowns == 1 { "" } else { "s" },
                    names.join(", ")
                ),
            )
            .at_loc(&d.name.loc)
            .help(format!("each declared variable and each port's through variable is an unknown: {fix}")),
        );
    }
    if report.errors() > errors {
        return None;
    }
    let mut user = UserKind {
        definition: leak(dname),
        shipped: d
            .loc
            .file
            .as_ref()
            .is_some_and(|f| f.name.starts_with("bondsim:")),
        params: parts.params.iter().map(|p| p.name).collect(),
        variables,
        ports: parts.user_ports,
        derivatives,
        equations: sides
            .into_iter()
            .map(|(lhs, rhs, eq)| UserEquation {
                lhs,
                rhs,
                text: leak(format!("{dname}: {}", eq.value)),
            })
            .collect(),
        starts,
        events,
        symbols,
        fixes_across: false,
    };
    user.fixes_across = user.imposes_across();
    let analogy_text = |key: &str, default: &'static str| -> &'static str {
        d.analogy
            .iter()
            .find(|(k, _)| k.value == key)
            .map(|(_, v)| leak(v.value.clone()))
            .unwrap_or(default)
    };
    Some(ComponentKind {
        type_name: leak(dname),
        user: Some(Box::leak(Box::new(user))),
        family: Family::Generic,
        summary: leak(
            d.description
                .as_ref()
                .map(|x| x.value.clone())
                .unwrap_or_else(|| format!("user-defined component `{dname}`")),
        ),
        ports: Box::leak(parts.ports.into_boxed_slice()),
        params: Box::leak(parts.params.into_boxed_slice()),
        one_of: &[],
        variables: Box::leak(parts.variables.into_boxed_slice()),
        analogy: Analogy {
            bond_graph: analogy_text("bond_graph", "multiport"),
            mobility: analogy_text("mobility", "a box with its ports (user-defined)"),
            impedance: analogy_text("impedance", "a box with its ports (user-defined)"),
        },
        describe: components::user::describe,
        build: components::user::build,
    })
}

pub(super) fn quantity_dim(v: &DefQuantityDecl, dname: &str, report: &mut Report) -> Option<Dim> {
    match &v.unit {
        Some(u) => match unit_dim(u) {
            Ok(d) => Some(d),
            Err(m) => {
                report.push(
                    Diagnostic::error(Code::BadDefinition, format!("definition `{dname}`: {m}"))
                        .at_loc(&u.loc)
                        .help("write a unit such as `m`, `N`, `rad/s`, or `1` for a pure number"),
                );
                None
            }
        },
        None => Some(Dim::NONE),
    }
}

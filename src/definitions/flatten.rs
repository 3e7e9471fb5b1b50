//! Flattening: each subsystem instance replaced by its dotted parts, in the definition's
//! order at the instance's place, its parameters substituted into their values, part settings
//! and removals applied.

use super::text::names_in;
use super::*;

pub(super) struct Flattener<'a, 'r> {
    pub(super) defs: &'a BTreeMap<&'a str, &'a DefinitionDecl>,
    pub(super) kinds: &'a BTreeMap<String, &'static ComponentKind>,
    pub(super) cyclic: &'a BTreeSet<String>,
    pub(super) report: &'r mut Report,
    pub(super) components: Vec<ComponentDecl>,
    pub(super) nodes: Vec<NodeDecl>,
    pub(super) overrides: Vec<(&'a Param, bool)>,
    pub(super) too_many: bool,
    /// Parts to leave out (`cutter.springs`), and whether each was found.
    pub(super) removals: Vec<(&'a Spanned<String>, bool)>,
    /// (node, domain, where): a subsystem's port of a fixed domain, connected to `node`.
    pub(super) port_domains: Vec<(String, Domain, Location)>,
    /// The instances' values of bounded subsystem parameters, for validation.
    pub(super) bounded: Vec<model::BoundedValue>,
}

/// The text of a value, to be substituted into an expression.
pub(super) fn value_as_text(v: &ValueSrc) -> Option<String> {
    match v {
        ValueSrc::Number(x) => Some(expr::format_number(*x)),
        ValueSrc::Text(t) => Some(t.clone()),
        ValueSrc::Waveform(_) => None,
    }
}

impl Flattener<'_, '_> {
    /// Applies the overrides aimed at `full.param` to `params`.
    fn apply_overrides(
        &mut self,
        full: &str,
        params: &mut Vec<Param>,
        allowed: &dyn Fn(&str) -> bool,
    ) {
        for (o, used) in &mut self.overrides {
            let Some((part, param)) = o.name.value.rsplit_once('.') else {
                continue;
            };
            if part != full || !allowed(param) {
                continue;
            }
            *used = true;
            match params.iter_mut().find(|p| p.name.value == param) {
                Some(p) => p.value = o.value.clone(),
                None => params.push(Param {
                    name: Spanned {
                        value: param.to_string(),
                        loc: o.name.loc.clone(),
                    },
                    value: o.value.clone(),
                }),
            }
        }
    }

    fn push(&mut self, c: ComponentDecl) {
        if self.components.len() >= MAX_FLAT_COMPONENTS {
            if !self.too_many {
                self.too_many = true;
                self.report.push(
                    Diagnostic::error(
                        Code::ValueTooLarge,
                        format!("the model flattens to more than {MAX_FLAT_COMPONENTS} components"),
                    )
                    .at_loc(&c.loc)
                    .help("subsystems multiply: check how many instances each definition holds"),
                );
            }
            return;
        }
        self.components.push(c);
    }

    /// One component of the model or of a subsystem, its name and values already in the
    /// model's scope: kept (built-in or equation kind) or expanded (subsystem).
    pub(super) fn instance(&mut self, mut c: ComponentDecl, depth: usize) {
        let type_name = c.type_name.value.clone();
        let Some(def) = self.defs.get(type_name.as_str()).copied() else {
            let name = c.name.value.clone();
            let kind_params: Option<Vec<&'static str>> =
                components::lookup(&type_name).map(|k| k.params.iter().map(|p| p.name).collect());
            let known = move |p: &str| kind_params.as_ref().is_none_or(|ps| ps.contains(&p));
            self.apply_overrides(&name, &mut c.params, &known);
            self.push(c);
            return;
        };
        if def.components.is_empty() {
            let name = c.name.value.clone();
            let ps: Vec<String> = def
                .parameters
                .iter()
                .map(|p| p.name.value.clone())
                .collect();
            self.apply_overrides(&name, &mut c.params, &|p| ps.iter().any(|x| x == p));
            self.push(c);
            return;
        }
        if self.cyclic.contains(&type_name) {
            return;
        }
        if depth >= MAX_NESTING {
            self.report.push(
                Diagnostic::error(
                    Code::DefinitionCycle,
                    format!(
                        "subsystems nest more than {MAX_NESTING} levels deep at `{}`",
                        c.name.value
                    ),
                )
                .at_loc(&c.type_name.loc),
            );
            return;
        }
        self.expand(c, def, depth);
    }

    fn expand(&mut self, mut inst: ComponentDecl, def: &DefinitionDecl, depth: usize) {
        let iname = inst.name.value.clone();
        let dname = def.name.value.clone();
        let errors = self.report.errors();
        let ps: Vec<String> = def
            .parameters
            .iter()
            .map(|p| p.name.value.clone())
            .collect();
        self.apply_overrides(&iname, &mut inst.params, &|p| ps.iter().any(|x| x == p));
        // Parameters: given, or the definition's default read in the definition's own scope.
        let mut scope: BTreeMap<String, Spanned<ValueSrc>> = BTreeMap::new();
        let given = |n: &str| inst.params.iter().any(|p| p.name.value == n);
        for p in &inst.params {
            if def.parameters.iter().any(|d| d.name.value == p.name.value) {
                scope.insert(p.name.value.clone(), p.value.clone());
            } else {
                let names: Vec<&str> = def
                    .parameters
                    .iter()
                    .map(|d| d.name.value.as_str())
                    .collect();
                let mut d = Diagnostic::error(
                    Code::UnknownParameter,
                    format!(
                        "unknown parameter `{}` for `{iname}` ({dname})",
                        p.name.value
                    ),
                )
                .at_loc(&p.name.loc);
                d = d.help(match did_you_mean(&p.name.value, names.iter().copied()) {
                    Some(h) => format!("{h} ({dname} parameters: {})", model::list(&names)),
                    None if names.is_empty() => format!("`{dname}` has no parameters"),
                    None => format!("{dname} parameters: {}", model::list(&names)),
                });
                self.report.push(d);
                // Read as the parameter it suggests, when that one is not given too: the
                // misspelling is the one mistake, not also a missing parameter and an unknown
                // name wherever the definition reads it.
                if let Some(meant) = closest(&p.name.value, names.iter().copied()) {
                    if !given(meant) {
                        scope.insert(meant.to_string(), p.value.clone());
                    }
                }
            }
        }
        let mut pending: Vec<&DefQuantityDecl> = def
            .parameters
            .iter()
            .filter(|p| !scope.contains_key(&p.name.value))
            .collect();
        // Defaults may read other parameters of the definition: resolve in dependency order.
        let mut progress = true;
        while progress && !pending.is_empty() {
            progress = false;
            let mut rest = Vec::new();
            for p in pending {
                let Some(v) = &p.value else {
                    self.report.push(
                        Diagnostic::error(
                            Code::MissingParameter,
                            format!("`{iname}` ({dname}) needs parameter `{}`", p.name.value),
                        )
                        .at_loc(&inst.name.loc)
                        .help(format!(
                            "add \"{}\": <value>{} to `{iname}`",
                            p.name.value,
                            p.unit
                                .as_ref()
                                .map(|u| format!(" in {}", u.value))
                                .unwrap_or_default()
                        )),
                    );
                    continue;
                };
                let needs: Vec<String> = match &v.value {
                    ValueSrc::Text(t) => names_in(t)
                        .into_iter()
                        .filter(|n| def.parameters.iter().any(|d| d.name.value == *n))
                        .collect(),
                    _ => Vec::new(),
                };
                if needs.iter().all(|n| scope.contains_key(n)) {
                    let resolved = self.scoped(v, &scope, &iname, def);
                    if let Some(r) = resolved {
                        scope.insert(p.name.value.clone(), r);
                    }
                    progress = true;
                } else {
                    rest.push(p);
                }
            }
            pending = rest;
        }
        for p in &def.parameters {
            // A unit the subsystem's parts cannot check for it: an unknown one is a mistake
            // of the definition (reported once, however many instances).
            if let Some(u) = &p.unit {
                if let Err(msg) = super::kinds::unit_dim(u) {
                    self.report.push(
                        Diagnostic::error(
                            Code::BadDefinition,
                            format!("parameter `{}` of `{dname}`: {msg}", p.name.value),
                        )
                        .at_loc(&u.loc)
                        .help("a unit such as \"N/m\", \"kg*m^2\" or \"1\" (a pure number)"),
                    );
                }
            }
            if p.min.is_some() || p.positive {
                if let Some(value) = scope.get(&p.name.value) {
                    self.bounded.push(model::BoundedValue {
                        name: format!("{iname}.{}", p.name.value),
                        subsystem: dname.clone(),
                        value: value.clone(),
                        min: p.min.as_ref().map(|m| m.value),
                        positive: p.positive,
                    });
                }
            }
        }
        for p in pending {
            self.report.push(
                Diagnostic::error(
                    Code::ParameterCycle,
                    format!(
                        "the defaults of `{dname}` are defined in terms of each other (at `{}`)",
                        p.name.value
                    ),
                )
                .at_loc(&p.loc)
                .help("give one of them a value that does not depend on the others"),
            );
        }
        // Ports: each to a node of the enclosing scope; optional ones to ground when left out.
        let mut port_map: BTreeMap<String, String> = BTreeMap::new();
        for (port, node) in &inst.ports {
            if let Some(dp) = def.ports.iter().find(|p| p.name.value == port.value) {
                port_map.insert(port.value.clone(), node.value.clone());
                if let Some(d) = Domain::from_name(&dp.domain.value) {
                    if node.value != crate::validate::GROUND {
                        self.port_domains
                            .push((node.value.clone(), d, node.loc.clone()));
                    }
                } else if dp.domain.value != "any" {
                    let names = ["electrical", "translational", "rotational", "any"];
                    self.report.push(
                        Diagnostic::error(
                            Code::UnknownDomain,
                            format!(
                                "unknown domain `{}` for port `{}` of `{dname}`",
                                dp.domain.value, dp.name.value
                            ),
                        )
                        .at_loc(&dp.domain.loc)
                        .help(
                            match did_you_mean(&dp.domain.value, names) {
                                Some(h) => format!("{h} (port domains: {})", names.join(", ")),
                                None => format!("port domains: {}", names.join(", ")),
                            },
                        ),
                    );
                }
            } else {
                let names: Vec<&str> = def.ports.iter().map(|p| p.name.value.as_str()).collect();
                let mut d = Diagnostic::error(
                    Code::UnknownPort,
                    format!("`{iname}` ({dname}) has no port `{}`", port.value),
                )
                .at_loc(&port.loc);
                d = d.help(match did_you_mean(&port.value, names.iter().copied()) {
                    Some(h) => format!("{h} ({dname} ports: {})", model::list(&names)),
                    None => format!("{dname} ports: {}", model::list(&names)),
                });
                self.report.push(d);
            }
        }
        for p in &def.ports {
            if port_map.contains_key(&p.name.value) {
                continue;
            }
            if p.optional && p.free {
                port_map.insert(p.name.value.clone(), format!("{iname}.{}", p.name.value));
            } else if p.optional {
                port_map.insert(p.name.value.clone(), crate::validate::GROUND.to_string());
            } else {
                let loc = inst.ports_loc.clone().unwrap_or_else(|| inst.loc.clone());
                self.report.push(
                    Diagnostic::error(
                        Code::MissingPort,
                        format!("port `{}` of `{iname}` ({dname}) is not connected", p.name.value),
                    )
                    .at_loc(&loc)
                    .help(format!(
                        "add \"{}\": \"<node>\" to its `ports` (or mark the port \"optional\": true in the definition to tie it to ground)",
                        p.name.value
                    )),
                );
            }
        }
        if self.report.errors() > errors {
            return;
        }
        for n in &def.nodes {
            if n.name.value == crate::validate::GROUND
                || def.ports.iter().any(|p| p.name.value == n.name.value)
            {
                self.report.push(
                    Diagnostic::error(
                        Code::DuplicateName,
                        format!(
                            "definition `{dname}` declares node `{}`, which is {}",
                            n.name.value,
                            if n.name.value == crate::validate::GROUND {
                                "the reference"
                            } else {
                                "one of its ports"
                            }
                        ),
                    )
                    .at_loc(&n.name.loc)
                    .help("a definition's ports are its nodes already: remove this entry"),
                );
                continue;
            }
            self.nodes.push(NodeDecl {
                name: Spanned {
                    value: format!("{iname}.{}", n.name.value),
                    loc: n.name.loc.clone(),
                },
                domain: n.domain.clone(),
            });
        }
        let node_of = |n: &str| -> String {
            if n == crate::validate::GROUND {
                n.to_string()
            } else if let Some(outer) = port_map.get(n) {
                outer.clone()
            } else {
                format!("{iname}.{n}")
            }
        };
        let part_names: BTreeSet<&str> = def
            .components
            .iter()
            .map(|c| c.name.value.as_str())
            .collect();
        let origin = format!("part of `{iname}` ({dname})");
        // The equation part (a subsystem that has equations too) is the instance itself.
        if !def.equations.is_empty() {
            if let Some(kind) = self.kinds.get(&dname) {
                let mut eq_part = inst.clone();
                eq_part.ports = kind
                    .ports
                    .iter()
                    .map(|p| {
                        let loc = inst
                            .ports
                            .iter()
                            .find(|(q, _)| q.value == p.name)
                            .map(|(q, _)| q.loc.clone())
                            .unwrap_or_else(|| inst.loc.clone());
                        (
                            Spanned {
                                value: p.name.to_string(),
                                loc: loc.clone(),
                            },
                            Spanned {
                                value: node_of(p.name),
                                loc,
                            },
                        )
                    })
                    .collect();
                eq_part.params = scope
                    .iter()
                    .map(|(k, v)| Param {
                        name: Spanned {
                            value: k.clone(),
                            loc: v.loc.clone(),
                        },
                        value: v.clone(),
                    })
                    .collect();
                eq_part.origin = inst
                    .origin
                    .clone()
                    .or(Some(format!("instance of `{dname}`")));
                self.push(eq_part);
            }
        }
        for part in &def.components {
            let full = format!("{iname}.{}", part.name.value);
            if let Some((_, used)) = self.removals.iter_mut().find(|(r, _)| r.value == full) {
                *used = true;
                continue;
            }
            let mut c = part.clone();
            c.name.value = full;
            c.origin = Some(origin.clone());
            for (_, node) in &mut c.ports {
                node.value = node_of(&node.value);
            }
            let mut params = Vec::with_capacity(c.params.len());
            let mut ok = true;
            for p in &part.params {
                match self.scoped_part_value(&p.value, &scope, &iname, &part_names, def) {
                    Some(v) => params.push(Param {
                        name: p.name.clone(),
                        value: v,
                    }),
                    None => ok = false,
                }
            }
            if !ok {
                continue;
            }
            c.params = params;
            self.instance(c, depth + 1);
        }
    }

    /// A default of the definition, in the model's scope.
    fn scoped(
        &mut self,
        v: &Spanned<ValueSrc>,
        scope: &BTreeMap<String, Spanned<ValueSrc>>,
        iname: &str,
        def: &DefinitionDecl,
    ) -> Option<Spanned<ValueSrc>> {
        let none = BTreeSet::new();
        self.scoped_part_value(v, scope, iname, &none, def)
    }

    /// A part's value written in the definition (its parameters, its parts' variables) read in
    /// the model's scope: a parameter name alone takes the instance's value as it is (a number,
    /// a text, a waveform); inside an expression it becomes `(value)`; `l.i` becomes `t1.l.i`.
    fn scoped_part_value(
        &mut self,
        v: &Spanned<ValueSrc>,
        scope: &BTreeMap<String, Spanned<ValueSrc>>,
        iname: &str,
        parts: &BTreeSet<&str>,
        def: &DefinitionDecl,
    ) -> Option<Spanned<ValueSrc>> {
        match &v.value {
            ValueSrc::Number(_) => Some(v.clone()),
            ValueSrc::Text(t) => {
                // The instance's own value, where it was written: a mistake in it is reported
                // there (or at the `--set` that gave it).
                if let Some(whole) = scope.get(t.trim()) {
                    return Some(whole.clone());
                }
                let mut waveform_in_expr = None;
                let renamed = expr::rename(t, |name| {
                    if let Some(val) = scope.get(name) {
                        match value_as_text(&val.value) {
                            Some(text) => Some(format!("({text})")),
                            None => {
                                waveform_in_expr = Some(name.to_string());
                                None
                            }
                        }
                    } else if let Some((part, _)) = name.split_once('.') {
                        parts.contains(part).then(|| format!("{iname}.{name}"))
                    } else {
                        None
                    }
                });
                if let Some(name) = waveform_in_expr {
                    self.report.push(
                        Diagnostic::error(
                            Code::VariableNotAllowed,
                            format!("`{name}` of `{iname}` ({}) is a waveform, which cannot be part of an expression", def.name.value),
                        )
                        .at_loc(&v.loc)
                        .help(format!("use `{name}` alone as the value, or give the waveform's expression instead")),
                    );
                    return None;
                }
                match renamed {
                    Ok(text) => Some(Spanned {
                        value: ValueSrc::Text(text),
                        loc: v.loc.clone(),
                    }),
                    // Unreadable as written: validation reports it at its place.
                    Err(_) => Some(v.clone()),
                }
            }
            ValueSrc::Waveform(w) => {
                let mut w = (**w).clone();
                for (_, f) in &mut w.fields {
                    *f = self.scoped_part_value(f, scope, iname, parts, def)?;
                }
                for (a, b) in &mut w.points {
                    *a = self.scoped_part_value(a, scope, iname, parts, def)?;
                    *b = self.scoped_part_value(b, scope, iname, parts, def)?;
                }
                Some(Spanned {
                    value: ValueSrc::Waveform(Box::new(w)),
                    loc: v.loc.clone(),
                })
            }
        }
    }
}

//! Reading `definitions` and library files (`import`): the user definitions as written.
//! Shape only, like the rest of `model`; `crate::definitions` checks and flattens them.

use super::read::{join, parse_options, range, Reader};
use super::*;
use crate::diagnostics::{Code, Diagnostic, Report};
use jsonc_parser::ast::Value;

/// A user definition as written: a component kind given by its equations, a subsystem given by
/// its parts, or both.
#[derive(Clone, Debug, PartialEq)]
pub struct DefinitionDecl {
    pub name: Spanned<String>,
    pub description: Option<Spanned<String>>,
    pub ports: Vec<DefPortDecl>,
    pub parameters: Vec<DefQuantityDecl>,
    pub variables: Vec<DefQuantityDecl>,
    pub equations: Vec<Spanned<String>>,
    pub events: Vec<EventDecl>,
    pub nodes: Vec<NodeDecl>,
    pub components: Vec<ComponentDecl>,
    /// Teaching metadata: `bond_graph`, `mobility`, `impedance` (each optional).
    pub analogy: Vec<(Spanned<String>, Spanned<String>)>,
    pub loc: Location,
}

#[derive(Clone, Debug, PartialEq)]
pub struct DefPortDecl {
    pub name: Spanned<String>,
    pub domain: Spanned<String>,
    pub optional: bool,
    /// `"optional": "free"`: left out, the port has a node of its own (a free flange).
    pub free: bool,
    pub description: Option<Spanned<String>>,
}

/// A definition's parameter or variable: `{ "unit": "N/m", "default": 0 }` (parameters) or
/// `{ "unit": "m", "start": 0 }` (variables).
#[derive(Clone, Debug, PartialEq)]
pub struct DefQuantityDecl {
    pub name: Spanned<String>,
    pub unit: Option<Spanned<String>>,
    /// `default` of a parameter, `start` of a variable.
    pub value: Option<Spanned<ValueSrc>>,
    pub description: Option<Spanned<String>>,
    /// A parameter's lower bound, `"min": 0` (inclusive) or `"positive": true` (above 0).
    pub min: Option<Spanned<f64>>,
    pub positive: bool,
    /// A parameter an instance may leave out without a default: what reads it (a start
    /// value) applies only when it is given.
    pub optional: bool,
    pub loc: Location,
}

/// `{ "when": "x < 0", "reinit": { "v": "-e*pre(v)" } }`.
#[derive(Clone, Debug, PartialEq)]
pub struct EventDecl {
    pub when: Spanned<String>,
    pub reinit: Vec<(Spanned<String>, Spanned<String>)>,
    pub loc: Location,
}

pub const DEFINITION_KEYS: &[&str] = &[
    "description",
    "ports",
    "parameters",
    "variables",
    "equations",
    "events",
    "nodes",
    "components",
    "bond_graph",
    "mobility",
    "impedance",
];
pub const LIBRARY_KEYS: &[&str] = &["format", "description", "definitions", "import"];

/// Reads a library file (`import`): its `definitions` and its own `import`s, every location
/// pointing into `file`. Shape errors go to `report`.
pub fn read_library(
    file: std::sync::Arc<crate::diagnostics::SourceFile>,
    report: &mut Report,
) -> (Vec<DefinitionDecl>, Vec<Spanned<String>>) {
    let options = parse_options();
    let text = file.text.clone();
    let mut r = Reader {
        report,
        file: Some(file),
    };
    let parsed = match jsonc_parser::parse_to_ast(&text, &Default::default(), &options) {
        Ok(p) => p,
        Err(e) => {
            let range = e.range();
            let start = range.start.min(text.len());
            let d = Diagnostic::error(Code::JsonSyntax, format!("invalid JSON: {}", e.kind()))
                .at_loc(&r.loc("", start..range.end.max(start)));
            r.err(d);
            return (Vec::new(), Vec::new());
        }
    };
    let Some(root) = parsed.value else {
        let d = Diagnostic::error(Code::JsonSyntax, "the library file is empty")
            .at_loc(&r.loc("", 0..0));
        r.err(d);
        return (Vec::new(), Vec::new());
    };
    let mut defs = Vec::new();
    let mut imports = Vec::new();
    if let Some(o) = r.object(&root, "") {
        for p in r.props(o, "") {
            let key = p.name.as_str();
            match key {
                "format" => {
                    if let Some(f) = r.string(&p.value, key) {
                        if f.value != FORMAT {
                            let d = Diagnostic::error(
                                Code::BadFormatVersion,
                                format!("unsupported format `{}`", f.value),
                            )
                            .at_loc(&f.loc)
                            .help(format!("this version of bondsim reads \"{FORMAT}\""));
                            r.err(d);
                        }
                    }
                }
                "description" => {
                    let _ = r.string(&p.value, key);
                }
                "definitions" => defs = r.definitions(&p.value, key),
                "import" => imports = r.string_array(&p.value, key, "an array of file names"),
                _ => r.unknown_key(p, "", LIBRARY_KEYS, "library file"),
            }
        }
    }
    (defs, imports)
}

impl Reader<'_> {
    pub(super) fn definitions(&mut self, v: &Value, path: &str) -> Vec<DefinitionDecl> {
        let mut out = Vec::new();
        let Some(o) = self.object(v, path) else {
            return out;
        };
        for q in self.props(o, path) {
            let dpath = join(path, q.name.as_str());
            let name = self.key_name(q, path);
            let Some(d) = self.object(&q.value, &dpath) else {
                continue;
            };
            let mut def = DefinitionDecl {
                name,
                description: None,
                ports: Vec::new(),
                parameters: Vec::new(),
                variables: Vec::new(),
                equations: Vec::new(),
                events: Vec::new(),
                nodes: Vec::new(),
                components: Vec::new(),
                analogy: Vec::new(),
                loc: self.loc(dpath.clone(), d.range.start..d.range.end),
            };
            for p in self.props(d, &dpath) {
                let key = p.name.as_str();
                let kpath = join(&dpath, key);
                match key {
                    "description" => def.description = self.string(&p.value, &kpath),
                    "ports" => def.ports = self.def_ports(&p.value, &kpath),
                    "parameters" => {
                        def.parameters = self.def_quantities(&p.value, &kpath, "default")
                    }
                    "variables" => def.variables = self.def_quantities(&p.value, &kpath, "start"),
                    "equations" => {
                        def.equations =
                            self.string_array(&p.value, &kpath, "an array of equations `lhs = rhs`")
                    }
                    "events" => def.events = self.events(&p.value, &kpath),
                    "nodes" => def.nodes = self.nodes_object(&p.value, &kpath),
                    "components" => def.components = self.components_array(&p.value, &kpath),
                    "bond_graph" | "mobility" | "impedance" => {
                        let k = self.key_name(p, &dpath);
                        if let Some(t) = self.string(&p.value, &kpath) {
                            def.analogy.push((k, t));
                        }
                    }
                    _ => self.unknown_key(p, &dpath, DEFINITION_KEYS, "definition"),
                }
            }
            out.push(def);
        }
        out
    }

    fn def_ports(&mut self, v: &Value, path: &str) -> Vec<DefPortDecl> {
        let mut out = Vec::new();
        let Some(o) = self.object(v, path) else {
            return out;
        };
        for q in self.props(o, path) {
            let ppath = join(path, q.name.as_str());
            let name = self.key_name(q, path);
            match &q.value {
                Value::StringLit(_) => {
                    if let Some(domain) = self.string(&q.value, &ppath) {
                        out.push(DefPortDecl {
                            name,
                            domain,
                            optional: false,
                            free: false,
                            description: None,
                        });
                    }
                }
                Value::Object(po) => {
                    let mut domain = None;
                    let mut optional = false;
                    let mut free = false;
                    let mut description = None;
                    for f in self.props(po, &ppath) {
                        let fpath = join(&ppath, f.name.as_str());
                        match (f.name.as_str(), &f.value) {
                            ("domain", v) => domain = self.string(v, &fpath),
                            ("optional", Value::BooleanLit(b)) => optional = b.value,
                            ("optional", Value::StringLit(s)) if s.value == "free" => {
                                optional = true;
                                free = true;
                            }
                            ("optional", other) => self.wrong_type(
                                other,
                                &fpath,
                                "true (tied to ground when left out) or \"free\" (a node of its own)",
                            ),
                            ("description", v) => description = self.string(v, &fpath),
                            _ => self.unknown_key(
                                f,
                                &ppath,
                                &["domain", "optional", "description"],
                                "port",
                            ),
                        }
                    }
                    match domain {
                        Some(domain) => out.push(DefPortDecl {
                            name,
                            domain,
                            optional,
                            free,
                            description,
                        }),
                        None => {
                            let d = Diagnostic::error(
                                Code::MissingKey,
                                format!("port `{ppath}` has no `domain`"),
                            )
                            .at_loc(&self.loc(ppath.clone(), po.range.start..po.range.end))
                            .help("\"domain\": one of `electrical`, `translational`, `rotational`, `any`");
                            self.err(d);
                        }
                    }
                }
                other => self.wrong_type(
                    other,
                    &ppath,
                    "a domain name or an object { \"domain\": ..., \"optional\": true }",
                ),
            }
        }
        out
    }

    fn def_quantities(&mut self, v: &Value, path: &str, value_key: &str) -> Vec<DefQuantityDecl> {
        let mut out = Vec::new();
        let Some(o) = self.object(v, path) else {
            return out;
        };
        for q in self.props(o, path) {
            let qpath = join(path, q.name.as_str());
            let name = self.key_name(q, path);
            let Some(qo) = self.object(&q.value, &qpath) else {
                continue;
            };
            let mut decl = DefQuantityDecl {
                name,
                unit: None,
                value: None,
                description: None,
                min: None,
                positive: false,
                optional: false,
                loc: self.loc(qpath.clone(), qo.range.start..qo.range.end),
            };
            for f in self.props(qo, &qpath) {
                let key = f.name.as_str();
                let fpath = join(&qpath, key);
                if key == "unit" {
                    decl.unit = self.string(&f.value, &fpath);
                } else if key == value_key {
                    decl.value = self.value_src(&f.value, &fpath);
                } else if key == "description" {
                    decl.description = self.string(&f.value, &fpath);
                } else if value_key == "default" && key == "min" {
                    match &f.value {
                        Value::NumberLit(n) => match n.value.parse::<f64>() {
                            Ok(x) if x.is_finite() => {
                                decl.min = Some(Spanned {
                                    value: x,
                                    loc: self.loc(fpath.clone(), range(&f.value)),
                                })
                            }
                            _ => self.wrong_type(&f.value, &fpath, "a finite number (in SI units)"),
                        },
                        other => self.wrong_type(other, &fpath, "a number (in SI units)"),
                    }
                } else if value_key == "default" && (key == "positive" || key == "optional") {
                    match &f.value {
                        Value::BooleanLit(b) if key == "positive" => decl.positive = b.value,
                        Value::BooleanLit(b) => decl.optional = b.value,
                        other => self.wrong_type(other, &fpath, "true or false"),
                    }
                } else {
                    let (what, keys): (&str, &[&str]) = if value_key == "start" {
                        ("variable", &["unit", "start", "description"])
                    } else {
                        (
                            "parameter",
                            &[
                                "unit",
                                "default",
                                "description",
                                "min",
                                "positive",
                                "optional",
                            ],
                        )
                    };
                    self.unknown_key(f, &qpath, keys, what);
                }
            }
            out.push(decl);
        }
        out
    }

    fn events(&mut self, v: &Value, path: &str) -> Vec<EventDecl> {
        let mut out = Vec::new();
        let Value::Array(a) = v else {
            self.wrong_type(
                v,
                path,
                "an array of events { \"when\": ..., \"reinit\": { ... } }",
            );
            return out;
        };
        for (i, e) in a.elements.iter().enumerate() {
            let epath = format!("{path}[{i}]");
            let Some(eo) = self.object(e, &epath) else {
                continue;
            };
            let loc = self.loc(epath.clone(), eo.range.start..eo.range.end);
            let mut when = None;
            let mut reinit = Vec::new();
            for f in self.props(eo, &epath) {
                let fpath = join(&epath, f.name.as_str());
                match f.name.as_str() {
                    "when" => when = self.string(&f.value, &fpath),
                    "reinit" => {
                        if let Some(ro) = self.object(&f.value, &fpath) {
                            for r in self.props(ro, &fpath) {
                                let name = self.key_name(r, &fpath);
                                if let Some(t) =
                                    self.string(&r.value, &join(&fpath, r.name.as_str()))
                                {
                                    reinit.push((name, t));
                                }
                            }
                        }
                    }
                    _ => self.unknown_key(f, &epath, &["when", "reinit"], "event"),
                }
            }
            match when {
                Some(when) => out.push(EventDecl { when, reinit, loc }),
                None => {
                    let d = Diagnostic::error(Code::MissingKey, format!("`{epath}` has no `when`"))
                        .at_loc(&loc)
                        .help("give its condition, e.g. \"when\": \"x < 0\"");
                    self.err(d);
                }
            }
        }
        out
    }
}

//! The model file format, version `bondsim/1`: reading a JSON file into [`Model`].
//!
//! Contract: [`read`] never panics and never stops at the first mistake in the file's shape. It
//! returns every item it could read, each with its JSON path and byte range, and a diagnostic for
//! each syntax error, wrong type, unknown, duplicate or missing key. It checks shape only: names,
//! units, expressions and the network are the business of `validate` and `network`. The text is
//! strict JSON, except that `//` and `/* */` comments are allowed (model files are edited by hand).

use crate::diagnostics::{did_you_mean, Code, Diagnostic, Location, Report};
use jsonc_parser::ast::{Object, ObjectProp, Value};
use std::ops::Range;

pub mod edits;

mod definitions;
pub use definitions::*;

pub const FORMAT: &str = "bondsim/1";

/// The name of the unmodified model wherever a variant is named (`--variant base`, a sweep's
/// `variants`); no variant may take it.
pub const BASE_VARIANT: &str = "base";

/// A value with where it came from.
#[derive(Clone, Debug, PartialEq)]
pub struct Spanned<T> {
    pub value: T,
    pub loc: Location,
}

/// A parameter value as written: a JSON number (SI units), a string (a number with a unit, or an
/// expression), or a waveform object (sources).
#[derive(Clone, Debug, PartialEq)]
pub enum ValueSrc {
    Number(f64),
    Text(String),
    /// Boxed: a handful of sources have one, while every parameter pays for the enum's size.
    Waveform(Box<Waveform>),
}

/// `{ "waveform": "sine", "amplitude": "1 V", ... }`, fields as written.
#[derive(Clone, Debug, PartialEq)]
pub struct Waveform {
    pub kind: Spanned<String>,
    pub fields: Vec<(Spanned<String>, Spanned<ValueSrc>)>,
    /// `points` of a piecewise-linear table: pairs (time, value).
    pub points: Vec<(Spanned<ValueSrc>, Spanned<ValueSrc>)>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Param {
    pub name: Spanned<String>,
    pub value: Spanned<ValueSrc>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct NodeDecl {
    pub name: Spanned<String>,
    pub domain: Spanned<String>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ComponentDecl {
    pub name: Spanned<String>,
    pub type_name: Spanned<String>,
    /// (port, node), in file order.
    pub ports: Vec<(Spanned<String>, Spanned<String>)>,
    /// Location of the `ports` object, for "missing port" messages.
    pub ports_loc: Option<Location>,
    /// The component's parameters: every key other than name, type, ports and description.
    pub params: Vec<Param>,
    pub description: Option<Spanned<String>>,
    pub loc: Location,
    /// Parameters given with a value that could not be read (already reported): not "missing".
    pub unreadable: Vec<String>,
    /// Set for a part of a subsystem once flattened: the instance path and definition it came
    /// from (`t1` of `tank`), for messages. Its name is then dotted (`t1.l`).
    pub origin: Option<String>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Variant {
    pub name: Spanned<String>,
    pub remove: Vec<Spanned<String>>,
    pub add: Vec<ComponentDecl>,
    pub set: Vec<Param>,
    pub description: Option<Spanned<String>>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct AnalysisDecl {
    pub name: Spanned<String>,
    pub kind: Spanned<String>,
    /// Scalar settings (`stop`, `step`, `rtol`, `analysis`, `parameter`...), as written.
    pub settings: Vec<Param>,
    pub outputs: Vec<Spanned<String>>,
    /// `measures` of a transient: name -> its fields (`{ "mean": "supply.power", "periods": 10 }`).
    pub measures: Vec<MeasureDecl>,
    /// `periodic` of a transient: run until periodic (`{ "angle": "yoke.angle", "rtol": 1e-5 }`).
    pub periodic: Option<Block>,
    /// `parameters` of a sweep: name -> a range object or a list of values.
    pub sweep: Vec<SweepParamDecl>,
    /// String lists: `variants` (sweep, target), `measures` (sweep: which to report).
    pub lists: Vec<(Spanned<String>, Vec<Spanned<String>>)>,
    /// `bracket` of a target: two values.
    pub bracket: Option<(Vec<Spanned<ValueSrc>>, Location)>,
    /// `continuation` of a sweep or target: whether each run starts from its neighbour's final
    /// state (None: not written).
    pub continuation: Option<Spanned<bool>>,
    pub loc: Location,
}

/// An object of scalar fields, with where it is.
#[derive(Clone, Debug, PartialEq)]
pub struct Block {
    pub fields: Vec<Param>,
    pub loc: Location,
}

#[derive(Clone, Debug, PartialEq)]
pub struct MeasureDecl {
    pub name: Spanned<String>,
    pub fields: Vec<Param>,
    pub loc: Location,
}

#[derive(Clone, Debug, PartialEq)]
pub struct SweepParamDecl {
    pub name: Spanned<String>,
    /// `{ "from": ..., "to": ..., "step": ... }` (or `"count"`).
    pub range: Option<Block>,
    /// `[v1, v2, ...]`.
    pub values: Vec<Spanned<ValueSrc>>,
    pub loc: Location,
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct Model {
    pub format: Option<Spanned<String>>,
    pub name: Option<Spanned<String>>,
    pub description: Option<Spanned<String>>,
    pub parameters: Vec<Param>,
    pub nodes: Vec<NodeDecl>,
    pub components: Vec<ComponentDecl>,
    pub variants: Vec<Variant>,
    pub analyses: Vec<AnalysisDecl>,
    /// `layout.order`: drawing hints, nodes in the order `bondsim draw` should walk them.
    pub layout_order: Vec<Spanned<String>>,
    /// `definitions`: user-defined component kinds and subsystems, by name, in file order
    /// (imported ones after the file's own, once `definitions::import` has read them).
    pub definitions: Vec<DefinitionDecl>,
    /// `import`: library files whose `definitions` this model uses, relative to the model.
    pub imports: Vec<Spanned<String>>,
    /// Settings of a part's parameter (`t1.L`, `t1.l.L`, `R1.R`) from a variant's `set` or
    /// `--set`, applied when the model is flattened.
    pub overrides: Vec<Param>,
    /// Parts of subsystem instances a variant removes (`cutter.springs`), applied when the
    /// model is flattened.
    pub removals: Vec<Spanned<String>>,
    /// The file's own value of each top-level parameter `--set` replaced: an override must
    /// keep the parameter's dimension, and is told so at the flag.
    pub replaced: Vec<Param>,
}

/// The top-level keys, for messages and the schema.
pub const TOP_KEYS: &[&str] = &[
    "format",
    "name",
    "description",
    "parameters",
    "nodes",
    "components",
    "variants",
    "analyses",
    "layout",
    "definitions",
    "import",
];
pub const LAYOUT_KEYS: &[&str] = &["order"];
pub const COMPONENT_KEYS: &[&str] = &["name", "type", "ports", "description"];
pub const VARIANT_KEYS: &[&str] = &["remove", "add", "set", "description"];

/// Analysis types and the keys each accepts (besides `name` and `type`).
pub const ANALYSIS_TYPES: &[(&str, &[&str])] = &[
    (
        "transient",
        &[
            "start",
            "stop",
            "step",
            "rtol",
            "atol",
            "max_step",
            "error_test",
            "linear_solver",
            "outputs",
            "measures",
            "periodic",
        ],
    ),
    (
        "sweep",
        &[
            "analysis",
            "parameters",
            "variants",
            "measures",
            "continuation",
        ],
    ),
    (
        "monte_carlo",
        &[
            "analysis",
            "parameters",
            "variants",
            "measures",
            "samples",
            "seed",
            "bins",
        ],
    ),
    (
        "target",
        &[
            "analysis",
            "parameter",
            "measure",
            "value",
            "bracket",
            "tol",
            "max_iter",
            "variants",
            "continuation",
        ],
    ),
];

/// Keys of an analysis whose values are not scalars.
const STRUCTURED_KEYS: &[&str] = &[
    "outputs",
    "measures",
    "periodic",
    "parameters",
    "variants",
    "bracket",
];

/// Strict JSON with comments: what a model file and a library file are read as.
fn parse_options() -> jsonc_parser::ParseOptions {
    jsonc_parser::ParseOptions {
        allow_comments: true,
        allow_loose_object_property_names: false,
        allow_trailing_commas: false,
        allow_missing_commas: false,
        allow_single_quoted_strings: false,
        allow_hexadecimal_numbers: false,
        allow_unary_plus_numbers: false,
        allow_bare_decimal_point_numbers: false,
        allow_non_finite_numbers: false,
        allow_extended_string_escapes: false,
    }
}

/// Reads a model; shape errors go to `report`. Returns None only when the text is not JSON at all.
pub fn read(source: &str, report: &mut Report) -> Option<Model> {
    let options = parse_options();
    let parsed = match jsonc_parser::parse_to_ast(source, &Default::default(), &options) {
        Ok(p) => p,
        Err(e) => {
            let r = e.range();
            let start = r.start.min(source.len());
            let mut d = Diagnostic::error(Code::JsonSyntax, format!("invalid JSON: {}", e.kind()))
                .at("", start..r.end.max(start));
            if r.start >= source.trim_end().len() {
                d = d.help("the file ends too early: check for a missing `}` or `]`");
            }
            report.push(d);
            return None;
        }
    };
    let Some(root) = parsed.value else {
        report.push(
            Diagnostic::error(Code::JsonSyntax, "the file is empty")
                .at("", 0..0)
                .help(format!(
                    "a model is a JSON object starting with {{ \"format\": \"{FORMAT}\", ... }}"
                )),
        );
        return None;
    };
    let mut r = Reader { report, file: None };
    Some(r.model(root))
}

pub(crate) struct Reader<'r> {
    report: &'r mut Report,
    /// Set when reading an imported library: every location points into it.
    file: Option<std::sync::Arc<crate::diagnostics::SourceFile>>,
}

fn range(v: &Value) -> Range<usize> {
    let r = jsonc_parser::common::Ranged::range(v);
    r.start..r.end
}

fn type_name(v: &Value) -> &'static str {
    match v {
        Value::StringLit(_) => "a string",
        Value::NumberLit(_) => "a number",
        Value::BooleanLit(_) => "a boolean",
        Value::Object(_) => "an object",
        Value::Array(_) => "an array",
        Value::NullKeyword(_) => "null",
    }
}

fn key_range(p: &ObjectProp) -> Range<usize> {
    let r = jsonc_parser::common::Ranged::range(&p.name);
    r.start..r.end
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

impl Reader<'_> {
    fn loc(&self, path: impl Into<String>, span: Range<usize>) -> Location {
        Location {
            path: path.into(),
            span,
            file: self.file.clone(),
        }
    }

    fn err(&mut self, d: Diagnostic) {
        self.report.push(d);
    }

    fn wrong_type(&mut self, v: &Value, path: &str, expected: &str) {
        self.err(
            Diagnostic::error(
                Code::WrongType,
                format!("`{path}` should be {expected}, found {}", type_name(v)),
            )
            .at_loc(&self.loc(path, range(v))),
        );
    }

    fn object<'a, 'b>(&mut self, v: &'a Value<'b>, path: &str) -> Option<&'a Object<'b>> {
        match v {
            Value::Object(o) => Some(o),
            other => {
                self.wrong_type(other, path, "an object");
                None
            }
        }
    }

    /// The object's properties, with duplicate keys reported (the first one is kept).
    fn props<'a, 'b>(&mut self, o: &'a Object<'b>, path: &str) -> Vec<&'a ObjectProp<'b>> {
        let mut seen: Vec<&'a ObjectProp<'b>> = Vec::new();
        for p in &o.properties {
            let name = p.name.as_str();
            if seen.iter().any(|q| q.name.as_str() == name) {
                self.err(
                    Diagnostic::error(
                        Code::DuplicateKey,
                        format!("`{}` appears twice", join(path, name)),
                    )
                    .at_loc(&self.loc(join(path, name), key_range(p)))
                    .help("JSON objects keep only one value per key: remove or rename one of them"),
                );
            } else {
                seen.push(p);
            }
        }
        seen
    }

    fn unknown_key(&mut self, p: &ObjectProp, path: &str, known: &[&str], what: &str) {
        let name = p.name.as_str();
        let place = if path.is_empty() {
            format!("the {what}")
        } else {
            format!("the {what} `{path}`")
        };
        let mut d = Diagnostic::error(Code::UnknownKey, format!("unknown key `{name}` in {place}"))
            .at_loc(&self.loc(join(path, name), key_range(p)));
        d = match did_you_mean(name, known.iter().copied()) {
            Some(s) => d.help(format!("{s} ({what} keys: {})", list(known))),
            None => d.help(format!("{what} keys: {}", list(known))),
        };
        self.err(d);
    }

    fn string(&mut self, v: &Value, path: &str) -> Option<Spanned<String>> {
        match v {
            Value::StringLit(s) => Some(Spanned {
                value: s.value.to_string(),
                loc: self.loc(path, range(v)),
            }),
            other => {
                self.wrong_type(other, path, "a string");
                None
            }
        }
    }

    fn value_src(&mut self, v: &Value, path: &str) -> Option<Spanned<ValueSrc>> {
        let loc = self.loc(path, range(v));
        let value = match v {
            Value::NumberLit(n) => match n.value.parse::<f64>() {
                Ok(x) if x.is_finite() => ValueSrc::Number(x),
                _ => {
                    self.err(
                        Diagnostic::error(
                            Code::NotFinite,
                            format!("`{}` is too large to be a number", n.value),
                        )
                        .at_loc(&self.loc(path, range(v)))
                        .help("values are double-precision numbers: at most about 1.8e308"),
                    );
                    return None;
                }
            },
            Value::StringLit(s) => ValueSrc::Text(s.value.to_string()),
            Value::Object(o) => ValueSrc::Waveform(Box::new(self.waveform(o, path)?)),
            other => {
                self.wrong_type(
                    other,
                    path,
                    "a number, a string with a unit or an expression, or a waveform object",
                );
                return None;
            }
        };
        Some(Spanned { value, loc })
    }

    fn waveform(&mut self, o: &Object, path: &str) -> Option<Waveform> {
        let mut kind = None;
        let mut fields = Vec::new();
        let mut points = Vec::new();
        for p in self.props(o, path) {
            let key = p.name.as_str();
            let kpath = join(path, key);
            match key {
                "waveform" => kind = self.string(&p.value, &kpath),
                "points" => {
                    let Value::Array(a) = &p.value else {
                        self.wrong_type(&p.value, &kpath, "an array of [time, value] pairs");
                        continue;
                    };
                    for (i, e) in a.elements.iter().enumerate() {
                        let epath = format!("{kpath}[{i}]");
                        match e {
                            Value::Array(pair) if pair.elements.len() == 2 => {
                                let t = self.value_src(&pair.elements[0], &format!("{epath}[0]"));
                                let y = self.value_src(&pair.elements[1], &format!("{epath}[1]"));
                                if let (Some(t), Some(y)) = (t, y) {
                                    points.push((t, y));
                                }
                            }
                            other => self.wrong_type(other, &epath, "a pair [time, value]"),
                        }
                    }
                }
                _ => {
                    let name = Spanned {
                        value: key.to_string(),
                        loc: self.loc(kpath.clone(), key_range(p)),
                    };
                    if let Some(v) = self.value_src(&p.value, &kpath) {
                        fields.push((name, v));
                    }
                }
            }
        }
        match kind {
            Some(kind) => Some(Waveform {
                kind,
                fields,
                points,
            }),
            None => {
                self.err(
                    Diagnostic::error(
                        Code::MissingKey,
                        format!("the waveform object `{path}` has no `waveform` key"),
                    )
                    .at_loc(&self.loc(path, o.range.start..o.range.end))
                    .help(format!(
                        "name its shape: \"waveform\": one of {}",
                        list(crate::waveform::NAMES)
                    )),
                );
                None
            }
        }
    }

    fn model(&mut self, mut root: Value) -> Model {
        let mut m = Model::default();
        // The components' trees are taken out of the tree and each is freed once read: the
        // tree is about 17 times the file and the model about 13 times, and holding both whole
        // was the peak of reading a large network. (The first `components` is the one kept.)
        let mut owned_components = match &mut root {
            Value::Object(o) => o
                .properties
                .iter_mut()
                .find(|p| p.name.as_str() == "components")
                .and_then(|p| match &mut p.value {
                    Value::Array(a) => Some(std::mem::take(&mut a.elements)),
                    _ => None,
                }),
            _ => None,
        };
        let Some(o) = self.object(&root, "") else {
            return m;
        };
        for p in self.props(o, "") {
            let key = p.name.as_str();
            match key {
                "format" => m.format = self.string(&p.value, key),
                "name" => m.name = self.string(&p.value, key),
                "description" => m.description = self.string(&p.value, key),
                "parameters" => m.parameters = self.params_object(&p.value, key),
                "nodes" => m.nodes = self.nodes_object(&p.value, key),
                "components" => {
                    m.components = match owned_components.take() {
                        Some(elements) => self.component_list(elements, key),
                        None => self.components_array(&p.value, key),
                    }
                }
                "variants" => {
                    if let Some(vo) = self.object(&p.value, key) {
                        for q in self.props(vo, key) {
                            if let Some(v) = self.variant(q, key) {
                                m.variants.push(v);
                            }
                        }
                    }
                }
                "analyses" => match &p.value {
                    Value::Array(a) => {
                        for (i, e) in a.elements.iter().enumerate() {
                            if let Some(an) = self.analysis(e, &format!("analyses[{i}]")) {
                                m.analyses.push(an);
                            }
                        }
                    }
                    other => self.wrong_type(other, key, "an array of analyses"),
                },
                "layout" => {
                    if let Some(lo) = self.object(&p.value, key) {
                        for q in self.props(lo, key) {
                            let path = join(key, q.name.as_str());
                            match (q.name.as_str(), &q.value) {
                                ("order", Value::Array(a)) => {
                                    for (i, e) in a.elements.iter().enumerate() {
                                        if let Some(n) = self.string(e, &format!("{path}[{i}]")) {
                                            m.layout_order.push(n);
                                        }
                                    }
                                }
                                ("order", other) => {
                                    self.wrong_type(other, &path, "an array of node names")
                                }
                                _ => self.unknown_key(q, key, LAYOUT_KEYS, "layout"),
                            }
                        }
                    }
                }
                "definitions" => m.definitions = self.definitions(&p.value, key),
                "import" => m.imports = self.string_array(&p.value, key, "an array of file names"),
                _ => self.unknown_key(p, "", TOP_KEYS, "model"),
            }
        }
        match &m.format {
            None => self.err(
                Diagnostic::error(Code::MissingKey, "the model has no `format` key")
                    .at_loc(&self.loc("", o.range.start..o.range.start + 1))
                    .help(format!("add \"format\": \"{FORMAT}\" as the first key")),
            ),
            Some(f) if f.value != FORMAT => self.err(
                Diagnostic::error(
                    Code::BadFormatVersion,
                    format!("unsupported format `{}`", f.value),
                )
                .at_loc(&f.loc)
                .help(format!("this version of bondsim reads \"{FORMAT}\"")),
            ),
            _ => {}
        }
        if m.components.is_empty() && !o.properties.iter().any(|p| p.name.as_str() == "components")
        {
            self.err(
                Diagnostic::error(Code::MissingKey, "the model has no `components`")
                    .at_loc(&self.loc("", o.range.start..o.range.start + 1))
                    .help("add \"components\": [ { \"name\": ..., \"type\": ..., \"ports\": { ... } } ]"),
            );
        }
        m
    }

    fn key_name(&self, q: &ObjectProp, path: &str) -> Spanned<String> {
        Spanned {
            value: q.name.as_str().to_string(),
            loc: self.loc(join(path, q.name.as_str()), key_range(q)),
        }
    }

    fn nodes_object(&mut self, v: &Value, key: &str) -> Vec<NodeDecl> {
        let mut out = Vec::new();
        if let Some(no) = self.object(v, key) {
            for q in self.props(no, key) {
                let path = join(key, q.name.as_str());
                let name = self.key_name(q, key);
                if let Some(domain) = self.string(&q.value, &path) {
                    out.push(NodeDecl { name, domain });
                }
            }
        }
        out
    }

    fn components_array(&mut self, v: &Value, key: &str) -> Vec<ComponentDecl> {
        match v {
            Value::Array(a) => self.component_list(a.elements.iter(), key),
            other => {
                self.wrong_type(other, key, "an array of components");
                Vec::new()
            }
        }
    }

    /// The components of an array's elements, borrowed or owned (then each is dropped once read).
    fn component_list<'v, V: std::borrow::Borrow<Value<'v>>>(
        &mut self,
        elements: impl IntoIterator<Item = V, IntoIter: ExactSizeIterator>,
        key: &str,
    ) -> Vec<ComponentDecl> {
        let elements = elements.into_iter();
        // Reserved at once: a component declaration is large, and growing the list by doubling
        // copied 10^5 of them over and over.
        let mut out = Vec::with_capacity(elements.len());
        for (i, c) in elements.enumerate() {
            if let Some(c) = self.component(c.borrow(), &format!("{key}[{i}]")) {
                out.push(c);
            }
        }
        out
    }

    fn params_object(&mut self, v: &Value, path: &str) -> Vec<Param> {
        let mut out = Vec::new();
        if let Some(o) = self.object(v, path) {
            for q in self.props(o, path) {
                let ppath = join(path, q.name.as_str());
                let name = Spanned {
                    value: q.name.as_str().to_string(),
                    loc: self.loc(ppath.clone(), key_range(q)),
                };
                if let Some(value) = self.value_src(&q.value, &ppath) {
                    out.push(Param { name, value });
                }
            }
        }
        out
    }

    fn component(&mut self, v: &Value, path: &str) -> Option<ComponentDecl> {
        let o = self.object(v, path)?;
        let loc = self.loc(path, o.range.start..o.range.end);
        let mut name = None;
        let mut type_name = None;
        let mut ports = Vec::new();
        let mut ports_loc = None;
        let props = self.props(o, path);
        // Exact sizes: the declarations of a large network are most of its memory.
        let fixed = ["name", "type", "description", "ports"];
        let mut params = Vec::with_capacity(
            props
                .iter()
                .filter(|p| !fixed.contains(&p.name.as_str()))
                .count(),
        );
        let mut description = None;
        let mut unreadable = Vec::new();
        for p in props {
            let key = p.name.as_str();
            let kpath = join(path, key);
            match key {
                "name" => name = self.string(&p.value, &kpath),
                "type" => type_name = self.string(&p.value, &kpath),
                "description" => description = self.string(&p.value, &kpath),
                "ports" => {
                    if let Some(po) = self.object(&p.value, &kpath) {
                        ports_loc = Some(self.loc(kpath.clone(), po.range.start..po.range.end));
                        let port_props = self.props(po, &kpath);
                        ports.reserve_exact(port_props.len());
                        for q in port_props {
                            let qpath = join(&kpath, q.name.as_str());
                            let port = Spanned {
                                value: q.name.as_str().to_string(),
                                loc: self.loc(qpath.clone(), key_range(q)),
                            };
                            if let Some(node) = self.string(&q.value, &qpath) {
                                ports.push((port, node));
                            }
                        }
                    }
                }
                _ => {
                    let pname = Spanned {
                        value: key.to_string(),
                        loc: self.loc(kpath.clone(), key_range(p)),
                    };
                    match self.value_src(&p.value, &kpath) {
                        Some(value) => params.push(Param { name: pname, value }),
                        None => unreadable.push(key.to_string()),
                    }
                }
            }
        }
        let head = self.loc(path, o.range.start..o.range.start + 1);
        let missing = |what: &str, help: &str| {
            Diagnostic::error(Code::MissingKey, format!("`{path}` has no `{what}`"))
                .at_loc(&head)
                .help(help.to_string())
        };
        if name.is_none() && !o.properties.iter().any(|p| p.name.as_str() == "name") {
            self.err(missing("name", "every component needs a unique \"name\""));
        }
        if type_name.is_none() && !o.properties.iter().any(|p| p.name.as_str() == "type") {
            self.err(missing(
                "type",
                "give its kind, e.g. \"type\": \"resistor\" (see docs/components.md)",
            ));
        }
        if ports_loc.is_none() && !o.properties.iter().any(|p| p.name.as_str() == "ports") {
            self.err(missing(
                "ports",
                "connect its ports to nodes, e.g. \"ports\": { \"p\": \"a\", \"n\": \"ground\" }",
            ));
        }
        Some(ComponentDecl {
            name: name?,
            type_name: type_name?,
            ports,
            ports_loc,
            params,
            description,
            loc,
            unreadable,
            origin: None,
        })
    }

    fn variant(&mut self, q: &ObjectProp, path: &str) -> Option<Variant> {
        let vpath = join(path, q.name.as_str());
        let name = Spanned {
            value: q.name.as_str().to_string(),
            loc: self.loc(vpath.clone(), key_range(q)),
        };
        if name.value == BASE_VARIANT {
            self.err(
                Diagnostic::error(
                    Code::DuplicateName,
                    "a variant may not be called `base`: `base` names the unmodified model",
                )
                .at_loc(&name.loc)
                .help("give this variant another name; `base` already selects the model as written, everywhere a variant is named"),
            );
        }
        let o = self.object(&q.value, &vpath)?;
        let mut v = Variant {
            name,
            remove: Vec::new(),
            add: Vec::new(),
            set: Vec::new(),
            description: None,
        };
        for p in self.props(o, &vpath) {
            let key = p.name.as_str();
            let kpath = join(&vpath, key);
            match key {
                "remove" => match &p.value {
                    Value::Array(a) => {
                        for (i, e) in a.elements.iter().enumerate() {
                            if let Some(s) = self.string(e, &format!("{kpath}[{i}]")) {
                                v.remove.push(s);
                            }
                        }
                    }
                    other => self.wrong_type(other, &kpath, "an array of component names"),
                },
                "add" => match &p.value {
                    Value::Array(a) => {
                        for (i, e) in a.elements.iter().enumerate() {
                            if let Some(c) = self.component(e, &format!("{kpath}[{i}]")) {
                                v.add.push(c);
                            }
                        }
                    }
                    other => self.wrong_type(other, &kpath, "an array of components"),
                },
                "set" => v.set = self.params_object(&p.value, &kpath),
                "description" => v.description = self.string(&p.value, &kpath),
                _ => self.unknown_key(p, &vpath, VARIANT_KEYS, "variant"),
            }
        }
        Some(v)
    }

    fn analysis(&mut self, v: &Value, path: &str) -> Option<AnalysisDecl> {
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
        let allowed: &[&str] = kind
            .as_ref()
            .and_then(|k| ANALYSIS_TYPES.iter().find(|(t, _)| *t == k.value))
            .map(|(_, keys)| *keys)
            .unwrap_or(&[]);
        for p in props {
            let key = p.name.as_str();
            let kpath = join(path, key);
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
                _ if kind.is_some() && !allowed.is_empty() => {
                    let mut known = vec!["name", "type"];
                    known.extend_from_slice(allowed);
                    self.unknown_key(
                        p,
                        path,
                        &known,
                        &format!(
                            "{} analysis",
                            kind.as_ref().map(|k| k.value.as_str()).unwrap_or("")
                        ),
                    );
                }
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

    fn string_array(&mut self, v: &Value, path: &str, what: &str) -> Vec<Spanned<String>> {
        let mut out = Vec::new();
        match v {
            Value::Array(a) => {
                for (i, e) in a.elements.iter().enumerate() {
                    if let Some(s) = self.string(e, &format!("{path}[{i}]")) {
                        out.push(s);
                    }
                }
            }
            other => self.wrong_type(other, path, what),
        }
        out
    }
}

/// "`a`, `b`, `c`"
pub fn list(items: &[&str]) -> String {
    items
        .iter()
        .map(|s| format!("`{s}`"))
        .collect::<Vec<_>>()
        .join(", ")
}

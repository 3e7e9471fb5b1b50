//! Reading a model file's JSON tree into [`Model`]: the [`Reader`] and its primitives (objects,
//! keys, strings, values, waveforms), then the top level, nodes, components and variants.
//!
//! Contract: that of [`read`] (`mod.rs`): every item that could be read, located, and a
//! diagnostic for each mistake in the file's shape; never a panic.
//!
//! [`read`]: fn@read

use super::*;
use crate::diagnostics::{closest, did_you_mean, Code, Diagnostic, Report};
use jsonc_parser::ast::{Object, ObjectProp, Value};
use std::collections::BTreeSet;
use std::ops::Range;

/// Strict JSON with comments: what a model file and a library file are read as.
pub(super) fn parse_options() -> jsonc_parser::ParseOptions {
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
    pub(super) report: &'r mut Report,
    /// Set when reading an imported library: every location points into it.
    pub(super) file: Option<std::sync::Arc<crate::diagnostics::SourceFile>>,
}

pub(super) fn range(v: &Value) -> Range<usize> {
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

pub(super) fn key_range(p: &ObjectProp) -> Range<usize> {
    let r = jsonc_parser::common::Ranged::range(&p.name);
    r.start..r.end
}

pub(super) fn join(path: &str, key: &str) -> String {
    // By hand, not `format!`: a path is made for every key of every component, and the
    // formatting machinery made reading a 3000-mass chain's file 9 % of its whole run.
    let mut joined = String::with_capacity(path.len() + 1 + key.len());
    if !path.is_empty() {
        joined.push_str(path);
        joined.push('.');
    }
    joined.push_str(key);
    joined
}

/// `path[i]`, by hand as [`join`].
pub(super) fn index(path: &str, i: usize) -> String {
    let mut digits = [0u8; 20];
    let mut at = digits.len();
    let mut rest = i;
    loop {
        at -= 1;
        digits[at] = b'0' + (rest % 10) as u8;
        rest /= 10;
        if rest == 0 {
            break;
        }
    }
    let mut indexed = String::with_capacity(path.len() + 2 + digits.len() - at);
    indexed.push_str(path);
    indexed.push('[');
    indexed.extend(digits[at..].iter().map(|&d| d as char));
    indexed.push(']');
    indexed
}

impl Reader<'_> {
    pub(super) fn loc(&self, path: impl Into<String>, span: Range<usize>) -> Location {
        Location {
            path: path.into(),
            span,
            file: self.file.clone(),
        }
    }

    pub(super) fn err(&mut self, d: Diagnostic) {
        self.report.push(d);
    }

    pub(super) fn wrong_type(&mut self, v: &Value, path: &str, expected: &str) {
        self.err(
            Diagnostic::error(
                Code::WrongType,
                format!("`{path}` should be {expected}, found {}", type_name(v)),
            )
            .at_loc(&self.loc(path, range(v))),
        );
    }

    pub(super) fn object<'a, 'b>(
        &mut self,
        v: &'a Value<'b>,
        path: &str,
    ) -> Option<&'a Object<'b>> {
        match v {
            Value::Object(o) => Some(o),
            other => {
                self.wrong_type(other, path, "an object");
                None
            }
        }
    }

    /// The object's properties, with duplicate keys reported (the first one is kept).
    pub(super) fn props<'a, 'b>(
        &mut self,
        o: &'a Object<'b>,
        path: &str,
    ) -> Vec<&'a ObjectProp<'b>> {
        let mut seen: Vec<&'a ObjectProp<'b>> = Vec::with_capacity(o.properties.len());
        // A set of the names for a large object (a model's parameters can number thousands:
        // comparing each with all before it took 34 s for 10^5); a scan for the usual few.
        let large = o.properties.len() > 16;
        let mut names: BTreeSet<&str> = BTreeSet::new();
        for p in &o.properties {
            let name = p.name.as_str();
            let again = if large {
                !names.insert(name)
            } else {
                seen.iter().any(|q| q.name.as_str() == name)
            };
            if again {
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

    pub(super) fn unknown_key(&mut self, p: &ObjectProp, path: &str, known: &[&str], what: &str) {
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

    pub(super) fn string(&mut self, v: &Value, path: &str) -> Option<Spanned<String>> {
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

    pub(super) fn value_src(&mut self, v: &Value, path: &str) -> Option<Spanned<ValueSrc>> {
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
                        let epath = index(&kpath, i);
                        match e {
                            Value::Array(pair) if pair.elements.len() == 2 => {
                                let t = self.value_src(&pair.elements[0], &index(&epath, 0));
                                let y = self.value_src(&pair.elements[1], &index(&epath, 1));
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
        let props = self.props(o, "");
        for &p in &props {
            // As written: the paths of what is read under it.
            let key = p.name.as_str();
            // A misspelt key is reported, then read as the key it suggests when the model does
            // not give that one too: `"parameter": {...}` is one mistake, not also an unknown
            // name wherever a parameter is used.
            let meant = if TOP_KEYS.contains(&key) {
                key
            } else {
                self.unknown_key(p, "", TOP_KEYS, "model");
                // Only a block for a block (a list or an object): a stray scalar near a key
                // (`"notes"` near `nodes`) is the unknown key only; a scalar key misspelt is
                // missing once, as the misspelling (`Report::push`).
                let scalar = ["format", "name", "description"];
                match closest(key, TOP_KEYS.iter().copied()) {
                    Some(k)
                        if !scalar.contains(&k)
                            && is_block(&p.value)
                            && !props.iter().any(|q| q.name.as_str() == k) =>
                    {
                        k
                    }
                    _ => continue,
                }
            };
            match meant {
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
                            if let Some(an) = self.analysis(e, &index("analyses", i)) {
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
                                        if let Some(n) = self.string(e, &index(&path, i)) {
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
                // Reported above.
                _ => {}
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

    pub(super) fn key_name(&self, q: &ObjectProp, path: &str) -> Spanned<String> {
        Spanned {
            value: q.name.as_str().to_string(),
            loc: self.loc(join(path, q.name.as_str()), key_range(q)),
        }
    }

    pub(super) fn nodes_object(&mut self, v: &Value, key: &str) -> Vec<NodeDecl> {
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

    pub(super) fn components_array(&mut self, v: &Value, key: &str) -> Vec<ComponentDecl> {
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
            if let Some(c) = self.component(c.borrow(), &index(key, i)) {
                out.push(c);
            }
        }
        out
    }

    pub(super) fn params_object(&mut self, v: &Value, path: &str) -> Vec<Param> {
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
        // Only a component that lacks one of them can have it misspelt (a suggestion of a key
        // it has is no suggestion): the usual component asks for no edit distances at all.
        let lacks_a_fixed_key = ["name", "type", "ports"]
            .iter()
            .any(|k| !props.iter().any(|q| q.name.as_str() == *k));
        for &p in &props {
            let written = p.name.as_str();
            let kpath = join(path, written);
            // `name`, `type` or `ports` misspelt, when the component lacks it: reported, then
            // read as it, so that the component is not lost and what refers to it, or its
            // unconnected ports, are not reported as well. Only a string for a name or a type,
            // and an object of node names that is not a waveform for the ports.
            let misspelt = (lacks_a_fixed_key && !fixed.contains(&written))
                .then(|| closest(written, ["name", "type", "ports"]))
                .flatten()
                .filter(|k| !props.iter().any(|q| q.name.as_str() == *k))
                .filter(|k| match (*k, &p.value) {
                    ("ports", Value::Object(po)) => po.properties.iter().all(|q| {
                        q.name.as_str() != "waveform" && matches!(q.value, Value::StringLit(_))
                    }),
                    ("ports", _) => false,
                    (_, v) => matches!(v, Value::StringLit(_)),
                });
            if let Some(meant) = misspelt {
                self.err(
                    Diagnostic::error(
                        Code::UnknownKey,
                        format!("unknown key `{written}` in the component `{path}`"),
                    )
                    .at_loc(&self.loc(kpath.clone(), key_range(p)))
                    .help(format!(
                        "did you mean `{meant}`? (a component has `name`, `type`, `ports`, `description` and its kind's parameters)"
                    )),
                );
            }
            let key = misspelt.unwrap_or(written);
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
                            if let Some(s) = self.string(e, &index(&kpath, i)) {
                                v.remove.push(s);
                            }
                        }
                    }
                    other => self.wrong_type(other, &kpath, "an array of component names"),
                },
                "add" => match &p.value {
                    Value::Array(a) => {
                        for (i, e) in a.elements.iter().enumerate() {
                            if let Some(c) = self.component(e, &index(&kpath, i)) {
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

    pub(super) fn string_array(
        &mut self,
        v: &Value,
        path: &str,
        what: &str,
    ) -> Vec<Spanned<String>> {
        let mut out = Vec::new();
        match v {
            Value::Array(a) => {
                for (i, e) in a.elements.iter().enumerate() {
                    if let Some(s) = self.string(e, &index(path, i)) {
                        out.push(s);
                    }
                }
            }
            other => self.wrong_type(other, path, what),
        }
        out
    }
}

/// A list or an object: what a structured key takes.
pub(super) fn is_block(v: &Value) -> bool {
    matches!(v, Value::Array(_) | Value::Object(_))
}

#[cfg(test)]
mod tests {
    use super::{index, join};

    /// The paths made by hand are the ones `format!` made.
    #[test]
    fn paths_are_joined_and_indexed_as_format_would() {
        assert_eq!(join("", "components"), "components");
        assert_eq!(join("components[3]", "ports"), "components[3].ports");
        for i in [0, 7, 10, 99, 100, 12345, usize::MAX] {
            assert_eq!(index("components", i), format!("components[{i}]"));
        }
        assert_eq!(index("", 5), "[5]");
    }
}

//! User definitions: imported libraries, kinds given by equations, and subsystems flattened.
//!
//! Contract: [`import`] reads the `import`ed library files (relative to the model, at most
//! [`MAX_IMPORTS`] files of [`MAX_LIBRARY_BYTES`] each, cycles and repeats read once) and adds
//! their definitions to the model, every location pointing into the file it came from.
//! [`flatten`] checks every definition (names, port domains, units, every equation's names and
//! dimensions, as many equations as unknowns, no definition inside itself) and returns the model
//! with each subsystem instance replaced by its parts: `t1` of `tank` becomes `t1.l` and `t1.c`,
//! its internal nodes `t1.<node>`, its parameters substituted into its parts' values, and a kind
//! given by equations becomes a [`ComponentKind`] the rest of the pipeline treats as a built-in.
//! Parts arrive in the order the definition lists them, at the place of the instance among the
//! model's components (so a flattened model numbers its equations as the flat file would).
//! Settings of a part's parameter (`set` of `t1.L`, `--set t1.l.L=...`) are applied here.
//! Everything found is reported in the model's own terms; nothing here panics.

use crate::components::user::{Symbol, UserEquation, UserKind, UserPort};
use crate::components::{
    self, Absent, Accepts, Analogy, ComponentKind, DimSpec, Domain, Family, ParamDef, PortDef,
    PortDomain, VarDef,
};
use crate::diagnostics::{did_you_mean, Code, Diagnostic, Location, Report, SourceFile};
use crate::expr::{self, DimOf, Expr};
use crate::model::{
    self, ComponentDecl, DefQuantityDecl, DefinitionDecl, Model, NodeDecl, Param, Spanned, ValueSrc,
};
use crate::units::Dim;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// At most this many library files are read for one model (imports of imports included).
pub const MAX_IMPORTS: usize = 64;
/// A library file is at most this large.
pub const MAX_LIBRARY_BYTES: u64 = 16 << 20;
/// Subsystems nest at most this deep.
pub const MAX_NESTING: usize = 32;
/// A model flattens to at most this many components (counted before any is made: a few
/// nested definitions multiply, and each flattened part costs about a kilobyte until checked).
pub const MAX_FLAT_COMPONENTS: usize = 1_000_000;

/// Reads the model's imports (and theirs) from `dir`, the model's folder, and appends their
/// definitions to `model.definitions`.
pub fn import(model: &mut Model, dir: Option<&Path>, report: &mut Report) {
    let mut queue: Vec<(Spanned<String>, PathBuf)> = model
        .imports
        .iter()
        .map(|i| (i.clone(), dir.unwrap_or(Path::new(".")).to_path_buf()))
        .collect();
    let mut seen: BTreeSet<PathBuf> = BTreeSet::new();
    let mut files = 0;
    while !queue.is_empty() {
        let (name, base) = queue.remove(0);
        let path = base.join(&name.value);
        let key = std::fs::canonicalize(&path).unwrap_or_else(|_| path.clone());
        if !seen.insert(key) {
            continue;
        }
        files += 1;
        if files > MAX_IMPORTS {
            report.push(
                Diagnostic::error(
                    Code::ImportFailed,
                    format!("more than {MAX_IMPORTS} library files are imported"),
                )
                .at_loc(&name.loc)
                .help("merge some libraries: imports of imports count too"),
            );
            return;
        }
        let text = match read_library_text(&path) {
            Ok(t) => t,
            Err(why) => {
                report.push(
                    Diagnostic::error(
                        Code::ImportFailed,
                        format!("cannot import `{}`: {why}", name.value),
                    )
                    .at_loc(&name.loc)
                    .help("an import is a path relative to the file that imports it"),
                );
                continue;
            }
        };
        let shown = match dir {
            Some(d) => path
                .strip_prefix(d)
                .map(|p| p.display().to_string())
                .unwrap_or_else(|_| path.display().to_string()),
            None => path.display().to_string(),
        };
        let file = Arc::new(SourceFile { name: shown, text });
        let (defs, imports) = model::read_library(file, report);
        model.definitions.extend(defs);
        let here = path.parent().map(Path::to_path_buf).unwrap_or_default();
        queue.extend(imports.into_iter().map(|i| (i, here.clone())));
    }
}

fn read_library_text(path: &Path) -> Result<String, String> {
    use std::io::Read;
    let f = std::fs::File::open(path).map_err(|e| e.to_string())?;
    let meta = f.metadata().map_err(|e| e.to_string())?;
    if !meta.is_file() {
        return Err("it is not a regular file".into());
    }
    let mut bytes = Vec::new();
    f.take(MAX_LIBRARY_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| e.to_string())?;
    if bytes.len() as u64 > MAX_LIBRARY_BYTES {
        return Err(format!("it is larger than {} MiB", MAX_LIBRARY_BYTES >> 20));
    }
    String::from_utf8(bytes).map_err(|_| "it is not UTF-8 text".into())
}

/// The model with its definitions checked and its subsystems flattened, and the kinds given
/// by equations. None when a definition or an instance of one has an error (reported).
pub fn flatten(m: &Model, report: &mut Report) -> Option<(Model, Vec<&'static ComponentKind>)> {
    let errors = report.errors();
    let mut defs: BTreeMap<&str, &DefinitionDecl> = BTreeMap::new();
    for d in &m.definitions {
        let name = d.name.value.as_str();
        if let Some(first) = defs.get(name) {
            report.push(
                Diagnostic::error(Code::DuplicateName, format!("`{name}` is defined twice"))
                    .at_loc(&d.name.loc)
                    .with_note(format!(
                        "the first `{name}` is at {}",
                        where_is(&first.name.loc)
                    ))
                    .help("definition names must be unique across the model and its imports"),
            );
            continue;
        }
        if components::lookup(name).is_some() {
            report.push(
                Diagnostic::error(
                    Code::DuplicateName,
                    format!("`{name}` is a built-in component type"),
                )
                .at_loc(&d.name.loc)
                .help("give the definition a name of its own"),
            );
            continue;
        }
        if !valid_name(name) {
            report.push(
                Diagnostic::error(
                    Code::BadDefinition,
                    format!("`{name}` cannot be a definition name"),
                )
                .at_loc(&d.name.loc)
                .help("names start with a letter and use letters, digits and `_`"),
            );
            continue;
        }
        defs.insert(name, d);
    }
    let cyclic = cycles(&defs, report);
    let mut kinds: BTreeMap<String, &'static ComponentKind> = BTreeMap::new();
    for (name, d) in &defs {
        if !d.equations.is_empty() || d.components.is_empty() {
            if let Some(k) = equation_kind(d, report) {
                kinds.insert(name.to_string(), k);
            }
        }
    }
    if report.errors() > errors {
        return None;
    }
    // How many parts the model flattens to, before making any.
    let mut sizes: BTreeMap<&str, usize> = BTreeMap::new();
    fn size_of<'d>(
        name: &'d str,
        defs: &BTreeMap<&'d str, &'d DefinitionDecl>,
        sizes: &mut BTreeMap<&'d str, usize>,
        depth: usize,
    ) -> usize {
        if let Some(&s) = sizes.get(name) {
            return s;
        }
        let Some(d) = defs.get(name) else { return 1 };
        if depth > MAX_NESTING || d.components.is_empty() {
            return 1;
        }
        let mut total = usize::from(!d.equations.is_empty());
        for c in &d.components {
            total = total.saturating_add(size_of(&c.type_name.value, defs, sizes, depth + 1));
        }
        sizes.insert(name, total);
        total
    }
    let flat: usize = m.components.iter().fold(0usize, |acc, c| {
        if cyclic.contains(&c.type_name.value) {
            acc
        } else {
            acc.saturating_add(size_of(&c.type_name.value, &defs, &mut sizes, 0))
        }
    });
    if flat > MAX_FLAT_COMPONENTS {
        report.push(
            Diagnostic::error(
                Code::ValueTooLarge,
                format!("the model flattens to {flat} components: at most {MAX_FLAT_COMPONENTS} are allowed"),
            )
            .at("", 0..0)
            .help("subsystems multiply: check how many instances each definition holds"),
        );
        return None;
    }
    let mut f = Flattener {
        defs: &defs,
        kinds: &kinds,
        cyclic: &cyclic,
        report,
        components: Vec::with_capacity(m.components.len()),
        nodes: Vec::new(),
        overrides: m.overrides.iter().map(|o| (o, false)).collect(),
        too_many: false,
        removals: m.removals.iter().map(|r| (r, false)).collect(),
        port_domains: Vec::new(),
    };
    for c in &m.components {
        f.instance(c.clone(), 0);
    }
    let unused: Vec<&Param> = f
        .overrides
        .iter()
        .filter(|(_, used)| !used)
        .map(|(o, _)| *o)
        .collect();
    for o in unused {
        let (part, param) = o.name.value.rsplit_once('.').unwrap_or(("", &o.name.value));
        f.report.push(
            Diagnostic::error(
                Code::UnknownParameter,
                format!(
                    "`{}` sets parameter `{param}` of `{part}`, which has no such parameter or does not exist",
                    o.name.value
                ),
            )
            .at_loc(&o.name.loc)
            .help("a part's parameter is written `instance.parameter` (`t1.L`), or `instance.part.parameter` inside a subsystem"),
        );
    }
    let missing: Vec<&Spanned<String>> = f
        .removals
        .iter()
        .filter(|(_, used)| !used)
        .map(|(r, _)| *r)
        .collect();
    for r in missing {
        f.report.push(
            Diagnostic::error(
                Code::UnknownComponentRef,
                format!("`{}` is removed, but no subsystem has such a part", r.value),
            )
            .at_loc(&r.loc)
            .help("a part of a subsystem instance is written `instance.part` (`cutter.springs`)"),
        );
    }
    let components = std::mem::take(&mut f.components);
    let mut nodes = std::mem::take(&mut f.nodes);
    // A subsystem's port of a fixed domain fixes its node's domain: a declared node must agree,
    // an undeclared one is declared with it (after the model's own nodes).
    let mut synthesized: BTreeMap<String, (Domain, Location)> = BTreeMap::new();
    for (node, domain, loc) in std::mem::take(&mut f.port_domains) {
        let declared = m
            .nodes
            .iter()
            .chain(nodes.iter())
            .find(|n| n.name.value == node)
            .map(|n| (Domain::from_name(&n.domain.value), n.name.loc.clone()));
        let (other, other_loc) = match declared {
            Some((Some(d), l)) => (d, l),
            Some((None, _)) => continue,
            None => match synthesized.get(&node) {
                Some((d, l)) => (*d, l.clone()),
                None => {
                    synthesized.insert(node.clone(), (domain, loc));
                    continue;
                }
            },
        };
        if other != domain {
            f.report.push(
                Diagnostic::error(
                    Code::DomainConflict,
                    format!(
                        "node `{node}` is {} here, where a subsystem's {} port meets it",
                        other.name(),
                        domain.name()
                    ),
                )
                .at_loc(&loc)
                .with_note(format!("its domain comes from {}", where_is(&other_loc)))
                .help("connect the port to a node of its own domain"),
            );
        }
    }
    // Where a built-in part's port of a fixed domain meets the node too, the two must agree,
    // and validation infers the domain from that port; elsewhere the node is declared.
    let mut fixed_at: BTreeMap<&str, (Domain, &Location, String)> = BTreeMap::new();
    for c in &components {
        let kind = components::lookup(&c.type_name.value)
            .or_else(|| kinds.get(c.type_name.value.as_str()).copied());
        let Some(kind) = kind else { continue };
        for (port, node) in &c.ports {
            if let Some(PortDomain::Fixed(d)) = kind.port(&port.value).map(|p| p.domain) {
                if synthesized.contains_key(&node.value) {
                    fixed_at.entry(node.value.as_str()).or_insert((
                        d,
                        &node.loc,
                        format!("`{}.{}` ({})", c.name.value, port.value, kind.type_name),
                    ));
                }
            }
        }
    }
    let mut declared_nodes = Vec::new();
    for (node, (domain, loc)) in synthesized {
        match fixed_at.get(node.as_str()) {
            Some((d, at, who)) if *d != domain => f.report.push(
                Diagnostic::error(
                    Code::DomainConflict,
                    format!(
                        "node `{node}` mixes domains: a subsystem's {} port and {who}, which is {}",
                        domain.name(),
                        d.name()
                    ),
                )
                .at_loc(&loc)
                .with_note(format!("{who} is connected at {}", where_is(at)))
                .help("connect ports of one domain to a node; to couple domains use a transformer, gyrator, emf, dc_motor or scotch_yoke"),
            ),
            Some(_) => {}
            None => declared_nodes.push((node, domain, loc)),
        }
    }
    for (node, domain, loc) in declared_nodes {
        nodes.push(NodeDecl {
            name: Spanned {
                value: node,
                loc: loc.clone(),
            },
            domain: Spanned {
                value: domain.name().to_string(),
                loc,
            },
        });
    }
    if report.errors() > errors {
        return None;
    }
    let mut out = Model {
        format: m.format.clone(),
        name: m.name.clone(),
        description: m.description.clone(),
        parameters: m.parameters.clone(),
        nodes: m.nodes.clone(),
        components,
        variants: m.variants.clone(),
        analyses: m.analyses.clone(),
        layout_order: m.layout_order.clone(),
        definitions: Vec::new(),
        imports: Vec::new(),
        overrides: Vec::new(),
        removals: Vec::new(),
    };
    out.nodes.extend(nodes);
    Some((out, kinds.into_values().collect()))
}

fn where_is(loc: &Location) -> String {
    match &loc.file {
        Some(f) => format!("{} ({})", loc.path, f.name),
        None => loc.path.clone(),
    }
}

/// Definitions that contain themselves, through any chain of parts: reported once per cycle,
/// and returned so that their instances are not expanded.
fn cycles(defs: &BTreeMap<&str, &DefinitionDecl>, report: &mut Report) -> BTreeSet<String> {
    let names: Vec<&str> = defs.keys().copied().collect();
    let index: BTreeMap<&str, usize> = names.iter().enumerate().map(|(i, n)| (*n, i)).collect();
    let mut graph = petgraph::Graph::<usize, ()>::new();
    let ids: Vec<_> = (0..names.len()).map(|i| graph.add_node(i)).collect();
    for (i, n) in names.iter().enumerate() {
        for c in &defs[n].components {
            if let Some(&j) = index.get(c.type_name.value.as_str()) {
                graph.add_edge(ids[i], ids[j], ());
            }
        }
    }
    let mut out = BTreeSet::new();
    for scc in petgraph::algo::tarjan_scc(&graph) {
        let self_loop = scc.len() == 1 && graph.contains_edge(scc[0], scc[0]);
        if scc.len() > 1 || self_loop {
            let mut members: Vec<&str> = scc.iter().map(|&n| names[graph[n]]).collect();
            members.sort();
            let mut chain = members.clone();
            chain.push(members[0]);
            let first = defs[members[0]];
            let at = first
                .components
                .iter()
                .find(|c| members.contains(&c.type_name.value.as_str()))
                .map(|c| c.type_name.loc.clone())
                .unwrap_or_else(|| first.name.loc.clone());
            report.push(
                Diagnostic::error(
                    Code::DefinitionCycle,
                    format!(
                        "definitions that contain each other: {}",
                        chain
                            .iter()
                            .map(|n| format!("`{n}`"))
                            .collect::<Vec<_>>()
                            .join(" -> ")
                    ),
                )
                .at_loc(&at)
                .help(
                    "a subsystem cannot hold an instance of itself, directly or through its parts",
                ),
            );
            out.extend(members.into_iter().map(str::to_string));
        }
    }
    out
}

// ----- kinds given by equations -----

/// The across and through names of a port in each domain (`p.v`, `p.f`), besides the generic
/// `p.across` and `p.through` every domain has.
fn port_names(domain: Option<Domain>) -> (&'static str, &'static str) {
    match domain {
        Some(Domain::Electrical) => ("v", "i"),
        Some(Domain::Translational) => ("v", "f"),
        Some(Domain::Rotational) => ("w", "tau"),
        None => ("across", "through"),
    }
}

/// The dimension a unit text names (`N/m^3`, `1` or empty for a pure number).
fn unit_dim(unit: &Spanned<String>) -> Result<Dim, String> {
    let u = unit.value.trim();
    if u.is_empty() || u == "1" {
        return Ok(Dim::NONE);
    }
    match expr::parse(&format!("1 {u}")) {
        Ok(Expr::Num { dim: Some(d), .. }) => Ok(d),
        _ => Err(format!("`{u}` is not a unit bondsim knows")),
    }
}

/// An equation as messages quote it: whole when short, its first 80 characters otherwise.
fn short(text: &str) -> String {
    if text.chars().count() <= 80 {
        text.to_string()
    } else {
        format!("{}...", text.chars().take(80).collect::<String>())
    }
}

fn leak(s: impl Into<String>) -> &'static str {
    Box::leak(s.into().into_boxed_str())
}

/// Kinds already built in this process, by the definition's full text (locations included):
/// a program that checks the same model again (a sweep, the planned workbench) reuses them,
/// so the memory they hold is bounded by the distinct definitions seen, not by the checks.
static KINDS: Mutex<BTreeMap<String, &'static ComponentKind>> = Mutex::new(BTreeMap::new());

/// One `der(...)` found in an equation: its argument, as text in which inner `der`s are
/// already placeholders.
struct DerFound {
    inner: String,
}

/// `der` of `der` nests at most this deep (an equation of higher order is written with
/// variables for the intermediate derivatives, as the built-in kinds are).
const MAX_DER_ORDER: usize = 8;

/// Replaces every `der(...)` in `text` by a placeholder `_derK`, innermost first; returns the
/// new text and the arguments found, or a message.
fn extract_ders(text: &str, found: &mut Vec<DerFound>) -> Result<String, String> {
    extract_ders_at(text, found, 0)
}

fn extract_ders_at(text: &str, found: &mut Vec<DerFound>, order: usize) -> Result<String, String> {
    if order > MAX_DER_ORDER {
        return Err(format!(
            "`der` is nested more than {MAX_DER_ORDER} deep: give the intermediate derivatives variables of their own"
        ));
    }
    let bytes = text.as_bytes();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < bytes.len() {
        let starts_word = i == 0
            || !(bytes[i - 1].is_ascii_alphanumeric()
                || bytes[i - 1] == b'_'
                || bytes[i - 1] == b'.');
        if starts_word && text[i..].starts_with("der") {
            let mut j = i + 3;
            while j < bytes.len() && bytes[j] == b' ' {
                j += 1;
            }
            let word_ends = i + 3 >= bytes.len()
                || !(bytes[i + 3].is_ascii_alphanumeric() || bytes[i + 3] == b'_');
            if word_ends && j < bytes.len() && bytes[j] == b'(' {
                let mut depth = 0usize;
                let mut k = j;
                let mut close = None;
                while k < bytes.len() {
                    match bytes[k] {
                        b'(' => depth += 1,
                        b')' => {
                            depth -= 1;
                            if depth == 0 {
                                close = Some(k);
                                break;
                            }
                        }
                        _ => {}
                    }
                    k += 1;
                }
                let Some(close) = close else {
                    return Err("`der(` is not closed by `)`".into());
                };
                let inner = extract_ders_at(&text[j + 1..close], found, order + 1)?;
                if inner.trim().is_empty() {
                    return Err("`der()` needs an argument".into());
                }
                out.push_str(&format!("_der{}", found.len()));
                found.push(DerFound { inner });
                i = close + 1;
                continue;
            }
        }
        let ch = text[i..].chars().next().unwrap_or(' ');
        out.push(ch);
        i += ch.len_utf8();
    }
    Ok(out)
}

/// A condition `lhs op rhs` (`<`, `<=`, `>`, `>=`): the two sides' texts and the direction in
/// which `lhs - rhs` crosses zero when it becomes true (-1 falling, +1 rising).
fn split_condition(text: &str) -> Result<(&str, &str, i32), String> {
    let ops: Vec<(usize, &str)> = ["<=", ">=", "<", ">"]
        .iter()
        .flat_map(|op| text.match_indices(op))
        .collect();
    // `<=` also matches `<` at the same place: keep the longest match at each position.
    let mut at: Vec<(usize, &str)> = Vec::new();
    for (i, o) in ops {
        if !at.iter().any(|(j, p)| *j == i && p.len() >= o.len()) {
            at.retain(|(j, _)| *j != i);
            at.push((i, o));
        }
    }
    match at.as_slice() {
        [(i, op)] => {
            let (lhs, rhs) = (&text[..*i], &text[i + op.len()..]);
            if lhs.trim().is_empty() || rhs.trim().is_empty() {
                return Err(format!(
                    "`{text}` needs an expression on each side of `{op}`"
                ));
            }
            Ok((lhs, rhs, if op.starts_with('<') { -1 } else { 1 }))
        }
        [] => Err(format!(
            "`{text}` is not a condition: compare two expressions with `<`, `<=`, `>` or `>=`"
        )),
        _ => Err(format!(
            "`{text}` compares more than once: one `<`, `<=`, `>` or `>=` only"
        )),
    }
}

/// The position of the `)` closing the `(` at `open`, if any.
fn closing(text: &str, open: usize) -> Option<usize> {
    let mut depth = 0usize;
    for (k, b) in text.bytes().enumerate().skip(open) {
        match b {
            b'(' => depth += 1,
            b')' => {
                depth -= 1;
                if depth == 0 {
                    return Some(k);
                }
            }
            _ => {}
        }
    }
    None
}

/// Where the function call `name(` starts in `text` (as a whole word), from `from`.
fn find_call(text: &str, name: &str, from: usize) -> Option<(usize, usize)> {
    let bytes = text.as_bytes();
    let mut i = from;
    while let Some(k) = text[i..].find(name).map(|k| k + i) {
        let starts = k == 0
            || !(bytes[k - 1].is_ascii_alphanumeric()
                || bytes[k - 1] == b'_'
                || bytes[k - 1] == b'.');
        let mut j = k + name.len();
        let ends = j >= bytes.len() || !(bytes[j].is_ascii_alphanumeric() || bytes[j] == b'_');
        while j < bytes.len() && bytes[j] == b' ' {
            j += 1;
        }
        if starts && ends && j < bytes.len() && bytes[j] == b'(' {
            return Some((k, j));
        }
        i = k + name.len();
    }
    None
}

/// Splits a call's argument text at its top-level commas.
fn arguments(inner: &str) -> Vec<&str> {
    let mut out = Vec::new();
    let (mut depth, mut start) = (0usize, 0usize);
    for (k, b) in inner.bytes().enumerate() {
        match b {
            b'(' => depth += 1,
            b')' => depth = depth.saturating_sub(1),
            b',' if depth == 0 => {
                out.push(&inner[start..k]);
                start = k + 1;
            }
            _ => {}
        }
    }
    out.push(&inner[start..]);
    out
}

/// Rewrites every `if(condition, a, b)` as `b + step(lhs - rhs)*(a - b)` (the step of
/// `rhs - lhs` for `<`): the step function is locked to its branch between events, so the
/// condition's crossing is located as an event, exactly as for `abs` or `max`.
fn rewrite_ifs(text: &str) -> Result<String, String> {
    let mut out = text.to_string();
    let mut guard = 0;
    while let Some((k, open)) = find_call(&out, "if", 0) {
        guard += 1;
        if guard > 1000 {
            return Err("too many `if(...)`".into());
        }
        let close = closing(&out, open).ok_or("`if(` is not closed by `)`")?;
        let inner = rewrite_ifs(&out[open + 1..close])?;
        let args = arguments(&inner);
        let [cond, a, b] = args.as_slice() else {
            return Err(format!(
                "`if` takes three arguments, `if(condition, value if true, value if false)`, found {}",
                args.len()
            ));
        };
        let (lhs, rhs, direction) = split_condition(cond.trim())?;
        let gate = if direction > 0 {
            format!("step(({lhs}) - ({rhs}))")
        } else {
            format!("step(({rhs}) - ({lhs}))")
        };
        let new = format!("(({b}) + {gate}*(({a}) - ({b})))");
        out.replace_range(k..=close, &new);
    }
    Ok(out)
}

/// `pre(v)` is the value just before the event, which is what a reset's value reads anyway:
/// the call is dropped, its argument kept.
fn drop_pre(text: &str) -> Result<String, String> {
    let mut out = text.to_string();
    while let Some((k, open)) = find_call(&out, "pre", 0) {
        let close = closing(&out, open).ok_or("`pre(` is not closed by `)`")?;
        let inner = out[open + 1..close].to_string();
        out.replace_range(k..=close, &format!("({inner})"));
    }
    Ok(out)
}

/// An equation, condition or reset as written is read by the expression parser's rules: at most
/// [`expr::MAX_TEXT`] bytes, parentheses nested at most [`expr::MAX_DEPTH`] deep (checked before
/// `der`, `if` and `pre` are rewritten, which walk the nesting).
fn within_limits(text: &str) -> Result<(), (Code, String)> {
    if text.len() > expr::MAX_TEXT {
        return Err((
            Code::ValueTooLarge,
            format!(
                "is {} bytes long: at most {} are allowed",
                text.len(),
                expr::MAX_TEXT
            ),
        ));
    }
    let (mut depth, mut deepest) = (0usize, 0usize);
    for b in text.bytes() {
        match b {
            b'(' => {
                depth += 1;
                deepest = deepest.max(depth);
            }
            b')' => depth = depth.saturating_sub(1),
            _ => {}
        }
    }
    if deepest > expr::MAX_DEPTH {
        return Err((
            Code::ValueTooDeep,
            format!(
                "nests {deepest} parentheses deep: at most {} are allowed",
                expr::MAX_DEPTH
            ),
        ));
    }
    Ok(())
}

/// Builds (or finds) the kind of a definition given by equations; errors go to `report`.
fn equation_kind(d: &DefinitionDecl, report: &mut Report) -> Option<&'static ComponentKind> {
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

struct KindParts {
    ports: Vec<PortDef>,
    user_ports: Vec<UserPort>,
    params: Vec<ParamDef>,
    variables: Vec<VarDef>,
}

fn build_kind(d: &DefinitionDecl, report: &mut Report) -> Option<ComponentKind> {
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
            optional: p.optional.then_some(Absent::Ground),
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
                    .unwrap_or_else(|| p.name.value.clone()),
            ),
        )
        .accepts(Accepts::Time);
        def.default = default;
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
            let help = match did_you_mean(s, symbol_names.iter().copied()) {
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
                        .help(
                            match did_you_mean(s, symbol_names.iter().copied()) {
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
                            },
                        ),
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
    let user = UserKind {
        definition: leak(dname),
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
    };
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

fn quantity_dim(v: &DefQuantityDecl, dname: &str, report: &mut Report) -> Option<Dim> {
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

/// Whether an equation's text mentions port `port` (`p.v`, `p.i`, `p.through`...).
fn expr_mentions_port(text: &str, port: &str) -> bool {
    let prefix = format!("{port}.");
    let bytes = text.as_bytes();
    text.match_indices(&prefix).any(|(i, _)| {
        i == 0
            || !(bytes[i - 1].is_ascii_alphanumeric()
                || bytes[i - 1] == b'_'
                || bytes[i - 1] == b'.')
    })
}

fn valid_name(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_alphabetic())
        && chars.all(|c| c.is_alphanumeric() || c == '_')
}

// ----- flattening -----

struct Flattener<'a, 'r> {
    defs: &'a BTreeMap<&'a str, &'a DefinitionDecl>,
    kinds: &'a BTreeMap<String, &'static ComponentKind>,
    cyclic: &'a BTreeSet<String>,
    report: &'r mut Report,
    components: Vec<ComponentDecl>,
    nodes: Vec<NodeDecl>,
    overrides: Vec<(&'a Param, bool)>,
    too_many: bool,
    /// Parts to leave out (`cutter.springs`), and whether each was found.
    removals: Vec<(&'a Spanned<String>, bool)>,
    /// (node, domain, where): a subsystem's port of a fixed domain, connected to `node`.
    port_domains: Vec<(String, Domain, Location)>,
}

/// The text of a value, to be substituted into an expression.
fn value_as_text(v: &ValueSrc) -> Option<String> {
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
    fn instance(&mut self, mut c: ComponentDecl, depth: usize) {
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
            if p.optional {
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

/// The names an expression's text reads (empty when it cannot be read).
fn names_in(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let _ = expr::rename(text, |n| {
        out.push(n.to_string());
        None
    });
    out
}

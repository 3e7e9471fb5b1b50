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
//!
//! `mod.rs` imports, checks the set of definitions (names, cycles, size) and drives the
//! flattening; `kinds.rs` turns a definition's equations into a kind; `flatten.rs` expands
//! subsystem instances; `text.rs` reads equation, condition and reset texts.

use crate::components::user::{Symbol, UserEquation, UserKind, UserPort};
use crate::components::{
    self, Absent, Accepts, Analogy, ComponentKind, DimSpec, Domain, Family, ParamDef, PortDef,
    PortDomain, VarDef,
};
use crate::diagnostics::{closest, did_you_mean, Code, Diagnostic, Location, Report, SourceFile};
use crate::expr::{self, DimOf, Expr};
use crate::model::{
    self, ComponentDecl, DefQuantityDecl, DefinitionDecl, Model, NodeDecl, Param, Spanned, ValueSrc,
};
use crate::units::Dim;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

mod flatten;
mod kinds;
pub mod shipped;
mod text;

use flatten::Flattener;
use kinds::equation_kind;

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
        bounded: Vec::new(),
    };
    for c in &m.components {
        f.instance(c.clone(), 0);
    }
    // A part of a component whose type is unknown (reported when it is validated): what sets
    // or removes its parts is not reported as well.
    let of_unknown_type = |path: &str| {
        let instance = path.split('.').next().unwrap_or("");
        m.components.iter().any(|c| {
            c.name.value == instance
                && !defs.contains_key(c.type_name.value.as_str())
                && crate::components::lookup(&c.type_name.value).is_none()
        })
    };
    let unused: Vec<&Param> = f
        .overrides
        .iter()
        .filter(|(o, used)| !used && !of_unknown_type(&o.name.value))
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
        .filter(|(r, used)| !used && !of_unknown_type(&r.value))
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
    let bounded = std::mem::take(&mut f.bounded);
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
        bounded,
        replaced: m.replaced.clone(),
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

pub(super) fn leak(s: impl Into<String>) -> &'static str {
    Box::leak(s.into().into_boxed_str())
}

pub(super) fn valid_name(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_alphabetic())
        && chars.all(|c| c.is_alphanumeric() || c == '_')
}

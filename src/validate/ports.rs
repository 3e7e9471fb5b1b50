//! Nodes and ports: declared nodes, component names and kinds, every required port connected
//! (optional ones tied to ground), each node's domain (declared, fixed by a port, shared across
//! a group, or electrical by default; conflicts named with every port), and `layout.order`.

use super::{
    suggest, valid_name, DomainSource, Node, NodeRef, Pending, PortConn, RawNode, Validator, GROUND,
};
use crate::components::{self, Absent, Domain, PortDomain};
use crate::diagnostics::{did_you_mean, Code, Diagnostic, Location};
use crate::model::{list, Model};
use std::collections::BTreeMap;

impl Validator<'_> {
    /// `layout.order`: every name must be a node (ground is where the drawing ends, not a
    /// place to start from).
    pub(super) fn layout_order(&mut self, m: &Model, nodes: &[Node]) -> Vec<usize> {
        let names: Vec<&str> = nodes.iter().map(|n| n.name.as_str()).collect();
        let mut out = Vec::new();
        for entry in &m.layout_order {
            match names.iter().position(|n| *n == entry.value) {
                Some(i) if !out.contains(&i) => out.push(i),
                Some(_) => {}
                None => {
                    let d = Diagnostic::error(
                        Code::UnknownLayoutNode,
                        format!(
                            "`layout.order` names `{}`, which is not a node of the model",
                            entry.value
                        ),
                    )
                    .at(entry.loc.path.clone(), entry.loc.span.clone())
                    .help(suggest(&entry.value, &names, "its nodes"));
                    self.push(d);
                }
            }
        }
        out
    }

    pub(super) fn declared_nodes(&mut self, m: &Model) -> (Vec<RawNode>, BTreeMap<String, usize>) {
        let mut nodes: Vec<RawNode> = Vec::new();
        let mut index = BTreeMap::new();
        for n in &m.nodes {
            if n.name.value == GROUND {
                self.push(
                    Diagnostic::error(
                        Code::DuplicateName,
                        "`ground` is the reference of every domain and cannot be declared",
                    )
                    .at_loc(&n.name.loc)
                    .help("remove this entry"),
                );
                continue;
            }
            if index.contains_key(&n.name.value) {
                self.push(
                    Diagnostic::error(
                        Code::DuplicateName,
                        format!("node `{}` is declared twice", n.name.value),
                    )
                    .at_loc(&n.name.loc),
                );
                continue;
            }
            let domain = Domain::from_name(&n.domain.value);
            if domain.is_none() {
                let names: Vec<&str> = Domain::ALL.iter().map(|d| d.name()).collect();
                let mut d = Diagnostic::error(
                    Code::UnknownDomain,
                    format!(
                        "unknown domain `{}` for node `{}`",
                        n.domain.value, n.name.value
                    ),
                )
                .at_loc(&n.domain.loc);
                d = d.help(match did_you_mean(&n.domain.value, names.iter().copied()) {
                    Some(h) => format!("{h} (domains: {})", list(&names)),
                    None => format!("domains: {}", list(&names)),
                });
                self.push(d);
            }
            index.insert(n.name.value.clone(), nodes.len());
            nodes.push((n.name.value.clone(), domain, n.name.loc.clone(), true));
        }
        (nodes, index)
    }

    pub(super) fn components<'m>(
        &mut self,
        m: &'m Model,
        node_index: &BTreeMap<String, usize>,
    ) -> (Vec<Pending<'m>>, Vec<RawNode>) {
        let mut nodes: Vec<RawNode> = Vec::new();
        let _ = &mut nodes;
        let mut index = node_index.clone();
        let mut extra_nodes: Vec<RawNode> = Vec::new();
        let mut out = Vec::with_capacity(m.components.len());
        let mut names: BTreeMap<&str, &Location> = BTreeMap::new();
        for c in &m.components {
            let name = c.name.value.as_str();
            if let Some(first) = names.get(name) {
                let (line_note, _) = (format!("the first `{name}` is at {}", first.path), ());
                self.push(
                    Diagnostic::error(
                        Code::DuplicateName,
                        format!("two components are named `{name}`"),
                    )
                    .at_loc(&c.name.loc)
                    .with_note(line_note)
                    .help("component names must be unique: rename one"),
                );
                continue;
            }
            names.insert(name, &c.name.loc);
            // A subsystem's parts are named after their instance (`t1.l`).
            let name_ok = match c.origin {
                Some(_) => name.split('.').all(valid_name),
                None => valid_name(name),
            };
            if !name_ok {
                self.push(
                    Diagnostic::error(Code::BadExpression, format!("`{name}` cannot be a component name"))
                        .at_loc(&c.name.loc)
                        .help("names start with a letter and use letters, digits and `_` (they appear in references like `name.v`)"),
                );
            }
            let user = self
                .user_kinds
                .iter()
                .copied()
                .find(|k| k.type_name == c.type_name.value);
            let Some(kind) = user.or_else(|| components::lookup(&c.type_name.value)) else {
                self.failed_components.insert(name.to_string());
                let shipped = crate::definitions::shipped::names();
                let mut types: Vec<&str> = components::REGISTRY
                    .iter()
                    .chain(self.user_kinds.iter())
                    .map(|k| k.type_name)
                    .collect();
                for n in &shipped {
                    if !types.contains(&n.as_str()) {
                        types.push(n);
                    }
                }
                let mut d = Diagnostic::error(
                    Code::UnknownType,
                    format!(
                        "unknown component type `{}` for `{name}`",
                        c.type_name.value
                    ),
                )
                .at_loc(&c.type_name.loc);
                d = d.help(
                    match did_you_mean(&c.type_name.value, types.iter().copied()) {
                        Some(h) => h,
                        None => {
                            // Grouped as docs/components.md lists them.
                            let built_in: Vec<&str> =
                                components::REGISTRY.iter().map(|k| k.type_name).collect();
                            let own: Vec<&str> = self
                                .user_kinds
                                .iter()
                                .map(|k| k.type_name)
                                .filter(|t| !shipped.iter().any(|s| s == t))
                                .collect();
                            let mut text = format!(
                                "built-in kinds: {}; shipped definitions: {}",
                                built_in.join(" "),
                                shipped.join(" ")
                            );
                            if !own.is_empty() {
                                text.push_str(&format!(
                                    "; this model's definitions: {}",
                                    own.join(" ")
                                ));
                            }
                            text + " (docs/components.md)"
                        }
                    },
                );
                self.push(d);
                continue;
            };
            // Exactly sized: a list grown by pushing holds 4, and a network's ports are many.
            let mut ports = Vec::with_capacity(kind.ports.len());
            // A port written under a wrong name: the port it meant is then unconnected, one
            // mistake, reported once (as the wrong name, which suggests the right one).
            let mut misnamed = false;
            for (port, node) in &c.ports {
                let Some(def) = kind.port(&port.value) else {
                    let pnames: Vec<&str> = kind.ports.iter().map(|p| p.name).collect();
                    let mut d = Diagnostic::error(
                        Code::UnknownPort,
                        format!("`{name}` ({}) has no port `{}`", kind.type_name, port.value),
                    )
                    .at_loc(&port.loc);
                    d = d.help(match did_you_mean(&port.value, pnames.iter().copied()) {
                        Some(h) => format!("{h} ({} ports: {})", kind.type_name, list(&pnames)),
                        None => format!("{} ports: {}", kind.type_name, list(&pnames)),
                    });
                    self.push(d);
                    misnamed = true;
                    continue;
                };
                let node_ref = if node.value == GROUND {
                    NodeRef::Ground
                } else {
                    let node_ok = match c.origin {
                        Some(_) => node.value.split('.').all(valid_name),
                        None => valid_name(&node.value),
                    };
                    if !node_ok {
                        self.push(
                            Diagnostic::error(
                                Code::BadExpression,
                                format!("`{}` cannot be a node name", node.value),
                            )
                            .at_loc(&node.loc)
                            .help("node names start with a letter and use letters, digits and `_`"),
                        );
                    }
                    let next = node_index.len() + extra_nodes.len();
                    let i = *index.entry(node.value.clone()).or_insert_with(|| {
                        extra_nodes.push((node.value.clone(), None, node.loc.clone(), false));
                        next
                    });
                    NodeRef::Node(i)
                };
                ports.push(PortConn {
                    port: def.name,
                    node: node_ref,
                    loc: Some(node.loc.clone()),
                });
            }
            for def in kind.ports {
                if ports.iter().any(|p| p.port == def.name) {
                    continue;
                }
                match def.optional {
                    Some(Absent::Ground) => ports.push(PortConn {
                        port: def.name,
                        node: NodeRef::Ground,
                        loc: None,
                    }),
                    Some(Absent::Unconnected) => {}
                    Some(Absent::Free) => {
                        // Named after the port it serves, which tells the network stage that
                        // its open end is meant.
                        let own = [name, ".", def.name].concat();
                        let next = node_index.len() + extra_nodes.len();
                        let i = *index.entry(own.clone()).or_insert_with(|| {
                            extra_nodes.push((own, None, c.loc.clone(), false));
                            next
                        });
                        ports.push(PortConn {
                            port: def.name,
                            node: NodeRef::Node(i),
                            loc: None,
                        });
                    }
                    None if misnamed => {}
                    None => {
                        let loc = c.ports_loc.clone().unwrap_or_else(|| c.loc.clone());
                        self.push(
                            Diagnostic::error(
                                Code::MissingPort,
                                format!(
                                    "port `{}` of `{name}` ({}) is not connected",
                                    def.name, kind.type_name
                                ),
                            )
                            .at_loc(&loc)
                            .help(format!(
                                "add \"{}\": \"<node>\" to its `ports` ({})",
                                def.name, def.doc
                            )),
                        );
                    }
                }
            }
            // Keep the kind's port order, whatever the file's order.
            ports.sort_by_key(|p| kind.ports.iter().position(|d| d.name == p.port));
            ports.shrink_to_fit();
            let groups = kind
                .ports
                .iter()
                .filter_map(|p| {
                    if let PortDomain::Group(g) = p.domain {
                        Some(g as usize + 1)
                    } else {
                        None
                    }
                })
                .max()
                .unwrap_or(0);
            out.push(Pending {
                decl: c,
                kind,
                ports,
                group_domains: vec![None; groups],
            });
        }
        (out, extra_nodes)
    }

    /// Every node's domain: declared, fixed by a port, shared across a generic component's group,
    /// or electrical by default. Conflicts are reported with every port involved.
    pub(super) fn infer_domains(
        &mut self,
        _m: &Model,
        declared: Vec<RawNode>,
        comps: &mut (Vec<Pending>, Vec<RawNode>),
    ) -> Vec<Node> {
        let (pending, extra) = comps;
        let mut all: Vec<RawNode> = declared;
        all.append(extra);
        let n = all.len();
        // Union-find over nodes joined by a generic group (a capacitor's p and n share a domain).
        let mut uf = petgraph::unionfind::UnionFind::<usize>::new(n);
        for c in pending.iter() {
            let mut first_in_group: BTreeMap<u8, usize> = BTreeMap::new();
            for pc in &c.ports {
                if let (PortDomain::Group(g), NodeRef::Node(i)) = (
                    c.kind
                        .port(pc.port)
                        .map(|d| d.domain)
                        .unwrap_or(PortDomain::Group(0)),
                    pc.node,
                ) {
                    match first_in_group.get(&g) {
                        Some(&j) => {
                            uf.union(i, j);
                        }
                        None => {
                            first_in_group.insert(g, i);
                        }
                    }
                }
            }
        }
        // What fixes each class's domain: declarations and fixed-domain ports, in file order.
        let mut evidence: BTreeMap<usize, Vec<(Domain, String, Option<Location>)>> =
            BTreeMap::new();
        for (i, node) in all.iter().enumerate() {
            if let (true, Some(d)) = (node.3, node.1) {
                evidence.entry(uf.find(i)).or_default().push((
                    d,
                    format!("`nodes` declares `{}` {}", node.0, d.name()),
                    Some(node.2.clone()),
                ));
            }
        }
        for c in pending.iter() {
            for pc in &c.ports {
                if let (Some(PortDomain::Fixed(d)), NodeRef::Node(i)) =
                    (c.kind.port(pc.port).map(|d| d.domain), pc.node)
                {
                    evidence.entry(uf.find(i)).or_default().push((
                        d,
                        format!(
                            "`{}.{}` ({}) is {} at node `{}`",
                            c.decl.name.value,
                            pc.port,
                            c.kind.type_name,
                            d.name(),
                            all[i].0
                        ),
                        pc.loc.clone(),
                    ));
                }
            }
        }
        let mut class_domain: BTreeMap<usize, (Domain, DomainSource)> = BTreeMap::new();
        for (class, ev) in &evidence {
            let first = ev[0].0;
            if let Some(conflict) = ev.iter().find(|e| e.0 != first) {
                let members: Vec<&str> = (0..n)
                    .filter(|&i| uf.find(i) == *class)
                    .map(|i| all[i].0.as_str())
                    .collect();
                let mut d = Diagnostic::error(
                    Code::DomainConflict,
                    format!(
                        "node{} {} mix{} domains: {} and {}",
                        if members.len() > 1 { "s" } else { "" },
                        list(&members),
                        if members.len() > 1 { "" } else { "es" },
                        first.name(),
                        conflict.0.name()
                    ),
                );
                if let Some(loc) = &conflict.2 {
                    d = d.at_loc(loc);
                }
                for e in ev {
                    d = d.with_note(e.1.clone());
                }
                d = d.help("connect ports of one domain to a node; to couple domains use a transformer, gyrator, emf, dc_motor or scotch_yoke");
                self.push(d);
            }
            let source = if ev.iter().any(|e| e.1.starts_with("`nodes`")) {
                DomainSource::Declared
            } else {
                DomainSource::Port
            };
            class_domain.insert(*class, (first, source));
        }
        let nodes: Vec<Node> = all
            .into_iter()
            .enumerate()
            .map(|(i, (name, _, loc, _))| {
                let (domain, domain_source) = class_domain
                    .get(&uf.find(i))
                    .copied()
                    .unwrap_or((Domain::Electrical, DomainSource::Default));
                Node {
                    name,
                    domain,
                    domain_source,
                    loc,
                }
            })
            .collect();
        for c in pending.iter_mut() {
            for pc in &c.ports {
                if let (Some(PortDomain::Group(g)), NodeRef::Node(i)) =
                    (c.kind.port(pc.port).map(|d| d.domain), pc.node)
                {
                    c.group_domains[g as usize] = Some(nodes[i].domain);
                }
            }
            // A group with every port on ground takes the domain of the component's other group,
            // or electrical: it carries no flow, so its domain changes nothing.
            for g in 0..c.group_domains.len() {
                if c.group_domains[g].is_none() {
                    c.group_domains[g] = Some(Domain::Electrical);
                }
            }
            // The built-in generic kinds treat across times through as a power, which it is
            // not on a thermal pseudo-bond; the thermal kinds are definitions of their own.
            if c.kind.user.is_none() && c.group_domains.contains(&Some(Domain::Thermal)) {
                let d = Diagnostic::error(
                    Code::DomainConflict,
                    format!(
                        "`{}` ({}) is connected to thermal nodes, where it does not apply",
                        c.decl.name.value, c.kind.type_name
                    ),
                )
                .at_loc(&c.decl.name.loc)
                .with_note("across times through is a power for the generic kinds; on a thermal node it is temperature times heat flow")
                .help("in a thermal network use `heat_capacitor`, `thermal_conductor`, `thermal_resistor`, `convection`, `fixed_temperature` or `heat_flow_source`");
                self.push(d);
            }
        }
        nodes
    }
}

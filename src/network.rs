//! The network: nodes and component branches as a petgraph graph, and the topology checks.
//!
//! Contract: [`Network::build`] makes one graph vertex per node plus one for `ground`, and one
//! edge per branch: a `p`/`n` (or `p1`/`n1`, `p2`/`n2`) terminal pair, or a lone port such as a
//! mass's `p` or a motor's `shaft`, which is measured against the frame (`ground`). [`check`]
//! reports, in the model's terms: parts with no reference, loops of across sources, cut-sets of
//! through sources (errors); capacitors between two moving mechanical nodes, nodes touched by one
//! port, declared nodes no port uses (warnings). It does not look at equations or values.
//! `build` reads the netlist that validation gathered, not the components; `check` reads the
//! graph and the counts `build` made, and a component only to name it in a message.

use crate::components::{ComponentKind, Domain};
use crate::diagnostics::{Code, Diagnostic, Report};
use crate::model::list;
use crate::validate::{Checked, NodeRef};
use petgraph::graph::{NodeIndex, UnGraph};
use petgraph::unionfind::UnionFind;

/// A branch: a component's connection between two vertices, with the component's kind, so that
/// the checks read neither the component nor its ports again: at 10^5 masses each pass over the
/// components was a cache miss per component.
#[derive(Clone, Debug)]
pub struct Branch {
    pub component: usize,
    pub kind: &'static ComponentKind,
}

pub struct Network {
    /// Vertex `i` is node `i`; the last vertex is ground.
    pub graph: UnGraph<NodeRef, Branch>,
    /// Per node: how many ports touch it, and the component of the first of them (8 bytes a
    /// node; the port is found again when a warning names it).
    ports_on: Vec<(u32, u32)>,
    /// Per vertex: whether a branch ends on it.
    has_branch: Vec<bool>,
    /// Capacitors between two moving mechanical nodes, in component order.
    moving_capacitors: Vec<(usize, Domain, usize, usize)>,
}

impl Network {
    /// One pass over the netlist ([`Checked::netlist`]) gathers everything [`check`] reads; the
    /// components themselves are not read (except a capacitor's domain, when both its ends are
    /// on nodes).
    pub fn build(m: &Checked) -> Network {
        let mut graph =
            UnGraph::<NodeRef, Branch>::with_capacity(m.nodes.len() + 1, m.netlist.len());
        for i in 0..m.nodes.len() {
            graph.add_node(NodeRef::Node(i));
        }
        graph.add_node(NodeRef::Ground);
        let mut ports_on = vec![(0u32, u32::MAX); m.nodes.len()];
        let mut has_branch = vec![false; m.nodes.len() + 1];
        let mut moving_capacitors = Vec::new();
        for ends in m.netlist.chunk_by(|a, b| a.component == b.component) {
            let (ci, kind) = (ends[0].component as usize, ends[0].kind);
            let node_of = |port: &str| ends.iter().find(|e| e.port == port).map(|e| e.node);
            for end in ends {
                if let NodeRef::Node(i) = end.node {
                    let t = &mut ports_on[i];
                    if t.0 == 0 {
                        t.1 = end.component;
                    }
                    t.0 = t.0.saturating_add(1);
                }
                let name = end.port;
                // Port names compared by their suffix, not formatted: a large network has
                // hundreds of thousands of ports.
                let is = |d: &str, end: char, suffix: &str| d.strip_prefix(end) == Some(suffix);
                if let Some(suffix) = name.strip_prefix('n') {
                    if kind.ports.iter().any(|d| is(d.name, 'p', suffix)) {
                        continue; // the p end adds this branch
                    }
                }
                let partner = name
                    .strip_prefix('p')
                    .and_then(|s| kind.ports.iter().find(|d| is(d.name, 'n', s)));
                let other = match partner {
                    Some(d) => node_of(d.name).unwrap_or(NodeRef::Ground),
                    None => NodeRef::Ground,
                };
                let (a, b) = (vertex(m, end.node), vertex(m, other));
                has_branch[a.index()] = true;
                has_branch[b.index()] = true;
                graph.add_edge(
                    a,
                    b,
                    Branch {
                        component: ci,
                        kind,
                    },
                );
            }
            if kind.type_name == "capacitor" {
                // The nodes first: a mass's `n` is on ground, and the domain is not looked up.
                if let (Some(NodeRef::Node(a)), Some(NodeRef::Node(b))) =
                    (node_of("p"), node_of("n"))
                {
                    if let Some(d @ (Domain::Translational | Domain::Rotational)) =
                        m.components[ci].port_domain("p")
                    {
                        moving_capacitors.push((ci, d, a, b));
                    }
                }
            }
        }
        Network {
            graph,
            ports_on,
            has_branch,
            moving_capacitors,
        }
    }

    pub fn ground(&self) -> NodeIndex {
        NodeIndex::new(self.graph.node_count() - 1)
    }
}

fn vertex(m: &Checked, n: NodeRef) -> NodeIndex {
    match n {
        NodeRef::Node(i) => NodeIndex::new(i),
        NodeRef::Ground => NodeIndex::new(m.nodes.len()),
    }
}

/// Runs every topology check; findings go to `report`.
pub fn check(m: &Checked, net: &Network, declared_nodes: &[String], report: &mut Report) {
    let g = &net.graph;
    let n = g.node_count();
    let ground = net.ground().index();
    let vname = |v: usize| {
        if v == ground {
            "ground".to_string()
        } else {
            m.nodes[v].name.clone()
        }
    };

    // Parts with no reference.
    let mut uf = UnionFind::<usize>::new(n);
    for e in g.edge_indices() {
        let (a, b) = g.edge_endpoints(e).unwrap();
        uf.union(a.index(), b.index());
    }
    // In the order of their first node; found by their root, so that many floating parts
    // cost no more than one.
    let mut islands: Vec<Vec<usize>> = Vec::new();
    let mut island_of_root: std::collections::BTreeMap<usize, usize> = Default::default();
    let ground_root = uf.find(ground);
    for v in 0..n {
        // A node no component touches is reported once, as unused (W303).
        if !net.has_branch[v] {
            continue;
        }
        let root = uf.find(v);
        if root != ground_root {
            let next = islands.len();
            let i = *island_of_root.entry(root).or_insert(next);
            if i == next {
                islands.push(Vec::new());
            }
            islands[i].push(v);
        }
    }
    for isl in islands {
        let names: Vec<String> = isl.iter().map(|&v| vname(v)).collect();
        let comps: Vec<&str> = comps_touching(m, g, &isl);
        let domain = m.nodes[isl[0]].domain;
        let first = &m.nodes[isl[0]];
        let nodes_list = list(&names.iter().map(String::as_str).collect::<Vec<_>>());
        let msg = if comps.is_empty() {
            format!(
                "node{} {nodes_list} {} connected to no component",
                plural(names.len()),
                if names.len() > 1 { "are" } else { "is" }
            )
        } else {
            format!(
                "{} {nodes_list} float{}: nothing ties {} to {} (through {})",
                if names.len() > 1 { "nodes" } else { "node" },
                if names.len() > 1 { "" } else { "s" },
                if names.len() > 1 { "them" } else { "it" },
                domain.reference(),
                list(&comps)
            )
        };
        let help = match domain {
            Domain::Electrical => "connect one of these nodes to `ground`, or give it a path to ground through a component".to_string(),
            Domain::Translational => "tie the part to the inertial frame: a `mass` on one of its nodes, or a spring or damper to `ground`".to_string(),
            Domain::Rotational => "tie the part to the housing: an `inertia` on one of its nodes, or a spring or damper to `ground`".to_string(),
            Domain::Thermal => "give the part a temperature: a `heat_capacitor` on one of its nodes, or a `fixed_temperature`, or a conductor to one".to_string(),
        };
        report.push(
            Diagnostic::error(Code::NoReference, msg)
                .at_loc(&first.loc)
                .help(help),
        );
    }

    // Loops of across sources.
    let mut across_uf = UnionFind::<usize>::new(n);
    let mut across_edges: Vec<(usize, usize, usize)> = Vec::new();
    for e in g.edge_indices() {
        let b = &g[e];
        if !b.kind.is_across_source() {
            continue;
        }
        let c = &m.components[b.component];
        let (x, y) = g.edge_endpoints(e).unwrap();
        let (x, y) = (x.index(), y.index());
        if !across_uf.union(x, y) {
            let mut in_loop = vec![c.name.as_str()];
            in_loop.extend(
                path_between(&across_edges, x, y, n)
                    .into_iter()
                    .map(|ci| m.components[ci].name.as_str()),
            );
            in_loop.sort();
            in_loop.dedup();
            let msg = if x == y {
                format!(
                    "across source `{}` ({}) is shorted: both ends are on `{}`",
                    c.name,
                    c.kind.type_name,
                    vname(x)
                )
            } else {
                format!(
                    "across sources {} form a loop between `{}` and `{}`",
                    list(&in_loop),
                    vname(x),
                    vname(y)
                )
            };
            report.push(
                Diagnostic::error(Code::AcrossSourceLoop, msg)
                    .at_loc(&c.name_loc)
                    .with_note(format!("each imposes the {} between the same nodes, so they either agree (one is redundant) or contradict each other", c.port_domain("p").map(|d| d.across_name()).unwrap_or("across value")))
                    .help("remove one, or put a component (a resistor, a damper) in series with one of them"),
            );
        }
        across_edges.push((x, y, b.component));
    }

    // Cut-sets of through sources: without them, the source's ends must still be connected.
    let mut rest = UnionFind::<usize>::new(n);
    for e in g.edge_indices() {
        if !g[e].kind.is_through_source() {
            let (a, b) = g.edge_endpoints(e).unwrap();
            rest.union(a.index(), b.index());
        }
    }
    for e in g.edge_indices() {
        let b = &g[e];
        if !b.kind.is_through_source() {
            continue;
        }
        let c = &m.components[b.component];
        let (x, y) = g.edge_endpoints(e).unwrap();
        if !rest.equiv(x.index(), y.index()) {
            let d = c.port_domain("p").unwrap_or(Domain::Electrical);
            report.push(
                Diagnostic::error(
                    Code::ThroughSourceCutset,
                    format!(
                        "the {} of `{}` ({}) has nowhere to go: apart from through sources, nothing connects `{}` to `{}`",
                        d.through_name(),
                        c.name,
                        c.kind.type_name,
                        vname(x.index()),
                        vname(y.index())
                    ),
                )
                .at_loc(&c.name_loc)
                .help(match d {
                    Domain::Electrical => "close the circuit: a component between its nodes, or from each node to ground",
                    Domain::Translational => "a force needs something to act on: a mass on the node, or a spring or damper",
                    Domain::Rotational => "a torque needs something to act on: an inertia on the node, or a spring or damper",
                    Domain::Thermal => "a heat flow needs somewhere to go: a heat capacitor on the node, or a conductor",
                }),
            );
        }
    }

    // Capacitors between two moving mechanical nodes.
    for &(ci, d, a, b) in &net.moving_capacitors {
        let c = &m.components[ci];
        report.push(
            Diagnostic::warning(
                Code::CapacitorBetweenMovingNodes,
                format!("capacitor `{}` sits between two moving {} nodes, `{}` and `{}`", c.name, d.name(), m.nodes[a].name, m.nodes[b].name),
            )
            .at_loc(&c.name_loc)
            .with_note(format!("in the mobility analogy a capacitor is a mass or inertia, and a mass is always referenced to {}", d.reference()))
            .help("connect its `n` to `ground`, unless you mean this as a pure analog circuit"),
        );
    }

    // Nodes touched by one port, and declared nodes no port uses, from the counts `build` made
    // (names looked up only when reported). `declared` is built on the first node no port uses.
    let mut declared: Option<std::collections::BTreeSet<&str>> = None;
    for (i, &(count, first)) in net.ports_on.iter().enumerate() {
        let node = &m.nodes[i];
        if count == 0 {
            let declared =
                declared.get_or_insert_with(|| declared_nodes.iter().map(String::as_str).collect());
            if declared.contains(node.name.as_str()) {
                report.push(
                    Diagnostic::warning(
                        Code::UnusedNode,
                        format!("node `{}` is declared but no port uses it", node.name),
                    )
                    .at_loc(&node.loc)
                    .help("remove it from `nodes`, or connect a port to it"),
                );
            }
        } else if count == 1 {
            let c = &m.components[first as usize];
            let on_node = |pc: &&crate::validate::PortConn| pc.node == NodeRef::Node(i);
            let port = c.ports.iter().find(on_node).map_or("?", |pc| pc.port);
            let comp = &c.name;
            // A free port's own node (`"optional": "free"`) is an open end by design.
            if node.name == format!("{comp}.{port}") {
                continue;
            }
            report.push(
                Diagnostic::warning(Code::DanglingNode, format!("node `{}` is connected only to `{comp}.{port}`: an open end", node.name))
                    .at_loc(&node.loc)
                    .help("nothing flows through an open end; connect another port here, or check the node's spelling"),
            );
        }
    }
}

fn plural(n: usize) -> &'static str {
    if n > 1 {
        "s"
    } else {
        ""
    }
}

fn comps_touching<'a>(m: &'a Checked, g: &UnGraph<NodeRef, Branch>, vs: &[usize]) -> Vec<&'a str> {
    let mut out: Vec<&str> = Vec::new();
    for e in g.edge_indices() {
        let (a, _) = g.edge_endpoints(e).unwrap();
        if vs.contains(&a.index()) {
            out.push(m.components[g[e].component].name.as_str());
        }
    }
    out.sort();
    out.dedup();
    out
}

/// Components on a path from `x` to `y` in the forest `edges` (BFS).
fn path_between(edges: &[(usize, usize, usize)], x: usize, y: usize, n: usize) -> Vec<usize> {
    let mut prev: Vec<Option<(usize, usize)>> = vec![None; n];
    let mut seen = vec![false; n];
    let mut queue = std::collections::VecDeque::from([x]);
    seen[x] = true;
    while let Some(v) = queue.pop_front() {
        if v == y {
            break;
        }
        for &(a, b, c) in edges {
            let w = if a == v {
                b
            } else if b == v {
                a
            } else {
                continue;
            };
            if !seen[w] {
                seen[w] = true;
                prev[w] = Some((v, c));
                queue.push_back(w);
            }
        }
    }
    let mut out = Vec::new();
    let mut v = y;
    while let Some((p, c)) = prev[v] {
        out.push(c);
        v = p;
    }
    out
}

//! The impedance-analogy circuit (force = voltage, velocity = current): the dual of the mobility
//! circuit in its mechanical parts.
//!
//! Contract: [`reading`] gives every drawing element its impedance element (mass -> inductor
//! L = m, spring -> capacitor C = 1/k, damper -> resistor R = c, force source -> voltage source,
//! velocity source -> current source). [`dual`] splits the scene into networks joined only
//! through two-ports (a network of one domain and its own reference), keeps the electrical and
//! thermal ones as they are (the same circuit in both analogies), and replaces each mechanical one
//! by its dual through its series-parallel decomposition: elements in parallel (sharing a
//! velocity) come in series (sharing a current), and the other way round. Each port of a
//! two-port is a branch of its network; a two-port with both sides mechanical stays what it is
//! with its ratio inverted (transformer n -> 1/n, gyrator G -> 1/G); one that crosses from a
//! mechanical to an electrical side swaps kind: a coupling that ties across to across (a
//! transformer, and the motor's v = K*w) becomes a gyrator, a gyrator a transformer. A
//! mechanical network that is not series-parallel (a bridge), or that a box (a component that
//! does not say what it is) joins to another domain, has no dual this way: its elements are left
//! out and [`Dual::notes`] says so, for the caption; nothing is drawn that is not the dual. The
//! dual's new nodes are named `node'k` after their network's first node, and labelled only
//! where a two-port's lower terminal ends on one (windings in series cannot all sit on the
//! reference). Source polarities follow the branch's direction in the decomposition.

use super::elements::analog_value;
use super::svg::{Svg, FAINT};
use super::{inverse, pretty, value, Elem, NodeInfo, Scene, Symbol, Term};
use crate::components::Domain;
use crate::validate::Component;

/// An element as the impedance analogy draws it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Reading {
    pub symbol: Symbol,
    /// `L = m = 10 mH`.
    pub label: String,
}

fn mechanical(d: Domain) -> bool {
    matches!(d, Domain::Translational | Domain::Rotational)
}

/// The domain of the branch that starts at terminal `k` (a ground terminal takes its partner's).
fn branch_domain(e: &Elem, k: usize, nodes: &[NodeInfo]) -> Domain {
    let pair = [e.terms[k & !1], e.terms[k | 1]];
    pair.iter()
        .find_map(|t| match t {
            Term::Node(i) => nodes.get(*i).map(|n| n.domain),
            Term::Ground => None,
        })
        .unwrap_or(Domain::Electrical)
}

/// The element `e` (one of component `c`'s) in the impedance analogy.
pub fn reading(c: &Component, e: &Elem, nodes: &[NodeInfo]) -> Reading {
    let same = Reading {
        symbol: e.symbol,
        label: e.analog.clone(),
    };
    let v = |p: &str| value(c, p).unwrap_or_else(|| "?".into());
    let kind = c.kind.type_name;
    if e.is_two_port() {
        let (m1, m2) = (
            mechanical(branch_domain(e, 0, nodes)),
            mechanical(branch_domain(e, 2, nodes)),
        );
        if !m1 && !m2 {
            return same;
        }
        // What the coupling is in the mobility circuit's equations, not its bond-graph letter:
        // the motor's v = K*w ties two across variables, as a transformer does.
        let (ties_across, param) = match kind {
            "transformer" => (true, "n"),
            "gyrator" => (false, "G"),
            "emf" | "dc_motor" => (true, "K"),
            "scotch_yoke" => (true, "r"),
            _ => return same,
        };
        let label = if kind == "scotch_yoke" {
            let trig = if e.name.ends_with(" y") { "sin" } else { "cos" };
            format!("n = 1/(r*{trig}(angle)), r = {}", v("r"))
        } else if m1 && m2 {
            format!(
                "{} = 1/{param} = {}",
                ratio_letter(ties_across),
                inverse(c, param)
            )
        } else {
            format!("{} = {param} = {}", ratio_letter(!ties_across), v(param))
        };
        let symbol = match (m1 && m2, ties_across) {
            (true, true) => e.symbol,
            (true, false) | (false, true) => Symbol::Gyrator,
            (false, false) => Symbol::Transformer,
        };
        return Reading {
            symbol,
            label: pretty(&label),
        };
    }
    if !mechanical(branch_domain(e, 0, nodes)) {
        return same;
    }
    let symbol = match e.symbol {
        Symbol::Capacitor => Symbol::Inductor,
        Symbol::Inductor => Symbol::Capacitor,
        Symbol::AcrossSource => Symbol::ThroughSource,
        Symbol::ThroughSource => Symbol::AcrossSource,
        s => s,
    };
    let part = e.name.rsplit(' ').next().unwrap_or("");
    let label = match (kind, part) {
        ("mass", _) => format!("L = m = {}", analog_value(c, "m", false, "H")),
        ("inertia", _) | ("dc_motor", "J") => {
            format!("L = J = {}", analog_value(c, "J", false, "H"))
        }
        ("spring" | "torsion_spring", _) => {
            format!("C = 1/k = {}", analog_value(c, "k", true, "F"))
        }
        ("damper", _) => format!("R = c = {}", analog_value(c, "c", false, "ohm")),
        ("rotational_damper", _) => format!("R = b = {}", analog_value(c, "b", false, "ohm")),
        ("dc_motor", "B") => format!("R = B = {}", analog_value(c, "B", false, "ohm")),
        ("force_source", _) => format!("V = F = {}", v("F")),
        ("torque_source", _) => format!("V = T = {}", v("T")),
        ("velocity_source", _) => format!("I = v = {}", v("v")),
        ("speed_source", _) => format!("I = w = {}", v("w")),
        // The generic kinds on a mechanical node stand for the mechanical element.
        ("resistor", _) => format!("R = 1/R = {}", analog_value(c, "R", true, "ohm")),
        ("capacitor", _) => format!("L = C = {}", analog_value(c, "C", false, "H")),
        ("inductor", _) => format!("C = L = {}", analog_value(c, "L", false, "F")),
        ("voltage_source", _) => format!("I = V = {}", v("V")),
        ("current_source", _) => format!("V = I = {}", v("I")),
        _ if c.kind.user.is_some() => e.analog.clone(),
        ("friction" | "rotational_friction" | "dc_motor", _) => e.analog.clone(),
        _ => c.kind.analogy.impedance.to_string(),
    };
    Reading {
        symbol,
        label: pretty(&label),
    }
}

fn ratio_letter(transformer: bool) -> &'static str {
    if transformer {
        "n"
    } else {
        "G"
    }
}

/// The dual scene, and what it could not draw.
pub struct Dual {
    pub scene: Scene,
    /// Sentences for the caption: what was left out, and why.
    pub notes: Vec<String>,
    /// The scene has mechanical parts (the analogy's rules apply).
    pub mechanical: bool,
    /// Kinds of coupling the picture converts, for the legend.
    pub couplings: Couplings,
}

#[derive(Clone, Copy, Debug, Default)]
pub struct Couplings {
    /// A transformer or gyrator with both sides mechanical (its ratio inverted).
    pub inverted: bool,
    /// A coupling from a mechanical to an electrical side (its kind swapped).
    pub crossing: bool,
}

/// A branch: a one-port element (`port` 0) or one port (0 or 1) of a two-port.
#[derive(Clone, Copy, Debug)]
struct Branch {
    elem: usize,
    port: usize,
}

/// A series-parallel decomposition, each part oriented from its first terminal to its second.
#[derive(Clone, Debug)]
enum Tree {
    /// `along`: the branch's own terminals run the tree's way.
    Leaf(Branch, bool),
    Series(Vec<Tree>),
    Parallel(Vec<Tree>),
}

impl Tree {
    fn reversed(self) -> Tree {
        match self {
            Tree::Leaf(b, along) => Tree::Leaf(b, !along),
            Tree::Series(parts) => {
                Tree::Series(parts.into_iter().rev().map(Tree::reversed).collect())
            }
            Tree::Parallel(parts) => {
                Tree::Parallel(parts.into_iter().map(Tree::reversed).collect())
            }
        }
    }
}

/// A vertex of one network: its nodes by index, and its reference as `None`.
type Vertex = Option<usize>;

/// Reduces `edges` to one branch between `s` and `t` by merging parallel branches and series
/// pairs (at a vertex with exactly two), or None when the network is not series-parallel
/// between them.
fn decompose(mut edges: Vec<(Vertex, Vertex, Tree)>, s: Vertex, t: Vertex) -> Option<Tree> {
    let flatten = |t: Tree, series: bool, into: &mut Vec<Tree>| match t {
        Tree::Series(p) if series => into.extend(p),
        Tree::Parallel(p) if !series => into.extend(p),
        other => into.push(other),
    };
    loop {
        if edges.len() == 1 {
            let (a, b, tree) = edges.pop()?;
            return match (a == s && b == t, a == t && b == s) {
                (true, _) => Some(tree),
                (_, true) => Some(tree.reversed()),
                _ => None,
            };
        }
        if edges.iter().any(|(a, b, _)| a == b) {
            return None;
        }
        // Branches between the same two vertices: one, their parallel.
        let mut merged = false;
        'pairs: for i in 0..edges.len() {
            for j in i + 1..edges.len() {
                let (a, b) = (edges[i].0, edges[i].1);
                let (c, d) = (edges[j].0, edges[j].1);
                if (a, b) == (c, d) || (a, b) == (d, c) {
                    let (_, _, second) = edges.remove(j);
                    let second = if (a, b) == (c, d) {
                        second
                    } else {
                        second.reversed()
                    };
                    let first = std::mem::replace(&mut edges[i].2, Tree::Parallel(Vec::new()));
                    let mut parts = Vec::new();
                    flatten(first, false, &mut parts);
                    flatten(second, false, &mut parts);
                    edges[i].2 = Tree::Parallel(parts);
                    merged = true;
                    break 'pairs;
                }
            }
        }
        if merged {
            continue;
        }
        // A vertex (not a terminal) with exactly two branches: one, their series.
        let mut degree: std::collections::BTreeMap<Vertex, Vec<usize>> = Default::default();
        for (k, (a, b, _)) in edges.iter().enumerate() {
            degree.entry(*a).or_default().push(k);
            degree.entry(*b).or_default().push(k);
        }
        let inner = degree
            .iter()
            .find(|(v, list)| **v != s && **v != t && list.len() == 2)
            .map(|(v, list)| (*v, list[0], list[1]));
        let (w, i, j) = inner?;
        let (j_edge, i_edge) = (edges.remove(j), edges.remove(i));
        // The first runs into w, the second out of it.
        let into =
            |(a, b, t): (Vertex, Vertex, Tree)| if b == w { (a, t) } else { (b, t.reversed()) };
        let (x, first) = into(i_edge);
        let (y, second_in) = into(j_edge);
        let mut parts = Vec::new();
        flatten(first, true, &mut parts);
        flatten(second_in.reversed(), true, &mut parts);
        edges.push((x, y, Tree::Series(parts)));
    }
}

struct Builder<'a> {
    scene: &'a Scene,
    nodes: Vec<NodeInfo>,
    /// The new terminals of every branch, by element and port.
    terms: Vec<Vec<Option<[Term; 2]>>>,
    prefix: String,
    domain: Domain,
    count: usize,
}

impl Builder<'_> {
    fn fresh(&mut self) -> Term {
        self.count += 1;
        self.nodes.push(NodeInfo {
            name: format!("{}'{}", self.prefix, self.count),
            domain: self.domain,
            internal: true,
        });
        Term::Node(self.nodes.len() - 1)
    }

    /// The dual of `tree` between the dual terminals `x` and `y`.
    fn realize(&mut self, tree: &Tree, x: Term, y: Term) {
        match tree {
            Tree::Leaf(b, along) => {
                self.terms[b.elem][b.port] = Some(if *along { [x, y] } else { [y, x] });
            }
            Tree::Series(parts) => {
                for p in parts {
                    self.realize(p, x, y);
                }
            }
            Tree::Parallel(parts) => {
                // Sources first and ports of two-ports last: the chain reads from what drives
                // it and ends on the couplings, the last one on the reference.
                let mut order: Vec<&Tree> = parts.iter().collect();
                order.sort_by_key(|p| match p {
                    Tree::Leaf(b, _) if self.scene.elems[b.elem].is_source() => 0,
                    Tree::Leaf(b, _) if self.scene.elems[b.elem].is_two_port() => 2,
                    _ => 1,
                });
                let mut from = x;
                for (k, p) in order.iter().enumerate() {
                    let to = if k + 1 == order.len() {
                        y
                    } else {
                        self.fresh()
                    };
                    self.realize(p, from, to);
                    from = to;
                }
            }
        }
    }
}

/// The scene's impedance-analog circuit.
pub fn dual(scene: &Scene) -> Dual {
    let n = scene.nodes.len();
    let mut branches: Vec<(Branch, [Term; 2])> = Vec::new();
    for (k, e) in scene.elems.iter().enumerate() {
        branches.push((Branch { elem: k, port: 0 }, [e.terms[0], e.terms[1]]));
        if e.is_two_port() {
            branches.push((Branch { elem: k, port: 1 }, [e.terms[2], e.terms[3]]));
        }
    }
    // Networks: nodes joined by any branch (a two-port's two ports are two branches).
    let mut parent: Vec<usize> = (0..n).collect();
    fn root(parent: &mut [usize], mut u: usize) -> usize {
        while parent[u] != u {
            parent[u] = parent[parent[u]];
            u = parent[u];
        }
        u
    }
    for (_, [a, b]) in &branches {
        if let (Term::Node(a), Term::Node(b)) = (a, b) {
            let (ra, rb) = (root(&mut parent, *a), root(&mut parent, *b));
            parent[ra.max(rb)] = ra.min(rb);
        }
    }
    let network_of = |t: &Term, parent: &mut [usize]| match t {
        Term::Node(i) => Some(root(parent, *i)),
        Term::Ground => None,
    };
    let mut networks: Vec<usize> = (0..n).map(|u| root(&mut parent, u)).collect();
    networks.sort();
    networks.dedup();
    let mut b = Builder {
        scene,
        nodes: Vec::new(),
        terms: scene
            .elems
            .iter()
            .map(|e| vec![None; e.terms.len() / 2])
            .collect(),
        prefix: String::new(),
        domain: Domain::Electrical,
        count: 0,
    };
    let mut notes = Vec::new();
    let mut order = Vec::new();
    let mut any_mechanical = false;
    for &net in &networks {
        let members: Vec<usize> = (0..n).filter(|&u| root(&mut parent, u) == net).collect();
        let mine: Vec<(Branch, [Term; 2])> = branches
            .iter()
            .filter(|(_, [a, c])| {
                network_of(a, &mut parent)
                    .or(network_of(c, &mut parent))
                    .is_some_and(|r| r == net)
            })
            .copied()
            .collect();
        let domain = scene.nodes[net].domain;
        if !mechanical(domain) {
            // As it is: the same nodes, the same branches.
            let base = b.nodes.len();
            let index = |t: Term| match t {
                Term::Node(i) => {
                    Term::Node(base + members.iter().position(|&m| m == i).unwrap_or(0))
                }
                Term::Ground => Term::Ground,
            };
            for &u in &members {
                b.nodes.push(scene.nodes[u].clone());
                if let Some(rank) = scene.order.iter().position(|&o| o == u) {
                    order.push((rank, b.nodes.len() - 1));
                }
            }
            for (br, [x, y]) in &mine {
                b.terms[br.elem][br.port] = Some([index(*x), index(*y)]);
            }
            continue;
        }
        any_mechanical = true;
        if mine.is_empty() {
            continue;
        }
        // The branch the loop is closed through: a source, else a coupling, else the first.
        let pick = mine
            .iter()
            .position(|(br, _)| scene.elems[br.elem].is_source())
            .or_else(|| {
                mine.iter()
                    .position(|(br, _)| scene.elems[br.elem].is_two_port())
            })
            .unwrap_or(0);
        let vertex = |t: Term| match t {
            Term::Node(i) => Some(i),
            Term::Ground => None,
        };
        let (root_branch, [s, t]) = mine[pick];
        let rest: Vec<(Vertex, Vertex, Tree)> = mine
            .iter()
            .enumerate()
            .filter(|&(k, _)| k != pick)
            .map(|(_, (br, [x, y]))| (vertex(*x), vertex(*y), Tree::Leaf(*br, true)))
            .collect();
        let names = |list: &[(Branch, [Term; 2])]| {
            let mut v: Vec<&str> = list
                .iter()
                .map(|(br, _)| scene.elems[br.elem].name.as_str())
                .collect();
            v.dedup();
            v.join(", ")
        };
        b.prefix = scene.nodes[net].name.clone();
        b.domain = domain;
        b.count = 0;
        let nodes_text = members
            .iter()
            .map(|&u| scene.nodes[u].name.as_str())
            .collect::<Vec<_>>()
            .join(", ");
        if rest.is_empty() {
            let x = b.fresh();
            b.realize(&Tree::Leaf(root_branch, true), x, Term::Ground);
            notes.push(format!(
                "{} is alone on {nodes_text}: open there, its dual is shorted",
                scene.elems[root_branch.elem].name
            ));
            continue;
        }
        match decompose(rest, vertex(s), vertex(t)) {
            Some(tree) => {
                // The network is the root in parallel with the rest: its dual, the two in series,
                // a loop through a fresh node and the reference.
                let x = b.fresh();
                b.realize(&Tree::Leaf(root_branch, true), x, Term::Ground);
                b.realize(&tree, x, Term::Ground);
            }
            None => {
                // A box says nothing of its law, and one between two domains joins them.
                let boxes: Vec<&str> = mine
                    .iter()
                    .map(|(br, _)| &scene.elems[br.elem])
                    .filter(|e| e.symbol == Symbol::Box)
                    .map(|e| e.name.as_str())
                    .collect();
                let why = if boxes.is_empty() {
                    "is not series-parallel".to_string()
                } else {
                    format!(
                        "holds {}, which does not say what it is in the analogies, and is not series-parallel with it",
                        boxes.join(", ")
                    )
                };
                notes.push(format!(
                    "the {} network of {nodes_text} {why}, so it has no dual drawn here: {} left out (see the mobility circuit)",
                    domain.name(),
                    names(&mine)
                ));
            }
        }
    }
    // A port whose own side was left out is drawn loose, its ends named `ground`.
    let mut couplings = Couplings::default();
    let mut elems: Vec<Elem> = Vec::new();
    for (k, e) in scene.elems.iter().enumerate() {
        let ports = &b.terms[k];
        if ports.iter().all(|p| p.is_none()) {
            continue;
        }
        let mut terms = Vec::new();
        for p in ports {
            terms.extend(p.unwrap_or([Term::Ground, Term::Ground]));
        }
        let reading = e.impedance.clone().unwrap_or(Reading {
            symbol: e.symbol,
            label: e.analog.clone(),
        });
        if e.is_two_port() {
            let sides = [0, 2].map(|k| mechanical(branch_domain(e, k, &scene.nodes)));
            couplings.inverted |= sides[0] && sides[1];
            couplings.crossing |= sides[0] != sides[1];
        }
        let mut d = e.clone();
        d.bond = match reading.symbol {
            Symbol::Transformer => "TF",
            Symbol::ModulatedTransformer => "MTF",
            Symbol::Gyrator => "GY",
            _ => e.bond,
        };
        d.symbol = reading.symbol;
        d.analog = reading.label;
        d.terms = terms;
        elems.push(d);
    }
    // A fresh node that ends at a two-port's lower terminal is named in the picture, where the
    // port ends and where its rail starts again.
    for e in elems.iter().filter(|e| e.is_two_port()) {
        for t in [e.terms[1], e.terms[3]] {
            if let Term::Node(i) = t {
                b.nodes[i].internal = false;
            }
        }
    }
    order.sort();
    Dual {
        scene: Scene {
            name: scene.name.clone(),
            description: scene.description.clone(),
            nodes: b.nodes,
            elems,
            dummy_states: scene.dummy_states.clone(),
            order: order.into_iter().map(|(_, u)| u).collect(),
            components: scene.components.clone(),
            marks: scene.marks.clone(),
            grouped: scene.grouped,
        },
        notes,
        mechanical: any_mechanical,
        couplings,
    }
}

/// The analogy's rules, and what the picture left out, under the circuit.
pub fn legend(svg: &mut Svg, dual: &Dual) {
    let mut lines: Vec<String> = Vec::new();
    if dual.mechanical {
        lines.push(
            "force = voltage, velocity = current; mass → inductor L = m; spring → capacitor C = 1/k; damper → resistor R = c; series ↔ parallel"
                .into(),
        );
        lines.push(
            "force source → voltage source, velocity source → current source; a mechanical loop's current is a node's velocity, or the difference of two"
                .into(),
        );
    } else {
        lines.push("no mechanical part: the same circuit in both analogies".into());
    }
    if dual.couplings.inverted {
        lines.push(
            "a coupling with both sides mechanical keeps its kind, its ratio inverted (lever, gear: transformer n → 1/n)"
                .into(),
        );
    }
    if dual.couplings.crossing {
        lines.push(
            "where the electrical part meets the mechanical one the coupling swaps kind: the motor's v = K·w (across to across, a transformer) becomes a gyrator G = K, a gyrator a transformer; electrical parts as they are"
                .into(),
        );
    }
    for note in &dual.notes {
        lines.push(format!("not drawn: {note}"));
    }
    let (left, bottom) = svg.bottom_left();
    for (k, line) in lines.iter().enumerate() {
        let at = (left, bottom + 20.0 + 14.0 * k as f64);
        svg.text_styled(at, line, 10.0, "start", FAINT, "");
    }
}

//! The bond graph: junctions, bonds with half-arrows and causal strokes, elements in derivative
//! causality marked.
//!
//! Contract: built from the drawing elements by the textbook rules (an electrical node is a
//! 0-junction, a mechanical node a 1-junction; an element between two nodes hangs on a junction
//! of the other kind between them; a node's ground is left out), then simplified (a junction
//! with one bond in and one out becomes a bond; neighbouring junctions of one kind merge).
//! Causality is assigned by the sequential procedure (sources, then storage in integral
//! causality, the states the index reduction kept first, then resistors); a storage element
//! left in derivative causality is drawn in red: it is why the model is of higher index.
//! Power points from sources into the network and from the network into passive elements.

use super::svg::{Svg, ACCENT, FAINT, INK};
use super::{text_width, Elem, Scene, Term};
use crate::components::Domain;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum V {
    Zero,
    One,
    Element(usize),
    Port(usize),
}

#[derive(Clone, Copy, Debug)]
struct Bond {
    /// Power flows from `a` to `b`.
    a: usize,
    b: usize,
    /// Some(true): the causal stroke is at `b` (b takes effort as its input).
    stroke_at_b: Option<bool>,
}

struct Graph {
    vertices: Vec<V>,
    /// A node's name for the junction that stands for it.
    names: Vec<Option<String>>,
    bonds: Vec<Bond>,
    alive: Vec<bool>,
}

impl Graph {
    fn add(&mut self, v: V, name: Option<String>) -> usize {
        self.vertices.push(v);
        self.names.push(name);
        self.alive.push(true);
        self.vertices.len() - 1
    }
    fn bond(&mut self, a: usize, b: usize) {
        self.bonds.push(Bond {
            a,
            b,
            stroke_at_b: None,
        });
    }
    fn incident(&self, v: usize) -> Vec<usize> {
        (0..self.bonds.len())
            .filter(|&k| self.bonds[k].a == v || self.bonds[k].b == v)
            .collect()
    }
}

fn junction_for(d: Domain) -> V {
    if d == Domain::Electrical {
        V::Zero
    } else {
        V::One
    }
}

fn build(scene: &Scene) -> Graph {
    let mut g = Graph {
        vertices: Vec::new(),
        names: Vec::new(),
        bonds: Vec::new(),
        alive: Vec::new(),
    };
    let node_j: Vec<usize> = scene
        .nodes
        .iter()
        .map(|n| {
            let name = (!n.internal).then(|| n.name.clone());
            g.add(junction_for(n.domain), name)
        })
        .collect();
    // Attaches a port between `a` and `b` to `v`: directly when `b` is ground, else through a
    // junction of the other kind. `into`: power flows from the network into `v`.
    let attach = |g: &mut Graph, v: usize, a: Term, b: Term, domain: Domain, into: bool| {
        let j = match (a, b) {
            (Term::Node(a), Term::Ground) => node_j[a],
            (Term::Ground, Term::Node(b)) => node_j[b],
            (Term::Node(a), Term::Node(b)) => {
                let s = g.add(
                    if junction_for(domain) == V::Zero {
                        V::One
                    } else {
                        V::Zero
                    },
                    None,
                );
                g.bond(node_j[a], s);
                g.bond(s, node_j[b]);
                s
            }
            (Term::Ground, Term::Ground) => return,
        };
        if into {
            g.bond(j, v);
        } else {
            g.bond(v, j);
        }
    };
    // (node pair, its series junction, the shared junction of a parallel bundle)
    let mut bundles: Vec<((usize, usize), usize, Option<usize>)> = Vec::new();
    for (k, e) in scene.elems.iter().enumerate() {
        if e.is_two_port() {
            let v = g.add(V::Port(k), None);
            attach(
                &mut g,
                v,
                e.terms[0],
                e.terms[1],
                scene.domain_of(e, 0),
                true,
            );
            attach(
                &mut g,
                v,
                e.terms[2],
                e.terms[3],
                scene.domain_of(e, 2),
                false,
            );
        } else {
            let v = g.add(V::Element(k), None);
            let into = !e.is_source();
            if let (Term::Node(a), Term::Node(b)) = (e.terms[0], e.terms[1]) {
                // Elements between the same two nodes share their difference: one junction of
                // the other kind between the nodes, and a junction of the node kind under it
                // on which they all hang (a spring and its damper: one relative velocity).
                let pair = (a.min(b), a.max(b));
                if let Some(&(_, series, shared)) = bundles.iter().find(|b| b.0 == pair) {
                    let shared = match shared {
                        Some(p) => p,
                        None => {
                            let node_kind = junction_for(scene.domain_of(e, 0));
                            let p = g.add(node_kind, None);
                            // The first element moves from the series junction onto the new one.
                            for bond in &mut g.bonds {
                                if bond.a == series && matches!(g.vertices[bond.b], V::Element(_)) {
                                    bond.a = p;
                                } else if bond.b == series
                                    && matches!(g.vertices[bond.a], V::Element(_))
                                {
                                    bond.b = p;
                                }
                            }
                            g.bond(series, p);
                            if let Some(entry) = bundles.iter_mut().find(|b| b.0 == pair) {
                                entry.2 = Some(p);
                            }
                            p
                        }
                    };
                    if into {
                        g.bond(shared, v);
                    } else {
                        g.bond(v, shared);
                    }
                    continue;
                }
                let before = g.vertices.len();
                attach(
                    &mut g,
                    v,
                    e.terms[0],
                    e.terms[1],
                    scene.domain_of(e, 0),
                    into,
                );
                bundles.push((pair, before, None));
                continue;
            }
            attach(
                &mut g,
                v,
                e.terms[0],
                e.terms[1],
                scene.domain_of(e, 0),
                into,
            );
        }
    }
    simplify(&mut g);
    g
}

fn simplify(g: &mut Graph) {
    loop {
        let mut changed = false;
        for v in 0..g.vertices.len() {
            if !g.alive[v] || !matches!(g.vertices[v], V::Zero | V::One) {
                continue;
            }
            let inc = g.incident(v);
            if inc.is_empty() {
                g.alive[v] = false;
                changed = true;
                continue;
            }
            // A junction with one bond in and one out is just a bond.
            if inc.len() == 2 {
                let (p, q) = (g.bonds[inc[0]], g.bonds[inc[1]]);
                let through = match (p.b == v, q.a == v, q.b == v, p.a == v) {
                    (true, true, _, _) => Some((p.a, q.b)),
                    (_, _, true, true) => Some((q.a, p.b)),
                    _ => None,
                };
                if let Some((a, b)) = through {
                    if a != b {
                        let (hi, lo) = (inc[0].max(inc[1]), inc[0].min(inc[1]));
                        g.bonds.remove(hi);
                        g.bonds[lo] = Bond {
                            a,
                            b,
                            stroke_at_b: None,
                        };
                        g.alive[v] = false;
                        // Keep the bond's place in the list: order decides the layout.
                        changed = true;
                        continue;
                    }
                }
            }
            // Neighbouring junctions of one kind are one junction.
            if let Some(&k) = inc.iter().find(|&&k| {
                let o = if g.bonds[k].a == v {
                    g.bonds[k].b
                } else {
                    g.bonds[k].a
                };
                o != v && g.alive[o] && g.vertices[o] == g.vertices[v]
            }) {
                let o = if g.bonds[k].a == v {
                    g.bonds[k].b
                } else {
                    g.bonds[k].a
                };
                let (keep, gone) = (v.min(o), v.max(o));
                g.bonds.remove(k);
                for b in &mut g.bonds {
                    if b.a == gone {
                        b.a = keep;
                    }
                    if b.b == gone {
                        b.b = keep;
                    }
                }
                if g.names[keep].is_none() {
                    g.names[keep] = g.names[gone].take();
                }
                g.alive[gone] = false;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
}

/// The sequential causality assignment. Returns the elements left in derivative causality.
fn assign_causality(g: &mut Graph, scene: &Scene) -> Vec<usize> {
    let set = |g: &mut Graph, k: usize, at: usize| {
        let b = &mut g.bonds[k];
        b.stroke_at_b = Some(b.b == at);
    };
    let end_of = |g: &Graph, k: usize, v: usize| -> Option<bool> {
        // Some(true): the stroke is at v.
        let b = g.bonds[k];
        b.stroke_at_b.map(|s| s == (b.b == v))
    };
    let element_bond = |g: &Graph, v: usize| g.incident(v).first().copied();
    let propagate = |g: &mut Graph| loop {
        let mut changed = false;
        for v in 0..g.vertices.len() {
            if !g.alive[v] {
                continue;
            }
            let inc = g.incident(v);
            let known: Vec<Option<bool>> = inc.iter().map(|&k| end_of(g, k, v)).collect();
            let unknown: Vec<usize> = (0..inc.len()).filter(|&i| known[i].is_none()).collect();
            if unknown.is_empty() {
                continue;
            }
            match g.vertices[v] {
                V::Zero | V::One => {
                    // 0: exactly one bond brings effort in (stroke at the junction);
                    // 1: exactly one bond takes effort out (stroke away from it).
                    let special = g.vertices[v] == V::Zero;
                    let n_special = known.iter().filter(|s| **s == Some(special)).count();
                    if n_special >= 1 {
                        for &i in &unknown {
                            let k = inc[i];
                            let at = if special { other_end(g, k, v) } else { v };
                            set(g, k, at);
                        }
                        changed = true;
                    } else if unknown.len() == 1 {
                        let k = inc[unknown[0]];
                        let at = if special { v } else { other_end(g, k, v) };
                        set(g, k, at);
                        changed = true;
                    }
                }
                V::Port(e) if inc.len() == 2 => {
                    // The bond-graph element, not the circuit symbol: the motor's v = K*w is a
                    // transformer in the mobility circuit and a gyrator here.
                    let gyrator = scene.elems[e].bond == "GY";
                    let (i, j) = if known[0].is_some() { (0, 1) } else { (1, 0) };
                    if let Some(s) = known[i] {
                        let want = if gyrator { s } else { !s };
                        let k = inc[j];
                        let at = if want { v } else { other_end(g, k, v) };
                        set(g, k, at);
                        changed = true;
                    }
                }
                _ => {}
            }
        }
        if !changed {
            break;
        }
    };
    let elements: Vec<(usize, usize)> = (0..g.vertices.len())
        .filter(|&v| g.alive[v])
        .filter_map(|v| match g.vertices[v] {
            V::Element(e) => Some((v, e)),
            _ => None,
        })
        .collect();
    // Sources: an effort source does not take effort; a flow source does.
    for &(v, e) in &elements {
        let el = &scene.elems[e];
        if let (true, Some(k)) = (el.is_source(), element_bond(g, v)) {
            let takes_effort = el.bond == "Sf";
            let at = if takes_effort { v } else { other_end(g, k, v) };
            if g.bonds[k].stroke_at_b.is_none() {
                set(g, k, at);
            }
            propagate(g);
        }
    }
    // Storage in integral causality: I takes effort, C gives it. The states the engine kept go
    // first, so the picture agrees with the index reduction.
    let mut storage: Vec<(usize, usize)> = elements
        .iter()
        .copied()
        .filter(|&(_, e)| matches!(scene.elems[e].bond, "I" | "C"))
        .collect();
    storage.sort_by_key(|&(_, e)| scene.in_derivative_causality(&scene.elems[e]));
    for &(v, e) in &storage {
        if let Some(k) = element_bond(g, v) {
            if g.bonds[k].stroke_at_b.is_none() {
                let at = if scene.elems[e].bond == "I" {
                    v
                } else {
                    other_end(g, k, v)
                };
                set(g, k, at);
                propagate(g);
            }
        }
    }
    for &(v, _) in &elements {
        if let Some(k) = element_bond(g, v) {
            if g.bonds[k].stroke_at_b.is_none() {
                let at = other_end(g, k, v);
                set(g, k, at);
                propagate(g);
            }
        }
    }
    for k in 0..g.bonds.len() {
        if g.bonds[k].stroke_at_b.is_none() {
            g.bonds[k].stroke_at_b = Some(true);
            propagate(g);
        }
    }
    storage
        .iter()
        .filter(|&&(v, e)| {
            let Some(k) = element_bond(g, v) else {
                return false;
            };
            let at_element = end_of(g, k, v) == Some(true);
            at_element != (scene.elems[e].bond == "I")
        })
        .map(|&(_, e)| e)
        .collect()
}

fn other_end(g: &Graph, k: usize, v: usize) -> usize {
    if g.bonds[k].a == v {
        g.bonds[k].b
    } else {
        g.bonds[k].a
    }
}

const FONT: f64 = 12.0;
const SMALL: f64 = 10.0;
const LEAF_Y: f64 = 90.0;
/// Height of a junction hung under its neighbour (its elements go LEAF_Y further down).
const HUNG_Y: f64 = 80.0;

fn leaf_text(el: &Elem) -> (String, String) {
    let value = if el.physical_value.is_empty() {
        el.analog.clone()
    } else {
        el.physical_value.clone()
    };
    (format!("{} : {}", el.bond, el.name), value)
}

/// The elements (indices into the scene's) left in derivative causality.
pub fn derivative_elements(scene: &Scene) -> Vec<usize> {
    let mut g = build(scene);
    assign_causality(&mut g, scene)
}

pub fn draw(scene: &Scene) -> Svg {
    let mut g = build(scene);
    let derivative = assign_causality(&mut g, scene);
    let n = g.vertices.len();
    let spine = |v: usize| g.alive[v] && matches!(g.vertices[v], V::Zero | V::One | V::Port(_));
    // Neighbours on the spine, and the leaves (elements) of each spine vertex, in bond order.
    let mut adjacent: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut leaves: Vec<Vec<usize>> = vec![Vec::new(); n];
    for b in &g.bonds {
        match (spine(b.a), spine(b.b)) {
            (true, true) => {
                adjacent[b.a].push(b.b);
                adjacent[b.b].push(b.a);
            }
            (true, false) => leaves[b.a].push(b.b),
            (false, true) => leaves[b.b].push(b.a),
            (false, false) => {
                // Two elements on one bond (a source straight into a resistor): the first is
                // the spine.
                adjacent[b.a].push(b.b);
                adjacent[b.b].push(b.a);
            }
        }
    }
    // A junction that only hangs elements off one neighbour (the junction a spring and its
    // damper share between two masses) is drawn under that neighbour, with its elements under
    // it, instead of on the line where it would push the next node away.
    let mut hanging = vec![false; n];
    let mut hung: Vec<Vec<usize>> = vec![Vec::new(); n];
    for v in 0..n {
        if g.alive[v]
            && matches!(g.vertices[v], V::Zero | V::One)
            && g.names[v].is_none()
            && adjacent[v].len() == 1
            && !leaves[v].is_empty()
        {
            let parent = adjacent[v][0];
            let junction_parent = matches!(g.vertices[parent], V::Zero | V::One);
            if junction_parent && adjacent[parent].len() > 1 && !hanging[parent] {
                hanging[v] = true;
                hung[parent].push(v);
                adjacent[parent].retain(|&w| w != v);
                adjacent[v].clear();
            }
        }
    }
    // The layout hint: junctions of the listed nodes first.
    let rank = |v: usize| {
        g.names[v]
            .as_ref()
            .and_then(|name| scene.nodes.iter().position(|n| &n.name == name))
            .map(|i| scene.rank(i))
            .unwrap_or(usize::MAX)
    };
    for list in &mut adjacent {
        list.sort_by_key(|&w| rank(w));
    }
    let on_spine = |v: usize| !hanging[v] && (spine(v) || (g.alive[v] && !adjacent[v].is_empty()));
    // Depth-first order from the first source's junction.
    let mut starts: Vec<usize> = (0..n)
        .filter(|&v| on_spine(v) && rank(v) != usize::MAX)
        .collect();
    starts.sort_by_key(|&v| rank(v));
    for v in 0..n {
        if let V::Element(e) = g.vertices[v] {
            if g.alive[v] && scene.elems[e].is_source() {
                starts.extend((0..n).filter(|&u| on_spine(u) && leaves[u].contains(&v)));
                if on_spine(v) {
                    starts.push(v);
                }
            }
        }
    }
    starts.extend((0..n).filter(|&u| on_spine(u)));
    let mut order: Vec<usize> = Vec::new();
    let mut seen = vec![false; n];
    for s in starts {
        if seen[s] {
            continue;
        }
        let mut stack = vec![(s, 0usize)];
        seen[s] = true;
        order.push(s);
        while let Some(top) = stack.last_mut() {
            let (u, i) = *top;
            match adjacent[u].get(i) {
                None => {
                    stack.pop();
                }
                Some(&w) => {
                    top.1 += 1;
                    if !seen[w] {
                        seen[w] = true;
                        order.push(w);
                        stack.push((w, 0));
                    }
                }
            }
        }
    }
    let leaf_w = |v: usize| match g.vertices[v] {
        V::Element(e) => {
            let el = &scene.elems[e];
            let (a, b) = leaf_text(el);
            let note = scene.note_of(el).unwrap_or("");
            text_width(&a, FONT)
                .max(text_width(&b, SMALL))
                .max(text_width(note, SMALL))
                + 18.0
        }
        _ => 40.0,
    };
    let vertex_label = |v: usize| -> (String, String) {
        match g.vertices[v] {
            V::Zero => ("0".into(), g.names[v].clone().unwrap_or_default()),
            V::One => ("1".into(), g.names[v].clone().unwrap_or_default()),
            V::Port(e) | V::Element(e) => {
                let el = &scene.elems[e];
                (el.bond.to_string(), format!("{} {}", el.name, el.analog))
            }
        }
    };
    // Positions: spine on y = 0, leaves below their vertex.
    let mut pos = vec![(0.0f64, 0.0f64); n];
    let mut x = 0.0;
    let hung_w = |h: usize| leaves[h].iter().map(|&l| leaf_w(l)).sum::<f64>().max(60.0);
    for &v in &order {
        let lw: f64 = leaves[v].iter().map(|&l| leaf_w(l)).sum::<f64>()
            + hung[v].iter().map(|&h| hung_w(h)).sum::<f64>();
        let own = match g.vertices[v] {
            V::Port(e) => {
                let el = &scene.elems[e];
                text_width(&el.name, SMALL)
                    .max(text_width(&el.analog, SMALL))
                    .max(text_width(scene.note_of(el).unwrap_or(""), SMALL))
                    + 16.0
            }
            _ => text_width(&vertex_label(v).1, SMALL) + 16.0,
        }
        .max(70.0);
        let w = own.max(lw);
        pos[v] = (x + w / 2.0, 0.0);
        let mut lx = x + (w - lw) / 2.0;
        for &l in &leaves[v] {
            let wl = leaf_w(l);
            pos[l] = (lx + wl / 2.0, LEAF_Y);
            lx += wl;
        }
        for &h in &hung[v] {
            let wh = hung_w(h);
            pos[h] = (lx + wh / 2.0, HUNG_Y);
            let inner: f64 = leaves[h].iter().map(|&l| leaf_w(l)).sum();
            let mut ix = lx + (wh - inner) / 2.0;
            for &l in &leaves[h] {
                let wl = leaf_w(l);
                pos[l] = (ix + wl / 2.0, HUNG_Y + LEAF_Y);
                ix += wl;
            }
            lx += wh;
        }
        x += w + 30.0;
    }
    let index_in_order: Vec<Option<usize>> = {
        let mut ix = vec![None; n];
        for (i, &v) in order.iter().enumerate() {
            ix[v] = Some(i);
        }
        ix
    };

    let mut svg = Svg::new();
    // Bonds between spine vertices that are not neighbours in the order are raised arcs.
    let mut arcs: Vec<(usize, f64, f64)> = Vec::new();
    for (k, b) in g.bonds.iter().enumerate() {
        let (ia, ib) = (index_in_order[b.a], index_in_order[b.b]);
        if let (Some(ia), Some(ib)) = (ia, ib) {
            if ia.abs_diff(ib) > 1 {
                let (x0, x1) = (pos[b.a].0.min(pos[b.b].0), pos[b.a].0.max(pos[b.b].0));
                arcs.push((k, x0, x1));
            }
        }
    }
    arcs.sort_by(|a, b| (a.2 - a.1).total_cmp(&(b.2 - b.1)));
    let mut levels: Vec<(usize, f64, f64)> = Vec::new();
    let mut arc_level = vec![None; g.bonds.len()];
    for &(k, x0, x1) in &arcs {
        let mut level = 0;
        while levels
            .iter()
            .any(|&(l, a, b)| l == level && a < x1 && x0 < b)
        {
            level += 1;
        }
        levels.push((level, x0, x1));
        arc_level[k] = Some(level);
    }
    let radius = |v: usize| match g.vertices[v] {
        V::Zero | V::One => 13.0,
        V::Port(e) | V::Element(e) => text_width(scene.elems[e].bond, 14.0) / 2.0 + 5.0,
    };
    let mut arc_end = vec![false; n];
    for (k, b) in g.bonds.iter().enumerate() {
        if arc_level[k].is_some() {
            arc_end[b.a] = true;
            arc_end[b.b] = true;
        }
    }
    // A bond to a marked element is drawn with the element's mark.
    let marked_elem = |v: usize| match g.vertices[v] {
        V::Port(e) | V::Element(e) if scene.mark_of(&scene.elems[e]).is_some() => Some(e),
        _ => None,
    };
    for (k, b) in g.bonds.iter().enumerate() {
        let marked = marked_elem(b.b)
            .or(marked_elem(b.a))
            .is_some_and(|e| super::begin_mark(&mut svg, scene, &scene.elems[e]));
        let (pa, pb) = (pos[b.a], pos[b.b]);
        let stroke_at_b = b.stroke_at_b.unwrap_or(true);
        let path: Vec<(f64, f64)> = match arc_level[k] {
            Some(l) => {
                let y = -48.0 - 16.0 * l as f64;
                vec![
                    (pa.0, pa.1 - radius(b.a)),
                    (pa.0, y),
                    (pb.0, y),
                    (pb.0, pb.1 - radius(b.b)),
                ]
            }
            None => {
                let trim = |from: (f64, f64), to: (f64, f64), r: f64| {
                    let d = ((to.0 - from.0).powi(2) + (to.1 - from.1).powi(2))
                        .sqrt()
                        .max(1e-9);
                    (
                        from.0 + (to.0 - from.0) * r / d,
                        from.1 + (to.1 - from.1) * r / d,
                    )
                };
                // Elements below the line: the bond ends above their label.
                let label =
                    |v: usize, p: (f64, f64)| p.1 > 0.0 && matches!(g.vertices[v], V::Element(_));
                let rb = if label(b.b, pb) { 16.0 } else { radius(b.b) };
                let ra = if label(b.a, pa) { 16.0 } else { radius(b.a) };
                let ta = if label(b.a, pa) {
                    (pa.0, pa.1 - 12.0)
                } else {
                    pa
                };
                let tb = if label(b.b, pb) {
                    (pb.0, pb.1 - 12.0)
                } else {
                    pb
                };
                vec![
                    trim(ta, tb, ra.min(radius(b.a))),
                    trim(tb, ta, rb.min(radius(b.b))),
                ]
            }
        };
        svg.polyline(&path);
        let m = path.len();
        // The half-arrow at the receiving end, on the left of the bond's direction.
        let (tip, before) = (path[m - 1], path[m - 2]);
        let d = ((tip.0 - before.0).powi(2) + (tip.1 - before.1).powi(2))
            .sqrt()
            .max(1e-9);
        let (ux, uy) = ((tip.0 - before.0) / d, (tip.1 - before.1) / d);
        let barb = (tip.0 - 9.0 * ux + 6.0 * uy, tip.1 - 9.0 * uy - 6.0 * ux);
        svg.line(tip, barb);
        // The causal stroke: across the bond, at the end that takes effort.
        let (end, next) = if stroke_at_b {
            (path[m - 1], path[m - 2])
        } else {
            (path[0], path[1])
        };
        let d = ((next.0 - end.0).powi(2) + (next.1 - end.1).powi(2))
            .sqrt()
            .max(1e-9);
        let (vx, vy) = ((next.0 - end.0) / d, (next.1 - end.1) / d);
        svg.stroke_line(
            (end.0 - 7.0 * vy, end.1 + 7.0 * vx),
            (end.0 + 7.0 * vy, end.1 - 7.0 * vx),
            INK,
            2.0,
            "",
        );
        if marked {
            super::end_mark(&mut svg);
        }
    }
    for v in 0..n {
        if !g.alive[v] {
            continue;
        }
        let (text, caption) = vertex_label(v);
        let p = pos[v];
        let marked =
            marked_elem(v).is_some_and(|e| super::begin_mark(&mut svg, scene, &scene.elems[e]));
        match g.vertices[v] {
            V::Zero | V::One => {
                svg.text((p.0, p.1 + 5.0), &text, 15.0, "middle");
                if !caption.is_empty() {
                    svg.text_styled(
                        (p.0, p.1 + 26.0),
                        &caption,
                        SMALL,
                        "middle",
                        FAINT,
                        "italic",
                    );
                }
            }
            V::Port(e) => {
                svg.text((p.0, p.1 + 5.0), &text, 14.0, "middle");
                // Name and ratio above; beside a raised bond's end when one comes in from above.
                let el = &scene.elems[e];
                let (x, anchor) = if arc_end[v] {
                    (p.0 - 8.0, "end")
                } else {
                    (p.0, "middle")
                };
                svg.text_styled((x, p.1 - 28.0), &el.name, SMALL, anchor, INK, "");
                svg.text_styled((x, p.1 - 16.0), &el.analog, SMALL, anchor, FAINT, "");
                if let Some(note) = scene.note_of(el) {
                    svg.text_styled((x, p.1 - 40.0), note, SMALL, anchor, INK, "");
                }
            }
            V::Element(e) => {
                let el = &scene.elems[e];
                let red = derivative.contains(&e);
                let (a, b) = leaf_text(el);
                let colour = if red { ACCENT } else { INK };
                if on_spine(v) && p.1 == 0.0 {
                    svg.text_styled((p.0, p.1 + 5.0), &a, FONT, "middle", colour, "");
                    svg.text_styled((p.0, p.1 + 19.0), &b, SMALL, "middle", FAINT, "");
                } else {
                    svg.text_styled((p.0, p.1 + 4.0), &a, FONT, "middle", colour, "");
                    svg.text_styled((p.0, p.1 + 18.0), &b, SMALL, "middle", FAINT, "");
                    if red {
                        svg.text_styled(
                            (p.0, p.1 + 31.0),
                            "derivative causality",
                            SMALL,
                            "middle",
                            ACCENT,
                            "italic",
                        );
                    }
                }
                if let Some(note) = scene.note_of(el) {
                    let y = if red { 44.0 } else { 31.0 };
                    svg.text_styled((p.0, p.1 + y), note, SMALL, "middle", INK, "");
                }
            }
        }
        if marked {
            super::end_mark(&mut svg);
        }
    }
    let top = -64.0 - 16.0 * levels.iter().map(|l| l.0 + 1).max().unwrap_or(0) as f64;
    super::draw_title(&mut svg, scene, top);
    let names: Vec<&str> = derivative
        .iter()
        .map(|&e| scene.elems[e].name.as_str())
        .collect();
    let note = match (derivative.is_empty(), scene.dummy_states.is_empty()) {
        (true, _) => "bond graph: every storage element in integral causality".to_string(),
        (false, false) => format!(
            "bond graph: {} in derivative causality (red): the model is of index 2, and bondsim differentiates its constraint",
            names.join(", ")
        ),
        (false, true) => format!(
            "bond graph: {} in derivative causality (red): its energy is tied to another storage element's; bondsim's nodal equations share that state, so nothing is differentiated",
            names.join(", ")
        ),
    };
    let mut note = note;
    if scene.nodes.iter().any(|n| !n.domain.carries_power()) {
        note.push_str(
            "; thermal bonds are pseudo-bonds: temperature times heat flow is not a power",
        );
    }
    svg.text_styled((0.0, top), &note, SMALL, "start", FAINT, "");
    svg
}

//! The ladder layout and its three renderings: the mobility-analog circuit, the impedance-analog
//! circuit (of the dual scene [`super::impedance`] makes) and the mechanical schematic.
//!
//! Contract: the nodes are walked depth-first from the first source; each node is a stretch of
//! the top rail, its elements to ground hang below it (shunts), an element between two nodes
//! sits on the rail between their stretches (series), and a two-port joins the stretches of its
//! two nodes with its own ground on each side. A node whose stretch is interrupted by a side
//! branch is joined over it by a raised wire (a "bridge"); elements that close a loop are drawn
//! apart with their nodes' names on their ends. Widths come from the labels, so no two labels
//! share space.
//!
//! `mod.rs` holds the walk, the widths and the placing of every slot, rails and bridges;
//! `symbols.rs` the elements' symbols, the grounds and the boxes around a component's elements.

mod symbols;

use super::svg::{Svg, ACCENT, FAINT, INK};
use super::{text_width, Elem, Physical, Scene, Term};
use crate::components::Domain;
use symbols::{ground_rails, group_boxes, shunt, two_port, two_terminal};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    Circuit,
    /// A circuit drawn from the dual scene: the same symbols, the impedance reading's words.
    Impedance,
    Mechanical,
}

#[derive(Clone, Copy, Debug)]
enum Kind {
    Label(usize),
    /// An element from `node` to ground; `flipped`: written ground-to-node.
    Shunt {
        e: usize,
        node: usize,
        flipped: bool,
    },
    Series {
        e: usize,
        left: usize,
        right: usize,
        flipped: bool,
    },
    /// An element in parallel with the `Series` slot before it (same two nodes), drawn on a
    /// raised branch at `level` over it.
    Parallel {
        e: usize,
        level: usize,
        flipped: bool,
    },
    /// `flipped`: the element's secondary is on the left.
    TwoPort {
        e: usize,
        left: usize,
        right: usize,
        flipped: bool,
    },
    /// An element whose nodes are drawn elsewhere: its ends carry their nodes' names.
    Loose(usize),
    Gap,
}

struct Slot {
    kind: Kind,
    x: f64,
    w: f64,
}

const FONT: f64 = 12.0;
const SMALL: f64 = 10.0;
/// The ground rail, below the node rail at y = 0.
const BOTTOM: f64 = 120.0;
const MID: f64 = 60.0;
const BODY: f64 = 22.0;
/// Baseline of a series element's name, clear of its symbol (13 px either side of the rail).
const SERIES_LABEL: f64 = -30.0;
/// Height of each raised branch of parallel elements.
const PARALLEL: f64 = 56.0;

fn label_width(scene: &Scene, e: &Elem, style: Style) -> f64 {
    let mut w = text_width(&e.name, FONT).max(text_width(value_text(e, style), SMALL));
    if scene.in_derivative_causality(e) {
        w = w.max(text_width(DERIVATIVE, SMALL));
    }
    if let Some(note) = scene.note_of(e) {
        w = w.max(text_width(note, SMALL));
    }
    w
}

const DERIVATIVE: &str = "derivative causality";

fn value_text(e: &Elem, style: Style) -> &str {
    match style {
        Style::Mechanical if !e.physical_value.is_empty() => &e.physical_value,
        _ => &e.analog,
    }
}

/// The walk: slots in drawing order.
fn sequence(scene: &Scene) -> Vec<Kind> {
    let n = scene.nodes.len();
    let mut shunts: Vec<Vec<(usize, bool)>> = vec![Vec::new(); n];
    let mut edges: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut loose = Vec::new();
    for (k, e) in scene.elems.iter().enumerate() {
        if e.is_two_port() {
            match (e.terms[0], e.terms[2]) {
                (Term::Node(a), Term::Node(b)) if a != b => {
                    edges[a].push(k);
                    edges[b].push(k);
                }
                _ => loose.push(k),
            }
            continue;
        }
        match (e.terms[0], e.terms[1]) {
            (Term::Node(a), Term::Ground) => shunts[a].push((k, false)),
            (Term::Ground, Term::Node(b)) => shunts[b].push((k, true)),
            (Term::Node(a), Term::Node(b)) if a != b => {
                edges[a].push(k);
                edges[b].push(k);
            }
            _ => loose.push(k),
        }
    }
    // The layout hint's nodes first, at every node.
    for (u, list) in edges.iter_mut().enumerate() {
        list.sort_by_key(|&k| {
            let e = &scene.elems[k];
            let ends = if e.is_two_port() {
                [e.terms[0], e.terms[2]]
            } else {
                [e.terms[0], e.terms[1]]
            };
            ends.iter()
                .filter_map(|t| match t {
                    Term::Node(i) if *i != u => Some(scene.rank(*i)),
                    _ => None,
                })
                .min()
                .unwrap_or(usize::MAX)
        });
    }
    // Sources first at their node: the picture reads from what drives it.
    for s in &mut shunts {
        s.sort_by_key(|&(k, _)| (!scene.elems[k].is_source(), k));
    }
    let mut starts: Vec<usize> = scene.order.clone();
    starts.extend(
        scene
            .elems
            .iter()
            .filter(|e| e.is_source())
            .filter_map(|e| {
                e.terms.iter().find_map(|t| match t {
                    Term::Node(i) => Some(*i),
                    Term::Ground => None,
                })
            }),
    );
    starts.extend(0..n);
    let mut visited = vec![false; n];
    let mut used = vec![false; scene.elems.len()];
    let mut out = Vec::new();
    for start in starts {
        if visited[start] {
            continue;
        }
        if !out.is_empty() {
            out.push(Kind::Gap);
        }
        let mut closing = Vec::new();
        let enter = |u: usize, out: &mut Vec<Kind>, visited: &mut Vec<bool>| {
            visited[u] = true;
            if !scene.nodes[u].internal {
                out.push(Kind::Label(u));
            }
            for &(e, flipped) in &shunts[u] {
                out.push(Kind::Shunt {
                    e,
                    node: u,
                    flipped,
                });
            }
        };
        enter(start, &mut out, &mut visited);
        // An explicit stack: a chain of 10^4 masses must not overflow the call stack.
        let mut stack = vec![(start, 0usize)];
        while let Some(top) = stack.last_mut() {
            let (u, next) = *top;
            let Some(&k) = edges[u].get(next) else {
                stack.pop();
                continue;
            };
            top.1 += 1;
            if used[k] {
                continue;
            }
            used[k] = true;
            let e = &scene.elems[k];
            let (a, b) = if e.is_two_port() {
                (e.terms[0], e.terms[2])
            } else {
                (e.terms[0], e.terms[1])
            };
            let (Term::Node(a), Term::Node(b)) = (a, b) else {
                continue;
            };
            let (other, flipped) = if a == u { (b, false) } else { (a, true) };
            if visited[other] {
                closing.push(k);
                continue;
            }
            out.push(if e.is_two_port() {
                Kind::TwoPort {
                    e: k,
                    left: u,
                    right: other,
                    flipped,
                }
            } else {
                Kind::Series {
                    e: k,
                    left: u,
                    right: other,
                    flipped,
                }
            });
            if !e.is_two_port() {
                // Elements between the same two nodes (a spring and its damper) side by side.
                let mut level = 0;
                for &j in &edges[u] {
                    let f = &scene.elems[j];
                    if used[j] || f.is_two_port() {
                        continue;
                    }
                    let pair = (f.terms[0], f.terms[1]);
                    let same = pair == (Term::Node(u), Term::Node(other));
                    if same || pair == (Term::Node(other), Term::Node(u)) {
                        used[j] = true;
                        level += 1;
                        out.push(Kind::Parallel {
                            e: j,
                            level,
                            flipped: !same,
                        });
                    }
                }
            }
            enter(other, &mut out, &mut visited);
            stack.push((other, 0));
        }
        out.extend(closing.into_iter().map(Kind::Loose));
    }
    if !loose.is_empty() {
        out.push(Kind::Gap);
        out.extend(loose.into_iter().map(Kind::Loose));
    }
    out
}

fn width(scene: &Scene, k: Kind, style: Style) -> f64 {
    match k {
        Kind::Label(u) => text_width(&node_label(scene, u, style), SMALL) + 14.0,
        Kind::Shunt { e, .. } => 44.0 + label_width(scene, &scene.elems[e], style),
        Kind::Series { e, .. } | Kind::Parallel { e, .. } => {
            (label_width(scene, &scene.elems[e], style) + 24.0).max(70.0)
        }
        Kind::TwoPort { e, .. } => (label_width(scene, &scene.elems[e], style) + 24.0).max(100.0),
        Kind::Loose(e) => (label_width(scene, &scene.elems[e], style) + 24.0).max(70.0) + 60.0,
        Kind::Gap => 40.0,
    }
}

fn node_label(scene: &Scene, u: usize, style: Style) -> String {
    let n = &scene.nodes[u];
    let var = match (n.domain, style) {
        (Domain::Electrical, _) => "v",
        (Domain::Translational, Style::Impedance) => "F",
        (Domain::Rotational, Style::Impedance) => "T",
        (Domain::Translational, _) => "v",
        (Domain::Rotational, _) => "w",
        (Domain::Thermal, _) => "T",
    };
    format!("{} ({var})", n.name)
}

/// Where a slot touches the rail: (node, x).
fn attachments(s: &Slot) -> Vec<(usize, f64)> {
    match s.kind {
        Kind::Label(u) => vec![(u, s.x), (u, s.x + s.w)],
        Kind::Shunt { node, .. } => vec![(node, s.x + 16.0)],
        Kind::Series { left, right, .. } | Kind::TwoPort { left, right, .. } => {
            vec![(left, s.x), (right, s.x + s.w)]
        }
        Kind::Parallel { .. } | Kind::Loose(_) | Kind::Gap => vec![],
    }
}

struct Bridge {
    from: f64,
    to: f64,
    level: usize,
    domain: Domain,
}

pub fn draw(scene: &Scene, style: Style) -> Svg {
    let mut slots: Vec<Slot> = Vec::new();
    let mut x = 0.0;
    for k in sequence(scene) {
        let w = width(scene, k, style);
        if let Kind::Parallel { .. } = k {
            // Over the series element it parallels: the bundle takes the widest one's width.
            let base = slots
                .iter()
                .rposition(|s| matches!(s.kind, Kind::Series { .. }))
                .unwrap_or(0);
            if let Some(series) = slots.get(base).map(|s| (s.x, s.w)) {
                let wide = series.1.max(w);
                x += wide - series.1;
                for s in &mut slots[base..] {
                    s.w = wide;
                }
                slots.push(Slot {
                    kind: k,
                    x: series.0,
                    w: wide,
                });
            }
            continue;
        }
        slots.push(Slot { kind: k, x, w });
        x += w;
    }
    let parallel_levels = slots
        .iter()
        .filter_map(|s| match s.kind {
            Kind::Parallel { level, .. } => Some(level),
            _ => None,
        })
        .max()
        .unwrap_or(0);
    let mut svg = Svg::new();
    let heading = match style {
        Style::Circuit => "mobility-analog circuit (velocity = voltage, force = current)",
        Style::Impedance => "impedance-analog circuit (force = voltage, velocity = current)",
        Style::Mechanical => "mechanical schematic",
    };

    // Rails and bridges.
    let mut at: Vec<Vec<f64>> = vec![Vec::new(); scene.nodes.len()];
    let mut all: Vec<(f64, usize)> = Vec::new();
    for s in &slots {
        for (u, x) in attachments(s) {
            at[u].push(x);
            all.push((x, u));
        }
    }
    let mut bridges: Vec<Bridge> = Vec::new();
    for (u, xs) in at.iter_mut().enumerate() {
        xs.sort_by(f64::total_cmp);
        let domain = scene.nodes[u].domain;
        for pair in xs.windows(2) {
            let (a, b) = (pair[0], pair[1]);
            let interrupted = all
                .iter()
                .any(|&(x, v)| v != u && x > a + 1e-9 && x < b - 1e-9);
            if interrupted {
                bridges.push(Bridge {
                    from: a,
                    to: b,
                    level: 0,
                    domain,
                });
            } else {
                rail(&mut svg, (a, 0.0), (b, 0.0), domain, style);
            }
        }
    }
    // Shorter bridges nest under longer ones.
    let mut order: Vec<usize> = (0..bridges.len()).collect();
    order.sort_by(|&i, &j| {
        (bridges[i].to - bridges[i].from).total_cmp(&(bridges[j].to - bridges[j].from))
    });
    for (n, &i) in order.iter().enumerate() {
        let mut level = 0;
        while order[..n].iter().any(|&j| {
            bridges[j].level == level
                && bridges[j].from < bridges[i].to
                && bridges[i].from < bridges[j].to
        }) {
            level += 1;
        }
        bridges[i].level = level;
    }
    let bridge_base = if style == Style::Mechanical {
        -72.0
    } else {
        -50.0
    } - PARALLEL * parallel_levels as f64;
    for b in &bridges {
        let y = bridge_base - 14.0 * b.level as f64;
        for seg in [
            ((b.from, 0.0), (b.from, y)),
            ((b.from, y), (b.to, y)),
            ((b.to, y), (b.to, 0.0)),
        ] {
            rail(&mut svg, seg.0, seg.1, b.domain, style);
        }
        svg.circle((b.from, 0.0), 2.5, INK);
        svg.circle((b.to, 0.0), 2.5, INK);
    }

    ground_rails(&mut svg, scene, &slots, style);

    for s in &slots {
        let drawn = match s.kind {
            Kind::Shunt { e, .. }
            | Kind::Series { e, .. }
            | Kind::Parallel { e, .. }
            | Kind::TwoPort { e, .. }
            | Kind::Loose(e) => Some(e),
            Kind::Label(_) | Kind::Gap => None,
        };
        let marked = drawn.is_some_and(|e| super::begin_mark(&mut svg, scene, &scene.elems[e]));
        match s.kind {
            Kind::Label(u) => {
                svg.text_styled(
                    (s.x + 5.0, -6.0),
                    &node_label(scene, u, style),
                    SMALL,
                    "start",
                    FAINT,
                    "italic",
                );
            }
            Kind::Shunt { e, node, flipped } => {
                let el = &scene.elems[e];
                let cx = s.x + 16.0;
                if at[node].last().is_some_and(|&l| l > cx + 1e-9)
                    && at[node].first().is_some_and(|&f| f < cx - 1e-9)
                {
                    svg.circle((cx, 0.0), 2.5, INK);
                }
                shunt(&mut svg, el, (cx, 0.0), flipped, style);
                let ty = if style == Style::Mechanical && el.physical == Physical::Mass {
                    52.0
                } else {
                    MID - 4.0
                };
                elem_label(&mut svg, scene, el, (cx + 24.0, ty), "start", style, false);
            }
            Kind::Parallel { e, level, flipped } => {
                let el = &scene.elems[e];
                let y = -PARALLEL * level as f64;
                let (x0, x1) = (s.x, s.x + s.w);
                rail(&mut svg, (x0, 0.0), (x0, y), scene.domain_of(el, 0), style);
                rail(&mut svg, (x1, 0.0), (x1, y), scene.domain_of(el, 0), style);
                svg.circle((x0, 0.0), 2.5, INK);
                svg.circle((x1, 0.0), 2.5, INK);
                let (a, b) = if flipped {
                    ((x1, y), (x0, y))
                } else {
                    ((x0, y), (x1, y))
                };
                two_terminal(&mut svg, el, a, b, style);
                elem_label(
                    &mut svg,
                    scene,
                    el,
                    ((x0 + x1) / 2.0, y + SERIES_LABEL),
                    "middle",
                    style,
                    true,
                );
            }
            Kind::Series { e, flipped, .. } => {
                let el = &scene.elems[e];
                let (a, b) = if flipped {
                    ((s.x + s.w, 0.0), (s.x, 0.0))
                } else {
                    ((s.x, 0.0), (s.x + s.w, 0.0))
                };
                two_terminal(&mut svg, el, a, b, style);
                elem_label(
                    &mut svg,
                    scene,
                    el,
                    (s.x + s.w / 2.0, SERIES_LABEL),
                    "middle",
                    style,
                    true,
                );
            }
            Kind::TwoPort { e, flipped, .. } => {
                let el = &scene.elems[e];
                two_port(&mut svg, scene, el, s, flipped, style);
                let y = if style == Style::Mechanical {
                    -46.0
                } else {
                    -22.0
                };
                elem_label(
                    &mut svg,
                    scene,
                    el,
                    (s.x + s.w / 2.0, y),
                    "middle",
                    style,
                    true,
                );
            }
            Kind::Loose(e) => {
                let el = &scene.elems[e];
                let (x0, x1) = (s.x + 30.0, s.x + s.w - 30.0);
                if el.is_two_port() {
                    elem_label(
                        &mut svg,
                        scene,
                        el,
                        ((x0 + x1) / 2.0, -22.0),
                        "middle",
                        style,
                        true,
                    );
                    let names = [0, 1, 2, 3].map(|k| scene.node_name(el.terms[k]).to_string());
                    svg.rect((x0, 20.0), x1 - x0, 60.0, "white", "");
                    svg.glyph(((x0 + x1) / 2.0, 54.0), el.bond, FONT);
                    for (k, (px, py)) in [(x0, 30.0), (x0, 70.0), (x1, 30.0), (x1, 70.0)]
                        .into_iter()
                        .enumerate()
                    {
                        let anchor = if k < 2 { "end" } else { "start" };
                        let dx = if k < 2 { -4.0 } else { 4.0 };
                        svg.text_styled(
                            (px + dx, py + 4.0),
                            &names[k],
                            SMALL,
                            anchor,
                            FAINT,
                            "italic",
                        );
                    }
                } else {
                    two_terminal(&mut svg, el, (x0, 0.0), (x1, 0.0), style);
                    elem_label(
                        &mut svg,
                        scene,
                        el,
                        ((x0 + x1) / 2.0, SERIES_LABEL),
                        "middle",
                        style,
                        true,
                    );
                    svg.text_styled(
                        (x0 - 3.0, 4.0),
                        scene.node_name(el.terms[0]),
                        SMALL,
                        "end",
                        FAINT,
                        "italic",
                    );
                    svg.text_styled(
                        (x1 + 3.0, 4.0),
                        scene.node_name(el.terms[1]),
                        SMALL,
                        "start",
                        FAINT,
                        "italic",
                    );
                }
            }
            Kind::Gap => {}
        }
        if marked {
            super::end_mark(&mut svg);
        }
    }
    group_boxes(&mut svg, scene, &slots, style);
    let top =
        bridge_base - 14.0 - 14.0 * bridges.iter().map(|b| b.level + 1).max().unwrap_or(0) as f64;
    super::draw_title(&mut svg, scene, top);
    svg.text_styled((0.0, top), heading, SMALL, "start", FAINT, "");
    svg
}

fn rail(svg: &mut Svg, a: (f64, f64), b: (f64, f64), domain: Domain, style: Style) {
    if style == Style::Mechanical && domain != Domain::Electrical {
        svg.stroke_line(a, b, INK, 3.0, "");
    } else {
        svg.line(a, b);
    }
}

/// The element's name, value and any notes from `at` down; a label `above` its symbol (a
/// series element's) moves up by its extra lines instead, clear of the symbol.
fn elem_label(
    svg: &mut Svg,
    scene: &Scene,
    el: &Elem,
    at: (f64, f64),
    anchor: &str,
    style: Style,
    above: bool,
) {
    let extra =
        usize::from(scene.in_derivative_causality(el)) + usize::from(scene.note_of(el).is_some());
    let at = if above {
        (at.0, at.1 - 12.0 * extra as f64)
    } else {
        at
    };
    svg.text(at, &el.name, FONT, anchor);
    svg.text_styled(
        (at.0, at.1 + 13.0),
        value_text(el, style),
        SMALL,
        anchor,
        FAINT,
        "",
    );
    let mut y = at.1 + 25.0;
    if scene.in_derivative_causality(el) {
        svg.text_styled((at.0, y), DERIVATIVE, SMALL, anchor, ACCENT, "italic");
        y += 12.0;
    }
    if let Some(note) = scene.note_of(el) {
        svg.text_styled((at.0, y), note, SMALL, anchor, INK, "");
    }
}

//! `bondsim draw`: the model as a picture, in four views: the mobility-analog circuit, the
//! impedance-analog circuit, the mechanical schematic and the bond graph, each an SVG a person
//! can read.
//!
//! Contract: pure functions from a compiled model to SVG text, deterministic (component order
//! decides every tie). Every component is first read as drawing elements ([`Elem`]: one-ports
//! and two-ports, a DC motor as its winding, coupling and rotor, a Scotch-yoke as two modulated
//! transformers), each with its element in both analogies; [`ladder`] lays those out as a ladder
//! along the nodes (circuit and mechanical views); [`impedance`] turns the mechanical parts of
//! the scene into their dual, which the ladder draws as the impedance-analog circuit;
//! [`bondgraph`] builds junctions, bonds and causality from the same elements. [`Highlights`]
//! colour named components in any view (for `diff`). Layout is
//! automatic: a depth-first walk of the nodes from the first source; a node reached again after
//! a side branch is joined by a wire drawn over that branch. It does not read layout hints yet,
//! and very large models make very wide pictures.
//!
//! `mod.rs` holds the entry points, the highlights, the title and the text measures; `scene.rs`
//! the scene and its element types, `elements.rs` how each component reads as elements.

pub mod bondgraph;
mod elements;
pub mod impedance;
pub mod ladder;
mod scene;
mod svg;

pub(crate) use elements::{inverse, value};
pub use scene::{Elem, NodeInfo, Physical, Scene, Symbol, Term};

use std::collections::{BTreeMap, BTreeSet};

use crate::analysis::Prepared;

/// Which picture.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum View {
    /// The mobility-analog circuit (velocity = voltage, force = current).
    Circuit,
    /// The impedance-analog circuit (force = voltage, velocity = current).
    Impedance,
    Mechanical,
    BondGraph,
}

/// Components to mark in a drawing, by component name (a subsystem's parts by their dotted
/// names): `added` green, `removed` grey and dashed (a removed component is one the model being
/// drawn has), `changed` orange with its note (`k: 1 kN/m -> 2 kN/m`) under its label.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Highlights {
    pub added: BTreeSet<String>,
    pub removed: BTreeSet<String>,
    pub changed: BTreeMap<String, String>,
}

/// How one component is highlighted.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Mark {
    Added,
    Removed,
    Changed(String),
}

impl Mark {
    fn pen(&self) -> svg::Pen {
        match self {
            Mark::Added => svg::Pen {
                colour: svg::ADDED,
                dash: "",
            },
            Mark::Removed => svg::Pen {
                colour: svg::REMOVED,
                dash: "5 3",
            },
            Mark::Changed(_) => svg::Pen {
                colour: svg::CHANGED,
                dash: "",
            },
        }
    }

    fn class(&self) -> &'static str {
        match self {
            Mark::Added => "added",
            Mark::Removed => "removed",
            Mark::Changed(_) => "changed",
        }
    }

    /// The note drawn under a changed component's label.
    pub fn note(&self) -> Option<&str> {
        match self {
            Mark::Changed(n) => Some(n),
            _ => None,
        }
    }
}

impl Highlights {
    pub fn is_empty(&self) -> bool {
        self.added.is_empty() && self.removed.is_empty() && self.changed.is_empty()
    }

    /// A component named in several sets is marked by the first of added, removed, changed.
    pub fn mark(&self, component: &str) -> Option<Mark> {
        if self.added.contains(component) {
            Some(Mark::Added)
        } else if self.removed.contains(component) {
            Some(Mark::Removed)
        } else {
            self.changed
                .get(component)
                .map(|n| Mark::Changed(n.clone()))
        }
    }
}

/// The picture of `p` in `view`, as an SVG document.
pub fn draw(p: &Prepared, view: View) -> String {
    render(Scene::of(p), view).finish()
}

/// The picture of `p` in `view` with the components `h` names marked, and a legend entry for
/// each kind of mark it uses. Names of components `p` does not have are ignored.
/// [`draw`] with every element in a group naming its component (`<g data-component=NAME
/// class="element">`): the workbench's pictures, which it colours and moves by a run's values.
pub fn draw_grouped(p: &Prepared, view: View) -> String {
    render(Scene::of(p).grouped(), view).finish()
}

pub fn draw_highlighted(p: &Prepared, view: View, h: &Highlights) -> String {
    render(Scene::of(p).highlighted(h), view).finish()
}

/// Texts in the picture that overlap another text or a symbol (none, on a picture that reads
/// well): the check the tests run on every shipped model.
pub fn collisions(p: &Prepared, view: View) -> Vec<(String, String)> {
    render(Scene::of(p), view).collisions()
}

/// [`collisions`] of the highlighted picture.
pub fn collisions_highlighted(p: &Prepared, view: View, h: &Highlights) -> Vec<(String, String)> {
    render(Scene::of(p).highlighted(h), view).collisions()
}

/// The components the bond graph leaves in derivative causality.
pub fn derivative_causality(p: &Prepared) -> Vec<String> {
    let scene = Scene::of(p);
    bondgraph::derivative_elements(&scene)
        .into_iter()
        .map(|e| scene.elems[e].name.clone())
        .collect()
}

fn render(scene: Scene, view: View) -> svg::Svg {
    let mut svg = match view {
        View::Circuit => ladder::draw(&scene, ladder::Style::Circuit),
        View::Mechanical => ladder::draw(&scene, ladder::Style::Mechanical),
        View::BondGraph => bondgraph::draw(&scene),
        View::Impedance => {
            let dual = impedance::dual(&scene);
            let mut svg = ladder::draw(&dual.scene, ladder::Style::Impedance);
            impedance::legend(&mut svg, &dual);
            svg
        }
    };
    highlight_legend(&mut svg, &scene);
    svg
}

/// One line per kind of mark the picture uses, under everything drawn.
fn highlight_legend(svg: &mut svg::Svg, scene: &Scene) {
    let mut used: Vec<Mark> = Vec::new();
    for m in scene.marks.iter().flatten() {
        let kind = match m {
            Mark::Changed(_) => Mark::Changed(String::new()),
            other => other.clone(),
        };
        if !used.contains(&kind) {
            used.push(kind);
        }
    }
    used.sort_by_key(|m| match m {
        Mark::Added => 0,
        Mark::Removed => 1,
        Mark::Changed(_) => 2,
    });
    let (left, bottom) = svg.bottom_left();
    for (k, m) in used.iter().enumerate() {
        let y = bottom + 22.0 + 16.0 * k as f64;
        let text = match m {
            Mark::Added => "added",
            Mark::Removed => "removed",
            Mark::Changed(_) => "changed (old -> new beside its label)",
        };
        svg.begin_group("legend", m.class());
        svg.set_pen(Some(m.pen()));
        svg.stroke_line((left, y - 4.0), (left + 28.0, y - 4.0), svg::INK, 2.4, "");
        svg.text_styled((left + 36.0, y), text, 10.0, "start", svg::INK, "");
        svg.set_pen(None);
        svg.end_group();
    }
}

/// Opens the group of a marked element's component, with its mark's pen, and says whether it
/// did: [`end_mark`] closes it. Unmarked elements are drawn as `draw` draws them.
fn begin_mark(svg: &mut svg::Svg, scene: &Scene, e: &Elem) -> bool {
    let mark = scene.mark_of(e);
    if mark.is_none() && !scene.grouped {
        return false;
    }
    let name = scene
        .components
        .get(e.component)
        .map_or(e.name.as_str(), |s| s.as_str());
    match mark {
        Some(mark) => {
            svg.begin_group(name, mark.class());
            svg.set_pen(Some(mark.pen()));
        }
        None => svg.begin_group(name, "element"),
    }
    true
}

fn end_mark(svg: &mut svg::Svg) {
    svg.set_pen(None);
    svg.end_group();
}

/// The model's name and description, ending just above `top` (where the view's caption goes).
fn draw_title(svg: &mut svg::Svg, scene: &Scene, top: f64) {
    let title = title_lines(scene, 110);
    for (k, line) in title.iter().enumerate() {
        let y = top - 18.0 - 16.0 * (title.len() - 1 - k) as f64;
        if k == 0 {
            svg.text((0.0, y), line, 14.0, "start");
        } else {
            svg.text_styled((0.0, y), line, 12.0, "start", svg::INK, "");
        }
    }
}

/// The title lines: the model's name, and its description wrapped to `width` characters.
pub fn title_lines(scene: &Scene, width: usize) -> Vec<String> {
    let mut lines = vec![scene.name.clone()];
    let mut line = String::new();
    for word in scene.description.split_whitespace() {
        if !line.is_empty() && line.len() + word.len() + 1 > width {
            lines.push(std::mem::take(&mut line));
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(word);
    }
    if !line.is_empty() {
        lines.push(line);
    }
    lines
}

/// Width of `text` in pixels at `size`, from DejaVu Sans's advance widths (the font the SVGs
/// ask for first), rounded up: labels must not touch, and no font metrics are at hand.
pub fn text_width(text: &str, size: f64) -> f64 {
    text.chars()
        .map(|ch| match ch {
            'i' | 'l' | 'j' | '\'' | '|' => 0.28,
            '.' | ',' | ' ' | ':' | ';' | '!' => 0.32,
            'f' | 't' | '/' | '(' | ')' | '[' | ']' | '-' => 0.4,
            'r' => 0.42,
            'I' | 'J' => 0.3,
            'm' => 0.98,
            'w' | 'W' | 'M' => 0.86,
            '=' | '+' | '^' | '<' | '>' => 0.84,
            'A'..='Z' | 'Ω' => 0.75,
            _ => 0.64,
        })
        .sum::<f64>()
        * size
}

/// Units as a drawing shows them: `1.94 Ω`, `45 µH`, `0.2 mN·m`.
pub fn pretty(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let chars: Vec<char> = text.chars().collect();
    let mut i = 0;
    while i < chars.len() {
        let rest: String = chars[i..].iter().take(3).collect();
        if rest == "ohm" {
            out.push('Ω');
            i += 3;
            continue;
        }
        // A `u` prefix right after a number and a space: `45 uH`.
        if chars[i] == 'u'
            && i >= 2
            && chars[i - 1] == ' '
            && chars[i - 2].is_ascii_digit()
            && chars.get(i + 1).is_some_and(|c| c.is_ascii_alphabetic())
        {
            out.push('µ');
            i += 1;
            continue;
        }
        out.push(chars[i]);
        i += 1;
    }
    out
}

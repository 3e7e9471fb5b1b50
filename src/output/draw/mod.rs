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

pub mod bondgraph;
pub mod impedance;
pub mod ladder;
mod svg;

use std::collections::{BTreeMap, BTreeSet};

use crate::analysis::Prepared;
use crate::components::Domain;
use crate::validate::{Component, NodeRef, PValue};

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

/// The symbol an element is drawn with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Symbol {
    Resistor,
    /// Friction: a resistor whose value depends on the motion.
    NonlinearResistor,
    Capacitor,
    Inductor,
    AcrossSource,
    ThroughSource,
    Transformer,
    /// A transformer whose ratio depends on the motion (the Scotch-yoke).
    ModulatedTransformer,
    Gyrator,
    /// A user-defined component that says nothing of what it is: a labelled box.
    Box,
}

/// What the element is in the mechanical world, for the mechanical view.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Physical {
    Mass,
    Spring,
    Damper,
    Friction,
    Force,
    Velocity,
    /// An electrical element (drawn with its circuit symbol in every view).
    Electrical,
    Lever,
    RackPinion,
    Gear,
    Crank,
    Motor,
}

/// A terminal of an element.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Term {
    Ground,
    Node(usize),
}

#[derive(Clone, Debug)]
pub struct NodeInfo {
    pub name: String,
    pub domain: Domain,
    /// Inside a component (between a motor's winding resistance and inductance): not labelled.
    pub internal: bool,
}

/// One drawable element: a one-port (`terms` = [a, b]) or a two-port ([a1, b1, a2, b2]).
#[derive(Clone, Debug)]
pub struct Elem {
    pub component: usize,
    pub symbol: Symbol,
    pub physical: Physical,
    /// Bond-graph letter: R, C, I, Se, Sf, TF, MTF, GY.
    pub bond: &'static str,
    /// `cutter`, or `motor R` for a part of a component.
    pub name: String,
    /// The analog element's value: `C = m = 3 mF`.
    pub analog: String,
    /// The value as the mechanical engineer writes it: `m = 3 g`.
    pub physical_value: String,
    pub terms: Vec<Term>,
    /// The unknown that holds this storage element's state (`v(cut)`, `springs.f`), to mark the
    /// ones the index reduction put in derivative causality.
    pub state: Option<String>,
    /// Its element in the impedance analogy (filled by [`Scene::of`]).
    pub impedance: Option<impedance::Reading>,
}

impl Elem {
    pub fn is_two_port(&self) -> bool {
        self.terms.len() == 4
    }
    pub fn is_source(&self) -> bool {
        matches!(self.symbol, Symbol::AcrossSource | Symbol::ThroughSource)
    }
}

/// The model as drawing elements over a node table (the model's nodes, then internal ones).
pub struct Scene {
    pub name: String,
    pub description: String,
    pub nodes: Vec<NodeInfo>,
    pub elems: Vec<Elem>,
    /// States whose derivative the index reduction replaced by a dummy (derivative causality).
    pub dummy_states: Vec<String>,
    /// The model's `layout.order` hint: these nodes are walked first, in this order.
    pub order: Vec<usize>,
    /// The components' names, by the index an [`Elem`] carries.
    pub components: Vec<String>,
    /// Each component's highlight, by the same index.
    pub marks: Vec<Option<Mark>>,
    /// Every element drawn inside a group naming its component (`class="element"` when it
    /// is not marked), for the workbench to colour and move; off for files, whose pictures
    /// stay as they were.
    pub grouped: bool,
}

impl Scene {
    pub fn of(p: &Prepared) -> Scene {
        let m = &p.model;
        let mut nodes: Vec<NodeInfo> = m
            .nodes
            .iter()
            .map(|n| NodeInfo {
                name: n.name.clone(),
                domain: n.domain,
                internal: false,
            })
            .collect();
        let mut elems = Vec::new();
        for (ci, c) in m.components.iter().enumerate() {
            let first = elems.len();
            elements_of(ci, c, &m.nodes, &mut nodes, &mut elems);
            for e in &mut elems[first..] {
                e.impedance = Some(impedance::reading(c, e, &nodes));
            }
        }
        let vars = &p.reduced.dae.variables;
        let mut dummy_states: Vec<String> = p
            .reduced
            .dummies
            .iter()
            .filter_map(|d| {
                let v = vars.get(d.var)?;
                let of = v.der_of.and_then(|s| vars.get(s)).map(|s| s.name.clone());
                of.or_else(|| {
                    v.name
                        .strip_prefix("der(")
                        .and_then(|s| s.strip_suffix(')'))
                        .map(str::to_string)
                })
            })
            .collect();
        dummy_states.sort();
        dummy_states.dedup();
        Scene {
            name: m.name.clone(),
            description: m.description.clone().unwrap_or_default(),
            nodes,
            elems,
            dummy_states,
            order: m.layout_order.clone(),
            components: m.components.iter().map(|c| c.name.clone()).collect(),
            marks: vec![None; m.components.len()],
            grouped: false,
        }
    }

    /// The scene with every element in its component's group.
    pub fn grouped(mut self) -> Scene {
        self.grouped = true;
        self
    }

    /// The scene with the components `h` names marked.
    pub fn highlighted(mut self, h: &Highlights) -> Scene {
        self.marks = self.components.iter().map(|c| h.mark(c)).collect();
        self
    }

    /// The element's component's mark.
    pub fn mark_of(&self, e: &Elem) -> Option<&Mark> {
        self.marks.get(e.component).and_then(|m| m.as_ref())
    }

    /// A changed component's note, at its first element only (a motor's, once, at its winding).
    pub fn note_of(&self, e: &Elem) -> Option<&str> {
        let first = self.elems.iter().find(|x| x.component == e.component)?;
        if first.name != e.name {
            return None;
        }
        self.mark_of(e).and_then(|m| m.note())
    }

    /// Where a node comes in the walk: its place in `layout.order`, or after all listed ones.
    pub fn rank(&self, node: usize) -> usize {
        self.order
            .iter()
            .position(|&n| n == node)
            .unwrap_or(usize::MAX)
    }

    pub fn node_name(&self, t: Term) -> &str {
        match t {
            Term::Ground => "ground",
            Term::Node(i) => &self.nodes[i].name,
        }
    }

    /// The domain an element's terminal lives in.
    pub fn domain_of(&self, e: &Elem, k: usize) -> Domain {
        match e.terms[k] {
            Term::Node(i) => self.nodes[i].domain,
            Term::Ground => match e.terms.get(k ^ 1) {
                Some(Term::Node(i)) => self.nodes[*i].domain,
                _ => Domain::Electrical,
            },
        }
    }

    pub fn in_derivative_causality(&self, e: &Elem) -> bool {
        e.state
            .as_ref()
            .is_some_and(|s| self.dummy_states.iter().any(|d| d == s))
    }
}

/// `3 g`, or the expression as written when the value depends on the motion.
pub(crate) fn value(c: &Component, param: &str) -> Option<String> {
    let cp = c.param(param)?;
    Some(match cp.value {
        PValue::Const(v) => {
            let unit = c
                .kind
                .param(param)
                .and_then(|d| {
                    d.dim
                        .resolve(|g| c.group_domains.get(g as usize).copied().flatten())
                })
                .map(|d| crate::output::unit_of(Some(d)))
                .unwrap_or_default();
            crate::output::format_sig(v, &unit, 4)
        }
        PValue::Expr(_) => cp.text.clone(),
    })
}

/// `1/p` with the inverse unit, or `1/(expression)` when it depends on the motion.
pub(crate) fn inverse(c: &Component, param: &str) -> String {
    let Some(cp) = c.param(param) else {
        return "?".into();
    };
    match cp.value {
        PValue::Const(v) if v != 0.0 => {
            let unit = c
                .kind
                .param(param)
                .and_then(|d| {
                    d.dim
                        .resolve(|g| c.group_domains.get(g as usize).copied().flatten())
                })
                .map(|d| crate::output::unit_of(Some(crate::units::Dim([0; 5]).div(d))))
                .unwrap_or_default();
            crate::output::format_sig(1.0 / v, &unit, 4)
        }
        PValue::Const(_) => "?".into(),
        PValue::Expr(_) => format!("1/({})", cp.text),
    }
}

fn constant(c: &Component, param: &str) -> Option<f64> {
    match c.param(param)?.value {
        PValue::Const(v) => Some(v),
        PValue::Expr(_) => None,
    }
}

/// `1/k` as a value with the unit the analog element takes.
fn analog_value(c: &Component, param: &str, invert: bool, unit: &str) -> String {
    match constant(c, param) {
        Some(v) if invert && v != 0.0 => crate::output::format_sig(1.0 / v, unit, 4),
        Some(v) if !invert => crate::output::format_sig(v, unit, 4),
        _ => "(variable)".into(),
    }
}

fn elements_of(
    ci: usize,
    c: &Component,
    model_nodes: &[crate::validate::Node],
    nodes: &mut Vec<NodeInfo>,
    out: &mut Vec<Elem>,
) {
    let term = |port: &str| match c.node_of(port) {
        Some(NodeRef::Node(i)) => Term::Node(i),
        _ => Term::Ground,
    };
    let node_var = |port: &str| match c.node_of(port) {
        Some(NodeRef::Node(i)) => {
            let n = &model_nodes[i];
            Some(match n.domain {
                Domain::Rotational => format!("w({})", n.name),
                Domain::Thermal => format!("T({})", n.name),
                _ => format!("v({})", n.name),
            })
        }
        _ => None,
    };
    let v = |p: &str| value(c, p).unwrap_or_else(|| "?".into());
    let name = c.name.clone();
    let one = |symbol, physical, bond, analog: String, phys: String, state: Option<String>| Elem {
        component: ci,
        symbol,
        physical,
        bond,
        name: name.clone(),
        analog: pretty(&analog),
        physical_value: pretty(&phys),
        terms: vec![term("p"), term("n")],
        state,
        impedance: None,
    };
    use Physical as P;
    use Symbol as S;
    if c.kind.user.is_some() {
        out.extend(user_elements(c, ci, &name, &term));
        return;
    }
    let kind = c.kind.type_name;
    // A generic element on a mechanical node is the mechanical element it stands for: a
    // capacitor there stores kinetic energy (I), an inductor elastic energy (C).
    let electrical = c.port_domain("p").is_none_or(|d| d == Domain::Electrical);
    let e = match kind {
        "resistor" => one(
            S::Resistor,
            if electrical { P::Electrical } else { P::Damper },
            "R",
            format!("R = {}", v("R")),
            String::new(),
            None,
        ),
        "capacitor" => one(
            S::Capacitor,
            if electrical { P::Electrical } else { P::Mass },
            if electrical { "C" } else { "I" },
            format!("C = {}", v("C")),
            String::new(),
            node_var("p").filter(|_| term("n") == Term::Ground),
        ),
        "inductor" => one(
            S::Inductor,
            if electrical { P::Electrical } else { P::Spring },
            if electrical { "I" } else { "C" },
            format!("L = {}", v("L")),
            String::new(),
            Some(format!("{name}.i")),
        ),
        "voltage_source" => one(
            S::AcrossSource,
            if electrical {
                P::Electrical
            } else {
                P::Velocity
            },
            if electrical { "Se" } else { "Sf" },
            format!("V = {}", v("V")),
            String::new(),
            None,
        ),
        "current_source" => one(
            S::ThroughSource,
            if electrical { P::Electrical } else { P::Force },
            if electrical { "Sf" } else { "Se" },
            format!("I = {}", v("I")),
            String::new(),
            None,
        ),
        "mass" => one(
            S::Capacitor,
            P::Mass,
            "I",
            format!("C = m = {}", analog_value(c, "m", false, "F")),
            format!("m = {}", v("m")),
            node_var("p"),
        ),
        "inertia" => one(
            S::Capacitor,
            P::Mass,
            "I",
            format!("C = J = {}", analog_value(c, "J", false, "F")),
            format!("J = {}", v("J")),
            node_var("p"),
        ),
        "spring" | "torsion_spring" => one(
            S::Inductor,
            P::Spring,
            "C",
            format!("L = 1/k = {}", analog_value(c, "k", true, "H")),
            format!("k = {}", v("k")),
            Some(format!(
                "{name}.{}",
                if kind == "spring" { "f" } else { "tau" }
            )),
        ),
        "damper" => one(
            S::Resistor,
            P::Damper,
            "R",
            format!("R = 1/c = {}", analog_value(c, "c", true, "ohm")),
            format!("c = {}", v("c")),
            None,
        ),
        "rotational_damper" => one(
            S::Resistor,
            P::Damper,
            "R",
            format!("R = 1/b = {}", analog_value(c, "b", true, "ohm")),
            format!("b = {}", v("b")),
            None,
        ),
        "friction" => {
            let level = match (value(c, "mu"), value(c, "normal"), value(c, "Fc")) {
                (Some(mu), Some(n), _) => format!("mu = {mu}, N = {n}"),
                (_, _, Some(fc)) => format!("Fc = {fc}"),
                _ => value(c, "c")
                    .map(|x| format!("c = {x}"))
                    .unwrap_or_default(),
            };
            one(
                S::NonlinearResistor,
                P::Friction,
                "R",
                level.clone(),
                level,
                None,
            )
        }
        "rotational_friction" => {
            let level = format!("Tc = {}", v("Tc"));
            one(
                S::NonlinearResistor,
                P::Friction,
                "R",
                level.clone(),
                level,
                None,
            )
        }
        "force_source" => one(
            S::ThroughSource,
            P::Force,
            "Se",
            format!("I = F = {}", v("F")),
            format!("F = {}", v("F")),
            None,
        ),
        "torque_source" => one(
            S::ThroughSource,
            P::Force,
            "Se",
            format!("I = T = {}", v("T")),
            format!("T = {}", v("T")),
            None,
        ),
        "velocity_source" => one(
            S::AcrossSource,
            P::Velocity,
            "Sf",
            format!("V = v = {}", v("v")),
            format!("v = {}", v("v")),
            None,
        ),
        "speed_source" => one(
            S::AcrossSource,
            P::Velocity,
            "Sf",
            format!("V = w = {}", v("w")),
            format!("w = {}", v("w")),
            None,
        ),
        "transformer" | "gyrator" => {
            let (d1, d2) = (c.port_domain("p1"), c.port_domain("p2"));
            let gyrator = kind == "gyrator";
            let ratio = if gyrator {
                format!("G = {}", v("G"))
            } else {
                format!("n = {}", v("n"))
            };
            let modulated = matches!(
                c.param(if gyrator { "G" } else { "n" }).map(|p| &p.value),
                Some(PValue::Expr(_))
            );
            let physical = match (gyrator, d1, d2) {
                (true, _, _) => P::Motor,
                (false, Some(Domain::Rotational), Some(Domain::Translational))
                | (false, Some(Domain::Translational), Some(Domain::Rotational)) => P::RackPinion,
                (false, Some(Domain::Rotational), Some(Domain::Rotational)) => P::Gear,
                (false, Some(Domain::Translational), Some(Domain::Translational)) => P::Lever,
                _ => P::Electrical,
            };
            Elem {
                component: ci,
                symbol: if gyrator {
                    S::Gyrator
                } else if modulated {
                    S::ModulatedTransformer
                } else {
                    S::Transformer
                },
                physical,
                bond: if gyrator {
                    "GY"
                } else if modulated {
                    "MTF"
                } else {
                    "TF"
                },
                name: name.clone(),
                analog: pretty(&ratio),
                physical_value: pretty(&ratio),
                terms: vec![term("p1"), term("n1"), term("p2"), term("n2")],
                state: None,
                impedance: None,
            }
        }
        // v = K*w ties the winding's voltage to the rotor's speed, two across variables: a
        // transformer in the mobility circuit (a gyrator in the impedance one and the bond graph).
        "emf" => Elem {
            component: ci,
            symbol: S::Transformer,
            physical: P::Motor,
            bond: "GY",
            name: name.clone(),
            analog: pretty(&format!("K = {}", v("K"))),
            physical_value: pretty(&format!("K = {}", v("K"))),
            terms: vec![term("p"), term("n"), term("shaft"), Term::Ground],
            state: None,
            impedance: None,
        },
        "dc_motor" => {
            // The motor's own circuit (thesis figure 4.6): winding R and L in series, the
            // gyrator K, and the rotor's inertia and friction on the shaft.
            let mut inner = |suffix: &str| {
                nodes.push(NodeInfo {
                    name: format!("{name}.{suffix}"),
                    domain: Domain::Electrical,
                    internal: true,
                });
                Term::Node(nodes.len() - 1)
            };
            let (n1, n2) = (inner("1"), inner("2"));
            let part = |symbol,
                        physical,
                        bond,
                        label: &str,
                        analog: String,
                        phys: String,
                        terms: Vec<Term>,
                        state: Option<String>| Elem {
                component: ci,
                symbol,
                physical,
                bond,
                name: format!("{name} {label}"),
                analog: pretty(&analog),
                physical_value: pretty(&phys),
                terms,
                state,
                impedance: None,
            };
            let shaft = term("shaft");
            out.push(part(
                S::Resistor,
                P::Electrical,
                "R",
                "R",
                format!("R = {}", v("R")),
                format!("R = {}", v("R")),
                vec![term("p"), n1],
                None,
            ));
            out.push(part(
                S::Inductor,
                P::Electrical,
                "I",
                "L",
                format!("L = {}", v("L")),
                format!("L = {}", v("L")),
                vec![n1, n2],
                Some(format!("{name}.i")),
            ));
            out.push(part(
                S::Transformer,
                P::Motor,
                "GY",
                "K",
                format!("K = {}", v("K")),
                format!("K = {}", v("K")),
                vec![n2, term("n"), shaft, Term::Ground],
                None,
            ));
            out.push(part(
                S::Capacitor,
                P::Mass,
                "I",
                "J",
                format!("C = J = {}", analog_value(c, "J", false, "F")),
                format!("J = {}", v("J")),
                vec![shaft, Term::Ground],
                node_var("shaft"),
            ));
            if constant(c, "B") != Some(0.0) {
                out.push(part(
                    S::Resistor,
                    P::Damper,
                    "R",
                    "B",
                    format!("R = 1/B = {}", analog_value(c, "B", true, "ohm")),
                    format!("B = {}", v("B")),
                    vec![shaft, Term::Ground],
                    None,
                ));
            }
            if constant(c, "Tc") != Some(0.0) {
                let t = format!("Tc = {}", v("Tc"));
                out.push(part(
                    S::NonlinearResistor,
                    P::Friction,
                    "R",
                    "Tc",
                    t.clone(),
                    t,
                    vec![shaft, Term::Ground],
                    None,
                ));
            }
            return;
        }
        "scotch_yoke" => {
            let r = v("r");
            let two = |port: &str, ratio: &str| Elem {
                component: ci,
                symbol: S::ModulatedTransformer,
                physical: P::Crank,
                bond: "MTF",
                name: format!("{name} {port}"),
                analog: pretty(&format!("n = r*{ratio}(angle), r = {r}")),
                physical_value: pretty(&format!("r = {r}")),
                terms: vec![term("shaft"), Term::Ground, term(port), Term::Ground],
                state: None,
                impedance: None,
            };
            out.push(two("x", "cos"));
            if c.port_connected("y") {
                out.push(two("y", "sin"));
            }
            return;
        }
        _ => one(
            S::Resistor,
            P::Electrical,
            "R",
            c.kind.analogy.mobility.to_string(),
            String::new(),
            None,
        ),
    };
    out.push(e);
}

/// A user-defined component, drawn as the element its `bond_graph` says it is (in the mobility
/// analogy of its domain: a mechanical `C` is a spring, an inductor) between its two ports, or
/// as a labelled box. A component of three or more ports is a box per port, from the port's
/// node to the reference, each named `component.port`.
fn user_elements(
    c: &crate::validate::Component,
    ci: usize,
    name: &str,
    term: &dyn Fn(&str) -> Term,
) -> Vec<Elem> {
    use Physical as P;
    use Symbol as S;
    let ports: Vec<&str> = c.kind.ports.iter().map(|p| p.name).collect();
    let electrical = ports
        .first()
        .and_then(|p| c.port_domain(p))
        .is_none_or(|d| d == Domain::Electrical);
    let bond = c.kind.analogy.bond_graph;
    let params: Vec<String> = c
        .kind
        .params
        .iter()
        .filter_map(|p| value(c, p.name).map(|v| format!("{} = {v}", p.name)))
        .collect();
    let label = pretty(&format!("{}: {}", c.kind.type_name, params.join(", ")));
    if ports.len() > 2 {
        return ports
            .iter()
            .enumerate()
            .map(|(k, p)| Elem {
                component: ci,
                symbol: S::Box,
                physical: P::Electrical,
                bond,
                name: format!("{name}.{p}"),
                // The parameters once, at the first port.
                analog: if k == 0 { label.clone() } else { String::new() },
                physical_value: if k == 0 { label.clone() } else { String::new() },
                terms: vec![term(p), Term::Ground],
                state: None,
                impedance: None,
            })
            .collect();
    }
    let (symbol, physical) = match (bond, electrical) {
        ("R", true) => (S::NonlinearResistor, P::Electrical),
        ("R", false) => (S::NonlinearResistor, P::Damper),
        ("C", true) => (S::Capacitor, P::Electrical),
        ("C", false) => (S::Inductor, P::Spring),
        ("I", true) => (S::Inductor, P::Electrical),
        ("I", false) => (S::Capacitor, P::Mass),
        _ => (S::Box, P::Electrical),
    };
    let mut terms: Vec<Term> = ports.iter().map(|p| term(p)).collect();
    terms.resize(2, Term::Ground);
    vec![Elem {
        component: ci,
        symbol,
        physical,
        bond,
        name: name.to_string(),
        analog: label.clone(),
        physical_value: label,
        terms,
        state: None,
        impedance: None,
    }]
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

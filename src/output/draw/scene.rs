//! The scene every view is drawn from: the model's components as drawing elements ([`Elem`]:
//! its symbol, what it is mechanically, its element in both analogies) over a node table.
//!
//! Contract: [`Scene::of`] keeps the model's order, components and their elements alike (the
//! order decides every tie in the layouts), and names the states the index reduction left in
//! derivative causality.

use super::elements::elements_of;
use super::{impedance, Highlights, Mark};
use crate::analysis::Prepared;
use crate::components::Domain;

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

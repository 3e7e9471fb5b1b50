//! `bondsim draw`: the four views of every shipped model read well (no text over another text
//! or a symbol), the bond graph's causality agrees with the index reduction, the impedance view
//! is the mobility circuit's dual, and highlights mark the components they name.

mod common;

use bondsim::output::draw::{self, Highlights, Symbol, Term, View};
use std::collections::BTreeMap;

fn prepared(
    path: impl AsRef<std::path::Path>,
    variant: Option<&str>,
) -> bondsim::analysis::Prepared {
    let path = path.as_ref();
    let source = std::fs::read_to_string(path).unwrap();
    let c = bondsim::compile_source(
        bondsim::ModelText {
            text: &source,
            dir: std::path::Path::new(&path).parent(),
            edits: None,
            read: None,
        },
        variant,
        &[],
    );
    c.prepared
        .unwrap_or_else(|| panic!("{} does not compile", path.display()))
}

#[test]
fn no_label_overlaps_on_any_shipped_model() {
    let mut problems = Vec::new();
    for path in common::model_files() {
        let p = prepared(&path, None);
        for view in [
            View::Circuit,
            View::Impedance,
            View::Mechanical,
            View::BondGraph,
        ] {
            for (a, b) in draw::collisions(&p, view) {
                problems.push(format!("{} {view:?}: `{a}` overlaps `{b}`", path));
            }
            let svg = draw::draw(&p, view);
            assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn the_cutter_mass_is_in_derivative_causality() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let clipper = prepared(root.join("models/clipper.json"), None);
    assert_eq!(draw::derivative_causality(&clipper), ["cutter"]);
    let msd = prepared(root.join("models/msd.json"), None);
    assert!(draw::derivative_causality(&msd).is_empty());
    let rack = prepared(root.join("models/rack-pinion.json"), None);
    assert_eq!(draw::derivative_causality(&rack), ["slider"]);
    let svg = draw::draw(&clipper, View::BondGraph);
    assert!(
        svg.contains("derivative causality"),
        "the bond graph marks it"
    );
}

/// Wherever the index reduction replaced a derivative by a dummy, the bond graph's sequential
/// causality assignment puts exactly that element in derivative causality.
#[test]
fn causality_agrees_with_the_dummy_derivatives() {
    for path in common::model_files() {
        let p = prepared(&path, None);
        let scene = draw::Scene::of(&p);
        if scene.dummy_states.is_empty() {
            continue;
        }
        let mut from_structure: Vec<String> = scene
            .elems
            .iter()
            .filter(|e| scene.in_derivative_causality(e))
            .map(|e| e.name.clone())
            .collect();
        let mut from_bond_graph = draw::derivative_causality(&p);
        from_structure.sort();
        from_bond_graph.sort();
        assert_eq!(from_bond_graph, from_structure, "{}", path);
    }
}

/// The impedance circuit of `source`: its elements as (name, symbol, label, terminals).
fn dual_of(source: &str) -> draw::impedance::Dual {
    let p = common::compile_text(source);
    draw::impedance::dual(&draw::Scene::of(&p))
}

fn translational_model(nodes: &str, components: &str) -> String {
    format!(
        r#"{{ "format": "bondsim/1", "name": "t", "nodes": {{ {nodes} }}, "components": [ {components} ],
        "analyses": [ {{ "name": "a", "type": "transient", "stop": "1 ms", "step": "0.1 ms" }} ] }}"#
    )
}

/// How many branch ends meet at each terminal (ground last).
fn degrees(d: &draw::impedance::Dual) -> Vec<usize> {
    let mut deg = vec![0; d.scene.nodes.len() + 1];
    for e in &d.scene.elems {
        for t in &e.terms {
            match t {
                Term::Node(i) => deg[*i] += 1,
                Term::Ground => *deg.last_mut().unwrap() += 1,
            }
        }
    }
    deg
}

fn elem<'a>(d: &'a draw::impedance::Dual, name: &str) -> &'a draw::Elem {
    d.scene
        .elems
        .iter()
        .find(|e| e.name == name)
        .unwrap_or_else(|| panic!("no element {name}"))
}

#[test]
fn a_driven_mass_spring_damper_becomes_a_series_rlc_loop_with_a_voltage_source() {
    let d = dual_of(&translational_model(
        r#""body": "translational""#,
        r#"{ "name": "push", "type": "force_source", "ports": { "p": "body" }, "F": "1 N" },
           { "name": "body", "type": "mass", "ports": { "p": "body" }, "m": "10 g" },
           { "name": "spring", "type": "spring", "ports": { "p": "body" }, "k": "1000 N/m" },
           { "name": "damper", "type": "damper", "ports": { "p": "body" }, "c": "0.2 N*s/m" }"#,
    ));
    assert!(d.notes.is_empty(), "{:?}", d.notes);
    let symbols: Vec<(&str, Symbol, &str)> = d
        .scene
        .elems
        .iter()
        .map(|e| (e.name.as_str(), e.symbol, e.analog.as_str()))
        .collect();
    assert_eq!(
        symbols,
        [
            ("push", Symbol::AcrossSource, "V = F = 1 N"),
            ("body", Symbol::Inductor, "L = m = 10 mH"),
            ("spring", Symbol::Capacitor, "C = 1/k = 1 mF"),
            ("damper", Symbol::Resistor, "R = c = 200 mΩ"),
        ]
    );
    // One loop: four elements through four terminals, two branch ends at each, so every
    // element is in series with the next and no two share both terminals (none in parallel).
    assert_eq!(d.scene.nodes.len(), 3);
    assert_eq!(degrees(&d), [2, 2, 2, 2]);
    let mut pairs: Vec<[Term; 2]> = d
        .scene
        .elems
        .iter()
        .map(|e| {
            let mut p = [e.terms[0], e.terms[1]];
            p.sort();
            p
        })
        .collect();
    pairs.sort();
    pairs.dedup();
    assert_eq!(pairs.len(), 4, "no two elements in parallel");
}

#[test]
fn a_spring_between_two_masses_becomes_a_capacitor_beside_the_second_mass() {
    // Mobility: the spring and the second mass in series (the spring's relative velocity
    // plus the second mass's velocity make the first's); dual: a capacitor and an inductor
    // in parallel (one force across both), in series with the first mass and the source.
    let d = dual_of(&translational_model(
        r#""a": "translational", "b": "translational""#,
        r#"{ "name": "push", "type": "force_source", "ports": { "p": "a" }, "F": "1 N" },
           { "name": "m1", "type": "mass", "ports": { "p": "a" }, "m": "1 kg" },
           { "name": "k", "type": "spring", "ports": { "p": "a", "n": "b" }, "k": "4 N/m" },
           { "name": "m2", "type": "mass", "ports": { "p": "b" }, "m": "2 kg" }"#,
    ));
    assert!(d.notes.is_empty(), "{:?}", d.notes);
    let ends = |name: &str| {
        let e = elem(&d, name);
        let mut p = [e.terms[0], e.terms[1]];
        p.sort();
        p
    };
    assert_eq!(ends("k"), ends("m2"), "the spring beside the second mass");
    assert_ne!(ends("m1"), ends("m2"));
    assert_eq!(elem(&d, "k").symbol, Symbol::Capacitor);
    assert_eq!(elem(&d, "k").analog, "C = 1/k = 250 mF");
    // Source and first mass meet alone at one terminal; the pair's two terminals take three
    // ends each (the first mass or the source, and the pair).
    let mut deg = degrees(&d);
    deg.sort();
    assert_eq!(deg, [2, 3, 3]);
}

#[test]
fn a_bridge_has_no_series_parallel_dual_and_the_caption_says_so() {
    let source = translational_model(
        r#""a": "translational", "b": "translational", "c": "translational""#,
        r#"{ "name": "push", "type": "force_source", "ports": { "p": "a" }, "F": "1 N" },
           { "name": "ab", "type": "damper", "ports": { "p": "a", "n": "b" }, "c": "1 N*s/m" },
           { "name": "ac", "type": "damper", "ports": { "p": "a", "n": "c" }, "c": "1 N*s/m" },
           { "name": "bc", "type": "damper", "ports": { "p": "b", "n": "c" }, "c": "1 N*s/m" },
           { "name": "mb", "type": "mass", "ports": { "p": "b" }, "m": "1 kg" },
           { "name": "mc", "type": "mass", "ports": { "p": "c" }, "m": "1 kg" }"#,
    );
    let d = dual_of(&source);
    assert_eq!(d.notes.len(), 1);
    assert!(
        d.notes[0].contains("not series-parallel") && d.notes[0].contains("a, b, c"),
        "{}",
        d.notes[0]
    );
    assert!(
        d.scene.elems.is_empty(),
        "nothing drawn that is not the dual"
    );
    let svg = draw::draw(&common::compile_text(&source), View::Impedance);
    assert!(svg.contains("not drawn: the translational network of a, b, c"));
}

#[test]
fn couplings_swap_kind_where_the_domains_cross_and_invert_where_they_do_not() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let clipper = prepared(root.join("models/clipper.json"), None);
    let d = draw::impedance::dual(&draw::Scene::of(&clipper));
    assert!(d.notes.is_empty(), "{:?}", d.notes);
    // v = K*w ties two across variables: a transformer in the mobility circuit, a gyrator here.
    let k = d
        .scene
        .elems
        .iter()
        .find(|e| e.name.ends_with(" K"))
        .unwrap();
    assert_eq!(k.symbol, Symbol::Gyrator);
    assert!(k.analog.starts_with("G = K = "), "{}", k.analog);
    let yoke = d
        .scene
        .elems
        .iter()
        .find(|e| e.name.ends_with(" x"))
        .unwrap();
    assert_eq!(yoke.symbol, Symbol::ModulatedTransformer);
    assert!(
        yoke.analog.starts_with("n = 1/(r*cos(angle))"),
        "{}",
        yoke.analog
    );
    // The winding stays as it is.
    let winding = d
        .scene
        .elems
        .iter()
        .find(|e| e.name.ends_with(" L"))
        .unwrap();
    assert_eq!(winding.symbol, Symbol::Inductor);
    let lever = prepared(root.join("models/lever.json"), None);
    let d = draw::impedance::dual(&draw::Scene::of(&lever));
    assert_eq!(elem(&d, "lever").symbol, Symbol::Transformer);
    assert_eq!(elem(&d, "lever").analog, "n = 1/n = 0.3333");
}

#[test]
fn impedance_circuits_of_the_shipped_models() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    for name in [
        "msd",
        "msd-analog",
        "lever",
        "rack-pinion",
        "dc-motor",
        "isolator",
        "duffing",
        "rlc",
        "clipper",
    ] {
        let p = prepared(root.join(format!("models/{name}.json")), None);
        let svg = draw::draw(&p, View::Impedance);
        assert!(!svg.contains("not drawn"), "{name}");
        insta::assert_snapshot!(format!("impedance-{name}"), svg);
    }
}

/// The `<g>` a highlighted component is drawn in, concatenated over its groups.
fn groups_of(svg: &str, component: &str) -> String {
    let open = format!("<g data-component=\"{component}\"");
    let mut out = String::new();
    let mut rest = svg;
    while let Some(at) = rest.find(&open) {
        let end = rest[at..].find("</g>").unwrap();
        out.push_str(&rest[at..at + end]);
        rest = &rest[at + end..];
    }
    out
}

#[test]
fn highlights_colour_the_components_they_name_in_every_view() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let p = prepared(root.join("models/msd.json"), None);
    let h = Highlights {
        added: ["spring".to_string()].into(),
        removed: ["damper".to_string()].into(),
        changed: BTreeMap::from([("body".to_string(), "m: 10 g -> 20 g".to_string())]),
    };
    for view in [
        View::Circuit,
        View::Impedance,
        View::Mechanical,
        View::BondGraph,
    ] {
        let svg = draw::draw_highlighted(&p, view, &h);
        let spring = groups_of(&svg, "spring");
        let damper = groups_of(&svg, "damper");
        let body = groups_of(&svg, "body");
        assert!(
            spring.contains("class=\"added\"") && spring.contains("#1e8449"),
            "{view:?}"
        );
        assert!(!spring.contains("#222") && !spring.contains("stroke-dasharray"));
        assert!(
            damper.contains("#9a9a9a") && !damper.contains("#222"),
            "{view:?}"
        );
        if view != View::BondGraph {
            assert!(damper.contains("stroke-dasharray=\"5 3\""), "{view:?}");
        }
        assert!(
            body.contains("#d35400") && body.contains("m: 10 g -&gt; 20 g"),
            "{view:?}"
        );
        // Each colour on its own component only, but for the legend's entry.
        for (colour, owner) in [
            ("#1e8449", "spring"),
            ("#9a9a9a", "damper"),
            ("#d35400", "body"),
        ] {
            let elsewhere = svg.matches(colour).count()
                - groups_of(&svg, owner).matches(colour).count()
                - groups_of(&svg, "legend").matches(colour).count();
            assert_eq!(elsewhere, 0, "{view:?}: {colour} outside {owner}");
        }
        let legend = groups_of(&svg, "legend");
        for entry in ["added", "removed", "changed"] {
            assert!(
                legend.contains(&format!(">{entry}")),
                "{view:?}: legend {entry}"
            );
        }
        assert!(
            draw::collisions_highlighted(&p, view, &h).is_empty(),
            "{view:?}"
        );
    }
    // Without highlights the picture is `draw`'s, and names the model does not have change nothing.
    let none = Highlights {
        added: ["nothing".to_string()].into(),
        ..Highlights::default()
    };
    assert_eq!(
        draw::draw_highlighted(&p, View::Circuit, &none),
        draw::draw(&p, View::Circuit)
    );
    assert!(!draw::draw(&p, View::Circuit).contains("<g "));
}

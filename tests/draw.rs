//! `bondsim draw`: the three views of every shipped model read well (no text over another text
//! or a symbol), and the bond graph's causality agrees with the index reduction.

mod common;

use bondsim::output::draw::{self, View};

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
        for view in [View::Circuit, View::Mechanical, View::BondGraph] {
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

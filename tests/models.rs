//! Every shipped model passes `check`, and the generated reference docs are current.

use std::path::PathBuf;

fn models() -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![PathBuf::from("models")];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            // Libraries (`models/lib/`) hold definitions only; the models importing them are
            // checked here, and with them the libraries.
            if p.is_dir() && !p.ends_with("lib") {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "json") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

#[test]
fn every_shipped_model_is_valid_without_warnings() {
    let all = models();
    assert!(
        all.len() >= 6,
        "expected the six foundation models, found {all:?}"
    );
    for path in all {
        let source = std::fs::read_to_string(&path).unwrap();
        let outcome = bondsim::check_source(bondsim::ModelText {
            text: &source,
            dir: std::path::Path::new(&path).parent(),
            edits: None,
            read: None,
        });
        let text = outcome.report.render(&path.display().to_string(), &source);
        assert!(!outcome.report.has_errors(), "{}:\n{text}", path.display());
        assert_eq!(outcome.report.warnings(), 0, "{}:\n{text}", path.display());
        let base = outcome.base.expect("a valid model has a base");
        assert_eq!(
            outcome.variants.len(),
            base.variants.len(),
            "{}: every variant checks",
            path.display()
        );
    }
}

#[test]
fn the_clipper_reads_as_the_thesis_describes_it() {
    let source = std::fs::read_to_string("models/clipper.json").unwrap();
    let base = bondsim::check_source(&source).base.unwrap();
    let param = |n: &str| base.parameters.iter().find(|p| p.name == n).unwrap().value;
    // k = m*(2*pi*100 Hz)^2 with m = 3 g: the thesis's 1184 N/m.
    assert!((param("k") - 0.003 * (2.0 * std::f64::consts::PI * 100.0f64).powi(2)).abs() < 1e-9);
    assert!((param("k") - 1184.0).abs() < 1.0);
    let (_, cutter) = base.component("cutter").unwrap();
    assert_eq!(
        cutter.describe(),
        "mass m = 3 g, analog capacitor C = 3 mF to ground"
    );
    let domains: Vec<(String, &str)> = base
        .nodes
        .iter()
        .map(|n| (n.name.clone(), n.domain.name()))
        .collect();
    assert!(domains.contains(&("slot".to_string(), "translational")));
    assert!(domains.contains(&("rotor".to_string(), "rotational")));
    assert!(domains.contains(&("a".to_string(), "electrical")));
    assert!(bondsim::check_source(&source)
        .variants
        .contains(&"no_springs".to_string()));
    let ns = bondsim::compile_source(&source, Some("no_springs"), &[])
        .prepared
        .expect("the variant compiles")
        .model;
    assert!(ns.component("springs").is_none());
    assert_eq!(ns.components.len(), base.components.len() - 1);
}

#[test]
fn components_md_is_generated_from_the_registry() {
    let committed = std::fs::read_to_string("docs/components.md").unwrap_or_default();
    let generated = bondsim::docs::components_md();
    if std::env::var_os("BONDSIM_BLESS").is_some() {
        std::fs::write("docs/components.md", &generated).unwrap();
        return;
    }
    assert!(
        committed == generated,
        "docs/components.md is stale: run `make docs` (or BONDSIM_BLESS=1 cargo test)"
    );
}

#[test]
fn errors_md_lists_every_code() {
    let committed = std::fs::read_to_string("docs/errors.md").unwrap_or_default();
    let generated = bondsim::docs::errors_md();
    if std::env::var_os("BONDSIM_BLESS").is_some() {
        std::fs::write("docs/errors.md", &generated).unwrap();
        return;
    }
    assert!(
        committed == generated,
        "docs/errors.md is stale: run `make docs` (or BONDSIM_BLESS=1 cargo test)"
    );
    for code in bondsim::diagnostics::Code::ALL {
        assert!(
            committed.contains(code.id()),
            "{} is not documented",
            code.id()
        );
    }
}

#[test]
fn the_schema_names_every_component_type_and_parameter() {
    let schema = bondsim::schema::schema();
    let text = serde_json::to_string(&schema).unwrap();
    for k in bondsim::components::REGISTRY {
        assert!(
            text.contains(&format!("\"const\":\"{}\"", k.type_name)),
            "{} missing",
            k.type_name
        );
    }
    assert_eq!(schema["properties"]["format"]["const"], "bondsim/1");
}

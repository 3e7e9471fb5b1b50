//! The library shipped inside the binary (`library/*.json`): definitions that every model may
//! use without an `import`. They are read only when a model names a kind that neither the
//! built-in kinds nor the model's own definitions provide, and then only the definitions that
//! the model reaches are added, so a model of built-ins pays nothing for them. A model's own
//! definition of the same name takes the place of the shipped one.

use super::*;

/// The shipped library files: the name shown in diagnostics and the text.
pub const FILES: &[(&str, &str)] = &[
    (
        "bondsim:library/thermal.json",
        include_str!("../../library/thermal.json"),
    ),
    (
        "bondsim:library/electrical.json",
        include_str!("../../library/electrical.json"),
    ),
    (
        "bondsim:library/machines.json",
        include_str!("../../library/machines.json"),
    ),
    (
        "bondsim:library/mechanics.json",
        include_str!("../../library/mechanics.json"),
    ),
];

/// Every shipped definition, in file order. A mistake in a shipped file is a bug of bondsim;
/// it is reported like any library's, pointing into the shipped file.
pub fn definitions(report: &mut Report) -> Vec<DefinitionDecl> {
    let mut out = Vec::new();
    for (name, text) in FILES {
        let file = Arc::new(SourceFile {
            name: name.to_string(),
            text: text.to_string(),
        });
        let (defs, _) = model::read_library(file, report);
        out.extend(defs);
    }
    out
}

/// The names of the shipped kinds, for suggestions and docs.
pub fn names() -> Vec<String> {
    definitions(&mut Report::default())
        .into_iter()
        .map(|d| d.name.value)
        .collect()
}

/// Adds to `model.definitions` the shipped definitions its components need (and what those
/// need in turn), unless the model defines a kind of the same name.
pub fn add_needed(model: &mut Model, report: &mut Report) {
    let defined: BTreeSet<String> = model
        .definitions
        .iter()
        .map(|d| d.name.value.clone())
        .collect();
    let wanted = |t: &str| components::lookup(t).is_none() && !defined.contains(t);
    let mut queue: Vec<String> = model
        .components
        .iter()
        .chain(model.definitions.iter().flat_map(|d| d.components.iter()))
        .map(|c| c.type_name.value.clone())
        .filter(|t| wanted(t))
        .collect();
    if queue.is_empty() {
        return;
    }
    let mut shipped: BTreeMap<String, DefinitionDecl> = definitions(report)
        .into_iter()
        .map(|d| (d.name.value.clone(), d))
        .collect();
    while let Some(t) = queue.pop() {
        let Some(d) = shipped.remove(&t) else {
            continue;
        };
        queue.extend(
            d.components
                .iter()
                .map(|c| c.type_name.value.clone())
                .filter(|t| wanted(t)),
        );
        model.definitions.push(d);
    }
}

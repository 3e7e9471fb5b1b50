//! bondsim: an acausal network / bond-graph modelling engine.
//!
//! The modules follow the pipeline, in the order data flows:
//! [`model`] (the JSON file format) -> [`validate`] (names, units, domains) -> [`network`]
//! (graph and topology checks) -> equations -> structure -> [`solver`] -> analysis -> [`output`].
//! [`components`] holds the component library, one file per kind; [`expr`] the expression
//! language and IR; [`units`] dimensions; [`diagnostics`] every message a user sees.

pub mod components;
pub mod diagnostics;
pub mod docs;
pub mod expr;
pub mod model;
pub mod network;
pub mod output;
pub mod schema;
pub mod solver;
pub mod units;
pub mod validate;
pub mod waveform;

use diagnostics::Report;

/// What checking one model file found: all diagnostics, the base model and each variant when valid.
pub struct Checked {
    pub report: Report,
    pub base: Option<validate::Checked>,
    pub variants: Vec<validate::Checked>,
}

/// Reads, validates and checks the network of the base model and of every variant, collecting
/// every diagnostic. Never panics.
pub fn check_source(source: &str) -> Checked {
    let mut report = Report::default();
    let Some(model) = model::read(source, &mut report) else {
        return Checked {
            report,
            base: None,
            variants: Vec::new(),
        };
    };
    let declared: Vec<String> = model.nodes.iter().map(|n| n.name.value.clone()).collect();
    let base = validate::validate(&model, None, &mut report);
    if let Some(b) = &base {
        let net = network::Network::build(b);
        network::check(b, &net, &declared, &mut report);
    }
    let mut variants = Vec::new();
    for v in &model.variants {
        let Some(vm) = validate::apply_variant(&model, &v.name.value, &mut report) else {
            continue;
        };
        if let Some(c) = validate::validate(&vm, Some(&v.name.value), &mut report) {
            let net = network::Network::build(&c);
            network::check(&c, &net, &declared, &mut report);
            variants.push(c);
        }
    }
    if let Some(b) = &base {
        for n in validate::default_notes(b) {
            report.push(n);
        }
    }
    // Errors first, then warnings, then notes; within each, in the order found (file order).
    report.items.sort_by_key(|d| d.severity);
    Checked {
        report,
        base,
        variants,
    }
}

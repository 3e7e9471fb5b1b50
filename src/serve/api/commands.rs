//! The endpoints on a model's text (the request's body): `check`, `draw` and `equations`, each
//! answered by the library functions the command of the same name calls.
//!
//! Contract: a picture or the equations of a model that does not compile are answered 422 with
//! its diagnostics; a model of more than `MAX_DRAWN` components is not drawn (422).

use super::files::model_dir;
use super::{clip, Answer, Refusal, Reply, State, MAX_DRAWN};
use crate::analysis::Prepared;
use crate::output::draw::View;
use serde_json::{json, Value};
use std::collections::BTreeMap;

pub(super) fn check(state: &State, query: &BTreeMap<String, String>, text: &str) -> Answer {
    let dir = model_dir(state, query)?;
    let file = query.get("file").map_or("model.json", String::as_str);
    let checked = crate::check_source(crate::ModelText {
        text,
        dir: Some(&dir),
        edits: None,
        read: None,
    });
    let mut v = checked.report.to_json(file, text);
    if let (false, Some(base)) = (checked.report.has_errors(), &checked.base) {
        v["outline"] = outline(base);
    }
    Ok(Reply::Json(200, v))
}

/// What the page builds its pickers and sliders from: the analyses, the variants, the
/// top-level parameters with their values in SI units and the unit.
fn outline(m: &crate::validate::Checked) -> Value {
    let analyses: Vec<Value> = m
        .analyses
        .iter()
        .map(|a| {
            let kind = if a.target.is_some() {
                "target"
            } else if a.sweep.is_some() {
                "sweep"
            } else {
                "transient"
            };
            json!({
                "name": a.name, "kind": kind, "periodic": a.periodic.is_some(),
                "outputs": a.outputs.iter().map(|o| o.0.clone()).collect::<Vec<_>>(),
                "measures": a.measures.iter().map(|x| x.name.clone()).collect::<Vec<_>>(),
            })
        })
        .collect();
    let parameters: Vec<Value> = m
        .parameters
        .iter()
        .map(|p| {
            let unit = p.dim.known().filter(|d| !d.is_none()).map(|d| d.unit());
            // The unit the model writes the value in (`3 g`, `0.2 mN*m`): sliders show it.
            let written = crate::output::written_unit(&p.text)
                .map(|(unit, scale)| json!({ "unit": unit, "scale": scale }));
            json!({ "name": p.name, "value": p.value, "unit": unit, "text": p.text, "written": written })
        })
        .collect();
    json!({
        "name": m.name,
        "analyses": analyses,
        "variants": m.variants,
        "parameters": parameters,
        "components": m.components.len(),
    })
}

/// Compiles the body's model for a picture or the equations; 422 with the diagnostics when it
/// does not compile.
fn compile(state: &State, query: &BTreeMap<String, String>, text: &str) -> Result<Prepared, Reply> {
    let dir = match model_dir(state, query) {
        Ok(d) => d,
        Err(Refusal(s, m)) => return Err(Reply::Json(s, json!({ "error": m }))),
    };
    let variant = query.get("variant").map(String::as_str);
    let compiled = crate::compile_source(
        crate::ModelText {
            text,
            dir: Some(&dir),
            edits: None,
            read: None,
        },
        variant,
        &[],
    );
    let file = query.get("file").map_or("model.json", String::as_str);
    compiled.prepared.ok_or_else(|| {
        let mut v = compiled.report.to_json(file, text);
        v["error"] = "the model does not compile; see its diagnostics".into();
        Reply::Json(422, v)
    })
}

pub(super) fn draw(state: &State, query: &BTreeMap<String, String>, text: &str) -> Answer {
    let view = match query.get("view").map(String::as_str) {
        None | Some("circuit") => View::Circuit,
        Some("impedance") => View::Impedance,
        Some("bondgraph") => View::BondGraph,
        Some("mechanical") => View::Mechanical,
        Some(v) => {
            return Err(Refusal(
                400,
                format!(
                    "no view `{}`: circuit, impedance, bondgraph or mechanical",
                    clip(v)
                ),
            ))
        }
    };
    let p = match compile(state, query, text) {
        Ok(p) => p,
        Err(r) => return Ok(r),
    };
    if p.model.components.len() > MAX_DRAWN {
        return Err(Refusal(
            422,
            format!(
                "`{}` has {} components; the workbench draws up to {MAX_DRAWN}",
                p.model.name,
                p.model.components.len()
            ),
        ));
    }
    let svg = if query.get("grouped").is_some_and(|g| g == "1") {
        crate::output::draw::draw_grouped(&p, view)
    } else {
        crate::output::draw::draw(&p, view)
    };
    Ok(Reply::Bytes("image/svg+xml", svg.into_bytes()))
}

pub(super) fn equations(state: &State, query: &BTreeMap<String, String>, text: &str) -> Answer {
    let p = match compile(state, query, text) {
        Ok(p) => p,
        Err(r) => return Ok(r),
    };
    let mut out = crate::output::equations::assembled(&p);
    if query
        .get("reduced")
        .is_some_and(|r| r == "1" || r == "true")
    {
        out.push('\n');
        out.push_str(&crate::output::equations::reduced(&p));
    }
    Ok(Reply::Bytes("text/plain; charset=utf-8", out.into_bytes()))
}

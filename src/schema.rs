//! The JSON Schema of the model format, generated from the component registry.
//!
//! Contract: `schema()` describes every key the reader accepts, with one sub-schema per component
//! type (its ports and parameters), so editors can validate and complete model files. It is
//! looser than `validate` (it cannot check units or names) but never stricter.

use crate::components::{Accepts, REGISTRY};
use crate::model::{ANALYSIS_TYPES, FORMAT};
use crate::waveform::WAVEFORMS;
use serde_json::{json, Map, Value};

pub fn schema() -> Value {
    let value = json!({ "oneOf": [
        { "type": "number", "description": "a number in SI units" },
        { "type": "string", "description": "a number with a unit (\"45 uH\") or an expression over parameters (\"m*(2*pi*f_res)^2\")" }
    ]});
    let waveforms: Vec<Value> = WAVEFORMS
        .iter()
        .map(|w| {
            let mut props = Map::new();
            props.insert("waveform".into(), json!({ "const": w.name }));
            for f in w.fields {
                props.insert(f.name.into(), json!({ "$ref": "#/$defs/value", "description": f.doc }));
            }
            if w.takes_points {
                props.insert("points".into(), json!({ "type": "array", "items": { "type": "array", "minItems": 2, "maxItems": 2, "items": { "$ref": "#/$defs/value" } } }));
            }
            let required: Vec<&str> = std::iter::once("waveform").chain(w.fields.iter().filter(|f| f.default.is_none()).map(|f| f.name)).collect();
            json!({ "type": "object", "description": w.doc, "properties": props, "required": required, "additionalProperties": false })
        })
        .collect();
    let components: Vec<Value> = REGISTRY
        .iter()
        .map(|k| {
            let mut props = Map::new();
            props.insert("name".into(), json!({ "type": "string" }));
            props.insert("type".into(), json!({ "const": k.type_name }));
            props.insert("description".into(), json!({ "type": "string" }));
            let mut ports = Map::new();
            for p in k.ports {
                ports.insert(p.name.into(), json!({ "type": "string", "description": p.doc }));
            }
            let required_ports: Vec<&str> = k.ports.iter().filter(|p| p.optional.is_none()).map(|p| p.name).collect();
            props.insert("ports".into(), json!({ "type": "object", "properties": ports, "required": required_ports, "additionalProperties": false }));
            for p in k.params {
                let r = if p.accepts >= Accepts::Time { "#/$defs/source_value" } else { "#/$defs/value" };
                props.insert(p.name.into(), json!({ "$ref": r, "description": p.doc }));
            }
            let mut required = vec!["name", "type", "ports"];
            required.extend(k.params.iter().filter(|p| p.default.is_none()).map(|p| p.name));
            json!({ "type": "object", "description": k.summary, "properties": props, "required": required, "additionalProperties": false })
        })
        .collect();
    // An instance of a user definition: any type name that is not built in, its parameters
    // those of the definition (which the schema cannot know).
    let builtin: Vec<&str> = REGISTRY.iter().map(|k| k.type_name).collect();
    let mut components = components;
    components.push(json!({
        "type": "object",
        "description": "an instance of a definition of the model's `definitions`, of an imported library, or of the library shipped inside bondsim (heat_capacitor, ideal_diode, dc_pm_machine, ...: docs/components.md)",
        "properties": {
            "name": { "type": "string" },
            "type": { "type": "string", "not": { "enum": builtin } },
            "description": { "type": "string" },
            "ports": { "type": "object", "additionalProperties": { "type": "string" } }
        },
        "required": ["name", "type", "ports"],
        "additionalProperties": { "$ref": "#/$defs/source_value" }
    }));
    let quantity = |value_key: &str, doc: &str| {
        let mut q = json!({ "type": "object", "additionalProperties": false, "properties": {
            "unit": { "type": "string", "description": "its unit (`N/m`, `kg*m^2`; `1` or left out for a pure number)" },
            value_key: { "$ref": "#/$defs/value", "description": doc },
            "description": { "type": "string" }
        } });
        if value_key == "default" {
            q["properties"]["min"] =
                json!({ "type": "number", "description": "lower bound (inclusive), in SI units" });
            q["properties"]["positive"] =
                json!({ "type": "boolean", "description": "the value must be above 0" });
            q["properties"]["optional"] = json!({ "type": "boolean", "description": "may be left out without a default: a start read from it then does not apply" });
        }
        q
    };
    let definition = json!({
        "type": "object",
        "additionalProperties": false,
        "description": "a component kind given by its equations, a subsystem given by its parts, or both (docs/model-format.md)",
        "properties": {
            "description": { "type": "string" },
            "ports": { "type": "object", "additionalProperties": { "oneOf": [
                { "enum": ["electrical", "translational", "rotational", "thermal", "any"] },
                { "type": "object", "additionalProperties": false, "required": ["domain"], "properties": {
                    "domain": { "enum": ["electrical", "translational", "rotational", "thermal", "any"] },
                    "optional": { "oneOf": [
                        { "type": "boolean", "description": "true: tied to ground when an instance leaves it out" },
                        { "const": "free", "description": "a node of its own when an instance leaves it out (a free flange)" } ] },
                    "description": { "type": "string" } } }
            ] } },
            "parameters": { "type": "object", "additionalProperties": quantity("default", "the value used when an instance leaves the parameter out") },
            "variables": { "type": "object", "additionalProperties": quantity("start", "its initial value (a fixed initial condition)") },
            "equations": { "type": "array", "items": { "type": "string", "description": "lhs = rhs, over parameters, variables, port variables (p.v, p.i, p.f, p.w, p.tau, p.T, p.Q_flow, p.across, p.through), t and der(...)" } },
            "events": { "type": "array", "items": { "type": "object", "additionalProperties": false, "required": ["when"], "properties": {
                "when": { "type": "string" }, "reinit": { "type": "object", "additionalProperties": { "type": "string" } } } } },
            "nodes": { "type": "object", "additionalProperties": { "enum": ["electrical", "translational", "rotational"] } },
            "components": { "type": "array", "items": { "$ref": "#/$defs/component" } },
            "bond_graph": { "type": "string", "description": "its bond-graph element (R, C, I, TF, GY, Se, Sf, or a name)" },
            "mobility": { "type": "string", "description": "its element in the mobility analogy" },
            "impedance": { "type": "string", "description": "its element in the impedance analogy" }
        }
    });
    let analyses: Vec<Value> = ANALYSIS_TYPES
        .iter()
        .map(|(t, keys)| {
            let mut props = Map::new();
            props.insert("name".into(), json!({ "type": "string" }));
            props.insert("type".into(), json!({ "const": t }));
            for k in *keys {
                let v = match *k {
                    "outputs" => json!({ "type": "array", "items": { "type": "string", "description": "component.variable" } }),
                    "variants" => json!({ "type": "array", "items": { "type": "string" } }),
                    "measures" => json!({ "oneOf": [
                        { "type": "object", "additionalProperties": { "type": "object" }, "description": "name -> measure, see docs/model-format.md" },
                        { "type": "array", "items": { "type": "string" }, "description": "names of the measures to report" }
                    ] }),
                    "periodic" => json!({ "type": "object", "description": "run until periodic: angle, rtol, periods" }),
                    "parameters" if *t == "monte_carlo" => json!({ "type": "object", "additionalProperties": {
                        "type": "object", "required": ["distribution"],
                        "properties": {
                            "distribution": { "enum": ["normal", "uniform", "lognormal"] },
                            "mean": { "$ref": "#/$defs/value" }, "sd": { "$ref": "#/$defs/value" },
                            "from": { "$ref": "#/$defs/value" }, "to": { "$ref": "#/$defs/value" },
                            "median": { "$ref": "#/$defs/value" }, "sigma": { "type": "number" },
                            "tolerance": { "type": "number", "exclusiveMinimum": 0, "exclusiveMaximum": 1,
                                "description": "relative half-width: 3 sd of a normal, the half-width of a uniform, 3 sd of ln x for a lognormal" }
                        }, "additionalProperties": false },
                        "description": "parameter -> its distribution" }),
                    "samples" | "seed" | "bins" => json!({ "type": "integer", "minimum": if *k == "seed" { 0 } else { 1 } }),
                    "parameters" => json!({ "type": "object", "description": "parameter -> range { from, to, step | count } or list of values" }),
                    "bracket" => json!({ "type": "array", "minItems": 2, "maxItems": 2, "items": { "$ref": "#/$defs/value" } }),
                    "error_test" => json!({ "enum": ["states", "all"] }),
                    "linear_solver" => json!({ "enum": ["auto", "dense", "sparse"] }),
                    _ => json!({ "$ref": "#/$defs/value" }),
                };
                props.insert((*k).into(), v);
            }
            json!({ "type": "object", "properties": props, "required": ["name", "type"], "additionalProperties": false })
        })
        .collect();
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "bondsim model",
        "description": "An electro-mechanical system as its analog circuit (mobility analogy). See docs/model-format.md.",
        "type": "object",
        "required": ["format", "components"],
        "additionalProperties": false,
        "properties": {
            "format": { "const": FORMAT },
            "name": { "type": "string" },
            "description": { "type": "string" },
            "parameters": { "type": "object", "additionalProperties": { "$ref": "#/$defs/value" } },
            "nodes": { "type": "object", "additionalProperties": { "enum": ["electrical", "translational", "rotational"] } },
            "components": { "type": "array", "items": { "$ref": "#/$defs/component" } },
            "definitions": { "type": "object", "additionalProperties": { "$ref": "#/$defs/definition" },
                "description": "user-defined component kinds and subsystems, by name" },
            "import": { "type": "array", "items": { "type": "string" },
                "description": "library files (relative to this file) whose `definitions` this model uses" },
            "layout": { "type": "object", "additionalProperties": false,
                "description": "drawing hints for `bondsim draw`",
                "properties": { "order": { "type": "array", "items": { "type": "string" },
                    "description": "nodes in the order the drawing walks them: the first is where it starts, and at each node the listed neighbours come first" } } },
            "variants": { "type": "object", "additionalProperties": {
                "type": "object", "additionalProperties": false,
                "properties": {
                    "description": { "type": "string" },
                    "remove": { "type": "array", "items": { "type": "string" } },
                    "add": { "type": "array", "items": { "$ref": "#/$defs/component" } },
                    "set": { "type": "object", "additionalProperties": { "$ref": "#/$defs/value" } }
                }
            }},
            "analyses": { "type": "array", "items": { "oneOf": analyses } }
        },
        "$defs": {
            "value": value,
            "source_value": { "oneOf": [ { "$ref": "#/$defs/value" }, { "oneOf": waveforms } ] },
            "component": { "oneOf": components },
            "definition": definition
        }
    })
}

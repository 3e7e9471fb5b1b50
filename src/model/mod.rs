//! The model file format, version `bondsim/1`: reading a JSON file into [`Model`].
//!
//! Contract: [`read`] never panics and never stops at the first mistake in the file's shape. It
//! returns every item it could read, each with its JSON path and byte range, and a diagnostic for
//! each syntax error, wrong type, unknown, duplicate or missing key. It checks shape only: names,
//! units, expressions and the network are the business of `validate` and `network`. The text is
//! strict JSON, except that `//` and `/* */` comments are allowed (model files are edited by hand).
//!
//! `mod.rs` holds the model as written and the keys each part takes; `read.rs` the reader and the
//! top level, nodes, components and variants; `analyses.rs` and `definitions.rs` the analyses and
//! the user definitions (and library files), read with the same primitives.
//!
//! [`read`]: fn@read

use crate::diagnostics::Location;

pub mod edits;

mod analyses;
mod definitions;
mod read;
pub use definitions::*;
pub use read::read;

pub const FORMAT: &str = "bondsim/1";

/// The name of the unmodified model wherever a variant is named (`--variant base`, a sweep's
/// `variants`); no variant may take it.
pub const BASE_VARIANT: &str = "base";

/// A value with where it came from.
#[derive(Clone, Debug, PartialEq)]
pub struct Spanned<T> {
    pub value: T,
    pub loc: Location,
}

/// A parameter value as written: a JSON number (SI units), a string (a number with a unit, or an
/// expression), or a waveform object (sources).
#[derive(Clone, Debug, PartialEq)]
pub enum ValueSrc {
    Number(f64),
    Text(String),
    /// Boxed: a handful of sources have one, while every parameter pays for the enum's size.
    Waveform(Box<Waveform>),
}

/// `{ "waveform": "sine", "amplitude": "1 V", ... }`, fields as written.
#[derive(Clone, Debug, PartialEq)]
pub struct Waveform {
    pub kind: Spanned<String>,
    pub fields: Vec<(Spanned<String>, Spanned<ValueSrc>)>,
    /// `points` of a piecewise-linear table: pairs (time, value).
    pub points: Vec<(Spanned<ValueSrc>, Spanned<ValueSrc>)>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Param {
    pub name: Spanned<String>,
    pub value: Spanned<ValueSrc>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct NodeDecl {
    pub name: Spanned<String>,
    pub domain: Spanned<String>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ComponentDecl {
    pub name: Spanned<String>,
    pub type_name: Spanned<String>,
    /// (port, node), in file order.
    pub ports: Vec<(Spanned<String>, Spanned<String>)>,
    /// Location of the `ports` object, for "missing port" messages.
    pub ports_loc: Option<Location>,
    /// The component's parameters: every key other than name, type, ports and description.
    pub params: Vec<Param>,
    pub description: Option<Spanned<String>>,
    pub loc: Location,
    /// Parameters given with a value that could not be read (already reported): not "missing".
    pub unreadable: Vec<String>,
    /// Set for a part of a subsystem once flattened: the instance path and definition it came
    /// from (`t1` of `tank`), for messages. Its name is then dotted (`t1.l`).
    pub origin: Option<String>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Variant {
    pub name: Spanned<String>,
    pub remove: Vec<Spanned<String>>,
    pub add: Vec<ComponentDecl>,
    pub set: Vec<Param>,
    pub description: Option<Spanned<String>>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct AnalysisDecl {
    pub name: Spanned<String>,
    pub kind: Spanned<String>,
    /// Scalar settings (`stop`, `step`, `rtol`, `analysis`, `parameter`...), as written.
    pub settings: Vec<Param>,
    pub outputs: Vec<Spanned<String>>,
    /// `measures` of a transient: name -> its fields (`{ "mean": "supply.power", "periods": 10 }`).
    pub measures: Vec<MeasureDecl>,
    /// `periodic` of a transient: run until periodic (`{ "angle": "yoke.angle", "rtol": 1e-5 }`).
    pub periodic: Option<Block>,
    /// `parameters` of a sweep: name -> a range object or a list of values.
    pub sweep: Vec<SweepParamDecl>,
    /// String lists: `variants` (sweep, target), `measures` (sweep: which to report).
    pub lists: Vec<(Spanned<String>, Vec<Spanned<String>>)>,
    /// `bracket` of a target: two values.
    pub bracket: Option<(Vec<Spanned<ValueSrc>>, Location)>,
    /// `continuation` of a sweep or target: whether each run starts from its neighbour's final
    /// state (None: not written).
    pub continuation: Option<Spanned<bool>>,
    pub loc: Location,
}

/// An object of scalar fields, with where it is.
#[derive(Clone, Debug, PartialEq)]
pub struct Block {
    pub fields: Vec<Param>,
    pub loc: Location,
}

#[derive(Clone, Debug, PartialEq)]
pub struct MeasureDecl {
    pub name: Spanned<String>,
    pub fields: Vec<Param>,
    pub loc: Location,
}

#[derive(Clone, Debug, PartialEq)]
pub struct SweepParamDecl {
    pub name: Spanned<String>,
    /// `{ "from": ..., "to": ..., "step": ... }` (or `"count"`).
    pub range: Option<Block>,
    /// `[v1, v2, ...]`.
    pub values: Vec<Spanned<ValueSrc>>,
    pub loc: Location,
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct Model {
    pub format: Option<Spanned<String>>,
    pub name: Option<Spanned<String>>,
    pub description: Option<Spanned<String>>,
    pub parameters: Vec<Param>,
    pub nodes: Vec<NodeDecl>,
    pub components: Vec<ComponentDecl>,
    pub variants: Vec<Variant>,
    pub analyses: Vec<AnalysisDecl>,
    /// `layout.order`: drawing hints, nodes in the order `bondsim draw` should walk them.
    pub layout_order: Vec<Spanned<String>>,
    /// `definitions`: user-defined component kinds and subsystems, by name, in file order
    /// (imported ones after the file's own, once `definitions::import` has read them).
    pub definitions: Vec<DefinitionDecl>,
    /// `import`: library files whose `definitions` this model uses, relative to the model.
    pub imports: Vec<Spanned<String>>,
    /// Settings of a part's parameter (`t1.L`, `t1.l.L`, `R1.R`) from a variant's `set` or
    /// `--set`, applied when the model is flattened.
    pub overrides: Vec<Param>,
    /// Parts of subsystem instances a variant removes (`cutter.springs`), applied when the
    /// model is flattened.
    pub removals: Vec<Spanned<String>>,
    /// Bounds a subsystem declares on its parameters (`"min": 0`, `"positive": true`), with
    /// each instance's value: set when the model is flattened, checked in validation.
    pub bounded: Vec<BoundedValue>,
    /// The file's own value of each top-level parameter `--set` replaced: an override must
    /// keep the parameter's dimension, and is told so at the flag.
    pub replaced: Vec<Param>,
}

/// The top-level keys, for messages and the schema.
pub const TOP_KEYS: &[&str] = &[
    "format",
    "name",
    "description",
    "parameters",
    "nodes",
    "components",
    "variants",
    "analyses",
    "layout",
    "definitions",
    "import",
];
pub const LAYOUT_KEYS: &[&str] = &["order"];
pub const COMPONENT_KEYS: &[&str] = &["name", "type", "ports", "description"];
pub const VARIANT_KEYS: &[&str] = &["remove", "add", "set", "description"];

/// Analysis types and the keys each accepts (besides `name` and `type`).
pub const ANALYSIS_TYPES: &[(&str, &[&str])] = &[
    (
        "transient",
        &[
            "start",
            "stop",
            "step",
            "rtol",
            "atol",
            "max_step",
            "error_test",
            "linear_solver",
            "outputs",
            "measures",
            "periodic",
        ],
    ),
    (
        "sweep",
        &[
            "analysis",
            "parameters",
            "variants",
            "measures",
            "continuation",
        ],
    ),
    (
        "monte_carlo",
        &[
            "analysis",
            "parameters",
            "variants",
            "measures",
            "samples",
            "seed",
            "bins",
        ],
    ),
    (
        "target",
        &[
            "analysis",
            "parameter",
            "measure",
            "value",
            "bracket",
            "tol",
            "max_iter",
            "variants",
            "continuation",
        ],
    ),
];

/// Keys of an analysis whose values are not scalars.
const STRUCTURED_KEYS: &[&str] = &[
    "outputs",
    "measures",
    "periodic",
    "parameters",
    "variants",
    "bracket",
];

/// "`a`, `b`, `c`"
pub fn list(items: &[&str]) -> String {
    items
        .iter()
        .map(|s| format!("`{s}`"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// An instance's value of a subsystem parameter the subsystem bounds.
#[derive(Clone, Debug, PartialEq)]
pub struct BoundedValue {
    /// `t1.L`
    pub name: String,
    /// The subsystem (`tank`).
    pub subsystem: String,
    pub value: Spanned<ValueSrc>,
    /// Inclusive.
    pub min: Option<f64>,
    /// Above zero.
    pub positive: bool,
}

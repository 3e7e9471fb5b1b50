//! `force_source`: pushes F into node p (and back at n). The analog of a current source.

use super::*;

pub static KIND: ComponentKind = ComponentKind {
    type_name: "force_source",
    user: None,
    family: Family::Translational,
    summary: "Ideal force source acting on p (reaction on n, the frame when left out). The value may be a waveform or an expression of t.",
    ports: PN_TRANSLATIONAL,
    params: &[ParamDef::new("F", DimSpec::fixed(Dim::FORCE), "imposed force").accepts(Accepts::Time)],
    one_of: &[],
    variables: &[
        VarDef { name: "v", dim: DimSpec::fixed(Dim::VELOCITY), doc: "velocity p - n" },
        VarDef { name: "f", dim: DimSpec::fixed(Dim::FORCE), doc: "force delivered" },
        VarDef { name: "power", dim: POWER, doc: "power delivered to the network" },
    ],
    analogy: Analogy { bond_graph: "Se", mobility: "current source", impedance: "voltage source" },
    describe: |inst| format!("force source {}, analog current source", show(inst, "F")),
    build: |b| build_through_source(b, "F", "f", "v", "source: f = F(t)"),
};

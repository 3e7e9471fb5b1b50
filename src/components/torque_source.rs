//! `torque_source`: applies T to node p (reaction on n, the housing when left out).

use super::*;

pub static KIND: ComponentKind = ComponentKind {
    type_name: "torque_source",
    user: None,
    family: Family::Rotational,
    summary: "Ideal torque source acting on p (reaction on n, the housing when left out). The value may be a waveform or an expression of t.",
    ports: PN_ROTATIONAL,
    params: &[ParamDef::new("T", DimSpec::fixed(Dim::TORQUE), "imposed torque").accepts(Accepts::Time)],
    one_of: &[],
    variables: &[
        VarDef { name: "w", dim: DimSpec::fixed(Dim::FREQUENCY), doc: "angular velocity p - n" },
        VarDef { name: "tau", dim: DimSpec::fixed(Dim::TORQUE), doc: "torque delivered" },
        VarDef { name: "power", dim: POWER, doc: "power delivered to the network" },
    ],
    analogy: Analogy { bond_graph: "Se", mobility: "current source", impedance: "voltage source" },
    describe: |inst| format!("torque source {}, analog current source", show(inst, "T")),
    build: |b| build_through_source(b, "T", "tau", "w", "source: tau = T(t)"),
};

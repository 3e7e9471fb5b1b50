//! `speed_source`: imposes w(p) - w(n), e.g. a motor run at a fixed speed.

use super::*;

pub static KIND: ComponentKind = ComponentKind {
    type_name: "speed_source",
    user: None,
    family: Family::Rotational,
    summary: "Ideal angular velocity source: w(p) - w(n) = w. The value may be a waveform or an expression of t.",
    ports: PN_ROTATIONAL,
    params: &[ParamDef::new("w", DimSpec::fixed(Dim::FREQUENCY), "imposed angular velocity [rad/s]").accepts(Accepts::Time)],
    one_of: &[],
    variables: &[
        VarDef { name: "w", dim: DimSpec::fixed(Dim::FREQUENCY), doc: "angular velocity p - n" },
        VarDef { name: "tau", dim: DimSpec::fixed(Dim::TORQUE), doc: "torque delivered to the network" },
        VarDef { name: "power", dim: POWER, doc: "power delivered to the network" },
    ],
    analogy: Analogy { bond_graph: "Sf", mobility: "voltage source", impedance: "current source" },
    describe: |inst| format!("speed source {}, analog voltage source", show(inst, "w")),
    build: |b| build_across_source(b, "w", "tau", "w", "source: w = w(t)"),
};

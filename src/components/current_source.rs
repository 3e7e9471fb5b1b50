//! `current_source`: imposes the through value. In a mechanical domain, a force or torque source.

use super::*;

pub static KIND: ComponentKind = ComponentKind {
    type_name: "current_source",
    user: None,
    family: Family::Generic,
    summary: "Ideal current (through) source pushing I out of p into the network and back in at n. The value may be a waveform or an expression of t.",
    ports: PN_GENERIC,
    params: &[ParamDef::new("I", THROUGH, "imposed through value").accepts(Accepts::Time)],
    one_of: &[],
    variables: &[
        VarDef { name: "v", dim: ACROSS, doc: "across value p - n" },
        VarDef { name: "i", dim: THROUGH, doc: "through value delivered out of p" },
        VarDef { name: "power", dim: POWER, doc: "power delivered to the network" },
    ],
    analogy: Analogy { bond_graph: "Sf", mobility: "current source (a force source)", impedance: "voltage source" },
    describe: |inst| format!("current source {}", show(inst, "I")),
    build: |b| build_through_source(b, "I", "i", "v", "source: i = I(t)"),
};

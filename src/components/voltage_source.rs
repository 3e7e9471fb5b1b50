//! `voltage_source`: imposes the across value p - n. In a mechanical domain, a velocity source.

use super::*;

pub static KIND: ComponentKind = ComponentKind {
    type_name: "voltage_source",
    user: None,
    family: Family::Generic,
    summary: "Ideal voltage (across) source: v(p) - v(n) = V. The value may be a waveform or an expression of t.",
    ports: PN_GENERIC,
    params: &[ParamDef::new("V", ACROSS, "imposed across value p - n").accepts(Accepts::Time)],
    one_of: &[],
    variables: &[
        VarDef { name: "v", dim: ACROSS, doc: "across value p - n" },
        VarDef { name: "i", dim: THROUGH, doc: "through value delivered out of p into the network" },
        VarDef { name: "power", dim: POWER, doc: "power delivered to the network" },
    ],
    analogy: Analogy { bond_graph: "Se", mobility: "voltage source (a velocity source)", impedance: "current source" },
    describe: |inst| format!("voltage source {}", show(inst, "V")),
    build: |b| build_across_source(b, "V", "i", "v", "source: v = V(t)"),
};

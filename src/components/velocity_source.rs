//! `velocity_source`: imposes v(p) - v(n). The analog of a voltage source.

use super::*;

pub static KIND: ComponentKind = ComponentKind {
    type_name: "velocity_source",
    user: None,
    family: Family::Translational,
    summary:
        "Ideal velocity source: v(p) - v(n) = v. The value may be a waveform or an expression of t.",
    ports: PN_TRANSLATIONAL,
    params: &[
        ParamDef::new("v", DimSpec::fixed(Dim::VELOCITY), "imposed velocity")
            .accepts(Accepts::Time),
    ],
    one_of: &[],
    variables: &[
        VarDef {
            name: "v",
            dim: DimSpec::fixed(Dim::VELOCITY),
            doc: "velocity p - n",
        },
        VarDef {
            name: "f",
            dim: DimSpec::fixed(Dim::FORCE),
            doc: "force delivered to the network",
        },
        VarDef {
            name: "power",
            dim: POWER,
            doc: "power delivered to the network",
        },
    ],
    analogy: Analogy {
        bond_graph: "Sf",
        mobility: "voltage source",
        impedance: "current source",
    },
    describe: |inst| format!("velocity source {}, analog voltage source", show(inst, "v")),
    build: |b| build_across_source(b, "v", "f", "v", "source: v = v(t)"),
};

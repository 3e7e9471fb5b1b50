//! `rotational_damper`: tau = b * w. The analog of a resistor R = 1/b.

use super::*;

pub static KIND: ComponentKind = ComponentKind {
    type_name: "rotational_damper",
    user: None,
    family: Family::Rotational,
    summary: "Linear rotational damper: tau = b*(w(p) - w(n)).",
    ports: PN_ROTATIONAL_HEAT,
    params: &[ParamDef::new(
        "b",
        DimSpec::fixed(Dim([1, 2, -1, 0, 0])),
        "damping coefficient",
    )
    .non_negative()],
    one_of: &[],
    variables: &[
        VarDef {
            name: "w",
            dim: DimSpec::fixed(Dim::FREQUENCY),
            doc: "relative angular velocity p - n",
        },
        VarDef {
            name: "tau",
            dim: DimSpec::fixed(Dim::TORQUE),
            doc: "damping torque",
        },
        VarDef {
            name: "power",
            dim: POWER,
            doc: "power dissipated",
        },
    ],
    analogy: Analogy {
        bond_graph: "R",
        mobility: "resistor R = 1/b",
        impedance: "resistor R = b",
    },
    describe: |inst| {
        format!(
            "rotational damper {}, analog resistor R = {}",
            show(inst, "b"),
            with_unit(inst.value("b").map(|c| 1.0 / c), "ohm")
        )
    },
    build: |b| {
        let c = b.param("b");
        build_conductive(
            b,
            c,
            "tau",
            "w",
            DimSpec::fixed(Dim::TORQUE),
            "viscous: tau = b*w",
        );
    },
};

//! `damper`: f = c * v. The analog of a resistor R = 1/c.

use super::*;

pub static KIND: ComponentKind = ComponentKind {
    type_name: "damper",
    user: None,
    family: Family::Translational,
    summary: "Linear viscous damper: f = c*(v(p) - v(n)).",
    ports: PN_TRANSLATIONAL_HEAT,
    params: &[ParamDef::new(
        "c",
        DimSpec::fixed(Dim([1, 0, -1, 0, 0])),
        "damping coefficient",
    )
    .non_negative()],
    one_of: &[],
    variables: &[
        VarDef {
            name: "v",
            dim: DimSpec::fixed(Dim::VELOCITY),
            doc: "relative velocity p - n",
        },
        VarDef {
            name: "f",
            dim: DimSpec::fixed(Dim::FORCE),
            doc: "damping force",
        },
        VarDef {
            name: "power",
            dim: POWER,
            doc: "power dissipated",
        },
    ],
    analogy: Analogy {
        bond_graph: "R",
        mobility: "resistor R = 1/c",
        impedance: "resistor R = c",
    },
    describe: |inst| {
        format!(
            "damper {}, analog resistor R = {}",
            show(inst, "c"),
            with_unit(inst.value("c").map(|c| 1.0 / c), "ohm")
        )
    },
    build: |b| {
        let c = b.param("c");
        build_conductive(
            b,
            c,
            "f",
            "v",
            DimSpec::fixed(Dim::FORCE),
            "viscous: f = c*v",
        );
    },
};

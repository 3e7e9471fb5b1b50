//! `mass`: f = m * der(v), referenced to the inertial frame. The analog of a capacitor to ground.

use super::*;

pub static KIND: ComponentKind = ComponentKind {
    type_name: "mass",
    user: None,
    family: Family::Translational,
    summary: "Point mass on a translational node, referenced to the inertial frame: f = m*der(v).",
    ports: &[PortDef {
        name: "p",
        domain: PortDomain::Fixed(Domain::Translational),
        optional: None,
        doc: "the node the mass moves with",
    }],
    params: &[
        ParamDef::new("m", DimSpec::fixed(Dim::MASS), "mass").positive(),
        ParamDef::new("v0", DimSpec::fixed(Dim::VELOCITY), "initial velocity").optional(),
        ParamDef::new(
            "x0",
            DimSpec::fixed(Dim::LENGTH),
            "initial position (of `x`, when used)",
        )
        .optional(),
    ],
    one_of: &[],
    variables: &[
        VarDef {
            name: "v",
            dim: DimSpec::fixed(Dim::VELOCITY),
            doc: "velocity",
        },
        VarDef {
            name: "f",
            dim: DimSpec::fixed(Dim::FORCE),
            doc: "force accelerating the mass",
        },
        VarDef {
            name: "power",
            dim: POWER,
            doc: "rate of change of kinetic energy",
        },
    ],
    analogy: Analogy {
        bond_graph: "I",
        mobility: "capacitor C = m to ground",
        impedance: "inductor L = m",
    },
    describe: |inst| {
        format!(
            "mass m = {}, analog capacitor C = {} to ground",
            inst.text("m"),
            with_unit(inst.value("m"), "F")
        )
    },
    build: |b| {
        let m = b.param("m");
        build_capacitive(
            b,
            m,
            "f",
            "v",
            DimSpec::fixed(Dim::FORCE),
            "v0",
            "Newton: f = m*der(v)",
        );
    },
};

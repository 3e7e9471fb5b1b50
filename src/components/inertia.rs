//! `inertia`: tau = J * der(w), referenced to the fixed housing. The analog of a capacitor to ground.

use super::*;

pub static KIND: ComponentKind = ComponentKind {
    type_name: "inertia",
    user: None,
    family: Family::Rotational,
    summary: "Rotational inertia on a rotational node, referenced to the housing: tau = J*der(w).",
    ports: &[PortDef {
        name: "p",
        domain: PortDomain::Fixed(Domain::Rotational),
        optional: None,
        doc: "the node the inertia turns with",
    }],
    params: &[
        ParamDef::new(
            "J",
            DimSpec::fixed(Dim([1, 2, 0, 0, 0])),
            "moment of inertia",
        )
        .positive(),
        ParamDef::new(
            "w0",
            DimSpec::fixed(Dim::FREQUENCY),
            "initial angular velocity",
        )
        .optional(),
        ParamDef::new(
            "phi0",
            DimSpec::fixed(Dim::ANGLE),
            "initial angle (of `phi`, when used)",
        )
        .optional(),
    ],
    one_of: &[],
    variables: &[
        VarDef {
            name: "w",
            dim: DimSpec::fixed(Dim::FREQUENCY),
            doc: "angular velocity",
        },
        VarDef {
            name: "tau",
            dim: DimSpec::fixed(Dim::TORQUE),
            doc: "torque accelerating the inertia",
        },
        VarDef {
            name: "power",
            dim: POWER,
            doc: "rate of change of kinetic energy",
        },
    ],
    analogy: Analogy {
        bond_graph: "I",
        mobility: "capacitor C = J to ground",
        impedance: "inductor L = J",
    },
    describe: |inst| {
        format!(
            "inertia J = {}, analog capacitor C = {} to ground",
            inst.text("J"),
            with_unit(inst.value("J"), "F")
        )
    },
    build: |b| {
        let j = b.param("J");
        build_capacitive(
            b,
            j,
            "tau",
            "w",
            DimSpec::fixed(Dim::TORQUE),
            "w0",
            "Newton: tau = J*der(w)",
        );
    },
};

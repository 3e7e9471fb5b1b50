//! `torsion_spring`: der(tau) = k * w. The analog of an inductor L = 1/k.

use super::*;

pub static KIND: ComponentKind = ComponentKind {
    type_name: "torsion_spring",
    user: None,
    family: Family::Rotational,
    summary: "Linear torsion spring: der(tau) = k*(w(p) - w(n)).",
    ports: PN_ROTATIONAL,
    params: &[
        ParamDef::new(
            "k",
            DimSpec::fixed(Dim::TORQUE),
            "torsional stiffness [N*m/rad]",
        )
        .non_negative(),
        ParamDef::new(
            "tau0",
            DimSpec::fixed(Dim::TORQUE),
            "initial torque (preload)",
        )
        .optional(),
    ],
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
            doc: "spring torque",
        },
        VarDef {
            name: "power",
            dim: POWER,
            doc: "rate of change of stored energy",
        },
    ],
    analogy: Analogy {
        bond_graph: "C",
        mobility: "inductor L = 1/k",
        impedance: "capacitor C = 1/k",
    },
    describe: |inst| {
        format!(
            "torsion spring {}, analog inductor L = {}",
            show(inst, "k"),
            with_unit(inst.value("k").map(|k| 1.0 / k), "H")
        )
    },
    build: |b| {
        let k = b.param("k");
        let tau = build_inductive(
            b,
            div(Expr::num(1.0), k),
            "tau",
            "w",
            DimSpec::fixed(Dim::TORQUE),
            "Hooke: der(tau) = k*w",
        );
        if b.has_param("tau0") {
            let t0 = b.param("tau0");
            b.initial(tau, t0);
        }
    },
};

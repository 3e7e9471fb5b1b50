//! `rotational_friction`: Coulomb torque Tc, smoothed, with optional breakaway and viscous parts.

use super::*;

const TORQUE: DimSpec = DimSpec::fixed(Dim::TORQUE);
const SPEED: DimSpec = DimSpec::fixed(Dim::FREQUENCY);

pub static KIND: ComponentKind = ComponentKind {
    type_name: "rotational_friction",
    user: None,
    family: Family::Rotational,
    summary: "Rotational friction: sliding, tau = sgn(w)*(Tc + (Tbrk - Tc)*exp(-(w/(sqrt(2)*w_brk))^2)) + b*w (Simscape's Rotational Friction); with law \"hybrid\" (the default) it sticks while the torque needed stays within Tbrk (else Tc), as Modelica's friction; with law \"smooth\" tanh(w/w_th) stands for sgn(w) and it never sticks.",
    ports: PN_ROTATIONAL_HEAT,
    params: &[
        ParamDef::new("law", DimSpec::fixed(Dim::NONE), "friction law: \"hybrid\" sticks and slips (stuck/sliding modes with events, as Modelica), \"smooth\" replaces sgn(v) by tanh(v/v_th) and cannot stick").choice(&["hybrid", "smooth"]).default_matters("hybrid"),
        ParamDef::new("Tc", TORQUE, "Coulomb friction torque; may depend on model variables").non_negative().accepts(Accepts::Variables),
        ParamDef::new("b", DimSpec::fixed(Dim([1, 2, -1, 0, 0])), "viscous coefficient").optional().non_negative(),
        ParamDef::new("Tbrk", TORQUE, "breakaway torque; none when left out").optional().non_negative(),
        ParamDef::new("w_brk", SPEED, "breakaway angular velocity (with Tbrk)").default_matters("0.1 rad/s").positive(),
        ParamDef::new("w_th", SPEED, "smoothing angular velocity of law \"smooth\": tanh(w/w_th) stands for sgn(w)").default_matters("0.01 rad/s").positive().only_with("law", "smooth"),
    ],
    one_of: &[],
    variables: &[
        VarDef { name: "w", dim: SPEED, doc: "relative angular velocity p - n" },
        VarDef { name: "tau", dim: TORQUE, doc: "friction torque" },
        VarDef { name: "power", dim: POWER, doc: "power dissipated" },
    ],
    analogy: Analogy { bond_graph: "R", mobility: "nonlinear resistor", impedance: "nonlinear resistor" },
    describe: |inst| format!("rotational Coulomb friction {}, analog nonlinear resistor", show(inst, "Tc")),
    build: |b| {
        let tc = b.param("Tc");
        build_friction(
            b,
            tc,
            FrictionNames { through_dim: TORQUE, through: "tau", across: "w", v_th: "w_th", brk: "Tbrk", v_brk: "w_brk", viscous: "b" },
        );
    },
};

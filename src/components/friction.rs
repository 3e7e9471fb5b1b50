//! `friction`: Coulomb friction (mu*normal or Fc), smoothed, with optional breakaway and viscous parts.

use super::*;

const FORCE: DimSpec = DimSpec::fixed(Dim::FORCE);
const SPEED: DimSpec = DimSpec::fixed(Dim::VELOCITY);

pub static KIND: ComponentKind = ComponentKind {
    type_name: "friction",
    user: None,
    family: Family::Translational,
    summary: "Translational friction: sliding, f = sgn(v)*(Fc + (Fbrk - Fc)*exp(-(v/(sqrt(2)*v_brk))^2)) + c*v (Simscape's Translational Friction), with Fc = mu*normal or given; with law \"hybrid\" (the default) it sticks while the force needed stays within Fbrk (else Fc), as Modelica's friction; with law \"smooth\" tanh(v/v_th) stands for sgn(v) and it never sticks.",
    ports: PN_TRANSLATIONAL_HEAT,
    params: &[
        ParamDef::new("law", DimSpec::fixed(Dim::NONE), "friction law: \"hybrid\" sticks and slips (stuck/sliding modes with events, as Modelica), \"smooth\" replaces sgn(v) by tanh(v/v_th) and cannot stick").choice(&["hybrid", "smooth"]).default_matters("hybrid"),
        ParamDef::new("mu", DimSpec::fixed(Dim::NONE), "Coulomb coefficient (with `normal`)").optional().non_negative(),
        ParamDef::new("normal", FORCE, "normal force; may depend on model variables, e.g. abs(yoke.fx)").optional().accepts(Accepts::Variables),
        ParamDef::new("Fc", FORCE, "Coulomb force (instead of mu and normal)").optional().non_negative(),
        ParamDef::new("c", DimSpec::fixed(Dim([1, 0, -1, 0, 0])), "viscous coefficient").optional().non_negative(),
        ParamDef::new("Fbrk", FORCE, "breakaway force (Stribeck peak at rest); none when left out").optional().non_negative(),
        ParamDef::new("v_brk", SPEED, "breakaway velocity (with Fbrk)").default_matters("0.1 m/s").positive(),
        ParamDef::new("v_th", SPEED, "smoothing velocity of law \"smooth\": tanh(v/v_th) stands for sgn(v)").default_matters("1e-4 m/s").positive().only_with("law", "smooth"),
    ],
    one_of: &[&["mu", "normal"], &["Fc"]],
    variables: &[
        VarDef { name: "v", dim: SPEED, doc: "sliding velocity p - n" },
        VarDef { name: "f", dim: FORCE, doc: "friction force" },
        VarDef { name: "power", dim: POWER, doc: "power dissipated" },
    ],
    analogy: Analogy { bond_graph: "R", mobility: "nonlinear resistor", impedance: "nonlinear resistor" },
    describe: |inst| {
        let level = if inst.has("Fc") { show(inst, "Fc") } else { format!("{} x normal {}", show(inst, "mu"), inst.text("normal")) };
        format!("Coulomb friction {level}, analog nonlinear resistor")
    },
    build: |b| {
        let coulomb = if b.has_param("Fc") { b.param("Fc") } else { mul(b.param("mu"), b.param("normal")) };
        build_friction(
            b,
            coulomb,
            FrictionNames { through_dim: FORCE, through: "f", across: "v", v_th: "v_th", brk: "Fbrk", v_brk: "v_brk", viscous: "c" },
        );
    },
};

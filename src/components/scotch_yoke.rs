//! `scotch_yoke`: the seed's eccentric pin in a slotted bridge, a transformer modulated by the angle.

use super::*;

const SPEED: DimSpec = DimSpec::fixed(Dim::FREQUENCY);
const FORCE: DimSpec = DimSpec::fixed(Dim::FORCE);
const VEL: DimSpec = DimSpec::fixed(Dim::VELOCITY);
const LEN: DimSpec = DimSpec::fixed(Dim::LENGTH);

pub static KIND: ComponentKind = ComponentKind {
    type_name: "scotch_yoke",
    user: None,
    family: Family::Coupling,
    summary: "Scotch-yoke (thesis section 4.2.1): der(angle) = w, v_x = r*cos(angle)*w, v_y = r*sin(angle)*w, and the shaft torque tau = r*cos(angle)*fx + r*sin(angle)*fy. A transformer with two angle-modulated ratios; x = r*sin(angle), y = -r*cos(angle).",
    ports: &[
        PortDef { name: "shaft", domain: PortDomain::Fixed(Domain::Rotational), optional: None, doc: "the crank's node" },
        PortDef { name: "x", domain: PortDomain::Fixed(Domain::Translational), optional: None, doc: "the bridge (cutter) motion along x" },
        PortDef { name: "y", domain: PortDomain::Fixed(Domain::Translational), optional: Some(Absent::Unconnected), doc: "the pin sliding in the slot along y (free when left out)" },
    ],
    params: &[
        ParamDef::new("r", LEN, "eccentric pin radius").positive(),
        ParamDef::new("angle0", DimSpec::fixed(Dim::ANGLE), "initial crank angle (0: pin at x = 0, y = -r)").default_matters("0"),
    ],
    one_of: &[],
    variables: &[
        VarDef { name: "angle", dim: DimSpec::fixed(Dim::ANGLE), doc: "crank angle, the integral of the shaft speed [rad]" },
        VarDef { name: "w", dim: SPEED, doc: "shaft speed" },
        VarDef { name: "x", dim: LEN, doc: "pin position along x, r*sin(angle)" },
        VarDef { name: "y", dim: LEN, doc: "pin position along y, -r*cos(angle)" },
        VarDef { name: "vx", dim: VEL, doc: "pin velocity along x" },
        VarDef { name: "vy", dim: VEL, doc: "pin velocity along y" },
        VarDef { name: "fx", dim: FORCE, doc: "force the pin exerts on the x network (the thesis's F_x)" },
        VarDef { name: "fy", dim: FORCE, doc: "force the pin exerts on the y network (the thesis's F_y; 0 when y is left out)" },
        VarDef { name: "tau", dim: DimSpec::fixed(Dim::TORQUE), doc: "load torque the yoke takes from the shaft" },
        VarDef { name: "power", dim: POWER, doc: "power taken from the network (zero: ideal)" },
    ],
    analogy: Analogy {
        bond_graph: "MTF (two modulated transformers from the shaft's 1-junction)",
        mobility: "transformer with ratios r*cos(angle) into x and r*sin(angle) into y",
        impedance: "transformer with ratios 1/(r*cos(angle)) and 1/(r*sin(angle))",
    },
    describe: |inst| format!("Scotch-yoke {}, analog transformer of ratios r*cos(angle), r*sin(angle)", show(inst, "r")),
    build: |b| {
        use crate::expr::Func;
        let angle = b.unknown("angle", DimSpec::fixed(Dim::ANGLE));
        let tau = b.unknown("tau", DimSpec::fixed(Dim::TORQUE));
        let fx = b.unknown("fx", FORCE);
        let w = b.across("shaft");
        let r = b.param("r");
        let cx = mul(r.clone(), call(Func::Cos, vec![angle.clone()]));
        let cy = mul(r.clone(), call(Func::Sin, vec![angle.clone()]));
        let d_angle = b.der(&angle);
        b.equation(d_angle, w.clone(), "crank angle: der(angle) = w");
        let vx = b.across("x");
        b.equation(vx.clone(), mul(cx.clone(), w.clone()), "kinematics: v_x = r*cos(angle)*w");
        b.through("shaft", tau.clone());
        b.through("x", neg(fx.clone()));
        let mut load = mul(cx, fx.clone());
        let mut out_power = mul(fx.clone(), vx.clone());
        if b.connected("y") {
            let fy = b.unknown("fy", FORCE);
            let vy = b.across("y");
            b.equation(vy.clone(), mul(cy.clone(), w.clone()), "kinematics: v_y = r*sin(angle)*w");
            b.through("y", neg(fy.clone()));
            load = add(load, mul(cy, fy.clone()));
            out_power = add(out_power, mul(fy, vy.clone()));
            b.observe("vy", vy);
        } else {
            b.observe("fy", Expr::num(0.0));
            b.observe("vy", mul(cy, w.clone()));
        }
        b.equation(tau.clone(), load, "power conserved: tau = r*cos(angle)*fx + r*sin(angle)*fy");
        b.observe("w", w.clone());
        b.observe("vx", vx);
        b.observe("x", mul(r.clone(), call(Func::Sin, vec![angle.clone()])));
        b.observe("y", neg(mul(r, call(Func::Cos, vec![angle.clone()]))));
        b.observe("power", sub(mul(tau, w), out_power));
        let a0 = b.param("angle0");
        b.initial(angle, a0);
    },
};

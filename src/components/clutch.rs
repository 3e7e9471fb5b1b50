//! Clutches with a normalized normal force, after Modelica's Rotational.Components.Clutch and
//! OneWayClutch (with a constant mu). `clutch`: engaged by `f_normalized` (a signal, 0 to 1),
//! it slides with `cgeo*mu*fn_max*f_normalized` against the relative motion of its flanges and
//! holds them together up to `peak` times that; left with `n` out, it is a brake against the
//! housing. `one_way_clutch` adds a freewheel beside it: the output (`p`) may run ahead of the
//! input (`n`), w = w(p) - w(n) >= 0, never behind it. Both stick and slip as the hybrid
//! frictions do (modes with events).

use super::*;

const TORQUE: DimSpec = DimSpec::fixed(Dim::TORQUE);

const PORTS: &[PortDef] = &[
    PortDef {
        name: "p",
        domain: PortDomain::Fixed(Domain::Rotational),
        optional: None,
        doc: "flange_b (the output)",
    },
    PortDef {
        name: "n",
        domain: PortDomain::Fixed(Domain::Rotational),
        optional: Some(Absent::Ground),
        doc: "flange_a (the input; the housing when left out: a brake)",
    },
];

const PARAMS: &[ParamDef] = &[
        ParamDef::new("fn_max", DimSpec::fixed(Dim::FORCE), "maximum normal force").non_negative(),
        ParamDef::new("f_normalized", DimSpec::fixed(Dim::NONE), "engagement, 0 (free) to 1 (fn_max): a constant, an expression of t or of model variables, or a waveform").accepts(Accepts::Variables),
        ParamDef::new("mu", DimSpec::fixed(Dim::NONE), "friction coefficient").default_matters("0.5").non_negative(),
        ParamDef::new("cgeo", DimSpec::fixed(Dim::LENGTH), "geometry constant: torque = cgeo*mu*normal force").default_matters("1 m").positive(),
        ParamDef::new("peak", DimSpec::fixed(Dim::NONE), "static over sliding torque (at least 1)").default_matters("1"),
];

const VARIABLES: &[VarDef] = &[
    VarDef {
        name: "w",
        dim: DimSpec::fixed(Dim::FREQUENCY),
        doc: "relative angular velocity w(p) - w(n) (Modelica's w_rel; its angle phi_rel is `phi`)",
    },
    VarDef {
        name: "w_rel",
        dim: DimSpec::fixed(Dim::FREQUENCY),
        doc: "the same as `w`, by Modelica's name",
    },
    VarDef {
        name: "tau",
        dim: TORQUE,
        doc: "torque transmitted, into the element at p (Modelica's flange_b.tau)",
    },
    VarDef {
        name: "power",
        dim: POWER,
        doc: "power dissipated while sliding",
    },
];

pub static CLUTCH: ComponentKind = ComponentKind {
    type_name: "clutch",
    user: None,
    family: Family::Rotational,
    summary: "Friction clutch or brake (Modelica.Mechanics.Rotational.Components.Clutch, or Brake with n left out, with a constant mu): engaged by f_normalized (0 to 1), it slides with the torque cgeo*mu*fn_max*f_normalized against the relative motion and holds its flanges together up to peak times that; disengaged it transmits nothing. Stick and slip are modes with events, as for the hybrid frictions.",
    ports: PORTS,
    params: PARAMS,
    one_of: &[],
    variables: VARIABLES,
    analogy: Analogy { bond_graph: "R (switched)", mobility: "a nonlinear resistor, shorted while stuck", impedance: "a nonlinear resistor, open while stuck" },
    describe: |inst| format!("clutch, {} at full engagement", show(inst, "fn_max")),
    build: |b| build_clutch(b, false),
};

pub static ONE_WAY: ComponentKind = ComponentKind {
    type_name: "one_way_clutch",
    user: None,
    family: Family::Rotational,
    summary: "One-way clutch (Modelica.Mechanics.Rotational.Components.OneWayClutch with a constant mu): a freewheel that lets p run ahead of n (w = w(p) - w(n) >= 0) and locks when n would overtake p, beside a friction clutch engaged by f_normalized: sliding forward it transmits cgeo*mu*fn_max*f_normalized, stuck it holds up to peak times that (a disengaged clutch holds 1e-4*cgeo*mu*fn_max forward, as in Modelica). Stick and slip are modes with events, as for the hybrid frictions.",
    ports: PORTS,
    params: PARAMS,
    one_of: &[],
    variables: VARIABLES,
    analogy: Analogy { bond_graph: "R (switched, one-way)", mobility: "an ideal diode beside a nonlinear resistor", impedance: "an ideal diode beside a nonlinear resistor" },
    describe: |inst| format!("one-way clutch, {} at full engagement", show(inst, "fn_max")),
    build: |b| build_clutch(b, true),
};

fn build_clutch(b: &mut Builder, one_way: bool) {
    use crate::expr::Func;
    let (w, tau) = two_terminal(b, "tau", "w", TORQUE);
    b.observe("w_rel", w.clone());
    let normal = mul(
        b.param("fn_max"),
        call(Func::Max, vec![b.param("f_normalized"), Expr::num(0.0)]),
    );
    let per_newton = mul(b.param("cgeo"), b.param("mu"));
    let level = mul(per_newton.clone(), normal);
    let limit = if one_way {
        let peak = call(Func::Max, vec![b.param("peak"), Expr::num(1.0 + 1e-4)]);
        // Disengaged, the clutch still holds a trace of its capacity forward, so that the
        // freewheel's release is an event at a torque near zero, as in Modelica.
        let low = mul(Expr::num(1e-4), mul(per_newton, b.param("fn_max")));
        let forward = call(Func::Max, vec![mul(peak, level.clone()), low]);
        // The stuck test is |tau| against the limit; backward the freewheel holds anything,
        // so its limit there grows with the torque: forward + 2*max(-tau, 0) keeps |tau|
        // below it.
        let backward = mul(
            Expr::num(2.0),
            call(Func::Max, vec![neg(tau.clone()), Expr::num(0.0)]),
        );
        call(Func::NoEvent, vec![add(forward, backward)])
    } else {
        // Disengaged it holds nothing: a static limit of zero always slides.
        let peak = call(Func::Max, vec![b.param("peak"), Expr::num(1.0)]);
        mul(peak, level.clone())
    };
    let m = b.mode();
    let sliding = mul(m.clone(), m.clone());
    let stuck = sub(Expr::num(1.0), sliding.clone());
    let acceleration = sub(b.der(&b.across("p")), b.der(&b.across("n")));
    b.equation(
        add(mul(stuck, acceleration), mul(sliding.clone(), tau.clone())),
        mul(sliding, mul(m, level)),
        "clutch: stuck, the relative speed holds and the torque is what the network needs; sliding, the clutch's torque against the motion",
    );
    b.hybrid = Some(HybridDecl {
        velocity: w,
        force: tau,
        limit,
    });
}

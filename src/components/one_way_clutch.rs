//! `one_way_clutch`: Modelica's OneWayClutch, a freewheel beside a friction clutch. The output
//! (`p`) may run ahead of the input (`n`), w = w(p) - w(n) >= 0, but never behind it: the
//! freewheel locks. Engaged by `f_normalized` (a signal, 0 to 1), the clutch drags forward
//! sliding with `cgeo*mu*fn_max*f_normalized` and holds it stuck up to `peak` times that.

use super::*;

const TORQUE: DimSpec = DimSpec::fixed(Dim::TORQUE);

pub static KIND: ComponentKind = ComponentKind {
    type_name: "one_way_clutch",
    user: None,
    family: Family::Rotational,
    summary: "One-way clutch (Modelica.Mechanics.Rotational.Components.OneWayClutch with a constant mu): a freewheel that lets p run ahead of n (w = w(p) - w(n) >= 0) and locks when n would overtake p, beside a friction clutch engaged by f_normalized: sliding forward it transmits cgeo*mu*fn_max*f_normalized, stuck it holds up to peak times that (a disengaged clutch holds 1e-4*cgeo*mu*fn_max forward, as in Modelica). Stick and slip are modes with events, as for the hybrid frictions.",
    ports: &[
        PortDef { name: "p", domain: PortDomain::Fixed(Domain::Rotational), optional: None, doc: "output flange (Modelica's flange_b)" },
        PortDef { name: "n", domain: PortDomain::Fixed(Domain::Rotational), optional: Some(Absent::Ground), doc: "input flange (Modelica's flange_a; the housing when left out)" },
    ],
    params: &[
        ParamDef::new("fn_max", DimSpec::fixed(Dim::FORCE), "maximum normal force").non_negative(),
        ParamDef::new("f_normalized", DimSpec::fixed(Dim::NONE), "engagement, 0 (free) to 1 (fn_max): a constant, an expression of t or of model variables, or a waveform").accepts(Accepts::Variables),
        ParamDef::new("mu", DimSpec::fixed(Dim::NONE), "friction coefficient").default_matters("0.5").non_negative(),
        ParamDef::new("cgeo", DimSpec::fixed(Dim::LENGTH), "geometry constant: torque = cgeo*mu*normal force").default_matters("1 m").positive(),
        ParamDef::new("peak", DimSpec::fixed(Dim::NONE), "static over sliding torque (at least 1)").default_matters("1"),
    ],
    one_of: &[],
    variables: &[
        VarDef { name: "w", dim: DimSpec::fixed(Dim::FREQUENCY), doc: "relative angular velocity w(p) - w(n), never negative (Modelica's w_rel)" },
        VarDef { name: "w_rel", dim: DimSpec::fixed(Dim::FREQUENCY), doc: "the same as `w`, by Modelica's name (its angle phi_rel is `phi`)" },
        VarDef { name: "tau", dim: TORQUE, doc: "torque transmitted, into the element at p (Modelica's flange_b.tau)" },
        VarDef { name: "power", dim: POWER, doc: "power dissipated while sliding" },
    ],
    analogy: Analogy { bond_graph: "R (switched, one-way)", mobility: "an ideal diode beside a nonlinear resistor", impedance: "an ideal diode beside a nonlinear resistor" },
    describe: |inst| format!("one-way clutch, {} at full engagement", show(inst, "fn_max")),
    build: |b| {
        use crate::expr::Func;
        let (w, tau) = two_terminal(b, "tau", "w", TORQUE);
        b.observe("w_rel", w.clone());
        let normal = mul(b.param("fn_max"), call(Func::Max, vec![b.param("f_normalized"), Expr::num(0.0)]));
        let per_newton = mul(b.param("cgeo"), b.param("mu"));
        let level = mul(per_newton.clone(), normal);
        let peak = call(Func::Max, vec![b.param("peak"), Expr::num(1.0 + 1e-4)]);
        // Disengaged, the clutch still holds a trace of its capacity forward, so that the
        // freewheel's release is an event at a torque near zero, as in Modelica.
        let low = mul(Expr::num(1e-4), mul(per_newton, b.param("fn_max")));
        let forward = call(Func::Max, vec![mul(peak, level.clone()), low]);
        // The stuck test is |tau| against the limit; backward the freewheel holds anything, so
        // its limit there grows with the torque: forward + 2*max(-tau, 0) keeps |tau| below it.
        let backward = mul(Expr::num(2.0), call(Func::Max, vec![neg(tau.clone()), Expr::num(0.0)]));
        let limit = call(Func::NoEvent, vec![add(forward, backward)]);
        let m = b.mode();
        let sliding = mul(m.clone(), m.clone());
        let stuck = sub(Expr::num(1.0), sliding.clone());
        let acceleration = sub(b.der(&b.across("p")), b.der(&b.across("n")));
        b.equation(
            add(mul(stuck, acceleration), mul(sliding.clone(), tau.clone())),
            mul(sliding, mul(m, level)),
            "one-way clutch: stuck, the relative speed holds and the torque is what the network needs; sliding forward, the clutch's torque",
        );
        b.hybrid = Some(HybridDecl { velocity: w, force: tau, limit });
    },
};

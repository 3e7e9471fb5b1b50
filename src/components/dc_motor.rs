//! `dc_motor`: a permanent-magnet DC motor, winding (R, L), converter (K) and rotor (J, B, Tc) in one.

use super::*;

const SPEED: DimSpec = DimSpec::fixed(Dim::FREQUENCY);
const TORQUE: DimSpec = DimSpec::fixed(Dim::TORQUE);

pub static KIND: ComponentKind = ComponentKind {
    type_name: "dc_motor",
    user: None,
    family: Family::Coupling,
    summary: "Permanent-magnet DC motor (thesis section 4.1.2): v = R*i + L*der(i) + K*w and tau = K*i - J*der(w) - B*w - Tc*sgn(w), where tau is the torque delivered to the shaft node; with law \"hybrid\" (the default) the rotor sticks while the torque on it stays within Tc, with law \"smooth\" tanh(w/w_th) stands for sgn(w).",
    ports: &[
        PortDef { name: "p", domain: PortDomain::Fixed(Domain::Electrical), optional: None, doc: "positive electrical terminal" },
        PortDef { name: "n", domain: PortDomain::Fixed(Domain::Electrical), optional: Some(Absent::Ground), doc: "negative electrical terminal (ground when left out)" },
        PortDef { name: "shaft", domain: PortDomain::Fixed(Domain::Rotational), optional: None, doc: "the rotor's node; the stator is the fixed housing" },
        PortDef { name: "heat", domain: PortDomain::Fixed(Domain::Thermal), optional: Some(Absent::Unconnected), doc: "heat port: the winding's copper loss R*i^2 and the rotor's friction loss flow out of it into a thermal network (not connected when left out)" },
    ],
    params: &[
        ParamDef::new("R", DimSpec::fixed(Dim([1, 2, -3, -2, 0])), "winding resistance").non_negative(),
        ParamDef::new("L", DimSpec::fixed(Dim([1, 2, -2, -2, 0])), "winding inductance").non_negative(),
        ParamDef::new("K", DimSpec::fixed(Dim([1, 2, -2, -1, 0])), "motor constant (back-emf V*s/rad = torque N*m/A)").positive(),
        ParamDef::new("J", DimSpec::fixed(Dim([1, 2, 0, 0, 0])), "rotor inertia").non_negative(),
        ParamDef::new("B", DimSpec::fixed(Dim([1, 2, -1, 0, 0])), "viscous friction of the rotor").default("0").non_negative(),
        ParamDef::new("Tc", TORQUE, "Coulomb friction torque of the rotor").default("0").non_negative(),
        ParamDef::new("law", DimSpec::fixed(Dim::NONE), "rotor friction law: \"hybrid\" sticks and slips (a rotor held by Tc until the torque exceeds it, as Modelica), \"smooth\" replaces sgn(w) by tanh(w/w_th) and cannot stick").choice(&["hybrid", "smooth"]).default_matters("hybrid"),
        ParamDef::new("w_th", SPEED, "smoothing angular velocity of law \"smooth\": tanh(w/w_th) stands for sgn(w)").default_matters("0.01 rad/s").positive().only_with("law", "smooth"),
        ParamDef::new("i0", DimSpec::fixed(Dim::CURRENT), "initial current").optional(),
        ParamDef::new("w0", SPEED, "initial speed").optional(),
    ],
    one_of: &[],
    variables: &[
        VarDef { name: "v", dim: DimSpec::fixed(Dim::VOLTAGE), doc: "terminal voltage p - n" },
        VarDef { name: "i", dim: DimSpec::fixed(Dim::CURRENT), doc: "winding current, into p" },
        VarDef { name: "w", dim: SPEED, doc: "rotor speed" },
        VarDef { name: "tau", dim: TORQUE, doc: "torque delivered to the shaft node" },
        VarDef { name: "power", dim: POWER, doc: "power taken from the network (electrical in minus mechanical out): the motor's losses and stored energy rate" },
        VarDef { name: "p_copper", dim: POWER, doc: "copper loss in the winding, R*i^2" },
        VarDef { name: "tau_f", dim: TORQUE, doc: "rotor friction torque, B*w plus the Coulomb part (Tc*sgn(w) sliding, what holds the rotor while stuck; Tc*tanh(w/w_th) with law \"smooth\")" },
        VarDef { name: "p_friction", dim: POWER, doc: "rotor friction loss, tau_f*w" },
    ],
    analogy: Analogy {
        bond_graph: "GY (with R, I on the electrical side and I, R on the mechanical side)",
        mobility: "R and L in series, a transformer K (v = K*w), then capacitor C = J and resistor 1/B to ground",
        impedance: "R and L in series, a gyrator K, then inductor L = J and resistor B in series",
    },
    describe: |inst| {
        format!(
            "DC motor {}, {}, {}, {} (analog capacitor C = {} on the shaft), {}, {}",
            show(inst, "R"),
            show(inst, "L"),
            show(inst, "K"),
            show(inst, "J"),
            with_unit(inst.value("J"), "F"),
            show(inst, "B"),
            show(inst, "Tc")
        )
    },
    build: |b| {
        use crate::expr::Func;
        let i = b.unknown("i", DimSpec::fixed(Dim::CURRENT));
        let tau = b.unknown("tau", TORQUE);
        let v = across_pn(b, "p", "n");
        let w = b.across("shaft");
        b.through("p", i.clone());
        b.through("n", neg(i.clone()));
        b.through("shaft", neg(tau.clone()));
        let di = b.der(&i);
        let dw = b.der(&w);
        let (r, l, k, j) = (b.param("R"), b.param("L"), b.param("K"), b.param("J"));
        b.equation(v.clone(), add(add(mul(r, i.clone()), mul(l, di)), mul(k.clone(), w.clone())), "winding: v = R*i + L*der(i) + K*w");
        let smooth = crate::equations::symbolic::as_num(&b.param("law")) == Some(1.0);
        let no_coulomb = crate::equations::symbolic::as_num(&b.param("Tc")) == Some(0.0);
        let viscous = mul(b.param("B"), w.clone());
        let friction = if smooth {
            add(viscous, mul(b.param("Tc"), call(Func::Tanh, vec![div(w.clone(), b.param("w_th"))])))
        } else if no_coulomb {
            viscous
        } else {
            // The stick-slip law of `build_friction`, on the rotor against the housing: the
            // Coulomb torque is an unknown, Tc*m sliding and what holds the rotor while stuck.
            let coulomb = b.unknown("tau_c", TORQUE);
            let m = b.mode();
            let sliding = mul(m.clone(), m.clone());
            let stuck = sub(Expr::num(1.0), sliding.clone());
            b.equation(
                add(mul(stuck, dw.clone()), mul(sliding.clone(), coulomb.clone())),
                mul(sliding, mul(m, b.param("Tc"))),
                "rotor friction: stuck, the rotor holds (der(w) = 0) and the Coulomb torque is what holds it; sliding, Tc with the sign of w",
            );
            b.hybrid = Some(HybridDecl {
                velocity: w.clone(),
                force: coulomb.clone(),
                limit: b.param("Tc"),
            });
            add(viscous, coulomb)
        };
        b.equation(tau.clone(), sub(sub(mul(k, i.clone()), mul(j, dw)), friction.clone()), "rotor: tau = K*i - J*der(w) - tau_f, tau_f = B*w + the Coulomb torque");
        b.observe("tau_f", friction.clone());
        b.observe("p_copper", mul(b.param("R"), mul(i.clone(), i.clone())));
        b.observe("p_friction", mul(friction.clone(), w.clone()));
        let losses = add(mul(b.param("R"), mul(i.clone(), i.clone())), mul(friction, w.clone()));
        send_loss_to_heat_port(b, losses);
        b.observe("v", v.clone());
        b.observe("w", w.clone());
        b.observe("power", sub(mul(v, i.clone()), mul(w.clone(), tau)));
        if b.has_param("i0") {
            let i0 = b.param("i0");
            b.initial(i, i0);
        }
        if b.has_param("w0") {
            let w0 = b.param("w0");
            b.initial(w, w0);
        }
    },
};

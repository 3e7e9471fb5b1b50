//! `emf`: the bare electromechanical converter, v = K*w and tau = K*i (a transformer in the
//! mobility analogy, which ties the voltage to the speed, and a gyrator in the impedance analogy
//! and the bond graph).

use super::*;

pub static KIND: ComponentKind = ComponentKind {
    type_name: "emf",
    user: None,
    family: Family::Coupling,
    summary: "Ideal electromechanical converter: v(p) - v(n) = K*w and the torque delivered to the shaft node is K*i.",
    ports: &[
        PortDef { name: "p", domain: PortDomain::Fixed(Domain::Electrical), optional: None, doc: "positive electrical terminal" },
        PortDef { name: "n", domain: PortDomain::Fixed(Domain::Electrical), optional: Some(Absent::Ground), doc: "negative electrical terminal (ground when left out)" },
        PortDef { name: "shaft", domain: PortDomain::Fixed(Domain::Rotational), optional: None, doc: "the rotor's node" },
    ],
    params: &[ParamDef::new("K", DimSpec::fixed(Dim([1, 2, -2, -1, 0])), "motor constant").positive()],
    one_of: &[],
    variables: &[
        VarDef { name: "v", dim: DimSpec::fixed(Dim::VOLTAGE), doc: "voltage p - n" },
        VarDef { name: "i", dim: DimSpec::fixed(Dim::CURRENT), doc: "current into p" },
        VarDef { name: "w", dim: DimSpec::fixed(Dim::FREQUENCY), doc: "shaft speed" },
        VarDef { name: "tau", dim: DimSpec::fixed(Dim::TORQUE), doc: "torque delivered to the shaft node" },
        VarDef { name: "power", dim: POWER, doc: "power taken from the network (zero: the converter is lossless)" },
    ],
    analogy: Analogy { bond_graph: "GY", mobility: "transformer K (v = K*w ties across to across)", impedance: "gyrator K" },
    describe: |inst| format!("electromechanical converter {}, analog transformer", show(inst, "K")),
    build: |b| {
        let i = b.unknown("i", DimSpec::fixed(Dim::CURRENT));
        let tau = b.unknown("tau", DimSpec::fixed(Dim::TORQUE));
        let v = across_pn(b, "p", "n");
        let w = b.across("shaft");
        b.through("p", i.clone());
        b.through("n", neg(i.clone()));
        b.through("shaft", neg(tau.clone()));
        let k = b.param("K");
        b.equation(v.clone(), mul(k.clone(), w.clone()), "back emf: v = K*w");
        b.equation(tau.clone(), mul(k, i.clone()), "torque: tau = K*i");
        b.observe("v", v.clone());
        b.observe("w", w.clone());
        b.observe("power", sub(mul(v, i), mul(w, tau)));
    },
};

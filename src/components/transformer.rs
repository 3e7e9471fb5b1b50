//! `transformer`: across2 = n*across1, through1 = -n*through2, between any two domains.

use super::*;

const PORTS: &[PortDef] = &[
    PortDef {
        name: "p1",
        domain: PortDomain::Group(0),
        optional: None,
        doc: "primary, positive terminal",
    },
    PortDef {
        name: "n1",
        domain: PortDomain::Group(0),
        optional: Some(Absent::Ground),
        doc: "primary, negative terminal (ground when left out)",
    },
    PortDef {
        name: "p2",
        domain: PortDomain::Group(1),
        optional: None,
        doc: "secondary, positive terminal",
    },
    PortDef {
        name: "n2",
        domain: PortDomain::Group(1),
        optional: Some(Absent::Ground),
        doc: "secondary, negative terminal (ground when left out)",
    },
];
const RATIO: DimSpec = DimSpec {
    fixed: Dim::NONE,
    terms: &[(1, Quantity::Across, 1), (0, Quantity::Across, -1)],
};
const ACROSS1: DimSpec = ACROSS;
const ACROSS2: DimSpec = DimSpec {
    fixed: Dim::NONE,
    terms: &[(1, Quantity::Across, 1)],
};
const THROUGH1: DimSpec = THROUGH;
const THROUGH2: DimSpec = DimSpec {
    fixed: Dim::NONE,
    terms: &[(1, Quantity::Through, 1)],
};

pub static KIND: ComponentKind = ComponentKind {
    type_name: "transformer",
    user: None,
    family: Family::Coupling,
    summary: "Ideal transformer between any two domains (lever, gear, rack-and-pinion): v2 = n*v1 and i1 = -n*i2. A ratio that depends on model variables makes it modulated (MTF).",
    ports: PORTS,
    params: &[
        ParamDef::new("n", RATIO, "ratio across2/across1; may depend on model variables, e.g. r*cos(yoke.angle) or r*cos(tx.x1)").accepts(Accepts::Variables),
        ParamDef::new("x1_0", DimSpec { fixed: Dim::TIME, terms: &[(0, Quantity::Across, 1)] }, "initial value of x1").default("0"),
    ],
    one_of: &[],
    variables: &[
        VarDef { name: "v1", dim: ACROSS1, doc: "primary across value p1 - n1" },
        VarDef { name: "v2", dim: ACROSS2, doc: "secondary across value p2 - n2" },
        VarDef { name: "i1", dim: THROUGH1, doc: "primary through value, into p1" },
        VarDef { name: "i2", dim: THROUGH2, doc: "secondary through value, into p2" },
        VarDef { name: "x1", dim: DimSpec { fixed: Dim::TIME, terms: &[(0, Quantity::Across, 1)] }, doc: "time integral of v1: the angle of a rotational primary, the displacement of a translational one" },
        VarDef { name: "power", dim: POWER, doc: "power taken from the network (zero: ideal)" },
    ],
    analogy: Analogy { bond_graph: "TF (MTF when modulated)", mobility: "transformer n", impedance: "transformer 1/n" },
    describe: |inst| format!("transformer {} (across2 = n*across1)", show(inst, "n")),
    build: |b| {
        let i1 = b.unknown("i1", THROUGH1);
        let i2 = b.unknown("i2", THROUGH2);
        let v1 = across_pn(b, "p1", "n1");
        let v2 = across_pn(b, "p2", "n2");
        b.through("p1", i1.clone());
        b.through("n1", neg(i1.clone()));
        b.through("p2", i2.clone());
        b.through("n2", neg(i2.clone()));
        let x1 = b.unknown("x1", DimSpec { fixed: Dim::TIME, terms: &[(0, Quantity::Across, 1)] });
        let dx1 = b.der(&x1);
        b.equation(dx1, v1.clone(), "primary position: der(x1) = v1");
        let x1_0 = b.param("x1_0");
        b.initial(x1, x1_0);
        let n = b.param("n");
        b.equation(v2.clone(), mul(n.clone(), v1.clone()), "ratio: v2 = n*v1");
        b.equation(i1.clone(), neg(mul(n, i2.clone())), "power conserved: i1 = -n*i2");
        b.observe("v1", v1.clone());
        b.observe("v2", v2.clone());
        b.observe("power", add(mul(v1, i1), mul(v2, i2)));
    },
};

//! `gyrator`: across1 = G*through2 and across2 = -G*through1.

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
const G: DimSpec = DimSpec {
    fixed: Dim::NONE,
    terms: &[(0, Quantity::Across, 1), (1, Quantity::Through, -1)],
};

pub static KIND: ComponentKind = ComponentKind {
    type_name: "gyrator",
    user: None,
    family: Family::Coupling,
    summary: "Ideal gyrator: v1 = G*i2 and v2 = -G*i1 (power conserved). Since across*through is a power in every domain, one G fits both relations.",
    ports: PORTS,
    params: &[ParamDef::new("G", G, "gyration ratio across1/through2").accepts(Accepts::Variables)],
    one_of: &[],
    variables: &[
        VarDef { name: "v1", dim: ACROSS, doc: "primary across value" },
        VarDef { name: "v2", dim: DimSpec { fixed: Dim::NONE, terms: &[(1, Quantity::Across, 1)] }, doc: "secondary across value" },
        VarDef { name: "i1", dim: THROUGH, doc: "primary through value, into p1" },
        VarDef { name: "i2", dim: DimSpec { fixed: Dim::NONE, terms: &[(1, Quantity::Through, 1)] }, doc: "secondary through value, into p2" },
        VarDef { name: "power", dim: POWER, doc: "power taken from the network (zero: ideal)" },
    ],
    analogy: Analogy { bond_graph: "GY", mobility: "gyrator G", impedance: "gyrator" },
    describe: |inst| format!("gyrator {}", show(inst, "G")),
    build: |b| {
        let i1 = b.unknown("i1", THROUGH);
        let i2 = b.unknown("i2", DimSpec { fixed: Dim::NONE, terms: &[(1, Quantity::Through, 1)] });
        let v1 = across_pn(b, "p1", "n1");
        let v2 = across_pn(b, "p2", "n2");
        b.through("p1", i1.clone());
        b.through("n1", neg(i1.clone()));
        b.through("p2", i2.clone());
        b.through("n2", neg(i2.clone()));
        let g = b.param("G");
        b.equation(v1.clone(), mul(g.clone(), i2.clone()), "gyration: v1 = G*i2");
        b.equation(v2.clone(), neg(mul(g, i1.clone())), "gyration: v2 = -G*i1");
        b.observe("v1", v1.clone());
        b.observe("v2", v2.clone());
        b.observe("power", add(mul(v1, i1), mul(v2, i2)));
    },
};

//! `spring`: der(f) = k * v. The analog of an inductor L = 1/k.

use super::*;

pub static KIND: ComponentKind = ComponentKind {
    type_name: "spring",
    user: None,
    family: Family::Translational,
    summary: "Linear translational spring: der(f) = k*(v(p) - v(n)); f is the tension carried from p to n.",
    ports: PN_TRANSLATIONAL,
    params: &[
        ParamDef::new("k", DimSpec::fixed(Dim([1, 0, -2, 0, 0])), "stiffness").non_negative(),
        ParamDef::new("f0", DimSpec::fixed(Dim::FORCE), "initial force (preload)").optional(),
        ParamDef::new("x0", DimSpec::fixed(Dim::LENGTH), "initial deflection (f0 = k*x0)").optional(),
    ],
    one_of: &[],
    variables: &[
        VarDef { name: "v", dim: DimSpec::fixed(Dim::VELOCITY), doc: "relative velocity p - n" },
        VarDef { name: "f", dim: DimSpec::fixed(Dim::FORCE), doc: "spring force" },
        VarDef { name: "power", dim: POWER, doc: "rate of change of stored energy" },
    ],
    analogy: Analogy { bond_graph: "C", mobility: "inductor L = 1/k", impedance: "capacitor C = 1/k" },
    describe: |inst| {
        format!("spring {}, analog inductor L = {}", show(inst, "k"), with_unit(inst.value("k").map(|k| 1.0 / k), "H"))
    },
    build: |b| {
        let (v, f) = two_terminal(b, "f", "v", DimSpec::fixed(Dim::FORCE));
        let df = b.der(&f);
        let k = b.param("k");
        b.equation(df, mul(k.clone(), v), "Hooke: der(f) = k*v");
        if b.has_param("f0") {
            let f0 = b.param("f0");
            b.initial(f, f0);
        } else if b.has_param("x0") {
            let x0 = b.param("x0");
            b.initial(f, mul(k, x0));
        }
    },
};

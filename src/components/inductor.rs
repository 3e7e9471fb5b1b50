//! `inductor`: across = L * der(through). On a mechanical node, a spring of stiffness 1/L.

use super::*;

const L: DimSpec = DimSpec {
    fixed: Dim::TIME,
    terms: &[(0, Quantity::Across, 1), (0, Quantity::Through, -1)],
};

pub static KIND: ComponentKind = ComponentKind {
    type_name: "inductor",
    user: None,
    family: Family::Generic,
    summary: "Linear inductor: v = L*der(i). On a translational or rotational node it is a spring of stiffness k = 1/L.",
    ports: PN_GENERIC,
    params: &[
        ParamDef::new("L", L, "inductance (across*s/through)").positive(),
        ParamDef::new("i0", THROUGH, "initial through value").optional(),
    ],
    one_of: &[],
    variables: &[
        VarDef { name: "v", dim: ACROSS, doc: "across value p - n" },
        VarDef { name: "i", dim: THROUGH, doc: "through value from p to n" },
        VarDef { name: "power", dim: POWER, doc: "power stored" },
    ],
    analogy: Analogy { bond_graph: "I (electrical) / C (a spring)", mobility: "inductor L (a spring k = 1/L)", impedance: "capacitor C = 1/k" },
    describe: |inst| match inst.domain() {
        Some(Domain::Electrical) | None => format!("inductor {}", show(inst, "L")),
        Some(d) => format!(
            "inductor {} on {} nodes: the analog of a spring k = {}",
            show(inst, "L"),
            d.name(),
            with_unit(inst.value("L").map(|l| 1.0 / l), if d == Domain::Translational { "N/m" } else { "N*m/rad" })
        ),
    },
    build: |b| {
        let l = b.param("L");
        let i = build_inductive(b, l, "i", "v", THROUGH, "inductor law: v = L*der(i)");
        if b.has_param("i0") {
            let i0 = b.param("i0");
            b.initial(i, i0);
        }
    },
};

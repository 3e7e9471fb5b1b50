//! `capacitor`: through = C * der(across). On a mechanical node to ground, a mass or inertia.

use super::*;

const C: DimSpec = DimSpec {
    fixed: Dim::TIME,
    terms: &[(0, Quantity::Through, 1), (0, Quantity::Across, -1)],
};

pub static KIND: ComponentKind = ComponentKind {
    type_name: "capacitor",
    user: None,
    family: Family::Generic,
    summary: "Linear capacitor: i = C*der(v). On a translational or rotational node to ground it is a mass (C = m) or an inertia (C = J).",
    ports: PN_GENERIC,
    params: &[
        ParamDef::new("C", C, "capacitance (through*s/across)").positive(),
        ParamDef::new("v0", ACROSS, "initial across value p - n").optional(),
    ],
    one_of: &[],
    variables: &[
        VarDef { name: "v", dim: ACROSS, doc: "across value p - n" },
        VarDef { name: "i", dim: THROUGH, doc: "through value from p to n" },
        VarDef { name: "power", dim: POWER, doc: "power stored (rate of change of stored energy)" },
    ],
    analogy: Analogy { bond_graph: "C (electrical) / I (a mass)", mobility: "capacitor C (a mass m = C)", impedance: "inductor L = m" },
    describe: |inst| match inst.domain() {
        Some(Domain::Electrical) | None => format!("capacitor {}", show(inst, "C")),
        Some(d) => format!(
            "capacitor {} on {} nodes: the analog of {} {}",
            show(inst, "C"),
            d.name(),
            if d == Domain::Translational { "a mass" } else { "an inertia" },
            with_unit(inst.value("C"), if d == Domain::Translational { "kg" } else { "kg*m^2" })
        ),
    },
    build: |b| {
        let c = b.param("C");
        build_capacitive(b, c, "i", "v", THROUGH, "v0", "capacitor law: i = C*der(v)");
    },
};

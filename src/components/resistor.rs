//! `resistor`: across = R * through. In a mechanical domain, a damper of coefficient 1/R.

use super::*;

const R: DimSpec = DimSpec {
    fixed: Dim::NONE,
    terms: &[(0, Quantity::Across, 1), (0, Quantity::Through, -1)],
};

pub static KIND: ComponentKind = ComponentKind {
    type_name: "resistor",
    user: None,
    family: Family::Generic,
    summary:
        "Linear resistor: v = R*i. On a mechanical node it is a viscous damper of coefficient 1/R.",
    ports: PN_GENERIC,
    params: &[ParamDef::new("R", R, "resistance (across/through)").positive()],
    one_of: &[],
    variables: &[
        VarDef {
            name: "v",
            dim: ACROSS,
            doc: "across value p - n",
        },
        VarDef {
            name: "i",
            dim: THROUGH,
            doc: "through value from p to n",
        },
        VarDef {
            name: "power",
            dim: POWER,
            doc: "power dissipated",
        },
    ],
    analogy: Analogy {
        bond_graph: "R",
        mobility: "resistor R (a damper c = 1/R)",
        impedance: "resistor R = c",
    },
    describe: |inst| match inst.domain() {
        Some(Domain::Electrical) | None => format!("resistor {}", show(inst, "R")),
        Some(d) => format!(
            "resistor {} on {} nodes: the analog of a damper c = {}",
            show(inst, "R"),
            d.name(),
            with_unit(
                inst.value("R").map(|r| 1.0 / r),
                if d == Domain::Translational {
                    "N*s/m"
                } else {
                    "N*m*s/rad"
                }
            )
        ),
    },
    build: |b| {
        let r = b.param("R");
        build_resistive_through(b, r, "i", "v", THROUGH, "Ohm's law: v = R*i");
    },
};

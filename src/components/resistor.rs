//! `resistor`: across = R * through. In a mechanical domain, a damper of coefficient 1/R.
//! With `alpha`, the resistance follows a temperature, R*(1 + alpha*(T - T_ref)): the heat
//! port's when it is connected (the loss then flows into the thermal network), else `T`.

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
    ports: &[
        PN_GENERIC[0],
        PN_GENERIC[1],
        PortDef {
            name: "heat",
            domain: PortDomain::Fixed(Domain::Thermal),
            optional: Some(Absent::Unconnected),
            doc: "heat port: the loss v*i flows out of it into a thermal network, and its temperature sets the resistance (not connected when left out)",
        },
    ],
    params: &[
        ParamDef::new("R", R, "resistance (across/through) at the temperature T_ref").positive(),
        ParamDef::new("alpha", DimSpec::fixed(Dim([0, 0, 0, 0, -1])), "temperature coefficient: R*(1 + alpha*(T - T_ref))").default("0"),
        ParamDef::new("T_ref", DimSpec::fixed(Dim::TEMPERATURE), "reference temperature of R").default("300.15 K"),
        ParamDef::new("T", DimSpec::fixed(Dim::TEMPERATURE), "operating temperature when the heat port is not connected (T_ref when left out)").optional(),
    ],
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
            doc: "power dissipated (Modelica's LossPower)",
        },
        VarDef {
            name: "LossPower",
            dim: POWER,
            doc: "the same as `power`, by Modelica's name",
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
        let mut r = b.param("R");
        let alpha = b.param("alpha");
        let heated = b.connected("heat");
        let temperature = if heated {
            Some(b.across("heat"))
        } else if b.has_param("T") {
            Some(b.param("T"))
        } else {
            None
        };
        if let (Some(t), false) = (
            temperature,
            crate::equations::symbolic::as_num(&alpha) == Some(0.0),
        ) {
            let rise = mul(alpha, sub(t, b.param("T_ref")));
            r = mul(r, add(Expr::num(1.0), rise));
        }
        let (v, i) = two_terminal(b, "i", "v", THROUGH);
        b.equation(v.clone(), mul(r, i.clone()), "Ohm's law: v = R*i");
        b.observe("LossPower", mul(v.clone(), i.clone()));
        if heated {
            b.through("heat", neg(mul(v, i)));
        }
    },
};

//! Physical dimensions and unit symbols.
//!
//! Contract: a [`Dim`] is a vector of exponents over the SI base dimensions that this engine needs
//! (mass, length, time, current, temperature). Angles are dimensionless, as in SI, so `rad/s` is `1/s` and a
//! torque `N*m` has the dimension of an energy. [`lookup_unit`] knows the symbols a model may write
//! after a number (`"45 uH"`, `"0.2 mN*m"`); it returns the factor to SI and the dimension.
//! This module does not parse expressions (see `expr`), and it never guesses a unit.

use std::fmt;

/// Exponents of kg, m, s, A, K.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug, Default, PartialOrd, Ord)]
pub struct Dim(pub [i8; 5]);

// `mul`/`div` are named methods rather than operator traits so that `const` tables and call
// sites read the same; Dim is exponent arithmetic, not a number.
#[allow(clippy::should_implement_trait)]
impl Dim {
    pub const NONE: Dim = Dim([0, 0, 0, 0, 0]);
    pub const TEMPERATURE: Dim = Dim([0, 0, 0, 0, 1]);
    pub const HEAT_FLOW: Dim = Dim::POWER;
    pub const MASS: Dim = Dim([1, 0, 0, 0, 0]);
    pub const LENGTH: Dim = Dim([0, 1, 0, 0, 0]);
    pub const TIME: Dim = Dim([0, 0, 1, 0, 0]);
    pub const CURRENT: Dim = Dim([0, 0, 0, 1, 0]);
    pub const FREQUENCY: Dim = Dim([0, 0, -1, 0, 0]);
    pub const VELOCITY: Dim = Dim([0, 1, -1, 0, 0]);
    pub const FORCE: Dim = Dim([1, 1, -2, 0, 0]);
    pub const TORQUE: Dim = Dim([1, 2, -2, 0, 0]);
    pub const POWER: Dim = Dim([1, 2, -3, 0, 0]);
    pub const VOLTAGE: Dim = Dim([1, 2, -3, -1, 0]);
    pub const ANGLE: Dim = Dim::NONE;

    pub fn mul(self, o: Dim) -> Dim {
        let mut r = [0i8; 5];
        for (k, slot) in r.iter_mut().enumerate() {
            *slot = self.0[k].saturating_add(o.0[k]);
        }
        Dim(r)
    }
    pub fn div(self, o: Dim) -> Dim {
        self.mul(o.powi(-1))
    }
    pub fn powi(self, n: i32) -> Dim {
        let mut r = [0i8; 5];
        for (k, slot) in r.iter_mut().enumerate() {
            *slot = (self.0[k] as i32 * n).clamp(-100, 100) as i8;
        }
        Dim(r)
    }
    /// `self^(1/n)` when every exponent divides evenly.
    pub fn root(self, n: i32) -> Option<Dim> {
        let mut r = [0i8; 5];
        for (k, slot) in r.iter_mut().enumerate() {
            let e = self.0[k] as i32;
            if e % n != 0 {
                return None;
            }
            *slot = (e / n) as i8;
        }
        Some(Dim(r))
    }
    pub fn is_none(self) -> bool {
        self == Dim::NONE
    }

    /// The unit in base symbols, e.g. `kg*m/s^2`.
    pub fn base_units(self) -> String {
        const SYM: [&str; 5] = ["kg", "m", "s", "A", "K"];
        let mut num = Vec::new();
        let mut den = Vec::new();
        for (k, &e) in self.0.iter().enumerate() {
            let part = |e: i8| {
                if e == 1 {
                    SYM[k].to_string()
                } else {
                    format!("{}^{}", SYM[k], e)
                }
            };
            if e > 0 {
                num.push(part(e));
            } else if e < 0 {
                den.push(part(-e));
            }
        }
        let num = if num.is_empty() {
            "1".to_string()
        } else {
            num.join("*")
        };
        match den.len() {
            0 => num,
            1 => format!("{num}/{}", den[0]),
            _ => format!("{num}/({})", den.join("*")),
        }
    }

    /// `value` (SI) written so that the expression parser reads it back with this dimension:
    /// `5.2*(1 kg)*(1 m)^2/((1 s)^3*(1 A))`.
    pub fn si_text(self, value: f64) -> String {
        const SYM: [&str; 5] = ["kg", "m", "s", "A", "K"];
        let mut text = format!("{value:e}");
        let mut den = Vec::new();
        for (k, &e) in self.0.iter().enumerate() {
            let part = |e: i8| {
                if e == 1 {
                    format!("(1 {})", SYM[k])
                } else {
                    format!("(1 {})^{}", SYM[k], e)
                }
            };
            if e > 0 {
                text.push('*');
                text.push_str(&part(e));
            } else if e < 0 {
                den.push(part(-e));
            }
        }
        if !den.is_empty() {
            text.push_str(&format!("/({})", den.join("*")));
        }
        text
    }

    /// A conventional unit for this dimension, for messages and docs (`N/m`, `ohm`).
    pub fn unit(self) -> String {
        if self.is_none() {
            return "1".to_string();
        }
        NAMED
            .iter()
            .find(|n| n.dim == self)
            .map(|n| n.unit.to_string())
            .unwrap_or_else(|| self.base_units())
    }

    /// The quantity's name where it has a common one (`stiffness`), else None.
    pub fn quantity(self) -> Option<&'static str> {
        NAMED.iter().find(|n| n.dim == self).map(|n| n.quantity)
    }

    /// "stiffness [N/m]" or "[kg*m/s^3]".
    pub fn describe(self) -> String {
        match self.quantity() {
            Some(q) => format!("{q} [{}]", self.unit()),
            None => format!("[{}]", self.unit()),
        }
    }
}

impl fmt::Display for Dim {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.unit())
    }
}

struct Named {
    dim: Dim,
    unit: &'static str,
    quantity: &'static str,
}

const fn d(kg: i8, m: i8, s: i8, a: i8) -> Dim {
    Dim([kg, m, s, a, 0])
}

/// A dimension with a temperature exponent.
const fn dk(kg: i8, m: i8, s: i8, a: i8, k: i8) -> Dim {
    Dim([kg, m, s, a, k])
}

/// Quantities by dimension; the first entry for a dimension wins in messages. Several quantities
/// share a dimension (torque and energy; angular velocity and frequency): the entry chosen is the
/// one this engine's users meet most, and messages also print the unit.
const NAMED: &[Named] = &[
    Named {
        dim: d(0, 0, 0, 0),
        unit: "1",
        quantity: "dimensionless number",
    },
    Named {
        dim: d(1, 0, 0, 0),
        unit: "kg",
        quantity: "mass",
    },
    Named {
        dim: d(0, 1, 0, 0),
        unit: "m",
        quantity: "length",
    },
    Named {
        dim: d(0, 0, 1, 0),
        unit: "s",
        quantity: "time",
    },
    Named {
        dim: d(0, 0, 0, 1),
        unit: "A",
        quantity: "current",
    },
    Named {
        dim: d(0, 0, -1, 0),
        unit: "1/s",
        quantity: "frequency or angular velocity",
    },
    Named {
        dim: d(0, 1, -1, 0),
        unit: "m/s",
        quantity: "velocity",
    },
    Named {
        dim: d(0, 1, -2, 0),
        unit: "m/s^2",
        quantity: "acceleration",
    },
    Named {
        dim: d(1, 1, -2, 0),
        unit: "N",
        quantity: "force",
    },
    Named {
        dim: d(1, 2, -2, 0),
        unit: "N*m",
        quantity: "torque or energy",
    },
    Named {
        dim: d(1, 2, -3, 0),
        unit: "W",
        quantity: "power",
    },
    Named {
        dim: d(1, 2, -3, -1),
        unit: "V",
        quantity: "voltage",
    },
    Named {
        dim: d(1, 2, -3, -2),
        unit: "ohm",
        quantity: "resistance",
    },
    Named {
        dim: d(-1, -2, 4, 2),
        unit: "F",
        quantity: "capacitance",
    },
    Named {
        dim: d(-1, -2, 3, 2),
        unit: "S",
        quantity: "conductance",
    },
    Named {
        dim: d(1, 2, -2, -2),
        unit: "H",
        quantity: "inductance",
    },
    Named {
        dim: d(0, 0, 1, 1),
        unit: "C",
        quantity: "charge",
    },
    Named {
        dim: d(1, 0, -2, 0),
        unit: "N/m",
        quantity: "stiffness",
    },
    Named {
        dim: d(1, 0, -1, 0),
        unit: "N*s/m",
        quantity: "viscous damping",
    },
    Named {
        dim: d(-1, 0, 2, 0),
        unit: "m/N",
        quantity: "compliance",
    },
    Named {
        dim: d(-1, 0, 1, 0),
        unit: "m/(N*s)",
        quantity: "mobility",
    },
    Named {
        dim: d(1, 2, -1, 0),
        unit: "N*m*s/rad",
        quantity: "rotational damping",
    },
    Named {
        dim: d(1, 2, 0, 0),
        unit: "kg*m^2",
        quantity: "moment of inertia",
    },
    Named {
        dim: d(1, 2, -2, -1),
        unit: "V*s/rad",
        quantity: "motor constant",
    },
    Named {
        dim: d(-1, -2, 2, 0),
        unit: "rad/(N*m)",
        quantity: "torsional compliance",
    },
    Named {
        dim: dk(0, 0, 0, 0, 1),
        unit: "K",
        quantity: "temperature",
    },
    Named {
        dim: dk(1, 2, -3, 0, -1),
        unit: "W/K",
        quantity: "thermal conductance",
    },
    Named {
        dim: dk(-1, -2, 3, 0, 1),
        unit: "K/W",
        quantity: "thermal resistance",
    },
    Named {
        dim: dk(1, 2, -2, 0, -1),
        unit: "J/K",
        quantity: "heat capacity",
    },
    Named {
        dim: dk(0, 0, 0, 0, -1),
        unit: "1/K",
        quantity: "temperature coefficient",
    },
    Named {
        dim: dk(1, 0, -3, 0, -1),
        unit: "W/(m^2*K)",
        quantity: "heat transfer coefficient",
    },
];

/// A unit symbol's factor to SI and its dimension.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Unit {
    pub factor: f64,
    pub dim: Dim,
}

/// Unit symbols without prefix. `g` is a gram (factor 1e-3 to kg).
const BASE_UNITS: &[(&str, f64, Dim)] = &[
    ("m", 1.0, Dim::LENGTH),
    ("g", 1e-3, Dim::MASS),
    ("s", 1.0, Dim::TIME),
    ("A", 1.0, Dim::CURRENT),
    ("V", 1.0, Dim::VOLTAGE),
    ("ohm", 1.0, d(1, 2, -3, -2)),
    ("Ohm", 1.0, d(1, 2, -3, -2)),
    ("Ω", 1.0, d(1, 2, -3, -2)),
    ("F", 1.0, d(-1, -2, 4, 2)),
    ("S", 1.0, d(-1, -2, 3, 2)),
    ("H", 1.0, d(1, 2, -2, -2)),
    ("C", 1.0, d(0, 0, 1, 1)),
    ("N", 1.0, Dim::FORCE),
    ("J", 1.0, Dim::TORQUE),
    ("W", 1.0, Dim::POWER),
    ("Hz", 1.0, Dim::FREQUENCY),
    ("rad", 1.0, Dim::ANGLE),
    ("K", 1.0, Dim::TEMPERATURE),
];

/// Symbols that take no prefix (so `mrad` is not an accident of `min`, and `rpm` is not `r`+`pm`).
const PLAIN_UNITS: &[(&str, f64, Dim)] = &[
    ("kg", 1.0, Dim::MASS),
    ("deg", std::f64::consts::PI / 180.0, Dim::ANGLE),
    ("rev", 2.0 * std::f64::consts::PI, Dim::ANGLE),
    ("rpm", 2.0 * std::f64::consts::PI / 60.0, Dim::FREQUENCY),
    ("min", 60.0, Dim::TIME),
    ("h", 3600.0, Dim::TIME),
];

const PREFIXES: &[(&str, f64)] = &[
    ("p", 1e-12),
    ("n", 1e-9),
    ("u", 1e-6),
    ("µ", 1e-6),
    ("μ", 1e-6),
    ("m", 1e-3),
    ("c", 1e-2),
    ("k", 1e3),
    ("M", 1e6),
    ("G", 1e9),
];

/// Looks up a unit symbol such as `mN`, `uH`, `rpm`.
pub fn lookup_unit(symbol: &str) -> Option<Unit> {
    let plain = PLAIN_UNITS.iter().chain(BASE_UNITS.iter());
    if let Some(&(_, factor, dim)) = plain.into_iter().find(|(s, _, _)| *s == symbol) {
        return Some(Unit { factor, dim });
    }
    for &(p, pf) in PREFIXES {
        if let Some(rest) = symbol.strip_prefix(p) {
            if let Some(&(_, factor, dim)) = BASE_UNITS.iter().find(|(s, _, _)| *s == rest) {
                return Some(Unit {
                    factor: pf * factor,
                    dim,
                });
            }
        }
    }
    None
}

/// All unit symbols, for docs and suggestions.
pub fn unit_symbols() -> impl Iterator<Item = &'static str> {
    PLAIN_UNITS.iter().chain(BASE_UNITS.iter()).map(|u| u.0)
}

pub fn prefix_symbols() -> impl Iterator<Item = &'static str> {
    PREFIXES.iter().map(|p| p.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prefixed_units_scale_and_keep_dimension() {
        let u = lookup_unit("uH").unwrap();
        assert!((u.factor - 1e-6).abs() < 1e-20);
        assert_eq!(u.dim.unit(), "H");
        assert_eq!(lookup_unit("mN").unwrap().dim, Dim::FORCE);
        assert!((lookup_unit("g").unwrap().factor - 1e-3).abs() < 1e-18);
        assert!((lookup_unit("rpm").unwrap().factor * 6000.0 - 628.3185307179587).abs() < 1e-9);
        assert!(lookup_unit("xyz").is_none());
        assert!(lookup_unit("mkg").is_none(), "kg takes no prefix");
    }

    #[test]
    fn derived_dimensions_print_as_their_common_unit() {
        let stiffness = Dim::FORCE.div(Dim::LENGTH);
        assert_eq!(stiffness.describe(), "stiffness [N/m]");
        assert_eq!(Dim::VOLTAGE.div(Dim::CURRENT).unit(), "ohm");
        assert_eq!(Dim([1, 1, -3, 0, 0]).unit(), "kg*m/s^3");
        assert_eq!(Dim::MASS.root(2), None);
        assert_eq!(Dim::MASS.powi(2).root(2), Some(Dim::MASS));
    }
}

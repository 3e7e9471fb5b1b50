//! A structure-aware generator of model files: random networks of the library's components, on
//! random nodes of the three domains, with random parameter values (JSON numbers, numbers with
//! units and prefixes, top-level parameters, expressions, waveforms, values of `t` and of model
//! variables where the component accepts them), optional variants and a short transient.
//!
//! The networks are built to pass `check` most of the time: every node first gets a passive
//! element to ground or to an earlier node of its domain (so every node has a reference and no
//! through-source cut-set), across sources never close a loop of across sources, and values stay
//! within their bounds. A small share of values is deliberately wrong (out of bounds, wrong unit,
//! not a number) so that the error paths of the later stages are reached from valid files too.

use arbitrary::{Result, Unstructured};
use std::fmt::Write as _;

#[derive(Clone, Copy, Debug, PartialEq, Eq, arbitrary::Arbitrary)]
pub enum Domain {
    Electrical,
    Translational,
    Rotational,
}

impl Domain {
    fn name(self) -> &'static str {
        match self {
            Domain::Electrical => "electrical",
            Domain::Translational => "translational",
            Domain::Rotational => "rotational",
        }
    }
    /// SI units of (across, through, resistance, capacitance, inductance) in this domain; None
    /// where a bare number (SI) is written.
    fn units(self) -> [Option<&'static str>; 5] {
        match self {
            Domain::Electrical => [Some("V"), Some("A"), Some("ohm"), Some("F"), Some("H")],
            Domain::Translational => [Some("m/s"), Some("N"), None, Some("kg"), Some("m/N")],
            Domain::Rotational => [Some("rad/s"), Some("N*m"), None, Some("kg*m^2"), None],
        }
    }
}

/// What a parameter's unit is.
#[derive(Clone, Copy)]
enum U {
    Across,
    Through,
    Res,
    Cap,
    Ind,
    /// A fixed SI unit ("" for a dimensionless number).
    Fixed(&'static str),
    /// A ratio between two domains: a bare number.
    Ratio,
}

/// What values a parameter accepts.
#[derive(Clone, Copy, PartialEq)]
enum Accepts {
    Constant,
    /// constants, `t`, waveforms (sources)
    Source,
    /// constants, `t`, model variables
    Variables,
}

/// One parameter: name, unit, decades of typical magnitudes (10^lo .. 10^hi), whether it must be
/// positive, whether it is required, what it accepts.
struct P {
    name: &'static str,
    unit: U,
    lo: i32,
    hi: i32,
    positive: bool,
    required: bool,
    accepts: Accepts,
}

const fn p(name: &'static str, unit: U, lo: i32, hi: i32, required: bool) -> P {
    P {
        name,
        unit,
        lo,
        hi,
        positive: true,
        required,
        accepts: Accepts::Constant,
    }
}
const fn signed(name: &'static str, unit: U, lo: i32, hi: i32) -> P {
    P {
        name,
        unit,
        lo,
        hi,
        positive: false,
        required: false,
        accepts: Accepts::Constant,
    }
}
const fn source(name: &'static str, unit: U) -> P {
    P {
        name,
        unit,
        lo: -2,
        hi: 1,
        positive: false,
        required: true,
        accepts: Accepts::Source,
    }
}

/// How a port is connected.
#[derive(Clone, Copy, PartialEq)]
enum Port {
    /// Required, in the component's own domain (side 1).
    Pos,
    /// Optional (ground when left out), side 1.
    Neg,
    /// Required, side 2 (transformer, gyrator).
    Pos2,
    /// Optional, side 2.
    Neg2,
    /// Required, in a fixed domain.
    Fixed(Domain),
    /// Optional, in a fixed domain, free (not ground) when left out.
    FixedOpt(Domain),
}

#[derive(Clone, Copy, PartialEq)]
enum Role {
    Passive,
    AcrossSource,
    ThroughSource,
    Coupling,
}

struct Kind {
    name: &'static str,
    /// None: generic (takes its nodes' domain).
    domain: Option<Domain>,
    role: Role,
    ports: &'static [(&'static str, Port)],
    params: &'static [P],
    vars: &'static [&'static str],
}

const TWO: &[(&str, Port)] = &[("p", Port::Pos), ("n", Port::Neg)];
const ONE: &[(&str, Port)] = &[("p", Port::Pos)];
const VI: &[&str] = &["v", "i", "power"];
const VF: &[&str] = &["v", "f", "power"];
const WT: &[&str] = &["w", "tau", "power"];

static KINDS: &[Kind] = &[
    Kind {
        name: "resistor",
        domain: None,
        role: Role::Passive,
        ports: TWO,
        params: &[p("R", U::Res, -1, 4, true)],
        vars: VI,
    },
    Kind {
        name: "capacitor",
        domain: None,
        role: Role::Passive,
        ports: TWO,
        params: &[p("C", U::Cap, -7, -2, true), signed("v0", U::Across, -2, 1)],
        vars: VI,
    },
    Kind {
        name: "inductor",
        domain: None,
        role: Role::Passive,
        ports: TWO,
        params: &[
            p("L", U::Ind, -5, -1, true),
            signed("i0", U::Through, -3, 0),
        ],
        vars: VI,
    },
    Kind {
        name: "voltage_source",
        domain: None,
        role: Role::AcrossSource,
        ports: TWO,
        params: &[source("V", U::Across)],
        vars: VI,
    },
    Kind {
        name: "current_source",
        domain: None,
        role: Role::ThroughSource,
        ports: TWO,
        params: &[source("I", U::Through)],
        vars: VI,
    },
    Kind {
        name: "mass",
        domain: Some(Domain::Translational),
        role: Role::Passive,
        ports: ONE,
        params: &[
            p("m", U::Fixed("kg"), -3, 1, true),
            signed("v0", U::Fixed("m/s"), -2, 0),
        ],
        vars: VF,
    },
    Kind {
        name: "spring",
        domain: Some(Domain::Translational),
        role: Role::Passive,
        ports: TWO,
        params: &[
            p("k", U::Fixed("N/m"), 1, 4, true),
            signed("f0", U::Fixed("N"), -2, 1),
            signed("x0", U::Fixed("m"), -4, -2),
        ],
        vars: VF,
    },
    Kind {
        name: "damper",
        domain: Some(Domain::Translational),
        role: Role::Passive,
        ports: TWO,
        params: &[p("c", U::Fixed("N*s/m"), -2, 2, true)],
        vars: VF,
    },
    Kind {
        name: "friction",
        domain: Some(Domain::Translational),
        role: Role::Passive,
        ports: TWO,
        // `law`, and one of (mu, normal) or Fc, are chosen by `friction_params`.
        params: &[
            p("c", U::Fixed("N*s/m"), -2, 1, false),
            p("v_brk", U::Fixed("m/s"), -3, -1, false),
            p("v_th", U::Fixed("m/s"), -5, -3, false),
        ],
        vars: VF,
    },
    Kind {
        name: "force_source",
        domain: Some(Domain::Translational),
        role: Role::ThroughSource,
        ports: TWO,
        params: &[source("F", U::Fixed("N"))],
        vars: VF,
    },
    Kind {
        name: "velocity_source",
        domain: Some(Domain::Translational),
        role: Role::AcrossSource,
        ports: TWO,
        params: &[source("v", U::Fixed("m/s"))],
        vars: VF,
    },
    Kind {
        name: "inertia",
        domain: Some(Domain::Rotational),
        role: Role::Passive,
        ports: ONE,
        params: &[
            p("J", U::Fixed("kg*m^2"), -7, -2, true),
            signed("w0", U::Fixed("rad/s"), -1, 2),
        ],
        vars: WT,
    },
    Kind {
        name: "torsion_spring",
        domain: Some(Domain::Rotational),
        role: Role::Passive,
        ports: TWO,
        params: &[
            p("k", U::Fixed("N*m/rad"), -2, 2, true),
            signed("tau0", U::Fixed("N*m"), -3, 0),
        ],
        vars: WT,
    },
    Kind {
        name: "rotational_damper",
        domain: Some(Domain::Rotational),
        role: Role::Passive,
        ports: TWO,
        params: &[p("b", U::Fixed("N*m*s/rad"), -7, -2, true)],
        vars: WT,
    },
    Kind {
        name: "rotational_friction",
        domain: Some(Domain::Rotational),
        role: Role::Passive,
        ports: TWO,
        // `law`, `Tc` (which may depend on variables) and `Tbrk` by `friction_params`.
        params: &[
            p("b", U::Fixed("N*m*s/rad"), -7, -3, false),
            p("w_brk", U::Fixed("rad/s"), -2, 0, false),
            p("w_th", U::Fixed("rad/s"), -3, -1, false),
        ],
        vars: WT,
    },
    Kind {
        name: "torque_source",
        domain: Some(Domain::Rotational),
        role: Role::ThroughSource,
        ports: TWO,
        params: &[source("T", U::Fixed("N*m"))],
        vars: WT,
    },
    Kind {
        name: "speed_source",
        domain: Some(Domain::Rotational),
        role: Role::AcrossSource,
        ports: TWO,
        params: &[source("w", U::Fixed("rad/s"))],
        vars: WT,
    },
    Kind {
        name: "dc_motor",
        domain: Some(Domain::Electrical),
        role: Role::Coupling,
        ports: &[
            ("p", Port::Pos),
            ("n", Port::Neg),
            ("shaft", Port::Fixed(Domain::Rotational)),
        ],
        params: &[
            p("R", U::Fixed("ohm"), -1, 1, true),
            p("L", U::Fixed("H"), -5, -3, true),
            p("K", U::Fixed("V*s/rad"), -3, -1, true),
            p("J", U::Fixed("kg*m^2"), -7, -5, true),
            p("B", U::Fixed("N*m*s/rad"), -8, -6, false),
            p("Tc", U::Fixed("N*m"), -5, -3, false),
            p("w_th", U::Fixed("rad/s"), -3, -1, false),
            signed("i0", U::Fixed("A"), -2, 0),
            signed("w0", U::Fixed("rad/s"), 0, 2),
        ],
        vars: &[
            "v",
            "i",
            "w",
            "tau",
            "power",
            "p_copper",
            "tau_f",
            "p_friction",
        ],
    },
    Kind {
        name: "emf",
        domain: Some(Domain::Electrical),
        role: Role::Coupling,
        ports: &[
            ("p", Port::Pos),
            ("n", Port::Neg),
            ("shaft", Port::Fixed(Domain::Rotational)),
        ],
        params: &[p("K", U::Fixed("V*s/rad"), -3, 0, true)],
        vars: &["v", "i", "w", "tau", "power"],
    },
    Kind {
        name: "transformer",
        domain: None,
        role: Role::Coupling,
        ports: &[
            ("p1", Port::Pos),
            ("n1", Port::Neg),
            ("p2", Port::Pos2),
            ("n2", Port::Neg2),
        ],
        params: &[P {
            name: "n",
            unit: U::Ratio,
            lo: -2,
            hi: 2,
            positive: true,
            required: true,
            accepts: Accepts::Variables,
        }],
        vars: &["v1", "v2", "i1", "i2", "x1", "power"],
    },
    Kind {
        name: "gyrator",
        domain: None,
        role: Role::Coupling,
        ports: &[
            ("p1", Port::Pos),
            ("n1", Port::Neg),
            ("p2", Port::Pos2),
            ("n2", Port::Neg2),
        ],
        params: &[P {
            name: "G",
            unit: U::Ratio,
            lo: -2,
            hi: 2,
            positive: true,
            required: true,
            accepts: Accepts::Variables,
        }],
        vars: &["v1", "v2", "i1", "i2", "power"],
    },
    Kind {
        name: "scotch_yoke",
        domain: Some(Domain::Rotational),
        role: Role::Coupling,
        ports: &[
            ("shaft", Port::Pos),
            ("x", Port::Fixed(Domain::Translational)),
            ("y", Port::FixedOpt(Domain::Translational)),
        ],
        params: &[
            p("r", U::Fixed("m"), -3, -1, true),
            signed("angle0", U::Fixed(""), -1, 0),
        ],
        vars: &[
            "angle", "w", "x", "y", "vx", "vy", "fx", "fy", "tau", "power",
        ],
    },
];

fn kind(name: &str) -> &'static Kind {
    KINDS
        .iter()
        .find(|k| k.name == name)
        .expect("a kind of the table")
}

/// Passive kinds that tie a node of a domain to ground or to another node of the domain.
fn passive_for(d: Domain) -> &'static [&'static str] {
    match d {
        Domain::Electrical => &["resistor", "capacitor", "inductor", "resistor"],
        Domain::Translational => &["mass", "spring", "damper", "mass", "friction", "resistor"],
        Domain::Rotational => &[
            "inertia",
            "torsion_spring",
            "rotational_damper",
            "inertia",
            "rotational_friction",
            "capacitor",
        ],
    }
}

/// A generated model: its text, and the variant and `--set` a compile may use.
#[derive(Clone)]
pub struct GenModel {
    pub json: String,
    pub variants: Vec<String>,
    /// Top-level parameters with another value of the same unit (for `--set`).
    pub sets: Vec<(String, String)>,
    /// Run the short transient too (when the model compiles).
    pub simulate: bool,
}

impl std::fmt::Debug for GenModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "{}", self.json)?;
        write!(
            f,
            "variants {:?}, sets {:?}, simulate {}",
            self.variants, self.sets, self.simulate
        )
    }
}

impl<'a> arbitrary::Arbitrary<'a> for GenModel {
    fn arbitrary(u: &mut Unstructured<'a>) -> Result<Self> {
        Gen::default().model(u)
    }
}

struct Comp {
    name: String,
    kind: &'static Kind,
    /// (port, node) as written.
    ports: Vec<(&'static str, String)>,
    /// (parameter, JSON value).
    params: Vec<(String, String)>,
    /// Part of the spanning structure (never removed by a variant).
    tree: bool,
    domain: Domain,
    domain2: Domain,
}

#[derive(Default)]
struct Gen {
    nodes: Vec<(String, Domain)>,
    comps: Vec<Comp>,
    /// Top-level parameters: (name, JSON value, unit for `--set`).
    params: Vec<(String, String, String)>,
    /// Union-find over node indices + 1 (0 is ground) of across-source connections.
    across: Vec<usize>,
}

/// JSON string literal.
fn q(s: &str) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if (c as u32) < 0x20 => {
                let _ = write!(out, "\\u{:04x}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// A number as the value parser reads it (shortest round trip).
fn num(v: f64) -> String {
    let s = format!("{v:e}");
    // `1e0` is fine JSON and fine value text; keep the short form when it is an integer.
    if v.fract() == 0.0 && v.abs() < 1e9 {
        format!("{}", v as i64)
    } else {
        s
    }
}

impl Gen {
    fn find(&mut self, x: usize) -> usize {
        let mut r = x;
        while self.across[r] != r {
            r = self.across[r];
        }
        self.across[x] = r;
        r
    }

    fn unit_of(u: U, d: Domain) -> Option<&'static str> {
        let units = d.units();
        match u {
            U::Across => units[0],
            U::Through => units[1],
            U::Res => units[2],
            U::Cap => units[3],
            U::Ind => units[4],
            U::Fixed("") => None,
            U::Fixed(s) => Some(s),
            U::Ratio => None,
        }
    }

    /// A magnitude 10^lo .. 10^hi with one or two significant digits.
    fn magnitude(u: &mut Unstructured, lo: i32, hi: i32) -> Result<f64> {
        let e = u.int_in_range(lo..=hi.max(lo))?;
        let m = u.int_in_range(10u32..=99)? as f64 / 10.0;
        Ok(m * 10f64.powi(e))
    }

    /// A constant value with unit `unit` (None: a bare number), as JSON text.
    fn constant(
        &mut self,
        u: &mut Unstructured,
        unit: Option<&str>,
        lo: i32,
        hi: i32,
        positive: bool,
    ) -> Result<String> {
        let mut v = Self::magnitude(u, lo, hi)?;
        if !positive && u.ratio(1, 3)? {
            v = -v;
        }
        let with_unit = |v: f64| match unit {
            Some(s) => format!("{} {s}", num(v)),
            None => num(v),
        };
        // A wrong value one time in 64 (of every parameter): enough to reach the error paths
        // behind a valid file, few enough that most models compile.
        let style = if u.ratio(1, 64)? {
            15
        } else {
            u.int_in_range(0u8..=14)?
        };
        Ok(match style {
            // A JSON number, in SI units.
            0..=2 => num(v),
            // A number with its SI unit.
            3..=6 => q(&with_unit(v)),
            // With a prefix, when the unit takes one.
            7..=8 => match unit {
                Some(s @ ("V" | "A" | "ohm" | "F" | "H" | "N" | "m")) => {
                    let (p, f) = *u.choose(&[
                        ("m", 1e-3),
                        ("u", 1e-6),
                        ("k", 1e3),
                        ("n", 1e-9),
                        ("M", 1e6),
                    ])?;
                    q(&format!("{} {p}{s}", num(v / f)))
                }
                Some("kg") => q(&format!("{} g", num(v * 1e3))),
                _ => q(&with_unit(v)),
            },
            // A top-level parameter, used as it is or in an expression.
            9..=11 => {
                let name = format!("P{}", self.params.len());
                let value = q(&with_unit(v));
                let other = with_unit(v * 1.5);
                self.params.push((name.clone(), value, other));
                let e = match u.int_in_range(0u8..=4)? {
                    0 | 1 => name,
                    2 => format!("2*{name}/2"),
                    3 => format!("{name}*(1 + 0.5 - 0.5)"),
                    _ => format!("abs({name})"),
                };
                q(&e)
            }
            // An expression of constants.
            12..=13 => {
                let a = with_unit(v);
                let e = match u.int_in_range(0u8..=5)? {
                    0 => format!("({a} + {a})/2"),
                    1 => format!("sqrt(({a})^2)"),
                    2 => format!("max({a}, {})", with_unit(v / 10.0)),
                    3 => format!("{a}*exp(0)"),
                    4 => format!("{a}*(1 + 1e-3*sin(pi/7))"),
                    _ => format!("-(-{a})"),
                };
                q(&e)
            }
            // A plain number as a string.
            14 => q(&num(v)),
            // A wrong value, now and then: zero, negative, wrong unit, not a number, NaN.
            _ => match u.int_in_range(0u8..=6)? {
                0 => "0".into(),
                1 => q(&with_unit(-v)),
                2 => q(&format!("{} W*s", num(v))),
                3 => q("x"),
                4 => q("1/0"),
                5 => q(&format!("{} {}", num(v), unit.unwrap_or("V"))),
                _ => q("1e999"),
            },
        })
    }

    /// A source value: a constant, an expression of `t`, or a waveform.
    fn source_value(&mut self, u: &mut Unstructured, unit: Option<&str>) -> Result<String> {
        let a = Self::magnitude(u, -2, 1)?;
        let wu = |v: f64| match unit {
            Some(s) => format!("{} {s}", num(v)),
            None => num(v),
        };
        let ms = |u: &mut Unstructured| -> Result<String> {
            Ok(format!("{} ms", u.int_in_range(0u32..=5)? as f64 / 5.0))
        };
        Ok(match u.int_in_range(0u8..=11)? {
            0..=2 => self.constant(u, unit, -2, 1, false)?,
            3 => q(&format!("{}*sin(2*pi*{} Hz*t)", wu(a), u.int_in_range(1u32..=2000)?)),
            4 => q(&format!("{}*step(t - {})", wu(a), ms(u)?)),
            5 => q(&format!("{}*(1 - exp(-t/({} ms)))", wu(a), u.int_in_range(1u32..=9)?)),
            6 => format!(
                "{{ \"waveform\": \"step\", \"initial\": {}, \"final\": {}, \"at\": {} }}",
                q(&wu(0.0)),
                q(&wu(a)),
                q(&ms(u)?)
            ),
            7 => format!(
                "{{ \"waveform\": \"ramp\", \"from\": {}, \"to\": {}, \"start\": \"0 s\", \"stop\": {} }}",
                q(&wu(0.0)),
                q(&wu(a)),
                q(&format!("{} ms", u.int_in_range(1u32..=5)?))
            ),
            8 => format!(
                "{{ \"waveform\": \"sine\", \"amplitude\": {}, \"frequency\": \"{} Hz\", \"offset\": {}, \"phase\": {} }}",
                q(&wu(a)),
                u.int_in_range(1u32..=5000)?,
                q(&wu(a / 2.0)),
                u.int_in_range(0u32..=3)?
            ),
            9 => {
                let n = u.int_in_range(1usize..=5)?;
                let mut pts = Vec::new();
                let mut t = 0.0;
                for _ in 0..n {
                    let y = Self::magnitude(u, -2, 1)?;
                    pts.push(format!("[{}, {}]", q(&format!("{} ms", num(t))), q(&wu(y))));
                    t += u.int_in_range(1u32..=10)? as f64 / 10.0;
                }
                format!("{{ \"waveform\": \"pwl\", \"points\": [{}] }}", pts.join(", "))
            }
            10 => format!(
                "{{ \"waveform\": \"staircase\", \"from\": {}, \"by\": {}, \"every\": \"0.5 ms\", \"steps\": {} }}",
                q(&wu(0.0)),
                q(&wu(a / 4.0)),
                u.int_in_range(1u32..=6)?
            ),
            _ => format!("{{ \"waveform\": \"constant\", \"value\": {} }}", q(&wu(a))),
        })
    }

    /// A value that may depend on model variables: a constant now and then plus a term in a
    /// variable of an earlier component, or of `t`.
    fn variable_value(
        &mut self,
        u: &mut Unstructured,
        unit: Option<&str>,
        lo: i32,
        hi: i32,
        var_dim: &str,
    ) -> Result<String> {
        let base = self.constant(u, unit, lo, hi, true)?;
        if !u.ratio(1, 3)? || !base.starts_with('"') {
            return Ok(base);
        }
        let inner = &base[1..base.len() - 1];
        // An earlier component with a variable of the wanted kind.
        let candidates: Vec<String> = self
            .comps
            .iter()
            .flat_map(|c| {
                c.kind
                    .vars
                    .iter()
                    .filter(|v| match var_dim {
                        "force" => c.domain == Domain::Translational && **v == "f",
                        "torque" => c.domain == Domain::Rotational && **v == "tau",
                        _ => c.kind.name == "scotch_yoke" && **v == "angle",
                    })
                    .map(|v| format!("{}.{v}", c.name))
                    .collect::<Vec<_>>()
            })
            .collect();
        if candidates.is_empty() || u.ratio(1, 4)? {
            return Ok(q(&format!(
                "({inner})*(1 + 0.1*sin(2*pi*{} Hz*t))",
                u.int_in_range(1u32..=100)?
            )));
        }
        let r = u.choose(&candidates)?;
        Ok(q(&match var_dim {
            "force" | "torque" => format!("{inner} + 0.1*abs({r})"),
            _ => format!("({inner})*(1 + 0.2*cos({r}))"),
        }))
    }

    fn param_value(&mut self, u: &mut Unstructured, pd: &P, d: Domain) -> Result<String> {
        let unit = Self::unit_of(pd.unit, d);
        match pd.accepts {
            Accepts::Source => self.source_value(u, unit),
            Accepts::Variables => self.variable_value(u, unit, pd.lo, pd.hi, "angle"),
            Accepts::Constant => self.constant(u, unit, pd.lo, pd.hi, pd.positive),
        }
    }

    /// The node for a port: a node of `d` other than `avoid`, or ground (optional ports).
    fn node_of(
        &mut self,
        u: &mut Unstructured,
        d: Domain,
        avoid: Option<&str>,
        ground_ok: bool,
    ) -> Result<Option<String>> {
        let choices: Vec<String> = self
            .nodes
            .iter()
            .filter(|(n, nd)| *nd == d && Some(n.as_str()) != avoid)
            .map(|(n, _)| n.clone())
            .collect();
        if choices.is_empty() || (ground_ok && u.ratio(1, 3)?) {
            return Ok(if ground_ok {
                Some("ground".into())
            } else {
                None
            });
        }
        Ok(Some(u.choose(&choices)?.clone()))
    }

    fn node_index(&self, n: &str) -> usize {
        self.nodes
            .iter()
            .position(|(m, _)| m == n)
            .map(|i| i + 1)
            .unwrap_or(0)
    }

    /// Adds a component of `kind` on domain `d`; `p` fixes the first port. Returns false when no
    /// placement fits (an across source would close a loop, a coupling lacks a node).
    fn add(
        &mut self,
        u: &mut Unstructured,
        kind: &'static Kind,
        d: Domain,
        p: Option<String>,
        tree: bool,
    ) -> Result<bool> {
        let d = kind.domain.unwrap_or(d);
        let d2 = if matches!(kind.name, "transformer" | "gyrator") {
            *u.choose(&[
                d,
                Domain::Electrical,
                Domain::Translational,
                Domain::Rotational,
            ])?
        } else {
            d
        };
        let mut ports: Vec<(&'static str, String)> = Vec::new();
        let mut first: Option<String> = None;
        let mut first2: Option<String> = None;
        for &(port, how) in kind.ports {
            let node = match how {
                Port::Pos => match (&p, first.is_none()) {
                    (Some(n), true) => Some(n.clone()),
                    _ => self.node_of(u, d, None, false)?,
                },
                Port::Neg => {
                    let n = self.node_of(u, d, first.as_deref(), true)?;
                    // Left out (ground) half of the time it is ground.
                    if n.as_deref() == Some("ground") && u.ratio(1, 2)? {
                        None
                    } else {
                        n
                    }
                }
                Port::Pos2 => self.node_of(u, d2, first.as_deref(), false)?,
                Port::Neg2 => {
                    let n = self.node_of(u, d2, first2.as_deref(), true)?;
                    if n.as_deref() == Some("ground") && u.ratio(1, 2)? {
                        None
                    } else {
                        n
                    }
                }
                Port::Fixed(fd) => self.node_of(u, fd, None, false)?,
                Port::FixedOpt(fd) => {
                    if u.ratio(1, 2)? {
                        None
                    } else {
                        self.node_of(u, fd, ports.get(1).map(|x| x.1.as_str()), false)?
                    }
                }
            };
            match (how, node) {
                (Port::Pos | Port::Pos2 | Port::Fixed(_), None) => return Ok(false),
                (_, None) => {}
                (_, Some(n)) => {
                    if how == Port::Pos {
                        first = Some(n.clone());
                    }
                    if how == Port::Pos2 {
                        first2 = Some(n.clone());
                    }
                    ports.push((port, n));
                }
            }
        }
        if kind.role == Role::AcrossSource {
            let a = self.node_index(&ports[0].1);
            let b = ports.get(1).map(|x| self.node_index(&x.1)).unwrap_or(0);
            let (ra, rb) = (self.find(a), self.find(b));
            if ra == rb {
                return Ok(false);
            }
            self.across[ra] = rb;
        }
        let name = format!("{}{}", short(kind.name), self.comps.len());
        let mut params = Vec::new();
        for pd in kind.params {
            // Optional parameters a third of the time; `x0` and `f0` of a spring not together.
            if !pd.required && !u.ratio(1, 3)? {
                continue;
            }
            if pd.name == "x0" && params.iter().any(|(n, _)| n == "f0") {
                continue;
            }
            // The smoothing speed only with law "smooth" (E211 otherwise): `friction_params`.
            if matches!(pd.name, "v_th" | "w_th") {
                continue;
            }
            let d_for = if matches!(pd.unit, U::Ratio) { d2 } else { d };
            let v = self.param_value(u, pd, d_for)?;
            params.push((pd.name.to_string(), v));
        }
        if matches!(kind.name, "friction" | "rotational_friction" | "dc_motor") {
            self.friction_params(u, kind.name, &mut params)?;
        }
        self.comps.push(Comp {
            name,
            kind,
            ports,
            params,
            tree,
            domain: d,
            domain2: d2,
        });
        Ok(true)
    }

    fn friction_params(
        &mut self,
        u: &mut Unstructured,
        kind: &str,
        params: &mut Vec<(String, String)>,
    ) -> Result<()> {
        // Mostly smooth: a hybrid friction switches modes at events, which is what the
        // friction tests are for; here it is mainly compiled.
        let smooth = match u.int_in_range(0u8..=3)? {
            0 => {
                params.push(("law".into(), q("hybrid")));
                false
            }
            1 | 2 => {
                params.push(("law".into(), q("smooth")));
                true
            }
            _ => false,
        };
        if smooth && u.ratio(1, 2)? {
            let (name, unit, lo, hi) = match kind {
                "friction" => ("v_th", "m/s", -5, -3),
                _ => ("w_th", "rad/s", -3, -1),
            };
            let v = self.constant(u, Some(unit), lo, hi, true)?;
            params.push((name.into(), v));
        }
        match kind {
            "friction" => {
                if u.ratio(1, 2)? {
                    let v = self.constant(u, Some("N"), -1, 1, true)?;
                    params.push(("Fc".into(), v));
                } else {
                    let mu = self.constant(u, None, -2, -1, true)?;
                    params.push(("mu".into(), mu));
                    let n = self.variable_value(u, Some("N"), 0, 2, "force")?;
                    params.push(("normal".into(), n));
                }
                if u.ratio(1, 3)? {
                    let v = self.constant(u, Some("N"), 1, 1, true)?;
                    params.push(("Fbrk".into(), v));
                }
            }
            "rotational_friction" => {
                let v = self.variable_value(u, Some("N*m"), -4, -2, "torque")?;
                params.push(("Tc".into(), v));
                if u.ratio(1, 3)? {
                    let v = self.constant(u, Some("N*m"), -1, -1, true)?;
                    params.push(("Tbrk".into(), v));
                }
            }
            _ => {}
        }
        Ok(())
    }

    fn model(mut self, u: &mut Unstructured) -> Result<GenModel> {
        // Nodes, each in a domain (weighted to the electrical one).
        let n_nodes = u.int_in_range(1usize..=8)?;
        for i in 0..n_nodes {
            let d = *u.choose(&[
                Domain::Electrical,
                Domain::Electrical,
                Domain::Translational,
                Domain::Rotational,
            ])?;
            self.nodes.push((format!("n{i}"), d));
        }
        self.across = (0..=n_nodes).collect();
        // The spanning structure: each node tied by a passive element to ground or an earlier
        // node of its domain.
        for i in 0..n_nodes {
            let (name, d) = self.nodes[i].clone();
            let k = kind(u.choose(passive_for(d))?);
            // Only earlier nodes (or ground) as the other end, so each node is reached.
            let saved = std::mem::take(&mut self.nodes);
            self.nodes = saved[..i].to_vec();
            self.nodes.push((name.clone(), d));
            let ok = self.add(u, k, d, Some(name), true);
            self.nodes = saved;
            ok?;
        }
        // Extra components of any kind.
        let extra = u.int_in_range(0usize..=8)?;
        for _ in 0..extra {
            let k: &'static Kind = u.choose(KINDS)?;
            let d = match k.domain {
                Some(d) => d,
                None => self.nodes[u.choose_index(self.nodes.len())?].1,
            };
            self.add(u, k, d, None, false)?;
        }
        // One model in 16 also runs its transient: the solver costs more than the rest together.
        let simulate = u.ratio(1, 16)?;
        let text = self.write(u)?;
        Ok(text_with(self, text, simulate))
    }

    fn write(&mut self, u: &mut Unstructured) -> Result<(String, Vec<String>)> {
        let mut s = String::new();
        s.push_str("{\n  \"format\": \"bondsim/1\",\n  \"name\": \"fuzz\",\n");
        if u.ratio(1, 8)? {
            s.push_str("  \"description\": \"generated // by the fuzzer /* not a comment */\",\n");
        }
        if !self.params.is_empty() {
            let ps: Vec<String> = self
                .params
                .iter()
                .map(|(n, v, _)| format!("{}: {v}", q(n)))
                .collect();
            let _ = writeln!(s, "  \"parameters\": {{ {} }},", ps.join(", "));
        }
        // Declare the nodes' domains (all, some, or none: generic elements infer them).
        let declare = u.int_in_range(0u8..=3)?;
        let decl: Vec<String> = self
            .nodes
            .iter()
            .enumerate()
            .filter(|(i, (_, d))| match declare {
                0 => false,
                1 => *d != Domain::Electrical,
                2 => i % 2 == 0 || *d != Domain::Electrical,
                _ => true,
            })
            .map(|(_, (n, d))| format!("{}: {}", q(n), q(d.name())))
            .collect();
        if !decl.is_empty() {
            let _ = writeln!(s, "  \"nodes\": {{ {} }},", decl.join(", "));
        }
        s.push_str("  \"components\": [\n");
        let comps: Vec<String> = self.comps.iter().map(component_json).collect();
        s.push_str(&comps.join(",\n"));
        s.push_str("\n  ],\n");
        // Variants: remove extras, set top-level parameters, add a component.
        let mut variants = Vec::new();
        let n_var = u.int_in_range(0usize..=2)?;
        if n_var > 0 {
            let mut vs = Vec::new();
            for i in 0..n_var {
                let name = format!("v{i}");
                let mut fields = Vec::new();
                let removable: Vec<&Comp> = self.comps.iter().filter(|c| !c.tree).collect();
                if !removable.is_empty() && u.ratio(1, 2)? {
                    let c = u.choose(&removable)?;
                    fields.push(format!("\"remove\": [{}]", q(&c.name)));
                }
                if !self.params.is_empty() && u.ratio(1, 2)? {
                    let (n, _, other) = u.choose(&self.params)?;
                    fields.push(format!("\"set\": {{ {}: {} }}", q(n), q(other)));
                }
                if u.ratio(1, 3)? {
                    // A resistor (or damper) from a node to ground.
                    let (n, d) = u.choose(&self.nodes)?.clone();
                    let (t, pn, unit) = match d {
                        Domain::Electrical => ("resistor", "R", "\"1 kohm\""),
                        Domain::Translational => ("damper", "c", "\"1 N*s/m\""),
                        Domain::Rotational => ("rotational_damper", "b", "\"1e-6 N*m*s/rad\""),
                    };
                    fields.push(format!(
                        "\"add\": [{{ \"name\": \"added{i}\", \"type\": \"{t}\", \"ports\": {{ \"p\": {} }}, \"{pn}\": {unit} }}]",
                        q(&n)
                    ));
                }
                if fields.is_empty() {
                    fields.push("\"description\": \"the base\"".into());
                }
                vs.push(format!("    {}: {{ {} }}", q(&name), fields.join(", ")));
                variants.push(name);
            }
            let _ = writeln!(s, "  \"variants\": {{\n{}\n  }},", vs.join(",\n"));
        }
        // A short transient with a few outputs (and a measure now and then).
        let stop = *u.choose(&[1.0, 2.0, 5.0, 10.0])?;
        let step = stop / *u.choose(&[10.0, 20.0, 50.0])?;
        let mut outputs = Vec::new();
        for _ in 0..u.int_in_range(0usize..=3)? {
            // Of the spanning structure, which variants never remove.
            let kept: Vec<&Comp> = self.comps.iter().filter(|c| c.tree).collect();
            if kept.is_empty() {
                break;
            }
            let c = u.choose(&kept)?;
            let v = u.choose(c.kind.vars)?;
            outputs.push(q(&format!("{}.{v}", c.name)));
        }
        let mut extra = String::new();
        if u.ratio(1, 4)? {
            if let Some(c) = self.comps.first() {
                let stat = *u.choose(&["mean", "rms", "max", "min", "final"])?;
                let _ = write!(
                    extra,
                    ", \"measures\": {{ \"M\": {{ \"{stat}\": {} }} }}",
                    q(&format!("{}.power", c.name))
                );
            }
        }
        if u.ratio(1, 4)? {
            extra.push_str(", \"rtol\": 1e-5, \"atol\": 1e-8");
        }
        let _ = writeln!(
            s,
            "  \"analyses\": [ {{ \"name\": \"run\", \"type\": \"transient\", \"stop\": \"{} ms\", \"step\": \"{} ms\", \"outputs\": [{}]{extra} }} ]",
            num(stop),
            num(step),
            outputs.join(", ")
        );
        s.push_str("}\n");
        Ok((s, variants))
    }
}

fn text_with(g: Gen, (json, variants): (String, Vec<String>), simulate: bool) -> GenModel {
    let sets = g
        .params
        .iter()
        .take(1)
        .map(|(n, _, other)| (n.clone(), other.clone()))
        .collect();
    GenModel {
        json,
        variants,
        sets,
        simulate,
    }
}

fn short(kind: &str) -> &'static str {
    match kind {
        "resistor" => "R",
        "capacitor" => "C",
        "inductor" => "L",
        "voltage_source" => "Vs",
        "current_source" => "Is",
        "mass" => "m",
        "spring" => "k",
        "damper" => "c",
        "friction" => "fr",
        "force_source" => "Fs",
        "velocity_source" => "vs",
        "inertia" => "J",
        "torsion_spring" => "kt",
        "rotational_damper" => "b",
        "rotational_friction" => "rf",
        "torque_source" => "Ts",
        "speed_source" => "ws",
        "dc_motor" => "motor",
        "emf" => "emf",
        "transformer" => "tf",
        "gyrator" => "gy",
        "scotch_yoke" => "yoke",
        _ => "x",
    }
}

fn component_json(c: &Comp) -> String {
    let ports: Vec<String> = c
        .ports
        .iter()
        .map(|(p, n)| format!("{}: {}", q(p), q(n)))
        .collect();
    let mut s = format!(
        "    {{ \"name\": {}, \"type\": {}, \"ports\": {{ {} }}",
        q(&c.name),
        q(c.kind.name),
        ports.join(", ")
    );
    for (p, v) in &c.params {
        let _ = write!(s, ", {}: {v}", q(p));
    }
    let _ = c.domain2;
    s.push_str(" }");
    s
}

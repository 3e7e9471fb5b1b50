//! The component library: one file per component kind, registered once in [`REGISTRY`].
//!
//! Contract: every [`ComponentKind`] declares, in one place, its ports with their domains, its
//! parameters with dimensions, bounds, defaults and a one-line description, the variables it
//! exposes, its analogs, and its equations (built through [`Builder`] as expression data the later
//! stages differentiate). Validation, `bondsim check`, the JSON Schema and `docs/components.md` are
//! all produced from this metadata. Sign conventions (mobility analogy): the across variable of a
//! port is its node's potential (voltage, velocity, angular velocity) relative to `ground`; the
//! through variable of a port is what flows from the node into the component (current, force,
//! torque). So every component's `power` is the power it takes from the network, except sources,
//! whose `power` is what they deliver. This module does not assemble the DAE (see `equations`).

use crate::expr::Expr;
use crate::units::Dim;

mod capacitor;
mod clutch;
mod current_source;
mod damper;
mod dc_motor;
mod emf;
mod force_source;
mod friction;
mod gyrator;
mod inductor;
mod inertia;
mod mass;
mod resistor;
mod rotational_damper;
mod rotational_friction;
mod scotch_yoke;
mod speed_source;
mod spring;
mod torque_source;
mod torsion_spring;
mod transformer;
pub mod user;
mod velocity_source;
mod voltage_source;

/// Every component kind, in the order the docs list them. Adding a kind: one file, one line here.
pub static REGISTRY: &[&ComponentKind] = &[
    &resistor::KIND,
    &capacitor::KIND,
    &inductor::KIND,
    &voltage_source::KIND,
    &current_source::KIND,
    &mass::KIND,
    &spring::KIND,
    &damper::KIND,
    &friction::KIND,
    &force_source::KIND,
    &velocity_source::KIND,
    &inertia::KIND,
    &torsion_spring::KIND,
    &rotational_damper::KIND,
    &rotational_friction::KIND,
    &clutch::CLUTCH,
    &clutch::ONE_WAY,
    &torque_source::KIND,
    &speed_source::KIND,
    &dc_motor::KIND,
    &emf::KIND,
    &transformer::KIND,
    &gyrator::KIND,
    &scotch_yoke::KIND,
];

pub fn lookup(type_name: &str) -> Option<&'static ComponentKind> {
    REGISTRY.iter().copied().find(|k| k.type_name == type_name)
}

/// A physical domain of the mobility analogy.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Domain {
    Electrical,
    Translational,
    Rotational,
    /// Temperature across, heat flow through. Their product is not a power: a thermal port
    /// is a pseudo-bond, and no power balance counts it.
    Thermal,
}

impl Domain {
    pub const ALL: [Domain; 4] = [
        Domain::Electrical,
        Domain::Translational,
        Domain::Rotational,
        Domain::Thermal,
    ];
    /// The domains whose across times through is a power (all but the thermal one).
    pub fn carries_power(self) -> bool {
        self != Domain::Thermal
    }
    pub fn name(self) -> &'static str {
        match self {
            Domain::Electrical => "electrical",
            Domain::Translational => "translational",
            Domain::Rotational => "rotational",
            Domain::Thermal => "thermal",
        }
    }
    pub fn from_name(s: &str) -> Option<Domain> {
        Domain::ALL.into_iter().find(|d| d.name() == s)
    }
    pub fn across_dim(self) -> Dim {
        match self {
            Domain::Electrical => Dim::VOLTAGE,
            Domain::Translational => Dim::VELOCITY,
            Domain::Rotational => Dim::FREQUENCY,
            Domain::Thermal => Dim::TEMPERATURE,
        }
    }
    pub fn through_dim(self) -> Dim {
        match self {
            Domain::Electrical => Dim::CURRENT,
            Domain::Translational => Dim::FORCE,
            Domain::Rotational => Dim::TORQUE,
            Domain::Thermal => Dim::HEAT_FLOW,
        }
    }
    pub fn across_name(self) -> &'static str {
        match self {
            Domain::Electrical => "voltage",
            Domain::Translational => "velocity",
            Domain::Rotational => "angular velocity",
            Domain::Thermal => "temperature",
        }
    }
    pub fn through_name(self) -> &'static str {
        match self {
            Domain::Electrical => "current",
            Domain::Translational => "force",
            Domain::Rotational => "torque",
            Domain::Thermal => "heat flow",
        }
    }
    /// What `ground` means in this domain.
    pub fn reference(self) -> &'static str {
        match self {
            Domain::Electrical => "electrical ground",
            Domain::Translational => "the inertial frame",
            Domain::Rotational => "the fixed housing",
            Domain::Thermal => "absolute zero (0 K)",
        }
    }
    /// Units printed for an across value in this domain (rad/s rather than 1/s).
    pub fn across_unit(self) -> &'static str {
        match self {
            Domain::Electrical => "V",
            Domain::Translational => "m/s",
            Domain::Rotational => "rad/s",
            Domain::Thermal => "K",
        }
    }
}

/// Where a port's domain comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PortDomain {
    Fixed(Domain),
    /// A generic port: ports of the same group share a domain, taken from their nodes.
    Group(u8),
}

#[derive(Clone, Copy, Debug)]
pub struct PortDef {
    pub name: &'static str,
    pub domain: PortDomain,
    /// An optional port left out of `ports` is tied to `ground` (negative terminals) or absent
    /// (`scotch_yoke.y`), as `absent_means` says.
    pub optional: Option<Absent>,
    pub doc: &'static str,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Absent {
    Ground,
    Unconnected,
    /// A node of its own, which nothing else touches: a free flange (`"optional": "free"`).
    Free,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quantity {
    Across,
    Through,
}

/// A dimension, possibly in terms of the domains of a component's port groups:
/// `fixed * product(group quantity ^ power)`.
#[derive(Clone, Copy, Debug)]
pub struct DimSpec {
    pub fixed: Dim,
    pub terms: &'static [(u8, Quantity, i8)],
}

impl DimSpec {
    pub const fn fixed(d: Dim) -> DimSpec {
        DimSpec {
            fixed: d,
            terms: &[],
        }
    }
    /// The dimension once each group's domain is known.
    pub fn resolve(&self, domain_of_group: impl Fn(u8) -> Option<Domain>) -> Option<Dim> {
        let mut d = self.fixed;
        for &(g, q, p) in self.terms {
            let dom = domain_of_group(g)?;
            let base = match q {
                Quantity::Across => dom.across_dim(),
                Quantity::Through => dom.through_dim(),
            };
            d = d.mul(base.powi(p as i32));
        }
        Some(d)
    }
    /// Human text for docs: `through*s/across` for generic ones.
    pub fn describe_generic(&self) -> String {
        if self.terms.is_empty() {
            return self.fixed.describe();
        }
        let mut num: Vec<String> = Vec::new();
        let mut den: Vec<String> = Vec::new();
        for &(g, q, p) in self.terms {
            let name = format!(
                "{}{}",
                if q == Quantity::Across {
                    "across"
                } else {
                    "through"
                },
                group_suffix(g)
            );
            let s = if p.abs() == 1 {
                name
            } else {
                format!("{name}^{}", p.abs())
            };
            if p > 0 {
                num.push(s)
            } else {
                den.push(s)
            }
        }
        let fixed = self.fixed;
        if !fixed.is_none() {
            num.push(fixed.unit());
        }
        let n = if num.is_empty() {
            "1".to_string()
        } else {
            num.join("*")
        };
        if den.is_empty() {
            n
        } else {
            format!("{n}/{}", den.join("/"))
        }
    }
}

fn group_suffix(g: u8) -> String {
    if g == 0 {
        String::new()
    } else {
        (g + 1).to_string()
    }
}

/// What a parameter's value may depend on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Accepts {
    /// Parameters and constants only: folded to a number before the equations are built.
    Constant,
    /// Also time: an expression of `t`, or a waveform object (sources).
    Time,
    /// Also the variables of the running model (`abs(yoke.fx)`, `r*cos(yoke.angle)`).
    Variables,
}

#[derive(Clone, Copy, Debug)]
pub struct ParamDef {
    pub name: &'static str,
    pub dim: DimSpec,
    /// None: required (unless a `one_of` group of the kind covers it). Some(text): the value used
    /// when the model leaves it out, in the model's own syntax.
    pub default: Option<&'static str>,
    /// A default that changes results; `check` says out loud when it is used.
    pub default_matters: bool,
    pub min: Option<f64>,
    /// Whether the bound `min` itself is allowed.
    pub min_inclusive: bool,
    pub accepts: Accepts,
    pub doc: &'static str,
    /// For a setting written as a word (`"law": "smooth"`): the words it takes. The parameter's
    /// value is then the chosen word's position in this list.
    pub choices: &'static [&'static str],
    /// Given only when parameter `.0` is `.1` (`v_th` with `law` = `smooth`); an error otherwise.
    pub only_with: Option<(&'static str, &'static str)>,
}

impl ParamDef {
    pub const fn new(name: &'static str, dim: DimSpec, doc: &'static str) -> ParamDef {
        ParamDef {
            name,
            dim,
            default: None,
            default_matters: false,
            min: None,
            min_inclusive: true,
            accepts: Accepts::Constant,
            doc,
            choices: &[],
            only_with: None,
        }
    }
    /// A setting written as one of `words`.
    pub const fn choice(mut self, words: &'static [&'static str]) -> ParamDef {
        self.choices = words;
        self
    }
    pub const fn only_with(mut self, param: &'static str, word: &'static str) -> ParamDef {
        self.only_with = Some((param, word));
        self
    }
    pub const fn default(mut self, v: &'static str) -> ParamDef {
        self.default = Some(v);
        self
    }
    pub const fn default_matters(mut self, v: &'static str) -> ParamDef {
        self.default = Some(v);
        self.default_matters = true;
        self
    }
    pub const fn non_negative(mut self) -> ParamDef {
        self.min = Some(0.0);
        self.min_inclusive = true;
        self
    }
    pub const fn positive(mut self) -> ParamDef {
        self.min = Some(0.0);
        self.min_inclusive = false;
        self
    }
    pub const fn accepts(mut self, a: Accepts) -> ParamDef {
        self.accepts = a;
        self
    }
    /// A parameter without a default that may still be left out (a `one_of` alternative).
    pub const fn optional(mut self) -> ParamDef {
        self.default = Some("");
        self
    }
    pub fn is_optional_without_value(&self) -> bool {
        self.default == Some("")
    }
}

#[derive(Clone, Copy, Debug)]
pub struct VarDef {
    pub name: &'static str,
    pub dim: DimSpec,
    pub doc: &'static str,
}

/// The family a component belongs to, for docs and summaries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Family {
    Generic,
    Translational,
    Rotational,
    Coupling,
}

/// How a component reads in the analogies (issue-independent teaching metadata).
#[derive(Clone, Copy, Debug)]
pub struct Analogy {
    /// Bond-graph element: I, C, R, Se, Sf, TF, MTF, GY.
    pub bond_graph: &'static str,
    /// Its element in the mobility analogy, e.g. "capacitor C = m to ground".
    pub mobility: &'static str,
    /// Its element in the impedance analogy.
    pub impedance: &'static str,
}

impl std::fmt::Debug for ComponentKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "ComponentKind({})", self.type_name)
    }
}

pub struct ComponentKind {
    pub type_name: &'static str,
    /// Set for a kind defined in the model file by its equations (`definitions`).
    pub user: Option<&'static user::UserKind>,
    pub family: Family,
    pub summary: &'static str,
    pub ports: &'static [PortDef],
    pub params: &'static [ParamDef],
    /// Groups of parameters of which exactly one group must be given (friction: `mu` + `normal`,
    /// or `Fc`).
    pub one_of: &'static [&'static [&'static str]],
    pub variables: &'static [VarDef],
    pub analogy: Analogy,
    /// "mass 3 g" style meaning of an instance; `value` formats a parameter with its unit.
    pub describe: fn(&Instance) -> String,
    pub build: fn(&mut Builder),
}

impl ComponentKind {
    pub fn port(&self, name: &str) -> Option<&PortDef> {
        self.ports.iter().find(|p| p.name == name)
    }
    pub fn param(&self, name: &str) -> Option<&ParamDef> {
        self.params.iter().find(|p| p.name == name)
    }
    pub fn variable(&self, name: &str) -> Option<&VarDef> {
        self.variables
            .iter()
            .find(|v| v.name == name)
            .or_else(|| position_of(self).filter(|v| v.name == name))
    }
    pub fn is_source(&self) -> bool {
        matches!(self.analogy.bond_graph, "Se" | "Sf")
    }
    /// Across sources fix a potential difference in the network: the voltage, velocity and
    /// speed sources, the mobility analogy's voltage sources. Not the bond graph's `Se`: a force
    /// is an effort there but a through value here (two force sources on a mass were refused
    /// as a loop). A user kind is one too when its equations fix one branch's across value
    /// ([`user::UserKind::imposes_across`]).
    pub fn is_across_source(&self) -> bool {
        (self.is_source() && self.analogy.mobility.starts_with("voltage source"))
            || self.user.is_some_and(|u| u.fixes_across)
    }
    /// Through sources impose a flow through the network: current, force and torque sources.
    pub fn is_through_source(&self) -> bool {
        self.is_source() && self.analogy.mobility.starts_with("current source")
    }
}

static POSITION: VarDef = VarDef {
    name: "x",
    dim: DimSpec::fixed(Dim::LENGTH),
    doc: "position: the integral of v(p) - v(n), from `x0` (0 when not given; for a spring given `f0`, f0/k); a state only when the model uses it",
};
static ANGLE: VarDef = VarDef {
    name: "phi",
    dim: DimSpec::fixed(Dim::ANGLE),
    doc: "angle: the integral of w(p) - w(n), from `phi0` (0 when not given; for a torsion spring given `tau0`, tau0/k); a state only when the model uses it",
};

/// The position (`x`) or angle (`phi`) a two-terminal mechanical kind can report: a mass's
/// position, a spring's or a damper's deflection, a clutch's slip angle. It is the integral of
/// the across value p - n, made an unknown only when something in the model reads it
/// (`equations::assemble`), so it costs nothing otherwise. Modelica's `s` and `phi` of a mass
/// or inertia, and `s_rel`, `phi_rel` of a two-flange element, measured from the start.
pub fn position_of(kind: &ComponentKind) -> Option<&'static VarDef> {
    if kind.user.is_some() {
        return None;
    }
    // A mass or an inertia has `p` only: its position is its node's, against the frame.
    let p = kind.port("p")?;
    let n = kind.port("n").map(|n| n.domain).unwrap_or(p.domain);
    let var = match (p.domain, n) {
        (PortDomain::Fixed(Domain::Translational), PortDomain::Fixed(Domain::Translational)) => {
            &POSITION
        }
        (PortDomain::Fixed(Domain::Rotational), PortDomain::Fixed(Domain::Rotational)) => &ANGLE,
        _ => return None,
    };
    (!kind.variables.iter().any(|v| v.name == var.name)).then_some(var)
}

/// A resolved component instance, as the describe functions and builders see it.
pub struct Instance<'a> {
    pub name: &'a str,
    pub kind: &'static ComponentKind,
    /// Domain of each port group (index = group number), known after validation.
    pub group_domains: &'a [Option<Domain>],
    /// Display text of each given or defaulted parameter, e.g. "3 g" or "abs(yoke.fx)".
    pub param_text: &'a dyn Fn(&str) -> Option<String>,
    /// The SI value of a constant parameter.
    pub param_value: &'a dyn Fn(&str) -> Option<f64>,
}

impl Instance<'_> {
    pub fn text(&self, p: &str) -> String {
        (self.param_text)(p).unwrap_or_else(|| "?".into())
    }
    pub fn value(&self, p: &str) -> Option<f64> {
        (self.param_value)(p)
    }
    pub fn domain(&self) -> Option<Domain> {
        self.group_domains.first().copied().flatten()
    }
    pub fn has(&self, p: &str) -> bool {
        (self.param_text)(p).is_some()
    }
}

/// One equation of a component: `lhs = rhs`, with why it holds.
#[derive(Clone, Debug)]
pub struct Equation {
    pub lhs: Expr,
    pub rhs: Expr,
    pub why: &'static str,
}

/// Records a component's equations. Unknowns are numbered locally; the equations stage maps them
/// and the port potentials to the DAE's variables.
///
/// In the expressions handed out: `Expr::Var(k)` for k < `unknowns.len()` is local unknown k;
/// a port's potential is `Expr::Ref("<port>")` (an un-dotted marker, resolved by the equations
/// stage, and 0 for a port tied to ground); parameters come as given (a number, or an expression
/// of `t` or of model variables for parameters that accept them).
pub struct Builder<'a> {
    pub instance: &'a Instance<'a>,
    /// Parameter expressions (already folded to numbers where constant).
    pub param_expr: &'a dyn Fn(&str) -> Option<Expr>,
    /// Ports connected to a node other than ground.
    pub port_connected: &'a dyn Fn(&str) -> bool,
    pub unknowns: Vec<(&'static str, DimSpec)>,
    pub equations: Vec<Equation>,
    /// The through variable into the component at each connected port.
    pub throughs: Vec<(&'static str, Expr)>,
    /// Exposed variables defined as expressions (`v`, `power`, `x`).
    pub observables: Vec<(&'static str, Expr)>,
    /// Start values: (local unknown or port potential, value); fixed initial conditions.
    pub initial: Vec<(Expr, Expr)>,
    /// A stick-slip element's switching quantities (at most one per component).
    pub hybrid: Option<HybridDecl>,
    /// State resets at events (a user definition's `events`).
    pub events: Vec<ResetEvent>,
}

/// `when condition crosses zero in direction: reset each target to its value`, the values read
/// just before the event (Modelica's `pre`).
#[derive(Clone, Debug)]
pub struct ResetEvent {
    /// Crosses zero at the event.
    pub condition: Expr,
    /// -1: the event is the condition falling through zero; +1: rising; 0: either.
    pub direction: i32,
    /// (a local unknown or port potential, its new value).
    pub resets: Vec<(Expr, Expr)>,
    pub why: &'static str,
}

/// What the event logic of a stick-slip friction reads: its relative velocity, its force (the
/// holding force while stuck) and the largest force it can hold (the static limit).
#[derive(Clone, Debug)]
pub struct HybridDecl {
    pub velocity: Expr,
    pub force: Expr,
    pub limit: Expr,
}

impl<'a> Builder<'a> {
    pub fn new(
        instance: &'a Instance<'a>,
        param_expr: &'a dyn Fn(&str) -> Option<Expr>,
        port_connected: &'a dyn Fn(&str) -> bool,
    ) -> Builder<'a> {
        Builder {
            instance,
            param_expr,
            port_connected,
            unknowns: Vec::new(),
            equations: Vec::new(),
            throughs: Vec::new(),
            observables: Vec::new(),
            initial: Vec::new(),
            hybrid: None,
            events: Vec::new(),
        }
    }
    /// This component's discrete mode (-1 sliding backward, 0 stuck, 1 sliding forward): the
    /// marker `Ref("mode:")`, which the equations stage maps to the element's `mode(k)`.
    pub fn mode(&self) -> Expr {
        Expr::reference("mode:")
    }
    /// A new unknown of this component, exposed as `<component>.<name>`.
    pub fn unknown(&mut self, name: &'static str, dim: DimSpec) -> Expr {
        self.unknowns.push((name, dim));
        Expr::Var(self.unknowns.len() - 1)
    }
    /// The potential of a port's node (0 when the port is tied to ground or absent).
    pub fn across(&self, port: &'static str) -> Expr {
        if (self.port_connected)(port) {
            Expr::reference(port)
        } else {
            Expr::num(0.0)
        }
    }
    pub fn connected(&self, port: &str) -> bool {
        (self.port_connected)(port)
    }
    /// Time derivative of a local unknown or a port potential. The derivative of a port potential
    /// is the marker `Ref("der:<port>")`, which the equations stage maps to the derivative of that
    /// node's potential.
    pub fn der(&self, e: &Expr) -> Expr {
        match e {
            Expr::Var(k) => Expr::Der(*k),
            Expr::Ref(port) => Expr::reference(format!("der:{port}")),
            Expr::Num { .. } => Expr::num(0.0),
            other => {
                panic!("components take der() of unknowns and port potentials only, not {other}")
            }
        }
    }
    /// The parameter's expression; a parameter with a default always has one after validation.
    pub fn param(&self, name: &str) -> Expr {
        (self.param_expr)(name).unwrap_or_else(|| Expr::num(0.0))
    }
    pub fn has_param(&self, name: &str) -> bool {
        (self.param_expr)(name).is_some()
    }
    pub fn equation(&mut self, lhs: Expr, rhs: Expr, why: &'static str) {
        self.equations.push(Equation { lhs, rhs, why });
    }
    pub fn through(&mut self, port: &'static str, e: Expr) {
        if (self.port_connected)(port) {
            self.throughs.push((port, e));
        }
    }
    pub fn observe(&mut self, name: &'static str, e: Expr) {
        self.observables.push((name, e));
    }
    pub fn initial(&mut self, var: Expr, value: Expr) {
        self.initial.push((var, value));
    }
}

// ----- shared building blocks: the same physics under different names and domains -----

use crate::expr::BinOp;

pub(crate) fn mul(a: Expr, b: Expr) -> Expr {
    Expr::bin(BinOp::Mul, a, b)
}
pub(crate) fn add(a: Expr, b: Expr) -> Expr {
    Expr::bin(BinOp::Add, a, b)
}
pub(crate) fn sub(a: Expr, b: Expr) -> Expr {
    Expr::bin(BinOp::Sub, a, b)
}
pub(crate) fn div(a: Expr, b: Expr) -> Expr {
    Expr::bin(BinOp::Div, a, b)
}
pub(crate) fn neg(a: Expr) -> Expr {
    Expr::Neg(Box::new(a))
}
pub(crate) fn call(f: crate::expr::Func, args: Vec<Expr>) -> Expr {
    Expr::Call(f, args.into())
}

/// The across value of a two-terminal element, `p - n`.
pub(crate) fn across_pn(b: &Builder, p: &'static str, n: &'static str) -> Expr {
    sub(b.across(p), b.across(n))
}

/// Dimension specs shared by many kinds.
pub(crate) const ACROSS: DimSpec = DimSpec {
    fixed: Dim::NONE,
    terms: &[(0, Quantity::Across, 1)],
};
pub(crate) const THROUGH: DimSpec = DimSpec {
    fixed: Dim::NONE,
    terms: &[(0, Quantity::Through, 1)],
};
pub(crate) const POWER: DimSpec = DimSpec::fixed(Dim::POWER);

/// A two-terminal element whose through variable `name` is an unknown, flowing in at `p` and out
/// at `n`. Exposes the across value `v_name`, the through value, and `power` (= across*through,
/// taken from the network). Returns (across, through).
pub(crate) fn two_terminal(
    b: &mut Builder,
    through_name: &'static str,
    across_name: &'static str,
    through_dim: DimSpec,
) -> (Expr, Expr) {
    let i = b.unknown(through_name, through_dim);
    let v = across_pn(b, "p", "n");
    b.through("p", i.clone());
    b.through("n", neg(i.clone()));
    b.observe(across_name, v.clone());
    b.observe("power", mul(v.clone(), i.clone()));
    (v, i)
}

/// A two-terminal source: `delivered` is the through value it pushes out of `p` into the network;
/// its `power` is the power it delivers.
pub(crate) fn two_terminal_source(
    b: &mut Builder,
    through_name: &'static str,
    across_name: &'static str,
    through_dim: DimSpec,
) -> (Expr, Expr) {
    let delivered = b.unknown(through_name, through_dim);
    let v = across_pn(b, "p", "n");
    b.through("p", neg(delivered.clone()));
    b.through("n", delivered.clone());
    b.observe(across_name, v.clone());
    b.observe("power", mul(v.clone(), delivered.clone()));
    (v, delivered)
}

/// `through = C * der(across)`: capacitor, mass (C = m), inertia (C = J).
pub(crate) fn build_capacitive(
    b: &mut Builder,
    c: Expr,
    through_name: &'static str,
    across_name: &'static str,
    through_dim: DimSpec,
    initial_param: &str,
    why: &'static str,
) {
    let (_, i) = two_terminal(b, through_name, across_name, through_dim);
    let dv = sub(b.der(&b.across("p")), b.der(&b.across("n")));
    b.equation(i, mul(c, dv), why);
    if b.has_param(initial_param) {
        let v = across_pn(b, "p", "n");
        let v0 = b.param(initial_param);
        b.initial(v, v0);
    }
}

/// `across = L * der(through)`: inductor, spring (L = 1/k), torsion spring.
pub(crate) fn build_inductive(
    b: &mut Builder,
    l: Expr,
    through_name: &'static str,
    across_name: &'static str,
    through_dim: DimSpec,
    why: &'static str,
) -> Expr {
    let (v, i) = two_terminal(b, through_name, across_name, through_dim);
    let di = b.der(&i);
    b.equation(v, mul(l, di), why);
    i
}

/// `through = c * across`: a damper written with its damping coefficient.
pub(crate) fn build_conductive(
    b: &mut Builder,
    c: Expr,
    through_name: &'static str,
    across_name: &'static str,
    through_dim: DimSpec,
    why: &'static str,
) {
    let (v, i) = two_terminal(b, through_name, across_name, through_dim);
    b.equation(i.clone(), mul(c, v.clone()), why);
    send_loss_to_heat_port(b, mul(v, i));
}

/// An optional heat port: the element's loss flows out of it into a thermal node.
pub(crate) const HEAT_PORT: PortDef = PortDef {
    name: "heat",
    domain: PortDomain::Fixed(Domain::Thermal),
    optional: Some(Absent::Unconnected),
    doc: "heat port: the element's loss flows out of it into a thermal network (not connected when left out)",
};

/// Where the heat port is connected, the loss leaves through it: what flows into the element
/// there is minus the loss.
pub(crate) fn send_loss_to_heat_port(b: &mut Builder, loss: Expr) {
    if b.connected("heat") {
        b.through("heat", neg(loss));
    }
}

/// Coulomb friction with optional Stribeck breakaway and viscous part (Simscape's Translational
/// and Rotational Friction): sliding, `f = sgn(v)*(Fc + (Fbrk - Fc)*exp(-(v/v_st)^2)) + c*v` with
/// `v_st = v_brk*sqrt(2)`; `coulomb` is Fc as an expression (it may depend on model variables).
///
/// `law` "hybrid" (the default) is Modelica's stick-slip mode machine in one equation that holds
/// in every mode, so that the structure stage sees one structure (the union of the modes):
/// `(1 - m^2)*der(v) + m^2*f = m^2*(m*level(v) + c*v)`, m the discrete mode. Sliding (m = +-1)
/// it is the law with the sign frozen, continuous while the root finder works; stuck (m = 0) it
/// pins the relative acceleration, and `f` becomes the algebraic unknown the rest of the network
/// determines. The analysis switches m at events (`analysis::transient`). "smooth" replaces
/// sgn(v) by tanh(v/v_th): no events, but no sticking either.
pub(crate) fn build_friction(b: &mut Builder, coulomb: Expr, names: FrictionNames) {
    use crate::expr::Func;
    let smooth = crate::equations::symbolic::as_num(&b.param("law")) == Some(1.0);
    let (v, f) = two_terminal(b, names.through, names.across, names.through_dim);
    send_loss_to_heat_port(b, mul(v.clone(), f.clone()));
    let mut level = coulomb.clone();
    let mut limit = coulomb.clone();
    if b.has_param(names.brk) {
        let v_st = mul(b.param(names.v_brk), Expr::num(std::f64::consts::SQRT_2));
        let ratio = div(v.clone(), v_st);
        let bump = call(Func::Exp, vec![neg(mul(ratio.clone(), ratio))]);
        level = add(level, mul(sub(b.param(names.brk), coulomb), bump));
        limit = b.param(names.brk);
    }
    let viscous = b
        .has_param(names.viscous)
        .then(|| mul(b.param(names.viscous), v.clone()));
    if smooth {
        let tanh = call(Func::Tanh, vec![div(v.clone(), b.param(names.v_th))]);
        let mut rhs = mul(level, tanh);
        if let Some(c) = viscous {
            rhs = add(rhs, c);
        }
        b.equation(
            f,
            rhs,
            "friction force: Coulomb level smoothed by tanh(v/v_th), plus breakaway and viscous parts",
        );
        return;
    }
    // No Coulomb level at all (a coefficient of zero): nothing can stick, and the law is the
    // viscous part alone, with no events.
    let no_level =
        crate::equations::symbolic::as_num(&crate::equations::symbolic::simplify(&limit))
            == Some(0.0)
            && crate::equations::symbolic::as_num(&crate::equations::symbolic::simplify(&level))
                == Some(0.0);
    if no_level {
        b.equation(
            f,
            viscous.unwrap_or_else(|| Expr::num(0.0)),
            "friction force: no Coulomb level (its coefficient is zero), the viscous part alone",
        );
        return;
    }
    let m = b.mode();
    let sliding = mul(m.clone(), m.clone());
    let stuck = sub(Expr::num(1.0), sliding.clone());
    let acceleration = sub(b.der(&b.across("p")), b.der(&b.across("n")));
    let mut law = mul(m, level);
    if let Some(c) = viscous {
        law = add(law, c);
    }
    b.equation(
        add(mul(stuck, acceleration), mul(sliding.clone(), f.clone())),
        mul(sliding, law),
        "friction: stuck, the relative velocity holds (its derivative is 0) and the force is what the network needs; sliding, Coulomb level with the sign of the sliding direction, plus breakaway and viscous parts",
    );
    b.hybrid = Some(HybridDecl {
        velocity: v,
        force: f,
        limit,
    });
}

pub(crate) struct FrictionNames {
    pub through: &'static str,
    /// Force or torque: the ports' domain is fixed, so the unknown's dimension is too.
    pub through_dim: DimSpec,
    pub across: &'static str,
    pub v_th: &'static str,
    pub brk: &'static str,
    pub v_brk: &'static str,
    pub viscous: &'static str,
}

/// A source whose across value is imposed: voltage, velocity and speed sources.
pub(crate) fn build_across_source(
    b: &mut Builder,
    value: &str,
    through_name: &'static str,
    across_name: &'static str,
    why: &'static str,
) {
    let spec = through_of_p(b);
    let (v, _) = two_terminal_source(b, through_name, across_name, spec);
    let value = b.param(value);
    b.equation(v, value, why);
}

/// The through dimension of port `p`: fixed when the kind's ports have one domain (a velocity
/// source's force is in N), else the group's, resolved per instance.
fn through_of_p(b: &Builder) -> DimSpec {
    match b.instance.kind.port("p").map(|d| d.domain) {
        Some(PortDomain::Fixed(d)) => DimSpec::fixed(d.through_dim()),
        _ => THROUGH,
    }
}

/// A source whose through value is imposed: current, force and torque sources.
pub(crate) fn build_through_source(
    b: &mut Builder,
    value: &str,
    through_name: &'static str,
    across_name: &'static str,
    why: &'static str,
) {
    let spec = through_of_p(b);
    let (_, delivered) = two_terminal_source(b, through_name, across_name, spec);
    let value = b.param(value);
    b.equation(delivered, value, why);
}

/// Standard port lists.
pub(crate) const PN_GENERIC: &[PortDef] = &[
    PortDef {
        name: "p",
        domain: PortDomain::Group(0),
        optional: None,
        doc: "positive terminal",
    },
    PortDef {
        name: "n",
        domain: PortDomain::Group(0),
        optional: Some(Absent::Ground),
        doc: "negative terminal (ground when left out)",
    },
];
pub(crate) const PN_TRANSLATIONAL: &[PortDef] = &[
    PortDef {
        name: "p",
        domain: PortDomain::Fixed(Domain::Translational),
        optional: None,
        doc: "first end",
    },
    PortDef {
        name: "n",
        domain: PortDomain::Fixed(Domain::Translational),
        optional: Some(Absent::Ground),
        doc: "second end (the inertial frame when left out)",
    },
];
pub(crate) const PN_ROTATIONAL: &[PortDef] = &[
    PortDef {
        name: "p",
        domain: PortDomain::Fixed(Domain::Rotational),
        optional: None,
        doc: "first flange",
    },
    PortDef {
        name: "n",
        domain: PortDomain::Fixed(Domain::Rotational),
        optional: Some(Absent::Ground),
        doc: "second flange (the fixed housing when left out)",
    },
];
pub(crate) const PN_TRANSLATIONAL_HEAT: &[PortDef] =
    &[PN_TRANSLATIONAL[0], PN_TRANSLATIONAL[1], HEAT_PORT];
pub(crate) const PN_ROTATIONAL_HEAT: &[PortDef] = &[PN_ROTATIONAL[0], PN_ROTATIONAL[1], HEAT_PORT];

/// `k = 1.2 kN/m` for a parameter: its name, its value as written and, for an expression, what
/// it is worth. Given by the model's parameter of the same name (`"k": "k"`), the name is not
/// said twice (`k = 1.2 kN/m`, not `k = k = 1.2 kN/m`).
pub(crate) fn show(inst: &Instance, p: &str) -> String {
    let text = inst.text(p);
    match text.strip_prefix(p) {
        Some(rest) if rest.starts_with(" = ") => text,
        _ => format!("{p} = {text}"),
    }
}

/// The value of a constant parameter, formatted with the unit of `dim` (`3 mF` for 3 g as a
/// capacitance), with an SI prefix chosen for readability.
pub(crate) fn with_unit(value: Option<f64>, unit: &str) -> String {
    match value {
        Some(v) => crate::output::format_si(v, unit),
        None => "(variable)".into(),
    }
}

#[cfg(test)]
mod tests;

//! Component kinds defined in the model file by their equations (`definitions`).
//!
//! Contract: a [`UserKind`] holds a definition's equations as parsed and checked by the
//! `definitions` stage (every name known, units consistent, as many equations as unknowns);
//! [`build`] turns them into a component's equations through the same [`Builder`] the built-in
//! kinds use, so the later stages cannot tell the two apart. The unknowns of an instance are its
//! declared variables, then the through variable of each port (`p.f`: what flows from the node
//! into the component), then one helper per `der(...)` of an expression (`der(x*y)` becomes
//! `der(h)` with `h = x*y`). This module does not parse or check: that is `definitions`.

use super::*;

/// What a name in a definition's equations stands for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Symbol {
    Param(usize),
    Variable(usize),
    /// The across value (potential) of port k.
    Across(usize),
    /// The through value of port k, into the component.
    Through(usize),
    Time,
    Constant(f64),
    /// `der(...)` number k (the placeholder the parser of equations put in its place).
    Derivative(usize),
}

#[derive(Debug)]
pub struct UserPort {
    pub name: &'static str,
    /// `p.f`, `p.i`, `p.tau` or `p.through`: the unknown's exposed name.
    pub through: &'static str,
}

#[derive(Debug)]
pub struct UserEquation {
    pub lhs: Expr,
    pub rhs: Expr,
    /// The equation as written, for messages and `bondsim equations`.
    pub text: &'static str,
}

/// `{ "when": "x < gap", "reinit": { "v": "-e*pre(v)" } }`: the condition as `lhs - rhs`
/// crossing zero in `direction`, and each reset (a variable or a port's across value, and its
/// new value, `pre(v)` read as the value just before).
#[derive(Debug)]
pub struct UserEvent {
    pub condition: Expr,
    pub direction: i32,
    pub resets: Vec<(Symbol, Expr)>,
    pub text: &'static str,
}

/// The equations of a definition, with every name already resolved to a [`Symbol`] (kept in
/// `symbols`, looked up by the name's text).
#[derive(Debug)]
pub struct UserKind {
    pub definition: &'static str,
    /// Whether it comes from the library shipped inside bondsim (`library/*.json`).
    pub shipped: bool,
    pub params: Vec<&'static str>,
    pub variables: Vec<(&'static str, Dim)>,
    pub ports: Vec<UserPort>,
    /// The argument of each `der(...)`, in the order they were read (inner ones first).
    pub derivatives: Vec<(Expr, &'static str, Dim)>,
    pub equations: Vec<UserEquation>,
    /// (variable, start value): fixed initial conditions.
    pub starts: Vec<(usize, Expr)>,
    pub events: Vec<UserEvent>,
    pub symbols: Vec<(String, Symbol)>,
    /// Whether its equations fix the across value of one branch ([`UserKind::imposes_across`]):
    /// the network then treats it as an across source, whatever its analogy text says.
    pub fixes_across: bool,
}

impl UserKind {
    pub fn symbol(&self, name: &str) -> Option<Symbol> {
        self.symbols
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, s)| *s)
    }

    /// The equations that read no through value, if there are more of them than the declared
    /// variables they read, constrain the ports' potentials; when those are one pair's (`p`
    /// with `n`, `p1` with `n1`), the kind imposes that pair's across value: a velocity or
    /// voltage source written as equations (`v = p.v - n.v`, `v = v0`). A sufficient test,
    /// structural only: two such kinds in parallel are then an across-source loop (E304), not
    /// an over-determination found later in the equations.
    pub fn imposes_across(&self) -> bool {
        let mut equations = 0;
        let mut variables: Vec<usize> = Vec::new();
        let mut ports: Vec<usize> = Vec::new();
        for eq in &self.equations {
            let mut symbols = Vec::new();
            let mut pending: Vec<&Expr> = vec![&eq.lhs, &eq.rhs];
            while let Some(e) = pending.pop() {
                e.visit_names(&mut |n| {
                    if let Expr::Name(s) | Expr::Ref(s) = n {
                        match self.symbol(s) {
                            // A derivative reads what it differentiates.
                            Some(Symbol::Derivative(k)) => {
                                if let Some((inner, ..)) = self.derivatives.get(k) {
                                    pending.push(inner);
                                }
                            }
                            Some(sym) => symbols.push(sym),
                            None => {}
                        }
                    }
                });
            }
            if symbols.iter().any(|s| matches!(s, Symbol::Through(_))) {
                continue;
            }
            equations += 1;
            for s in symbols {
                match s {
                    Symbol::Variable(k) if !variables.contains(&k) => variables.push(k),
                    Symbol::Across(k) if !ports.contains(&k) => ports.push(k),
                    _ => {}
                }
            }
        }
        let Some(&first) = ports.first() else {
            return false;
        };
        // The branch a port is an end of, as the network pairs them: `nX` with `pX` when the
        // kind has both, any other port with ground.
        let branch = |k: usize| {
            let name = self.ports.get(k).map_or("", |p| p.name);
            match name.strip_prefix('n') {
                Some(s)
                    if self
                        .ports
                        .iter()
                        .any(|p| p.name.strip_prefix('p') == Some(s)) =>
                {
                    format!("p{s}")
                }
                _ => name.to_string(),
            }
        };
        equations > variables.len() && ports.iter().all(|&k| branch(k) == branch(first))
    }
}

/// The builder of every user kind.
pub fn build(b: &mut Builder) {
    let Some(u) = b.instance.kind.user else {
        return;
    };
    let vars: Vec<Expr> = u
        .variables
        .iter()
        .map(|(name, dim)| b.unknown(name, DimSpec::fixed(*dim)))
        .collect();
    let mut throughs = Vec::with_capacity(u.ports.len());
    for (k, port) in u.ports.iter().enumerate() {
        let spec = match b.instance.kind.ports[k].domain {
            PortDomain::Fixed(d) => DimSpec::fixed(d.through_dim()),
            PortDomain::Group(_) => THROUGH,
        };
        let v = b.unknown(port.through, spec);
        b.through(port.name, v.clone());
        throughs.push(v);
    }
    // Power taken from the network, through every port (delivered, for a source), unless the
    // definition says what its `power` is.
    if !u.variables.iter().any(|(n, _)| *n == "power") {
        let mut power = Expr::num(0.0);
        for (port, through) in u.ports.iter().zip(&throughs) {
            // A thermal port is a pseudo-bond: temperature times heat flow is no power.
            let domain = b
                .instance
                .kind
                .port(port.name)
                .and_then(|d| match d.domain {
                    PortDomain::Fixed(d) => Some(d),
                    PortDomain::Group(g) => {
                        b.instance.group_domains.get(g as usize).copied().flatten()
                    }
                });
            if domain.is_some_and(|d| !d.carries_power()) {
                continue;
            }
            power = add(power, mul(b.across(port.name), through.clone()));
        }
        if b.instance.kind.is_source() {
            power = neg(power);
        }
        b.observe("power", power);
    }
    let mut derivatives: Vec<Expr> = Vec::with_capacity(u.derivatives.len());
    for (inner, helper, dim) in &u.derivatives {
        let e = map(b, u, inner, &vars, &throughs, &derivatives);
        // A port marker is un-dotted; a dotted reference (another part's variable) is not one.
        let port_marker = matches!(&e, Expr::Ref(r) if !r.contains('.'));
        let d = match e {
            Expr::Var(_) => b.der(&e),
            Expr::Ref(_) if port_marker => b.der(&e),
            Expr::Num { .. } => Expr::num(0.0),
            other => {
                let h = b.unknown(helper, DimSpec::fixed(*dim));
                b.equation(
                    h.clone(),
                    other,
                    "the expression under der(...), as an unknown",
                );
                b.der(&h)
            }
        };
        derivatives.push(d);
    }
    for eq in &u.equations {
        let lhs = map(b, u, &eq.lhs, &vars, &throughs, &derivatives);
        let rhs = map(b, u, &eq.rhs, &vars, &throughs, &derivatives);
        b.equation(lhs, rhs, eq.text);
    }
    for (k, value) in &u.starts {
        // A start read from an optional parameter the instance left out does not apply.
        let mut given = true;
        value.visit_names(&mut |n| {
            if let Expr::Name(s) = n {
                if let Some(Symbol::Param(p)) = u.symbol(s) {
                    given &= b.has_param(u.params[p]);
                }
            }
        });
        if !given {
            continue;
        }
        let value = map(b, u, value, &vars, &throughs, &derivatives);
        b.initial(vars[*k].clone(), value);
    }
    for ev in &u.events {
        let condition = map(b, u, &ev.condition, &vars, &throughs, &derivatives);
        let resets = ev
            .resets
            .iter()
            .filter_map(|(target, value)| {
                let target = match *target {
                    Symbol::Variable(k) => vars[k].clone(),
                    Symbol::Across(k) => b.across(u.ports[k].name),
                    _ => return None,
                };
                Some((target, map(b, u, value, &vars, &throughs, &derivatives)))
            })
            .collect();
        b.events.push(ResetEvent {
            condition,
            direction: ev.direction,
            resets,
            why: ev.text,
        });
    }
}

/// The expression with the definition's names replaced by the instance's unknowns, ports and
/// parameter values; dotted references to other parts stay references.
fn map(
    b: &Builder,
    u: &UserKind,
    e: &Expr,
    vars: &[Expr],
    throughs: &[Expr],
    derivatives: &[Expr],
) -> Expr {
    let name_of = |e: &Expr| match e {
        Expr::Name(n) | Expr::Ref(n) => Some(n.as_str().to_string()),
        _ => None,
    };
    e.substitute(&mut |x| {
        let n = name_of(x)?;
        let Some(symbol) = u.symbol(&n) else {
            // A part's variable (`r.i` in a subsystem's equations; validation let only those
            // through): the part is named after this instance.
            return matches!(x, Expr::Ref(_))
                .then(|| Expr::reference(format!("{}.{n}", b.instance.name)));
        };
        Some(match symbol {
            Symbol::Param(k) => b.param(u.params[k]),
            Symbol::Variable(k) => vars[k].clone(),
            Symbol::Across(k) => b.across(u.ports[k].name),
            Symbol::Through(k) => throughs[k].clone(),
            Symbol::Time => Expr::Time,
            Symbol::Constant(v) => Expr::num(v),
            Symbol::Derivative(k) => derivatives.get(k).cloned().unwrap_or(Expr::num(0.0)),
        })
    })
}

/// `cubic_spring s1: k = 1 kN/m, k3 = 0` style text.
pub fn describe(inst: &Instance) -> String {
    let params: Vec<String> = inst
        .kind
        .params
        .iter()
        .filter(|p| inst.has(p.name))
        .map(|p| show(inst, p.name))
        .collect();
    let origin = match inst.kind.user {
        Some(u) if u.shipped => "shipped definition",
        _ => "user-defined",
    };
    if params.is_empty() {
        format!("{} ({origin})", inst.kind.type_name)
    } else {
        format!("{} ({origin}): {}", inst.kind.type_name, params.join(", "))
    }
}

//! Analysis: a validated model compiled once ([`Prepared`]) and the runs made with it.
//!
//! Contract: [`prepare`] assembles the equations and reduces them; its errors are model
//! mistakes in the network's terms. A prepared model answers "what is `cutter.v`" as an
//! expression of the solver's unknowns ([`Prepared::expr_of`]) and computes the start point:
//! the start values components ask for are given to the states they name, every other state
//! starts at zero (the model at rest), and a start value that no state can carry is a warning,
//! never silently dropped. [`transient`] runs IDA. This module does not print.

pub mod audit;
pub mod compare;
pub mod compiled;
mod eigen;
pub mod hybrid;
pub mod linear;
mod measures;
pub mod montecarlo;
pub mod settle;
pub mod shooting;
pub mod statespace;
pub mod study;
pub mod transient;

use crate::diagnostics::{Code, Diagnostic};
use crate::equations;
use crate::equations::symbolic::{self as sym, Wrt};
use crate::equations::tape::Slot;
use crate::expr::Expr;
use crate::structure::{self, Reduced};
use crate::validate::Checked;

pub struct Prepared {
    pub model: Checked,
    pub reduced: Reduced,
    /// How many variables and equations assembly made: the reduction only appends to the DAE
    /// (and marks which variables it differentiated), so the assembled equations are the first
    /// ones of `reduced.dae`, and no second copy is kept (at 10^5 masses it was 450 MB).
    pub assembled_variables: usize,
    pub assembled_equations: usize,
}

pub fn prepare(m: Checked) -> Result<Prepared, Vec<Diagnostic>> {
    prepare_timed(m, &mut Vec::new())
}

/// [`prepare`], adding the time of each stage to `timings`.
pub fn prepare_timed(
    m: Checked,
    timings: &mut Vec<(&'static str, std::time::Duration)>,
) -> Result<Prepared, Vec<Diagnostic>> {
    let clock = std::time::Instant::now();
    let assembled = equations::assemble(&m).map_err(|e| {
        vec![Diagnostic::error(
            Code::StructurallySingular,
            format!("the equations could not be assembled: {e}"),
        )
        .help("this is a bondsim bug when the model passes `bondsim check`; please report it")]
    })?;
    timings.push(("equations (assembly)", clock.elapsed()));
    let clock = std::time::Instant::now();
    let (assembled_variables, assembled_equations) =
        (assembled.variables.len(), assembled.equations.len());
    let mut passes = Vec::new();
    let reduced = structure::reduce_timed(assembled, &m, &mut passes)?;
    timings.push((
        "structure (aliases, Pantelides, dummies, BLT, Jacobian pattern)",
        clock.elapsed(),
    ));
    timings.extend(passes);
    check_resets(&reduced, &m)?;
    Ok(Prepared {
        model: m,
        reduced,
        assembled_variables,
        assembled_equations,
    })
}

/// Every variable an event resets must be a state of the reduced system: anything else is
/// recomputed from the states right after the event, so the reset would be lost.
fn check_resets(r: &Reduced, m: &Checked) -> Result<(), Vec<Diagnostic>> {
    let mut errors = Vec::new();
    for ev in &r.dae.events {
        for &(k, _) in &ev.resets {
            let state = match (r.alias.get(k), r.slots.get(k)) {
                (Some(None), Some(Slot::Y(i))) => r.differential.get(*i).copied().unwrap_or(false),
                _ => false,
            };
            if !state {
                let c = &m.components[ev.comp];
                errors.push(
                    Diagnostic::error(
                        Code::BadDefinition,
                        format!(
                            "`{}` ({}): the event `{}` resets `{}`, which after index reduction is not a state: it follows from the other unknowns, so a reset would be lost",
                            c.name,
                            c.kind.type_name,
                            ev.why.split_once(": ").map(|x| x.1).unwrap_or(ev.why),
                            r.dae.variables[k].name
                        ),
                    )
                    .at_loc(&c.name_loc)
                    .help("reset a state (a velocity of a mass, a position that der() integrates): `bondsim equations --reduced` lists the states"),
                );
            }
        }
    }
    if errors.is_empty() {
        Ok(())
    } else {
        Err(errors)
    }
}

/// A start point: states set, everything else to be made consistent.
pub struct StartPoint {
    pub y: Vec<f64>,
    pub yp: Vec<f64>,
    pub warnings: Vec<Diagnostic>,
}

impl Prepared {
    /// The display unit of an output (`supply.power` -> `W`); None when it names no
    /// component's variable.
    pub fn output_unit(&self, output: &str) -> Option<String> {
        let (comp, var) =
            crate::validate::split_ref(output, |n| self.model.component(n).is_some())?;
        let dim = self
            .model
            .component(comp)
            .and_then(|(_, c)| c.variable_dim(var));
        Some(crate::output::unit_of(dim))
    }
    /// The unit a top-level parameter's SI values are labelled with ("" for an unknown name or
    /// a dimensionless one). A frequency is `Hz` when the model writes it in Hz: 1/s is both Hz
    /// and rad/s, and the model's own unit says which it means (`f_drive` = 100 is 100 Hz,
    /// not 100 rad/s); any other value in its dimension's SI unit, as [`output_unit`] does.
    ///
    /// [`output_unit`]: Prepared::output_unit
    pub fn parameter_unit(&self, name: &str) -> String {
        let Some(p) = self.model.parameters.iter().find(|x| x.name == name) else {
            return String::new();
        };
        let dim = p.dim.known();
        let written = crate::output::written_unit(&p.text);
        if dim == Some(crate::units::Dim::FREQUENCY) && written.is_some_and(|w| w.0 == "Hz") {
            return "Hz".into();
        }
        dim.map(|d| crate::output::unit_of(Some(d)))
            .unwrap_or_default()
    }
    /// `comp.var` as an expression over the reduced system's variables.
    pub fn expr_of(&self, dotted: &str) -> Result<Expr, String> {
        let (comp, var) = crate::validate::split_ref(dotted, |n| self.model.component(n).is_some())
            .ok_or_else(|| format!("`{dotted}` is not of the form component.variable"))?;
        let (ci, c) = self
            .model
            .component(comp)
            .ok_or_else(|| format!("no component `{comp}`"))?;
        let e = self.reduced.dae.observable(ci, var).ok_or_else(|| {
            if crate::components::position_of(c.kind).is_some_and(|p| p.name == var) {
                return format!(
                    "`{dotted}` is a position, an unknown only when the model reads it: add it to an analysis's `outputs` (or a measure) so that it is integrated"
                );
            }
            let names: Vec<&str> = c.kind.variables.iter().map(|v| v.name).collect();
            format!(
                "`{comp}` ({}) has no variable `{var}`; it has {}",
                c.kind.type_name,
                names.join(", ")
            )
        })?;
        Ok(self.reduced.substitute_aliases(e))
    }

    /// An expression over `comp.var` references (a measure) as an expression of the reduced
    /// system's variables.
    pub fn resolve(&self, e: &Expr) -> Result<Expr, String> {
        let mut err = None;
        let out = e.substitute(&mut |n| match n {
            Expr::Ref(r) => match self.expr_of(r) {
                Ok(x) => Some(x),
                Err(m) => {
                    err = Some(m);
                    None
                }
            },
            _ => None,
        });
        match err {
            Some(m) => Err(m),
            None => Ok(sym::simplify(&out)),
        }
    }

    /// The state values the components ask for, zero for the others.
    pub fn start_point(&self) -> StartPoint {
        let r = &self.reduced;
        let n = r.y_vars.len();
        let mut y = vec![0.0; n];
        let yp = vec![0.0; n];
        let mut set = vec![false; n];
        let mut warnings = Vec::new();
        // Absolute temperatures start near the room's, not at 0 K, where laws such as a
        // diode's thermal voltage k*T/q divide by zero. Only a first guess: the start point is
        // made consistent from it, and states with start values are set below.
        for (i, &k) in r.y_vars.iter().enumerate() {
            if r.dae.variables[k].dim == Some(crate::units::Dim::TEMPERATURE) {
                y[i] = ROOM_TEMPERATURE;
            }
        }
        for ini in &self.reduced.dae.initial {
            let e = r.substitute_aliases(&ini.expr);
            let states: Vec<(usize, usize)> = sym::vars_of(&e)
                .into_iter()
                .filter_map(|k| match r.slots.get(k) {
                    Some(Slot::Y(i)) if r.differential[*i] => Some((k, *i)),
                    _ => None,
                })
                .collect();
            let comp = &self.model.components[ini.comp];
            let target = states
                .iter()
                .find(|(_, i)| !set[*i])
                .or(states.first())
                .copied();
            let Some((var, i)) = target else {
                let shown = self.reduced.dae.show(&ini.expr);
                warnings.push(
                    Diagnostic::warning(
                        Code::InitialValueIgnored,
                        format!(
                            "the start value {shown} = {} of `{}` cannot be honoured: after index reduction it is not a state, it follows from the constraints it is tied by",
                            crate::expr::format_number(ini.value),
                            comp.name
                        ),
                    )
                    .at_loc(start_value_loc(comp))
                    .help("remove the start value, or give it to a state the constraint drives (run `bondsim equations --reduced` to see the states)"),
                );
                continue;
            };
            if set[i] {
                warnings.push(
                    Diagnostic::warning(
                        Code::InitialValueIgnored,
                        format!(
                            "`{}` sets the start of {} again; the later value wins",
                            comp.name, r.dae.variables[var].name
                        ),
                    )
                    .at_loc(&comp.name_loc),
                );
            }
            // Newton on the one state, the others as they stand.
            let d = sym::diff(&e, Wrt::Var(var));
            for _ in 0..50 {
                let eval = |ex: &Expr, y: &[f64]| {
                    ex.eval(&mut |leaf| match leaf {
                        Expr::Var(k) => Some(match r.slots.get(*k) {
                            Some(Slot::Y(j)) => y[*j],
                            Some(Slot::Const(c)) => *c,
                            _ => 0.0,
                        }),
                        Expr::Time => Some(0.0),
                        _ => None,
                    })
                };
                let (Some(f), Some(df)) = (eval(&e, &y), eval(&d, &y)) else {
                    break;
                };
                let f = f - ini.value;
                if f == 0.0 || df == 0.0 || !df.is_finite() {
                    break;
                }
                let step = f / df;
                y[i] -= step;
                if step.abs() <= 1e-15 * (1.0 + y[i].abs()) {
                    break;
                }
            }
            set[i] = true;
        }
        StartPoint { y, yp, warnings }
    }
}

/// The first guess for an absolute temperature without a start value, K.
pub const ROOM_TEMPERATURE: f64 = 293.15;

/// Where a component's start value is written: its first given `*0` parameter (`v0`, `x0`,
/// `angle0`), else its name.
fn start_value_loc(c: &crate::validate::Component) -> &crate::diagnostics::Location {
    c.params
        .iter()
        .filter(|p| !p.defaulted && p.name.ends_with('0'))
        .find_map(|p| p.loc.as_ref())
        .unwrap_or(&c.name_loc)
}

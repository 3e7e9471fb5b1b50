//! What linearizing did to each component's non-smooth law: a stick-slip friction stuck or
//! sliding, a tanh-smoothed friction as a damper, every abs/sign/step/min/max on its branch.
//!
//! Contract: every value is the linearization's own, the modes set as [`compiled_at`] sets
//! them; the notes describe, they change nothing.
//!
//! [`compiled_at`]: super::compiled_at

use super::OperatingPoint;
use crate::analysis::Prepared;
use crate::equations::tape::{Slot, Tape};

/// What the linearization did to one component's non-smooth law, with the value it used.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Note {
    pub component: String,
    pub note: String,
}

/// Values of expressions over the DAE's variables at the point, with every non-smooth
/// function on the branch the linearization takes: the modes set as [`compiled_at`] sets them
/// (each from the sign of its argument, a zero argument leaving the function as written, and
/// each friction's stick-slip mode from the point).
///
/// [`compiled_at`]: super::compiled_at
fn eval_as_linearized(
    p: &Prepared,
    op: &OperatingPoint,
    exprs: &[crate::expr::Expr],
) -> Result<Vec<f64>, String> {
    let r = &p.reduced;
    let slot_of = |j: usize| r.slots.get(j).copied().unwrap_or(Slot::Const(f64::NAN));
    let exprs: Vec<_> = exprs.iter().map(|e| r.substitute_aliases(e)).collect();
    let mut table = crate::equations::tape::ModeTable::default();
    let mut tape = Tape::compile_locked(&exprs, &slot_of, &mut table)?;
    let mut args = vec![0.0; table.arguments.len()];
    Tape::compile(&table.arguments, &slot_of)?.eval(op.t, &op.y, &op.yp, &mut args);
    table.hybrid.resize(args.len(), None);
    let modes: Vec<f64> = args
        .iter()
        .zip(&table.hybrid)
        .map(|(&x, h)| match h {
            Some(k) => op.hybrid.get(*k).copied().unwrap_or(1.0),
            None => crate::expr::Func::Sign.apply(x, 0.0),
        })
        .collect();
    let mut out = vec![0.0; exprs.len()];
    tape.eval_in_modes(op.t, &op.y, &op.yp, &modes, &mut out);
    Ok(out)
}

/// Every call of a non-smooth function (abs, sign, step, min, max) of unknowns in `e`, outside
/// `noEvent`, and whether `e` reads a friction's mode or a tanh.
fn kinks(e: &crate::expr::Expr, out: &mut Vec<crate::expr::Expr>, tanh: &mut bool) {
    use crate::expr::{Expr, Func};
    match e {
        Expr::Neg(a) => kinks(a, out, tanh),
        Expr::Bin(_, ab) => {
            let [a, b] = &**ab;
            kinks(a, out, tanh);
            kinks(b, out, tanh);
        }
        Expr::Shared(s) => kinks(s, out, tanh),
        Expr::Call(Func::NoEvent, _) => {}
        Expr::Call(f, args) => {
            let of_unknowns = args
                .iter()
                .any(|a| !crate::equations::symbolic::vars_of(a).is_empty());
            if of_unknowns
                && matches!(
                    f,
                    Func::Abs | Func::Sign | Func::Step | Func::Min | Func::Max
                )
                && !out.contains(e)
            {
                out.push(e.clone());
            }
            *tanh |= *f == Func::Tanh && of_unknowns;
            args.iter().for_each(|a| kinks(a, out, tanh));
        }
        _ => {}
    }
}

/// The incremental slope d(force)/d(velocity) of a component's law `R(force, velocity) = 0`
/// at the point, as linearized: -(dR/dv) / (dR/df), over the first variable of each whose
/// coefficient in it is positive.
fn slope(
    p: &Prepared,
    op: &OperatingPoint,
    residual: &crate::expr::Expr,
    force: &crate::expr::Expr,
    velocity: &crate::expr::Expr,
) -> Option<(f64, String)> {
    use crate::equations::symbolic::{diff, vars_of, Wrt};
    let first_positive = |e: &crate::expr::Expr| -> Option<(usize, f64)> {
        vars_of(e).into_iter().find_map(|k| {
            let g = eval_as_linearized(p, op, &[diff(e, Wrt::Var(k))]).ok()?[0];
            (g > 0.0).then_some((k, g))
        })
    };
    let (kf, gf) = first_positive(force)?;
    let (kv, gv) = first_positive(velocity)?;
    let d = eval_as_linearized(
        p,
        op,
        &[diff(residual, Wrt::Var(kf)), diff(residual, Wrt::Var(kv))],
    )
    .ok()?;
    let value = -(d[1] / gv) / (d[0] / gf);
    let vars = &p.reduced.dae.variables;
    let unit = match (vars[kf].dim, vars[kv].dim) {
        (Some(f), Some(v)) => crate::output::unit_of(Some(f.div(v))),
        _ => String::new(),
    };
    value.is_finite().then_some((value, unit))
}

/// Per component, what the linearization made of its non-smooth or nonlinear-by-branch law:
/// a stick-slip friction stuck (a rigid lock) or sliding (its Coulomb force constant, so a
/// damper of its viscous and Stribeck slope), a smooth friction as the damper of its tanh's
/// slope (Fc/v_th at rest), and every abs/sign/step/min/max (a table is a sum of them) on the
/// branch the point is on, at the slope of that branch; the kink itself (argument exactly 0)
/// evaluates as written, so `abs` and `sign` there contribute slope 0: switched off.
pub fn linearization_notes(p: &Prepared, op: &OperatingPoint) -> Result<Vec<Note>, String> {
    use crate::equations::symbolic::sub;
    use crate::expr::{Expr, Func};
    let dae = &p.reduced.dae;
    let mut notes = Vec::new();
    let fmt = |v: f64, unit: &str| crate::output::format_sig(v, unit, 4);
    // Each component's own equations, gathered in one pass (a pass per component was
    // quadratic: minutes at 10^4 masses).
    let mut own_equations: Vec<Vec<&crate::equations::Equation>> =
        vec![Vec::new(); p.model.components.len()];
    for e in &dae.equations[..p.assembled_equations.min(dae.equations.len())] {
        if let crate::equations::EqOrigin::Component { comp, .. } = e.origin {
            if let Some(list) = own_equations.get_mut(comp) {
                list.push(e);
            }
        }
    }
    for (ci, c) in p.model.components.iter().enumerate() {
        let equations = &own_equations[ci];
        let mut reported_friction = false;
        for (k, h) in dae.hybrid.iter().enumerate().filter(|(_, h)| h.comp == ci) {
            reported_friction = true;
            let mode = op.hybrid.get(k).copied().unwrap_or(1.0);
            let values = eval_as_linearized(
                p,
                op,
                &[h.velocity.clone(), h.force.clone(), h.limit.clone()],
            )?;
            let (fu, vu) = (dim_unit(dae, &h.force), dim_unit(dae, &h.velocity));
            if mode == 0.0 {
                notes.push(Note {
                    component: c.name.clone(),
                    note: format!(
                        "stick-slip friction stuck at the point (holding {} of at most {}): linearized as a rigid lock, no relative motion",
                        fmt(values[1], &fu),
                        fmt(values[2], &fu)
                    ),
                });
                continue;
            }
            let own = equations.iter().find(|e| {
                let mut found = false;
                visit_calls(&e.lhs, &mut |f, a| {
                    found |= f == Func::Mode
                        && a.first().and_then(crate::equations::symbolic::as_num) == Some(k as f64)
                });
                found
            });
            let damper = own
                .and_then(|e| {
                    slope(
                        p,
                        op,
                        &sub(e.lhs.clone(), e.rhs.clone()),
                        &h.force,
                        &h.velocity,
                    )
                })
                .map(|(s, u)| format!("a damper d(force)/d(velocity) = {}", fmt(s, &u)))
                .unwrap_or_else(|| "its viscous part alone".into());
            notes.push(Note {
                component: c.name.clone(),
                note: format!(
                    "stick-slip friction sliding {} at {}: its Coulomb force is constant there, linearized as {damper} (the viscous and Stribeck parts)",
                    if mode > 0.0 { "forward" } else { "backward" },
                    fmt(values[0], &vu)
                ),
            });
        }
        let mut kinked = Vec::new();
        for e in equations {
            let mut tanh = false;
            kinks(&e.lhs, &mut kinked, &mut tanh);
            kinks(&e.rhs, &mut kinked, &mut tanh);
            let smooth_friction = tanh
                && !reported_friction
                && matches!(c.param("law").map(|x| &x.value), Some(crate::validate::PValue::Const(v)) if *v == 1.0);
            if smooth_friction {
                let argument = crate::equations::symbolic::vars_of(
                    &tanh_argument(&e.rhs).unwrap_or(Expr::num(0.0)),
                );
                // The component's relative velocity: its variable read by the tanh.
                let velocity = c
                    .kind
                    .variables
                    .iter()
                    .filter_map(|v| dae.observable(ci, v.name))
                    .find(|o| {
                        let vars = crate::equations::symbolic::vars_of(o);
                        !vars.is_empty() && vars.iter().all(|k| argument.contains(k))
                    })
                    .cloned()
                    .unwrap_or(Expr::num(0.0));
                if let Some((s, u)) =
                    slope(p, op, &sub(e.lhs.clone(), e.rhs.clone()), &e.lhs, &velocity)
                {
                    notes.push(Note {
                        component: c.name.clone(),
                        note: format!(
                            "Coulomb friction smoothed by tanh, linearized as a damper d(force)/d(velocity) = {} (Fc/v_th at rest, plus any viscous part)",
                            fmt(s, &u)
                        ),
                    });
                }
            }
        }
        const SHOWN: usize = 3;
        let total = kinked.len();
        let mut lines = Vec::new();
        for kink in kinked.iter().take(SHOWN) {
            let Expr::Call(f, args) = kink else { continue };
            let arg = match (f, args.get(1)) {
                (Func::Min | Func::Max, Some(b)) => sub(args[0].clone(), b.clone()),
                _ => args[0].clone(),
            };
            let x = eval_as_linearized(p, op, std::slice::from_ref(&arg))?[0];
            let shown = dae.show_short(kink);
            let branch = match (f, x.partial_cmp(&0.0)) {
                (_, None) => "its argument is not a number at the point".to_string(),
                (Func::Abs, Some(std::cmp::Ordering::Equal)) => {
                    "at its kink (argument 0): evaluated as written, slope 0, switched off".into()
                }
                (Func::Abs, Some(o)) => format!(
                    "on its {} branch, slope {}",
                    if o.is_gt() { "+" } else { "-" },
                    if o.is_gt() { "+1" } else { "-1" }
                ),
                (Func::Sign | Func::Step, _) => format!(
                    "a constant {} (argument {})",
                    Func::apply(*f, x, 0.0),
                    crate::output::format_sig(x, "", 4)
                ),
                (Func::Min, Some(o)) => format!(
                    "on its {} branch",
                    if o.is_gt() { "second" } else { "first" }
                ),
                (Func::Max, Some(o)) => format!(
                    "on its {} branch",
                    if o.is_lt() { "second" } else { "first" }
                ),
                _ => continue,
            };
            lines.push(format!("{shown} {branch}"));
        }
        if total > 0 {
            let more = if total > SHOWN {
                format!("; and {} more (a table or piecewise law: taken at the slope of the segment the point is on)", total - SHOWN)
            } else {
                String::new()
            };
            notes.push(Note {
                component: c.name.clone(),
                note: format!("{}{more}", lines.join("; ")),
            });
        }
    }
    Ok(notes)
}

fn dim_unit(dae: &crate::equations::Dae, e: &crate::expr::Expr) -> String {
    crate::equations::symbolic::vars_of(e)
        .first()
        .and_then(|&k| dae.variables.get(k))
        .map(|v| crate::output::unit_of(v.dim))
        .unwrap_or_default()
}

fn visit_calls(e: &crate::expr::Expr, f: &mut impl FnMut(crate::expr::Func, &[crate::expr::Expr])) {
    use crate::expr::Expr;
    match e {
        Expr::Neg(a) => visit_calls(a, f),
        Expr::Bin(_, ab) => {
            let [a, b] = &**ab;
            visit_calls(a, f);
            visit_calls(b, f);
        }
        Expr::Shared(s) => visit_calls(s, f),
        Expr::Call(func, args) => {
            f(*func, args);
            args.iter().for_each(|a| visit_calls(a, f));
        }
        _ => {}
    }
}

/// The argument of the first tanh in `e` (a smooth friction's v/v_th).
fn tanh_argument(e: &crate::expr::Expr) -> Option<crate::expr::Expr> {
    let mut found = None;
    visit_calls(e, &mut |f, args| {
        if f == crate::expr::Func::Tanh && found.is_none() {
            found = args.first().cloned();
        }
    });
    found
}

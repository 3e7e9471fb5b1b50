//! The linearized model as a state-space system `x' = A x + B u`, `y = C x + D u`, and its
//! step and impulse responses.
//!
//! Contract: the states are the reduced DAE's (`bondsim equations --reduced` lists them), the
//! algebraic unknowns eliminated through the dense Jacobian blocks (`linear::Reduction`: the
//! system must be index 1 there, as IDA needs it). An input is a source's value, perturbing
//! the source's own equation (as `linear::frequency_response` does); an output is a
//! `comp.var`, or, when none is asked for, each state itself (C = I, D = 0). Time responses
//! are exact discretisations (the matrix exponential of `[[A, B], [0, 0]] h`, by scaling and
//! squaring of its Taylor series), so a stiff model costs no more than a soft one and the
//! samples carry no integration error. Dense: at most `linear::DENSE_LIMIT` unknowns. This
//! module does not print.

use super::linear::{gradient, reduction, OperatingPoint};
use super::Prepared;
use crate::equations::tape::Slot;
use crate::equations::EqOrigin;
use faer::linalg::solvers::Solve;

/// A named signal and its unit.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Signal {
    pub name: String,
    pub unit: String,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct StateSpace {
    /// The operating point's time [s].
    pub t: f64,
    pub states: Vec<Signal>,
    pub inputs: Vec<Signal>,
    pub outputs: Vec<Signal>,
    /// Row-major, states x states.
    #[serde(rename = "A")]
    pub a: Vec<Vec<f64>>,
    #[serde(rename = "B")]
    pub b: Vec<Vec<f64>>,
    #[serde(rename = "C")]
    pub c: Vec<Vec<f64>>,
    #[serde(rename = "D")]
    pub d: Vec<Vec<f64>>,
    /// How many algebraic unknowns were eliminated.
    pub eliminated: usize,
}

/// The row of the source's own equation `value(source) = u`, and the input as a signal.
pub fn source_row(p: &Prepared, source: &str) -> Result<(usize, Signal), String> {
    let (ci, c) = p
        .model
        .component(source)
        .ok_or_else(|| format!("no component `{source}`"))?;
    if !c.kind.is_source() {
        let sources: Vec<String> = p
            .model
            .components
            .iter()
            .filter(|c| c.kind.is_source())
            .map(|c| format!("`{}`", c.name))
            .collect();
        return Err(format!(
            "`{source}` ({}) is not a source; the model's sources are {}",
            c.kind.type_name,
            if sources.is_empty() {
                "none".into()
            } else {
                sources.join(", ")
            }
        ));
    }
    let r = &p.reduced;
    let row = r
        .equations
        .iter()
        .position(|&e| matches!(r.dae.equations[e].origin, EqOrigin::Component { comp, .. } if comp == ci))
        .ok_or_else(|| format!("`{source}`'s equation was eliminated; it cannot be driven"))?;
    // An across source imposes its across value (variables[0]), a through source its through
    // value (variables[1]).
    let var = c
        .kind
        .variables
        .get(if c.kind.is_across_source() { 0 } else { 1 })
        .map(|v| v.name)
        .unwrap_or("");
    Ok((
        row,
        Signal {
            name: format!("{source}.{var}"),
            unit: crate::output::unit_of(c.variable_dim(var)),
        },
    ))
}

/// The unit of `comp.var`, or "" when unknown.
pub fn unit_of_output(p: &Prepared, output: &str) -> String {
    let dim = crate::validate::split_ref(output, |n| p.model.component(n).is_some()).and_then(
        |(comp, var)| {
            p.model
                .component(comp)
                .and_then(|(_, c)| c.variable_dim(var))
        },
    );
    crate::output::unit_of(dim)
}

/// The state-space matrices at the point, from the sources `inputs` to `outputs` (the states
/// themselves when empty).
pub fn state_space(
    p: &Prepared,
    op: &OperatingPoint,
    inputs: &[String],
    outputs: &[String],
) -> Result<StateSpace, String> {
    let r = &p.reduced;
    let mut rows = Vec::new();
    let mut input_signals = Vec::new();
    for s in inputs {
        let (row, sig) = source_row(p, s)?;
        rows.push(row);
        input_signals.push(sig);
    }
    let red = reduction(p, op)?;
    let (n, ns, nu) = (red.n, red.states.len(), rows.len());
    // [dx'; da] = M^-1 e_row per unit input: the source's residual moves by -du.
    let mut per_input =
        faer::Mat::<f64>::from_fn(n, nu, |i, k| if i == rows[k] { 1.0 } else { 0.0 });
    if nu > 0 {
        red.lu.solve_in_place(&mut per_input);
    }
    let state_of = |i: usize| red.states.binary_search(&i).ok();
    let states: Vec<Signal> = red
        .states
        .iter()
        .map(|&i| {
            let v = &r.dae.variables[r.y_vars[i]];
            Signal {
                name: v.name.clone(),
                unit: crate::output::unit_of(v.dim),
            }
        })
        .collect();
    let a: Vec<Vec<f64>> = red
        .states
        .iter()
        .map(|&i| (0..ns).map(|k| red.per_state[(i, k)]).collect())
        .collect();
    let b: Vec<Vec<f64>> = red
        .states
        .iter()
        .map(|&i| (0..nu).map(|k| per_input[(i, k)]).collect())
        .collect();
    let (mut c, mut d, mut output_signals) = (Vec::new(), Vec::new(), Vec::new());
    if outputs.is_empty() {
        for (k, s) in states.iter().enumerate() {
            c.push((0..ns).map(|j| if j == k { 1.0 } else { 0.0 }).collect());
            d.push(vec![0.0; nu]);
            output_signals.push(s.clone());
        }
    }
    for o in outputs {
        let e = p.expr_of(o)?;
        let (mut row_c, mut row_d) = (vec![0.0; ns], vec![0.0; nu]);
        for (slot, g) in gradient(p, op, &e)? {
            let i = match slot {
                Slot::Y(i) => match state_of(i) {
                    Some(k) => {
                        row_c[k] += g;
                        continue;
                    }
                    None => i,
                },
                Slot::Yp(i) if state_of(i).is_some() => i,
                Slot::Yp(_) => {
                    return Err(format!(
                        "`{o}` reads the derivative of an algebraic unknown, which a state-space model has no place for"
                    ))
                }
                Slot::Const(_) => continue,
            };
            // An algebraic unknown's value, or a state's derivative: from the reduction.
            for (k, x) in row_c.iter_mut().enumerate() {
                *x += g * red.per_state[(i, k)];
            }
            for (k, x) in row_d.iter_mut().enumerate() {
                *x += g * per_input[(i, k)];
            }
        }
        c.push(row_c);
        d.push(row_d);
        output_signals.push(Signal {
            name: o.clone(),
            unit: unit_of_output(p, o),
        });
    }
    Ok(StateSpace {
        t: op.t,
        states,
        inputs: input_signals,
        outputs: output_signals,
        a,
        b,
        c,
        d,
        eliminated: n - ns,
    })
}

/// A unit step of the input (from rest) or a unit impulse (the states start at B).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Excitation {
    Step,
    Impulse,
}

/// Samples of every output at `times`.
pub struct TimeResponse {
    pub times: Vec<f64>,
    /// Per output, one value per time.
    pub values: Vec<Vec<f64>>,
}

/// The eigenvalues of A.
fn eigenvalues(a: &[Vec<f64>]) -> Vec<faer::c64> {
    let ns = a.len();
    if ns == 0 {
        return Vec::new();
    }
    let m = faer::Mat::<f64>::from_fn(ns, ns, |i, j| a[i][j]);
    match std::panic::catch_unwind(|| m.eigenvalues()) {
        Ok(Ok(v)) => v,
        _ => Vec::new(),
    }
}

/// A time span that shows the slowest mode: 5 time constants of the slowest decaying mode
/// (at most 50 periods of a lightly damped one), 10 periods of an undamped one, 5 e-foldings
/// of a growing one; modes at 0 (a free body) set nothing. 1 s when nothing sets it. Also the
/// samples: about 25 a period of the fastest mode, from 1000 to 20000.
pub fn default_span(ss: &StateSpace) -> (f64, usize) {
    let lambdas = eigenvalues(&ss.a);
    let biggest = lambdas.iter().map(|l| l.norm()).fold(0.0, f64::max);
    let mut until: f64 = 0.0;
    for l in &lambdas {
        let mag = l.norm();
        if !(mag > 1e-9 * biggest && mag > 0.0) {
            continue;
        }
        let period = 2.0 * std::f64::consts::PI / mag;
        let span = if l.re < -1e-9 * mag {
            (5.0 / -l.re).min(50.0 * period)
        } else if l.re > 1e-9 * mag {
            5.0 / l.re
        } else {
            10.0 * period
        };
        until = until.max(span);
    }
    if !(until.is_finite() && until > 0.0) {
        until = 1.0;
    }
    let samples = (until * biggest * 4.0).ceil();
    let samples = if samples.is_finite() {
        (samples as usize).clamp(1000, 20_000)
    } else {
        20_000
    };
    (until, samples)
}

/// The response of every output to a unit step or impulse of input `input`, from rest, at
/// `samples` + 1 times evenly from 0 to `until`. An impulse's D part (a Dirac in the output)
/// is left out: the samples are C x.
pub fn time_response(
    ss: &StateSpace,
    input: usize,
    excitation: Excitation,
    until: f64,
    samples: usize,
) -> Result<TimeResponse, String> {
    if input >= ss.inputs.len() {
        return Err("no such input".into());
    }
    if !(until.is_finite() && until > 0.0) || samples == 0 {
        return Err("the response needs a positive --until and samples".into());
    }
    let ns = ss.states.len();
    let h = until / samples as f64;
    // exp([[A, B], [0, 0]] h) = [[Phi, Gamma], [0, 1]]: x_{k+1} = Phi x_k + Gamma u exactly.
    let aug = faer::Mat::<f64>::from_fn(ns + 1, ns + 1, |i, j| match (i < ns, j < ns) {
        (true, true) => ss.a[i][j] * h,
        (true, false) => ss.b[i][input] * h,
        _ => 0.0,
    });
    let e = expm(&aug);
    let phi = e.submatrix(0, 0, ns, ns).to_owned();
    let gamma: Vec<f64> = (0..ns).map(|i| e[(i, ns)]).collect();
    let mut x = match excitation {
        Excitation::Step => vec![0.0; ns],
        Excitation::Impulse => (0..ns).map(|i| ss.b[i][input]).collect(),
    };
    let u = if excitation == Excitation::Step {
        1.0
    } else {
        0.0
    };
    let mut times = Vec::with_capacity(samples + 1);
    let mut values = vec![Vec::with_capacity(samples + 1); ss.outputs.len()];
    for k in 0..=samples {
        times.push(k as f64 * h);
        for (o, out) in values.iter_mut().enumerate() {
            let y: f64 = (0..ns).map(|i| ss.c[o][i] * x[i]).sum::<f64>() + ss.d[o][input] * u;
            out.push(y);
        }
        let next: Vec<f64> = (0..ns)
            .map(|i| (0..ns).map(|j| phi[(i, j)] * x[j]).sum::<f64>() + gamma[i] * u)
            .collect();
        x = next;
    }
    if values.iter().flatten().any(|v| !v.is_finite()) {
        return Err("the response grows beyond floating point: the linearized model is unstable; shorten --until".into());
    }
    Ok(TimeResponse { times, values })
}

/// The matrix exponential by scaling and squaring: the matrix scaled by 2^-s to a 1-norm of
/// at most 1/2, its Taylor series to 20 terms (error below 1e-25 of the scaled norm), squared
/// s times.
pub fn expm(m: &faer::Mat<f64>) -> faer::Mat<f64> {
    let n = m.nrows();
    let norm = (0..n)
        .map(|j| (0..n).map(|i| m[(i, j)].abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let mut s = 0i32;
    while norm / 2f64.powi(s) > 0.5 && s < 1000 {
        s += 1;
    }
    let scale = 2f64.powi(-s);
    let a = faer::Mat::<f64>::from_fn(n, n, |i, j| m[(i, j)] * scale);
    let mut sum = faer::Mat::<f64>::identity(n, n);
    let mut term = faer::Mat::<f64>::identity(n, n);
    for k in 1..=20 {
        term = &term * &a * (1.0 / k as f64);
        sum += &term;
    }
    for _ in 0..s {
        sum = &sum * &sum;
    }
    sum
}

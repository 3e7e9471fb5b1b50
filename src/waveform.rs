//! Source waveforms: constant, step, ramp, staircase, sine, piecewise-linear table.
//!
//! Contract: each waveform is declared once in [`WAVEFORMS`] (its fields and what each field's
//! dimension is), and [`build`] turns checked numeric field values into an expression of time
//! plus the breakpoints where the waveform or its slope jumps, so that the solver can stop there
//! instead of smearing the jump. Values come in SI units, already checked by `validate`.

use crate::expr::{BinOp, Expr, Func};
use thin_vec::thin_vec;

/// What a waveform field measures: the source's own quantity, a time, a frequency, an angle, or
/// a count.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FieldKind {
    Value,
    Time,
    Frequency,
    Angle,
    Count,
}

#[derive(Clone, Copy, Debug)]
pub struct FieldDef {
    pub name: &'static str,
    pub kind: FieldKind,
    /// None: required.
    pub default: Option<f64>,
    pub doc: &'static str,
}

pub struct WaveformDef {
    pub name: &'static str,
    pub doc: &'static str,
    pub fields: &'static [FieldDef],
    /// Takes a `points` table of [time, value] pairs.
    pub takes_points: bool,
}

const fn f(
    name: &'static str,
    kind: FieldKind,
    default: Option<f64>,
    doc: &'static str,
) -> FieldDef {
    FieldDef {
        name,
        kind,
        default,
        doc,
    }
}

pub static WAVEFORMS: &[WaveformDef] = &[
    WaveformDef { name: "constant", doc: "value", fields: &[f("value", FieldKind::Value, None, "the value")], takes_points: false },
    WaveformDef {
        name: "step",
        doc: "initial before `at`, final from `at` on",
        fields: &[
            f("initial", FieldKind::Value, Some(0.0), "value before the step"),
            f("final", FieldKind::Value, None, "value after the step"),
            f("at", FieldKind::Time, Some(0.0), "time of the step"),
        ],
        takes_points: false,
    },
    WaveformDef {
        name: "ramp",
        doc: "from `from` at `start` linearly to `to` at `stop`, constant outside",
        fields: &[
            f("from", FieldKind::Value, Some(0.0), "value up to `start`"),
            f("to", FieldKind::Value, None, "value from `stop` on"),
            f("start", FieldKind::Time, Some(0.0), "start of the ramp"),
            f("stop", FieldKind::Time, None, "end of the ramp"),
        ],
        takes_points: false,
    },
    WaveformDef {
        name: "staircase",
        doc: "a quantized ramp (the seed's appendix B.3): `from`, then `from + by`, ... every `every`, `steps` levels in all",
        fields: &[
            f("from", FieldKind::Value, None, "first level"),
            f("by", FieldKind::Value, None, "rise per step"),
            f("every", FieldKind::Time, None, "duration of each level"),
            f("steps", FieldKind::Count, None, "number of levels (the last is held)"),
            f("start", FieldKind::Time, Some(0.0), "time the first level starts"),
        ],
        takes_points: false,
    },
    WaveformDef {
        name: "sine",
        doc: "offset + amplitude*sin(2*pi*frequency*t + phase)",
        fields: &[
            f("amplitude", FieldKind::Value, None, "amplitude"),
            f("frequency", FieldKind::Frequency, None, "frequency [Hz]"),
            f("offset", FieldKind::Value, Some(0.0), "mean value"),
            f("phase", FieldKind::Angle, Some(0.0), "phase at t = 0 [rad]"),
        ],
        takes_points: false,
    },
    WaveformDef {
        name: "pwl",
        doc: "piecewise-linear through `points` [[t0, y0], [t1, y1], ...], held constant before the first and after the last",
        fields: &[],
        takes_points: true,
    },
];

pub const NAMES: &[&str] = &["constant", "step", "ramp", "staircase", "sine", "pwl"];

pub fn lookup(name: &str) -> Option<&'static WaveformDef> {
    WAVEFORMS.iter().find(|w| w.name == name)
}

/// A waveform as an expression of `t` and its breakpoints (sorted, unique).
#[derive(Clone, Debug, PartialEq)]
pub struct Built {
    pub expr: Expr,
    pub breakpoints: Vec<f64>,
}

fn num(v: f64) -> Expr {
    Expr::num(v)
}
fn bin(op: BinOp, a: Expr, b: Expr) -> Expr {
    Expr::bin(op, a, b)
}

/// What a constant of [`piecewise_linear`] measures: an abscissa, an ordinate, or a slope.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TableConstant {
    X,
    Y,
    Slope,
}

/// Linear interpolation of `x` through `points` [(x0, y0), ...], held at y0 before x0 and at the
/// last y after the last x (Modelica's LinearSegments with HoldLastPoint). Two points at the
/// same x are a jump, which takes the second value from that x on; the x must not decrease, and
/// no three points share one. `number(value, role)` makes the constants, so that a caller can
/// give them units. Written as y0 + sum of slope changes times max(x - x_k, 0) and of jumps times
/// step(x - x_k): the derivative is the segment's slope, and each kink is a kink of max or step.
pub fn piecewise_linear(
    x: Expr,
    points: &[(f64, f64)],
    number: &dyn Fn(f64, TableConstant) -> Expr,
) -> Result<Expr, String> {
    let Some(&(_, y0)) = points.first() else {
        return Err("a table needs at least one point".into());
    };
    if points.iter().any(|p| !p.0.is_finite() || !p.1.is_finite()) {
        return Err("every point of a table must be a finite number".into());
    }
    if points.windows(2).any(|w| w[1].0 < w[0].0) {
        return Err("the abscissae of a table must not decrease".into());
    }
    if points.windows(3).any(|w| w[0].0 == w[2].0) {
        return Err("at most two points of a table may share an abscissa (a jump)".into());
    }
    let since = |xk: f64| bin(BinOp::Sub, x.clone(), number(xk, TableConstant::X));
    let mut e = number(y0, TableConstant::Y);
    let mut prev_slope = 0.0;
    for (k, &(xk, yk)) in points.iter().enumerate() {
        let slope = match points.get(k + 1) {
            Some(&(xn, yn)) if xn == xk => {
                if yn != yk {
                    let jump = bin(
                        BinOp::Mul,
                        number(yn - yk, TableConstant::Y),
                        Expr::Call(Func::Step, thin_vec![since(xk)]),
                    );
                    e = bin(BinOp::Add, e, jump);
                }
                continue;
            }
            Some(&(xn, yn)) => (yn - yk) / (xn - xk),
            None => 0.0,
        };
        let change = slope - prev_slope;
        if change != 0.0 {
            let ramp = Expr::Call(
                Func::Max,
                thin_vec![since(xk), number(0.0, TableConstant::X)],
            );
            e = bin(
                BinOp::Add,
                e,
                bin(BinOp::Mul, number(change, TableConstant::Slope), ramp),
            );
        }
        prev_slope = slope;
    }
    Ok(e)
}

/// Where an expression of time alone has a kink or a jump: the roots of the arguments of its
/// `abs`, `sign`, `step`, `min` and `max` (outside `noEvent`) that are piecewise linear in `t`
/// (a step at `t - 5 s`, a ramp `min(max((t - a)/b, 0), 1)`, a `table(t, ...)`). Sorted and
/// unique. The solver stops and restarts there as at a waveform's breakpoints, instead of
/// stepping across the jump. Kinks of other functions of time (`sin(t) > 0`) are not found.
pub fn time_kinks(e: &Expr) -> Vec<f64> {
    let mut out = kinks_within(e);
    out.retain(|t| t.is_finite());
    out.sort_by(f64::total_cmp);
    out.dedup();
    out
}

fn only_time(e: &Expr) -> bool {
    match e {
        Expr::Num { .. } | Expr::Time => true,
        Expr::Neg(a) => only_time(a),
        Expr::Bin(_, ab) => only_time(&ab[0]) && only_time(&ab[1]),
        Expr::Call(_, args) => args.iter().all(only_time),
        Expr::Shared(s) => only_time(s),
        _ => false,
    }
}

fn at_time(e: &Expr, t: f64) -> Option<f64> {
    e.eval(&mut |leaf| matches!(leaf, Expr::Time).then_some(t))
}

/// The kinks inside `e`, found bottom-up: a kink's argument is linear between the kinks of its
/// own arguments, so each of those pieces has at most one root, found from two samples.
fn kinks_within(e: &Expr) -> Vec<f64> {
    match e {
        Expr::Call(Func::NoEvent, _) => Vec::new(),
        Expr::Call(f, args) => {
            let mut inner: Vec<f64> = args.iter().flat_map(kinks_within).collect();
            let kink = matches!(
                f,
                Func::Abs | Func::Sign | Func::Step | Func::Min | Func::Max
            );
            if kink && args.iter().all(only_time) {
                let decider = match (f, args.get(1)) {
                    (Func::Min | Func::Max, Some(b)) => bin(BinOp::Sub, args[0].clone(), b.clone()),
                    _ => args[0].clone(),
                };
                let mut edges = inner.clone();
                edges.retain(|t| t.is_finite());
                edges.sort_by(f64::total_cmp);
                edges.dedup();
                inner.extend(roots_between(&decider, &edges));
            }
            inner
        }
        Expr::Neg(a) => kinks_within(a),
        Expr::Bin(_, ab) => {
            let mut v = kinks_within(&ab[0]);
            v.extend(kinks_within(&ab[1]));
            v
        }
        Expr::Shared(s) => kinks_within(s),
        _ => Vec::new(),
    }
}

/// The roots of `g`, linear on each piece between `edges` (sorted), one per piece at most.
fn roots_between(g: &Expr, edges: &[f64]) -> Vec<f64> {
    let mut pieces: Vec<(f64, f64)> = Vec::new();
    let scale = |t: f64| t.abs().max(1.0);
    match (edges.first(), edges.last()) {
        (Some(&lo), Some(&hi)) => {
            pieces.push((lo - scale(lo), lo));
            pieces.extend(edges.windows(2).map(|w| (w[0], w[1])));
            pieces.push((hi, hi + scale(hi)));
        }
        _ => pieces.push((0.0, 1.0)),
    }
    let unbounded_low = edges.first().copied();
    let unbounded_high = edges.last().copied();
    let mut out = Vec::new();
    for (k, &(l, u)) in pieces.iter().enumerate() {
        if u <= l {
            continue;
        }
        let (a, b) = (l + (u - l) / 3.0, l + 2.0 * (u - l) / 3.0);
        let (Some(ga), Some(gb)) = (at_time(g, a), at_time(g, b)) else {
            continue;
        };
        if ga == gb || !ga.is_finite() || !gb.is_finite() {
            continue;
        }
        let slope = (gb - ga) / (b - a);
        let mut root = a - ga / slope;
        // Polish the last bits: the two samples' line loses a few ulps.
        for _ in 0..3 {
            match at_time(g, root) {
                Some(v) if v != 0.0 && v.is_finite() => root -= v / slope,
                _ => break,
            }
        }
        // The end pieces reach to infinity on their outer side; every piece holds its root on
        // the side of each edge it has.
        let first = k == 0 && unbounded_low.is_some();
        let last = k == pieces.len() - 1 && unbounded_high.is_some();
        let within_low = edges.is_empty() || first || root >= l;
        let within_high = edges.is_empty() || last || root <= u;
        if !(within_low && within_high) {
            continue;
        }
        // Linear indeed: the function vanishes there (not a curve extrapolated).
        match at_time(g, root) {
            Some(v) if v.abs() <= 1e-9 * (ga.abs() + gb.abs()) => out.push(root),
            _ => {}
        }
    }
    out
}

/// Builds the waveform; `field` gives each field's SI value (defaults already applied). Returns
/// an error text for inconsistent values (a ramp that ends before it starts).
pub fn build(
    def: &WaveformDef,
    field: &dyn Fn(&str) -> f64,
    points: &[(f64, f64)],
) -> Result<Built, String> {
    let t = Expr::Time;
    let since = |t0: f64| bin(BinOp::Sub, Expr::Time, num(t0));
    let (expr, mut breakpoints) = match def.name {
        "constant" => (num(field("value")), vec![]),
        "step" => {
            let (a, b, at) = (field("initial"), field("final"), field("at"));
            (
                bin(
                    BinOp::Add,
                    num(a),
                    bin(
                        BinOp::Mul,
                        num(b - a),
                        Expr::Call(Func::Step, thin_vec![since(at)]),
                    ),
                ),
                vec![at],
            )
        }
        "ramp" => {
            let (a, b, t0, t1) = (field("from"), field("to"), field("start"), field("stop"));
            if t1 <= t0 {
                return Err(format!(
                    "the ramp's `stop` ({t1} s) must come after its `start` ({t0} s)"
                ));
            }
            let frac = bin(BinOp::Div, since(t0), num(t1 - t0));
            let clamped = Expr::Call(
                Func::Min,
                thin_vec![Expr::Call(Func::Max, thin_vec![frac, num(0.0)]), num(1.0)],
            );
            (
                bin(BinOp::Add, num(a), bin(BinOp::Mul, num(b - a), clamped)),
                vec![t0, t1],
            )
        }
        "staircase" => {
            let (a, by, every, steps, t0) = (
                field("from"),
                field("by"),
                field("every"),
                field("steps"),
                field("start"),
            );
            if every <= 0.0 {
                return Err("the staircase's `every` must be a positive time".into());
            }
            if steps < 1.0 || steps.fract() != 0.0 || steps > 1e6 {
                return Err(format!(
                    "the staircase's `steps` must be a whole number from 1 to 1e6, not {steps}"
                ));
            }
            let level = Expr::Call(
                Func::Floor,
                thin_vec![bin(BinOp::Div, since(t0), num(every))],
            );
            let clamped = Expr::Call(
                Func::Min,
                thin_vec![
                    Expr::Call(Func::Max, thin_vec![level, num(0.0)]),
                    num(steps - 1.0),
                ],
            );
            let bps = (1..steps as usize).map(|k| t0 + k as f64 * every).collect();
            (
                bin(BinOp::Add, num(a), bin(BinOp::Mul, num(by), clamped)),
                bps,
            )
        }
        "sine" => {
            let (amp, freq, off, ph) = (
                field("amplitude"),
                field("frequency"),
                field("offset"),
                field("phase"),
            );
            let arg = bin(
                BinOp::Add,
                bin(BinOp::Mul, num(2.0 * std::f64::consts::PI * freq), t),
                num(ph),
            );
            (
                bin(
                    BinOp::Add,
                    num(off),
                    bin(BinOp::Mul, num(amp), Expr::Call(Func::Sin, thin_vec![arg])),
                ),
                vec![],
            )
        }
        "pwl" => {
            let e = piecewise_linear(Expr::Time, points, &|v, _| num(v))?;
            (e, points.iter().map(|p| p.0).collect())
        }
        other => return Err(format!("unknown waveform `{other}`")),
    };
    breakpoints.sort_by(f64::total_cmp);
    breakpoints.dedup();
    Ok(Built { expr, breakpoints })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(b: &Built, t: f64) -> f64 {
        b.expr
            .eval(&mut |e| matches!(e, Expr::Time).then_some(t))
            .unwrap()
    }

    #[test]
    fn staircase_holds_its_last_level() {
        let def = lookup("staircase").unwrap();
        let vals = |n: &str| match n {
            "from" => 4.3,
            "by" => 0.05,
            "every" => 1.0,
            "steps" => 4.0,
            _ => 0.0,
        };
        let b = build(def, &vals, &[]).unwrap();
        assert!((at(&b, 0.5) - 4.3).abs() < 1e-12);
        assert!((at(&b, 1.0) - 4.35).abs() < 1e-12);
        assert!((at(&b, 3.5) - 4.45).abs() < 1e-12);
        assert!((at(&b, 10.0) - 4.45).abs() < 1e-12);
        assert_eq!(b.breakpoints, vec![1.0, 2.0, 3.0]);
    }

    #[test]
    fn pwl_interpolates_and_holds() {
        let def = lookup("pwl").unwrap();
        let b = build(def, &|_| 0.0, &[(1.0, 0.0), (2.0, 10.0), (4.0, 0.0)]).unwrap();
        for (t, y) in [(0.0, 0.0), (1.5, 5.0), (2.0, 10.0), (3.0, 5.0), (9.0, 0.0)] {
            assert!((at(&b, t) - y).abs() < 1e-12, "t = {t}");
        }
        // Two points at one time are a jump, taken at that time.
        let b = build(def, &|_| 0.0, &[(1.0, 0.0), (1.0, 1.0), (2.0, 3.0)]).unwrap();
        for (t, y) in [(0.5, 0.0), (0.999, 0.0), (1.0, 1.0), (1.5, 2.0), (5.0, 3.0)] {
            assert!((at(&b, t) - y).abs() < 1e-12, "t = {t}");
        }
        assert!(build(def, &|_| 0.0, &[(1.0, 0.0), (1.0, 1.0), (1.0, 2.0)]).is_err());
        assert!(build(def, &|_| 0.0, &[(2.0, 0.0), (1.0, 1.0)]).is_err());
    }

    #[test]
    fn kinks_of_time_are_found_where_their_arguments_vanish() {
        let e = |text: &str| {
            crate::expr::parse(text).unwrap().substitute(&mut |n| {
                matches!(n, Expr::Name(s) if s.as_str() == "t").then_some(Expr::Time)
            })
        };
        assert_eq!(time_kinks(&e("step(t - 1.5)")), vec![1.5]);
        assert_eq!(
            time_kinks(&e("100*min(max((t - 0.2)/0.8, 0), 1)")),
            vec![0.2, 1.0]
        );
        assert_eq!(time_kinks(&e("abs(2*t + 4)")), vec![-2.0]);
        assert_eq!(
            time_kinks(&e(
                "table(t, [[0 s, 0], [5 s, 0], [5 s, 5.6], [10.8 s, 5.6], [10.8 s, 1]])"
            )),
            vec![5.0, 10.8]
        );
        assert!(time_kinks(&e("sin(t)*step(sin(t))")).is_empty());
        assert!(time_kinks(&e("noEvent(step(t - 1))")).is_empty());
    }

    #[test]
    fn step_and_ramp() {
        let b = build(
            lookup("step").unwrap(),
            &|n| {
                if n == "final" {
                    2.0
                } else if n == "at" {
                    1.0
                } else {
                    0.0
                }
            },
            &[],
        )
        .unwrap();
        assert_eq!((at(&b, 0.99), at(&b, 1.0)), (0.0, 2.0));
        let r = build(
            lookup("ramp").unwrap(),
            &|n| match n {
                "to" => 1.0,
                "stop" => 2.0,
                _ => 0.0,
            },
            &[],
        )
        .unwrap();
        assert!((at(&r, 1.0) - 0.5).abs() < 1e-12 && at(&r, 3.0) == 1.0 && at(&r, -1.0) == 0.0);
    }
}

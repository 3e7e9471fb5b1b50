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
            if points.is_empty() {
                return Err("a pwl waveform needs at least one point in `points`".into());
            }
            if points.windows(2).any(|w| w[1].0 <= w[0].0) {
                return Err("the times in `points` must increase strictly".into());
            }
            // y(t) = y0 + sum_k (s_k - s_{k-1}) * max(t - t_k, 0), slopes 0 before and after.
            let mut e = num(points[0].1);
            let mut prev_slope = 0.0;
            for (k, &(tk, _)) in points.iter().enumerate() {
                let slope = match points.get(k + 1) {
                    Some(&(tn, yn)) => (yn - points[k].1) / (tn - tk),
                    None => 0.0,
                };
                let change = slope - prev_slope;
                if change != 0.0 {
                    e = bin(
                        BinOp::Add,
                        e,
                        bin(
                            BinOp::Mul,
                            num(change),
                            Expr::Call(Func::Max, thin_vec![since(tk), num(0.0)]),
                        ),
                    );
                }
                prev_slope = slope;
            }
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
        assert!(build(def, &|_| 0.0, &[(1.0, 0.0), (1.0, 1.0)]).is_err());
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

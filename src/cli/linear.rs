//! `bondsim modes MODEL` and `bondsim response MODEL --input SOURCE --output comp.var`: linear
//! analysis about the model's start point (a thin call into `analysis::linear` and
//! `analysis::statespace`): modes with their damping, Q and energy-normalised shapes (every
//! mode of a small model; of a large one the lowest, or those nearest `--near`, the header
//! says which and how, and a mode line shows its 12 most energetic components); Bode and
//! Nyquist plots, step and impulse responses, each saying what the linearization did to the
//! model's non-smooth laws.

use bondsim::analysis::linear::{self, Normalisation};
use bondsim::analysis::statespace::{self, Excitation};
use bondsim::output::format_sig;
use bondsim::output::plot::{bode_plot, line_plot, nyquist_plot, BodeCurve, Series};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct ModesArgs {
    /// The model file.
    model: PathBuf,
    #[arg(long)]
    variant: Option<String>,
    /// Override a top-level parameter: `--set m="5 g"`. Repeatable.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    sets: Vec<String>,
    /// Print the modes as JSON.
    #[arg(long)]
    json: bool,
    /// Linearize where this transient analysis ends (its periodic steady state when it has
    /// one) instead of at the start point.
    #[arg(long, value_name = "ANALYSIS")]
    about: Option<String>,
    /// How many modes, those nearest the shift (an oscillating pair counts once). Default:
    /// every mode below 500 unknowns (dense), the lowest 20 above (sparse shift-invert).
    #[arg(long, value_name = "K")]
    count: Option<usize>,
    /// The shift [Hz]: the modes nearest this frequency instead of the lowest.
    #[arg(long, value_name = "FREQ")]
    near: Option<f64>,
}

#[derive(clap::Args)]
pub struct ResponseArgs {
    /// The model file.
    model: PathBuf,
    /// The source whose value is the input (a component name: `source`, `push`).
    #[arg(long)]
    input: String,
    /// An output, `component.variable`. Repeatable: the curves are overlaid.
    #[arg(long, required = true)]
    output: Vec<String>,
    /// Lowest frequency [Hz].
    #[arg(long, default_value_t = 1.0)]
    from: f64,
    /// Highest frequency [Hz].
    #[arg(long, default_value_t = 1000.0)]
    to: f64,
    /// Number of frequencies, spaced logarithmically.
    #[arg(long, default_value_t = 200)]
    points: usize,
    /// A variant of the model (`base`: the model as written). Repeatable: one curve each.
    #[arg(long)]
    variant: Vec<String>,
    #[arg(long = "set", value_name = "NAME=VALUE")]
    sets: Vec<String>,
    /// Write the Bode plot: magnitude (dB) above unwrapped phase (deg), one SVG file.
    #[arg(long)]
    svg: Option<PathBuf>,
    /// Write the Nyquist plot (Re against Im, arrows the way frequency rises) as SVG.
    #[arg(long)]
    nyquist: Option<PathBuf>,
    /// Write the linearized model's response to a unit step of the input as SVG.
    #[arg(long)]
    step: Option<PathBuf>,
    /// Write the linearized model's response to a unit impulse of the input as SVG.
    #[arg(long)]
    impulse: Option<PathBuf>,
    /// The step and impulse responses' span [s] (default: from the slowest mode).
    #[arg(long, value_name = "SECONDS")]
    until: Option<f64>,
    #[arg(long)]
    json: bool,
}

/// `base` is the model as written.
pub fn variant_of(name: &str) -> Option<&str> {
    (name != "base").then_some(name)
}

fn print_notes(notes: &[linear::Note]) -> Result<(), ExitCode> {
    if notes.is_empty() {
        return Ok(());
    }
    let mut text = String::from("\nlinearized:\n");
    for n in notes {
        text.push_str(&format!("  `{}`: {}\n", n.component, n.note));
    }
    super::out::write(super::out::Stream::Out, &text)
}

/// The most amplitudes a mode prints (the largest in energy); `--json` has them all.
const PRINTED_AMPLITUDES: usize = 12;

pub fn modes(args: ModesArgs) -> ExitCode {
    if args.count == Some(0) {
        errln!("error: --count must be at least 1");
        return ExitCode::from(2);
    }
    if let Some(f) = args.near {
        if !(f.is_finite() && f >= 0.0) {
            errln!("error: --near is a frequency in Hz, 0 or more (got {f})");
            return ExitCode::from(2);
        }
    }
    let request = linear::ModesRequest {
        count: args.count,
        near_hz: args.near.unwrap_or(0.0),
        solver: None,
    };
    let p = match super::compile_model(&args.model, args.variant.as_deref(), &args.sets) {
        Ok(p) => p,
        Err(c) => return c,
    };
    let point = match &args.about {
        Some(name) => linear::end_point(&p, name),
        None => linear::start_point(&p),
    };
    let result = point.and_then(|op| {
        let m = linear::modes_with(&p, &op, &request)?;
        let notes = linear::linearization_notes(&p, &op)?;
        Ok((op.t, m, notes))
    });
    let (t, set, notes) = match result {
        Ok(m) => m,
        Err(e) => {
            errln!("error: {e}");
            return ExitCode::from(1);
        }
    };
    if args.json {
        out_json!(&serde_json::json!({
            "model": p.model.name,
            "t": t,
            "solver": set.solver,
            "states": set.states,
            "complete": set.complete,
            "near_hz": request.near_hz,
            "modes": set.modes,
            "linearization": notes,
        }));
        return ExitCode::SUCCESS;
    }
    let about = match &args.about {
        Some(name) => format!("the end of `{name}`, t = {}", format_sig(t, "s", 6)),
        None => "the start point".to_string(),
    };
    if set.complete {
        outln!(
            "{}: modes about {about} ({} states)",
            p.model.name,
            set.states
        );
    } else {
        let k = set.modes.len();
        let which = match args.near {
            Some(f) if f > 0.0 => format!("{k} modes nearest {}", format_sig(f, "Hz", 6)),
            _ => format!("{k} lowest modes"),
        };
        let how = match set.solver {
            linear::ModeSolver::Sparse => "sparse shift-invert",
            linear::ModeSolver::Dense => "dense",
        };
        outln!(
            "{}: the {which} about {about}, of {} states ({how}; `--count K` for more, `--near FREQ` for others)",
            p.model.name,
            set.states
        );
    }
    let modes = &set.modes;
    outln!(
        "\n{:>14} {:>14} {:>10} {:>9}  {:<}",
        "natural",
        "damped",
        "zeta",
        "Q",
        "shape (largest first)"
    );
    for m in modes {
        let shape: Vec<String> = m
            .shape
            .iter()
            .take(4)
            .map(|(n, mag, ph)| format!("{n} {:.3}@{}deg", mag, degrees(ph.to_degrees())))
            .collect();
        let kind = if m.re.abs() + m.im.abs() <= 1e-9 {
            format!("{:>14} {:>14} {:>10} {:>9}", "0 (free)", "-", "-", "-")
        } else if m.im > 0.0 {
            let q = match m.quality_factor {
                Some(q) => format!("{q:.4}"),
                None => "inf".into(),
            };
            format!(
                "{:>14} {:>14} {:>10.5} {:>9}",
                format_sig(m.natural_hz, "Hz", 6),
                format_sig(m.damped_hz, "Hz", 6),
                m.damping_ratio,
                q
            )
        } else {
            format!(
                "{:>14} {:>14} {:>10} {:>9}",
                format!("tau {}", format_sig(-1.0 / m.re, "s", 4)),
                "-",
                "real",
                "-"
            )
        };
        outln!("{kind}  {}", shape.join(", "));
        if !m.amplitudes.is_empty() {
            let scaled = match m.normalised {
                Normalisation::KineticEnergy => "peak kinetic energy 1/2 sum C v^2 = 1 J",
                Normalisation::PotentialEnergy => "peak potential energy 1/2 sum L i^2 = 1 J",
                Normalisation::Largest => "largest amplitude 1",
            };
            // The components holding the most energy in the mode, in the model's order.
            let mut shown: Vec<usize> = (0..m.amplitudes.len()).collect();
            if shown.len() > PRINTED_AMPLITUDES {
                shown.sort_by(|&x, &y| m.amplitudes[y].energy.total_cmp(&m.amplitudes[x].energy));
                shown.truncate(PRINTED_AMPLITUDES);
                shown.sort_unstable();
            }
            let mut parts: Vec<String> = shown
                .iter()
                .map(|&k| &m.amplitudes[k])
                .map(|a| {
                    format!(
                        "{}.{} {} @{}deg",
                        a.component,
                        a.variable,
                        format_sig(a.magnitude, &a.unit, 4),
                        degrees(a.phase_deg)
                    )
                })
                .collect();
            if shown.len() < m.amplitudes.len() {
                parts.push(format!(
                    "and {} more (`--json` has every one)",
                    m.amplitudes.len() - shown.len()
                ));
            }
            outln!("{:>16}({scaled}): {}", "", parts.join(", "));
        }
    }
    if let Err(c) = print_notes(&notes) {
        return c;
    }
    ExitCode::SUCCESS
}

/// A phase to the degree in (-180, 180]: rounding noise shows neither as -0 nor as -180.
fn degrees(d: f64) -> String {
    let r = d.round();
    let r = r - 360.0 * (r / 360.0).round();
    let r = if r <= -180.0 { r + 360.0 } else { r };
    format!("{}", if r == 0.0 { 0.0 } else { r })
}

/// Phases in degrees without jumps of 360: each point within 180 of the one before.
pub fn unwrap_degrees(phases: &[f64]) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::with_capacity(phases.len());
    for &ph in phases {
        let next = match out.last() {
            Some(&prev) if ph.is_finite() && prev.is_finite() => {
                ph - 360.0 * ((ph - prev) / 360.0).round()
            }
            _ => ph,
        };
        out.push(next);
    }
    out
}

/// `(m/s)/N`: an output unit over an input unit, bracketed when compound; `1` when they cancel.
fn ratio_unit(output: &str, input: &str) -> String {
    let wrap = |u: &str| {
        if u.contains(['/', '*', ' ']) {
            format!("({u})")
        } else {
            u.to_string()
        }
    };
    match (output.is_empty(), input.is_empty()) {
        _ if output == input => "1".into(),
        (true, true) => "1".into(),
        (false, true) => output.to_string(),
        (true, false) => format!("1/{}", wrap(input)),
        (false, false) => format!("{}/{}", wrap(output), wrap(input)),
    }
}

/// A sampled time response: (times, values).
type Samples = (Vec<f64>, Vec<f64>);

struct Curve {
    variant: Option<String>,
    output: String,
    unit: String,
    points: Vec<linear::ResponsePoint>,
    step: Option<Samples>,
    impulse: Option<Samples>,
}

pub fn response(args: ResponseArgs) -> ExitCode {
    if !(args.from > 0.0 && args.to > args.from && args.points >= 2 && args.points <= 100_000) {
        errln!("error: need 0 < --from < --to and 2 <= --points <= 100000");
        return ExitCode::from(2);
    }
    if args.until.is_some() && args.step.is_none() && args.impulse.is_none() {
        errln!("error: --until sets the span of --step or --impulse; give one of them");
        return ExitCode::from(2);
    }
    if let Some(u) = args.until {
        if !(u.is_finite() && u > 0.0) {
            errln!("error: --until must be a positive time in seconds, not {u}");
            return ExitCode::from(2);
        }
    }
    let hz: Vec<f64> = (0..args.points)
        .map(|k| args.from * (args.to / args.from).powf(k as f64 / (args.points - 1) as f64))
        .collect();
    let variants: Vec<Option<String>> = if args.variant.is_empty() {
        vec![None]
    } else {
        args.variant.iter().map(|v| Some(v.clone())).collect()
    };
    let mut curves: Vec<Curve> = Vec::new();
    let mut notes_by_variant = Vec::new();
    let mut input_unit = String::new();
    let mut model_name = String::new();
    let mut span: Option<(f64, usize)> = None;
    let wants_time = args.step.is_some() || args.impulse.is_some();
    for v in &variants {
        let p = match super::compile_model(
            &args.model,
            v.as_deref().and_then(variant_of),
            &args.sets,
        ) {
            Ok(p) => p,
            Err(c) => return c,
        };
        model_name = p.model.name.clone();
        let result = linear::start_point(&p).and_then(|op| {
            let (_, input) = statespace::source_row(&p, &args.input)?;
            let notes = linear::linearization_notes(&p, &op)?;
            let mut made = Vec::new();
            let ss = if wants_time {
                Some(statespace::state_space(
                    &p,
                    &op,
                    std::slice::from_ref(&args.input),
                    &args.output,
                )?)
            } else {
                None
            };
            if let Some(ss) = &ss {
                // One span for every curve: the first variant's, or --until.
                let (until, samples) = statespace::default_span(ss);
                let s = span.get_or_insert((args.until.unwrap_or(until), samples));
                s.1 = s.1.max(samples);
            }
            for (k, o) in args.output.iter().enumerate() {
                let points = linear::frequency_response(&p, &op, &args.input, o, &hz)?;
                let time = |e: Excitation| -> Result<Option<Samples>, String> {
                    match (&ss, span) {
                        (Some(ss), Some((until, samples))) => {
                            let r = statespace::time_response(ss, 0, e, until, samples)?;
                            Ok(Some((r.times, r.values[k].clone())))
                        }
                        _ => Ok(None),
                    }
                };
                made.push(Curve {
                    variant: v.clone(),
                    output: o.clone(),
                    unit: statespace::unit_of_output(&p, o),
                    points,
                    step: if args.step.is_some() {
                        time(Excitation::Step)?
                    } else {
                        None
                    },
                    impulse: if args.impulse.is_some() {
                        time(Excitation::Impulse)?
                    } else {
                        None
                    },
                });
            }
            Ok((input.unit, notes, made))
        });
        match result {
            Ok((unit, notes, made)) => {
                input_unit = unit;
                notes_by_variant.push((v.clone(), notes));
                curves.extend(made);
            }
            Err(e) => {
                errln!("error: {e}");
                return ExitCode::from(1);
            }
        }
    }
    let label = |c: &Curve| -> String {
        match (&c.variant, args.output.len() > 1) {
            (Some(v), true) => format!("{} ({v})", c.output),
            (Some(v), false) => v.clone(),
            (None, _) => c.output.clone(),
        }
    };
    let units: Vec<String> = curves.iter().map(|c| c.unit.clone()).collect();
    let same_unit = units.windows(2).all(|w| w[0] == w[1]);
    let tf_unit = if same_unit {
        ratio_unit(units.first().map(String::as_str).unwrap_or(""), &input_unit)
    } else {
        "per unit input".into()
    };
    let title_outputs = if args.output.len() == 1 {
        args.output[0].clone()
    } else {
        "outputs".into()
    };
    let title = format!("{model_name}: {title_outputs} per unit {}", args.input);
    if let Some(path) = &args.svg {
        let bode: Vec<BodeCurve> = curves
            .iter()
            .map(|c| {
                let phase =
                    unwrap_degrees(&c.points.iter().map(|q| q.phase_deg).collect::<Vec<_>>());
                BodeCurve {
                    label: label(c),
                    points: c
                        .points
                        .iter()
                        .zip(phase)
                        .map(|(q, ph)| (q.hz, 20.0 * q.magnitude.max(1e-300).log10(), ph))
                        .collect(),
                }
            })
            .collect();
        let magnitude_label = if same_unit {
            format!("magnitude [dB re 1 {tf_unit}]")
        } else {
            "magnitude [dB re 1 output unit per input unit]".into()
        };
        if let Err(e) = bode_plot(path, &title, &magnitude_label, &bode) {
            errln!("error: {e}");
            return ExitCode::from(2);
        }
    }
    if let Some(path) = &args.nyquist {
        let series: Vec<Series> = curves
            .iter()
            .map(|c| Series {
                label: label(c),
                points: c.points.iter().map(|q| (q.re, q.im)).collect(),
            })
            .collect();
        let ends: Vec<(f64, f64)> = curves.iter().map(|_| (args.from, args.to)).collect();
        let dimensionless = same_unit && tf_unit == "1";
        let axis_unit = if same_unit && !dimensionless {
            tf_unit.clone()
        } else {
            String::new()
        };
        if let Err(e) = nyquist_plot(path, &title, &axis_unit, &series, &ends, dimensionless) {
            errln!("error: {e}");
            return ExitCode::from(2);
        }
    }
    for (path, which, what) in [(&args.step, 0, "step"), (&args.impulse, 1, "impulse")] {
        let Some(path) = path else { continue };
        let series: Vec<Series> = curves
            .iter()
            .filter_map(|c| {
                let (t, y) = if which == 0 {
                    c.step.as_ref()?
                } else {
                    c.impulse.as_ref()?
                };
                Some(Series {
                    label: label(c),
                    points: t.iter().copied().zip(y.iter().copied()).collect(),
                })
            })
            .collect();
        let per = if which == 0 {
            format!("per unit step of {}", args.input)
        } else {
            format!("per unit impulse of {}", args.input)
        };
        let y_label = match (same_unit, units.first()) {
            (true, Some(u)) if !u.is_empty() && which == 0 => {
                format!("{title_outputs} [{u}] {per}")
            }
            _ => format!("{title_outputs} {per}"),
        };
        let t = format!("{model_name}: linearized {what} response");
        if let Err(e) = line_plot(path, &t, "time [s]", &y_label, &series, false) {
            errln!("error: {e}");
            return ExitCode::from(2);
        }
    }
    if args.json {
        let json_curves: Vec<serde_json::Value> = curves
            .iter()
            .map(|c| {
                let mut v = serde_json::json!({
                    "variant": c.variant.clone().unwrap_or_else(|| "base".into()),
                    "output": c.output,
                    "unit": ratio_unit(&c.unit, &input_unit),
                    "points": c.points,
                });
                for (key, r) in [("step", &c.step), ("impulse", &c.impulse)] {
                    if let Some((t, y)) = r {
                        v[key] = serde_json::json!({ "t": t, "y": y });
                    }
                }
                v
            })
            .collect();
        let notes: Vec<serde_json::Value> = notes_by_variant
            .iter()
            .map(|(v, n)| serde_json::json!({ "variant": v.clone().unwrap_or_else(|| "base".into()), "notes": n }))
            .collect();
        let mut doc = serde_json::json!({
            "model": model_name,
            "input": args.input,
            "curves": json_curves,
            "linearization": notes,
        });
        if let [only] = &curves[..] {
            doc["output"] = serde_json::json!(only.output);
            doc["points"] = serde_json::json!(only.points);
        }
        out_json!(&doc);
        return ExitCode::SUCCESS;
    }
    for c in &curves {
        let pts = &c.points;
        let peak = pts
            .iter()
            .max_by(|a, b| a.magnitude.total_cmp(&b.magnitude));
        let variant = match &c.variant {
            Some(v) => format!(" (variant {v})"),
            None => String::new(),
        };
        outln!(
            "{model_name}{variant}: response of {} to {}, {} to {} ({} points), in {}",
            c.output,
            args.input,
            format_sig(args.from, "Hz", 4),
            format_sig(args.to, "Hz", 4),
            pts.len(),
            ratio_unit(&c.unit, &input_unit)
        );
        if let Some(pk) = peak {
            outln!(
                "largest magnitude {:.6e} at {}",
                pk.magnitude,
                format_sig(pk.hz, "Hz", 6)
            );
        }
        for q in pts.iter().step_by((pts.len() / 10).max(1)) {
            outln!(
                "  {:>12}  |H| = {:.6e}  phase {:8.2} deg",
                format_sig(q.hz, "Hz", 5),
                q.magnitude,
                q.phase_deg
            );
        }
        if let Some((t, y)) = &c.step {
            let (k, peak) = y
                .iter()
                .copied()
                .enumerate()
                .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
                .unwrap_or((0, f64::NAN));
            outln!(
                "  unit step: largest {} at {}, {} at {}",
                format_sig(peak, &c.unit, 6),
                format_sig(t.get(k).copied().unwrap_or(0.0), "s", 4),
                format_sig(y.last().copied().unwrap_or(f64::NAN), &c.unit, 6),
                format_sig(t.last().copied().unwrap_or(0.0), "s", 4)
            );
        }
    }
    for (v, notes) in &notes_by_variant {
        if variants.len() > 1 && !notes.is_empty() {
            outln!("\nvariant {}:", v.as_deref().unwrap_or("base"));
        }
        if let Err(c) = print_notes(notes) {
            return c;
        }
    }
    ExitCode::SUCCESS
}

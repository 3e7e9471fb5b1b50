//! `bondsim modes MODEL` and `bondsim response MODEL --input SOURCE --output comp.var`: linear
//! analysis about the model's start point (a thin call into `analysis::linear`).

use bondsim::analysis::linear;
use bondsim::output::format_sig;
use bondsim::output::plot::{line_plot, Series};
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
}

#[derive(clap::Args)]
pub struct ResponseArgs {
    /// The model file.
    model: PathBuf,
    /// The source whose value is the input (a component name: `source`, `push`).
    #[arg(long)]
    input: String,
    /// The output, `component.variable`.
    #[arg(long)]
    output: String,
    /// Lowest frequency [Hz].
    #[arg(long, default_value_t = 1.0)]
    from: f64,
    /// Highest frequency [Hz].
    #[arg(long, default_value_t = 1000.0)]
    to: f64,
    /// Number of frequencies, spaced logarithmically.
    #[arg(long, default_value_t = 200)]
    points: usize,
    #[arg(long)]
    variant: Option<String>,
    #[arg(long = "set", value_name = "NAME=VALUE")]
    sets: Vec<String>,
    /// Write the Bode plot (magnitude and phase) as two SVG files: FILE and FILE with `-phase`.
    #[arg(long)]
    svg: Option<PathBuf>,
    #[arg(long)]
    json: bool,
}

pub fn modes(args: ModesArgs) -> ExitCode {
    let p = match super::compile_model(&args.model, args.variant.as_deref(), &args.sets) {
        Ok(p) => p,
        Err(c) => return c,
    };
    let point = match &args.about {
        Some(name) => linear::end_point(&p, name),
        None => linear::start_point(&p),
    };
    let result = point.and_then(|op| {
        let t = op.t;
        linear::modes(&p, &op).map(|m| (t, m))
    });
    let (t, modes) = match result {
        Ok(m) => m,
        Err(e) => {
            errln!("error: {e}");
            return ExitCode::from(1);
        }
    };
    if args.json {
        out_json!(&serde_json::json!({ "model": p.model.name, "t": t, "modes": modes }));
        return ExitCode::SUCCESS;
    }
    let about = match &args.about {
        Some(name) => format!("the end of `{name}`, t = {}", format_sig(t, "s", 6)),
        None => "the start point".to_string(),
    };
    outln!(
        "{}: modes about {about} ({} states)",
        p.model.name,
        p.reduced.states().count()
    );
    outln!(
        "\n{:>14} {:>14} {:>10}  {:<}",
        "natural",
        "damped",
        "damping",
        "shape (largest first)"
    );
    for m in &modes {
        let shape: Vec<String> = m
            .shape
            .iter()
            .take(4)
            .map(|(n, mag, ph)| format!("{n} {:.3}@{:.0}deg", mag, ph.to_degrees()))
            .collect();
        let kind = if m.re.abs() + m.im.abs() <= 1e-9 {
            format!("{:>14} {:>14} {:>10}", "0 (free)", "-", "-")
        } else if m.im > 0.0 {
            format!(
                "{:>14} {:>14} {:>10.5}",
                format_sig(m.natural_hz, "Hz", 6),
                format_sig(m.damped_hz, "Hz", 6),
                m.damping_ratio
            )
        } else {
            format!(
                "{:>14} {:>14} {:>10}",
                format!("tau {}", format_sig(-1.0 / m.re, "s", 4)),
                "-",
                "real"
            )
        };
        outln!("{kind}  {}", shape.join(", "));
    }
    ExitCode::SUCCESS
}

pub fn response(args: ResponseArgs) -> ExitCode {
    if !(args.from > 0.0 && args.to > args.from && args.points >= 2 && args.points <= 100_000) {
        errln!("error: need 0 < --from < --to and 2 <= --points <= 100000");
        return ExitCode::from(2);
    }
    let p = match super::compile_model(&args.model, args.variant.as_deref(), &args.sets) {
        Ok(p) => p,
        Err(c) => return c,
    };
    let hz: Vec<f64> = (0..args.points)
        .map(|k| args.from * (args.to / args.from).powf(k as f64 / (args.points - 1) as f64))
        .collect();
    let result = linear::start_point(&p)
        .and_then(|op| linear::frequency_response(&p, &op, &args.input, &args.output, &hz));
    let pts = match result {
        Ok(r) => r,
        Err(e) => {
            errln!("error: {e}");
            return ExitCode::from(1);
        }
    };
    if let Some(path) = &args.svg {
        let mag: Vec<(f64, f64)> = pts
            .iter()
            .map(|q| (q.hz.log10(), 20.0 * q.magnitude.max(1e-300).log10()))
            .collect();
        let ph: Vec<(f64, f64)> = pts.iter().map(|q| (q.hz.log10(), q.phase_deg)).collect();
        let title = format!("{}: {} per unit {}", p.model.name, args.output, args.input);
        let phase_path = path.with_file_name(format!(
            "{}-phase.svg",
            path.file_stem()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_default()
        ));
        let r = line_plot(
            path,
            &title,
            "log10(frequency / Hz)",
            "magnitude [dB]",
            &[Series {
                label: "magnitude".into(),
                points: mag,
            }],
            false,
        )
        .and_then(|_| {
            line_plot(
                &phase_path,
                &title,
                "log10(frequency / Hz)",
                "phase [deg]",
                &[Series {
                    label: "phase".into(),
                    points: ph,
                }],
                false,
            )
        });
        if let Err(e) = r {
            errln!("error: {e}");
            return ExitCode::from(2);
        }
    }
    if args.json {
        out_json!(
            &serde_json::json!({ "model": p.model.name, "input": args.input, "output": args.output, "points": pts })
        );
    } else {
        let peak = pts
            .iter()
            .max_by(|a, b| a.magnitude.total_cmp(&b.magnitude));
        outln!(
            "{}: response of {} to {}, {} to {} ({} points)",
            p.model.name,
            args.output,
            args.input,
            format_sig(args.from, "Hz", 4),
            format_sig(args.to, "Hz", 4),
            pts.len()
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
    }
    ExitCode::SUCCESS
}

//! `bondsim run MODEL.json [--analysis NAME] [--variant NAME] [--set NAME=VALUE]... [--csv FILE]
//! [--json]`: one transient run.

use bondsim::analysis::transient::{self, Outcome, Settings};
use bondsim::output::format_si;
use std::io::{IsTerminal, Write as _};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

#[derive(clap::Args)]
pub struct Args {
    /// The model file.
    model: PathBuf,
    /// Which of the model's analyses to run (default: the first).
    #[arg(long)]
    analysis: Option<String>,
    /// Build this variant of the model instead of the base.
    #[arg(long)]
    variant: Option<String>,
    /// Override a top-level parameter, with units: `--set m="5 g"`. Repeatable.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    sets: Vec<String>,
    /// Write `t` and the analysis's outputs at every step to this CSV file.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Print a machine-readable report on stdout.
    #[arg(long)]
    json: bool,
}

pub fn run(args: Args) -> ExitCode {
    let source = match super::read_model_file(&args.model) {
        Ok(s) => s,
        Err(code) => return code,
    };
    let file = args.model.display().to_string();
    let mut sets = Vec::new();
    for s in &args.sets {
        match s.split_once('=') {
            Some((name, value)) if !name.trim().is_empty() => {
                sets.push((name.trim().to_string(), value.trim().to_string()))
            }
            _ => {
                eprintln!(
                    "error: --set expects NAME=VALUE (for example --set m=\"5 g\"), not `{s}`"
                );
                return ExitCode::from(2);
            }
        }
    }
    let compiled = bondsim::compile_source(&source, args.variant.as_deref(), &sets);
    if !compiled.report.items.is_empty() {
        eprint!("{}", compiled.report.render(&file, &source));
    }
    let Some(p) = compiled.prepared else {
        return ExitCode::from(1);
    };
    let analysis = match &args.analysis {
        Some(name) => p.model.analyses.iter().find(|a| &a.name == name),
        None => p.model.analyses.first(),
    };
    let Some(analysis) = analysis else {
        let known: Vec<String> = p
            .model
            .analyses
            .iter()
            .map(|a| format!("`{}`", a.name))
            .collect();
        match &args.analysis {
            Some(name) => eprintln!(
                "error: the model has no analysis `{name}`; it has {}",
                if known.is_empty() { "none".into() } else { known.join(", ") }
            ),
            None => eprintln!(
                "error: {file} declares no analysis\n  = help: add one to `analyses`, e.g. {{ \"name\": \"run\", \"type\": \"transient\", \"stop\": \"1 s\", \"step\": \"1 ms\" }}"
            ),
        }
        return ExitCode::from(2);
    };
    let settings = Settings::of(analysis);
    let outputs: Vec<String> = analysis.outputs.iter().map(|o| o.0.clone()).collect();
    let started = Instant::now();
    let mut progress = Progress::new(settings.start, settings.stop);
    let result = transient::run(&p, &settings, &outputs, &[], &mut |t| progress.update(t));
    progress.finish();
    let wall = started.elapsed();
    let outcome = match result {
        Ok(o) => o,
        Err(e) => {
            eprintln!("error: the run could not be set up: {e}");
            return ExitCode::from(1);
        }
    };
    if let Some(path) = &args.csv {
        if let Err(e) = write_csv(path, &outcome) {
            eprintln!("error: cannot write {}: {e}", path.display());
            return ExitCode::from(2);
        }
    }
    let variant = args.variant.clone();
    if args.json {
        let report = json_report(
            &p.model.name,
            &file,
            analysis,
            &settings,
            variant.as_deref(),
            &sets,
            &outcome,
            wall,
        );
        println!(
            "{}",
            serde_json::to_string_pretty(&report).unwrap_or_default()
        );
    } else {
        let units: Vec<String> = outputs
            .iter()
            .map(|o| {
                let (comp, var) = o.split_once('.').unwrap_or((o, ""));
                let dim = p
                    .model
                    .component(comp)
                    .and_then(|(_, c)| c.variable_dim(var));
                bondsim::output::unit_of(dim)
            })
            .collect();
        let text = text_report(
            &p.model.name,
            analysis,
            &settings,
            variant.as_deref(),
            &outcome,
            &units,
            wall,
        );
        print!("{text}");
    }
    if let Some(f) = &outcome.failure {
        eprintln!(
            "error[E502]: the run of `{}` stopped early: {f}",
            analysis.name
        );
        eprintln!("  = help: look at the equation named above, tighten `rtol`/`atol`, or set `max_step` in the analysis");
        return ExitCode::from(1);
    }
    ExitCode::SUCCESS
}

fn write_csv(path: &std::path::Path, o: &Outcome) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
    write!(w, "t")?;
    for c in &o.columns {
        write!(w, ",{c}")?;
    }
    writeln!(w)?;
    for (t, row) in o.times.iter().zip(&o.rows) {
        write!(w, "{t}")?;
        for v in row {
            write!(w, ",{v}")?;
        }
        writeln!(w)?;
    }
    w.flush()
}

/// Mean, min, max and final value of each output over the samples.
fn column_summary(o: &Outcome, c: usize) -> (f64, f64, f64, f64) {
    let vals: Vec<f64> = o.rows.iter().map(|r| r[c]).collect();
    let n = vals.len().max(1) as f64;
    let mean = vals.iter().sum::<f64>() / n;
    let min = vals.iter().copied().fold(f64::INFINITY, f64::min);
    let max = vals.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (mean, min, max, vals.last().copied().unwrap_or(f64::NAN))
}

#[allow(clippy::too_many_arguments)]
fn json_report(
    model: &str,
    file: &str,
    a: &bondsim::validate::Analysis,
    s: &Settings,
    variant: Option<&str>,
    sets: &[(String, String)],
    o: &Outcome,
    wall: Duration,
) -> serde_json::Value {
    let mut outputs = serde_json::Map::new();
    for (c, name) in o.columns.iter().enumerate() {
        let (mean, min, max, last) = column_summary(o, c);
        outputs.insert(
            name.clone(),
            serde_json::json!({ "final": last, "mean": mean, "min": min, "max": max }),
        );
    }
    let set: serde_json::Map<String, serde_json::Value> = sets
        .iter()
        .map(|(k, v)| (k.clone(), v.clone().into()))
        .collect();
    serde_json::json!({
        "model": model,
        "file": file,
        "analysis": {
            "name": a.name, "type": a.kind, "start": s.start, "stop": s.stop, "step": s.step,
            "rtol": s.rtol, "atol": s.atol, "max_step": s.max_step,
            "error_test": if s.error_test_all { "all" } else { "states" },
        },
        "variant": variant,
        "set": set,
        "samples": o.times.len(),
        "mode_switches": o.mode_switches,
        "unrefined_samples": o.unrefined_samples,
        "stats": o.stats,
        "wall_time_s": wall.as_secs_f64(),
        "outputs": outputs,
        "measures": serde_json::Map::new(),
        "failure": o.failure.as_ref().map(|f| serde_json::json!({
            "message": f.to_string(), "last_good_t": f.last_good,
        })),
    })
}

fn text_report(
    model: &str,
    a: &bondsim::validate::Analysis,
    s: &Settings,
    variant: Option<&str>,
    o: &Outcome,
    units: &[String],
    wall: Duration,
) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{model}, variant {}, analysis `{}`: transient {} to {}, step {}, rtol {:e}, atol {:e}",
        variant.unwrap_or("(base)"),
        a.name,
        format_si(s.start, "s"),
        format_si(s.stop, "s"),
        format_si(s.step, "s"),
        s.rtol,
        s.atol
    );
    let st = &o.stats;
    let _ = writeln!(
        out,
        "solved in {:.1} ms: {} steps, {} residual and {} Jacobian evaluations, {} error-test and {} convergence failures",
        wall.as_secs_f64() * 1e3,
        st.steps,
        st.residual_evals,
        st.jacobian_evals,
        st.error_test_fails,
        st.nonlinear_conv_fails
    );
    if o.columns.is_empty() {
        let _ = writeln!(out, "(the analysis lists no `outputs`)");
        return out;
    }
    let w = o.columns.iter().map(|c| c.len()).max().unwrap_or(6).max(6);
    let _ = writeln!(
        out,
        "\n{:<w$}  {:>16} {:>16} {:>16} {:>16}",
        "output", "final", "mean", "min", "max"
    );
    for (c, name) in o.columns.iter().enumerate() {
        let (mean, min, max, last) = column_summary(o, c);
        let unit = units.get(c).map(String::as_str).unwrap_or("");
        let f = |v: f64| bondsim::output::format_sig(v, unit, 6);
        let _ = writeln!(
            out,
            "{name:<w$}  {:>16} {:>16} {:>16} {:>16}",
            f(last),
            f(mean),
            f(min),
            f(max)
        );
    }
    let _ = writeln!(
        out,
        "(mean, min and max over the {} samples)",
        o.times.len()
    );
    out
}

/// Progress on stderr, only once a run has taken more than a second.
struct Progress {
    start: f64,
    stop: f64,
    began: Instant,
    last: Option<Instant>,
    terminal: bool,
    shown: bool,
}

impl Progress {
    fn new(start: f64, stop: f64) -> Progress {
        Progress {
            start,
            stop,
            began: Instant::now(),
            last: None,
            terminal: std::io::stderr().is_terminal(),
            shown: false,
        }
    }
    fn update(&mut self, t: f64) {
        let now = Instant::now();
        if now.duration_since(self.began) < Duration::from_secs(1) {
            return;
        }
        let every = if self.terminal {
            Duration::from_millis(200)
        } else {
            Duration::from_secs(5)
        };
        if self.last.is_some_and(|l| now.duration_since(l) < every) {
            return;
        }
        self.last = Some(now);
        let frac = ((t - self.start) / (self.stop - self.start)).clamp(0.0, 1.0);
        let msg = format!(
            "  t = {} of {} ({:.0} %), {:.1} s elapsed",
            format_si(t, "s"),
            format_si(self.stop, "s"),
            frac * 100.0,
            now.duration_since(self.began).as_secs_f64()
        );
        if self.terminal {
            eprint!("\r{msg}   ");
        } else {
            eprintln!("{msg}");
        }
        self.shown = true;
    }
    fn finish(&mut self) {
        if self.shown && self.terminal {
            eprintln!();
        }
    }
}

//! `bondsim linearize MODEL --at t|steady --format json|matlab`: the state-space matrices of
//! the linearized model (a thin call into `analysis::statespace`), with named states, inputs
//! (every source of the model) and outputs (`--output`, or the states themselves).

use bondsim::analysis::{linear, statespace};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Clone, Copy, clap::ValueEnum)]
pub enum Format {
    Json,
    Matlab,
}

#[derive(clap::Args)]
pub struct Args {
    /// The model file.
    model: PathBuf,
    /// Where to linearize: a time in seconds (the state of a transient run there), `steady`
    /// (where the analysis ends: its periodic steady state when it has one), or `start`.
    #[arg(long, default_value = "start")]
    at: String,
    /// The transient analysis run to reach `--at` (default: the model's first transient).
    #[arg(long)]
    analysis: Option<String>,
    /// An output, `component.variable`. Repeatable; default: the states themselves (C = I).
    #[arg(long)]
    output: Vec<String>,
    #[arg(long, value_enum, default_value = "json")]
    format: Format,
    #[arg(long)]
    variant: Option<String>,
    #[arg(long = "set", value_name = "NAME=VALUE")]
    sets: Vec<String>,
}

pub fn run(args: Args) -> ExitCode {
    let at = args.at.trim();
    let time = match at {
        "start" | "steady" => None,
        t => match t.trim_end_matches('s').trim().parse::<f64>() {
            Ok(v) if v.is_finite() => Some(v),
            _ => {
                errln!("error: --at takes a time in seconds, `steady` or `start`, not `{t}`");
                return ExitCode::from(2);
            }
        },
    };
    let p = match super::compile_model(
        &args.model,
        args.variant.as_deref().and_then(super::linear::variant_of),
        &args.sets,
    ) {
        Ok(p) => p,
        Err(c) => return c,
    };
    let analysis = || -> Result<String, String> {
        if let Some(a) = &args.analysis {
            return Ok(a.clone());
        }
        p.model
            .analyses
            .iter()
            .find(|a| a.sweep.is_none() && a.target.is_none())
            .map(|a| a.name.clone())
            .ok_or_else(|| "the model has no transient analysis to run to --at; add one, or linearize at `start`".into())
    };
    let point = match (at, time) {
        ("start", _) => linear::start_point(&p),
        (_, None) => analysis().and_then(|a| linear::end_point(&p, &a)),
        (_, Some(t)) => analysis().and_then(|a| linear::time_point(&p, &a, t)),
    };
    let inputs: Vec<String> = p
        .model
        .components
        .iter()
        .filter(|c| c.kind.is_source())
        .map(|c| c.name.clone())
        .collect();
    let result = point.and_then(|op| {
        let notes = linear::linearization_notes(&p, &op)?;
        // A source whose equation the reduction removed cannot be an input: left out.
        let usable: Vec<String> = inputs
            .iter()
            .filter(|s| statespace::source_row(&p, s).is_ok())
            .cloned()
            .collect();
        Ok((
            statespace::state_space(&p, &op, &usable, &args.output)?,
            notes,
        ))
    });
    let (ss, notes) = match result {
        Ok(x) => x,
        Err(e) => {
            errln!("error: {e}");
            return ExitCode::from(1);
        }
    };
    match args.format {
        Format::Json => {
            let mut v = serde_json::to_value(&ss).unwrap_or_default();
            v["model"] = serde_json::json!(p.model.name);
            v["linearization"] = serde_json::json!(notes);
            out_json!(&v);
        }
        Format::Matlab => {
            out!("{}", matlab(&p.model.name, &ss, &notes));
        }
    }
    ExitCode::SUCCESS
}

fn matlab_matrix(m: &[Vec<f64>], cols: usize) -> String {
    if m.is_empty() || cols == 0 {
        return format!("zeros({}, {cols})", m.len());
    }
    let rows: Vec<String> = m
        .iter()
        .map(|r| {
            r.iter()
                .map(|x| format!("{x:e}"))
                .collect::<Vec<_>>()
                .join(" ")
        })
        .collect();
    format!("[{}]", rows.join("; "))
}

fn matlab_names(s: &[statespace::Signal]) -> String {
    let names: Vec<String> = s
        .iter()
        .map(|x| format!("'{}'", x.name.replace('\'', "''")))
        .collect();
    format!("{{{}}}", names.join(", "))
}

fn matlab_units(s: &[statespace::Signal]) -> String {
    let names: Vec<String> = s.iter().map(|x| format!("'{}'", x.unit)).collect();
    format!("{{{}}}", names.join(", "))
}

/// A `.m` script: A, B, C, D and the names (`ss(A, B, C, D)` takes them as they are).
fn matlab(model: &str, ss: &statespace::StateSpace, notes: &[linear::Note]) -> String {
    let (ns, nu) = (ss.states.len(), ss.inputs.len());
    let mut s = format!(
        "% {model}: linearized at t = {} s, x' = A x + B u, y = C x + D u (bondsim linearize)\n% {} algebraic unknowns eliminated; SI units\n",
        ss.t, ss.eliminated
    );
    for n in notes {
        s.push_str(&format!(
            "% linearized `{}`: {}\n",
            n.component,
            n.note.replace('\n', " ")
        ));
    }
    s.push_str(&format!("A = {};\n", matlab_matrix(&ss.a, ns)));
    s.push_str(&format!("B = {};\n", matlab_matrix(&ss.b, nu)));
    s.push_str(&format!("C = {};\n", matlab_matrix(&ss.c, ns)));
    s.push_str(&format!("D = {};\n", matlab_matrix(&ss.d, nu)));
    s.push_str(&format!("states = {};\n", matlab_names(&ss.states)));
    s.push_str(&format!("state_units = {};\n", matlab_units(&ss.states)));
    s.push_str(&format!("inputs = {};\n", matlab_names(&ss.inputs)));
    s.push_str(&format!("input_units = {};\n", matlab_units(&ss.inputs)));
    s.push_str(&format!("outputs = {};\n", matlab_names(&ss.outputs)));
    s.push_str(&format!("output_units = {};\n", matlab_units(&ss.outputs)));
    s
}

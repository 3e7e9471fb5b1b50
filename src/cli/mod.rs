//! The command line: one file per subcommand, each a thin call into the library.
//!
//! Exit codes: 0 success, 1 the model is invalid (or the run failed), 2 a usage error (bad
//! flags, a file that cannot be opened).

use clap::{Parser, Subcommand};
use std::process::ExitCode;

mod check;
mod draw;
mod equations;
mod explain;
mod generate;
mod linear;
mod run;

#[derive(Parser)]
#[command(
    name = "bondsim",
    version,
    about = "Electro-mechanical networks as analog circuits: check, compile and simulate JSON models"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Parse and validate a model; print a summary, or every problem found.
    Check(check::Args),
    /// Run one of the model's analyses (a transient) and report its outputs.
    Run(run::Args),
    /// Print the model's equations in readable form; `--reduced` shows the index reduction.
    Equations(equations::Args),
    /// Every component in three readings (mobility and impedance analogies, bond graph), with
    /// values, and the equations solved; `--markdown` for course notes.
    Explain(explain::Args),
    /// The modes of the model linearized about its start point: natural frequencies, damping
    /// ratios and shapes.
    Modes(linear::ModesArgs),
    /// The frequency response from a source to a variable, about the start point (Bode plot).
    Response(linear::ResponseArgs),
    /// Draw the model as an SVG: `--view circuit` (the mobility-analog circuit), `bondgraph`
    /// (junctions, causal strokes) or `mechanical` (masses, springs, dampers).
    Draw(draw::Args),
    /// Write a generated model for scaling studies: a mass-spring-damper chain or an RLC ladder.
    Generate(generate::Args),
    /// Print the JSON Schema of the model format, for editors.
    Schema,
    /// Print a reference page generated from the registry: `components` (docs/components.md) or
    /// `errors` (docs/errors.md).
    Docs {
        #[arg(value_enum, default_value = "components")]
        page: DocPage,
    },
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum DocPage {
    Components,
    Errors,
}

pub fn run() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    match cli.command {
        Command::Check(args) => check::run(args),
        Command::Run(args) => run::run(args),
        Command::Equations(args) => equations::run(args),
        Command::Generate(args) => generate::run(args),
        Command::Explain(args) => explain::run(args),
        Command::Draw(args) => draw::run(args),
        Command::Modes(args) => linear::modes(args),
        Command::Response(args) => linear::response(args),
        Command::Schema => {
            println!(
                "{}",
                serde_json::to_string_pretty(&bondsim::schema::schema()).unwrap_or_default()
            );
            ExitCode::SUCCESS
        }
        Command::Docs { page } => {
            print!(
                "{}",
                match page {
                    DocPage::Components => bondsim::docs::components_md(),
                    DocPage::Errors => bondsim::docs::errors_md(),
                }
            );
            ExitCode::SUCCESS
        }
    }
}

/// Reads a model file as UTF-8 text; a usage error (exit 2) when it cannot be opened.
pub fn read_model_file(path: &std::path::Path) -> Result<String, ExitCode> {
    match std::fs::read(path) {
        Ok(bytes) => match String::from_utf8(bytes) {
            Ok(s) => Ok(s),
            Err(e) => {
                let off = e.utf8_error().valid_up_to();
                eprintln!(
                    "error[E001]: {} is not a text file: the byte at offset {off} is not UTF-8",
                    path.display()
                );
                eprintln!("  = help: a model is a JSON text file (UTF-8)");
                Err(ExitCode::from(1))
            }
        },
        Err(e) => {
            eprintln!("error[E001]: cannot read {}: {e}", path.display());
            Err(ExitCode::from(2))
        }
    }
}

/// Reads, validates and compiles a model with `--variant` and `--set`; prints any diagnostics.
pub fn compile_model(
    model: &std::path::Path,
    variant: Option<&str>,
    sets: &[String],
) -> Result<bondsim::analysis::Prepared, ExitCode> {
    let source = read_model_file(model)?;
    let mut pairs = Vec::new();
    for s in sets {
        match s.split_once('=') {
            Some((n, v)) if !n.trim().is_empty() => {
                pairs.push((n.trim().to_string(), v.trim().to_string()))
            }
            _ => {
                eprintln!("error: --set expects NAME=VALUE, not `{s}`");
                return Err(ExitCode::from(2));
            }
        }
    }
    let c = bondsim::compile_source(&source, variant, &pairs);
    if !c.report.items.is_empty() {
        eprint!("{}", c.report.render(&model.display().to_string(), &source));
    }
    c.prepared.ok_or(ExitCode::from(1))
}

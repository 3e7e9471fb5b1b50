//! The command line: one file per subcommand, each a thin call into the library.
//!
//! Exit codes: 0 success, 1 the model is invalid (or the run failed), 2 a usage error (bad
//! flags, a file that cannot be opened or written), 141 standard output was closed early.
//! Everything printed goes through `out!`, `outln!`, `err!` and `errln!` (or `out::json`), which
//! escape control characters and end the command on a failed write instead of panicking.

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// `print!` to standard output through [`out::write`]; on a failed write, returns its exit code
/// from the enclosing function (which returns an `ExitCode`).
macro_rules! out {
    ($($arg:tt)*) => {
        if let Err(code) = $crate::bondsim_cli::out::write(
            $crate::bondsim_cli::out::Stream::Out,
            &format!($($arg)*),
        ) {
            return code;
        }
    };
}

/// `println!` through [`out!`].
macro_rules! outln {
    () => { out!("\n") };
    ($($arg:tt)*) => { out!("{}\n", format_args!($($arg)*)) };
}

/// `eprint!` through [`out::write`], returning like [`out!`].
macro_rules! err {
    ($($arg:tt)*) => {
        if let Err(code) = $crate::bondsim_cli::out::write(
            $crate::bondsim_cli::out::Stream::Err,
            &format!($($arg)*),
        ) {
            return code;
        }
    };
}

/// `eprintln!` through [`err!`].
macro_rules! errln {
    () => { err!("\n") };
    ($($arg:tt)*) => { err!("{}\n", format_args!($($arg)*)) };
}

/// A JSON value on standard output through [`out::json`], returning like [`out!`].
macro_rules! out_json {
    ($v:expr) => {
        if let Err(code) = $crate::bondsim_cli::out::json($v) {
            return code;
        }
    };
}

mod out;

mod check;
mod diff;
mod draw;
mod equations;
mod explain;
mod generate;
mod linear;
mod linearize;
mod merge;
mod run;
mod serve;
mod verify;

#[derive(Parser)]
#[command(
    name = "bondsim",
    version,
    about = "Electro-mechanical networks as analog circuits: check, compile and simulate JSON models"
)]
struct Cli {
    /// Threads for all of bondsim's parallel work: a sweep's points, or a large solve's vector
    /// operations (default: BONDSIM_THREADS, RAYON_NUM_THREADS, OMP_NUM_THREADS, or the cores)
    #[arg(long, global = true, value_name = "N", value_parser = clap::value_parser!(u16).range(1..))]
    threads: Option<u16>,
    #[command(subcommand)]
    command: Command,
}

/// The stack of the work thread and of the sweep workers (see `main.rs`).
pub const STACK: usize = 256 << 20;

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
    /// The state-space matrices A, B, C, D of the model linearized at a point (JSON or MATLAB).
    Linearize(linearize::Args),
    /// Compare two topologies: two files, or variants of one (`--variant no_springs`): the
    /// network, the compiled system and, with `--analysis`, every measure side by side.
    Diff(diff::Args),
    /// Join the parts of a sharded study (`run --shard I/N --out DIR`) into its whole table.
    Merge(merge::Args),
    /// Draw the model as an SVG: `--view circuit` (the mobility-analog circuit), `bondgraph`
    /// (junctions, causal strokes) or `mechanical` (masses, springs, dampers).
    Draw(draw::Args),
    /// The workbench in the browser: edit a model, see it drawn, run it and plot it, on
    /// http://127.0.0.1:PORT/ (loopback only unless `--host` says otherwise).
    Serve(serve::Args),
    /// Write a generated model for scaling studies: a mass-spring-damper chain, an RLC ladder or
    /// a gear train of angle-modulated transformers.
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
            if let Err(w) = e.print() {
                let stream = if e.use_stderr() {
                    out::Stream::Err
                } else {
                    out::Stream::Out
                };
                return out::failed(stream, &w);
            }
            return ExitCode::from(code);
        }
    };
    match bondsim::threads::configure(cli.threads.map(usize::from)) {
        Ok(budget) => {
            let _ = rayon::ThreadPoolBuilder::new()
                .num_threads(budget.threads)
                .stack_size(STACK)
                .build_global();
        }
        Err(e) => {
            errln!("error: {e}");
            return ExitCode::from(2);
        }
    }
    // SIGINT/SIGTERM: a run (the one command whose loops look) stops at its next landing,
    // keeps and writes what it computed (files are written whole, to a temporary name then
    // renamed) and exits 130. A second signal quits at once, which can leave a
    // `.NAME.PID.N.tmp` file but never a half-written result.
    let _ = ctrlc::set_handler(|| {
        if bondsim::interrupt::requested() || !bondsim::interrupt::deferred() {
            std::process::exit(130);
        }
        bondsim::interrupt::request();
    });
    let code = dispatch(cli.command);
    if bondsim::interrupt::requested() {
        errln!("bondsim: interrupted; what was computed before the stop is above (and in the files written)");
        return ExitCode::from(130);
    }
    code
}

fn dispatch(command: Command) -> ExitCode {
    match command {
        Command::Check(args) => check::run(args),
        Command::Run(args) => run::run(args),
        Command::Equations(args) => equations::run(args),
        Command::Generate(args) => generate::run(args),
        Command::Explain(args) => explain::run(args),
        Command::Draw(args) => draw::run(args),
        Command::Serve(args) => serve::run(args),
        Command::Diff(args) => diff::run(args),
        Command::Merge(args) => merge::run(args),
        Command::Modes(args) => linear::modes(args),
        Command::Response(args) => linear::response(args),
        Command::Linearize(args) => linearize::run(args),
        Command::Schema => match out::json(&bondsim::schema::schema()) {
            Ok(()) => ExitCode::SUCCESS,
            Err(code) => code,
        },
        Command::Docs { page } => {
            out!(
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

/// The largest model file read: 512 MiB. A chain of 10^6 masses (3 * 10^6 components) is about
/// 230 MB; a larger file is almost surely not a model (`/dev/zero`), and reading it whole would
/// exhaust memory.
pub const MAX_MODEL_BYTES: u64 = 512 << 20;

/// Reads a model file as UTF-8 text, at most [`MAX_MODEL_BYTES`] of it; a usage error (exit 2)
/// when it cannot be opened or is too large.
pub fn read_model_file(path: &std::path::Path) -> Result<String, ExitCode> {
    use std::io::Read as _;
    let e001 = |e: std::io::Error| -> Result<String, ExitCode> {
        out::write(
            out::Stream::Err,
            &format!("error[E001]: cannot read {}: {e}\n", path.display()),
        )?;
        Err(ExitCode::from(2))
    };
    let too_large = |size: String| -> Result<String, ExitCode> {
        out::write(
            out::Stream::Err,
            &format!(
                "error[{}]: {} {size} the {} MiB ({MAX_MODEL_BYTES} bytes) a model file may have\n  = help: is this a model? A chain of 10^6 masses is about 230 MB\n",
                bondsim::diagnostics::Code::FileTooLarge.id(),
                path.display(),
                MAX_MODEL_BYTES >> 20
            ),
        )?;
        Err(ExitCode::from(2))
    };
    let file = match std::fs::File::open(path) {
        Ok(f) => f,
        Err(e) => return e001(e),
    };
    // A regular file says its size: refuse it before reading, and read it into one allocation.
    // Anything else (a device, a FIFO) is read in chunks up to one byte past the limit, where
    // `take` stops: `/dev/zero` costs the limit in memory, not the doubling of a growing buffer.
    let size = file
        .metadata()
        .ok()
        .filter(|m| m.is_file())
        .map(|m| m.len());
    if let Some(n) = size.filter(|&n| n > MAX_MODEL_BYTES) {
        return too_large(format!("is {n} bytes, more than"));
    }
    let mut rest = file.take(MAX_MODEL_BYTES + 1);
    let bytes = match size {
        Some(n) => {
            let mut bytes = Vec::with_capacity(n as usize + 1);
            if let Err(e) = rest.read_to_end(&mut bytes) {
                return e001(e);
            }
            bytes
        }
        None => {
            const CHUNK: u64 = 16 << 20;
            let (mut chunks, mut total) = (Vec::new(), 0);
            loop {
                let mut chunk = Vec::with_capacity(CHUNK as usize);
                match (&mut rest).take(CHUNK).read_to_end(&mut chunk) {
                    Ok(0) => break,
                    Ok(n) => {
                        total += n;
                        chunks.push(chunk);
                    }
                    Err(e) => return e001(e),
                }
            }
            if total as u64 > MAX_MODEL_BYTES {
                return too_large("holds more than".to_string());
            }
            chunks.concat()
        }
    };
    if bytes.len() as u64 > MAX_MODEL_BYTES {
        return too_large("holds more than".to_string());
    }
    match String::from_utf8(bytes) {
        Ok(s) => Ok(s),
        Err(e) => {
            let off = e.utf8_error().valid_up_to();
            out::write(
                out::Stream::Err,
                &format!(
                    "error[E001]: {} is not a text file: the byte at offset {off} is not UTF-8\n  = help: a model is a JSON text file (UTF-8)\n",
                    path.display()
                ),
            )?;
            Err(ExitCode::from(1))
        }
    }
}

/// The model's text with its folder, where its imports are read from.
pub fn model_text<'a>(source: &'a str, path: &'a std::path::Path) -> bondsim::ModelText<'a> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(std::path::Path::new("."));
    bondsim::ModelText {
        text: source,
        dir: Some(dir),
        edits: None,
        read: None,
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
                out::write(
                    out::Stream::Err,
                    &format!("error: --set expects NAME=VALUE, not `{s}`\n"),
                )?;
                return Err(ExitCode::from(2));
            }
        }
    }
    let c = bondsim::compile_source(model_text(&source, model), variant, &pairs);
    if !c.report.items.is_empty() {
        out::write(
            out::Stream::Err,
            &c.report.render(&model.display().to_string(), &source),
        )?;
    }
    c.prepared.ok_or(ExitCode::from(1))
}

//! `bondsim generate chain|ladder|gears --n N [--out FILE]`: models for scaling, written as ordinary
//! model files so that anyone can reproduce a benchmark.

use serde_json::{json, Map, Value};
use std::io::{self, Write};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Clone, Copy, clap::ValueEnum)]
pub enum Kind {
    /// N masses in a row, each tied to the next by a spring and a damper, the first to the wall;
    /// a 1 N, 50 Hz force on the first (m = 1 g, k = 1000 N/m, c = 0.05 N*s/m, 0.2 s).
    Chain,
    /// An RLC ladder of N sections (series R and L, shunt C), driven by a 1 V, 50 Hz source, with
    /// the chain's values in the impedance analogy (R = c, L = m, C = 1/k), for SPICE peers.
    Ladder,
    /// N inertias in a row, each geared to the next by a transformer whose ratio follows its
    /// own input angle (1 + 0.1*cos(angle), its inverse on the next gear, so that each pair
    /// multiplies to 1): a rigid train, index 2, with a 1 mN*m torque on the first inertia and
    /// a damper on the last (J = 1e-6 kg*m^2, b = 1e-3 N*m*s/rad, 10 ms).
    Gears,
}

#[derive(clap::Args)]
pub struct Args {
    #[arg(value_enum)]
    kind: Kind,
    /// Number of masses or sections.
    #[arg(long)]
    n: usize,
    /// Write the model here (default: standard output).
    #[arg(long)]
    out: Option<PathBuf>,
}

fn component(name: String, kind: &str, ports: Value, params: &[(&str, &str)]) -> Value {
    let mut c = Map::new();
    c.insert("name".into(), name.into());
    c.insert("type".into(), kind.into());
    c.insert("ports".into(), ports);
    for (k, v) in params {
        c.insert((*k).into(), (*v).into());
    }
    Value::Object(c)
}

/// Writes the model as JSON text, one component per line, as it generates them: 10^7 masses
/// (3 * 10^7 components, about 2.4 GB of text) in memory bounded by one line.
fn write_model(kind: Kind, n: usize, w: &mut dyn Write) -> io::Result<()> {
    let n = n.max(1);
    let (name, description, params, first_output) = match kind {
        Kind::Chain => (
            format!("chain-{n}"),
            format!("{n} masses in a row, each tied to its neighbour (the first to the wall) by a spring and a damper; a sine force on x1"),
            json!({ "m": "1 g", "k": "1000 N/m", "c": "0.05 N*s/m", "F": "1 N", "f": "50 Hz" }),
            "m1.v",
        ),
        Kind::Ladder => (
            format!("ladder-{n}"),
            format!("an RLC ladder of {n} sections (series R and L, shunt C) driven by a sine voltage"),
            json!({ "R": "0.05 ohm", "L": "1 mH", "C": "1 mF", "V": "1 V", "f": "50 Hz" }),
            "L1.i",
        ),
        Kind::Gears => (
            format!("gears-{n}"),
            format!("{n} inertias geared in a row by transformers whose ratios follow their angles, a torque on the first and a damper on the last"),
            json!({ "J": "1e-6 kg*m^2", "T": "1 mN*m", "b": "1e-3 N*m*s/rad", "e": 0.1 }),
            "J1.w",
        ),
    };
    // One component per line: the file stays readable and diffs stay small at any size.
    writeln!(w, "{{\n  \"format\": \"bondsim/1\",")?;
    writeln!(w, "  \"name\": {},", json!(name))?;
    writeln!(w, "  \"description\": {},", json!(description))?;
    writeln!(w, "  \"parameters\": {},", params)?;
    writeln!(w, "  \"components\": [")?;
    let mut first = true;
    let mut emit = |c: Value| -> io::Result<()> {
        if !first {
            w.write_all(b",\n")?;
        }
        first = false;
        write!(w, "    {c}")
    };
    match kind {
        Kind::Chain => {
            let mut push = component("push".into(), "force_source", json!({ "p": "x1" }), &[]);
            push["F"] = json!({ "waveform": "sine", "amplitude": "F", "frequency": "f" });
            emit(push)?;
            for i in 1..=n {
                let here = format!("x{i}");
                let next = if i == 1 {
                    "ground".to_string()
                } else {
                    format!("x{}", i - 1)
                };
                emit(component(
                    format!("m{i}"),
                    "mass",
                    json!({ "p": here }),
                    &[("m", "m")],
                ))?;
                emit(component(
                    format!("k{i}"),
                    "spring",
                    json!({ "p": here, "n": next }),
                    &[("k", "k")],
                ))?;
                emit(component(
                    format!("c{i}"),
                    "damper",
                    json!({ "p": here, "n": next }),
                    &[("c", "c")],
                ))?;
            }
        }
        Kind::Ladder => {
            let mut source =
                component("source".into(), "voltage_source", json!({ "p": "in" }), &[]);
            source["V"] = json!({ "waveform": "sine", "amplitude": "V", "frequency": "f" });
            emit(source)?;
            for i in 1..=n {
                let from = if i == 1 {
                    "in".to_string()
                } else {
                    format!("n{}", i - 1)
                };
                let mid = format!("r{i}");
                let node = format!("n{i}");
                emit(component(
                    format!("R{i}"),
                    "resistor",
                    json!({ "p": from, "n": mid }),
                    &[("R", "R")],
                ))?;
                emit(component(
                    format!("L{i}"),
                    "inductor",
                    json!({ "p": mid, "n": node }),
                    &[("L", "L")],
                ))?;
                emit(component(
                    format!("C{i}"),
                    "capacitor",
                    json!({ "p": node }),
                    &[("C", "C")],
                ))?;
            }
        }
        Kind::Gears => {
            emit(component(
                "drive".into(),
                "torque_source",
                json!({ "p": "r1" }),
                &[("T", "T")],
            ))?;
            for i in 1..=n {
                let here = format!("r{i}");
                emit(component(
                    format!("J{i}"),
                    "inertia",
                    json!({ "p": here }),
                    &[("J", "J")],
                ))?;
                if i < n {
                    // Odd gears follow their own angle; even ones invert the previous ratio.
                    let ratio = if i % 2 == 1 {
                        format!("1 + e*cos(g{i}.x1)")
                    } else {
                        format!("1/(1 + e*cos(g{}.x1))", i - 1)
                    };
                    emit(component(
                        format!("g{i}"),
                        "transformer",
                        json!({ "p1": here, "n1": "ground", "p2": format!("r{}", i + 1), "n2": "ground" }),
                        &[("n", &ratio)],
                    ))?;
                }
            }
            emit(component(
                "load".into(),
                "rotational_damper",
                json!({ "p": format!("r{n}") }),
                &[("b", "b")],
            ))?;
        }
    };
    let (stop, step) = match kind {
        Kind::Gears => ("10 ms", "1 ms"),
        _ => ("0.2 s", "1 ms"),
    };
    let analysis = json!({ "name": "run", "type": "transient", "stop": stop, "step": step, "outputs": [first_output] });
    writeln!(w, "\n  ],")?;
    writeln!(w, "  \"analyses\": [ {analysis} ]\n}}")
}

pub fn run(args: Args) -> ExitCode {
    if args.n == 0 || args.n > 10_000_000 {
        errln!("error: --n must be between 1 and 10000000, not {}", args.n);
        return ExitCode::from(2);
    }
    match &args.out {
        Some(path) => {
            let written = bondsim::output::files::write_atomic_with(path, |w| {
                write_model(args.kind, args.n, w)
            });
            if let Err(e) = written {
                errln!("error: cannot write {}: {e}", path.display());
                return ExitCode::from(2);
            }
        }
        None => {
            let stdout = io::stdout();
            let mut w = io::BufWriter::new(stdout.lock());
            if let Err(e) = write_model(args.kind, args.n, &mut w).and_then(|_| w.flush()) {
                return super::out::failed(super::out::Stream::Out, &e);
            }
        }
    }
    ExitCode::SUCCESS
}

//! `bondsim generate chain|ladder --n N [--out FILE]`: models for scaling, written as ordinary
//! model files so that anyone can reproduce a benchmark.

use serde_json::{json, Map, Value};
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

/// The model as JSON text (one component per line).
pub fn model(kind: Kind, n: usize) -> String {
    let n = n.max(1);
    let mut comps = Vec::new();
    let (name, description, params, first_output) = match kind {
        Kind::Chain => {
            comps.push(component(
                "push".into(),
                "force_source",
                json!({ "p": "x1" }),
                &[],
            ));
            comps.last_mut().unwrap()["F"] =
                json!({ "waveform": "sine", "amplitude": "F", "frequency": "f" });
            for i in 1..=n {
                let here = format!("x{i}");
                let next = if i == 1 {
                    "ground".to_string()
                } else {
                    format!("x{}", i - 1)
                };
                comps.push(component(
                    format!("m{i}"),
                    "mass",
                    json!({ "p": here }),
                    &[("m", "m")],
                ));
                comps.push(component(
                    format!("k{i}"),
                    "spring",
                    json!({ "p": here, "n": next }),
                    &[("k", "k")],
                ));
                comps.push(component(
                    format!("c{i}"),
                    "damper",
                    json!({ "p": here, "n": next }),
                    &[("c", "c")],
                ));
            }
            (
                format!("chain-{n}"),
                format!("{n} masses in a row, each tied to its neighbour (the first to the wall) by a spring and a damper; a sine force on x1"),
                json!({ "m": "1 g", "k": "1000 N/m", "c": "0.05 N*s/m", "F": "1 N", "f": "50 Hz" }),
                "m1.v",
            )
        }
        Kind::Ladder => {
            comps.push(component(
                "source".into(),
                "voltage_source",
                json!({ "p": "in" }),
                &[],
            ));
            comps.last_mut().unwrap()["V"] =
                json!({ "waveform": "sine", "amplitude": "V", "frequency": "f" });
            for i in 1..=n {
                let from = if i == 1 {
                    "in".to_string()
                } else {
                    format!("n{}", i - 1)
                };
                let mid = format!("r{i}");
                let node = format!("n{i}");
                comps.push(component(
                    format!("R{i}"),
                    "resistor",
                    json!({ "p": from, "n": mid }),
                    &[("R", "R")],
                ));
                comps.push(component(
                    format!("L{i}"),
                    "inductor",
                    json!({ "p": mid, "n": node }),
                    &[("L", "L")],
                ));
                comps.push(component(
                    format!("C{i}"),
                    "capacitor",
                    json!({ "p": node }),
                    &[("C", "C")],
                ));
            }
            (
                format!("ladder-{n}"),
                format!("an RLC ladder of {n} sections (series R and L, shunt C) driven by a sine voltage"),
                json!({ "R": "0.05 ohm", "L": "1 mH", "C": "1 mF", "V": "1 V", "f": "50 Hz" }),
                "L1.i",
            )
        }
    };
    let analysis = json!({ "name": "run", "type": "transient", "stop": "0.2 s", "step": "1 ms", "outputs": [first_output] });
    // One component per line: the file stays readable and diffs stay small at any size.
    let mut text = String::new();
    text.push_str("{\n  \"format\": \"bondsim/1\",\n");
    text.push_str(&format!("  \"name\": {},\n", json!(name)));
    text.push_str(&format!("  \"description\": {},\n", json!(description)));
    text.push_str(&format!("  \"parameters\": {},\n", params));
    text.push_str("  \"components\": [\n");
    for (i, c) in comps.iter().enumerate() {
        text.push_str("    ");
        text.push_str(&c.to_string());
        text.push_str(if i + 1 < comps.len() { ",\n" } else { "\n" });
    }
    text.push_str("  ],\n");
    text.push_str(&format!("  \"analyses\": [ {} ]\n}}\n", analysis));
    text
}

pub fn run(args: Args) -> ExitCode {
    if args.n == 0 || args.n > 10_000_000 {
        errln!("error: --n must be between 1 and 10000000, not {}", args.n);
        return ExitCode::from(2);
    }
    let text = model(args.kind, args.n);
    match &args.out {
        Some(path) => {
            if let Err(e) = bondsim::output::files::write_atomic(path, text.as_bytes()) {
                errln!("error: cannot write {}: {e}", path.display());
                return ExitCode::from(2);
            }
        }
        None => out!("{text}"),
    }
    ExitCode::SUCCESS
}

//! `check` never panics, whatever the input: truncated files, wrong types, noise, odd values.

use proptest::prelude::*;

/// The shipped models and the golden bad ones. The random mutations below index this list, so
/// their saved regression seeds depend on it staying the same.
fn model_texts() -> Vec<String> {
    texts_in(&["models", "tests/bad"])
}

fn texts_in(dirs: &[&str]) -> Vec<String> {
    let mut out = Vec::new();
    for dir in dirs {
        let mut paths: Vec<_> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "json"))
            .collect();
        paths.sort();
        for p in paths {
            out.push(std::fs::read_to_string(p).unwrap());
        }
    }
    out
}

#[test]
fn every_truncation_of_every_model_is_reported_not_panicked() {
    for text in model_texts() {
        let mut cut = 0;
        while cut < text.len() {
            // A prefix that only drops trailing white space is the whole file.
            if text.is_char_boundary(cut) && text[..cut].trim_end() != text.trim_end() {
                let outcome = bondsim::check_source(&text[..cut]);
                // A strict prefix of a JSON object is never a valid model.
                assert!(
                    outcome.report.has_errors(),
                    "prefix of {cut} bytes accepted"
                );
            }
            cut += 7;
        }
    }
}

#[test]
fn odd_values_give_errors_not_panics() {
    let values = [
        "\"\"",
        "\"1e400 V\"",
        "\"-0\"",
        "\"log(-1) V\"",
        "\"sqrt(-1)\"",
        "\"0/0\"",
        "\"(((((1\"",
        "\"1 V V V\"",
        "\"abs()\"",
        "\"min(1,2,3)\"",
        "\"1e308*1e308\"",
        "\"t^t\"",
        "\"x.y.z\"",
        "\"2^(1/3) m\"",
        "\"m^0.5\"",
        "null",
        "true",
        "[]",
        "{}",
        "{\"waveform\": 3}",
        "{\"waveform\": \"pwl\", \"points\": [[1]]}",
        "{\"waveform\": \"staircase\", \"from\": 1, \"by\": 1, \"every\": 0, \"steps\": 1e9}",
        "1e-320",
        "-1e308",
        "\"\\u0000\"",
        "\"∞\"",
    ];
    for v in values {
        for key in ["V", "R"] {
            let text = format!(
                "{{\"format\": \"bondsim/1\", \"parameters\": {{\"m\": {v}}}, \"components\": [{{\"name\": \"s\", \"type\": \"voltage_source\", \"ports\": {{\"p\": \"a\"}}, \"{key}\": {v}}}, {{\"name\": \"r\", \"type\": \"resistor\", \"ports\": {{\"p\": \"a\"}}, \"R\": {v}}}]}}"
            );
            let _ = bondsim::check_source(&text);
        }
    }
}

/// `make test` fixes the random seed (PROPTEST_RNG_SEED in the Makefile), so these tests try the
/// same cases on every run and in CI; `make explore` unsets it and raises PROPTEST_CASES to hunt
/// for new failures. A failure's seed lands in `tests/robustness.proptest-regressions`: commit it.
fn cases_or(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(cases_or(400)))]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
        let text = String::from_utf8_lossy(&bytes);
        let _ = bondsim::check_source(&text);
    }

    #[test]
    fn mutated_models_never_panic(which in 0usize..40, pos in 0usize..4000, byte in prop::sample::select(b"{}[]\",:0123456789.e-+ abcxyz/*^()".to_vec())) {
        let texts = model_texts();
        let text = &texts[which % texts.len()];
        let mut bytes = text.clone().into_bytes();
        if !bytes.is_empty() {
            let p = pos % bytes.len();
            bytes[p] = byte;
        }
        let mutated = String::from_utf8_lossy(&bytes);
        let _ = bondsim::check_source(&mutated);
        // A mutation that still compiles is drawn too: every view, whatever the values.
        if let Some(p) = bondsim::compile_source(&mutated, None, &[]).prepared {
            draw_every_view(&p);
        }
    }

    #[test]
    fn random_expressions_never_panic(s in "[-+*/^() 0-9.eamsVNkgHzpi,tqu_]{0,40}") {
        let _ = bondsim::expr::parse(&s).map(|e| e.eval(&mut |_| Some(1.0)));
    }
}

/// The edits a user makes while rewiring, tried exhaustively on every shipped model rather than
/// left to chance: each port moved to a node of its own (an open end), and each component
/// removed. Whatever still compiles is drawn in every view. The random mutations above found a
/// panic of this kind (a port moved off `rotor`) only once in many CI runs.
#[test]
fn every_single_rewiring_and_removal_is_drawn_or_refused() {
    let mut drawn = 0;
    for text in texts_in(&["models", "models/clipper", "tests/bad"]) {
        let Ok(serde_json::Value::Object(model)) = serde_json::from_str(&text) else {
            continue;
        };
        let Some(serde_json::Value::Array(components)) = model.get("components") else {
            continue;
        };
        let mut variants = Vec::new();
        for (i, c) in components.iter().enumerate() {
            let mut without = model.clone();
            without["components"].as_array_mut().unwrap().remove(i);
            variants.push(without);
            let ports = c.get("ports").and_then(|p| p.as_object());
            // Drawings order nodes by name, so the open end is named to sort first and last.
            for port in ports.into_iter().flat_map(|p| p.keys()) {
                for node in ["aaa_open_end", "zzz_open_end"] {
                    let mut moved = model.clone();
                    moved["components"][i]["ports"][port] = node.into();
                    variants.push(moved);
                }
            }
        }
        for v in variants {
            let edited = serde_json::to_string_pretty(&v).unwrap();
            let _ = bondsim::check_source(&edited);
            if let Some(p) = bondsim::compile_source(&edited, None, &[]).prepared {
                draw_every_view(&p);
                drawn += 1;
            }
        }
    }
    // Most single edits leave a model that still compiles (an open end is a warning); if none
    // did, the edits would test nothing.
    assert!(drawn > 100, "only {drawn} edited models compiled");
}

fn draw_every_view(p: &bondsim::analysis::Prepared) {
    use bondsim::output::draw::{draw, View};
    for view in [View::Circuit, View::Mechanical, View::BondGraph] {
        let svg = draw(p, view);
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    }
}

/// Runs every shipped model with each top-level parameter pushed to extremes: the run may be
/// refused (a value out of bounds) or fail (the solver gives up), but it never panics and a
/// failure always says when.
#[test]
fn extreme_parameter_values_never_panic_a_run() {
    use bondsim::analysis::transient::{self, Settings};
    let mut paths: Vec<_> = std::fs::read_dir("models")
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    paths.sort();
    let mut runs = 0;
    for path in paths {
        let source = std::fs::read_to_string(&path).unwrap();
        let Some(base) = bondsim::check_source(bondsim::ModelText {
            text: &source,
            dir: std::path::Path::new(&path).parent(),
            edits: None,
            read: None,
        })
        .base
        else {
            continue;
        };
        for p in &base.parameters {
            for value in ["0", "-1", "1e12", "1e-12", "1e300"] {
                let sets = vec![(p.name.clone(), value.to_string())];
                let c = bondsim::compile_source(
                    bondsim::ModelText {
                        text: &source,
                        dir: std::path::Path::new(&path).parent(),
                        edits: None,
                        read: None,
                    },
                    None,
                    &sets,
                );
                let Some(prepared) = c.prepared else {
                    assert!(
                        c.report.has_errors(),
                        "{}: refused without an error",
                        path.display()
                    );
                    continue;
                };
                draw_every_view(&prepared);
                let mut s = Settings::of(&prepared.model.analyses[0]);
                s.stop = s.start + (s.stop - s.start).min(20.0 * s.step);
                let outputs: Vec<String> = prepared.model.analyses[0]
                    .outputs
                    .iter()
                    .map(|o| o.0.clone())
                    .collect();
                if let Ok(o) = transient::run(&prepared, &s, &outputs, &[], &mut |_| {}) {
                    if let Some(f) = &o.failure {
                        assert!(f.to_string().contains("t ="), "{f}");
                    }
                    runs += 1;
                }
            }
        }
    }
    assert!(runs > 50, "only {runs} runs");
}

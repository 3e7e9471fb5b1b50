//! Linear analysis against closed forms: modes, and frequency responses to 1e-9.

mod common;
use bondsim::analysis::linear;
use common::Scratch;

fn prepared(source: &str) -> bondsim::analysis::Prepared {
    let c = bondsim::compile_source(source, None, &[]);
    assert!(
        !c.report.has_errors(),
        "{}",
        c.report.render("model", source)
    );
    c.prepared.unwrap()
}

fn file(path: &str) -> bondsim::analysis::Prepared {
    let source = std::fs::read_to_string(path).unwrap();
    let c = bondsim::compile_source(
        bondsim::ModelText {
            text: &source,
            dir: std::path::Path::new(path).parent(),
            edits: None,
            read: None,
        },
        None,
        &[],
    );
    assert!(!c.report.has_errors(), "{}", c.report.render(path, &source));
    c.prepared.unwrap()
}

#[test]
fn modes_of_the_mass_spring_damper_and_the_rlc_are_their_closed_forms() {
    let p = file("models/msd.json");
    let m = linear::modes(&p, &linear::start_point(&p).unwrap()).unwrap();
    assert_eq!(m.len(), 1);
    let (mass, k, c) = (0.01f64, 1000.0f64, 0.2f64);
    let f0 = (k / mass).sqrt() / (2.0 * std::f64::consts::PI);
    let zeta = c / (2.0 * (k * mass).sqrt());
    assert!(
        (m[0].natural_hz / f0 - 1.0).abs() < 1e-9,
        "{} vs {f0}",
        m[0].natural_hz
    );
    assert!(
        (m[0].damping_ratio / zeta - 1.0).abs() < 1e-9,
        "{} vs {zeta}",
        m[0].damping_ratio
    );

    // A linear model has the same modes wherever it is linearized: at the end of its run too.
    let name = p.model.analyses[0].name.clone();
    let end = linear::end_point(&p, &name).unwrap();
    assert!(end.t > 0.0);
    let m_end = linear::modes(&p, &end).unwrap();
    assert!((m_end[0].natural_hz / f0 - 1.0).abs() < 1e-9);
    assert!(linear::end_point(&p, "no-such-analysis").is_err());

    let p = file("models/rlc.json");
    let m = linear::modes(&p, &linear::start_point(&p).unwrap()).unwrap();
    let (r, l, cap) = (10.0f64, 10e-3f64, 100e-6f64);
    let f0 = 1.0 / (2.0 * std::f64::consts::PI * (l * cap).sqrt());
    let zeta = r / 2.0 * (cap / l).sqrt();
    assert_eq!(m.len(), 1);
    assert!(
        (m[0].natural_hz / f0 - 1.0).abs() < 1e-9 && (m[0].damping_ratio / zeta - 1.0).abs() < 1e-9
    );
}

#[test]
fn the_clippers_cutter_on_its_springs_resonates_at_100_hz() {
    // The chapter 5 cutter and springs alone (k = m (2 pi 100 Hz)^2), pinned to the frame.
    let src = r#"{ "format": "bondsim/1", "name": "cutter-on-springs",
      "parameters": { "m": "3 g", "f_res": "100 Hz", "k": "m*(2*pi*f_res)^2" },
      "nodes": { "cut": "translational" },
      "components": [
        { "name": "cutter", "type": "mass", "ports": { "p": "cut" }, "m": "m" },
        { "name": "springs", "type": "spring", "ports": { "p": "cut" }, "k": "k" } ] }"#;
    let p = prepared(src);
    let m = linear::modes(&p, &linear::start_point(&p).unwrap()).unwrap();
    assert_eq!(m.len(), 1);
    assert!(
        (m[0].natural_hz - 100.0).abs() < 1e-9,
        "{}",
        m[0].natural_hz
    );
    assert!(m[0].damping_ratio.abs() < 1e-12);
}

#[test]
fn frequency_responses_match_the_transfer_functions() {
    let hz: Vec<f64> = (0..60)
        .map(|k| 1.0 * 1000f64.powf(k as f64 / 59.0))
        .collect();
    // Series RLC, capacitor voltage per unit source voltage: 1/(1 - w^2 L C + j w R C).
    let p = file("models/rlc.json");
    let op = linear::start_point(&p).unwrap();
    let h = linear::frequency_response(&p, &op, "source", "C1.v", &hz).unwrap();
    let (r, l, c) = (10.0, 10e-3, 100e-6);
    for q in &h {
        let w = 2.0 * std::f64::consts::PI * q.hz;
        let den = faer::c64::new(1.0 - w * w * l * c, w * r * c);
        let exact = faer::c64::new(1.0, 0.0) / den;
        let err = (faer::c64::new(q.re, q.im) - exact).norm() / exact.norm();
        assert!(err < 1e-9, "RLC at {} Hz: {err:e}", q.hz);
    }
    // Mass-spring-damper driven by a force: velocity per unit force jw/(k - m w^2 + j c w).
    let src = r#"{ "format": "bondsim/1", "name": "driven-msd",
      "parameters": { "m": "10 g", "k": "1000 N/m", "c": "0.2 N*s/m" },
      "nodes": { "body": "translational" },
      "components": [
        { "name": "push", "type": "force_source", "ports": { "p": "body" }, "F": "1 N" },
        { "name": "body", "type": "mass", "ports": { "p": "body" }, "m": "m" },
        { "name": "spring", "type": "spring", "ports": { "p": "body" }, "k": "k" },
        { "name": "damper", "type": "damper", "ports": { "p": "body" }, "c": "c" } ] }"#;
    let p = prepared(src);
    let op = linear::start_point(&p).unwrap();
    let h = linear::frequency_response(&p, &op, "push", "body.v", &hz).unwrap();
    let (m, k, cc) = (0.01, 1000.0, 0.2);
    for q in &h {
        let w = 2.0 * std::f64::consts::PI * q.hz;
        let exact = faer::c64::new(0.0, w) / faer::c64::new(k - m * w * w, cc * w);
        let err = (faer::c64::new(q.re, q.im) - exact).norm() / exact.norm();
        assert!(err < 1e-9, "MSD at {} Hz: {err:e}", q.hz);
    }
    // Asking for a response to something that is not a source is an error, not a panic.
    assert!(linear::frequency_response(&p, &op, "spring", "body.v", &hz).is_err());
    // The sparse solver (the real 2n form, used from 200 unknowns) on the same closed forms.
    for (p, source, output) in [
        (file("models/rlc.json"), "source", "C1.v"),
        (prepared(src), "push", "body.v"),
    ] {
        let op = linear::start_point(&p).unwrap();
        let dense = linear::frequency_response_with(&p, &op, source, output, &hz, Some(false));
        let sparse = linear::frequency_response_with(&p, &op, source, output, &hz, Some(true));
        for (d, s) in dense.unwrap().iter().zip(&sparse.unwrap()) {
            let err = faer::c64::new(d.re - s.re, d.im - s.im).norm() / d.magnitude;
            assert!(err < 1e-12, "{output} at {} Hz: {err:e}", d.hz);
        }
    }
}

/// Beyond 200 unknowns a frequency response is solved sparse, one LU a frequency of the real
/// form of twice the size; on a chain of 300 masses (600 unknowns) it agrees with the dense
/// complex solve to 1e-9 at every frequency, resonances included (relative to the response, or
/// to 1e-6 of the drive where the far end is attenuated below that). Beyond the dense limit
/// (2000 unknowns), where `modes` refuses, a response of 10^4 masses takes 2 s (benches).
#[test]
fn sparse_and_dense_frequency_responses_agree_on_a_long_chain() {
    let (code, source, err) = {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_bondsim"))
            .args(["generate", "chain", "--n", "300"])
            .output()
            .unwrap();
        (
            o.status.code(),
            String::from_utf8(o.stdout).unwrap(),
            String::from_utf8_lossy(&o.stderr).to_string(),
        )
    };
    assert_eq!(code, Some(0), "{err}");
    let p = prepared(&source);
    assert!(p.reduced.y_vars.len() >= linear::SPARSE_RESPONSE_FROM);
    let op = linear::start_point(&p).unwrap();
    // The driven mass over three decades; the far end below the chain's cutoff (2*sqrt(k/m),
    // 318 Hz: above it the wave is evanescent and the far end's response underflows).
    for (output, top) in [("m1.v", 1000.0), ("m300.v", 250.0)] {
        let hz: Vec<f64> = (0..50)
            .map(|k| top * 10f64.powf(-3.0 * k as f64 / 49.0))
            .collect();
        let dense =
            linear::frequency_response_with(&p, &op, "push", output, &hz, Some(false)).unwrap();
        let sparse = linear::frequency_response(&p, &op, "push", output, &hz).unwrap();
        for (d, s) in dense.iter().zip(&sparse) {
            // Relative where the response is not tiny; a far end attenuated to 1e-13 of the
            // drive is known to both only to rounding of the whole solution (about 1e-16 of it).
            let err = faer::c64::new(d.re - s.re, d.im - s.im).norm() / d.magnitude.max(1e-6);
            assert!(
                err < 1e-9,
                "{output} at {} Hz: {err:e} ({} against {})",
                d.hz,
                s.magnitude,
                d.magnitude
            );
        }
    }
}

/// Every shipped model linearizes: one mode per state, all finite, and a frequency response
/// from its first source to the first output of its first analysis, finite at every frequency
/// (or refused with a reason).
#[test]
fn every_model_has_modes_and_a_frequency_response() {
    for path in common::model_files() {
        let p = file(&path);
        let op = linear::start_point(&p).unwrap();
        let modes = linear::modes(&p, &op).unwrap();
        // An oscillating mode stands for its conjugate pair.
        let eigenvalues: usize = modes.iter().map(|m| if m.im > 0.0 { 2 } else { 1 }).sum();
        assert_eq!(eigenvalues, p.reduced.states().count(), "{path}");
        assert!(
            modes.iter().all(|m| m.re.is_finite() && m.im.is_finite()),
            "{path}"
        );
        let Some(source) = p.model.components.iter().find(|c| c.kind.is_source()) else {
            continue;
        };
        let Some(output) = p.model.analyses.first().and_then(|a| a.outputs.first()) else {
            continue;
        };
        let hz = [0.1, 1.0, 10.0, 100.0, 1000.0];
        match linear::frequency_response(&p, &op, &source.name, &output.0, &hz) {
            Ok(r) => assert!(
                r.iter()
                    .all(|x| x.magnitude.is_finite() && x.phase_deg.is_finite()),
                "{path}"
            ),
            // A source whose own equation the reduction substituted away cannot be driven;
            // that must be said, not failed silently.
            Err(e) => assert!(
                e.contains("cannot be driven") || e.contains("singular"),
                "{path}: {e}"
            ),
        }
    }
}

const DRIVEN_MSD: &str = r#"{ "format": "bondsim/1", "name": "driven-msd",
  "parameters": { "m": "10 g", "k": "1000 N/m", "c": "0.2 N*s/m" },
  "nodes": { "body": "translational" },
  "components": [
    { "name": "push", "type": "force_source", "ports": { "p": "body" }, "F": "1 N" },
    { "name": "body", "type": "mass", "ports": { "p": "body" }, "m": "m" },
    { "name": "spring", "type": "spring", "ports": { "p": "body" }, "k": "k" },
    { "name": "damper", "type": "damper", "ports": { "p": "body" }, "c": "c" } ],
  "variants": { "stiff": { "set": { "k": "4000 N/m" } } } }"#;

/// Natural frequency, zeta, Q and the energy normalisation of the mass-spring-damper's mode;
/// its state-space model's transfer function and step response against their closed forms.
#[test]
fn the_mass_spring_dampers_state_space_model_is_its_closed_form() {
    use bondsim::analysis::statespace::{self, Excitation};
    let p = prepared(DRIVEN_MSD);
    let op = linear::start_point(&p).unwrap();
    let (m, k, c) = (0.01f64, 1000.0f64, 0.2f64);
    let wn = (k / m).sqrt();
    let zeta = c / (2.0 * (k * m).sqrt());
    let modes = linear::modes(&p, &op).unwrap();
    assert_eq!(modes.len(), 1);
    let mode = &modes[0];
    assert!((mode.natural_hz * 2.0 * std::f64::consts::PI / wn - 1.0).abs() < 1e-9);
    assert!((mode.damping_ratio / zeta - 1.0).abs() < 1e-9);
    let q = mode.quality_factor.unwrap();
    assert!((q - 1.0 / (2.0 * zeta)).abs() < 1e-9 * q, "Q = {q}");
    // The peak kinetic energy of the mode is 1 J: 1/2 m |v|^2.
    assert_eq!(mode.normalised, linear::Normalisation::KineticEnergy);
    let v = mode
        .amplitudes
        .iter()
        .find(|a| a.component == "body")
        .unwrap();
    assert_eq!((v.variable.as_str(), v.unit.as_str()), ("v", "m/s"));
    assert!((0.5 * m * v.magnitude.powi(2) - 1.0).abs() < 1e-9);
    // The spring's force: f = k x, x = v / (j lambda): |f| = k |v| / |lambda| = k |v| / wn.
    let f = mode
        .amplitudes
        .iter()
        .find(|a| a.component == "spring")
        .unwrap();
    assert_eq!(f.unit, "N");
    assert!((f.magnitude / (k * v.magnitude / wn) - 1.0).abs() < 1e-9);

    let ss = statespace::state_space(
        &p,
        &op,
        &["push".into()],
        &["body.v".into(), "spring.f".into()],
    )
    .unwrap();
    assert_eq!(ss.states.len(), 2);
    assert_eq!(ss.inputs[0].name, "push.f");
    // H(jw) = C (jw - A)^-1 B + D for body.v: jw / (k - m w^2 + j c w), magnitude and phase.
    for hz in [1.0, 10.0, 50.0, 200.0] {
        let w = 2.0 * std::f64::consts::PI * hz;
        let exact = faer::c64::new(0.0, w) / faer::c64::new(k - m * w * w, c * w);
        let a = faer::Mat::<faer::c64>::from_fn(2, 2, |i, j| {
            let d = if i == j {
                faer::c64::new(0.0, w)
            } else {
                faer::c64::new(0.0, 0.0)
            };
            d - faer::c64::new(ss.a[i][j], 0.0)
        });
        use faer::linalg::solvers::Solve;
        let mut x = faer::Mat::<faer::c64>::from_fn(2, 1, |i, _| faer::c64::new(ss.b[i][0], 0.0));
        a.partial_piv_lu().solve_in_place(&mut x);
        let h = (0..2).fold(faer::c64::new(ss.d[0][0], 0.0), |s, i| {
            s + x[(i, 0)] * ss.c[0][i]
        });
        assert!(
            (h.norm() / exact.norm() - 1.0).abs() < 1e-9,
            "|H| at {hz} Hz"
        );
        assert!((h.arg() - exact.arg()).abs() < 1e-9, "phase at {hz} Hz");
        // The Bode curve (the DAE's own frequency response) says the same.
        let r = linear::frequency_response(&p, &op, "push", "body.v", &[hz]).unwrap();
        assert!((r[0].magnitude / exact.norm() - 1.0).abs() < 1e-9);
        assert!((r[0].phase_deg - exact.arg().to_degrees()).abs() < 1e-7);
    }
    // Step of 1 N from rest: v = e^(-zeta wn t) sin(wd t) / (m wd), f = k x =
    // 1 - e^(-zeta wn t) (cos(wd t) + zeta / sqrt(1 - zeta^2) sin(wd t)).
    let (until, samples) = statespace::default_span(&ss);
    assert!((until - 5.0 / (zeta * wn)).abs() < 1e-9, "until {until}");
    let r = statespace::time_response(&ss, 0, Excitation::Step, until, samples).unwrap();
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    for (i, &t) in r.times.iter().enumerate() {
        let decay = (-zeta * wn * t).exp();
        let v = decay * (wd * t).sin() / (m * wd);
        let f = 1.0 - decay * ((wd * t).cos() + zeta / (1.0 - zeta * zeta).sqrt() * (wd * t).sin());
        assert!(
            (r.values[0][i] - v).abs() < 1e-9,
            "v at {t} s: {} vs {v}",
            r.values[0][i]
        );
        assert!(
            (r.values[1][i] - f).abs() < 1e-9,
            "f at {t} s: {} vs {f}",
            r.values[1][i]
        );
    }
    // The impulse response is the step response's derivative: v = d/dt of the step's v.
    let r = statespace::time_response(&ss, 0, Excitation::Impulse, 0.05, 500).unwrap();
    for (i, &t) in r.times.iter().enumerate() {
        let decay = (-zeta * wn * t).exp();
        let v = decay * ((wd * t).cos() - zeta * wn / wd * (wd * t).sin()) / m;
        assert!(
            (r.values[0][i] - v).abs() < 1e-9 * 100.0,
            "impulse v at {t} s"
        );
    }
}

/// A smooth Coulomb friction is linearized as the damper of its tanh's slope, Fc/v_th, and
/// the report says so with that value; a stuck stick-slip friction is a rigid lock.
#[test]
fn the_linearization_report_names_what_became_of_each_friction() {
    let src = |law: &str| {
        format!(
            r#"{{ "format": "bondsim/1", "name": "sliding",
      "nodes": {{ "body": "translational" }},
      "components": [
        {{ "name": "push", "type": "force_source", "ports": {{ "p": "body" }}, "F": "0.5 N" }},
        {{ "name": "body", "type": "mass", "ports": {{ "p": "body" }}, "m": "1 kg" }},
        {{ "name": "f", "type": "friction", "ports": {{ "p": "body" }}, "Fc": "1.25 N", "law": "{law}"{} }} ] }}"#,
            if law == "smooth" {
                r#", "v_th": "10 mm/s""#
            } else {
                ""
            }
        )
    };
    let p = prepared(&src("smooth"));
    let op = linear::start_point(&p).unwrap();
    let notes = linear::linearization_notes(&p, &op).unwrap();
    assert_eq!(notes.len(), 1, "{notes:?}");
    assert_eq!(notes[0].component, "f");
    assert!(
        notes[0].note.contains("smoothed by tanh") && notes[0].note.contains("= 125 N*s/m"),
        "{}",
        notes[0].note
    );
    // The mode agrees: a 1 kg mass on a 125 N*s/m damper decays at 125 1/s.
    let m = linear::modes(&p, &op).unwrap();
    assert!((m[0].re + 125.0).abs() < 1e-9, "{:?}", m[0]);
    // Stick-slip: 0.5 N cannot break a 1.25 N friction loose: stuck, a rigid lock.
    let p = prepared(&src("hybrid"));
    let op = linear::start_point(&p).unwrap();
    let notes = linear::linearization_notes(&p, &op).unwrap();
    assert!(
        notes[0].note.contains("stuck") && notes[0].note.contains("rigid lock"),
        "{notes:?}"
    );
}

/// The texts of an SVG's `<text>` elements, trimmed (plotters writes them on lines of their own).
fn texts(svg: &str) -> Vec<String> {
    svg.split("<text")
        .skip(1)
        .filter_map(|t| {
            let body = &t[t.find('>')? + 1..];
            Some(body[..body.find("</text>")?].trim().to_string())
        })
        .collect()
}

fn bondsim(args: &[&str]) -> (Option<i32>, String, String) {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_bondsim"))
        .args(args)
        .output()
        .unwrap();
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stdout).to_string(),
        String::from_utf8_lossy(&o.stderr).to_string(),
    )
}

/// Every new flag of `response` and `linearize` from the command line: the Bode figure has
/// both panels, decade ticks, the units and a legend entry per variant; Nyquist, step and
/// impulse files are written; wrong combinations are usage errors.
#[test]
fn response_and_linearize_from_the_command_line() {
    let dir = Scratch::new("freq");
    let model = dir.join("msd.json");
    std::fs::write(&model, DRIVEN_MSD).unwrap();
    let m = model.to_str().unwrap();
    let file = |n: &str| dir.join(n).to_str().unwrap().to_string();
    let (bode, nyq, step, imp) = (
        file("bode.svg"),
        file("nyq.svg"),
        file("step.svg"),
        file("imp.svg"),
    );
    let (code, out, err) = bondsim(&[
        "response",
        m,
        "--input",
        "push",
        "--output",
        "body.v",
        "--variant",
        "base",
        "--variant",
        "stiff",
        "--svg",
        &bode,
        "--nyquist",
        &nyq,
        "--step",
        &step,
        "--impulse",
        &imp,
        "--until",
        "0.2",
    ]);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        out.contains("(variant stiff)") && out.contains("in (m/s)/N"),
        "{out}"
    );
    let svg = texts(&std::fs::read_to_string(&bode).unwrap());
    for text in [
        "magnitude [dB re 1 (m/s)/N]",
        "phase [deg]",
        "frequency [Hz]",
        "1",
        "10",
        "100",
        "1k",
        "base",
        "stiff",
    ] {
        assert!(
            svg.iter().any(|t| t == text),
            "the Bode figure lacks {text}"
        );
    }
    assert!(!dir.join("bode-phase.svg").exists());
    let nyquist = std::fs::read_to_string(&nyq).unwrap();
    let labels = texts(&nyquist);
    assert!(nyquist.contains("<polygon") && labels.iter().any(|t| t == "Re [(m/s)/N]"));
    // Not dimensionless: no -1 point.
    assert!(!labels.iter().any(|t| t == "-1"));
    for f in [&step, &imp] {
        let s = std::fs::read_to_string(f).unwrap();
        let labels = texts(&s);
        assert!(
            labels.iter().any(|t| t == "time [s]") && labels.iter().any(|t| t == "stiff"),
            "{f}"
        );
    }
    // A force per force is dimensionless: its Nyquist plot marks -1.
    let (code, _, err) = bondsim(&[
        "response",
        m,
        "--input",
        "push",
        "--output",
        "spring.f",
        "--nyquist",
        &nyq,
    ]);
    assert_eq!(code, Some(0), "{err}");
    assert!(texts(&std::fs::read_to_string(&nyq).unwrap())
        .iter()
        .any(|t| t == "-1"));
    // Wrong combinations.
    let (code, _, err) = bondsim(&["response", m, "--output", "body.v", "--nyquist", &nyq]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--input"), "{err}");
    let (code, _, err) = bondsim(&[
        "response", m, "--input", "push", "--output", "body.v", "--until", "1",
    ]);
    assert_eq!(code, Some(2));
    assert!(
        err.contains("--until sets the span of --step or --impulse"),
        "{err}"
    );
    let (code, _, err) = bondsim(&["response", m, "--input", "body", "--output", "body.v"]);
    assert_eq!(code, Some(1));
    assert!(
        err.contains("is not a source; the model's sources are `push`"),
        "{err}"
    );

    // linearize: the golden JSON of the mass-spring-damper (x' = A x + B u, the states out).
    let (code, out, err) = bondsim(&["linearize", m]);
    assert_eq!(code, Some(0), "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(
        v,
        serde_json::json!({
            "t": 0.0,
            "states": [{"name": "v(body)", "unit": "m/s"}, {"name": "spring.f", "unit": "N"}],
            "inputs": [{"name": "push.f", "unit": "N"}],
            "outputs": [{"name": "v(body)", "unit": "m/s"}, {"name": "spring.f", "unit": "N"}],
            "A": [[-20.0, -100.0], [1000.0, 0.0]],
            "B": [[100.0], [0.0]],
            "C": [[1.0, 0.0], [0.0, 1.0]],
            "D": [[0.0], [0.0]],
            "eliminated": 0,
            "model": "driven-msd",
            "linearization": []
        })
    );
    let (code, out, err) = bondsim(&["linearize", m, "--format", "matlab", "--output", "body.v"]);
    assert_eq!(code, Some(0), "{err}");
    for line in [
        "A = [-2e1 -1e2; 1e3 0e0];",
        "B = [1e2; 0e0];",
        "C = [1e0 0e0];",
        "states = {'v(body)', 'spring.f'};",
        "outputs = {'body.v'};",
    ] {
        assert!(out.contains(line), "{line} in\n{out}");
    }
    let (code, out, err) = bondsim(&["linearize", "models/msd.json", "--at", "0.1"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("\"t\": 0.1"), "{out}");
    let (code, _, err) = bondsim(&["linearize", "models/msd.json", "--at", "1"]);
    assert_eq!(code, Some(1));
    assert!(err.contains("after the end of `free`"), "{err}");
    let (code, _, err) = bondsim(&["linearize", "models/msd.json", "--at", "soon"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("--at takes a time in seconds"), "{err}");
    let (code, out, _) = bondsim(&[
        "linearize",
        "models/msd.json",
        "--at",
        "steady",
        "--analysis",
        "free",
    ]);
    assert_eq!(code, Some(0));
    assert!(out.contains("\"t\": 0.2"), "{out}");
}

/// The model `bondsim generate chain --n N` writes.
fn chain(n: usize) -> bondsim::analysis::Prepared {
    let (code, source, err) = bondsim(&["generate", "chain", "--n", &n.to_string()]);
    assert_eq!(code, Some(0), "{err}");
    prepared(&source)
}

/// The generated chain is fixed at x1 (its spring to the wall) and free at xN, each damper
/// beside its spring (c = (c/k) k: proportional damping). Its stiffness matrix, k times
/// tridiag(-1, 2, -1) with a last diagonal entry of 1, has the eigenvalues
/// 4 k sin^2((2j - 1) pi / (2 (2N + 1))), so w_j = 2 sqrt(k/m) sin((2j - 1) pi / (2 (2N + 1)))
/// and, from m s^2 + (c/k) k_j s + k_j = 0, zeta_j = c w_j / (2 k).
fn chain_closed_form(n: usize, j: usize) -> (f64, f64) {
    let (m, k, c) = (1e-3f64, 1000.0f64, 0.05f64);
    let pi = std::f64::consts::PI;
    let w = 2.0 * (k / m).sqrt() * ((2 * j - 1) as f64 * pi / (2.0 * (2 * n + 1) as f64)).sin();
    (w / (2.0 * pi), c * w / (2.0 * k))
}

fn relative(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// On a chain of 200 masses (402 unknowns) the sparse path's lowest 10 modes are the dense
/// path's to 1e-8 in frequency and damping ratio, and both are the closed form to 1e-9; their
/// shapes are normalised alike (1 J of kinetic energy, the same amplitudes); the modes nearest
/// 100 Hz agree too.
#[test]
fn sparse_and_dense_modes_agree_on_a_chain_and_are_its_closed_form() {
    use linear::{ModeSolver, ModesRequest};
    let n = 200;
    let p = chain(n);
    let op = linear::start_point(&p).unwrap();
    let dense = linear::modes_with(
        &p,
        &op,
        &ModesRequest {
            solver: Some(ModeSolver::Dense),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(dense.complete && dense.modes.len() == n && dense.solver == ModeSolver::Dense);
    let sparse = linear::modes_with(
        &p,
        &op,
        &ModesRequest {
            count: Some(10),
            solver: Some(ModeSolver::Sparse),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(!sparse.complete && sparse.solver == ModeSolver::Sparse);
    assert_eq!(sparse.modes.len(), 10);
    for (j, (d, s)) in dense.modes.iter().zip(&sparse.modes).enumerate() {
        let (hz, zeta) = chain_closed_form(n, j + 1);
        for (what, x, y) in [
            ("frequency", s.natural_hz, d.natural_hz),
            ("zeta", s.damping_ratio, d.damping_ratio),
        ] {
            assert!(
                relative(x, y) < 1e-8,
                "mode {}: {what} {x} against {y}",
                j + 1
            );
        }
        assert!(
            relative(d.natural_hz, hz) < 1e-9,
            "{} vs {hz}",
            d.natural_hz
        );
        assert!(
            relative(d.damping_ratio, zeta) < 1e-9,
            "{} vs {zeta}",
            d.damping_ratio
        );
        assert!(
            relative(s.natural_hz, hz) < 1e-9,
            "{} vs {hz}",
            s.natural_hz
        );
        assert!(
            relative(s.damping_ratio, zeta) < 1e-9,
            "{} vs {zeta}",
            s.damping_ratio
        );
        assert!(s.im > 0.0 && s.quality_factor.is_some());
        // The same normalisation and the same amplitudes, component by component (the ones
        // that carry energy: the rest are rounding of either eigenvector).
        assert_eq!(s.normalised, linear::Normalisation::KineticEnergy);
        assert_eq!(d.normalised, s.normalised);
        let kinetic: f64 = s
            .amplitudes
            .iter()
            .filter(|a| a.variable == "v")
            .map(|a| a.energy)
            .sum();
        assert!((kinetic - 1.0).abs() < 1e-9, "{kinetic}");
        let largest = d.amplitudes.iter().map(|a| a.magnitude).fold(0.0, f64::max);
        for a in d.amplitudes.iter().filter(|a| a.magnitude > 1e-3 * largest) {
            let b = s
                .amplitudes
                .iter()
                .find(|b| b.component == a.component)
                .unwrap_or_else(|| {
                    panic!("mode {}: no {} in the sparse shape", j + 1, a.component)
                });
            assert!(
                relative(b.magnitude, a.magnitude) < 1e-6,
                "mode {}: {} {} against {}",
                j + 1,
                a.component,
                b.magnitude,
                a.magnitude
            );
            let turn = (b.phase_deg - a.phase_deg).rem_euclid(360.0);
            assert!(
                turn.min(360.0 - turn) < 1e-4,
                "{}: {} against {}",
                a.component,
                b.phase_deg,
                a.phase_deg
            );
        }
        // The shapes over the states: phase 0 at the largest entry, on both paths.
        assert!((s.shape[0].1 - 1.0).abs() < 1e-12 && (d.shape[0].1 - 1.0).abs() < 1e-12);
    }
    // A complex shift: the three modes nearest 100 Hz (2.5 Hz apart there).
    let near = |solver| {
        linear::modes_with(
            &p,
            &op,
            &ModesRequest {
                count: Some(3),
                near_hz: 100.0,
                solver: Some(solver),
            },
        )
        .unwrap()
        .modes
    };
    let (d, s) = (near(ModeSolver::Dense), near(ModeSolver::Sparse));
    assert_eq!((d.len(), s.len()), (3, 3));
    for (d, s) in d.iter().zip(&s) {
        assert!(
            relative(s.natural_hz, d.natural_hz) < 1e-8,
            "{} vs {}",
            s.natural_hz,
            d.natural_hz
        );
        assert!(relative(s.damping_ratio, d.damping_ratio) < 1e-8);
        assert!((s.natural_hz - 100.0).abs() < 4.0, "{}", s.natural_hz);
    }
}

/// Beyond the dense path's size `modes` goes sparse on its own: a chain of 5000 masses (10^4
/// states) gives its lowest 20 modes, the closed form to 1e-9; asking for all of them is
/// refused before anything is allocated, naming the size and what to do instead.
#[test]
fn a_long_chains_lowest_modes_come_from_the_sparse_path() {
    let n = 5000;
    let p = chain(n);
    assert!(p.reduced.y_vars.len() > linear::DENSE_LIMIT);
    let op = linear::start_point(&p).unwrap();
    let set = linear::modes_with(&p, &op, &linear::ModesRequest::default()).unwrap();
    assert_eq!(set.solver, linear::ModeSolver::Sparse);
    assert_eq!(
        (set.states, set.modes.len()),
        (2 * n, linear::SPARSE_MODES_COUNT)
    );
    for (j, m) in set.modes.iter().enumerate() {
        let (hz, zeta) = chain_closed_form(n, j + 1);
        assert!(
            relative(m.natural_hz, hz) < 1e-9,
            "mode {}: {} vs {hz}",
            j + 1,
            m.natural_hz
        );
        assert!(
            relative(m.damping_ratio, zeta) < 1e-9,
            "mode {}: {} vs {zeta}",
            j + 1,
            m.damping_ratio
        );
    }
    let all = linear::ModesRequest {
        count: Some(n),
        ..Default::default()
    };
    let e = linear::modes_with(&p, &op, &all).unwrap_err();
    assert!(
        e.contains("of a model with 10000 states need a Krylov basis of")
            && e.contains("ask for fewer (`--count`)")
            && e.contains("`bondsim response`"),
        "{e}"
    );
}

/// A free body makes F_y singular at the default shift 0 (its rigid motion is the eigenvalue
/// 0): the shift moves aside, and the sparse path finds the free mode and the oscillation,
/// w^2 = k (1/m1 + 1/m2), as the dense path does.
#[test]
fn the_sparse_path_finds_a_free_bodys_zero_mode() {
    use linear::{ModeSolver, ModesRequest};
    let p = prepared(
        r#"{ "format": "bondsim/1", "name": "free-pair",
  "nodes": { "a": "translational", "b": "translational" },
  "components": [
    { "name": "m1", "type": "mass", "ports": { "p": "a" }, "m": "10 g" },
    { "name": "m2", "type": "mass", "ports": { "p": "b" }, "m": "30 g" },
    { "name": "k", "type": "spring", "ports": { "p": "a", "n": "b" }, "k": "1000 N/m" } ] }"#,
    );
    let op = linear::start_point(&p).unwrap();
    let w = (1000.0f64 * (1.0 / 0.01 + 1.0 / 0.03)).sqrt();
    let hz = w / (2.0 * std::f64::consts::PI);
    for solver in [ModeSolver::Dense, ModeSolver::Sparse] {
        let set = linear::modes_with(
            &p,
            &op,
            &ModesRequest {
                solver: Some(solver),
                count: Some(2),
                ..Default::default()
            },
        )
        .unwrap();
        let m = &set.modes;
        assert_eq!(m.len(), 2, "{solver:?}");
        assert!(
            m[0].re.abs() + m[0].im.abs() < 1e-9 * w,
            "{solver:?}: {:?}",
            m[0]
        );
        assert!(
            relative(m[1].natural_hz, hz) < 1e-9,
            "{solver:?}: {} vs {hz}",
            m[1].natural_hz
        );
        assert!(m[1].damping_ratio.abs() < 1e-9, "{solver:?}");
        assert!(set.complete, "{solver:?}");
    }
}

/// `bondsim modes` from the command line: the header says which modes and how; a mode's
/// line shows at most 12 amplitudes and counts the rest; bad flags are usage errors.
#[test]
fn modes_from_the_command_line_say_which_modes_they_show() {
    let dir = Scratch::new("modes");
    let model = dir.join("chain.json");
    let m = model.to_str().unwrap();
    let (code, _, err) = bondsim(&["generate", "chain", "--n", "1001", "--out", m]);
    assert_eq!(code, Some(0), "{err}");
    let (code, out, err) = bondsim(&["modes", m, "--count", "3"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        out.starts_with("chain-1001: the 3 lowest modes about the start point, of 2002 states (sparse shift-invert;"),
        "{out}"
    );
    let lines: Vec<&str> = out.lines().filter(|l| l.contains("= 1 J)")).collect();
    assert_eq!(lines.len(), 3, "{out}");
    assert!(
        lines
            .iter()
            .all(|l| l.ends_with("and 1990 more (`--json` has every one)")),
        "{out}"
    );
    let (code, out, err) = bondsim(&["modes", m, "--count", "2", "--near", "100", "--json"]);
    assert_eq!(code, Some(0), "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["solver"], "sparse");
    assert_eq!(v["complete"], false);
    assert_eq!(v["modes"].as_array().unwrap().len(), 2);
    assert_eq!(v["modes"][0]["amplitudes"].as_array().unwrap().len(), 2002);
    let (code, _, err) = bondsim(&["modes", m, "--count", "0"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--count must be at least 1"), "{err}");
    let (code, _, err) = bondsim(&["modes", m, "--near", "inf"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--near is a frequency in Hz"), "{err}");
    // A small model lists every mode, as before.
    let (code, out, _) = bondsim(&["modes", "models/msd.json"]);
    assert_eq!(code, Some(0));
    assert!(
        out.starts_with("mass-spring-damper: modes about the start point (2 states)\n"),
        "{out}"
    );
}

/// A motor stores energy in its rotor (J w^2/2): the clipper's modes are scaled to 1 J of
/// kinetic energy counting the rotor and the cutter, and its free (rigid-body) mode, which
/// stores none, is not scaled to energy at all.
#[test]
fn the_clippers_modes_count_the_rotors_kinetic_energy() {
    let (code, out, err) = bondsim(&["modes", "models/clipper/ch5.json", "--json"]);
    assert_eq!(code, Some(0), "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let modes = v["modes"].as_array().unwrap();
    assert!(modes[0]["natural_hz"].as_f64().unwrap() < 1e-9);
    assert_eq!(modes[0]["normalised"], "largest");
    let m = &modes[1];
    assert_eq!(m["normalised"], "kinetic_energy");
    let amp = |c: &str, var: &str| {
        m["amplitudes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|a| a["component"] == c && a["variable"] == var)
            .unwrap()["magnitude"]
            .as_f64()
            .unwrap()
    };
    // J = 2.7e-7 kg*m^2, m = 3 g (models/clipper/ch5.json).
    let kinetic =
        0.5 * 2.7e-7 * amp("motor", "w").powi(2) + 0.5 * 0.003 * amp("cutter", "v").powi(2);
    assert!((kinetic - 1.0).abs() < 1e-9, "{kinetic}");
}

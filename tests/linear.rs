//! Linear analysis against closed forms: modes, and frequency responses to 1e-9.

use bondsim::analysis::linear;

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
    #[path = "common/mod.rs"]
    mod common;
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

//! The electrical kinds shipped inside the binary (`library/electrical.json`) against closed
//! forms: coupled inductors, a transformer with magnetizing inductance, a swept sine.

mod common;
use bondsim::analysis::transient::Outcome;
use common::column;

fn run(source: &str, outputs: &[&str]) -> Outcome {
    common::run_first(&common::compile_text(source), outputs)
}

#[test]
fn coupled_inductors_induce_m_di1_dt_in_an_open_secondary_and_share_flux_when_loaded() {
    // i1 = sin(2 t) A forced through the primary, the secondary closed by R = 3 ohm:
    // L2 di2/dt + M di1/dt + R i2 = 0, so i2 is the response of a first-order lag to
    // -M di1/dt = -2 M cos(2 t); with L2 = 0.5 H, M = 0.2 H, tau = L2/R:
    // i2(t) = -(2 M/L2) * (a cos(2t) + 2 sin(2t) - a e^(-a t)) / (a^2 + 4), a = R/L2.
    let o = run(
        r#"{ "format": "bondsim/1", "name": "coupled",
      "components": [
        { "name": "drive", "type": "current_source", "ports": { "p": "a" }, "I": "1 A*sin(2 rad/s*t)" },
        { "name": "k", "type": "coupled_inductors", "ports": { "p1": "a", "p2": "b" }, "L1": "1 H", "L2": "0.5 H", "M": "0.2 H" },
        { "name": "load", "type": "resistor", "ports": { "p": "b" }, "R": "3 ohm" }
      ],
      "analyses": [ { "name": "run", "type": "transient", "stop": "5 s", "step": "10 ms", "rtol": 1e-10, "atol": 1e-12,
        "outputs": ["k.i1", "k.i2", "k.v2", "load.i"] } ] }"#,
        &["k.i1", "k.i2", "k.v2", "load.i"],
    );
    let (m, l2, r) = (0.2f64, 0.5f64, 3.0f64);
    let a = r / l2;
    for (k, t) in o.times.iter().enumerate() {
        let i1 = column(&o, "k.i1")[k];
        assert!((i1 - (2.0 * t).sin()).abs() < 1e-8, "t = {t}: i1 {i1}");
        let exact = -(2.0 * m / l2)
            * (a * (2.0 * t).cos() + 2.0 * (2.0 * t).sin() - a * (-a * t).exp())
            / (a * a + 4.0);
        let i2 = column(&o, "k.i2")[k];
        assert!(
            (i2 - exact).abs() < 1e-7,
            "t = {t}: i2 {i2} against {exact}"
        );
        // The load's current is the secondary's, and its voltage the secondary's.
        assert!((column(&o, "load.i")[k] + i2).abs() < 1e-9);
        assert!((column(&o, "k.v2")[k] + r * i2).abs() < 1e-7);
    }
}

#[test]
fn a_magnetized_transformer_divides_the_voltage_and_draws_its_magnetizing_current() {
    // v1 = 10 sin(t) V, n = 2 into 4 ohm: v2 = v1/2, i2 = -v2/4 into the secondary's p, and
    // the primary draws i1 = im1 - i2/n with im1 = (10/Lm1) (1 - cos t), Lm1 = 5 H.
    let o = run(
        r#"{ "format": "bondsim/1", "name": "transformer",
      "components": [
        { "name": "mains", "type": "voltage_source", "ports": { "p": "a" }, "V": "10 V*sin(1 rad/s*t)" },
        { "name": "tr", "type": "magnetized_transformer", "ports": { "p1": "a", "p2": "b" }, "n": 2, "Lm1": "5 H" },
        { "name": "load", "type": "resistor", "ports": { "p": "b" }, "R": "4 ohm" }
      ],
      "analyses": [ { "name": "run", "type": "transient", "stop": "6 s", "step": "10 ms", "rtol": 1e-10, "atol": 1e-12,
        "outputs": ["tr.v2", "tr.i1", "tr.im1", "load.i"] } ] }"#,
        &["tr.v2", "tr.i1", "tr.im1", "load.i"],
    );
    for (k, t) in o.times.iter().enumerate() {
        let v1 = 10.0 * t.sin();
        assert!((column(&o, "tr.v2")[k] - v1 / 2.0).abs() < 1e-9, "t = {t}");
        let im = 2.0 * (1.0 - t.cos());
        assert!((column(&o, "tr.im1")[k] - im).abs() < 1e-7, "t = {t}");
        let load = v1 / 2.0 / 4.0;
        assert!((column(&o, "load.i")[k] - load).abs() < 1e-9, "t = {t}");
        assert!(
            (column(&o, "tr.i1")[k] - (im + load / 2.0)).abs() < 1e-7,
            "t = {t}"
        );
    }
}

#[test]
fn a_swept_sine_integrates_its_frequency_into_its_phase() {
    // f = 1 Hz + 2 Hz/s*t: phi = 2 pi (t + t^2), v = 3 sin(phi) V.
    let o = run(
        r#"{ "format": "bondsim/1", "name": "chirp",
      "components": [
        { "name": "sweep", "type": "swept_voltage_source", "ports": { "p": "a" }, "V": "3 V", "f": "1 Hz + 2 Hz/s*t" },
        { "name": "load", "type": "resistor", "ports": { "p": "a" }, "R": "1 ohm" }
      ],
      "analyses": [ { "name": "run", "type": "transient", "stop": "2 s", "step": "1 ms", "rtol": 1e-10, "atol": 1e-12,
        "outputs": ["sweep.v", "sweep.phi", "sweep.power"] } ] }"#,
        &["sweep.v", "sweep.phi", "sweep.power"],
    );
    for (k, t) in o.times.iter().enumerate() {
        let phi = 2.0 * std::f64::consts::PI * (t + t * t);
        assert!((column(&o, "sweep.phi")[k] - phi).abs() < 1e-6, "t = {t}");
        let v = 3.0 * phi.sin();
        assert!((column(&o, "sweep.v")[k] - v).abs() < 1e-5, "t = {t}");
        // A source's power is what it delivers: v^2/R into the load.
        assert!(
            (column(&o, "sweep.power")[k] - v * v).abs() < 1e-4,
            "t = {t}"
        );
    }
}

#[test]
fn a_saturating_inductor_follows_its_flux_law_and_a_diode_its_exponential_and_linear_branches() {
    // i = 2 A/s * t through the inductor: v = (Linf + (Lzer - Linf)/(1 + (i/Ipar)^2))*di/dt.
    // The diode across 0..1 V: i = Ids*(exlin(v/Vt) - 1) + v/R, exlin linear above Maxexp.
    let o = run(
        r#"{ "format": "bondsim/1", "name": "nonlinear",
      "components": [
        { "name": "ramp", "type": "current_source", "ports": { "p": "a" }, "I": "2 A/s*t" },
        { "name": "choke", "type": "saturating_inductor", "ports": { "p": "a" }, "Lzer": "2 H", "Linf": "0.5 H", "Ipar": "1 A" },
        { "name": "sweep", "type": "voltage_source", "ports": { "p": "b" }, "V": "1 V/s*t" },
        { "name": "d", "type": "diode", "ports": { "p": "b" } }
      ],
      "analyses": [ { "name": "run", "type": "transient", "stop": "1 s", "step": "10 ms", "rtol": 1e-10, "atol": 1e-12,
        "outputs": ["choke.v", "choke.i", "d.i"] } ] }"#,
        &["choke.v", "choke.i", "d.i"],
    );
    let (ids, vt, maxexp, r) = (1e-6f64, 0.04f64, 15.0f64, 1e8f64);
    for (k, t) in o.times.iter().enumerate() {
        let i = 2.0 * t;
        let v = (0.5 + 1.5 / (1.0 + i * i)) * 2.0;
        let got = column(&o, "choke.v")[k];
        assert!((got - v).abs() < 1e-6, "t = {t}: {got} against {v}");
        let x = t / vt;
        let exlin = if x <= maxexp {
            x.exp()
        } else {
            maxexp.exp() * (1.0 + x - maxexp)
        };
        let id = ids * (exlin - 1.0) + t / r;
        let got = column(&o, "d.i")[k];
        assert!(
            (got - id).abs() < 1e-9 * id.abs().max(1e-6),
            "t = {t}: {got} against {id}"
        );
    }
}

#[test]
fn prescribed_positions_angles_and_accelerations_move_masses_as_written_and_report_the_force() {
    // x = 0.1 m*sin(2 t) on a 2 kg mass: the source's force is m*x'' = -0.8 N*sin(2 t).
    // der(w) = 3 rad/s^2 from 1 rad/s on a 0.5 kg*m^2 inertia: w = 1 + 3 t, torque 1.5 N*m.
    let o = run(
        r#"{ "format": "bondsim/1", "name": "prescribed",
      "nodes": { "x": "translational", "r": "rotational", "x2": "translational", "r2": "rotational" },
      "components": [
        { "name": "shaker", "type": "position_source", "ports": { "p": "x" }, "s": "0.1 m*sin(2 rad/s*t)" },
        { "name": "body", "type": "mass", "ports": { "p": "x" }, "m": "2 kg" },
        { "name": "spin", "type": "angular_acceleration_source", "ports": { "p": "r" }, "a": "3 rad/s^2", "w0": "1 rad/s" },
        { "name": "wheel", "type": "inertia", "ports": { "p": "r" }, "J": "0.5 kg*m^2" },
        { "name": "push", "type": "acceleration_source", "ports": { "p": "x2" }, "a": "-2 m/s^2", "v0": "4 m/s" },
        { "name": "cart", "type": "mass", "ports": { "p": "x2" }, "m": "1 kg" },
        { "name": "turn", "type": "angle_source", "ports": { "p": "r2" }, "phi_ref": "0.5 rad/s^2*t^2" },
        { "name": "rotor", "type": "inertia", "ports": { "p": "r2" }, "J": "2 kg*m^2" }
      ],
      "analyses": [ { "name": "run", "type": "transient", "stop": "3 s", "step": "10 ms", "rtol": 1e-10, "atol": 1e-12,
        "outputs": ["shaker.x", "body.v", "shaker.f", "wheel.w", "spin.tau", "cart.v", "push.f", "rotor.w", "turn.tau"] } ] }"#,
        &[
            "shaker.x", "body.v", "shaker.f", "wheel.w", "spin.tau", "cart.v", "push.f", "rotor.w",
            "turn.tau",
        ],
    );
    for (k, t) in o.times.iter().enumerate() {
        assert!(
            (column(&o, "shaker.x")[k] - 0.1 * (2.0 * t).sin()).abs() < 1e-9,
            "t = {t}"
        );
        assert!(
            (column(&o, "body.v")[k] - 0.2 * (2.0 * t).cos()).abs() < 1e-7,
            "t = {t}"
        );
        let f = column(&o, "shaker.f")[k];
        assert!(
            (f + 0.8 * (2.0 * t).sin()).abs() < 1e-5,
            "t = {t}: force {f}"
        );
        assert!(
            (column(&o, "wheel.w")[k] - (1.0 + 3.0 * t)).abs() < 1e-7,
            "t = {t}"
        );
        assert!((column(&o, "spin.tau")[k] - 1.5).abs() < 1e-7, "t = {t}");
        // v = 4 - 2 t on 1 kg (force -2 N); phi = t^2/2 on 2 kg*m^2 (w = t, torque 2 N*m).
        assert!(
            (column(&o, "cart.v")[k] - (4.0 - 2.0 * t)).abs() < 1e-7,
            "t = {t}"
        );
        assert!((column(&o, "push.f")[k] + 2.0).abs() < 1e-7, "t = {t}");
        assert!((column(&o, "rotor.w")[k] - t).abs() < 1e-7, "t = {t}");
        assert!((column(&o, "turn.tau")[k] - 2.0).abs() < 1e-6, "t = {t}");
    }
}

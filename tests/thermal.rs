//! The thermal domain and the kinds shipped inside the binary: closed forms, the heat balance
//! across the electro-thermal pseudo-bond, and `noEvent`.

mod common;
use bondsim::analysis::transient::Outcome;
use bondsim::analysis::Prepared;
use common::{column, compile_text};

fn run(p: &Prepared, outputs: &[&str]) -> Outcome {
    common::run_first(p, outputs)
}

#[test]
fn a_heated_body_approaches_its_steady_temperature_by_the_closed_form() {
    // 2 W into a 30 J/K body tied to a 300 K ambient through 0.5 W/K: T = 300 + 4*(1 - e^(-t/60)).
    let p = compile_text(
        r#"{ "format": "bondsim/1", "name": "heated-body",
      "nodes": { "body": "thermal", "air": "thermal" },
      "components": [
        { "name": "heater", "type": "heat_flow_source", "ports": { "p": "body" }, "Q": "2 W" },
        { "name": "mass", "type": "heat_capacitor", "ports": { "p": "body" }, "C": "30 J/K", "T0": "300 K" },
        { "name": "wall", "type": "thermal_conductor", "ports": { "p": "body", "n": "air" }, "G": "0.5 W/K" },
        { "name": "ambient", "type": "fixed_temperature", "ports": { "p": "air" }, "T": "300 K" }
      ],
      "analyses": [ { "name": "warm", "type": "transient", "stop": "300 s", "step": "1 s", "rtol": 1e-10, "atol": 1e-10,
        "outputs": ["mass.T", "wall.Q_flow", "ambient.Q_flow", "heater.T"] } ] }"#,
    );
    let o = run(&p, &["mass.T", "wall.Q_flow", "ambient.Q_flow", "heater.T"]);
    let (t, q_wall, q_ambient, t_heater) = (
        column(&o, "mass.T"),
        column(&o, "wall.Q_flow"),
        column(&o, "ambient.Q_flow"),
        column(&o, "heater.T"),
    );
    for (k, time) in o.times.iter().enumerate() {
        let exact = 300.0 + 4.0 * (1.0 - (-time / 60.0).exp());
        assert!(
            (t[k] - exact).abs() < 1e-5,
            "t = {time}: {} against {exact}",
            t[k]
        );
        // Through-sum at the ambient node: what the wall brings, the boundary takes away.
        assert!((q_wall[k] + q_ambient[k]).abs() < 1e-9, "t = {time}");
        assert!((q_wall[k] - 0.5 * (t[k] - 300.0)).abs() < 1e-9);
        assert_eq!(t_heater[k], t[k]);
    }
}

#[test]
fn a_resistors_loss_leaves_through_its_heat_port_and_its_resistance_follows_the_temperature() {
    // 10 V across 10 ohm at T_ref = 300 K with alpha = 0.01 1/K, cooled through 1 W/K to 300 K:
    // P = v^2/(R*(1 + alpha*P/G)), so P = (sqrt(1 + 4*alpha*v^2/(R*G)) - 1)/(2*alpha/G) = 9.1608 W.
    let p = compile_text(
        r#"{ "format": "bondsim/1", "name": "heated-resistor",
      "nodes": { "hot": "thermal", "air": "thermal" },
      "components": [
        { "name": "supply", "type": "voltage_source", "ports": { "p": "a" }, "V": "10 V" },
        { "name": "r", "type": "resistor", "ports": { "p": "a", "heat": "hot" }, "R": "10 ohm", "alpha": "0.01 1/K", "T_ref": "300 K" },
        { "name": "g", "type": "thermal_conductor", "ports": { "p": "hot", "n": "air" }, "G": "1 W/K" },
        { "name": "ambient", "type": "fixed_temperature", "ports": { "p": "air" }, "T": "300 K" }
      ],
      "analyses": [ { "name": "on", "type": "transient", "stop": "1 s", "step": "0.5 s",
        "outputs": ["r.power", "r.LossPower", "g.Q_flow", "supply.power", "r.i"] } ] }"#,
    );
    let o = run(
        &p,
        &["r.power", "r.LossPower", "g.Q_flow", "supply.power", "r.i"],
    );
    let exact = ((1.0f64 + 4.0 * 0.01 * 100.0 / 10.0).sqrt() - 1.0) / (2.0 * 0.01);
    for k in 0..o.times.len() {
        let p_r = column(&o, "r.power")[k];
        assert!((p_r - exact).abs() < 1e-9 * exact, "{p_r} against {exact}");
        assert_eq!(column(&o, "r.LossPower")[k], p_r);
        // Energy crosses the pseudo-bond whole: electrical power in = heat flow out.
        assert!((column(&o, "g.Q_flow")[k] - p_r).abs() < 1e-9 * exact);
        assert!((column(&o, "supply.power")[k] - p_r).abs() < 1e-9 * exact);
        let i = column(&o, "r.i")[k];
        assert!((10.0 * i - p_r).abs() < 1e-9 * exact);
    }
}

#[test]
fn no_event_keeps_a_kink_out_of_the_event_list_and_changes_no_value() {
    let model = |law: &str| {
        format!(
            r#"{{ "format": "bondsim/1", "name": "kink",
          "definitions": {{ "rectifying_load": {{
            "ports": {{ "p": "electrical" }},
            "variables": {{ "i": {{ "unit": "A" }} }},
            "equations": [ "i = {law}", "p.i = i" ] }} }},
          "components": [
            {{ "name": "s", "type": "voltage_source", "ports": {{ "p": "a" }}, "V": "1 V*sin(2*pi*1 Hz*t)" }},
            {{ "name": "c", "type": "capacitor", "ports": {{ "p": "a", "n": "b" }}, "C": "1 F" }},
            {{ "name": "load", "type": "rectifying_load", "ports": {{ "p": "b" }} }}
          ],
          "analyses": [ {{ "name": "run", "type": "transient", "stop": "2 s", "step": "10 ms", "outputs": ["load.i"] }} ] }}"#
        )
    };
    let with_events = compile_text(&model("max(p.v, 0)*(1 A/V)"));
    let without = compile_text(&model("noEvent(max(p.v, 0))*(1 A/V)"));
    let modes = |p: &Prepared| {
        bondsim::solver::system::CompiledDae::new(&p.reduced, &[])
            .unwrap()
            .mode_count()
    };
    assert_eq!(modes(&with_events), 1);
    assert_eq!(modes(&without), 0);
    let (a, b) = (run(&with_events, &["load.i"]), run(&without, &["load.i"]));
    let (a, b) = (column(&a, "load.i"), column(&b, "load.i"));
    let worst = a
        .iter()
        .zip(&b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    assert!(worst < 1e-4, "{worst:e}");
    assert!(a.iter().any(|x| *x > 0.1), "the load conducts");
}

#[test]
fn a_damper_and_a_motor_send_their_losses_into_their_heat_ports() {
    // 2 N through a damper of 4 N*s/m: v = 0.5 m/s, 1 W into a 10 J/K body from 300 K.
    let p = compile_text(
        r#"{ "format": "bondsim/1", "name": "warm-damper",
      "nodes": { "x": "translational", "body": "thermal" },
      "components": [
        { "name": "push", "type": "force_source", "ports": { "p": "x" }, "F": "2 N" },
        { "name": "d", "type": "damper", "ports": { "p": "x", "heat": "body" }, "c": "4 N*s/m" },
        { "name": "case", "type": "heat_capacitor", "ports": { "p": "body" }, "C": "10 J/K", "T0": "300 K" }
      ],
      "analyses": [ { "name": "run", "type": "transient", "stop": "10 s", "step": "0.1 s", "outputs": ["case.T", "d.power"] } ] }"#,
    );
    let o = run(&p, &["case.T", "d.power"]);
    for (k, t) in o.times.iter().enumerate() {
        assert!((column(&o, "d.power")[k] - 1.0).abs() < 1e-9);
        assert!(
            (column(&o, "case.T")[k] - (300.0 + t / 10.0)).abs() < 1e-6,
            "t = {t}"
        );
    }
    // A motor running up: the heat flowing into its case is its copper and friction loss.
    let p = compile_text(
        r#"{ "format": "bondsim/1", "name": "warm-motor",
      "nodes": { "rotor": "rotational", "case": "thermal" },
      "components": [
        { "name": "supply", "type": "voltage_source", "ports": { "p": "a" }, "V": "12 V" },
        { "name": "m", "type": "dc_motor", "ports": { "p": "a", "shaft": "rotor", "heat": "case" },
          "R": "2 ohm", "L": "1 mH", "K": "0.05 V*s/rad", "J": "1e-5 kg*m^2", "B": "1e-5 N*m*s/rad", "Tc": "0 N*m" },
        { "name": "load", "type": "inertia", "ports": { "p": "rotor" }, "J": "1e-4 kg*m^2" },
        { "name": "housing", "type": "heat_capacitor", "ports": { "p": "case" }, "C": "50 J/K", "T0": "293.15 K" }
      ],
      "analyses": [ { "name": "run", "type": "transient", "stop": "0.5 s", "step": "5 ms",
        "outputs": ["m.p_copper", "m.p_friction", "housing.p.Q_flow", "housing.T"] } ] }"#,
    );
    let o = run(
        &p,
        &[
            "m.p_copper",
            "m.p_friction",
            "housing.p.Q_flow",
            "housing.T",
        ],
    );
    let mut heated = false;
    for k in 0..o.times.len() {
        let loss = column(&o, "m.p_copper")[k] + column(&o, "m.p_friction")[k];
        let q = column(&o, "housing.p.Q_flow")[k];
        assert!(
            (q - loss).abs() < 1e-9 * loss.abs().max(1.0),
            "{q} against {loss}"
        );
        heated |= column(&o, "housing.T")[k] > 293.2;
    }
    assert!(heated, "the housing warms");
}

#[test]
fn a_thermal_resistor_and_a_convection_are_the_conductor_written_otherwise_and_radiation_settles_at_its_fourth_power_law(
) {
    let body = |wall: &str| {
        format!(
            r#"{{ "format": "bondsim/1", "name": "walls",
          "nodes": {{ "body": "thermal", "air": "thermal" }},
          "components": [
            {{ "name": "heater", "type": "heat_flow_source", "ports": {{ "p": "body" }}, "Q": "2 W" }},
            {{ "name": "mass", "type": "heat_capacitor", "ports": {{ "p": "body" }}, "C": "30 J/K", "T0": "300 K" }},
            {wall},
            {{ "name": "ambient", "type": "fixed_temperature", "ports": {{ "p": "air" }}, "T": "300 K" }}
          ],
          "analyses": [ {{ "name": "warm", "type": "transient", "stop": "300 s", "step": "1 s", "rtol": 1e-10, "atol": 1e-10,
            "outputs": ["mass.T"] }} ] }}"#
        )
    };
    for wall in [
        r#"{ "name": "wall", "type": "thermal_resistor", "ports": { "p": "body", "n": "air" }, "R": "2 K/W" }"#,
        r#"{ "name": "wall", "type": "convection", "ports": { "p": "body", "n": "air" }, "Gc": "0.5 W/K" }"#,
    ] {
        let o = run(&compile_text(&body(wall)), &["mass.T"]);
        for (k, time) in o.times.iter().enumerate() {
            let exact = 300.0 + 4.0 * (1.0 - (-time / 60.0).exp());
            assert!(
                (column(&o, "mass.T")[k] - exact).abs() < 1e-6,
                "{wall}: t = {time}"
            );
        }
    }
    // 2 W radiated from a 0.1 J/K body through Gr = 0.01 m^2 to 300 K:
    // at rest, Gr*sigma*(T^4 - 300^4) = 2 W.
    let o = run(
        &compile_text(&body(
            r#"{ "name": "wall", "type": "body_radiation", "ports": { "p": "body", "n": "air" }, "Gr": "0.01 m^2" }"#,
        ).replace("\"C\": \"30 J/K\"", "\"C\": \"0.1 J/K\"")),
        &["mass.T"],
    );
    let sigma = 5.670374419e-8;
    let exact = (300f64.powi(4) + 2.0 / (0.01 * sigma)).powf(0.25);
    let last = *column(&o, "mass.T").last().unwrap();
    assert!((last - exact).abs() < 1e-6, "{last} against {exact}");
}

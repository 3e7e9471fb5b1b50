"""The Python API gives what the CLI gives for the same request, to the last digit, and reports a
model's mistakes as `ModelError` with the diagnostics `bondsim check --json` lists."""

import csv
import dataclasses
import math

import numpy as np
import pytest

import bondsim
from conftest import CLIPPER, ROOT


@pytest.fixture(scope="module")
def clipper():
    return bondsim.load(CLIPPER)


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array([[float(x) for x in r] for r in rows[1:]])


def test_run_equals_the_cli_to_the_last_digit(clipper, bondsim_cli, tmp_path):
    out = tmp_path / "steady.csv"
    report = bondsim_cli(
        "run", CLIPPER, "--analysis", "steady", "--variant", "no_springs", "--set", "V=5 V",
        "--csv", out, "--json", json_out=True,
    )
    r = clipper.run("steady", variant="no_springs", set={"V": "5 V"})
    header, table = read_csv(out)
    assert header == ["t [s]"] + [f"{c} [{r.units[c]}]" for c in r.columns]
    assert r.columns == ["supply.power", "motor.w", "cutter.v", "yoke.fx"]
    assert r.units == {"t": "s", "supply.power": "W", "motor.w": "rad/s", "cutter.v": "m/s", "yoke.fx": "N"}
    assert r.time.dtype == np.float64 and len(r.time) == len(table) > 1000
    # Bit for bit: the same samples, not merely close ones.
    assert np.array_equal(r.time, table[:, 0])
    for k, c in enumerate(r.columns):
        assert np.array_equal(r.outputs[c], table[:, k + 1]), c
    assert r.measures == report["measures"]
    assert list(r.measures) == ["P", "f", "I", "P_motor", "P_guard", "P_slot"]
    assert r.measure_info["P"].unit == "W" and r.measure_info["f"].unit == "Hz"
    assert r.periodic["method"] == "shooting" and r.periodic["settled"]
    # Physics: at periodic steady state the supply's mean power is what the motor, the guard
    # and the slot take (the yoke, the cutter and the springs store and return).
    m = r.measures
    assert m["P"] == pytest.approx(m["P_motor"] + m["P_guard"] + m["P_slot"], rel=1e-6)


def test_a_number_is_in_si_units_and_gives_the_text_value(clipper):
    as_text = clipper.run("steady", set={"V": "5 V", "m": "3.5 g"})
    as_number = clipper.run("steady", set={"V": 5, "m": 3.5e-3})
    assert as_number.measures == as_text.measures
    assert np.array_equal(as_number.outputs["motor.w"], as_text.outputs["motor.w"])


def test_audit_equals_the_cli(clipper, bondsim_cli):
    report = bondsim_cli(
        "run", CLIPPER, "--analysis", "steady", "--variant", "springs", "--audit", "--json",
        json_out=True,
    )
    r = clipper.run("steady", variant="springs", audit=True)
    cli = report["audit"]
    assert r.audit is not None and r.audit.variant == "springs"
    assert [a.component for a in r.audit.lines] == [line["component"] for line in cli["lines"]]
    assert [a.power for a in r.audit.lines] == [line["power"] for line in cli["lines"]]
    assert (r.audit.supplied, r.audit.taken, r.audit.balance) == (
        cli["supplied"], cli["taken"], cli["balance"],
    )
    assert r.measures == report["measures"]
    # Where the power goes: every share adds up to the whole, the sources' 100 % on top.
    shares = sum(a.share for a in r.audit.lines if a.role != "supplies")
    assert shares == pytest.approx(100.0, abs=1e-6)
    df = r.audit.to_pandas()
    assert list(df["component"]) == [a.component for a in r.audit.lines]
    assert clipper.run("steady").audit is None


def test_to_pandas_has_the_samples_and_units(clipper):
    r = clipper.run("steady")
    df = r.to_pandas()
    assert list(df.columns) == ["t"] + r.columns
    assert np.array_equal(df["motor.w"].to_numpy(), r.outputs["motor.w"])
    assert df.attrs["units"]["supply.power"] == "W"


def test_check_lists_what_the_cli_lists(bondsim_cli, tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(
        '{\n  "format": "bondsim/1",\n  "name": "rc",\n  "nodes": { "a": "electrical" },\n'
        '  "components": [\n'
        '    { "name": "R1", "type": "resistor", "ports": { "p": "a", "n": "ground" }, "Rr": "5 ohm" }\n'
        "  ]\n}\n"
    )
    cli = bondsim_cli("check", bad, "--json", json_out=True, expect=1)
    m = bondsim.load(bad)
    found = m.check()
    assert [dataclasses.asdict(d) for d in found] == [
        {
            "code": d["code"], "severity": d["severity"], "message": d["message"],
            "path": d.get("path"), "line": d.get("line"), "column": d.get("column"),
            "help": d.get("help"), "notes": tuple(d.get("notes", ())), "file": d.get("file"),
        }
        for d in cli["diagnostics"]
    ]
    first = found[0]
    assert (first.code, first.severity, first.path, first.line) == (
        "E110", "error", "components[0].Rr", 6,
    )
    assert "did you mean `R`" in first.help
    with pytest.raises(bondsim.ModelError) as e:
        m.run()
    assert [d.code for d in e.value.diagnostics] == [d.code for d in found if d.severity == "error"]
    assert "E110" in str(e.value)


def test_a_valid_model_checks_clean(clipper):
    assert [d for d in clipper.check() if d.severity == "error"] == []
    assert clipper.name == "clipper-ch5"
    assert clipper.variants == ["springs", "no_springs"]
    assert clipper.analyses["steady"] == "transient" and clipper.analyses["at_f"] == "target"
    assert clipper.parameters["f_res"] == "100 Hz"


def test_mistakes_in_a_call_are_model_errors(clipper):
    with pytest.raises(bondsim.ModelError, match="no analysis `stedy`"):
        clipper.run("stedy")
    with pytest.raises(bondsim.ModelError, match="is a target: Model.run does not run it") as e:
        clipper.run("at_f")
    assert e.value.diagnostics[0].help == 'call Model.target("at_f")'
    with pytest.raises(bondsim.ModelError, match="no variant `sprigs`"):
        clipper.run("steady", variant="sprigs")
    with pytest.raises(bondsim.ModelError, match="no top-level parameter `Vx`"):
        clipper.run("steady", set={"Vx": "5 V"})
    with pytest.raises(TypeError, match="give text with a unit"):
        clipper.run("steady", set={"V": [5]})
    with pytest.raises(bondsim.ModelError, match="cannot read"):
        bondsim.load(ROOT / "models" / "no-such-model.json")


def test_target_equals_the_cli(clipper, bondsim_cli):
    report = bondsim_cli("run", CLIPPER, "--analysis", "at_f", "--json", json_out=True)
    results = clipper.target("at_f")
    assert [t.variant for t in results] == ["no_springs", "springs"]
    for t in results:
        assert t.converged and t.parameter == "V" and t.unit == "V"
        assert t.value == report["measures"][f"{t.variant}.V"]
        for name, value in t.measures.items():
            assert value == report["measures"][f"{t.variant}.{name}"], name
        # The target's goal: the rotation frequency is the drive frequency, 100 Hz.
        assert t.measures["f"] == pytest.approx(100.0, rel=1e-6)


def test_sweep_equals_the_cli_table(clipper, bondsim_cli, tmp_path):
    bondsim_cli("run", CLIPPER, "--analysis", "sweep_Tc", "--out", tmp_path)
    with open(tmp_path / "sweep_Tc.csv", newline="") as f:
        rows = list(csv.reader(f))
    table = clipper.sweep("sweep_Tc")
    assert [f"{c} [{table.units[c]}]" if table.units[c] else c for c in table.columns] == rows[0]
    assert len(table) == len(rows) - 1 == 12
    for mine, theirs in zip(table.rows, rows[1:]):
        assert mine[0] == theirs[0]
        assert list(mine[1:]) == [float(x) for x in theirs[1:]]
    # The saving of the springs at 100 Hz falls as the motor's friction rises (docs/clipper.md).
    p_none = table.column("P", "no_springs")
    p_springs = table.column("P", "springs")
    saving = 1 - p_springs / p_none
    assert np.all(saving > 0.05) and np.all(np.diff(saving) < 0)
    assert list(table.to_pandas().columns) == table.columns


def test_equations_and_drawings_are_the_cli_s(clipper, bondsim_cli):
    assert clipper.equations(reduced=True) == bondsim_cli("equations", CLIPPER, "--reduced")
    assert clipper.equations() == bondsim_cli("equations", CLIPPER)
    for view in ["circuit", "impedance", "bondgraph", "mechanical"]:
        svg = clipper.draw(view)
        assert svg._repr_svg_() == bondsim_cli("draw", CLIPPER, "--view", view, "--svg", "-")
        assert svg.text.startswith("<svg")
    with pytest.raises(ValueError, match="no view `schematic`"):
        clipper.draw("schematic")


def test_modes_equal_the_cli_and_the_physics(bondsim_cli):
    msd = ROOT / "models" / "msd.json"
    cli = bondsim_cli("modes", msd, "--json", json_out=True)
    modes = bondsim.load(msd).modes()
    assert len(modes) == len(cli["modes"]) == 1
    mine, theirs = modes[0], cli["modes"][0]
    assert (mine.natural_hz, mine.damping_ratio, mine.re, mine.im) == (
        theirs["natural_hz"], theirs["damping_ratio"], theirs["re"], theirs["im"],
    )
    # m = 10 g, k = 1000 N/m, c = 0.2 N*s/m: f_n = sqrt(k/m)/(2 pi), zeta = c/(2 sqrt(k m)).
    assert mine.natural_hz == pytest.approx(math.sqrt(1000 / 0.01) / (2 * math.pi), rel=1e-12)
    assert mine.damping_ratio == pytest.approx(0.2 / (2 * math.sqrt(1000 * 0.01)), rel=1e-12)


def test_response_equals_the_cli_and_the_physics(bondsim_cli):
    rlc = ROOT / "models" / "rlc.json"
    m = bondsim.load(rlc)
    out = "C1.v"
    cli = bondsim_cli(
        "response", rlc, "--input", "source", "--output", out, "--from", 10, "--to", 1e5,
        "--points", 50, "--json", json_out=True,
    )
    r = m.response("source", out, lo=10, hi=1e5, points=50)
    assert list(r.hz) == [p["hz"] for p in cli["points"]]
    assert list(r.magnitude[out]) == [p["magnitude"] for p in cli["points"]]
    assert list(r.values[out].real) == [p["re"] for p in cli["points"]]
    # A capacitor's voltage per unit source voltage starts at 1 (DC) and falls at high frequency.
    assert r.magnitude[out][0] == pytest.approx(1.0, rel=1e-2)
    assert r.magnitude[out][-1] < 0.01


def test_ctrl_c_stops_a_long_study_and_the_next_call_runs_in_full(clipper):
    """SIGINT during a study (the Monte Carlo one, 100 runs from rest: over a second; the signal
    comes after 0.3 s) stops it at its next landing and raises KeyboardInterrupt; the stop
    request is then withdrawn. (`sweep_frequency` took seconds when this test was written, and
    0.2 s by 2026-12-25: the study must stay long whatever the engine's speed.)"""
    import os
    import signal
    import threading

    before = clipper.run("steady", variant="springs").measures
    timer = threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            clipper.sweep("tolerance")
    finally:
        timer.cancel()
    assert clipper.run("steady", variant="springs").measures == before

"""A compiled model runs with parameter values and gives exactly what `Model.run` gives; a plain
Python loop optimises over it without scipy."""

import math

import numpy as np
import pytest

import bondsim
from conftest import CLIPPER


@pytest.fixture(scope="module")
def clipper():
    return bondsim.load(CLIPPER)


@pytest.fixture(scope="module")
def steady(clipper):
    return clipper.compile("steady", variant="springs")


def test_compiled_run_equals_model_run(clipper, steady):
    for k in [1500.0, 1184.0]:
        c = steady.run({"k": k})
        m = clipper.run("steady", variant="springs", set={"k": k})
        assert c.measures == m.measures
        assert np.array_equal(c.time, m.time)
        for name in m.columns:
            assert np.array_equal(c.outputs[name], m.outputs[name]), name
    text = steady.run({"k": "1.5 kN/m"})
    assert text.measures == steady.run(k=1500.0).measures
    assert steady.parameters["k"] == "N/m" and steady.parameters["V"] == "V"
    # A frequency given as a number is per second: 100.0 is the model's "100 Hz".
    assert steady.parameters["f_res"] == "1/s"
    assert steady.run(f_res=100.0).measures == steady.run(f_res="100 Hz").measures
    assert steady.analysis == "steady" and steady.variant == "springs"


def test_measures_only_runs_give_the_same_measures(steady):
    full = steady.run({"V": 5.0})
    quick = steady.run({"V": 5.0}, samples=False)
    assert quick.measures == full.measures


def test_compile_reports_mistakes(clipper):
    with pytest.raises(bondsim.ModelError, match="is a study, not a transient"):
        clipper.compile("at_f")
    with pytest.raises(bondsim.ModelError, match="no analysis `nope`"):
        clipper.compile("nope")
    c = clipper.compile("steady")
    with pytest.raises(bondsim.ModelError, match="no top-level parameter `kk`") as e:
        c.run({"kk": 1.0})
    assert [d.code for d in e.value.diagnostics] == ["E202"]
    with pytest.raises(bondsim.ModelError, match="`V` is voltage") as e:
        c.run({"V": "5 kg"})
    assert [(d.code, d.path) for d in e.value.diagnostics] == [("E203", "--set V")]
    with pytest.raises(TypeError, match="not sent between processes"):
        import pickle

        pickle.dumps(c)


def golden_section(f, lo, hi, tol):
    """The minimum of a unimodal f on [lo, hi], to within tol: a loop any optimizer would run."""
    g = (math.sqrt(5) - 1) / 2
    a, b = lo, hi
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = f(c), f(d)
    calls = 2
    while b - a > tol:
        if fc < fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = f(d)
        calls += 1
    return (a + b) / 2, calls


def test_an_optimiser_finds_the_spring_that_cancels_the_cutter_s_inertia(clipper):
    """With the guard's friction low (0.01 N, the thesis's low-friction case) and no motor
    friction, the slot's friction mu_y |F_x| is nearly all of the loss, and it is smallest when
    the spring force cancels the cutter's inertia force at the running frequency:
    k = m (2 pi f)^2. (At the guard's full 1.4 N the optimum is flat, as docs/clipper.md's
    resonance sweep shows: |F_x| is then the guard's force whatever the spring.)"""
    c = clipper.compile(
        "steady", variant="springs", set={"N": "0.01 N/0.4", "Tc": "0 N*m", "V": "2 V"}
    )
    power = lambda k: c.run({"k": k}, samples=False).measures["P"]
    k_best, calls = golden_section(power, 50.0, 800.0, 1.0)
    assert calls < 20
    assert power(k_best) < 0.8 * min(power(k_best * 1.1), power(k_best / 1.1))
    f = c.run({"k": k_best}, samples=False).measures["f"]
    assert k_best == pytest.approx(3e-3 * (2 * math.pi * f) ** 2, rel=0.05)


def test_bisection_on_the_voltage_finds_the_target_s_answer(clipper, steady):
    """A Python bisection for the voltage that turns the motor at 100 Hz lands where the
    model's own target `at_f` does (to its tolerance, 1e-6 on f)."""
    freq = lambda v: steady.run({"V": v}, samples=False).measures["f"]
    lo, hi = 4.0, 6.0
    while hi - lo > 1e-7:
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if freq(mid) < 100.0 else (lo, mid)
    target = next(t for t in clipper.target("at_f") if t.variant == "springs")
    assert (lo + hi) / 2 == pytest.approx(target.value, rel=2e-6)

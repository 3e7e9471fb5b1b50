#!/usr/bin/env python3
"""Independent references for the stick-slip friction examples (models/friction/*.json).

Written from the physics of each example and its parameter values only: no code, no model
parsing and no numerical machinery shared with bondsim.  Each example is integrated mode by mode
with scipy's solve_ivp (DOP853, rtol 1e-12), the mode changes located as events:

- sliding: the friction force is -sgn(v_rel)*(Fc + (Fbrk - Fc)*exp(-(v_rel/(sqrt(2)*v_brk))^2))
  on the body (Simscape's law, sgn exact); when v_rel reaches zero the element sticks if the
  force needed to hold it is within the static limit (Fbrk, else Fc), else it reverses;
- stuck: the two sides move together (one degree of freedom less, written out by hand for each
  example); the holding force is computed from the rest of the system, and when it reaches the
  static limit the element slides in the direction it pushes.

Writes tests/data/friction_reference.json: each signal on a 10 ms grid, in SI units, with the
name bondsim gives it, and the event times.  Run with a Python that has numpy and scipy:
    python3 scripts/independent/friction.py
"""

import json
import math
import os

import numpy as np
from scipy.integrate import solve_ivp

RTOL, ATOL = 1e-12, 1e-14


def level(v, fc, fbrk, v_brk):
    if fbrk is None:
        return fc
    return fc + (fbrk - fc) * math.exp(-((v / (math.sqrt(2) * v_brk)) ** 2))


def piecewise(stop, grid, start_mode, start_state, rhs, events_of, switch):
    """Integrates mode by mode.  rhs(mode) -> f(t, x); events_of(mode) -> list of event functions
    (terminal, direction set); switch(mode, t, x, which) -> (new mode, new x)."""
    t, x, mode = 0.0, np.array(start_state, float), start_mode
    times, states, modes, events = [], [], [], []
    while t < stop - 1e-15:
        evs = events_of(mode)
        sol = solve_ivp(rhs(mode), (t, stop), x, method="DOP853", rtol=RTOL, atol=ATOL,
                        events=evs, dense_output=True)
        t_end = sol.t[-1]
        inside = [g for g in grid if t - 1e-15 <= g <= t_end + 1e-15 and (not times or g > times[-1] + 1e-15)]
        for g in inside:
            times.append(g)
            states.append(sol.sol(g))
            modes.append(mode)
        if sol.status == 1:
            which = next(i for i, te in enumerate(sol.t_events) if len(te))
            x_end = sol.y_events[which][0]
            mode, x = switch(mode, t_end, x_end, which)
            events.append((t_end, mode))
            t = t_end
        else:
            break
    return np.array(times), np.array(states), modes, events


def event(f, direction):
    def g(t, x):
        return f(t, x)
    g.terminal = True
    g.direction = direction
    return g


def stick_slip():
    m, k, vb, fc, fbrk, vbrk = 1.0, 100.0, 0.1, 2.0, 3.0, 0.02
    stop = 5.0
    grid = np.round(np.arange(0, stop + 1e-9, 0.01), 10)
    # x = block position (spring extension), u = block velocity; mode: sign of u - vb, 0 stuck.

    def rhs(mode):
        if mode == 0:
            return lambda t, s: [vb, 0.0]
        return lambda t, s: [s[1], (-k * s[0] - mode * level(s[1] - vb, fc, fbrk, vbrk)) / m]

    def events_of(mode):
        if mode == 0:
            return [event(lambda t, s: fbrk - abs(k * s[0]), -1)]
        return [event(lambda t, s: mode * (s[1] - vb), -1)]

    def hold(s):  # friction force (through p -> n) that keeps u = vb: m*0 = -k x - f
        return -k * s[0]

    def switch(mode, t, s, which):
        s = np.array(s)
        if mode == 0:
            return (1 if hold(s) > 0 else -1), s
        s[1] = vb
        return (0 if abs(hold(s)) <= fbrk else -mode), s

    times, states, modes, events = piecewise(stop, grid, -1, [0.0, 0.0], rhs, events_of, switch)
    force = [hold(s) if md == 0 else md * level(s[1] - vb, fc, fbrk, vbrk) for s, md in zip(states, modes)]
    return {
        "model": "models/friction/stick-slip.json",
        "times": times.tolist(),
        "signals": {
            "block.v": states[:, 1].tolist(),
            "spring.f": (k * states[:, 0]).tolist(),
            "contact.f": force,
        },
        "events": events,
    }


def clutch():
    j1, j2, T, b, tmax, tr = 0.1, 0.2, 2.0, 1.0, 4.0, 1.0
    stop = 3.0
    grid = np.round(np.arange(0, stop + 1e-9, 0.01), 10)

    def tc(t):
        return tmax * min(t / tr, 1.0)

    def rhs(mode):
        if mode == 0:
            return lambda t, s: [(T - b * s[0]) / (j1 + j2)] * 2
        return lambda t, s: [(T - mode * tc(t)) / j1, (mode * tc(t) - b * s[1]) / j2]

    def hold(t, s):  # torque through the clutch that keeps w1 = w2
        a = (T - b * s[0]) / (j1 + j2)
        return T - j1 * a

    def events_of(mode):
        if mode == 0:
            return [event(lambda t, s: tc(t) - abs(hold(t, s)), -1)]
        return [event(lambda t, s: mode * (s[0] - s[1]), -1)]

    def switch(mode, t, s, which):
        s = np.array(s)
        if mode == 0:
            return (1 if hold(t, s) > 0 else -1), s
        w = s[0]  # w1 = w2 at the root
        s = np.array([w, w])
        return (0 if abs(hold(t, s)) <= tc(t) else -mode), s

    # At rest with no clutch torque yet (Tc(0) = 0), the clutch cannot hold: it slips forward.
    times, states, modes, events = piecewise(stop, grid, 1, [0.0, 0.0], rhs, events_of, switch)
    torque = [hold(t, s) if md == 0 else md * tc(t) for t, s, md in zip(times, states, modes)]
    return {
        "model": "models/friction/clutch.json",
        "times": times.tolist(),
        "signals": {
            "input.w": states[:, 0].tolist(),
            "output.w": states[:, 1].tolist(),
            "clutch.tau": torque,
        },
        "events": events,
    }


def brake():
    j, w0, tc, tbrk, wbrk, t0, f = 0.01, 10.0, 0.5, 0.6, 0.5, 0.8, 1.0
    stop = 4.0
    grid = np.round(np.arange(0, stop + 1e-9, 0.01), 10)

    def load(t):
        return t0 * math.sin(2 * math.pi * f * t)

    def rhs(mode):
        if mode == 0:
            return lambda t, s: [0.0]
        return lambda t, s: [(load(t) - mode * level(s[0], tc, tbrk, wbrk)) / j]

    def events_of(mode):
        if mode == 0:
            return [event(lambda t, s: tbrk - abs(load(t)), -1)]
        return [event(lambda t, s: mode * s[0], -1)]

    def switch(mode, t, s, which):
        if mode == 0:
            return (1 if load(t) > 0 else -1), np.array(s)
        return (0 if abs(load(t)) <= tbrk else -mode), np.array([0.0])

    times, states, modes, events = piecewise(stop, grid, 1, [w0], rhs, events_of, switch)
    torque = [load(t) if md == 0 else md * level(s[0], tc, tbrk, wbrk) for t, s, md in zip(times, states, modes)]
    return {
        "model": "models/friction/brake.json",
        "times": times.tolist(),
        "signals": {"wheel.w": states[:, 0].tolist(), "brake.tau": torque},
        "events": events,
    }


def main():
    out = {
        "source": "scripts/independent/friction.py (scipy solve_ivp DOP853, rtol 1e-12, modes by hand)",
        "examples": {"stick-slip": stick_slip(), "clutch": clutch(), "brake": brake()},
    }
    here = os.path.dirname(os.path.abspath(__file__))
    path = os.path.join(here, "..", "..", "tests", "data", "friction_reference.json")
    with open(path, "w") as fh:
        json.dump(out, fh, indent=1)
    for name, ex in out["examples"].items():
        print(name, len(ex["times"]), "samples,", len(ex["events"]), "mode changes")


if __name__ == "__main__":
    main()

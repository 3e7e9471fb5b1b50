#!/usr/bin/env python3
"""Independent numerical reference for the hair-clipper case study (thesis chapter 5).

Written from the physics equations of /work/shared/CASE_STUDY.md ("The physics, as equations")
and the parameter values of models/clipper/ch5.json only.  It shares no code, no model-file
parsing and no numerical machinery with bondsim: plain Python, numpy and scipy.

Equations (SI), states i (winding current), w (rotor speed), th (rotor angle):

    V = R*i + L*di/dt + K*w
    J*dw/dt = K*i - B*w - Tc*sgn(w) - T_load
    x = r*sin(th),  v_x = r*cos(th)*w,  v_y = r*sin(th)*w
    T_load = r*cos(th)*F_x + r*sin(th)*F_y
    F_x = m*dv_x/dt + k*x + mu_x*N*sgn(v_x) + c_x*v_x,   dv_x/dt = r*cos(th)*dw/dt - r*sin(th)*w^2
    F_y = mu_y*|F_x|*sgn(v_y) + c_y*v_y
    k = m*(2*pi*f_res)^2 for "springs", k = 0 for "no_springs"

dw/dt appears inside |F_x|.  With a = dw/dt, F_x = A + m*r*cos(th)*a is affine in a and the torque
balance is piecewise linear in a; every right-hand-side evaluation solves it exactly: for the
assumed sign s = sign(F_x) in {+1, -1}
    a_s = (G - s*q*A) / (J + m*r^2*cos^2(th) + s*q*m*r*cos(th)),   q = mu_y*sgn(v_y)*r*sin(th),
    G = K*i - B*w - Tc*sgn(w) - r*cos(th)*A - c_y*r^2*sin^2(th)*w,
and the branch whose F_x has the assumed sign is taken.  Since J > mu_y*m*r^2/2 (checked) both
denominators are positive, the balance is strictly monotone in a and exactly one branch is
consistent (at F_x = 0 the two coincide: dw/dt is continuous, with a kink).

Two friction laws, both reported:
  exact    : sgn exactly.  The rotor never stops (min w > 0 is checked), so sgn(w) = 1, and
             sgn(v_x) = sgn(cos th), sgn(v_y) = sgn(sin th) are constant on the quarter turns
             between th = k*pi/2: each revolution is integrated piecewise over the quarters.
  smoothed : bondsim's regularisation: sgn(v) -> tanh(v/v_th), v_th = 1e-4 m/s, for both
             translational Coulomb terms (guard and slot), and Tc*sgn(w) -> Tc*tanh(w/w_th),
             w_th = 0.01 rad/s (bondsim docs/components.md defaults for friction and dc_motor).
             |F_x| itself is exact (the model's normal force is abs(yoke.fx)).  The tanh layers
             (width v_th/(r*w) ~ 1e-4 rad) sit on the quarter points; each gets its own zone of
             half-width 40*v_th/(r*w) with the step limited to 1/40 of it, because the adaptive
             error estimate of a step that straddles a layer is unreliable (seen: 2e-10 errors).

Method.  Since w > 0 the angle is the independent variable (d/dth = (1/w) d/dt); the integrated
states are (i, w) plus quadratures of dt, i dt, i^2 dt and of the three dissipated powers.  The
zeros of F_x (kinks of |F_x|) are located as terminal events and the integration restarted there
(from a true step end, not the dense-output interpolant, which otherwise leaves 1e-11 noise in the
map).  Periodic steady state = fixed point of the Poincare return map on th = 0 (mod 2*pi),
unknowns (i, w) at the section; Newton with a forward finite-difference Jacobian (relative step
1e-6), Broyden updates while the contraction is good.  One revolution: scipy solve_ivp DOP853,
rtol = 1e-12, atol = 1e-14 on i and w (1e-17 on the quadratures).  Required: |map(x) - x|/|x| <
1e-12 componentwise; the iteration aims at 1e-14 and stops at the noise floor; a case whose
noise floor is above 1e-12 (slow contraction amplifies it) is re-solved with rtol = 1e-13.  The achieved
residual is recorded for every case.  Measures over the periodic revolution (period T):
    f = 1/T,  P = V*(int i dt)/T,  I = sqrt((int i^2 dt)/T) (rms motor current),
    P_motor = mean(R*i^2 + B*w^2 + Tc*sgn(w)*w), P_guard = mean((mu_x*N*sgn(v_x) + c_x*v_x)*v_x),
    P_slot = mean(F_y*v_y); energy_balance = (P - P_motor - P_guard - P_slot)/P (must be ~0).
Floquet multipliers: eigenvalues of the 2x2 Jacobian of the return map at the fixed point (the
angle section removes the trivial multiplier 1).  One of them is the electrical mode, exactly
~exp(-R*T/L) ~ 1e-180 here, so its printed value (|.| < 1e-7) is finite-difference noise; the other
is the mechanical mode that sets how fast a transient settles (per revolution).

"at_f" targets: V such that f = 100 Hz (secant iteration on V to |f - 100 Hz| < 1e-9 Hz), with
P and I (= I_rms) there, for both variants and both laws.

Cross-check: the two ch5 cases (V = 5.2 V) are also integrated as a plain transient in time
(smoothed law, from rest i = w = th = 0, solve_ivp DOP853 rtol 1e-11) for 1 s; the section
crossings th = 2*pi*n are located as events and P, f, I over the last whole revolution compared
with the shooting result.

Usage: python3 scripts/independent/clipper.py --out tests/data/clipper_reference.json [--jobs 2]
Needs numpy and scipy (e.g. python3 -m venv /tmp/refvenv && /tmp/refvenv/bin/pip install numpy scipy).
Run time about 2 minutes on 2 cores.
"""
import argparse
import json
import math
import time
from multiprocessing import Pool

import numpy as np
from scipy.integrate import solve_ivp

RTOL = 1e-12
ATOL = 1e-14
ATOL_Q = 1e-17        # quadratures (t, int i dt, energies: O(1e-3..1e-2))
MAP_TOL = 1e-12       # required relative residual of the return map
V_TH = 1e-4           # m/s, translational Coulomb smoothing (bondsim friction default)
W_TH = 0.01           # rad/s, motor Coulomb smoothing (bondsim dc_motor default)
LAYER_WIDTHS = 40.0   # half-width of a tanh layer zone, in units of v_th/(r*w)
LAYER_STEPS = 40      # maximum step inside a layer zone = zone / LAYER_STEPS
FD_STEP = 1e-6        # relative finite-difference step of the return-map Jacobian
TWO_PI = 2.0 * math.pi
# (start, end, sgn(v_x), sgn(v_y)) of the four quarter turns; w > 0
QUARTERS = [(0.0, 0.5 * math.pi, 1.0, 1.0), (0.5 * math.pi, math.pi, -1.0, 1.0),
            (math.pi, 1.5 * math.pi, -1.0, -1.0), (1.5 * math.pi, TWO_PI, 1.0, -1.0)]
NQ = 6                # quadratures after (i, w): t, int i, int i^2, E_motor, E_guard, E_slot
PARAM_NAMES = ["V", "R", "L", "K", "J", "B", "Tc", "r", "m", "f_res", "k", "mu_x", "N", "c_x", "mu_y", "c_y"]

# models/clipper/ch5.json, in SI
BASE = dict(V=5.2, R=1.94, L=45e-6, K=0.0072, J=2.7e-7, B=0.0, Tc=0.2e-3,
            r=2e-3, m=3e-3, f_res=100.0, mu_x=0.4, N=3.5, c_x=0.0, mu_y=0.25, c_y=0.0)


def stiffness(p, variant):
    return p["m"] * (TWO_PI * p["f_res"]) ** 2 if variant == "springs" else 0.0


class Model:
    def __init__(self, p, variant, law):
        assert law in ("smoothed", "exact") and variant in ("springs", "no_springs")
        self.p = dict(p)
        self.variant = variant
        self.law = law
        self.k = stiffness(p, variant)
        if not p["J"] - 0.5 * p["mu_y"] * p["m"] * p["r"] ** 2 > 0:
            raise ValueError("torque balance not monotone in dw/dt")
        self.kinks = 0
        self.rtol = RTOL

    def solve_point(self, th, i, w, sx, sy):
        """dw/dt and F_x from the exact solution of the piecewise-linear torque balance.

        sx, sy are the signs of v_x, v_y (exact law); the smoothed law recomputes them."""
        p = self.p
        r, m = p["r"], p["m"]
        c, s = math.cos(th), math.sin(th)
        if self.law == "smoothed":
            sx = math.tanh(r * c * w / V_TH)
            sy = math.tanh(r * s * w / V_TH)
            sw = math.tanh(w / W_TH)
        else:
            sw = 1.0 if w > 0 else (-1.0 if w < 0 else 0.0)
        A = -m * r * s * w * w + self.k * r * s + p["mu_x"] * p["N"] * sx + p["c_x"] * r * c * w
        G = p["K"] * i - p["B"] * w - p["Tc"] * sw - r * c * A - p["c_y"] * r * r * s * s * w
        base = p["J"] + m * r * r * c * c
        q = p["mu_y"] * sy * r * s
        best = None
        for sg in (1.0, -1.0):
            a = (G - sg * q * A) / (base + sg * q * m * r * c)
            fx = A + m * r * c * a
            if sg * fx >= 0.0:
                return a, fx, sx, sy, sw
            if best is None or abs(fx) < best[0]:
                best = (abs(fx), a, fx)
        return best[1], best[2], sx, sy, sw   # only through rounding at F_x = 0

    def rhs_theta(self, th, y, sx, sy):
        p = self.p
        i, w = y[0], y[1]
        a, fx, sx, sy, sw = self.solve_point(th, i, w, sx, sy)
        r = p["r"]
        vx, vy = r * math.cos(th) * w, r * math.sin(th) * w
        iw = 1.0 / w
        return [(p["V"] - p["R"] * i - p["K"] * w) / p["L"] * iw,
                a * iw,
                iw,
                i * iw,
                i * i * iw,
                (p["R"] * i * i + p["B"] * w * w + p["Tc"] * sw * w) * iw,
                (p["mu_x"] * p["N"] * sx + p["c_x"] * vx) * vx * iw,
                (p["mu_y"] * abs(fx) * sy + p["c_y"] * vy) * vy * iw]

    def _ivp(self, a, b, y, sx, sy, max_step, events=None):
        first = None if max_step == np.inf else min(max_step, 0.5 * (b - a))
        sol = solve_ivp(self.rhs_theta, (a, b), y, method="DOP853", rtol=self.rtol,
                        atol=[ATOL, ATOL] + [ATOL_Q] * NQ, args=(sx, sy), events=events,
                        max_step=max_step, first_step=first)
        if not sol.success:
            raise RuntimeError(sol.message)
        return sol

    def _piece(self, a, b, y, sx, sy, max_step=np.inf):
        """Integrate th over [a, b]; restart at every zero of F_x (a kink of |F_x|)."""
        def g(th, y, sx, sy):
            return self.solve_point(th, y[0], y[1], sx, sy)[1]
        g.terminal = True
        g0 = g(a, y, sx, sy)
        direction = -1.0 if g0 > 0 else (1.0 if g0 < 0 else 0.0)
        wmin = y[1]
        nk = 0
        while True:
            g.direction = direction
            sol = self._ivp(a, b, y, sx, sy, max_step, events=g)
            wmin = min(wmin, float(np.min(sol.y[1])))
            if sol.status != 1:
                return list(sol.y[:, -1]), wmin, nk
            te = float(sol.t_events[0][0])
            t_prev, y_prev = float(sol.t[-2]), list(sol.y[:, -2])
            if te > t_prev:   # land on te with a real step, not the dense-output interpolant
                y = list(self._ivp(t_prev, te, y_prev, sx, sy, max_step).y[:, -1])
            else:
                y = list(sol.y_events[0][0])
            a = te
            nk += 1
            if nk > 1000:
                raise RuntimeError("F_x chattering")
            # the next zero of F_x is crossed the other way, so the same root is never re-found
            direction = -direction if direction != 0 else (1.0 if g(a + 1e-9, y, sx, sy) < 0 else -1.0)
            if a >= b:
                return y, wmin, nk

    def revolution(self, x):
        """One revolution from th = 0 with (i, w) = x: the map image and the measures."""
        y = [x[0], x[1]] + [0.0] * NQ
        if self.law == "smoothed":
            z = LAYER_WIDTHS * V_TH / (self.p["r"] * x[1])
            pieces = []
            for (a, b, sx, sy) in QUARTERS:
                pieces += [(a, a + z, sx, sy, z / LAYER_STEPS), (a + z, b - z, sx, sy, np.inf),
                           (b - z, b, sx, sy, z / LAYER_STEPS)]
        else:
            pieces = [(a, b, sx, sy, np.inf) for (a, b, sx, sy) in QUARTERS]
        wmin = x[1]
        self.kinks = 0
        for (a, b, sx, sy, ms) in pieces:
            y, wm, nk = self._piece(a, b, y, sx, sy, ms)
            wmin = min(wmin, wm)
            self.kinks += nk
        if wmin <= 0:
            raise RuntimeError("the rotor stops: sgn(w) = 1 does not hold")
        T = y[2]
        meas = dict(P=self.p["V"] * y[3] / T, f=1.0 / T, I=math.sqrt(y[4] / T),
                    P_motor=y[5] / T, P_guard=y[6] / T, P_slot=y[7] / T)
        meas["energy_balance"] = (meas["P"] - meas["P_motor"] - meas["P_guard"] - meas["P_slot"]) / meas["P"]
        return np.array(y[:2]), meas, wmin

    def initial_guess(self):
        p = self.p
        # averaged balance: dissipation per revolution ~ 4 r mu_x N (1 + mu_y) + pi c_x r^2 w
        w = p["V"] / p["K"]
        for _ in range(50):
            Tl = (4 * p["r"] * p["mu_x"] * p["N"] * (1 + p["mu_y"]) + math.pi * p["c_x"] * p["r"] ** 2 * w) / TWO_PI
            i = (p["Tc"] + p["B"] * w + Tl) / p["K"]
            w = (p["V"] - p["R"] * i) / p["K"]
        return np.array([i, w])

    def shoot(self, x0=None):
        """Newton on the return map; if the integration noise keeps the residual above MAP_TOL
        (slowly contracting maps amplify it), once more from the best point with rtol/10."""
        s = self._shoot(x0, warm=x0 is not None)
        if s["residual"] >= MAP_TOL:
            self.rtol = 0.1 * RTOL
            s = self._shoot(s["x"], warm=True)
        s["rtol"] = self.rtol
        return s

    def _shoot(self, x0, warm):
        x = self.initial_guess() if x0 is None else np.array(x0, float)
        for _ in range(0 if warm else 2):   # plain map iterations (the map contracts) to enter the basin
            x = self.revolution(x)[0]

        def resid(x):
            return self.revolution(x)[0] - x

        def jac(x, F):
            Jm = np.empty((2, 2))
            for j in range(2):
                h = FD_STEP * abs(x[j])
                xp = x.copy()
                xp[j] += h
                Jm[:, j] = (resid(xp) - F) / h
            return Jm

        def relres(F, x):
            return float(np.max(np.abs(F) / np.abs(x)))

        F = resid(x)
        Jm = jac(x, F)
        hist = []
        best = (np.inf, x.copy())
        for _ in range(40):
            rel = relres(F, x)
            hist.append(rel)
            if rel < best[0]:
                best = (rel, x.copy())
            if rel < 1e-2 * MAP_TOL:
                break
            if len(hist) >= 2 and rel > 0.3 * hist[-2] and (rel < MAP_TOL or len(hist) > 12):
                break   # no more progress: the integration noise floor
            dx = np.linalg.solve(Jm, -F)
            xn = x + dx
            Fn = resid(xn)
            if relres(Fn, xn) > 0.01 * rel and relres(Fn, xn) > 1e-10:
                Jm = jac(xn, Fn)        # poor contraction: fresh finite-difference Jacobian
            else:
                Jm = Jm + np.outer(Fn - F - Jm @ dx, dx) / (dx @ dx)   # Broyden update
            x, F = xn, Fn
        x = best[1]
        xe, meas, wmin = self.revolution(x)
        kinks = self.kinks
        F = xe - x
        DPhi = jac(x, F) + np.eye(2)
        return dict(x=[float(x[0]), float(x[1])], residual=relres(F, x), history=hist, measures=meas,
                    multipliers=np.linalg.eigvals(DPhi), wmin=wmin, kinks=kinks)


def fmt_mult(m):
    return [float(z.real) if abs(z.imag) < 1e-14 else [float(z.real), float(z.imag)] for z in m]


def full_params(p, variant):
    pp = {n: float(p[n]) for n in PARAM_NAMES if n != "k"}
    pp["k"] = stiffness(p, variant)
    return {n: pp[n] for n in PARAM_NAMES}


def run_case(args):
    cid, variant, p = args
    t0 = time.time()
    res = {"id": cid, "variant": variant, "parameters": full_params(p, variant)}
    sols = {}
    for law in ("smoothed", "exact"):
        s = Model(p, variant, law).shoot(sols["smoothed"]["x"] if sols else None)
        sols[law] = s
        res[law] = dict(s["measures"])
        res[law]["F_x_zeros_per_revolution"] = s["kinks"]
    res["exact_minus_smoothed_rel"] = {q: (res["exact"][q] - res["smoothed"][q]) / res["smoothed"][q]
                                       for q in ("P", "f", "I")}
    res["section_state"] = {law: {"i": sols[law]["x"][0], "w": sols[law]["x"][1]} for law in sols}
    res["return_map_residual"] = max(sols[law]["residual"] for law in sols)
    res["return_map_residual_by_law"] = {law: sols[law]["residual"] for law in sols}
    res["rtol_by_law"] = {law: sols[law]["rtol"] for law in sols}
    res["floquet_multipliers"] = fmt_mult(sols["smoothed"]["multipliers"])
    res["floquet_multipliers_exact"] = fmt_mult(sols["exact"]["multipliers"])
    res["min_w"] = min(sols[law]["wmin"] for law in sols)
    res["newton_history"] = {law: sols[law]["history"] for law in sols}
    res["seconds"] = time.time() - t0
    return res


def run_target(args):
    variant, law, p, f_goal = args
    t0 = time.time()
    pp = dict(p)

    def f_of(V, x0):
        pp["V"] = V
        s = Model(pp, variant, law).shoot(x0)
        return s["measures"]["f"], s

    Va, Vb = 5.0, 5.6
    fa, sa = f_of(Va, None)
    fb, sb = f_of(Vb, sa["x"])
    for _ in range(30):
        Vc = Vb - (fb - f_goal) * (Vb - Va) / (fb - fa)
        Va, fa, sa = Vb, fb, sb
        Vb = Vc
        fb, sb = f_of(Vb, sa["x"])
        if abs(fb - f_goal) < 1e-9:
            break
    m = sb["measures"]
    pp["V"] = Vb
    return dict(name="at_f", variant=variant, law=law, f_target=f_goal, V=Vb, P=m["P"], f=m["f"],
                I_rms=m["I"], P_motor=m["P_motor"], P_guard=m["P_guard"], P_slot=m["P_slot"],
                return_map_residual=sb["residual"], floquet_multipliers=fmt_mult(sb["multipliers"]),
                parameters=full_params(pp, variant), seconds=time.time() - t0)


def transient_check(p, variant, t_end):
    """Plain time-domain transient from rest (smoothed law); P, f, I over the last whole revolution."""
    t0 = time.time()
    mdl = Model(p, variant, "smoothed")
    V, R, L, K = p["V"], p["R"], p["L"], p["K"]

    def rhs(t, y):
        i, w, th = y[0], y[1], y[2]
        a = mdl.solve_point(th, i, w, 0.0, 0.0)[0]
        return [(V - R * i - K * w) / L, a, w, V * i, i * i]

    def crossing(t, y):
        return math.sin(0.5 * y[2])     # zero at th = 2*pi*n

    sol = solve_ivp(rhs, (0.0, t_end), [0.0] * 5, method="DOP853", rtol=1e-11,
                    atol=[1e-13, 1e-11, 1e-13, 1e-13, 1e-13], events=crossing)
    keep = [(t, y) for t, y in zip(sol.t_events[0], sol.y_events[0]) if y[2] > 1.0]
    (t1, y1), (t2, y2) = keep[-2], keep[-1]
    T = t2 - t1
    last = [(b[3] - a[3]) / (tb - ta) for (ta, a), (tb, b) in zip(keep[-6:-1], keep[-5:])]
    return dict(variant=variant, law="smoothed", start="rest (i = w = th = 0)", t_end=t_end,
                rtol=1e-11, revolutions=len(keep), P=(y2[3] - y1[3]) / T, f=1.0 / T,
                I=math.sqrt((y2[4] - y1[4]) / T), section_state={"i": float(y2[0]), "w": float(y2[1])},
                P_of_last_5_revolutions=last, seconds=time.time() - t0)


def case_list():
    def P(**kw):
        d = dict(BASE)
        d.update(kw)
        return d
    both = ("springs", "no_springs")
    sets = [
        ("ch5", P(), both),
        ("V3", P(V=3.0), both),
        ("V8", P(V=8.0), both),
        ("mux0.1", P(mu_x=0.1), both),
        ("mux0.7", P(mu_x=0.7), both),
        ("muy0.1", P(mu_y=0.1), both),
        ("muy0.5", P(mu_y=0.5), both),
        ("Tc0.1m", P(Tc=0.1e-3), both),
        ("Tc0.6m", P(Tc=0.6e-3), both),
        ("fres80", P(f_res=80.0), ("springs",)),     # no_springs does not depend on f_res
        ("fres120", P(f_res=120.0), ("springs",)),
        ("cx0.3", P(c_x=0.3), both),
        ("mixed", P(V=4.0, mu_x=0.2, mu_y=0.15, Tc=0.4e-3, c_x=0.1, f_res=90.0, B=1e-8, c_y=0.05), both),
        ("slowJ", P(V=6.0, J=2.7e-6, L=10e-6), both),   # 10x rotor inertia: multiplier ~0.92/rev
    ]
    return [(cid, v, p) for cid, p, variants in sets for v in variants]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="tests/data/clipper_reference.json")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--quick", action="store_true", help="the two ch5 cases only")
    args = ap.parse_args()
    t0 = time.time()
    cases = case_list()
    targets = [(v, law, dict(BASE), 100.0) for v in ("springs", "no_springs") for law in ("smoothed", "exact")]
    if args.quick:
        cases, targets = cases[:2], []
    with Pool(args.jobs) as pool:
        tr = pool.starmap_async(transient_check, [(dict(BASE), v, 1.0) for v in ("springs", "no_springs")])
        tres = pool.map_async(run_target, targets)
        cres = pool.map(run_case, cases)
        tres = tres.get()
        trans = tr.get()
    for t in trans:
        ref = next(c for c in cres if c["id"] == "ch5" and c["variant"] == t["variant"])["smoothed"]
        t["rel_diff_vs_shooting"] = {q: (t[q] - ref[q]) / ref[q] for q in ("P", "f", "I")}
    doc = {
        "source": "scripts/independent/clipper.py: an independent Python/scipy solution of the equations of "
                  "/work/shared/CASE_STUDY.md ('The physics, as equations') with the parameters of "
                  "models/clipper/ch5.json; it shares no code with bondsim",
        "method": ("angle th as independent variable (w > 0); periodic steady state as the fixed point of the "
                   "Poincare return map on th = 0 mod 2*pi (unknowns i, w), Newton with finite-difference "
                   "Jacobian and Broyden updates; one revolution by solve_ivp DOP853 rtol %g atol %g, split at "
                   "the quarter turns th = k*pi/2, restarted at every zero of F_x; dw/dt from the exact solution "
                   "of the piecewise-linear torque balance (|F_x|); return-map residual required < %g relative. "
                   "P = mean V*i, f = 1/T, I = rms motor current over one revolution of the periodic orbit. "
                   "'smoothed': sgn(v) -> tanh(v/(%g m/s)) for both translational Coulomb terms and "
                   "Tc*tanh(w/(%g rad/s)) for the motor (bondsim's defaults), layers resolved in zones of "
                   "half-width %g*v_th/(r*w) with max step 1/%d of it; 'exact': true sgn. "
                   "floquet_multipliers: eigenvalues of the return-map Jacobian (smoothed law); the electrical "
                   "one (~exp(-R*T/L), i.e. 0) is finite-difference noise."
                   % (RTOL, ATOL, MAP_TOL, V_TH, W_TH, LAYER_WIDTHS, LAYER_STEPS)),
        "units": {"V": "V", "R": "ohm", "L": "H", "K": "V*s/rad", "J": "kg*m^2", "B": "N*m*s/rad", "Tc": "N*m",
                  "r": "m", "m": "kg", "f_res": "Hz", "k": "N/m (0 for no_springs)", "mu_x": "1", "N": "N",
                  "c_x": "N*s/m", "mu_y": "1", "c_y": "N*s/m", "P": "W", "f": "Hz", "I": "A (rms)",
                  "P_motor": "W", "P_guard": "W", "P_slot": "W"},
        "cases": cres,
        "targets": tres,
        "transient_checks": trans,
        "run_seconds": time.time() - t0,
    }
    with open(args.out, "w") as fh:
        json.dump(doc, fh, indent=1)
        fh.write("\n")
    print("%-8s %-10s | %-13s %-13s %-12s | %-13s %-13s %-12s | %-9s %-8s %s" %
          ("id", "variant", "P_sm [W]", "f_sm [Hz]", "I_sm [A]", "P_ex [W]", "f_ex [Hz]", "I_ex [A]",
           "dP/P", "resid", "mech. multiplier"))
    for c in cres:
        s, e = c["smoothed"], c["exact"]
        print("%-8s %-10s | %.11f %.10f %.10f | %.11f %.10f %.10f | %+.2e %.1e %.4f" %
              (c["id"], c["variant"], s["P"], s["f"], s["I"], e["P"], e["f"], e["I"],
               c["exact_minus_smoothed_rel"]["P"], c["return_map_residual"],
               max(abs(complex(*z)) if isinstance(z, list) else abs(z) for z in c["floquet_multipliers"])))
    for t in tres:
        print("at_f %-10s %-8s V = %.10f V  P = %.10f W  I_rms = %.10f A  f = %.10f Hz" %
              (t["variant"], t["law"], t["V"], t["P"], t["I_rms"], t["f"]))
    for t in trans:
        print("transient %-10s P = %.11f f = %.10f I = %.10f  rel diff vs shooting %s  (%d revolutions)" %
              (t["variant"], t["P"], t["f"], t["I"],
               {q: "%.1e" % v for q, v in t["rel_diff_vs_shooting"].items()}, t["revolutions"]))
    print("max |energy balance| %.1e" % max(abs(c[law]["energy_balance"]) for c in cres for law in ("smoothed", "exact")))
    print("run time %.1f s" % (time.time() - t0))


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""bondsim against ngspice at equal accuracy, on the chain of the scaling benchmark.

The chain (N masses, m = 1 g, k = 1000 N/m, c = 0.05 N*s/m, 1 N at 50 Hz on the first, 0.2 s)
is run by bondsim as its model file and by ngspice as its mobility-analog netlist (C = m,
L = 1/k, R = 1/c, the force a current source): the same equations. The reference is bondsim at
rtol 1e-11. For each tool the loosest tolerance whose first mass's velocity and spring force
(its position times k) at 0.2 s are within 1e-6 relative of the reference is timed, both in this
one run, and the ratio printed.

Usage: scripts/vs_ngspice.py [N] [path/to/bondsim]    (default N = 10000)
"""
import json, os, shutil, subprocess, sys, tempfile, time

N = int(sys.argv[1]) if len(sys.argv) > 1 else 10000
BONDSIM = sys.argv[2] if len(sys.argv) > 2 else "./target/release/bondsim"
GOAL = 1e-6
if shutil.which("ngspice") is None:
    sys.exit("ngspice is not installed (Debian package `ngspice`); nothing to compare")
tmp = tempfile.mkdtemp()
model = os.path.join(tmp, "chain.json")
subprocess.run([BONDSIM, "generate", "chain", "--n", str(N), "--out", model], check=True)
base = json.load(open(model))


def bondsim(rtol):
    m = json.loads(json.dumps(base))
    a = m["analyses"][0]
    a["outputs"] = ["m1.v", "k1.f"]
    a["rtol"], a["atol"] = rtol, rtol * 1e-3
    path = os.path.join(tmp, f"chain-{rtol}.json")
    json.dump(m, open(path, "w"))
    t0 = time.perf_counter()
    out = subprocess.run([BONDSIM, "run", path, "--json"], capture_output=True, text=True, check=True)
    wall = time.perf_counter() - t0
    o = json.loads(out.stdout)["outputs"]
    return o["m1.v"]["final"], o["k1.f"]["final"], wall


def ngspice(options):
    lines = [f"chain of {N} masses as its mobility-analog circuit", "I1 0 n1 SIN(0 1 50)"]
    for i in range(1, N + 1):
        a = "0" if i == 1 else f"n{i-1}"
        lines += [f"C{i} n{i} 0 1m", f"L{i} {a} n{i} 1m", f"R{i} {a} n{i} 20"]
    lines += [
        f".options {options} abstol=1e-15 vntol=1e-12 chgtol=1e-18 numdgt=12",
        ".tran 0.1m 0.2 uic",
        ".measure tran v1 find v(n1) at=0.2",
        ".measure tran il1 find i(L1) at=0.2",
        ".end",
    ]
    path = os.path.join(tmp, "chain.cir")
    open(path, "w").write("\n".join(lines) + "\n")
    t0 = time.perf_counter()
    out = subprocess.run(["ngspice", "-b", path], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    vals = {}
    for line in out.stdout.splitlines():
        parts = line.split()
        if len(parts) >= 3 and parts[0] in ("v1", "il1") and parts[1] == "=":
            vals[parts[0]] = float(parts[2])
    if "v1" not in vals or "il1" not in vals:
        return None, None, wall
    # i(L1) flows from ground into the first node: the spring force with the opposite sign.
    return vals["v1"], -vals["il1"], wall


v_ref, f_ref, _ = bondsim(1e-11)


def error(v, f):
    if v is None:
        return float("inf")
    return max(abs(v / v_ref - 1), abs(f / f_ref - 1))


print(f"chain of {N} masses; reference (bondsim, rtol 1e-11): v1 = {v_ref:.12g} m/s, k1.f = {f_ref:.12g} N")
print("| tool | tolerance | v1 | k1.f | max rel. error | wall time |")
print("| --- | --- | --- | --- | --- | --- |")
best = {}
# ngspice's default truncation-error factor (trtol = 7) keeps its error near 1e-4 whatever
# reltol is; trtol = 1 is what reaches 1e-6. Settings are tried from the cheapest.
SPICE = ["reltol=1e-3", "reltol=1e-5", "reltol=1e-6 trtol=1", "reltol=1e-7 trtol=1", "reltol=1e-8 trtol=1"]
for tool, run, tols in (("bondsim", bondsim, [1e-4, 1e-5, 1e-6, 1e-7, 1e-8]),
                        ("ngspice", ngspice, SPICE)):
    for tol in tols:
        v, f, wall = run(tol)
        err = error(v, f)
        label = f"rtol {tol:g}" if tool == "bondsim" else tol
        print(f"| {tool} | {label} | {v} | {f} | {err:.2e} | {wall:.2f} s |", flush=True)
        if err <= GOAL:
            best[tool] = (label, wall)
            break
if len(best) == 2:
    (bt, bw), (nt, nw) = best["bondsim"], best["ngspice"]
    print(f"\nat {GOAL:g} relative: bondsim ({bt}) {bw:.2f} s, ngspice ({nt}) {nw:.2f} s: ngspice / bondsim = {nw / bw:.1f}")
else:
    print(f"\nnot both reached {GOAL:g}: {best}")
shutil.rmtree(tmp)

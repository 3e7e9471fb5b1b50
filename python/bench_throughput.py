"""Throughput of the clipper's steady run (models/clipper/ch5.json, variant springs), measured in
one run for docs/python.md: runs per second on one core through the Python API (a compiled
model, and Model.run) and through the CLI (one process per run, as a shell loop pays), and the
Dask speed-up from 1 to 2 worker processes on a grid of runs.

    .venv/bin/python python/bench_throughput.py [RUNS] [GRID_POINTS]
"""

import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

import bondsim
from bondsim.parallel import run_points

ROOT = Path(__file__).resolve().parents[1]
MODEL = str(ROOT / "models" / "clipper" / "ch5.json")
CLI = ROOT / "target" / "release" / "bondsim"


def cpu_seconds():
    """This process's CPU time and its finished children's (the CLI runs)."""
    me = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def rate(label, n, work):
    """Runs per second of wall time, and per second of CPU time (what one core gives when the
    machine is shared: the wall figure then counts the others' load too)."""
    work(0)  # warm: the first run loads the library's lazy state
    start, cpu = time.perf_counter(), cpu_seconds()
    for i in range(n):
        work(i)
    wall, cpu = time.perf_counter() - start, cpu_seconds() - cpu
    print(f"{label:<54} {n / wall:6.1f} runs/s wall, {n / cpu:6.1f} runs/s per CPU second")
    return n / wall


def dask_rate(workers, points):
    from dask.distributed import Client, LocalCluster

    with LocalCluster(
        n_workers=workers, processes=True, threads_per_worker=1, dashboard_address=None
    ) as cluster, Client(cluster) as client:
        # Each worker compiles once before the clock starts, as a long study would amortise it.
        client.run(lambda: bondsim.parallel.compiled(MODEL, "steady", "springs") and None)
        chunks = [points[i : i + 10] for i in range(0, len(points), 10)]
        start = time.perf_counter()
        futures = [
            client.submit(run_points, MODEL, "steady", "springs", c, ["P"], pure=False)
            for c in chunks
        ]
        client.gather(futures)
        wall = time.perf_counter() - start
    label = f"Dask LocalCluster, {workers} worker process(es), {len(points)} runs"
    print(f"{label:<54} {len(points) / wall:6.1f} runs/s wall")
    return len(points) / wall


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 40
    grid_n = int(sys.argv[2]) if len(sys.argv) > 2 else 200
    os.environ.setdefault("BONDSIM_THREADS", "1")
    print(f"{platform.node()}, {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}, "
          f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, Python {platform.python_version()}")
    m = bondsim.load(MODEL)
    c = m.compile("steady", variant="springs")
    volts = [4.8 + 0.8 * i / max(n - 1, 1) for i in range(n)]
    rate("Python, Compiled.run(samples=False) (measures only)", n,
         lambda i: c.run({"V": volts[i]}, samples=False))
    rate("Python, Compiled.run() (with the output samples)", n,
         lambda i: c.run({"V": volts[i]}))
    rate("Python, Model.run(set=...)", n,
         lambda i: m.run("steady", variant="springs", set={"V": volts[i]}))
    rate("CLI, one `bondsim run --json` process a run", n,
         lambda i: subprocess.run(
             [str(CLI), "--threads", "1", "run", MODEL, "--analysis", "steady", "--variant",
              "springs", "--set", f"V={volts[i]} V", "--json"],
             check=True, capture_output=True))
    points = [{"V": 4.8 + 0.8 * i / (grid_n - 1)} for i in range(grid_n)]
    one = dask_rate(1, points)
    two = dask_rate(2, points)
    print(f"Dask speed-up from 1 to 2 workers: {two / one:.2f}")


if __name__ == "__main__":
    main()

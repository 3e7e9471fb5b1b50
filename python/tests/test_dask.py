"""The Dask path (docs/python.md, "Dask"): compiled-model runs mapped over a LocalCluster of two
worker processes give the table a single process gives, byte for byte, in the same order."""

import itertools

from dask.distributed import Client, LocalCluster

from bondsim.parallel import run_point, run_points
from conftest import CLIPPER

VARIANT = "springs"
MEASURES = ["P", "f", "I", "P_slot"]
GRID = [
    {"V": v, "k": k} for v, k in itertools.product([4.8, 5.0, 5.2, 5.4], [1000.0, 1184.0, 1400.0])
]


def table(points, results):
    """The CSV a study writes: one line per point, values as Python prints floats (exactly)."""
    lines = [",".join(["V", "k"] + MEASURES)]
    for p, r in zip(points, results):
        lines.append(",".join(repr(x) for x in [p["V"], p["k"]] + [r[m] for m in MEASURES]))
    return "\n".join(lines) + "\n"


def test_dask_local_cluster_equals_the_single_process_run():
    path = str(CLIPPER)
    single = table(GRID, [run_point(path, "steady", VARIANT, p, MEASURES) for p in GRID])
    with LocalCluster(
        n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None
    ) as cluster, Client(cluster) as client:
        # One task a point, and one a chunk of points: both come back in grid order.
        futures = client.map(
            run_point, [path] * len(GRID), ["steady"] * len(GRID), [VARIANT] * len(GRID), GRID,
            [MEASURES] * len(GRID), pure=False,
        )
        by_point = client.gather(futures)
        chunks = [GRID[i : i + 4] for i in range(0, len(GRID), 4)]
        per_chunk = client.gather(
            [client.submit(run_points, path, "steady", VARIANT, c, MEASURES, pure=False) for c in chunks]
        )
        workers = client.run(lambda: __import__("os").getpid())
    assert len(set(workers.values())) == 2
    assert table(GRID, by_point) == single
    assert table(GRID, [r for c in per_chunk for r in c]) == single
    # Physics along the grid: at each voltage a higher supply voltage runs faster.
    f = {(p["V"], p["k"]): r["f"] for p, r in zip(GRID, by_point)}
    for k in [1000.0, 1184.0, 1400.0]:
        fs = [f[(v, k)] for v in [4.8, 5.0, 5.2, 5.4]]
        assert fs == sorted(fs)

"""Monte Carlo studies and sharded studies from Python: the table equals the CLI's, parts make
the whole, and the samples mapped over a Dask cluster give the study's rows exactly."""

import csv
import io

from dask.distributed import Client, LocalCluster

import bondsim
from bondsim.parallel import run_points
from conftest import ROOT

MODEL = ROOT / "models" / "msd-tolerance.json"


def cli_table(bondsim_cli, tmp_path):
    bondsim_cli("run", MODEL, "--analysis", "spread", "--out", tmp_path)
    with open(tmp_path / "spread.csv") as f:
        rows = list(csv.reader(f))
    return rows[0], [(r[0], *map(float, r[1:])) for r in rows[1:]]


def test_the_monte_carlo_table_equals_the_cli_and_its_parts_make_the_whole(bondsim_cli, tmp_path):
    header, cli_rows = cli_table(bondsim_cli, tmp_path)
    m = bondsim.load(MODEL)
    t = m.sweep("spread")
    assert t.columns == ["variant", "m", "k", "c", "f_peak", "v_rms"]
    assert [c.split(" [")[0] for c in header] == t.columns
    assert t.rows == cli_rows
    parts = [m.sweep("spread", shard=(i, 3)) for i in (1, 2, 3)]
    assert [len(p) for p in parts] == [66, 67, 67]
    assert [r for p in parts for r in p.rows] == t.rows
    points = m.study_points("spread")
    assert [(v, p["m"], p["k"], p["c"]) for v, p in points] == [r[:4] for r in t.rows]
    assert m.study_points("spread", shard=(2, 3)) == points[66:133]


def test_monte_carlo_samples_mapped_over_dask_give_the_studys_rows():
    m = bondsim.load(MODEL)
    whole = m.sweep("spread")
    points = [p for _, p in m.study_points("spread")]
    chunks = [points[i : i + 25] for i in range(0, len(points), 25)]
    with LocalCluster(
        n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None
    ) as cluster, Client(cluster) as client:
        futures = [
            client.submit(run_points, str(MODEL), "free", None, c, ["f_peak", "v_rms"], pure=False)
            for c in chunks
        ]
        results = [r for f in client.gather(futures) for r in f]
    got = [("base", p["m"], p["k"], p["c"], r["f_peak"], r["v_rms"]) for p, r in zip(points, results)]
    assert got == whole.rows
    # The physics of every sample: released at x0 = 1 mm, the largest spring force is k * x0.
    for row in got:
        assert abs(row[4] - row[2] * 1e-3) <= 1e-12 * row[4]


def test_a_bad_shard_is_a_model_error():
    m = bondsim.load(MODEL)
    for bad in [(0, 3), (4, 3)]:
        try:
            m.sweep("spread", shard=bad)
        except bondsim.ModelError as e:
            assert "expected I/N, part I of N counted from 1" in str(e)
        else:
            raise AssertionError(f"shard={bad} was accepted")

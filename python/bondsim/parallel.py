"""Runs of a compiled model spread over processes (Dask, multiprocessing, any pool).

A `Compiled` model holds native state and is not sent between processes: what travels is the
model's path, the analysis, the variant and each point's parameter values. `run_point` compiles
once per process (and per model, analysis and variant) and then pays only each run, so a worker
that runs many points compiles once. docs/python.md, "Dask", shows the whole path.
"""

from __future__ import annotations

import os
from typing import Dict, Mapping, Optional, Sequence, Tuple

from . import Compiled, Value, load

_compiled: Dict[Tuple[str, str, Optional[str]], Compiled] = {}


def compiled(path: str, analysis: str, variant: Optional[str] = None) -> Compiled:
    """This process's compile of the model's transient `analysis` (made on first use)."""
    key = (os.path.abspath(path), analysis, variant)
    c = _compiled.get(key)
    if c is None:
        c = load(path).compile(analysis, variant=variant)
        _compiled[key] = c
    return c


def run_point(
    path: str,
    analysis: str,
    variant: Optional[str],
    params: Mapping[str, Value],
    measures: Optional[Sequence[str]] = None,
) -> Dict[str, float]:
    """One run's measures (all of them, or those named), in SI units: no output samples are
    kept or sent, only what a study's table needs."""
    r = compiled(path, analysis, variant).run(params, samples=False)
    names = list(r.measures) if measures is None else list(measures)
    return {n: r.measures[n] for n in names}


def run_points(
    path: str,
    analysis: str,
    variant: Optional[str],
    points: Sequence[Mapping[str, Value]],
    measures: Optional[Sequence[str]] = None,
) -> list:
    """`run_point` for each point, in order: one task for a chunk of points."""
    return [run_point(path, analysis, variant, p, measures) for p in points]

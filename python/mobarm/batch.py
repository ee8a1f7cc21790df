"""Many independent runs: parameter or disturbance sweeps, Monte Carlo over seeds."""
from __future__ import annotations

import os
from concurrent.futures import Executor, ThreadPoolExecutor
from typing import Any, Iterable

import numpy as np

from . import _core
from .result import Result


def run_one(scenario: str | dict[str, Any], duration_s: float | None = None, decimation: int = 100) -> dict[str, Any]:
    """One run as plain numpy arrays and the summary: picklable, so any Executor can carry it."""
    robot = _core.MobileManipulator(scenario)
    result = robot.run(duration_s=duration_s, decimation=decimation)
    out: dict[str, Any] = {name: np.array(getattr(result, name)) for name in Result.SIGNALS}
    out["summary"] = result.summary
    return out


def run_batch(
    scenarios: Iterable[str | dict[str, Any]],
    duration_s: float | None = None,
    decimation: int = 100,
    executor: Executor | None = None,
) -> dict[str, Any]:
    """Runs every scenario and stacks the signals: each becomes an array (len(scenarios), N, ...).

    Without `executor` a thread pool with one thread per core is used: each run is C++ with the
    GIL released, so threads run in parallel.  Any concurrent.futures.Executor works (a
    ProcessPoolExecutor, or a cluster's, e.g. dask.distributed.Client.get_executor()).  Runs must
    record the same number of ticks to stack (same duration and decimation).
    """
    scenarios = list(scenarios)
    if executor is None:
        with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
            return run_batch(scenarios, duration_s, decimation, pool)
    runs = list(executor.map(run_one, scenarios, [duration_s] * len(scenarios), [decimation] * len(scenarios)))
    stacked: dict[str, Any] = {}
    for name in runs[0]:
        if name == "summary":
            stacked[name] = [r["summary"] for r in runs]
            continue
        lengths = {len(r[name]) for r in runs}
        if len(lengths) != 1:
            raise ValueError(f"runs recorded different lengths {sorted(lengths)}: give them the same duration_s")
        stacked[name] = np.stack([r[name] for r in runs])
    return stacked

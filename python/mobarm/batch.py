# SPDX-License-Identifier: BSD-3-Clause
"""Many independent runs: parameter or disturbance sweeps, Monte Carlo over seeds."""
from __future__ import annotations

import os
import threading
from concurrent.futures import FIRST_EXCEPTION, Executor, Future, ThreadPoolExecutor, wait
from typing import Any, Callable, Iterable

import numpy as np

from . import _core
from .result import Result


def run_one(scenario: str | dict[str, Any], duration_s: float | None = None, decimation: int = 100,
            cancel: Any = None) -> dict[str, Any]:
    """One run as plain numpy arrays and the summary: picklable, so any Executor can carry it."""
    robot = _core.MobileManipulator(scenario)
    result = robot.run(duration_s=duration_s, decimation=decimation, cancel=cancel)
    out: dict[str, Any] = {name: np.array(getattr(result, name)) for name in Result.SIGNALS}
    out["summary"] = result.summary
    return out


def _validated(scenarios: list[Any]) -> None:
    """Every scenario built once before any run starts, so that entry 57 fails before 56 ran."""
    if not scenarios:
        raise ValueError("run_batch: scenarios is empty (give at least one preset name or scenario dict)")
    for i, s in enumerate(scenarios):
        try:
            _core.validate_scenario(s)
        except (ValueError, TypeError) as e:
            raise type(e)(f"scenarios[{i}]: {e}") from e


def run_batch(
    scenarios: Iterable[str | dict[str, Any]],
    duration_s: float | None = None,
    decimation: int = 100,
    executor: Executor | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Runs every scenario and stacks the signals: each becomes an array (len(scenarios), N, ...).

    Without `executor` a thread pool with one thread per core is used: each run is C++ with the
    GIL released, so threads run in parallel, and Ctrl-C or the first failure stops every run
    within milliseconds.  Any concurrent.futures.Executor works (a ProcessPoolExecutor, or a
    cluster's, e.g. dask.distributed.Client.get_executor()); there, runs not yet started are
    cancelled and running ones finish on their workers.  Runs must record the same number of
    ticks to stack (same duration and decimation).  `progress(done, total)` is called as runs end.
    """
    scenarios = list(scenarios)
    _validated(scenarios)
    if executor is None:
        cancel = threading.Event()
        with ThreadPoolExecutor(max_workers=min(len(scenarios), os.cpu_count() or 1)) as pool:
            try:
                return _gather(pool, scenarios, duration_s, decimation, cancel, progress)
            finally:
                cancel.set()  # a no-op once every run has ended; stops the rest otherwise
    return _gather(executor, scenarios, duration_s, decimation, None, progress)


def _gather(executor: Executor, scenarios: list[Any], duration_s: float | None, decimation: int,
            cancel: threading.Event | None, progress: Callable[[int, int], None] | None) -> dict[str, Any]:
    futures: list[Future] = [executor.submit(run_one, s, duration_s, decimation, cancel) if cancel is not None
                             else executor.submit(run_one, s, duration_s, decimation) for s in scenarios]
    try:
        pending = set(futures)
        while pending:
            # A bounded wait keeps the main thread where Ctrl-C can reach it.
            done, pending = wait(pending, timeout=0.1, return_when=FIRST_EXCEPTION)
            for f in done:
                if f.exception() is not None:
                    raise f.exception()
            if progress is not None and done:
                progress(len(futures) - len(pending), len(futures))
    except BaseException:
        for f in futures:
            f.cancel()
        raise
    runs = [f.result() for f in futures]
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

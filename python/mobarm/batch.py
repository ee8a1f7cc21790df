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


ENGINES: tuple[str, ...] = _core.ENGINES


def _plain(result: _core.RunResult) -> dict[str, Any]:
    """A run as plain numpy arrays and the summary: picklable, so any Executor can carry it."""
    out: dict[str, Any] = {name: np.array(getattr(result, name)) for name in Result.SIGNALS}
    out["summary"] = result.summary
    return out


def run_one(scenario: str | dict[str, Any], duration_s: float | None = None, decimation: int = 100,
            cancel: Any = None) -> dict[str, Any]:
    """One run as plain numpy arrays and the summary: picklable, so any Executor can carry it."""
    robot = _core.MobileManipulator(scenario)
    return _plain(robot.run(duration_s=duration_s, decimation=decimation, cancel=cancel))


def run_group(scenarios: list[str | dict[str, Any]], duration_s: float | None = None, decimation: int = 100,
              engine: str = "batched", cancel: Any = None) -> list[dict[str, Any]]:
    """Several runs in one call into the core, each as run_one returns it: with engine 'batched'
    BATCH_ROBOTS of them at a time in vector lanes (one thread)."""
    runs = _core.run_scenarios(list(scenarios), duration_s=duration_s, decimation=decimation, engine=engine,
                               cancel=cancel)
    return [_plain(r) for r in runs]


def engine_arg(engine: Any) -> str:
    """`engine` checked: one of ENGINES."""
    if not isinstance(engine, str) or engine not in ENGINES:
        raise _core.ParameterError(f"engine = {engine!r}: expected {' or '.join(repr(e) for e in ENGINES)}")
    return engine


def batch_key(scenario: dict[str, Any]) -> tuple[Any, ...]:
    """What the runs of one batch of the batched engine must share (host/batch.hpp's batch_key):
    runs sorted by it fill whole batches."""
    return tuple(scenario[k] for k in ("dt", "discretization", "wheel.delay_s", "servo.delay_s"))


def _validated(scenarios: list[Any]) -> list[dict[str, Any]]:
    """Every scenario built once before any run starts, so that entry 57 fails before 56 ran; the
    scenarios as dicts."""
    if not scenarios:
        raise ValueError("run_batch: scenarios is empty (give at least one preset name or scenario dict)")
    out = []
    for i, s in enumerate(scenarios):
        try:
            out.append(_core.validate_scenario(s))
        except (ValueError, TypeError) as e:
            raise type(e)(f"scenarios[{i}]: {e}") from e
    return out


def run_batch(
    scenarios: Iterable[str | dict[str, Any]],
    duration_s: float | None = None,
    decimation: int = 100,
    executor: Executor | None = None,
    progress: Callable[[int, int], None] | None = None,
    engine: str = "exact",
) -> dict[str, Any]:
    """Runs every scenario and stacks the signals: each becomes an array (len(scenarios), N, ...).

    Without `executor` a thread pool with one thread per core is used: each run is C++ with the
    GIL released, so threads run in parallel, and Ctrl-C or the first failure stops every run
    within milliseconds.  Any concurrent.futures.Executor works (a ProcessPoolExecutor, or a
    cluster's, e.g. dask.distributed.Client.get_executor()); there, runs not yet started are
    cancelled and running ones finish on their workers.  Runs must record the same number of
    ticks to stack (same duration and decimation).  `progress(done, total)` is called as runs end.
    `engine`: 'exact' (a task per run, each the single robot's run bit for bit) or 'batched' (a
    task per BATCH_ROBOTS runs stepped together in vector lanes: the same results within rounding,
    about twice the throughput).
    """
    engine = engine_arg(engine)
    scenarios = list(scenarios)
    checked = _validated(scenarios)
    if engine == "exact":
        groups = [[i] for i in range(len(scenarios))]
    else:
        # Runs that can share a batch next to each other; each task one batch.
        order = sorted(range(len(scenarios)), key=lambda i: (batch_key(checked[i]), i))
        groups = [order[k:k + _core.BATCH_ROBOTS] for k in range(0, len(order), _core.BATCH_ROBOTS)]
    if executor is None:
        cancel = threading.Event()
        with ThreadPoolExecutor(max_workers=min(len(groups), os.cpu_count() or 1)) as pool:
            try:
                return _gather(pool, scenarios, groups, duration_s, decimation, engine, cancel, progress)
            finally:
                cancel.set()  # a no-op once every run has ended; stops the rest otherwise
    return _gather(executor, scenarios, groups, duration_s, decimation, engine, None, progress)


def _gather(executor: Executor, scenarios: list[Any], groups: list[list[int]], duration_s: float | None,
            decimation: int, engine: str, cancel: threading.Event | None,
            progress: Callable[[int, int], None] | None) -> dict[str, Any]:
    def submit(group: list[int]) -> Future:
        if engine == "exact":
            args: tuple[Any, ...] = (run_one, scenarios[group[0]], duration_s, decimation)
        else:
            args = (run_group, [scenarios[i] for i in group], duration_s, decimation, engine)
        return executor.submit(*args, cancel) if cancel is not None else executor.submit(*args)

    futures: dict[Future, list[int]] = {submit(g): g for g in groups}
    runs: list[Any] = [None] * len(scenarios)
    try:
        pending = set(futures)
        finished = 0
        while pending:
            # A bounded wait keeps the main thread where Ctrl-C can reach it.
            done, pending = wait(pending, timeout=0.1, return_when=FIRST_EXCEPTION)
            for f in done:
                if f.exception() is not None:
                    raise f.exception()
                group, result = futures[f], f.result()
                for i, r in zip(group, result if engine != "exact" else [result]):
                    runs[i] = r
                finished += len(group)
            if progress is not None and done:
                progress(finished, len(scenarios))
    except BaseException:
        for f in futures:
            f.cancel()
        raise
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

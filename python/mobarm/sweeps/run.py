# SPDX-License-Identifier: BSD-3-Clause
"""Running a chunk of a sweep's runs in C++ and packing their results in the fixed shape."""
from __future__ import annotations

from typing import Any, Sequence

from .. import _core
from .limits import ERROR_CHARS, FAILED, OK
from .spec import Layout


def run_chunk(scenarios: Sequence[dict[str, Any]], decimation: int, shape: Layout,
              engine: str = "exact") -> dict[str, Any]:
    """Runs `scenarios` into arrays of `shape` in C++ with the GIL released: one after the other
    (engine 'exact'), or BATCH_ROBOTS at a time in vector lanes ('batched'); a scenario the core
    refuses is recorded as FAILED with its error.  What a Dask task runs; plain numpy in and out."""
    out: dict[str, Any] = shape.empty(len(scenarios))
    # With no signal recorded the run keeps only its first row (the summary sees every tick).
    every = decimation if shape.signals else 2**63 - 1
    # Each run's scenario is validated and built once, as it starts: by MobileManipulator, or by
    # run_scenarios with refused runs recorded rather than raised.
    if engine == "exact":
        for j, s in enumerate(scenarios):
            try:
                _store_run(out, j, _core.MobileManipulator(s).run(decimation=every), shape)
            except _DETERMINISTIC as e:
                _refused(out, j, e)
    elif scenarios:
        try:
            runs = _core.run_scenarios(list(scenarios), decimation=every, engine=engine, refused="record")
        except _DETERMINISTIC:
            # A scenario the call refuses as a whole (one that cannot be read): each on its own, so
            # that only that one is recorded as FAILED.
            return run_chunk(scenarios, decimation, shape, "exact")
        for j, result in enumerate(runs):
            if isinstance(result, BaseException):
                _refused(out, j, result)
                continue
            try:
                _store_run(out, j, result, shape)
            except _DETERMINISTIC as e:  # the same on every rerun: recorded, never raised to the client
                _refused(out, j, e)
    out["mobarm"] = _core.__version__
    return out


#: What a run's failure is when it would fail again on any rerun (the scenario, not the cluster).
_DETERMINISTIC = (ValueError, TypeError, OverflowError, IndexError)


def _refused(out: dict[str, Any], j: int, e: BaseException) -> None:
    out["status"][j] = FAILED
    out["error"][j] = f"{type(e).__name__}: {e}"[:ERROR_CHARS]


def _store_run(out: dict[str, Any], j: int, result: Any, shape: Layout) -> None:
    """Run `j`'s result into the chunk's arrays (FAILED when it recorded more rows than the store holds)."""
    rows = result.rows
    if shape.signals and rows > shape.rows:
        out["status"][j] = FAILED
        out["error"][j] = f"recorded {rows} rows, the store holds {shape.rows}"
        return
    summary = result.summary
    for key, value in summary.items():
        if isinstance(value, (list, tuple)) and key in shape.summaries and len(value) > shape.summaries[key][0]:
            out["status"][j] = FAILED
            out["error"][j] = f"summary {key} has {len(value)} entries, the store holds {shape.summaries[key][0]}"
            return
    for name in shape.signals:
        out[f"signal.{name}"][j, :rows] = getattr(result, name)
    for key, value in summary.items():
        if key not in shape.summaries:
            continue
        if isinstance(value, (list, tuple)):
            out[f"summary.{key}"][j, :len(value)] = value
        else:
            out[f"summary.{key}"][j] = value
    out["records"][j] = rows if shape.signals else 0
    out["status"][j] = OK

# SPDX-License-Identifier: BSD-3-Clause
"""The Zarr store of a sweep: created whole, resumed by its status, written chunk by chunk, opened as xarray."""
from __future__ import annotations

import shutil
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .. import _core
from .._files import jsonable, to_json
from .limits import DISTRIBUTIONS, PENDING, SweepError, _STORE_ATTR
from .spec import Layout, Sweep, sweep_id
from .run import run_chunk


@dataclass
class SweepReport:
    """What a sweep call did: runs in the sweep, computed now, found in the store, refused by the
    core (recorded with their errors), lost (a worker or the cluster failed; a rerun computes
    them), and the wall time of the runs (first task submitted to last stored; not the cluster's
    start-up or the store's creation)."""

    store: Path
    runs: int
    computed: int = 0
    reused: int = 0
    failed: int = 0
    lost: int = 0
    lost_error: str = ""
    wall_s: float = 0.0
    workers: int = 0

    @property
    def complete(self) -> bool:
        """True when every run of the sweep has its results in the store."""
        return self.lost == 0 and self.computed + self.reused == self.runs

    def open(self):
        """The results as an xarray Dataset (lazy, backed by the store)."""
        return open_sweep(self.store)


def open_sweep(store: str | Path):
    """xarray.open_zarr of a sweep store (its arrays lazy); `status == 1` marks completed runs."""
    import xarray as xr

    return xr.open_zarr(str(store), consolidated=True)


#: Runs per block when a store's per-run coordinates are written (and per dask chunk of its
#: arrays): the store is created in time and memory bounded by this, not by the number of runs.
_COORDINATE_BLOCK = 1 << 16


def _value_column(values: list[Any]) -> np.ndarray:
    """An axis's values as one array (a JSON string per value where they are not all numbers,
    booleans or strings)."""
    column = None
    if all(isinstance(v, bool) for v in values):
        column = np.array(values, dtype=bool)
    elif all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        column = np.array(values, dtype=np.int64) if all(abs(v) < 2**63 for v in values) else None
    elif all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        column = np.array(values, dtype=np.float64)
    elif all(isinstance(v, str) for v in values):
        column = np.array(values, dtype=str)
    if column is None:
        column = np.array([to_json(v).replace("\n", "").replace(" ", "") for v in values], dtype=str)
    return column


def _create_store(sweep: Sweep, shape: Layout, store: Path) -> None:
    """Metadata, empty arrays and the per-run coordinates, written into a temporary folder renamed
    onto `store`: a store exists whole or not at all.  Nothing here holds an array of all the
    runs: the arrays are empty (their fill value), and each swept field's coordinate is written
    in blocks of _COORDINATE_BLOCK runs, from the axis's values and the run's grid position."""
    import dask.array as da
    import xarray as xr
    import zarr

    n, c = sweep.runs, sweep.chunk_runs
    block = c * max(1, _COORDINATE_BLOCK // c)  # whole store chunks per dask chunk
    sizes = [m for _, m in sweep.dims]
    dim_index = {d: i for i, (d, _) in enumerate(sweep.dims)}
    coords: dict[str, Any] = {}
    ticks = np.arange(shape.rows, dtype=np.int64) * sweep.decimation
    coords["time"] = ("time", ticks.astype(np.float64) * sweep.base["dt"], {"units": "s"})
    units = {k: u for k, u, *_ in _core.scenario_fields()}
    columns = {a.field: _value_column(a.values) for a in sweep.axes}
    encoding: dict[str, Any] = {}
    for a in sweep.axes:
        column = columns[a.field]
        # Lazy placeholders: the values are written below, block by block.
        coords[a.field] = ("run", da.zeros(n, dtype=column.dtype, chunks=block),
                           {"units": units.get(a.key, ""), "sweep_dim": a.dim, "sweep_kind": a.kind})
        encoding[a.field] = {"chunks": (block,)}
    variables: dict[str, Any] = {}
    for name, array in shape.empty(1).items():
        dims: tuple[str, ...] = ("run",)
        if name.startswith("signal."):
            signal = name.split(".", 1)[1]
            labels = shape.signals[signal][0]
            dims = ("run", "time") if len(labels) == 1 else ("run", "time", f"{signal}_component")
            if len(labels) > 1:
                coords[f"{signal}_component"] = list(labels)
        elif name.startswith("summary.") and array.ndim == 2:
            dims = ("run", f"{name.split('.', 1)[1]}_index")
        full = (n, *array.shape[1:])
        variables[name] = (dims, da.full(full, array.flat[0], dtype=array.dtype, chunks=(block, *array.shape[1:])))
        encoding[name] = {"chunks": (c, *array.shape[1:])}
    attrs = {_STORE_ATTR: to_json(sweep.definition()), "runs": n, "chunk_runs": c,
             "swept_fields": [a.field for a in sweep.axes], "sweep_id": sweep_id(sweep),
             "status": "0 not computed, 1 ran, 2 refused by the core (see error)",
             "run": "the run index is the position along the run dimension (Sweep.scenario(i) is run i)"}
    ds = xr.Dataset(variables, coords=coords, attrs=attrs)
    for signal_name, unit, description, _ in _core.signal_fields():
        if f"signal.{signal_name}" in ds:
            ds[f"signal.{signal_name}"].attrs.update(units=unit, description=description)
    tmp = store.with_name(f".{store.name}.{uuid.uuid4().hex}.partial")
    try:
        # Zarr format 2: fixed-width strings (errors, modes) and consolidated metadata are part of
        # its specification, readable by every Zarr implementation; in format 3 both are still
        # unstable extensions.  compute=False: metadata only; the arrays read as their fill value.
        ds.to_zarr(str(tmp), mode="w-", compute=False, encoding=encoding, zarr_format=2, consolidated=True)
        group = zarr.open_group(str(tmp), mode="r+", zarr_format=2)
        for lo in range(0, n, block):
            position = np.unravel_index(np.arange(lo, min(n, lo + block)), sizes)
            for a in sweep.axes:
                group[a.field][lo:lo + position[0].size] = columns[a.field][position[dim_index[a.dim]]]
        tmp.rename(store)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _stored_definition(store: Path) -> dict[str, Any] | None:
    import json

    import zarr

    try:
        group = zarr.open_group(str(store), mode="r")
        return json.loads(group.attrs[_STORE_ATTR])
    except Exception:  # any reason the folder is not a readable sweep store
        return None


def _differences(old: dict[str, Any], new: dict[str, Any], prefix: str = "") -> list[str]:
    out: list[str] = []
    for k in sorted(set(old) | set(new)):
        a, b = old.get(k), new.get(k)
        if isinstance(a, list) and isinstance(b, list) and len(a) == len(b) and all(
                isinstance(x, dict) for x in a + b):
            for i, (x, y) in enumerate(zip(a, b)):
                out += _differences(x, y, f"{prefix}{k}[{i}].")
        elif isinstance(a, dict) and isinstance(b, dict):
            out += _differences(a, b, f"{prefix}{k}.")
        elif a != b:
            out.append(f"{prefix}{k}: {str(a)[:60]} -> {str(b)[:60]}")
    return out


def _stored_status(sweep: Sweep, store: Path, force: bool) -> np.ndarray | None:
    """The status of the sweep's own store at `store`, to resume; None when there is none (no
    store, or with `force` a store of another sweep, replaced later).  A folder that is not a
    sweep store, or another sweep's store without `force`, is refused."""
    import zarr

    if not store.exists():
        return None
    previous = _stored_definition(store)
    if previous is None:
        raise SweepError(f"store {str(store)!r} exists and is not a mobarm sweep store; give another path")
    current = jsonable(sweep.definition())
    if previous != current:
        if force:
            return None
        changed = _differences(previous, current)
        more = f" and {len(changed) - 3} more" if len(changed) > 3 else ""
        raise SweepError(f"store {str(store)!r} holds another sweep ({'; '.join(changed[:3])}{more}); "
                         f"give another store, or force=True (--force) to replace it")
    group = zarr.open_group(str(store), mode="r")
    step = max(1, sweep.runs // 64)
    for a in sweep.axes:  # the same definition must give the same draws (another numpy might not)
        if a.kind not in DISTRIBUTIONS:
            continue
        fresh = np.array([sweep.coordinates(i)[a.field] for i in range(0, sweep.runs, step)])
        if not np.array_equal(group[a.field][::step], fresh):
            if force:
                return None
            raise SweepError(f"store {str(store)!r}: the values of {a.field!r} differ from this sweep's draws "
                             f"(another numpy?); give another store, or force=True to recompute")
    return np.asarray(group["status"][:])


def _chunks_to_run(status: np.ndarray, c: int) -> list[int]:
    """Chunks with a run not yet computed (a chunk is written and marked as a whole)."""
    pending = status == PENDING
    return [k for k in range(-(-len(status) // c)) if pending[k * c:(k + 1) * c].any()]


_GROUPS: dict[tuple[str, str], Any] = {}


def _store_group(store: str, sweep_id: str) -> Any:
    """The store opened for writing on this worker, once per worker process, checked to be the
    sweep's own: a worker on another machine that sees no such folder (or another store under the
    same path) must not write its results into it."""
    import zarr

    group = _GROUPS.get((store, sweep_id))
    if group is None:
        try:
            group = zarr.open_group(store, mode="r+", zarr_format=2)
            found = group.attrs.get("sweep_id")
        except Exception as e:  # any reason the store cannot be opened here
            found = f"unreadable ({type(e).__name__})"
        if found != sweep_id:
            import socket

            raise SweepError(f"worker on {socket.gethostname()}: the store {store!r} is not this sweep's there "
                             f"(found {found!r}); the store must be a path every worker sees (a shared filesystem)")
        _GROUPS[(store, sweep_id)] = group
    return group


def store_chunk(store: str, sweep_id: str, start: int, scenarios: Sequence[dict[str, Any]], decimation: int,
                shape: Layout, engine: str = "exact") -> dict[str, Any]:
    """What a Dask task runs: run_chunk, then every result array into its region of `store`, in the
    worker, so results never pass through the client.  The status is left to the client, written
    once the task has returned: a run is marked complete only when all its data is stored."""
    group = _store_group(store, sweep_id)
    result = run_chunk(scenarios, decimation, shape, engine)
    n = len(scenarios)
    for name, array in result.items():
        if name not in ("status", "mobarm"):
            group[name][start:start + n] = array
    return {"status": result["status"], "mobarm": result["mobarm"]}

# SPDX-License-Identifier: BSD-3-Clause
"""Tables of a finished sweep: the summaries as CSV, statistics and failures as text."""
from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from .. import _core
from .._files import atomic_path, output_file
from .limits import FAILED, OK, SweepError, _FIELD
from .store import open_sweep


def summary_table(store: str | Path, path: str | Path) -> Path:
    """One CSV row per run: run, status, error, the swept values, every summary (vectors as
    key[i] columns).  Read chunk by chunk from the store; written whole or not at all."""
    import csv

    path = output_file("path", path)
    ds = open_sweep(store)
    swept = swept_fields(ds)
    summaries = [name for name in ds.data_vars if name.startswith("summary.")]
    units = {k: u for k, u, *_ in _core.scenario_fields()}
    header = ["run", "status", "error", *(_with_unit(name, units) for name in swept)]
    for name in summaries:
        key = name.split(".", 1)[1]
        header += [key] if ds[name].ndim == 1 else [f"{key}[{i}]" for i in range(ds[name].shape[1])]
    c = int(ds.attrs.get("chunk_runs", 1024))
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        for start in range(0, ds.sizes["run"], max(c, 1024)):
            part = ds.isel(run=slice(start, start + max(c, 1024))).compute()
            columns: list[np.ndarray] = [np.arange(start, start + part.sizes["run"]), part["status"].values,
                                         part["error"].values]
            columns += [part[name].values for name in swept]
            for name in summaries:
                values = part[name].values
                columns += [values] if values.ndim == 1 else [values[:, i] for i in range(values.shape[1])]
            for row in zip(*columns):
                writer.writerow([_cell(v) for v in row])
    return path


def _with_unit(field: str, units: dict[str, str]) -> str:
    """A swept field's CSV column: its name and unit ('base.v_max [m/s]'; of a list's element, the
    element's: 'pushes[0][1] [m]')."""
    m = _FIELD.match(field)
    key, indices = (m.group(1), re.findall(r"\[([0-9]+)\]", m.group(2))) if m else (field, [])
    unit = units.get(key, "")
    parts = [u.strip() for u in unit.split(",")]
    # A per-component unit ("s, m, m": one per element of a row) names the element's; a shorthand
    # such as "m, rad" (x, y, z and a gripper angle) stays whole.
    if len(parts) > 2 and len(indices) >= 2 and int(indices[-1]) < len(parts):
        unit = parts[int(indices[-1])]
    return f"{field} [{unit}]" if unit else field


def swept_fields(dataset: Any) -> list[str]:
    """The swept fields of a sweep's Dataset, in the order of the sweep's axes."""
    return list(dataset.attrs["swept_fields"])


def select_summary(lengths: dict[str, int], text: Any) -> tuple[str, int | None]:
    """`text` ("switch_time_s", or "peak_voltage_v[1]" for one entry of a vector) checked against
    the summary `lengths` (0 for a scalar): (key, index or None)."""
    if not isinstance(text, str):
        raise SweepError(f"summary = {text!r}: expected a summary key")
    m = re.fullmatch(r"([a-z_0-9]+)(?:\[([0-9]+)\])?", text)
    if m is None or m.group(1) not in lengths:
        raise SweepError(f"summary {text!r}: not a run summary (expected one of {', '.join(sorted(lengths))})")
    key, index = m.group(1), m.group(2)
    n = lengths[key]
    if n and index is None:
        raise SweepError(f"summary {text!r}: {key} has {n} entries; name one, {key}[0] .. {key}[{n - 1}]")
    if not n and index is not None:
        raise SweepError(f"summary {text!r}: {key} is a single value")
    if index is not None and int(index) >= n:
        raise SweepError(f"summary {text!r}: index {index} out of range ({key} has {n} entries)")
    return key, None if index is None else int(index)


def statistics_table(dataset: Any) -> str:
    """Each numeric scalar summary over the runs that ran: how many have a finite value, min,
    median, max."""
    ran = dataset["status"].values == OK
    lines = [f"  {'summary':28} {'finite':>8} {'min':>12} {'median':>12} {'max':>12}"]
    for name in dataset.data_vars:
        if not name.startswith("summary.") or dataset[name].ndim != 1 or dataset[name].dtype.kind not in "fiu":
            continue
        values = dataset[name].values[ran].astype(float)
        finite = values[np.isfinite(values)]
        shown = [f"{f(finite):12.6g}" if len(finite) else f"{'-':>12}" for f in (np.min, np.median, np.max)]
        lines.append(f"  {name.split('.', 1)[1]:28} {len(finite):8d} {' '.join(shown)}")
    return "\n".join(lines) + "\n"


def failure_table(dataset: Any, limit: int = 5) -> str:
    """The distinct errors of runs the core refused, most frequent first, with a run to look at."""
    status, errors = dataset["status"].values, dataset["error"].values
    failed = np.flatnonzero(status == FAILED)
    if not len(failed):
        return ""
    messages, first, counts = np.unique(errors[failed], return_index=True, return_counts=True)
    order = np.argsort(-counts, kind="stable")
    lines = [f"  {len(failed)} runs refused by the core:"]
    for k in order[:limit]:
        lines.append(f"    {counts[k]:6d} x {messages[k]} (e.g. run {failed[first[k]]})")
    if len(order) > limit:
        lines.append(f"    ... and {len(order) - limit} other errors (the summary CSV lists every run)")
    return "\n".join(lines) + "\n"


def _cell(v: Any) -> str:
    if isinstance(v, (float, np.floating)):
        return "" if math.isnan(v) else repr(float(v))
    if isinstance(v, np.generic):
        return str(v.item())
    return str(v)

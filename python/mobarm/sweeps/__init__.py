# SPDX-License-Identifier: BSD-3-Clause
"""Sweeps and Monte Carlo over scenario fields on Dask distributed, streamed to a Zarr store.

A sweep is a base scenario and axes over its fields.  A sweep file is a scenario file (preset and
overrides, as ``mobarm run`` reads it) with a ``[sweep]`` table::

    preset = "paper"
    duration_s = 110.0

    [sweep]
    decimation = 1000                 # record every 1000th tick (0.1 s); default 1000
    signals = ["pose", "mode"]        # recorded signals; default all, [] for summaries only
    samples = 100                     # random draws (needed with random axes)
    seed = 7

    [[sweep.axes]]
    field = "base.v_max"              # any scenario field ...
    values = [0.3, 0.4]
    [[sweep.axes]]
    field = "pushes[1][1]"            # ... or an element of a list field (row 1, column 1)
    grid = {start = 0.0, stop = 2.0, num = 5}   # inclusive; scale = "log" for a geometric grid
    [[sweep.axes]]
    field = "wheel.b0"
    normal = {mean = 41.83, std = 2.0}          # or uniform = {low, high}, lognormal = {mu, sigma}

Runs are the Cartesian product of the axes, first axis slowest; axes that share a ``zip`` name
advance together (equal lengths); every random axis draws ``samples`` values, together forming
the ``sample`` dimension, from its own stream (seed, axis position), so adding an axis does not
change the others' draws.

Each Dask task runs a chunk of runs in C++ (the GIL released) and writes their fixed-shape arrays
into the chunk's region of the store (chunks of the store and of the work coincide, so no two
tasks write the same file); the client marks the chunk's runs done once the task has returned, so
results never pass through the client and a store always tells which runs are complete (the
store must be a path every worker sees).  Running the same sweep on the same store again computes
only the runs not marked.
"""
from __future__ import annotations

# The package's parts, one concept each: limits (defaults, status codes, SweepError), axes, spec
# (the definition and its runs' shape), run (a chunk in C++), store (Zarr), report (tables) and
# cluster (Dask).
from .axes import Axis
from .cluster import sweep
from .limits import (  # noqa: F401 (the limits and status codes, read as mobarm.sweeps.OK)
    DEFAULT_CHUNK_RUNS, DEFAULT_DECIMATION, DEFAULT_MAX_CHUNK_BYTES, DISTRIBUTIONS, ERROR_CHARS, FAILED, KINDS,
    MAX_CHUNK_RUNS, MAX_RUNS, MIN_CHUNKS, OK, PENDING, SweepError)
from .report import failure_table, select_summary, statistics_table, summary_table, swept_fields
from .run import run_chunk
from .spec import Layout, Sweep, iter_runs, layout, load_sweep, sweep_id
from .store import SweepReport, open_sweep, store_chunk

__all__ = [
    "SweepError", "Axis", "Layout", "Sweep", "sweep_id", "load_sweep", "layout", "run_chunk", "SweepReport",
    "open_sweep", "store_chunk", "sweep", "summary_table", "swept_fields", "select_summary",
    "statistics_table", "failure_table", "iter_runs"
]

# The public names are documented, pickled and shown as the package's, wherever they are defined.
for _name in __all__:
    globals()[_name].__module__ = __name__
del _name

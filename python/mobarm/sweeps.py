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

import math
import re
import shutil
import sys
import time
import tomllib
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator, Sequence

import numpy as np

from . import _core
from ._checks import real, round_ticks, whole
from ._files import atomic_path, jsonable, output_file, output_folder, to_json
from .batch import ENGINES
from .scenario import ScenarioError

__all__ = [
    "SweepError", "Axis", "Layout", "Sweep", "sweep_id", "load_sweep", "layout", "run_chunk", "SweepReport",
    "open_sweep", "store_chunk", "sweep", "summary_table", "swept_fields", "select_summary",
    "statistics_table", "failure_table", "iter_runs"
]

# The client holds each axis's values and the status (1 byte per run); a run's coordinates and its
# scenario are worked out from its index when needed, so nothing else grows with the runs.
MAX_RUNS = 10**7
MAX_CHUNK_RUNS = 10**5
# Runs per task and per stored chunk, by default: each chunk costs about 2 ms per stored array to
# write (35 arrays with every signal), small against 32 runs, and little to lose to Ctrl-C; a small
# sweep is cut into at least 16 chunks so that its workers finish together.  The chunking is fixed
# by the sweep alone (not by the cluster), so any cluster can resume a store.
DEFAULT_CHUNK_RUNS = 32
MIN_CHUNKS = 16
DEFAULT_DECIMATION = 1000
DEFAULT_MAX_CHUNK_BYTES = 256 * 2**20
ERROR_CHARS = 240
# status: 0 = not computed (yet), 1 = ran, 2 = refused by the core (its error in `error`)
PENDING, OK, FAILED = 0, 1, 2
DISTRIBUTIONS = {"uniform": ("low", "high"), "normal": ("mean", "std"), "lognormal": ("mu", "sigma")}
KINDS = ("values", "grid", *DISTRIBUTIONS)
_AXIS_KEYS = {"field", "zip", *KINDS}
_SWEEP_KEYS = {"axes", "samples", "seed", "decimation", "signals", "chunk_runs", "engine", "scenario"}
_FIELD = re.compile(r"^([A-Za-z_][A-Za-z0-9_.]*)((?:\[[0-9]+\])*)$")
_STORE_ATTR = "mobarm_sweep"


class SweepError(ScenarioError):
    """A sweep definition, store or cluster that cannot be used; names the key and the value."""


@dataclass(frozen=True)
class Axis:
    """One swept field: `values` (the values a run gets, in order) and its dimension `dim`."""

    field: str
    key: str
    indices: tuple[int, ...]
    kind: str
    params: dict[str, Any]
    values: list[Any]
    dim: str


@dataclass(frozen=True)
class Layout:
    """The fixed shape of one run's results: what the store holds and a task returns."""

    rows: int
    signals: dict[str, tuple[tuple[str, ...], str]]  # name -> (column labels, dtype)
    summaries: dict[str, tuple[int, str]]  # key -> (length, 0 for a scalar; dtype)

    def empty(self, n: int) -> dict[str, np.ndarray]:
        """The arrays of `n` runs' results, filled with "no value" (NaN, 0, "")."""
        out: dict[str, np.ndarray] = {
            "status": np.zeros(n, np.int8),
            "error": np.full(n, "", f"<U{ERROR_CHARS}"),
            "records": np.zeros(n, np.int64),
        }
        for name, (labels, dtype) in self.signals.items():
            shape = (n, self.rows) if len(labels) == 1 else (n, self.rows, len(labels))
            out[f"signal.{name}"] = np.zeros(shape, dtype) if np.dtype(dtype).kind in "iu" else np.full(shape, np.nan)
        for key, (length, dtype) in self.summaries.items():
            shape = (n,) if length == 0 else (n, length)
            if np.dtype(dtype).kind == "U":
                out[f"summary.{key}"] = np.full(shape, "", dtype)
            elif np.dtype(dtype).kind in "iu":
                out[f"summary.{key}"] = np.zeros(shape, dtype)
            else:
                out[f"summary.{key}"] = np.full(shape, np.nan)
        return out

    def chunk_bytes(self, n: int) -> int:
        """Bytes the results of `n` runs take in memory."""
        per_run = sum(self.rows * len(labels) * np.dtype(d).itemsize for labels, d in self.signals.values())
        return n * (per_run + ERROR_CHARS * 4 + 64 * (len(self.summaries) + 1))


def _field_path(where: str, text: Any, base: dict[str, Any]) -> tuple[str, tuple[int, ...]]:
    if not isinstance(text, str):
        raise SweepError(f"{where} = {text!r}: expected a scenario key such as 'base.v_max' or 'pushes[1][0]'")
    m = _FIELD.match(text)
    if m is None:
        raise SweepError(f"{where} = {text!r}: expected a scenario key, optionally indexed ('pushes[1][0]')")
    key, indices = m.group(1), tuple(int(i) for i in re.findall(r"\[([0-9]+)\]", m.group(2)))
    if key not in base or key == "name":
        raise SweepError(f"{where} = {text!r}: unknown scenario key {key!r} (mobarm params lists the keys)")
    value = base[key]
    for depth, i in enumerate(indices):
        if not isinstance(value, (list, tuple)):
            raise SweepError(f"{where} = {text!r}: {key}{''.join(f'[{j}]' for j in indices[:depth])} is not a list")
        if i >= len(value):
            raise SweepError(f"{where} = {text!r}: index {i} out of range (the base scenario's "
                             f"{key}{''.join(f'[{j}]' for j in indices[:depth])} has {len(value)} entries)")
        value = value[i]
    return key, indices


def _assigned(scenario: dict[str, Any], key: str, indices: tuple[int, ...], value: Any) -> None:
    if not indices:
        scenario[key] = value
        return

    def listed(v: Any) -> Any:
        return [listed(x) for x in v] if isinstance(v, (list, tuple)) else v

    root = listed(scenario[key])
    node = root
    for i in indices[:-1]:
        node = node[i]
    node[indices[-1]] = value
    scenario[key] = root


def _axis(i: int, spec: Any, base: dict[str, Any], samples: int | None, seed: int) -> Axis:
    where = f"sweep.axes[{i}]"
    if not isinstance(spec, dict):
        raise SweepError(f"{where} = {spec!r}: expected a table with 'field' and one of {', '.join(KINDS)}")
    unknown = sorted(set(spec) - _AXIS_KEYS)
    if unknown:
        raise SweepError(f"{where}.{unknown[0]} = {spec[unknown[0]]!r}: unknown axis key "
                         f"(expected field, zip and one of {', '.join(KINDS)})")
    if "field" not in spec:
        raise SweepError(f"{where}: no 'field' (the scenario key to sweep)")
    key, indices = _field_path(f"{where}.field", spec["field"], base)
    kinds = [k for k in KINDS if k in spec]
    if len(kinds) != 1:
        raise SweepError(f"{where} ({spec['field']}): give exactly one of {', '.join(KINDS)} (got "
                         f"{', '.join(kinds) or 'none'})")
    kind = kinds[0]
    raw = spec[kind]
    name = f"{where}.{kind}"
    zip_name = spec.get("zip")
    if zip_name is not None:
        if not isinstance(zip_name, str) or not zip_name.isidentifier():
            raise SweepError(f"{where}.zip = {zip_name!r}: expected a name (letters, digits, _)")
        if zip_name in ("run", "time", "sample") or zip_name in base:
            raise SweepError(f"{where}.zip = {zip_name!r}: taken (by the store's dimensions or a scenario key)")
        if kind in DISTRIBUTIONS:
            raise SweepError(f"{where}.zip = {zip_name!r}: random axes already advance together (the samples)")
    params: dict[str, Any] = {}
    if kind == "values":
        if not isinstance(raw, (list, tuple)) or not raw:
            raise SweepError(f"{name} = {raw!r}: expected a non-empty list of values")
        if len(raw) > MAX_RUNS:
            raise SweepError(f"{name}: {len(raw)} values, at most {MAX_RUNS}")
        values = [v.item() if isinstance(v, np.generic) else v for v in raw]
    elif kind == "grid":
        if not isinstance(raw, dict):
            raise SweepError(f"{name} = {raw!r}: expected {{start = ..., stop = ..., num = ...}}")
        extra = sorted(set(raw) - {"start", "stop", "num", "scale"})
        if extra:
            raise SweepError(f"{name}.{extra[0]} = {raw[extra[0]]!r}: unknown (expected start, stop, num, scale)")
        for k in ("start", "stop", "num"):
            if k not in raw:
                raise SweepError(f"{name}: no {k!r}")
        start, stop = real(f"{name}.start", raw["start"], error=SweepError), real(f"{name}.stop", raw["stop"],
                                                                                    error=SweepError)
        num = whole(f"{name}.num", raw["num"], 1, MAX_RUNS, error=SweepError)
        scale = raw.get("scale", "linear")
        if scale not in ("linear", "log"):
            raise SweepError(f"{name}.scale = {scale!r}: expected 'linear' or 'log'")
        if scale == "log" and not (start > 0 and stop > 0):
            raise SweepError(f"{name}: a log grid needs start > 0 and stop > 0 (got {start!r}, {stop!r})")
        with np.errstate(over="ignore", invalid="ignore"):
            grid = np.geomspace(start, stop, num) if scale == "log" else np.linspace(start, stop, num)
        if not np.all(np.isfinite(grid)):
            raise SweepError(f"{name}: the grid from {start!r} to {stop!r} overflows a double")
        values = grid.tolist()
        params = {"start": start, "stop": stop, "num": num, "scale": scale}
    else:
        if not isinstance(raw, dict):
            raise SweepError(f"{name} = {raw!r}: expected {{{' = ..., '.join(DISTRIBUTIONS[kind])} = ...}}")
        names = DISTRIBUTIONS[kind]
        extra = sorted(set(raw) - set(names))
        if extra:
            raise SweepError(f"{name}.{extra[0]} = {raw[extra[0]]!r}: unknown (expected {', '.join(names)})")
        for k in names:
            if k not in raw:
                raise SweepError(f"{name}: no {k!r}")
        a = real(f"{name}.{names[0]}", raw[names[0]], error=SweepError)
        b = real(f"{name}.{names[1]}", raw[names[1]], error=SweepError,
                 positive=kind != "uniform", allow_zero=True)
        if kind == "uniform" and not a <= b:
            raise SweepError(f"{name}: low = {a!r} > high = {b!r}")
        if samples is None:
            raise SweepError(f"{where} ({spec['field']}): a random axis needs sweep.samples (how many draws)")
        rng = np.random.default_rng([seed, i])
        with np.errstate(over="ignore", invalid="ignore"):
            if kind == "uniform":
                drawn = rng.uniform(a, b, samples)
            elif kind == "normal":
                drawn = rng.normal(a, b, samples)
            else:
                drawn = rng.lognormal(a, b, samples)
        if not np.all(np.isfinite(drawn)):
            raise SweepError(f"{name}: the draws overflow a double ({names[0]} = {a!r}, {names[1]} = {b!r})")
        values = drawn.tolist()
        params = {names[0]: a, names[1]: b}
    dim = "sample" if kind in DISTRIBUTIONS else (zip_name or spec["field"])
    return Axis(spec["field"], key, indices, kind, params, values, dim)


@dataclass(frozen=True)
class Sweep:
    """A parsed, validated sweep: the base scenario, the axes, how runs are recorded."""

    name: str
    base: dict[str, Any]
    axes: tuple[Axis, ...]
    dims: tuple[tuple[str, int], ...]
    decimation: int
    signals: tuple[str, ...]
    chunk_runs: int
    samples: int | None
    seed: int
    engine: str = "exact"
    runs: int = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "runs", math.prod(n for _, n in self.dims))

    def coordinates(self, index: int) -> dict[str, Any]:
        """The swept fields' values of run `index`."""
        index = whole("run index", index, 0, self.runs - 1, error=SweepError)
        position = dict(zip((d for d, _ in self.dims), np.unravel_index(int(index), [n for _, n in self.dims])))
        return {a.field: a.values[int(position[a.dim])] for a in self.axes}

    def scenario(self, index: int) -> dict[str, Any]:
        """The scenario of run `index` (0 <= index < runs), as mobarm.run takes it."""
        s = dict(self.base)
        values = self.coordinates(index)
        for a in self.axes:
            _assigned(s, a.key, a.indices, values[a.field])
        s["name"] = f"{self.name}[{index}]"
        return s

    def definition(self) -> dict[str, Any]:
        """Everything the results depend on, as JSON-able data: a store holds this, and a rerun on
        the store resumes only when it is the same."""
        return jsonable({
            "mobarm": _core.__version__,
            "scenario": {k: v for k, v in self.base.items() if k != "name"},
            "axes": [{"field": a.field, "kind": a.kind, "dim": a.dim,
                      **({"values": a.values} if a.kind == "values" else {"params": a.params})} for a in self.axes],
            "samples": self.samples, "seed": self.seed,
            "decimation": self.decimation, "signals": list(self.signals), "chunk_runs": self.chunk_runs,
            "engine": self.engine,
        })


def sweep_id(sweep: Sweep) -> str:
    """A digest of the sweep's definition: what a worker checks before writing into a store."""
    import hashlib

    return hashlib.sha256(to_json(sweep.definition()).encode()).hexdigest()[:32]


def _signal_names() -> tuple[str, ...]:
    return tuple(name for name, *_ in _core.signal_fields() if name != "time")


def load_sweep(source: str | Path | dict[str, Any]) -> Sweep:
    """A sweep from a sweep file (a scenario file with a ``[sweep]`` table) or a dict: the
    ``[sweep]`` table's keys plus ``scenario`` (a preset name, a scenario file or a dict from
    load_scenario).  Every key and value is checked here (SweepError naming it); the scenario of
    each run is checked when it runs, and a refused one is recorded, not raised."""
    if isinstance(source, dict):
        table = dict(source)
        scenario = table.pop("scenario", "paper")
        if isinstance(scenario, dict):
            base = dict(scenario)
            name = str(base.get("name", "sweep"))
        elif isinstance(scenario, (str, Path)):
            name, base = _core.load_scenario_file(str(scenario))
        else:
            raise SweepError(f"scenario = {scenario!r}: expected a preset name, a scenario file or a dict")
        where = "sweep"
    elif isinstance(source, (str, Path)):
        path = Path(source)
        if path.suffix != ".toml":
            raise SweepError(f"sweep file {str(path)!r}: expected a .toml file")
        try:
            text = path.read_text()
        except (OSError, UnicodeDecodeError) as e:
            raise SweepError(f"cannot read sweep file {str(path)!r}: {e}") from None
        try:
            parsed = tomllib.loads(text)
        except tomllib.TOMLDecodeError as e:
            raise SweepError(f"sweep file {str(path)!r} is not valid TOML: {e}") from None
        table = parsed.get("sweep")
        if not isinstance(table, dict):
            raise SweepError(f"sweep file {str(path)!r}: no [sweep] table (a sweep file is a scenario file "
                             f"with a [sweep] table and its [[sweep.axes]])")
        if "scenario" in table:
            raise SweepError(f"sweep file {str(path)!r}: sweep.scenario: the file itself is the base scenario")
        name, base = _core.load_scenario_file(str(path), [], ["sweep"])
        where = "sweep"
    else:
        raise SweepError(f"sweep = {source!r}: expected a sweep file (.toml) or a dict")
    unknown = sorted(set(table) - _SWEEP_KEYS)
    if unknown:
        raise SweepError(f"{where}.{unknown[0]} = {table[unknown[0]]!r}: unknown sweep key "
                         f"(expected {', '.join(sorted(_SWEEP_KEYS - {'scenario'}))})")
    base = _core.validate_scenario(base)
    seed = whole("sweep.seed", table.get("seed", 0), 0, 2**63 - 1, error=SweepError)
    samples = table.get("samples")
    if samples is not None:
        samples = whole("sweep.samples", samples, 1, MAX_RUNS, error=SweepError)
    decimation = whole("sweep.decimation", table.get("decimation", DEFAULT_DECIMATION), 1, 2**63 - 1,
                       error=SweepError)
    chunk_runs = table.get("chunk_runs")
    if chunk_runs is not None:
        chunk_runs = whole("sweep.chunk_runs", chunk_runs, 1, MAX_CHUNK_RUNS, error=SweepError)
    engine = table.get("engine", "exact")
    if not isinstance(engine, str) or engine not in ENGINES:
        raise SweepError(f"sweep.engine = {engine!r}: expected {' or '.join(repr(e) for e in ENGINES)}")
    known = _signal_names()
    signals = table.get("signals", list(known))
    if not isinstance(signals, (list, tuple)) or not all(isinstance(s, str) for s in signals):
        raise SweepError(f"sweep.signals = {signals!r}: expected a list of signal names ([] for summaries only)")
    for s in signals:
        if s not in known:
            hint = " (time is the store's time coordinate)" if s == "time" else ""
            raise SweepError(f"sweep.signals: unknown signal {s!r}{hint}; expected some of {', '.join(known)}")
    if len(set(signals)) != len(signals):
        raise SweepError(f"sweep.signals = {signals!r}: a signal is listed twice")
    specs = table.get("axes")
    if not isinstance(specs, (list, tuple)) or not specs:
        raise SweepError(f"sweep.axes = {specs!r}: expected a non-empty list of axes ([[sweep.axes]] tables)")
    axes = tuple(_axis(i, spec, base, samples, seed) for i, spec in enumerate(specs))
    # Two axes address the same value when one's path is a prefix of the other's (a whole list and
    # one of its rows, a row and one of its elements, or one value spelt twice: 'pushes[0]' and
    # 'pushes[00]'); the later would overwrite the earlier and the stored coordinate would lie.
    for i, a in enumerate(axes):
        for b in axes[i + 1:]:
            n = min(len(a.indices), len(b.indices))
            if a.key == b.key and a.indices[:n] == b.indices[:n]:
                same = "the same value" if a.indices == b.indices else "overlapping values"
                raise SweepError(f"sweep.axes: {a.field!r} and {b.field!r} set {same} "
                                 f"({a.key}{''.join(f'[{j}]' for j in a.indices[:n])}); sweep one of them")
    if samples is not None and not any(a.dim == "sample" for a in axes):
        raise SweepError(f"sweep.samples = {samples}: no random axis to draw (every draw would be the same run)")
    if signals and any(a.key == "dt" for a in axes):
        raise SweepError("sweep.axes: dt is swept, so runs record on different time grids; sweep dt with "
                         "signals = [] (summaries only)")
    dims: dict[str, int] = {}
    for a in axes:
        if a.dim in dims and dims[a.dim] != len(a.values):
            group = "the samples" if a.dim == "sample" else f"zip {a.dim!r}"
            raise SweepError(f"sweep.axes: {a.field!r} has {len(a.values)} values, the other axes of {group} "
                             f"{dims[a.dim]}")
        dims[a.dim] = len(a.values)
    runs = 1
    for d, n in dims.items():
        runs *= n
        if runs > MAX_RUNS:
            raise SweepError(f"sweep: {' x '.join(str(n) for n in dims.values())} runs, at most {MAX_RUNS}")
    if chunk_runs is None:
        chunk_runs = max(1, min(DEFAULT_CHUNK_RUNS, -(-runs // MIN_CHUNKS)))
        if engine == "batched":  # whole batches: a chunk of 5 runs would leave 11 of 16 lanes idle
            chunk_runs = -(-chunk_runs // _core.BATCH_ROBOTS) * _core.BATCH_ROBOTS
    return Sweep(name, base, axes, tuple(dims.items()), decimation, tuple(signals), min(chunk_runs, runs),
                 samples, seed, engine)


def _summary_layout(scenario: dict[str, Any]) -> dict[str, tuple[int, str]]:
    """Summary keys, lengths (0 for a number) and dtypes, from the summary's schema; a vector with
    one entry per element of a scenario list is as long as that list is in `scenario`."""
    out: dict[str, tuple[int, str]] = {}
    for key, _, _, entries, dtype in _core.summary_fields():
        out[key] = (len(scenario[entries]) if isinstance(entries, str) else entries, dtype)
    return out


def layout(sweep: Sweep) -> Layout:
    """The shape every run's results are stored in: rows for the longest run, summary vectors as
    long as the longest (a different number of waypoints or targets per run pads with NaN)."""
    dt = sweep.base["dt"]
    durations = {sweep.base["duration_s"]}
    for a in sweep.axes:
        if a.key == "duration_s":
            durations = {v for v in a.values if isinstance(v, (int, float)) and not isinstance(v, bool)
                         and math.isfinite(v) and v > 0}
    ticks = max((round_ticks(d, dt) for d in durations if d / dt < 2**53), default=1)
    rows = max(1, -(-ticks // sweep.decimation))
    summaries = _summary_layout(sweep.base)
    # Whole-list axes (new waypoints, targets) change the lengths of the summary vectors with one
    # entry per list element: the longest list any run gets, worked out from the values alone (a
    # trial run of a value the core refuses would say nothing of the others).
    for key, listed in _core.SUMMARY_ENTRIES.items():
        longest = len(sweep.base[listed])
        for a in sweep.axes:
            if a.key == listed and a.kind == "values" and not a.indices:
                longest = max([longest] + [len(v) for v in a.values if isinstance(v, (list, tuple))])
        summaries[key] = (longest, summaries[key][1])
    probe = _core.MobileManipulator(sweep.base).run(duration_s=dt, decimation=1)
    columns = {name: tuple(labels) for name, _, _, labels in _core.signal_fields()}
    signals = {name: (columns[name], np.asarray(getattr(probe, name)).dtype.str) for name in sweep.signals}
    return Layout(rows if signals else 1, signals, summaries)


def run_chunk(scenarios: Sequence[dict[str, Any]], decimation: int, shape: Layout,
              engine: str = "exact") -> dict[str, Any]:
    """Runs `scenarios` into arrays of `shape` in C++ with the GIL released: one after the other
    (engine 'exact'), or BATCH_ROBOTS at a time in vector lanes ('batched'); a scenario the core
    refuses is recorded as FAILED with its error.  What a Dask task runs; plain numpy in and out."""
    out: dict[str, Any] = shape.empty(len(scenarios))
    # With no signal recorded the run keeps only its first row (the summary sees every tick).
    every = decimation if shape.signals else 2**63 - 1
    accepted: list[int] = []
    for j, s in enumerate(scenarios):
        try:
            if engine == "exact":
                _store_run(out, j, _core.MobileManipulator(s).run(decimation=every), shape)
            else:
                _core.validate_scenario(s)
                accepted.append(j)
        except _DETERMINISTIC as e:
            _refused(out, j, e)
    if accepted:
        try:
            runs = _core.run_scenarios([scenarios[j] for j in accepted], decimation=every, engine=engine)
        except _DETERMINISTIC:
            # One run the batch refuses as a whole (its recording too large): each on its own, so
            # that only that one is recorded as FAILED.
            return run_chunk(scenarios, decimation, shape, "exact")
        for j, result in zip(accepted, runs):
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


def _progress_bar(progress: Any, total: int, initial: int) -> Callable[[int], None]:
    if callable(progress):
        done = [initial]

        def call(n: int) -> None:
            done[0] += n
            progress(done[0], total)
        return call
    if progress is None:
        progress = sys.stderr.isatty()
    if not progress:
        return lambda n: None
    from tqdm import tqdm

    bar = tqdm(total=total, initial=initial, unit="run", desc="sweep", file=sys.stderr, smoothing=0.05)

    def update(n: int) -> None:
        bar.update(n)
        if bar.n >= total:
            bar.close()
    update.bar = bar  # type: ignore[attr-defined]
    return update


def _cluster_arguments(client: Any, scheduler: Any, workers: Any) -> int | None:
    """Checks how the sweep reaches its cluster; the local cluster's worker count."""
    from distributed import Client

    if client is not None:
        if scheduler is not None or workers is not None:
            raise SweepError("give client, or scheduler / workers, not both")
        if not isinstance(client, Client):
            raise SweepError(f"client = {client!r}: expected a distributed.Client")
        return None
    if scheduler is not None:
        if workers is not None:
            raise SweepError("workers: an existing cluster (scheduler) has its own workers")
        if not isinstance(scheduler, str) or not scheduler:
            raise SweepError(f"scheduler = {scheduler!r}: expected an address such as 'tcp://10.0.0.5:8786'")
        return None
    import os

    return (os.cpu_count() or 1) if workers is None else whole("workers", workers, 1, 4096, error=SweepError)


def _client(client: Any, scheduler: str | None, workers: int | None) -> tuple[Any, Any]:
    """(client, cluster we own or None), from arguments _cluster_arguments accepted."""
    import logging

    from distributed import Client, LocalCluster

    if client is not None:
        return client, None
    if scheduler is not None:
        try:
            # Dask's own connect timeout (distributed.comm.timeouts.connect, 30 s by default).
            return Client(scheduler), None
        except (OSError, TimeoutError, ValueError) as e:
            raise SweepError(f"scheduler = {scheduler!r}: cannot connect ({e})") from None
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                           silence_logs=logging.ERROR)
    return Client(cluster), cluster


def sweep(definition: str | Path | dict[str, Any] | Sweep, store: str | Path, *, client: Any = None,
          scheduler: str | None = None, workers: int | None = None, progress: Any = None, force: bool = False,
          max_chunk_bytes: float = DEFAULT_MAX_CHUNK_BYTES) -> SweepReport:
    """Runs every run of `definition` (a sweep file, a dict, or load_sweep's Sweep) not yet in
    `store` (a Zarr folder) on Dask distributed: `client` (a distributed.Client), `scheduler` (the
    address of a running cluster) or, by default, a LocalCluster of `workers` processes (one per
    core).  Each chunk of runs is written to the store as it completes; Ctrl-C, a killed worker or a
    killed client loses at most the chunks in flight, and calling again with the same arguments
    computes only what is missing.  `progress`: True (a tqdm bar on stderr), False, a callable
    progress(done, total), or None (a bar when stderr is a terminal)."""
    sw = definition if isinstance(definition, Sweep) else load_sweep(definition)
    if not isinstance(store, (str, Path)) or not str(store):
        raise SweepError(f"store = {store!r}: expected a folder path for the Zarr store")
    try:
        output_folder("store", store)
    except ValueError as e:
        raise SweepError(str(e)) from None
    if not isinstance(force, (bool, np.bool_)):
        raise SweepError(f"force = {force!r}: expected True or False")
    limit = real("max_chunk_bytes", max_chunk_bytes, positive=True, error=SweepError)
    if not (progress is None or isinstance(progress, (bool, np.bool_)) or callable(progress)):
        raise SweepError(f"progress = {progress!r}: expected True, False, None or a callable progress(done, total)")
    workers = _cluster_arguments(client, scheduler, workers)
    store = Path(store)
    shape = layout(sw)
    need = shape.chunk_bytes(sw.chunk_runs)
    if need > limit:
        raise SweepError(f"a chunk of {sw.chunk_runs} runs holds {need / 2**20:.1f} MiB of results ({shape.rows} "
                         f"rows of {len(shape.signals)} signals each), above max_chunk_bytes = {limit / 2**20:.1f} "
                         f"MiB; raise sweep.decimation, record fewer signals, lower sweep.chunk_runs, or raise "
                         f"max_chunk_bytes")
    status = _stored_status(sw, store, bool(force))
    report = SweepReport(store, sw.runs)
    if status is not None:
        report.reused = int(np.count_nonzero(status != PENDING))
        report.failed = int(np.count_nonzero(status == FAILED))
        if report.reused == sw.runs:
            return report
    import zarr

    start = time.perf_counter()  # reset when the runs start: wall_s is the time they took
    # The cluster before the store: a sweep that cannot reach its cluster writes nothing.
    dask_client, cluster = _client(client, scheduler, workers)
    advance: Callable[[int], None] = lambda n: None  # noqa: E731 (replaced once the store is open)
    c = sw.chunk_runs
    inflight: dict[Any, int] = {}
    try:
        if status is None:
            if store.exists():  # another sweep's, and force
                shutil.rmtree(store)
            store.parent.mkdir(parents=True, exist_ok=True)
            _create_store(sw, shape, store)
            status = np.zeros(sw.runs, np.int8)
        todo = _chunks_to_run(status, c)
        group = zarr.open_group(str(store), mode="r+", zarr_format=2)
        path, ident = str(store.resolve()), group.attrs["sweep_id"]
        advance = _progress_bar(progress, sw.runs, report.reused)
        report.workers = len(dask_client.scheduler_info(n_workers=-1)["workers"])
        window = max(2, 2 * max(1, report.workers))
        queue = iter(todo)
        start = time.perf_counter()

        def submit() -> None:
            for k in queue:
                runs = range(k * c, min(sw.runs, (k + 1) * c))
                scenarios = [sw.scenario(i) for i in runs]
                f = dask_client.submit(store_chunk, path, ident, k * c, scenarios, sw.decimation, shape, sw.engine,
                                       pure=False, key=f"mobarm-sweep-{k}-{uuid.uuid4().hex[:8]}")
                inflight[f] = k
                if len(inflight) >= window:
                    return

        submit()
        while inflight:
            finished = [f for f in inflight if f.done()]
            if not finished:
                time.sleep(0.02)  # a bounded wait: Ctrl-C reaches the client within it
                continue
            for f in finished:
                k = inflight.pop(f)
                n = min(sw.runs, (k + 1) * c) - k * c
                try:
                    result = f.result()
                except SweepError:  # a worker that cannot reach the store: no other will either
                    raise
                except Exception as e:  # a lost worker or cluster: the chunk stays to be computed
                    report.lost += n
                    report.lost_error = report.lost_error or f"{type(e).__name__}: {e}"
                    advance(0)
                    continue
                finally:
                    f.release()
                if result.get("mobarm") != _core.__version__:
                    raise SweepError(f"a worker runs mobarm {result.get('mobarm')}, this client "
                                     f"{_core.__version__}: install the same version on the cluster")
                group["status"][k * c:k * c + n] = result["status"]
                report.computed += n
                report.failed += int(np.count_nonzero(result["status"] == FAILED))
                del result
                advance(n)
            submit()
    except BaseException:
        for f in inflight:
            f.cancel()
        raise
    finally:
        bar = getattr(advance, "bar", None)
        if bar is not None:
            bar.close()
        if cluster is not None:
            dask_client.close()
            cluster.close()
        report.wall_s = time.perf_counter() - start
    return report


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


def iter_runs(sweep: Sweep, indices: Sequence[int] | None = None) -> Iterator[tuple[int, dict[str, Any]]]:
    """(index, scenario) of each run (all by default): to run some of them by hand."""
    for i in range(sweep.runs) if indices is None else indices:
        yield i, sweep.scenario(i)

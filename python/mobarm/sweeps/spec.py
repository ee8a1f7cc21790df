# SPDX-License-Identifier: BSD-3-Clause
"""A sweep definition (axes over a base scenario), read from a file or a dict, its runs and their fixed result shape."""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Sequence

import numpy as np

from .. import _core
from .._checks import round_ticks, whole
from .._files import jsonable, to_json
from ..batch import ENGINES
from .limits import DEFAULT_CHUNK_RUNS, DEFAULT_DECIMATION, ERROR_CHARS, MAX_CHUNK_RUNS, MAX_RUNS, MIN_CHUNKS, SweepError, _SWEEP_KEYS
from .axes import Axis, _assigned, _axis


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


def iter_runs(sweep: Sweep, indices: Sequence[int] | None = None) -> Iterator[tuple[int, dict[str, Any]]]:
    """(index, scenario) of each run (all by default): to run some of them by hand."""
    for i in range(sweep.runs) if indices is None else indices:
        yield i, sweep.scenario(i)

# SPDX-License-Identifier: BSD-3-Clause
"""Step-test logs: the CSV an Arduino prints, read and checked into a StepLog."""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from .._checks import real as _real


_TIME = {"time_s": 1.0, "time_ms": 1e-3, "time_us": 1e-6}
_INPUT = ("voltage_v", "pwm", "command")
_OUTPUT = ("counts", "speed_rad_s", "angle_rad", "angle_deg")
_PWM_LIMIT = 255
MODELS = ("wheel", "servo")
MIN_ROWS = 20
# Changes of the input times samples the superposition evaluates at once: beyond this the log is
# not a step test (a PRBS or a closed-loop record), which needs a recursive simulation instead.
_MAX_CHANGE_SAMPLES = 5e7


class LogError(ValueError):
    """A log that cannot be identified from: the message names the file, the row and the problem."""


@dataclass(frozen=True)
class StepLog:
    """A parsed step-test log in SI units."""

    path: str
    time_s: np.ndarray
    input: np.ndarray
    output: np.ndarray
    input_column: str
    output_column: str
    output_kind: str  # "angle" (counts, angle_*) or "speed"
    edges_per_revolution: int | None = None
    moved: np.ndarray | None = None  # counts: the rows past the first edge
    # A bag's input topic: (times [s], values) of its messages, the input held from each to the
    # next; None when the input is logged on the output's rows (a CSV).
    input_events: tuple[np.ndarray, np.ndarray] | None = None

    @property
    def sample_period_s(self) -> float:
        """The log's sample period [s] (the median step of its time column)."""
        return float(np.median(np.diff(self.time_s)))


def _number(text: str, where: str, column: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise LogError(f"{where}: column {column!r} = {text.strip()!r} is not a number") from None
    if not math.isfinite(value):
        raise LogError(f"{where}: column {column!r} = {text.strip()} is not finite")
    return value


def read_log(path: str | Path, *, edges_per_revolution: int | None = None, pwm_full_scale_v: float | None = None,
             input_limit: float | None = None) -> StepLog:
    """Parses and checks a step-test log (see the module docstring for the columns).

    `edges_per_revolution` converts counts to radians (slots x edges per slot; 40 for the paper's
    20-slot disks counted on both edges); `pwm_full_scale_v` converts pwm to volts; `input_limit`
    (in the input's own unit) is the actuator's range: a logged value beyond it means the plant did
    not get what was logged.  Raises LogError naming the row for every problem."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except UnicodeDecodeError as e:
        raise LogError(f"{path}: not a text file ({e.reason})") from None
    rows = [(i + 1, line) for i, line in enumerate(lines) if line.strip() and not line.lstrip().startswith("#")]
    if not rows:
        raise LogError(f"{path}: no header row (expected e.g. 'time_ms,voltage_v,counts')")
    header_line, header = rows[0]
    columns = [c.strip() for c in header.split(",")]
    known = list(_TIME) + list(_INPUT) + list(_OUTPUT)
    for c in columns:
        if c not in known:
            raise LogError(f"{path} line {header_line}: unknown column {c!r} (known: {', '.join(known)})")
    if len(set(columns)) != len(columns):
        raise LogError(f"{path} line {header_line}: a column appears twice in {header.strip()!r}")

    def one_of(group: Sequence[str], what: str) -> str:
        found = [c for c in columns if c in group]
        if len(found) != 1:
            raise LogError(f"{path} line {header_line}: expected exactly one {what} column of "
                           f"{', '.join(group)} (found {', '.join(found) or 'none'})")
        return found[0]

    time_column = one_of(list(_TIME), "time")
    input_column = one_of(_INPUT, "input")
    output_column = one_of(_OUTPUT, "output")
    index = {c: columns.index(c) for c in columns}
    data = np.empty((len(rows) - 1, 3))
    for r, (line_no, line) in enumerate(rows[1:]):
        cells = line.split(",")
        where = f"{path} line {line_no}"
        if len(cells) != len(columns):
            raise LogError(f"{where}: {len(cells)} values for {len(columns)} columns")
        for j, c in enumerate((time_column, input_column, output_column)):
            data[r, j] = _number(cells[index[c]], where, c)
    line_of = [line_no for line_no, _ in rows[1:]]
    return _step_log(str(path), data[:, 0] * _TIME[time_column], data[:, 1].copy(), data[:, 2].copy(),
                     input_column, output_column, lambda k: f"{path} line {line_of[k]}", time_column,
                     data[:, 0], edges_per_revolution=edges_per_revolution, pwm_full_scale_v=pwm_full_scale_v,
                     input_limit=input_limit)


def _step_log(path: str, t: np.ndarray, u: np.ndarray, y: np.ndarray, input_column: str, output_column: str,
              where, time_column: str, logged_time: np.ndarray, *, edges_per_revolution: int | None,
              pwm_full_scale_v: float | None, input_limit: float | None,
              input_events: tuple[np.ndarray, np.ndarray] | None = None) -> StepLog:
    """The checks and unit conversions every log goes through, whatever it came from (a CSV or a
    bag): `t` [s], the input `u` and the output `y` in their columns' units on the output's rows;
    `where(k)` names row k in an error, `logged_time` is the time as logged (for messages);
    `input_events` (times [s], values), when the input is a topic of its own, holds its changes at
    their own times rather than on the output's rows."""
    n = t.size
    if n < MIN_ROWS:
        raise LogError(f"{path}: {n} data rows; a step test needs at least {MIN_ROWS}")
    steps = np.diff(t)
    bad = np.flatnonzero(~(steps > 0) | ~np.isfinite(steps))
    if bad.size:
        k = int(bad[0]) + 1
        raise LogError(f"{where(k)}: {time_column} = {logged_time[k]:g} does not increase "
                       f"(previous {logged_time[k - 1]:g})")
    event_u = None if input_events is None else input_events[1].copy()
    checked = [(u, where)] if input_events is None else [
        (event_u, lambda k: f"{path} input message {k} (t = {input_events[0][k]:.9g} s)")]
    def refuse_beyond(limit: float, message: Callable[[float], str]) -> None:
        """The first logged input beyond `limit` in magnitude, named by its row or message."""
        for values, name in checked:
            over = np.flatnonzero(np.abs(values) > limit)
            if over.size:
                raise LogError(f"{name(int(over[0]))}: {message(values[int(over[0])])}")

    if input_column == "pwm":
        refuse_beyond(_PWM_LIMIT, lambda v: f"pwm = {v:g} outside -{_PWM_LIMIT}..{_PWM_LIMIT}: a saturated input (the "
                                            f"driver clips it, so the plant did not receive what was logged)")
        if pwm_full_scale_v is None:
            raise LogError(f"{path}: a pwm column needs pwm_full_scale_v (--pwm-full-scale-v), the voltage at "
                           f"pwm {_PWM_LIMIT}")
        pwm_full_scale_v = _real("pwm_full_scale_v", pwm_full_scale_v, positive=True)
    if input_limit is not None:
        input_limit = _real("input_limit", input_limit, positive=True)
        refuse_beyond(input_limit, lambda v: f"saturated input: {input_column} = {v:g} beyond the input limit "
                                             f"{input_limit:g}; the plant did not receive what was logged")
    if input_column == "pwm":
        u = u * (pwm_full_scale_v / _PWM_LIMIT)
        if event_u is not None:
            event_u = event_u * (pwm_full_scale_v / _PWM_LIMIT)
    if np.all(u == u[0]) and (event_u is None or np.all(event_u == event_u[0])):
        raise LogError(f"{path}: no step in the input: {input_column} is {u[0]:g} throughout")
    raw_y = y
    kind = "speed" if output_column == "speed_rad_s" else "angle"
    if output_column == "counts":
        whole = np.flatnonzero(y != np.round(y))
        if whole.size:
            k = int(whole[0])
            raise LogError(f"{where(k)}: counts = {y[k]:g} is not a whole number")
        if edges_per_revolution is None or isinstance(edges_per_revolution, bool) or \
                int(edges_per_revolution) != edges_per_revolution or not 1 <= edges_per_revolution <= 2**22:
            raise LogError(f"{path}: a counts column needs edges_per_revolution (--edges-per-revolution), a whole "
                           f"number in [1, 4194304] (got {edges_per_revolution!r})")
        edge = 2 * math.pi / int(edges_per_revolution)
        c = y - y[0]
        # The angle is somewhere in the edge interval of its count: its middle, except at rest at 0.
        y = c * edge + np.sign(c) * (edge / 2)
    elif output_column == "angle_deg":
        y = np.radians(y)
    t0 = t[0]
    if input_events is None:
        first_change = int(np.flatnonzero(u != u[0])[0])
    else:
        times, values = input_events
        changed = np.flatnonzero(values != values[0])
        first_change = int(np.searchsorted(t, times[changed[0]])) if changed.size else 0
    if n - first_change < MIN_ROWS // 2:
        raise LogError(f"{where(min(first_change, n - 1))}: the first step leaves {n - first_change} rows; "
                       f"log at least {MIN_ROWS // 2} rows after it")
    moved = (raw_y != raw_y[0]) if output_column == "counts" else None
    events = None if input_events is None else (input_events[0] - t0, event_u)
    return StepLog(path, t - t0, u, y, input_column, output_column, kind,
                   None if edges_per_revolution is None else int(edges_per_revolution), moved, events)

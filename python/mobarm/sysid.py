# SPDX-License-Identifier: BSD-3-Clause
"""System identification from logged step tests: the wheel plant b0 / (s^2 + a1 s + a0) (optionally
with a dead time) and a servo K e^{-lambda s} / (1 + tau s), by output-error least squares.

The log is a CSV with a header row, as an Arduino prints it over serial (``#`` lines are comments):

    time_ms,voltage_v,counts
    0,0,0
    10,0,0
    20,6,0
    ...

one time column   ``time_s`` | ``time_ms`` | ``time_us``
one input column  ``voltage_v`` | ``pwm`` (-255..255, needs ``pwm_full_scale_v``) | ``command`` (servo)
one output column ``counts`` (cumulative encoder edges) | ``speed_rad_s`` | ``angle_rad`` | ``angle_deg``

The input is taken as held from its row to the next (what a sketch that sets the PWM, then logs,
does); the plant is at rest when the log starts.  The model's response to the logged input is the
superposition of its closed-form step responses, one per input change, so a dead time enters
continuously (not rounded to a sample) and the fit costs one vectorised evaluation per iteration.
Counts are fitted as the wheel angle (count 2 pi / E, at the middle of the edge interval), not
differentiated into a speed: a difference of counts over 10 ms with 40 edges per turn is quantised
to 15.7 rad/s, the angle only to 0.16 rad.
"""
from __future__ import annotations

import functools
import math
import numbers
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from ._checks import real as _real
from ._files import atomic_path, output_file

__all__ = [
    "LogError", "StepLog", "read_log", "read_bag", "Identification", "identify", "default_steps", "simulate_log"
]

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


# Unit of a bag signal -> the log column it stands for (its value already in that column's unit).
_BAG_OUTPUT = {"rad": "angle_rad", "deg": "angle_rad", "counts": "counts", "rad/s": "speed_rad_s",
               "deg/s": "speed_rad_s", "rpm": "speed_rad_s"}
_BAG_INPUT = {"V": "voltage_v", "mV": "voltage_v", "pwm": "pwm"}


def read_bag(path: str | Path, model: str, input: str, output: str, *, edges_per_revolution: int | None = None,
             pwm_full_scale_v: float | None = None, input_limit: float | None = None,
             time: str = "header") -> StepLog:
    """A step test from a ROS 2 bag (mobarm.bags): `input` and `output` name the signals as
    ``TOPIC[:FIELD][@UNIT]``, e.g. ``/wheel_right/voltage@V`` and
    ``/joint_states:position[wheel_right]``.  The output's messages are the log's rows; the input
    is held from each of its own messages to the next, at their own stamps (so a dead time is not
    rounded to the output's rate).  A JointState position quantised to encoder edges is read as
    counts with ``@counts`` and `edges_per_revolution`.  The checks of read_log apply, plus the
    bag's: the output's rate steady and without gaps, plausible values in the stated units."""
    from . import bags

    if model not in MODELS:
        raise ValueError(f"model = {model!r}: expected one of {', '.join(map(repr, MODELS))}")
    signals = bags.read_signals(path, {"input": input, "output": output}, time=time,
                                min_messages={"input": 1, "output": MIN_ROWS})
    u_sig, y_sig = signals["input"], signals["output"]

    def where_y(k: int) -> str:
        return f"bag {str(path)!r}: {y_sig.where(k)}"
    if y_sig.unit not in _BAG_OUTPUT:
        raise bags.BagError(f"bag {str(path)!r}: output {output!r} is in {y_sig.unit}: the {model} model's output "
                            f"is an angle (rad, deg, counts) or a speed (rad/s, deg/s, rpm)")
    bags.check_rate(y_sig, path)
    if model == "wheel":
        if u_sig.unit not in _BAG_INPUT:
            raise bags.BagError(f"bag {str(path)!r}: input {input!r} is in {u_sig.unit}: the wheel model's input is "
                                f"a voltage (@V, @mV) or a pwm duty (@pwm)")
        input_column = _BAG_INPUT[u_sig.unit]
    else:
        input_column = "command"
    output_column = _BAG_OUTPUT[y_sig.unit]
    t = y_sig.time_s
    y = y_sig.value.copy()
    if output_column == "counts":
        if y_sig.convention == "rad":  # a position in rad on encoder edges: back to edges
            if edges_per_revolution is None or isinstance(edges_per_revolution, bool) or \
                    int(edges_per_revolution) != edges_per_revolution or not 1 <= edges_per_revolution <= 2**22:
                raise LogError(f"bag {str(path)!r}: output {output!r}: positions read as counts need "
                               f"edges_per_revolution (--edges-per-revolution), a whole number in [1, 4194304] "
                               f"(got {edges_per_revolution!r})")
            y = y / (2 * math.pi / int(edges_per_revolution))
            off = np.flatnonzero(np.abs(y - np.round(y)) > 1e-6)
            if off.size:
                k = int(off[0])
                raise LogError(f"{where_y(k)}: position {y_sig.raw[k]!r} rad is not on an edge of "
                               f"a {int(edges_per_revolution)}-edge encoder (count {y[k]:.6g}): not counts, or "
                               f"another edge count")
            y = np.round(y)
    # The input's messages as events from the first output sample on (the last one before it,
    # if any, is the value held at the start); those after the last sample do not matter.
    times, values = u_sig.time_s, u_sig.value if input_column != "pwm" else u_sig.raw
    before = np.flatnonzero(times <= t[0])
    first = int(before[-1]) if before.size else 0
    keep = slice(first, int(np.searchsorted(times, t[-1], side="right")))
    times, values = times[keep].copy(), values[keep].copy()
    if times.size == 0:
        raise bags.BagError(f"bag {str(path)!r}: the input topic {u_sig.topic} has no message before the output's "
                            f"last (t = {t[-1]:.9g} s): the two topics do not overlap")
    times[0] = max(times[0], t[0])
    held = np.searchsorted(times, t, side="right") - 1
    u = np.where(held >= 0, values[np.maximum(held, 0)], 0.0 if model == "wheel" else values[0])
    log = _step_log(f"{path} ({u_sig.topic} -> {y_sig.topic})", t, u, y, input_column, output_column, where_y,
                    "stamp [s]", t, edges_per_revolution=edges_per_revolution, pwm_full_scale_v=pwm_full_scale_v,
                    input_limit=input_limit, input_events=(times, values))
    return log


# ---------------------------------------------------------------------------------------------
# Closed-form step responses (unit input step at t = 0; zero for t <= 0).

def _wheel_step(t: np.ndarray, a1: float, a0: float, integrate: bool) -> np.ndarray:
    """Step response of 1 / (s^2 + a1 s + a0) (its integral when `integrate`)."""
    disc = complex(a1 * a1 - 4 * a0)
    root = np.sqrt(disc)
    p1, p2 = (-a1 + root) / 2, (-a1 - root) / 2
    if abs(p1 - p2) < 1e-6 * abs(p1 + p2):  # a repeated pole: split it, the error is ~1e-12 relative
        mid = (p1 + p2) / 2
        p1, p2 = mid * (1 + 1e-6), mid * (1 - 1e-6)
    tt = np.maximum(t, 0.0)
    e1, e2 = np.exp(p1 * tt), np.exp(p2 * tt)
    if integrate:
        out = (tt + (p2 / p1 * (e1 - 1) - p1 / p2 * (e2 - 1)) / (p1 - p2)) / (p1 * p2)
    else:
        out = (1 + (p2 * e1 - p1 * e2) / (p1 - p2)) / (p1 * p2)
    return np.where(t > 0, out.real, 0.0)


def _lag_step(t: np.ndarray, tau: float) -> np.ndarray:
    return np.where(t > 0, -np.expm1(-np.maximum(t, 0.0) / tau), 0.0)


def _changes(log: StepLog, from_rest: bool) -> tuple[np.ndarray, np.ndarray]:
    """Times and sizes of the input's changes (the first value is a change from 0 at rest)."""
    times, values = (log.time_s, log.input) if log.input_events is None else log.input_events
    du = np.diff(values, prepend=0.0 if from_rest else values[0])
    k = np.flatnonzero(du)
    return times[k], du[k]


@dataclass
class Identification:
    """An identified model: parameters, standard errors, fit, and the data it came from."""

    model: str
    parameters: dict[str, float]
    standard_errors: dict[str, float]
    fit_percent: float
    log: StepLog
    fitted: np.ndarray
    wall_s: float
    notes: list[str] = field(default_factory=list)

    @property
    def static_gain(self) -> float:
        """The identified DC gain: b0/a0 [(rad/s)/V] for a wheel, K [rad per command unit] for a servo."""
        p = self.parameters
        return p["b0"] / p["a0"] if self.model == "wheel" else p["gain"]

    def summary(self) -> str:
        """The identified parameters with units and standard errors, the fit and notes, as text."""
        unit = {"b0": "rad/(V s^3)", "a1": "1/s", "a0": "1/s^2", "gain": "rad/unit", "time_constant_s": "s",
                "delay_s": "s", "offset": "rad", "count_phase_rad": "rad (where the wheel rested in its edge interval)"}
        lines = [f"{self.model} model from {self.log.path}: {len(self.log.time_s)} rows at "
                 f"{self.log.sample_period_s * 1e3:.3g} ms, fit {self.fit_percent:.2f} % ({self.wall_s:.2f} s)"]
        for k, v in self.parameters.items():
            lines.append(f"  {k:16s} {v:12.6g} +- {self.standard_errors[k]:.3g} {unit.get(k, '')}")
        lines.append(f"  static gain      {self.static_gain:12.6g}")
        lines += [f"  note: {n}" for n in self.notes]
        return "\n".join(lines)

    def to_toml(self, dt: float = 1e-4) -> str:
        """The result as a scenario TOML block (`mobarm run block.toml` takes it as it is; append
        it to a scenario file of your own).  A dead time is rounded to whole ticks of `dt`, as the
        core's delay lines need."""
        dt = _real("dt", dt, positive=True)
        p, se = self.parameters, self.standard_errors
        head = [f"# identified by mobarm identify from {Path(self.log.path).name}: {self.model} model, "
                f"fit {self.fit_percent:.2f} %"]
        def rounded_delay() -> str:
            ticks = round(p["delay_s"] / dt)
            return (f"delay_s = {ticks * dt!r}  # {ticks} ticks of {dt:g} s; identified {p['delay_s']!r} "
                    f"+- {se['delay_s']:.3g}")

        # Root keys go before the first table: what the core's tuning rules cannot derive from the
        # identified model is given here, so that the block runs as written.
        root: list[str] = []
        if self.model == "wheel":
            b0, a1, a0 = p["b0"], p["a1"], p["a0"]
            body = ["[wheel]"] + [f"{k} = {p[k]!r}  # +- {se[k]:.3g}" for k in ("b0", "a1", "a0")]
            if "delay_s" in p:
                body.append(rounded_delay())
            zeta = a1 / (2.0 * math.sqrt(a0))
            if not zeta >= 1.0:
                # The modulus optimum needs real poles.  With complex ones, the same rule on the
                # equivalent lag: T1 = a1/a0 (the time constants' sum), T_sigma = 1/a1.
                ti = a1 / a0
                kc = ti * a1 / (2.0 * (b0 / a0))
                root += [f"# damping ratio {zeta:.3g} < 1: the modulus optimum needs real poles; gains from the "
                         f"equivalent lag T1 = a1/a0, T_sigma = 1/a1",
                         "[wheel_gains]", f"kc = {kc!r}", f"ti_s = {ti!r}"]
        else:
            if not p["gain"] > 0:
                raise LogError(f"{self.log.path}: servo gain = {p['gain']!r} <= 0: the servo turns against its command "
                               f"(no scenario runs its joint loops so); negate the command or the angle column and "
                               f"identify again")
            ticks = round(p["delay_s"] / dt)
            body = ["[servo]", f"gain = {p['gain']!r}  # +- {se['gain']:.3g}",
                    f"time_constant_s = {p['time_constant_s']!r}  # +- {se['time_constant_s']:.3g}",
                    rounded_delay()]
            if ticks == 0:
                # SIMC's tau_c defaults to the dead time; without one the closed loop is given the
                # open loop's speed (tau_c = tau: Kc = 1/K, Ti = tau).
                root += ["# no dead time at this step: the joint loops' SIMC tau_c is set to the servo's time "
                         "constant", f"servo_closed_loop_time_constant_s = {p['time_constant_s']!r}"]
        return "\n".join(head + root + body) + "\n"

    def plot(self, path: str | Path) -> Path:
        """Data against fit, and the residual."""
        from . import plots

        return plots.identification(self, Path(path))


def _wheel_response(log: StepLog, x: np.ndarray, times: np.ndarray, sizes: np.ndarray, dead_time: bool = False,
                    phase: bool = False) -> np.ndarray:
    """x: log b0, log a1, log a0[, dead time][, count phase]."""
    b0, a1, a0 = np.exp(x[:3])
    delay = x[3] if dead_time else 0.0
    lag = log.time_s[:, None] - times[None, :] - delay
    s = _wheel_step(lag.ravel(), a1, a0, log.output_kind == "angle").reshape(lag.shape)
    out = b0 * (s @ sizes)
    if phase:  # the rest angle within its edge interval, unknown: an offset once the first edge passed
        out = out + np.where(log.moved, x[-1], 0.0)
    return out


def _servo_response(log: StepLog, x: np.ndarray, times: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    gain, tau, delay, offset = x[0], math.exp(x[1]), x[2], x[3]
    lag = log.time_s[:, None] - times[None, :] - delay
    return offset + gain * (_lag_step(lag, tau) @ sizes)


def identify(log: StepLog | str | Path, model: str = "wheel", *, dead_time: bool | None = None,
             edges_per_revolution: int | None = 40, pwm_full_scale_v: float | None = None,
             input_limit: float | None = None, input: str | None = None, output: str | None = None,
             time: str = "header") -> Identification:
    """Fits `model` ('wheel' or 'servo') to a step-test log (a path or a StepLog).

    wheel: b0 / (s^2 + a1 s + a0), with a dead time when `dead_time`; the output is the speed
    (speed_rad_s) or the angle (counts, angle_*), the log starts at rest.
    servo: gain e^{-delay s} / (1 + time_constant s) from command to angle, plus the angle's offset
    at the start (the servo rests at its first angle); the dead time is always fitted.
    Standard errors come from the Jacobian at the optimum (s^2 (J^T J)^-1); the fit is MATLAB's
    compare(): ``100 (1 - |y - y_fit| / |y - mean(y)|)``.

    A bag (an .mcap, .db3 or .bag file, or a rosbag2 folder) is read by read_bag with the
    signals `input` and `output` (``TOPIC[:FIELD][@UNIT]``) and `time` ('header' or 'log').
    A log sampled slower than the fitted model's dominant time constant is refused: its dynamics
    fall between the samples, whatever the fit says."""
    from scipy.optimize import least_squares

    if model not in MODELS:
        raise ValueError(f"model = {model!r}: expected one of {', '.join(map(repr, MODELS))}")
    if dead_time is None:
        dead_time = model == "servo"
    if not isinstance(dead_time, (bool, np.bool_)):
        raise ValueError(f"dead_time = {dead_time!r}: expected True, False or None")
    if model == "servo" and not dead_time:
        raise ValueError("dead_time = False: the servo model always has a dead time (set it free, it may come out 0)")
    start = _time.perf_counter()
    if not isinstance(log, StepLog):
        from .bags import is_bag

        if input is not None or output is not None or is_bag(log):
            if input is None or output is None:
                raise ValueError(f"log = {str(log)!r} is a bag: name its input and output signals "
                                 f"(input={input!r}, output={output!r}), e.g. input='/wheel_right/voltage@V', "
                                 f"output='/joint_states:position[wheel_right]'")
            log = read_bag(log, model, input, output, edges_per_revolution=edges_per_revolution,
                           pwm_full_scale_v=pwm_full_scale_v, input_limit=input_limit, time=time)
        else:
            log = read_log(log, edges_per_revolution=edges_per_revolution, pwm_full_scale_v=pwm_full_scale_v,
                           input_limit=input_limit)
    if model == "servo" and log.output_kind != "angle":
        raise LogError(f"{log.path}: the servo model needs an angle output (angle_rad or angle_deg), "
                       f"not {log.output_column}")
    if model == "wheel" and log.input_column == "command":
        raise LogError(f"{log.path}: the wheel model needs voltage_v or pwm as its input, not command")
    times, sizes = _changes(log, from_rest=model == "wheel")
    if times.size * log.time_s.size > _MAX_CHANGE_SAMPLES:
        raise LogError(f"{log.path}: the input changes on {times.size} rows: not a step test (log a few steps)")
    y = log.output
    span = float(log.time_s[-1])
    dt = log.sample_period_s

    if model == "wheel":
        phase = log.moved is not None
        response = functools.partial(_wheel_response, dead_time=dead_time, phase=phase)
        x0 = _wheel_start(log, times, sizes)
        lower, upper, names = [-np.inf] * 3, [np.inf] * 3, ["b0", "a1", "a0"]
        if dead_time:
            x0, names = np.append(x0, dt), names + ["delay_s"]
            lower, upper = lower + [0.0], upper + [span / 4]
        if phase:
            edge = 2 * math.pi / log.edges_per_revolution
            x0, names = np.append(x0, 0.0), names + ["count_phase_rad"]
            lower, upper = lower + [-edge], upper + [edge]
    else:
        response = _servo_response
        x0 = _servo_start(log, times, sizes)
        lower = [-np.inf, -np.inf, 0.0, -np.inf]
        upper = [np.inf, np.inf, span / 4, np.inf]
        names = ["gain", "time_constant_s", "delay_s", "offset"]
    x0 = np.clip(x0, np.array(lower) + 1e-12 * np.isfinite(lower), np.array(upper) - 1e-12 * np.isfinite(upper))

    def residual(x: np.ndarray) -> np.ndarray:
        return response(log, x, times, sizes) - y

    scale = float(np.std(y)) or 1.0
    with np.errstate(over="ignore", invalid="ignore"):
        try:
            sol = least_squares(lambda x: residual(x) / scale, x0, bounds=(lower, upper), method="trf",
                                x_scale="jac", xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=400)
        except ValueError as e:  # residuals not finite: times or values the model cannot follow
            raise LogError(f"{log.path}: the fit cannot start ({e}); check the log's time and value ranges") from None
    if not np.all(np.isfinite(sol.x)):
        raise LogError(f"{log.path}: the fit diverged (is the plant at rest at the start, and is it stable?)")
    fitted = response(log, sol.x, times, sizes)
    r = fitted - y
    dof = max(y.size - sol.x.size, 1)
    s2 = float(r @ r) / dof
    jac = sol.jac * scale
    try:
        cov = np.linalg.inv(jac.T @ jac) * s2
        se_x = np.sqrt(np.maximum(np.diag(cov), 0.0))
    except np.linalg.LinAlgError:
        se_x = np.full(sol.x.size, np.inf)
    values, errors = {}, {}
    for i, name in enumerate(names):
        logarithmic = (model == "wheel" and i < 3) or (model == "servo" and i == 1)
        v = math.exp(sol.x[i]) if logarithmic else float(sol.x[i])
        values[name] = v
        errors[name] = abs(v) * se_x[i] if logarithmic else float(se_x[i])
    notes = []
    if dead_time and values["delay_s"] >= 0.999 * (span / 4):
        notes.append("the dead time reached its bound (a quarter of the log): the log may not show the step")
    if not sol.success:
        notes.append(f"least squares stopped: {sol.message}")
    if model == "wheel":
        # The dominant (slowest) one: a faster pole the samples cannot see is one the loop need not.
        poles = np.roots([1.0, values["a1"], values["a0"]])
        dominant = 1.0 / float(np.min(np.abs(poles.real)))
    else:
        dominant = values["time_constant_s"]
    if dt > dominant:
        raise LogError(f"{log.path}: sampled every {dt:.6g} s ({1 / dt:.3g} Hz), slower than the fitted model's "
                       f"dominant time constant {dominant:.3g} s: its dynamics fall between the samples; log at "
                       f"least {1 / dominant:.3g} Hz (better ten times that)")
    denom = float(np.linalg.norm(y - y.mean()))
    fit = 100.0 * (1.0 - float(np.linalg.norm(r)) / denom) if denom > 0 else float("nan")
    return Identification(model, values, errors, fit, log, fitted, _time.perf_counter() - start, notes)


def _profile(log: StepLog, response, x_of, grid, times, sizes) -> np.ndarray:
    """The grid point with the least squared error, the linear gain solved in closed form at each."""
    best, best_x = math.inf, None
    y = log.output
    for point in grid:
        x = x_of(point)
        basis = response(log, x, times, sizes)
        if response is _servo_response:  # offset + gain * shape: linear in both
            shape = basis - x[3]
            a = np.column_stack([shape, np.ones_like(shape)])
            coef, *_ = np.linalg.lstsq(a, y, rcond=None)
            x = x.copy()
            x[0], x[3] = coef[0] * x[0], coef[1]
            err = float(np.sum((a @ coef - y) ** 2))
        else:
            denom = float(basis @ basis)
            if not denom > 0:
                continue
            g = float(basis @ y) / denom
            if not g > 0:
                continue
            x = x.copy()
            x[0] += math.log(g)
            err = float(np.sum((g * basis - y) ** 2))
        if err < best:
            best, best_x = err, x
    if best_x is None:
        raise LogError(f"{log.path}: no model of this kind follows the log (does the output respond to the input?)")
    return best_x


def _wheel_start(log: StepLog, times, sizes) -> np.ndarray:
    span = float(log.time_s[-1])
    slow = np.geomspace(max(log.sample_period_s, 1e-3), max(span, 1e-2), 24)
    grid = [(t1, t1 * r) for t1 in slow for r in (0.03, 0.1, 0.2, 0.35, 0.6, 0.9)]

    def x_of(point):
        t1, t2 = point
        a0 = 1.0 / (t1 * t2)
        return np.array([math.log(a0), math.log((t1 + t2) * a0), math.log(a0)])

    return _profile(log, _wheel_response, x_of, grid, times, sizes)


def _servo_start(log: StepLog, times, sizes) -> np.ndarray:
    span = float(log.time_s[-1])
    taus = np.geomspace(max(log.sample_period_s, 1e-4), max(span / 4, 1e-3), 20)
    delays = np.linspace(0.0, span / 8, 17)
    grid = [(tau, d) for tau in taus for d in delays]
    return _profile(log, _servo_response, lambda p: np.array([1.0, math.log(p[0]), p[1], 0.0]), grid, times, sizes)


# ---------------------------------------------------------------------------------------------
# Logs from the simulator, in the same format.

def default_steps(model: str) -> list[tuple[float, float]]:
    """A step test that excites what the fit needs: rest first, then steps up and down of
    different sizes, each held for several time constants (wheel: 0.53 s and 0.15 s; servo:
    27 ms plus 12.8 ms)."""
    if model == "wheel":
        return [(0.0, 0.0), (0.5, 6.0), (3.5, 3.0), (6.0, 8.0), (8.5, 0.0)]
    return [(0.0, 1570.8), (0.2, 1900.0), (0.5, 1300.0), (0.8, 1700.0)]


def simulate_log(path: str | Path, model: str = "wheel", scenario: Any = "paper", *,
                 steps: Sequence[tuple[float, float]] | None = None, duration_s: float | None = None,
                 sample_period_s: float | None = None, output: str | None = None, noise: float = 0.0,
                 seed: int = 0) -> Path:
    """Writes a step-test log of the simulated robot in the format read_log reads.

    wheel: the right wheel under voltage steps `steps` [(time_s, V), ...], its encoder (the
    scenario's sensors.encoder.*) counted by the core; `noise` [rad] is the RMS error of the
    disk's edge positions (a seeded, fixed irregularity of the slots: a real disk's error, which a
    Schmitt-triggered sensor sees without chatter).  output 'counts' (default) or 'speed_rad_s'
    (then `noise` [rad/s] is white noise on each sample).
    servo: the base servo under command steps, the angle (angle_rad) with white noise `noise` [rad].
    Time is written as time_ms when every sample falls on a whole millisecond, else time_us.
    A path ending in .mcap gets the same test as a ROS 2 bag instead (see _StepTestBag), which
    ``identify(path, model, input=..., output=...)`` reads."""
    from . import _core
    from .scenario import load_scenario

    path = output_file("path", path)
    if model not in MODELS:
        raise ValueError(f"model = {model!r}: expected one of {', '.join(map(repr, MODELS))}")
    sc = _core.validate_scenario(scenario) if isinstance(scenario, dict) else load_scenario(scenario)
    dt = sc["dt"]
    steps = list(default_steps(model) if steps is None else steps)
    duration_s = (10.0 if model == "wheel" else 1.0) if duration_s is None else duration_s
    sample_period_s = (0.01 if model == "wheel" else 1e-3) if sample_period_s is None else sample_period_s
    output = ("counts" if model == "wheel" else "angle_rad") if output is None else output
    allowed = ("counts", "speed_rad_s") if model == "wheel" else ("angle_rad",)
    if output not in allowed:
        raise ValueError(f"output = {output!r}: the {model} log offers {', '.join(allowed)}")
    duration_s = _real("duration_s", duration_s, positive=True)
    sample_period_s = _real("sample_period_s", sample_period_s, positive=True)
    noise = _real("noise", noise, positive=True, allow_zero=True)
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise ValueError(f"seed = {seed!r}: expected a whole number >= 0")
    max_ticks = 10**8
    ratio = sample_period_s / dt
    if not ratio <= max_ticks:
        raise ValueError(f"sample_period_s = {sample_period_s!r}: at most {max_ticks * dt:g} s")
    every = round(ratio)
    if every < 1 or abs(ratio - every) > 1e-9 * ratio:
        raise ValueError(f"sample_period_s = {sample_period_s!r}: must be a whole number of ticks of dt = {dt}")
    if not duration_s / dt <= max_ticks:
        raise ValueError(f"duration_s = {duration_s!r}: at most {max_ticks * dt:g} s of log")
    ticks = round(duration_s / dt)
    if ticks < MIN_ROWS * every:
        raise ValueError(f"duration_s = {duration_s!r}: at least {MIN_ROWS} samples of {sample_period_s:g} s")
    try:
        steps = sorted((_real("steps[].time_s", when), _real("steps[].value", value)) for when, value in steps)
    except (TypeError, ValueError) as e:
        raise ValueError(f"steps: expected (time_s, value) pairs of numbers ({e})") from None
    if not steps:
        raise ValueError("steps: expected at least one (time_s, value) pair")
    rng = np.random.default_rng(seed)
    plant = _core.RobotPlant(sc)
    # Only the driven joint matters; the others rest at a right angle.
    rest_angles = [math.pi / 2] * 4
    if model == "servo":
        rest_angles[0] = _input(steps, np.zeros(1), dt)[0] / plant.servo_command_for(0, 1.0)  # held by the first command
    plant.reset((0.0, 0.0, 0.0), rest_angles)
    hold = [plant.servo_command_for(j, a) for j, a in enumerate(rest_angles)]
    if model == "wheel":
        columns = ("voltage_v", output)
        encoder = _core.Encoder(sc) if output == "counts" else None
        disk = _DiskError(encoder.edges_per_revolution, noise, rng) if encoder is not None else None
    else:
        columns, encoder = ("command", output), None
    # The time column: time_ms when every sample falls on a whole millisecond (checked first, in
    # chunks as the rows are written).
    whole_ms = True
    for lo in range(0, ticks, _LOG_CHUNK_TICKS):
        k = np.arange(lo, min(ticks, lo + _LOG_CHUNK_TICKS))
        millis = k[k % every == 0] * dt * 1e3
        whole_ms = whole_ms and bool(np.all(np.abs(millis - np.round(millis)) < 1e-6))
    time_column = "time_ms" if whole_ms else "time_us"
    header = (f"# mobarm log: {model} step test of scenario {sc['name']!r}, dt {dt:g} s, noise {noise:g}, "
              f"seed {seed}\n" + ",".join((time_column,) + columns) + "\n")
    # Streamed in chunks of ticks: memory independent of the duration (up to max_ticks), each
    # chunk's output row k being the plant's output after step k - 1 (row 0: at rest).
    previous_out = 0.0 if model == "wheel" else rest_angles[0]
    previous_u = 0.0
    bag = Path(path).suffix == ".mcap"
    with atomic_path(path) as tmp, open(tmp, "wb" if bag else "w", **({} if bag else {"encoding": "utf-8"})) as f:
        if bag:
            sink = _StepTestBag(f, model, output, None if encoder is None else encoder.edges_per_revolution)
        else:
            f.write(header)
        for lo in range(0, ticks, _LOG_CHUNK_TICKS):
            k = np.arange(lo, min(ticks, lo + _LOG_CHUNK_TICKS))
            t = k * dt
            u = _input(steps, t, dt)
            commands = np.tile(hold, (k.size, 1))
            if model == "wheel":
                out = plant.simulate(np.column_stack([u, np.zeros(k.size)]), commands)
                after = out["wheel_angles" if output == "counts" else "wheel_speeds"][:, 0]
            else:
                commands[:, 0] = u
                out = plant.simulate(np.zeros((k.size, 2)), commands)
                after = out["joint_angles"][:, 0]
            shifted = np.concatenate([[previous_out], after[:-1]])
            previous_out = float(after[-1])
            if model == "wheel" and output == "counts":
                warped = shifted + disk(shifted)
                if lo == 0:
                    encoder.reset(warped[0])  # the disk's error at the start is where it rests, not a movement
                    measured = np.concatenate([[0], encoder.run(warped[1:], u[:-1])["count"]])
                else:
                    measured = encoder.run(warped, np.concatenate([[previous_u], u[:-1]]))["count"]
            else:
                measured = shifted + noise * rng.standard_normal(k.size)
            rows = (k % every) == 0
            if bag:
                changed = u != np.concatenate([[previous_u], u[:-1]])
                if lo == 0:
                    changed[0] = True
                sink.write(k, dt, u, measured, rows, changed)
                previous_u = float(u[-1])
                del out, after, shifted, measured, commands
                continue
            previous_u = float(u[-1])
            if time_column == "time_ms":
                times = np.round(t[rows] * 1e3).astype(np.int64)
            else:
                times = np.round(t[rows] * 1e6).astype(np.int64)
            if columns[1] == "counts":
                f.writelines(f"{ti},{ui:.6g},{int(yi)}\n" for ti, ui, yi in zip(times, u[rows], measured[rows]))
            else:
                f.writelines(f"{ti},{ui:.6g},{yi:.9g}\n" for ti, ui, yi in zip(times, u[rows], measured[rows]))
            del out, after, shifted, measured, commands  # before the next chunk's arrays exist
        if bag:
            sink.log.finish()
    return Path(path)


class _StepTestBag:
    """simulate_log's MCAP: the input on a topic of its own at each change (std_msgs/Float64:
    ``/wheel_right/voltage`` [V] or ``/theta1/command``), the output as ``/joint_states``
    (sensor_msgs/JointState of the one joint, every sample: a wheel's position on its encoder's
    edges, count x 2 pi / E, or its velocity; a servo's position), stamped in simulated time."""

    def __init__(self, file, model: str, output: str, edges: int | None) -> None:
        from .ros import McapLog

        self.joint = "wheel_right" if model == "wheel" else "theta1"
        self.input_topic = "/wheel_right/voltage" if model == "wheel" else "/theta1/command"
        self.log = McapLog(file, {self.input_topic: "std_msgs/msg/Float64",
                                  "/joint_states": "sensor_msgs/msg/JointState"})
        types = self.log.store.types
        self.Float64, self.JointState = types["std_msgs/msg/Float64"], types["sensor_msgs/msg/JointState"]
        self.output, self.edge = output, (2 * math.pi / edges if edges else None)

    def write(self, k: np.ndarray, dt: float, u: np.ndarray, measured: np.ndarray, rows: np.ndarray,
              changed: np.ndarray) -> None:
        ns = np.rint(k * dt * 1e9).astype(np.int64)
        # One time-ordered stream: at a tick with both, the input first (it acts from that tick).
        events = [(int(n), 0, float(v)) for n, v in zip(ns[changed], u[changed])]
        events += [(int(n), 1, float(y)) for n, y in zip(ns[rows], measured[rows])]
        events.sort()
        empty = np.zeros(0)
        for n, kind, value in events:
            if kind == 0:
                self.log.put(self.input_topic, n, self.Float64(data=value))
                continue
            if self.output == "counts":
                position, velocity = np.array([value * self.edge]), empty
            elif self.output == "speed_rad_s":
                position, velocity = empty, np.array([value])
            else:
                position, velocity = np.array([value]), empty
            self.log.put("/joint_states", n, self.JointState(header=self.log.header(n), name=[self.joint],
                                                             position=position, velocity=velocity, effort=empty))


#: Ticks simulated and written at a time by simulate_log (about 60 MB of arrays at the most).
_LOG_CHUNK_TICKS = 1 << 18


def _input(steps: Sequence[tuple[float, float]], t: np.ndarray, dt: float) -> np.ndarray:
    """The step input at times `t`: each (time, value) from its time on (half a tick early, so
    that a step on a tick's time takes that tick), the later steps over the earlier."""
    u = np.zeros(t.size)
    for when, value in steps:
        u[t >= when - 0.5 * dt] = value
    return u


class _DiskError:
    """A fixed, seeded irregularity of the edge positions, `rms` [rad]: a smooth periodic function
    of the wheel angle (harmonics up to the edge count, amplitudes 1/h), refused where it would fold
    the angle back (the warped angle must stay monotone, as a real disk's edges stay in order)."""

    def __init__(self, edges: int, rms: float, rng: np.random.Generator) -> None:
        self.rms = rms
        if rms == 0:
            return
        self.harmonics = np.arange(1, edges + 1)
        # Falling as 1/h: eccentricity and slow runout dominate, slot-to-slot errors remain.
        self.a = rng.standard_normal(edges) / self.harmonics
        self.b = rng.standard_normal(edges) / self.harmonics
        self.norm = math.sqrt(float(np.sum(self.a * self.a + self.b * self.b)) / 2)
        steepest = rms * float(np.sum(self.harmonics * np.hypot(self.a, self.b))) / self.norm
        if steepest >= 1.0:
            raise ValueError(f"noise = {rms!r} rad: edge errors this large would reorder the edges of a "
                             f"{edges}-edge disk (at most {rms / steepest:.3g} rad for this seed)")

    def __call__(self, angle: np.ndarray) -> np.ndarray:
        if self.rms == 0:
            return np.zeros_like(angle)
        out = np.empty_like(angle)
        for lo in range(0, angle.size, 65536):  # bounded memory: (chunk, edges) at a time
            phase = np.outer(angle[lo:lo + 65536], self.harmonics)
            out[lo:lo + 65536] = (np.cos(phase) @ self.a + np.sin(phase) @ self.b) * (self.rms / self.norm)
        return out

# SPDX-License-Identifier: BSD-3-Clause
"""Output-error least squares of the wheel and servo models to a step log: Identification."""
from __future__ import annotations

import functools
import math
import time as _time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._checks import real as _real
from .log import LogError, MODELS, StepLog, _MAX_CHANGE_SAMPLES, read_log
from .bag import read_bag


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
        from .. import plots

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
        from ..bags import is_bag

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

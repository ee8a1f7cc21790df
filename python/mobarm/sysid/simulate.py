# SPDX-License-Identifier: BSD-3-Clause
"""Simulated step-test logs: the scenario's plant driven by steps, counted by its encoder, written as a log."""
from __future__ import annotations

import math
import numbers
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .._checks import real as _real
from .._files import atomic_path, output_file
from .log import MIN_ROWS, MODELS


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
    from .. import _core
    from ..scenario import load_scenario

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
        from ..ros import McapLog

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

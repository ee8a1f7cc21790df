# SPDX-License-Identifier: BSD-3-Clause
"""The digital-twin check: drive the simulated robot with a bag's commands and compare what it
does with what the logged robot did, signal by signal.

Commands (each held from its message's stamp to the next, at the scenario's step):

- the base: a ``geometry_msgs/Twist`` (default ``/cmd_vel``: linear.x [m/s], angular.z [rad/s]),
  turned into wheel-speed setpoints by the scenario's drive geometry (eq. 5), which the wheel
  loops track at the setpoints command level;
- the arm: the joint setpoints theta1, theta2, theta3 (servo), gripper [rad] as a
  ``std_msgs/Float64MultiArray`` (default ``/arm_controller/commands``, ros2_control's forward
  command controller); without it, the arm holds where the log starts.

Compared with the log: ``/odom`` (x, y, yaw, v, omega) and ``/joint_states`` (each of the
robot's joints the bag names: servo positions, wheel positions and velocities), at the log's own
stamps.  The robot starts where the log starts: the first odometry pose, the first joint
positions, at rest.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from . import bags
from ._checks import round_ticks, round_ticks_array
from .ros import JOINT_NAMES

__all__ = ["ReplayError", "SignalError", "Replay", "replay", "TWIST_TOPIC", "ARM_TOPIC"]

#: The base commands' default topic (geometry_msgs/Twist).
TWIST_TOPIC = "/cmd_vel"
#: The arm commands' default topic (std_msgs/Float64MultiArray: theta1, theta2, theta3, gripper [rad]).
ARM_TOPIC = "/arm_controller/commands"
ODOM_TOPIC = "/odom"
PUSHES_TOPIC = "/pushes"
JOINTS_TOPIC = "/joint_states"
_SERVOS = JOINT_NAMES[:4]
_WHEELS = JOINT_NAMES[4:]
# Ticks simulated at a time: memory independent of the bag's length.
_CHUNK_TICKS = 1 << 18
# At most this many ticks in one replay (about 2.8 h at 0.1 ms).
MAX_TICKS = 10**8


class ReplayError(bags.BagError):
    """A bag that cannot be replayed: the message names the topic and the problem."""


@dataclass(frozen=True)
class SignalError:
    """Model against log for one signal: RMS and largest error, where the largest is, and the
    log's own RMS (what the error compares with)."""

    name: str
    unit: str
    rms_error: float
    max_error: float
    max_error_at_s: float
    log_rms: float
    samples: int


@dataclass
class Replay:
    """A replay's per-signal comparison and the series it came from (time, log, model)."""

    bag: str
    scenario: dict[str, Any]
    errors: list[SignalError]
    series: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = field(repr=False)
    duration_s: float = 0.0
    ticks: int = 0

    def table(self) -> str:
        """The errors as an aligned text table."""
        lines = [f"replay of {self.bag}: {self.duration_s:.3f} s, {self.ticks} ticks of {self.scenario['dt']:g} s "
                 f"on scenario {self.scenario['name']!r}",
                 f"  {'signal':24s} {'unit':6s} {'RMS error':>12s} {'max error':>12s} {'at [s]':>10s} "
                 f"{'log RMS':>12s}"]
        for e in self.errors:
            lines.append(f"  {e.name:24s} {e.unit:6s} {e.rms_error:12.4g} {e.max_error:12.4g} "
                         f"{e.max_error_at_s:10.4f} {e.log_rms:12.4g}")
        return "\n".join(lines)

    def to_csv(self, path: str | Path) -> Path:
        """The table as CSV (whole or not at all)."""
        from ._files import write_text

        rows = ["signal,unit,rms_error,max_error,max_error_at_s,log_rms,samples"]
        rows += [f"{e.name},{e.unit},{e.rms_error!r},{e.max_error!r},{e.max_error_at_s!r},{e.log_rms!r},{e.samples}"
                 for e in self.errors]
        return write_text(Path(path), "\n".join(rows) + "\n")

    def plot(self, path: str | Path) -> Path:
        """Log against model for every compared signal."""
        from . import plots

        return plots.replay(self, Path(path))


def _held(times: np.ndarray, values: np.ndarray, at: np.ndarray, before: np.ndarray) -> np.ndarray:
    """Each of `values` (rows at `times`) held from its time on, at the times `at`; `before` earlier."""
    i = np.searchsorted(times, at, side="right") - 1
    return np.where((i >= 0)[:, None], values[np.maximum(i, 0)], before[None, :])


def replay(bag: str | Path, scenario: Any = "paper", *, twist: str | None = TWIST_TOPIC,
           arm: str | None = ARM_TOPIC, time: str = "header", threads: int = 1,
           progress: Callable[[str], None] | None = None) -> Replay:
    """Replays the bag's commands on `scenario` (a preset, a file or a dict) and compares (see the
    module's header).  `twist` / `arm` name the command topics (None: that part not commanded:
    the wheels at rest, the arm holding); a default topic the bag lacks is left out, one asked
    for by name must exist."""
    from . import _core
    from .scenario import load_scenario

    sc = _core.validate_scenario(scenario) if isinstance(scenario, dict) else load_scenario(scenario)
    path = Path(bag)
    present = bags.topics(path)
    dt = sc["dt"]
    specs: dict[str, str] = {}

    def want(topic: str | None, default: str, fields: dict[str, str], role: str) -> bool:
        if topic is None:
            return False
        if topic not in present:
            if topic == default:
                return False
            listing = ", ".join(f"{t} ({k})" for t, (k, _) in sorted(present.items())) or "none"
            raise ReplayError(f"bag {str(path)!r}: no topic {topic} for the {role} (topics: {listing})")
        specs.update({name: f"{topic}:{f}" for name, f in fields.items()})
        return True

    has_twist = want(twist, TWIST_TOPIC, {"v_cmd": "linear.x", "omega_cmd": "angular.z"}, "base commands")
    if arm is not None and arm in present and present[arm][0] != "std_msgs/msg/Float64MultiArray":
        raise ReplayError(f"bag {str(path)!r}: topic {arm} is {present[arm][0]}: the arm commands are a "
                          f"std_msgs/msg/Float64MultiArray of the joint setpoints theta1, theta2, theta3, gripper")
    has_arm = want(arm, ARM_TOPIC, {f"{j}_cmd": f"data[{i}]@rad" for i, j in enumerate(_SERVOS)}, "arm commands")
    if not (has_twist or has_arm):
        raise ReplayError(f"bag {str(path)!r}: no commands to replay: neither {twist} nor {arm} is in it "
                          f"(topics: {', '.join(sorted(present)) or 'none'})")
    if PUSHES_TOPIC in present and present[PUSHES_TOPIC][1]:
        specs.update({"push_dx": f"{PUSHES_TOPIC}:vector.x@m", "push_dy": f"{PUSHES_TOPIC}:vector.y@m"})
    if ODOM_TOPIC in present:
        specs.update({"x": f"{ODOM_TOPIC}:pose.pose.position.x", "y": f"{ODOM_TOPIC}:pose.pose.position.y",
                      "qz": f"{ODOM_TOPIC}:pose.pose.orientation.z",
                      "qw": f"{ODOM_TOPIC}:pose.pose.orientation.w",
                      "v": f"{ODOM_TOPIC}:twist.twist.linear.x", "omega": f"{ODOM_TOPIC}:twist.twist.angular.z"})
    names = bags.joint_names(path, JOINTS_TOPIC) if JOINTS_TOPIC in present else []
    for j in _SERVOS + _WHEELS:
        if j in names:
            specs[f"{j}.position"] = f"{JOINTS_TOPIC}:position[{j}]"
    for j in _WHEELS:
        if j in names:
            specs[f"{j}.velocity"] = f"{JOINTS_TOPIC}:velocity[{j}]"
    if not any(k in specs for k in ("x", f"{_SERVOS[0]}.position", f"{_WHEELS[0]}.position")):
        raise ReplayError(f"bag {str(path)!r}: nothing to compare with: no {ODOM_TOPIC} and no {JOINTS_TOPIC} naming "
                          f"the robot's joints ({', '.join(JOINT_NAMES)})")
    if progress:
        progress(f"reading {len(specs)} signals from {path}")
    signals = bags.read_signals(path, specs, time=time, min_messages=1, allow_nan=True)
    logged = {k: s for k, s in signals.items() if not k.endswith("_cmd") and not k.startswith("push_")}
    start = min(float(s.time_s[0]) for s in signals.values())
    end = max(float(s.time_s[-1]) for s in logged.values())
    span = end - start
    if not span / dt <= MAX_TICKS:
        raise ReplayError(f"bag {str(path)!r}: {span:.6g} s is {span / dt:.3g} ticks of {dt:g} s; a replay "
                          f"covers at most {MAX_TICKS:.0e}")
    ticks = round_ticks(span, dt)
    if ticks < 1:
        raise ReplayError(f"bag {str(path)!r}: the log spans {span:.3g} s, less than one tick of {dt:g} s")

    def first(name: str, default: float) -> float:
        s = logged.get(name)
        return float(s.value[0]) if s is not None and s.time_s[0] <= start + 0.5 * dt else default

    heading = 2 * math.atan2(first("qz", 0.0), first("qw", 1.0))
    pose0 = np.array([first("x", 0.0), first("y", 0.0), heading])
    joints0 = np.array([first(f"{j}.position", math.pi / 2) for j in _SERVOS])
    wheels0 = np.array([first(f"{j}.position", 0.0) for j in _WHEELS])
    # The pushes the log shows, not the scenario's: at their ticks, as the closed loop applies them.
    pushes = [] if "push_dx" not in signals else [
        [float(t - start), float(dx), float(dy)]
        for t, dx, dy in zip(signals["push_dx"].time_s, signals["push_dx"].value, signals["push_dy"].value)]
    sc = _core.validate_scenario({**sc, "pushes": pushes})
    robot = _core.BatchedRobot([sc])
    robot.reset(pose0, joints0)
    drive = _core.DiffDrive(sc["drive.half_track_m"], sc["drive.wheel_radius_right_m"], sc["drive.wheel_radius_left_m"])
    if has_twist:
        ttw = signals["v_cmd"].time_s
        twist_values = np.column_stack([signals["v_cmd"].value, signals["omega_cmd"].value])
        wheel_cmd = drive.wheel_speeds(twist_values)
    if has_arm:
        tarm = signals[f"{_SERVOS[0]}_cmd"].time_s
        arm_values = np.column_stack([signals[f"{j}_cmd"].value for j in _SERVOS])
    # The model's state after each tick, at the stamps the log has: tick k ends at start + (k + 1) dt.
    wanted = {name: np.clip(round_ticks_array(s.time_s - start, dt), 0, ticks) for name, s in logged.items()}
    model = {name: np.empty(s.time_s.size) for name, s in logged.items()}
    for name in model:  # at tick 0: where the robot starts ("qz" holds the model's heading)
        model[name][wanted[name] == 0] = {
            "x": pose0[0], "y": pose0[1], "v": 0.0, "omega": 0.0, "qz": heading,
            **{f"{j}.position": joints0[i] for i, j in enumerate(_SERVOS)},
            **{f"{j}.position": wheels0[i] for i, j in enumerate(_WHEELS)},
            **{f"{j}.velocity": 0.0 for j in _WHEELS}}.get(name, np.nan)
    previous_angles = np.zeros(2)
    for lo in range(0, ticks, _CHUNK_TICKS):
        hi = min(ticks, lo + _CHUNK_TICKS)
        t = start + np.arange(lo, hi) * dt + 0.5 * dt  # a command stamped within half a tick acts on it
        wheel_ref = _held(ttw, wheel_cmd, t, np.zeros(2)) if has_twist else np.zeros((hi - lo, 2))
        joint_ref = _held(tarm, arm_values, t, joints0) if has_arm else np.tile(joints0, (hi - lo, 1))
        out = robot.simulate(wheel_ref[:, None, :], joint_ref[:, None, :], threads=threads)
        pose, speeds = out["pose"][:, 0], out["wheel_speeds"][:, 0]
        angles, joints = out["wheel_angles"][:, 0], out["joint_angles"][:, 0]
        # The twist as the log's odometry gives it: the mean over the tick (eq. 4 on the wheel
        # angles' increments), not the speeds at its end.
        increments = np.diff(angles, axis=0, prepend=previous_angles[None, :])
        previous_angles = angles[-1].copy()
        twist_model = drive.twist(increments / dt)
        columns = {"x": pose[:, 0], "y": pose[:, 1], "qz": pose[:, 3], "v": twist_model[:, 0], "omega": twist_model[:, 1],
                   **{f"{j}.position": joints[:, i] for i, j in enumerate(_SERVOS)},
                   **{f"{j}.position": wheels0[i] + angles[:, i] for i, j in enumerate(_WHEELS)},
                   **{f"{j}.velocity": speeds[:, i] for i, j in enumerate(_WHEELS)}}
        for name, column in columns.items():
            if name in wanted:
                rows = (wanted[name] > lo) & (wanted[name] <= hi)
                model[name][rows] = column[wanted[name][rows] - 1 - lo]
        if progress:
            progress(f"replayed {(hi * dt):.3f} of {span:.3f} s")
        del out
    # A record at t shows the state after the events at t (a push moves the base at its instant);
    # the model's state at the end of the tick before is before them.
    for t_push, dx, dy in pushes:
        k = round_ticks(t_push, dt)
        for name, d in (("x", dx), ("y", dy)):
            if name in wanted:
                model[name][wanted[name] == k] += d
    errors, series = [], {}

    def compare(name: str, unit: str, t: np.ndarray, log: np.ndarray, sim: np.ndarray, wrap: bool = False) -> None:
        d = sim - log
        if wrap:
            d = np.remainder(d + math.pi, 2 * math.pi) - math.pi
        ok = np.isfinite(d)
        if not np.any(ok):
            return
        k = int(np.argmax(np.where(ok, np.abs(d), -1.0)))
        errors.append(SignalError(name, unit, float(np.sqrt(np.mean(d[ok] ** 2))), float(abs(d[k])), float(t[k] - start),
                                  float(np.sqrt(np.mean(log[ok] ** 2))), int(ok.sum())))
        series[name] = (t - start, log, sim)

    units = {"x": "m", "y": "m", "v": "m/s", "omega": "rad/s"}
    for name in ("x", "y"):
        if name in logged:
            compare(f"odom.{name}", units[name], logged[name].time_s, logged[name].value, model[name])
    if "qz" in logged:
        yaw_log = 2 * np.arctan2(logged["qz"].value, logged["qw"].value)
        compare("odom.yaw", "rad", logged["qz"].time_s, yaw_log, model["qz"], wrap=True)
    for name in ("v", "omega"):
        if name in logged:
            compare(f"odom.{name}", units[name], logged[name].time_s, logged[name].value, model[name])
    for name in [n for n in logged if "." in n]:
        unit = "rad/s" if name.endswith("velocity") else "rad"
        compare(name, unit, logged[name].time_s, logged[name].value, model[name])
    return Replay(str(path), sc, errors, series, span, ticks)

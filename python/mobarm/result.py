"""Run results: numpy views on the C++ columns, CSV/NPZ export and a dict view."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from . import _core

MODES = ("driving", "braking", "arm", "recovering", "done")

# Column name -> (array attribute, labels of its columns, unit)
_COLUMNS: dict[str, tuple[tuple[str, ...], str]] = {
    "time": (("time_s",), "s"),
    "pose": (("x_m", "y_m", "theta_rad", "heading_rad"), ""),
    "twist": (("v_m_s", "omega_rad_s"), ""),
    "wheel_reference": (("wheel_ref_right_rad_s", "wheel_ref_left_rad_s"), "rad/s"),
    "wheel_speed": (("wheel_speed_right_rad_s", "wheel_speed_left_rad_s"), "rad/s"),
    "wheel_voltage": (("voltage_right_v", "voltage_left_v"), "V"),
    "joint_reference": (("ref_theta1_rad", "ref_theta2_rad", "ref_theta3_rad", "ref_gripper_rad"), "rad"),
    "joint_angle": (("theta1_rad", "theta2_rad", "theta3_rad", "gripper_rad"), "rad"),
    "servo_command": (("cmd_theta1", "cmd_theta2", "cmd_theta3", "cmd_gripper"), ""),
    "elbow": (("elbow_ref_rad", "elbow_rad"), "rad"),
    "tool_arm": (("tool_x_m", "tool_y_m", "tool_z_m"), "m"),
    "tool_world": (("tool_world_x_m", "tool_world_y_m", "tool_world_z_m"), "m"),
    "mode": (("mode",), ""),
    "waypoint": (("waypoint",), ""),
    "target": (("target",), ""),
    "faults": (("faults",), ""),
}


class Result:
    """Signals of one run. Every attribute in ``SIGNALS`` is a read-only numpy array viewing the
    C++-owned column (no copy); (N,) or (N, k) with one row per recorded tick."""

    SIGNALS = tuple(_COLUMNS)

    def __init__(self, core: _core.RunResult) -> None:
        self._core = core
        for name in self.SIGNALS:
            setattr(self, name, getattr(core, name))
        self.summary: dict[str, Any] = core.summary
        self.scenario: dict[str, Any] = core.scenario

    def __len__(self) -> int:
        return self._core.rows

    def as_dict(self) -> dict[str, np.ndarray]:
        """The signals by name (the same views, not copies)."""
        return {name: getattr(self, name) for name in self.SIGNALS}

    def columns(self) -> dict[str, np.ndarray]:
        """One 1-D array per CSV column, named with its unit."""
        out: dict[str, np.ndarray] = {}
        for name, (labels, _) in _COLUMNS.items():
            values = getattr(self, name)
            if values.ndim == 1:
                out[labels[0]] = values
            else:
                for j, label in enumerate(labels):
                    out[label] = values[:, j]
        return out

    def to_csv(self, path: str | Path) -> Path:
        """One row per record, one column per signal component, named with its unit; floats with
        17 significant digits so that the CSV round-trips the doubles exactly."""
        path = Path(path)
        cols = self.columns()
        table = np.column_stack([a.astype(np.float64) for a in cols.values()]) if len(self) else np.empty((0, len(cols)))
        formats = ["%.17g" if a.dtype.kind == "f" else "%d" for a in cols.values()]
        np.savetxt(path, table, fmt=formats, delimiter=",", header=",".join(cols), comments="")
        return path

    def to_npz(self, path: str | Path) -> Path:
        path = Path(path)
        np.savez_compressed(path, **self.as_dict(), scenario=json.dumps(self.scenario))
        return path


def run(scenario: str | dict[str, Any] = "paper", duration_s: float | None = None, decimation: int = 1) -> Result:
    """Builds the robot for `scenario` (a preset name or a dict from load_scenario) and runs it in
    C++ with the GIL released; records every `decimation`-th tick."""
    robot = _core.MobileManipulator(scenario)
    return Result(robot.run(duration_s=duration_s, decimation=decimation))

# SPDX-License-Identifier: BSD-3-Clause
"""Run results: numpy views on the C++ columns, CSV/NPZ export and a dict view."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from . import _core
from ._files import atomic_path, output_file, to_json

MODES = tuple(m.name for m in sorted(_core.Mode.__members__.values(), key=int))

# Signal name -> (labels of its columns, unit), from the C++ signal list (mobarm/robot/signals.hpp).
_COLUMNS: dict[str, tuple[tuple[str, ...], str]] = {
    name: (tuple(labels), unit) for name, unit, _, labels in _core.signal_fields()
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
        """One row per record, one column per signal component, named with its unit; numbers in
        the shortest form that reads back exactly. Written by the C++ writer the demo uses (whole
        or not at all)."""
        path = output_file("path", path)
        self._core.to_csv(str(path))
        return path

    def to_html(self, path: str | Path, title: str = "mobarm replay") -> Path:
        """A 3D replay of the run in one self-contained HTML file (mobarm.view; needs meshcat)."""
        from .view import write_html

        return write_html(self, path, title)

    def to_mcap(self, path: str | Path) -> Path:
        """The run as an MCAP file of ROS 2 messages (mobarm.ros: joint states, odometry, tf, the
        commanded twist, modes, pushes, the URDF), which Foxglove and ``ros2 bag`` open; needs the
        ``mcap`` and ``rosbags`` packages. Written whole or not at all."""
        from .ros import write_mcap

        return write_mcap(self, path)

    def to_npz(self, path: str | Path) -> Path:
        """Every signal as an array, plus the scenario as standard JSON (``scenario``). As numpy
        does, ``.npz`` is appended to a path without it; the path written is returned. Written
        whole or not at all."""
        path = output_file("path", path)
        if path.suffix != ".npz":
            path = path.with_name(path.name + ".npz")
        with atomic_path(path) as tmp, open(tmp, "wb") as f:
            np.savez_compressed(f, **self.as_dict(), scenario=to_json(self.scenario))
        return path


def run(scenario: str | dict[str, Any] = "paper", duration_s: float | None = None, decimation: int = 1,
        max_record_bytes: float = _core.DEFAULT_MAX_RECORD_BYTES, cancel: Any = None) -> Result:
    """Builds the robot for `scenario` (a preset name or a dict from load_scenario) and runs it in
    C++ with the GIL released; records every `decimation`-th tick. Ctrl-C raises KeyboardInterrupt
    within milliseconds; setting `cancel` (a threading.Event) raises mobarm.Cancelled."""
    robot = _core.MobileManipulator(scenario)
    return Result(robot.run(duration_s=duration_s, decimation=decimation, max_record_bytes=max_record_bytes,
                            cancel=cancel))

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

    def __init__(self, core: _core.RunResult, realtime: dict[str, Any] | None = None,
                 link: dict[str, Any] | None = None) -> None:
        self._core = core
        #: run_realtime()'s statistics (None for a run as fast as the CPU allows).
        self.realtime = realtime
        #: mobarm.hil.run()'s link statistics (None for a run of the whole robot in this process).
        self.link = link
        for name in self.SIGNALS:
            setattr(self, name, getattr(core, name))
        self.summary: dict[str, Any] = core.summary
        self.scenario: dict[str, Any] = core.scenario

    def __len__(self) -> int:
        return self._core.rows

    @property
    def jaw_width(self) -> np.ndarray:
        """The jaw opening [m] of the measured gripper angle (``joint_angle[:, 3]``), through the
        claw's geometry of the run's scenario (``mobarm.jaw_width``; docs/model.md section 15)."""
        return _core.jaw_width(self.joint_angle[:, 3], self.scenario)

    @property
    def summary_text(self) -> str:
        """The summary as `mobarm run` and the C++ demo print it: a line naming the scenario, then
        one line per figure of ``mobarm.summary_fields()``."""
        return self._core.summary_text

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


def run_realtime(scenario: str | dict[str, Any] = "paper", duration_s: float | None = None, decimation: int = 1,
                 period_s: float | None = None, overrun: str = "catch_up", priority: int = 0, lock_memory: bool = False,
                 cpu: int | None = None, max_record_bytes: float = _core.DEFAULT_MAX_RECORD_BYTES, cancel: Any = None,
                 progress: Any = None) -> Result:
    """run(), paced to the wall clock: a deadline every `period_s` (default the scenario's dt;
    whole ticks), kept after an overrun (`overrun="catch_up"`) or dropped (`"skip"`), with
    SCHED_FIFO at `priority`, locked memory and a pinned `cpu` where the process may have them.
    The statistics (lateness percentiles, deadline misses, the longest overrun, the real-time
    factor, what was granted and refused) are the result's ``realtime``; Ctrl-C or `cancel`
    returns the run so far with ``realtime["interrupted"]`` True.  `progress(statistics)` hears
    every simulated second.  The records are those of run(): pacing changes when, not what."""
    robot = _core.MobileManipulator(scenario)
    core, stats = robot.run_realtime(duration_s=duration_s, decimation=decimation, period_s=period_s, overrun=overrun,
                                     priority=priority, lock_memory=lock_memory, cpu=cpu,
                                     max_record_bytes=max_record_bytes, cancel=cancel, progress=progress)
    return Result(core, stats)


def realtime_text(stats: dict[str, Any]) -> str:
    """run_realtime()'s statistics as lines of text (the CLI's)."""
    granted = [name for name, key in (("SCHED_FIFO", "fifo"), ("locked memory", "memory_locked"),
                                      ("pinned CPU", "pinned"), ("timer slack 1 ns", "timer_slack_set")) if stats[key]]
    lines = [f"  paced every {stats['period_s'] * 1e3:g} ms ({stats['overrun']} after an overrun): {stats['periods']} "
             f"periods, {stats['simulated_s']:.3f} s simulated in {stats['wall_s']:.3f} s wall, real-time factor "
             f"{stats['real_time_factor']:.4f}" + (" (interrupted)" if stats.get("interrupted") else ""),
             f"  lateness p50 {stats['lateness_p50_s'] * 1e6:.1f} us, p99 {stats['lateness_p99_s'] * 1e6:.1f} us, "
             f"p99.9 {stats['lateness_p999_s'] * 1e6:.1f} us, max {stats['lateness_max_s'] * 1e6:.1f} us; "
             f"{stats['misses']} deadlines missed (longest overrun {stats['longest_overrun_s'] * 1e6:.1f} us), "
             f"{stats['skipped']} skipped",
             f"  granted: {', '.join(granted) or 'nothing asked for'}"]
    if stats["refused"]:
        lines.append(f"  refused: {stats['refused']}")
    return "\n".join(lines)


def run(scenario: str | dict[str, Any] = "paper", duration_s: float | None = None, decimation: int = 1,
        max_record_bytes: float = _core.DEFAULT_MAX_RECORD_BYTES, cancel: Any = None) -> Result:
    """Builds the robot for `scenario` (a preset name or a dict from load_scenario) and runs it in
    C++ with the GIL released; records every `decimation`-th tick. Ctrl-C raises KeyboardInterrupt
    within milliseconds; setting `cancel` (a threading.Event) raises mobarm.Cancelled."""
    robot = _core.MobileManipulator(scenario)
    return Result(robot.run(duration_s=duration_s, decimation=decimation, max_record_bytes=max_record_bytes,
                            cancel=cancel))

# SPDX-License-Identifier: BSD-3-Clause
"""How well the tool followed a scenario's arm path: the reference the controller was given, and
the tool's distance from it (from the time-indexed reference point, and from the path itself)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _core
from ._checks import real

__all__ = ["PathTracking", "path_tracking"]

# Arm mode (the supervisor's `mode` signal value) and how far, at most, the tool may trail the
# reference for the deviation search below (a few times the joint loops' lag).
_ARM_MODE = 2
_SEARCH_WINDOW_S = 0.1


@dataclass(frozen=True)
class PathTracking:
    """The path part of a run: `time` along the path's schedule [s], the tool and the time-indexed
    reference point (N, 3) [m] in the arm frame, `behind` the distance between them and
    `deviation` the tool's distance from the commanded path (its nearest point) [m]."""

    time: np.ndarray
    tool: np.ndarray
    reference: np.ndarray
    behind: np.ndarray
    deviation: np.ndarray
    lead_s: float
    duration_s: float


def path_tracking(result: Any, until_s: float | None = None) -> PathTracking:
    """The tracking of `result`'s arm path (a Result or RunResult of a scenario with ``arm_path``),
    over the path's duration (or its first `until_s` seconds).  Needs every tick recorded
    (decimation 1): the path's clock counts ticks.  Raises ParameterError for a decimated run or
    one that never reached its path, and for a scenario without a path."""
    path = _core.ArmPath(result.scenario)
    if until_s is not None:
        until_s = real("until_s", until_s, positive=True, allow_zero=True, error=_core.ParameterError)
    time = np.asarray(result.time)
    if len(time) > 1 and not np.isclose(time[1] - time[0], result.scenario["dt"], rtol=1e-9):
        raise _core.ParameterError(f"result: recorded every {(time[1] - time[0]) / result.scenario['dt']:.6g} ticks; "
                                   "path_tracking needs every tick (run with decimation=1)")
    targets = len(result.scenario["arm_targets"])
    on_path = (np.asarray(result.mode) == _ARM_MODE) & (np.asarray(result.target) == targets)
    if not on_path.any():
        raise _core.ParameterError("result: the run never reached its arm path (lengthen duration_s)")
    first = int(np.argmax(on_path))
    dt = result.scenario["dt"]
    # The controller's path clock reads one tick on the path's first tick; the schedule starts
    # `lead_s` later (the joints lag by as much).
    t = time[first:] - time[first] + dt - path.lead_s
    end = min(path.duration, until_s) if until_s is not None else path.duration
    keep = (t >= 0.0) & (t <= end + 0.5 * dt)
    t = t[keep]
    tool = np.asarray(result.tool_arm)[first:][keep]
    reference = path.sample(t)["tool"]
    behind = np.linalg.norm(tool - reference, axis=1)
    # The nearest point of the path, searched among its samples within the window behind and ahead.
    window = int(np.ceil(_SEARCH_WINDOW_S / dt))
    dense = path.sample(np.arange(-window, len(t) + window) * dt + t[0])["tool"]
    deviation = np.full(len(t), np.inf)
    for offset in range(0, 2 * window + 1):
        np.minimum(deviation, np.linalg.norm(tool - dense[offset:offset + len(t)], axis=1), out=deviation)
    return PathTracking(t, tool, reference, behind, deviation, path.lead_s, path.duration)

# SPDX-License-Identifier: BSD-3-Clause
"""The paper's figures (Fig. 13-18) and more, from a Result, with matplotlib's Agg backend.

The package's parts: figures (the paper's), animation (the robot in 3D, frames and the GIF) and
studies (an identification's fit, a replay, a loop analysis, a sweep, and every figure of a run).
"""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")  # before any part imports pyplot

from . import animation as _animation  # noqa: E402
from .animation import animate, arm_phase_3d, frame_records, robot_polygons  # noqa: E402
from .figures import base_path, disturbance, joint_angles, tool_path, wheel_speeds  # noqa: E402
from .studies import all_figures, identification, loop_analysis, replay, sweep  # noqa: E402, F401

#: The share of the animation's frames spent in the arm phase (which lasts about a second).
ARM_SHARE = _animation.ARM_SHARE

__all__ = [
    "ARM_SHARE", "wheel_speeds", "joint_angles", "disturbance", "base_path", "tool_path", "arm_phase_3d",
    "all_figures", "frame_records", "robot_polygons", "animate", "identification", "sweep"
]

# The public names are documented, pickled and shown as the package's, wherever they are defined.
for _name in (*__all__, "loop_analysis", "replay"):
    obj = globals()[_name]
    if callable(obj):
        obj.__module__ = __name__
del _name, obj

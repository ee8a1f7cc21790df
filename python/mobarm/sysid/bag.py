# SPDX-License-Identifier: BSD-3-Clause
"""Step-test logs from a real robot's ROS 2 bag or MCAP file (mobarm.bags reads the topics)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .log import LogError, MIN_ROWS, MODELS, StepLog, _step_log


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
    from .. import bags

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

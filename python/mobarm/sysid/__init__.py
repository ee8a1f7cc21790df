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

# The package's parts: log (the CSV logs), bag (ROS 2 bags and MCAP files), fit (the least squares)
# and simulate (simulated logs).
from .bag import read_bag
from .fit import Identification, identify
from .log import MIN_ROWS, MODELS, LogError, StepLog, read_log  # noqa: F401 (MIN_ROWS, MODELS: the limits)
from .simulate import default_steps, simulate_log

__all__ = [
    "LogError", "StepLog", "read_log", "read_bag", "Identification", "identify", "default_steps", "simulate_log"
]

# The public names are documented, pickled and shown as the package's, wherever they are defined.
for _name in __all__:
    globals()[_name].__module__ = __name__
del _name

# SPDX-License-Identifier: BSD-3-Clause
"""The named tolerances of tests/support/tolerances.hpp, read from it for the Python tests: each is
declared once, with its reason, in that header."""
from __future__ import annotations

import re
from pathlib import Path

_HEADER = Path(__file__).resolve().parents[1] / "support" / "tolerances.hpp"


def _read() -> dict[str, float]:
    found = re.findall(r"inline constexpr double (k\w+) = ([0-9.e+-]+);", _HEADER.read_text())
    return {name: float(value) for name, value in found}


_T = _read()
ENGINES_AGREE_REL = _T["kEnginesAgreeRel"]
CLOSED_LOOP_ENGINES_AGREE_REL = _T["kClosedLoopEnginesAgreeRel"]
CLOSED_FORM_REL = _T["kClosedFormRel"]
FEW_ROUNDINGS = _T["kFewRoundings"]
STEP_VALUES_REL = _T["kStepValuesRel"]
HELD_ABS = _T["kHeldAbs"]
SETTLED_ABS = _T["kSettledAbs"]
TARGET_REACHED_M = _T["kTargetReachedM"]
DOZENS_OF_ROUNDINGS = _T["kDozensOfRoundings"]
MARGINS_REL = _T["kMarginsRel"]


def trajectory_relative(got, want, axis=None) -> float:
    """max |got - want| / max |want| (along `axis`, the largest over the rest): how far a signal's
    trajectory is from the reference, measured against the signal's own scale.  A sample near zero
    of an ill-conditioned law (a bearing millimetres from its goal) can differ by more than 1e-12
    of itself; the trajectory does not by more than ENGINES_AGREE_REL of its peak."""
    import numpy as np

    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    difference = np.max(np.abs(got - want), axis=axis)
    peak = np.max(np.abs(want), axis=axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        relative = np.where(peak > 0, difference / np.where(peak > 0, peak, 1.0), difference)
    return float(np.max(relative)) if not np.isnan(relative).any() else float("inf")

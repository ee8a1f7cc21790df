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

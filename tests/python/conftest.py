# SPDX-License-Identifier: BSD-3-Clause
import os
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def demo_binary() -> Path:
    """The C++ main job, for comparing the Python path against the C++ one bit for bit."""
    path = Path(os.environ.get("MOBARM_DEMO", ROOT / "build" / "release" / "src" / "mobarm_demo"))
    if not path.exists():
        pytest.fail(f"C++ demo binary not found at {path}: build it first (make test does)")
    return path

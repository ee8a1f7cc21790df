# SPDX-License-Identifier: BSD-3-Clause
import os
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


# A child that is sent SIGINT must take it as Ctrl-C even when this suite runs with SIGINT ignored
# (a background job, nohup): an ignored signal stays ignored across exec, and Python then installs
# no KeyboardInterrupt handler.  Each such child restores the default handler first.
SIGINT_PRELUDE = "import signal as _s; _s.signal(_s.SIGINT, _s.default_int_handler)\n"


def interruptible(code: str) -> str:
    """`code` for ``python -c`` with Python's Ctrl-C handler installed first."""
    return SIGINT_PRELUDE + code


def interruptible_module(module: str) -> list[str]:
    """``python -m module`` as arguments that install Python's Ctrl-C handler before the module runs."""
    import sys

    return [sys.executable, "-c", SIGINT_PRELUDE + f"import runpy, sys; sys.argv[0] = {module!r}; "
            f"runpy.run_module({module!r}, run_name='__main__', alter_sys=True)"]

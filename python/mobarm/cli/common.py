# SPDX-License-Identifier: BSD-3-Clause
"""What the commands share: the files they report, progress, paths and output folders checked."""
from __future__ import annotations

import argparse
import contextlib
import json
import signal
import sys
import tempfile
import threading
from pathlib import Path
from typing import Any, Sequence

from .._files import jsonable
from ..scenario import ScenarioError


# Indices below 2**63: what the core's tick counter and the C++ argument can hold.
_MAX_COUNT = 2**63 - 1


def _wrote(paths: Sequence[Path]) -> None:
    """The files a command wrote, as its last lines."""
    print("wrote:")
    for p in paths:
        print(f"  {p}")


def _report(report: Any, table: Path, figure: Path, drawing: str) -> None:
    """A report's table printed, then written as CSV beside its figure (analyse, replay)."""
    print(report.table())
    table.parent.mkdir(parents=True, exist_ok=True)
    written = [report.to_csv(table)]
    _progress(drawing)
    written.append(report.plot(figure))
    _wrote(written)


# A Ctrl-C taken during a command: Python drops an exception raised while a weakref callback or a
# __del__ runs ("Exception ignored in ..."), as it can be in matplotlib's figure teardown, so the
# command would run on; the flag keeps it for the main thread's next progress line to raise.
_interrupted = threading.Event()


def _on_ctrl_c(signum: int, frame: Any) -> None:
    _interrupted.set()
    raise KeyboardInterrupt


@contextlib.contextmanager
def _ctrl_c_kept():
    """Within: Ctrl-C as Python's default handler takes it, and also kept for _progress (above).
    A process that handles SIGINT its own way, or a command run off the main thread, is left as is."""
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield
        return
    _interrupted.clear()
    previous = signal.signal(signal.SIGINT, _on_ctrl_c)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        _interrupted.clear()


def _progress(text: str) -> None:
    if _interrupted.is_set() and threading.current_thread() is threading.main_thread():
        raise KeyboardInterrupt
    print(f"  ... {text}", file=sys.stderr, flush=True)


def _path_type(flag: str, check):
    """An argparse type: the path checked as `check` does, before any work, the error naming `flag`."""
    def convert(text: str) -> Path:
        try:
            return check(flag, text)
        except ValueError as e:
            raise argparse.ArgumentTypeError(str(e)) from None
    convert.__name__ = "path"
    return convert


def _check_output(out: Path, name: str, scenario: dict[str, Any], files: dict[str, tuple[str | None, str]],
                  force: bool) -> None:
    """Everything about the output folder that can fail, before the simulation runs: it can be
    created and written, the extra files (flag -> (name, suffix)) are file names in it, and it
    holds no results of a different scenario under the same name (unless --force)."""
    if out.exists() and not out.is_dir():
        raise ScenarioError(f"--out {str(out)!r}: exists and is not a directory")
    # The folder is created after the run (a refused run leaves nothing behind); here its nearest
    # existing ancestor must take a file.
    existing = out
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise ScenarioError(f"--out {str(out)!r}: {str(existing)!r} is not a directory")
    with tempfile.TemporaryFile(dir=existing):  # raises OSError naming the folder if it is not writable
        pass
    for flag, (file, suffix) in files.items():
        if file is not None and (Path(file).suffix.lower() != suffix or Path(file).name != file):
            raise ScenarioError(f"{flag} {file!r}: expected a file name ending in {suffix} (written into --out)")
    summary = out / f"{name}_summary.json"
    if force:
        return
    if summary.exists():
        try:
            previous = json.loads(summary.read_text())["scenario"]
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise ScenarioError(f"{summary}: unreadable results summary ({e}); use --force to overwrite") from e
        current = jsonable(scenario)
        changed = sorted(k for k in set(previous) | set(current) if previous.get(k) != current.get(k))
        if changed:
            shown = ", ".join(f"{k}: {previous.get(k)!r} -> {current.get(k)!r}" for k in changed[:3])
            more = f" and {len(changed) - 3} more" if len(changed) > 3 else ""
            raise ScenarioError(f"{out} holds results of a different scenario named {name!r} ({shown}{more}); "
                                f"use another --out, or --force to overwrite them")
    elif (out / f"{name}_signals.csv").exists():
        raise ScenarioError(f"{out / (name + '_signals.csv')} exists without its summary (another tool's run?); "
                            f"use another --out, or --force to overwrite it")

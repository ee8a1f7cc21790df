# SPDX-License-Identifier: BSD-3-Clause
"""Output files: paths checked before work starts, written whole or not at all, standard JSON."""
from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any, Iterator

def _umask() -> int:
    """The process's umask, read without changing it (Linux's /proc; elsewhere set and restored,
    the only portable way, at the first write rather than at import)."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def output_file(name: str, path: Any) -> Path:
    """`path` as a file to write, checked before any work: a non-empty path (str or os.PathLike)
    whose folder exists and is writable, and which is not a folder or a special file (a device,
    a pipe); an existing regular file is replaced whole.  ValueError naming `name` otherwise."""
    if isinstance(path, bytes) or not isinstance(path, (str, os.PathLike)):
        raise ValueError(f"{name} = {path!r}: expected a file path (str or path)")
    text = os.fspath(path)
    if not isinstance(text, str) or not text.strip():
        raise ValueError(f"{name} = {path!r}: expected a file path, got an empty one")
    if "\0" in text:
        raise ValueError(f"{name} = {path!r}: a path cannot hold a NUL character")
    p = Path(text)
    if p.is_dir():
        raise ValueError(f"{name} = {text!r}: is a directory, expected a file path")
    if p.exists() and not p.is_file():
        raise ValueError(f"{name} = {text!r}: exists and is not a regular file (a device, pipe or socket)")
    folder = p.parent if str(p.parent) else Path(".")
    if not folder.is_dir():
        raise ValueError(f"{name} = {text!r}: its directory {str(folder)!r} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ValueError(f"{name} = {text!r}: its directory {str(folder)!r} is not writable")
    return p


def output_folder(name: str, path: Any) -> Path:
    """`path` as a folder to write into (created with its parents), checked before any work: a
    non-empty path that is not an existing file, inside a writable folder.  ValueError naming
    `name` otherwise."""
    if isinstance(path, bytes) or not isinstance(path, (str, os.PathLike)):
        raise ValueError(f"{name} = {path!r}: expected a folder path (str or path)")
    text = os.fspath(path)
    if not isinstance(text, str) or not text.strip():
        raise ValueError(f"{name} = {path!r}: expected a folder path, got an empty one")
    if "\0" in text:
        raise ValueError(f"{name} = {path!r}: a path cannot hold a NUL character")
    p = Path(text)
    if p.exists() and not p.is_dir():
        raise ValueError(f"{name} = {text!r}: exists and is not a directory")
    existing = p
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise ValueError(f"{name} = {text!r}: {str(existing)!r} is not a directory")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ValueError(f"{name} = {text!r}: {str(existing)!r} is not writable")
    return p


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary path next to `path` (same suffix, so writers that infer the format from it
    still do); renamed onto `path` when the block ends without an exception, removed otherwise.
    A reader never sees a partial file, and a failed write leaves the previous one in place."""
    path = output_file("path", path)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{path.suffix}", dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    # mkstemp creates 0600 files; the renamed result gets what open() would have given it.
    tmp.chmod(0o666 & ~_umask())
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def jsonable(value: Any) -> Any:
    """`value` with its non-finite floats as JSON can carry them: NaN as null, +-inf as the
    strings "inf" / "-inf" (which load_scenario reads back as numbers)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    return value


def to_json(value: Any) -> str:
    """Standard JSON (RFC 8259: no NaN or Infinity tokens)."""
    return json.dumps(jsonable(value), indent=2, allow_nan=False)


def write_text(path: str | Path, text: str) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)

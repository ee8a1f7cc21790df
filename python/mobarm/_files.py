# SPDX-License-Identifier: BSD-3-Clause
"""Output files: written whole or not at all, standard JSON."""
from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any, Iterator

# mkstemp creates 0600 files; the renamed result gets what open() would have given it.
_UMASK = os.umask(0)
os.umask(_UMASK)


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary path next to `path` (same suffix, so writers that infer the format from it
    still do); renamed onto `path` when the block ends without an exception, removed otherwise.
    A reader never sees a partial file, and a failed write leaves the previous one in place."""
    path = Path(path)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{path.suffix}", dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    tmp.chmod(0o666 & ~_UMASK)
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

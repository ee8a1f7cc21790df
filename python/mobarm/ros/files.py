# SPDX-License-Identifier: BSD-3-Clause
"""The files a run becomes: an MCAP file (written whole, or streamed while the run goes on) and a ROS 2 bag."""
from __future__ import annotations

from pathlib import Path
from typing import Any

from .._files import atomic_path, output_file
from .topics import TOPICS, _dependencies, _qos
from .log import McapLog
from . import records
from .records import _Records
from .writer import _RunWriter, _write


def write_mcap(result: Any, path: str | Path) -> Path:
    """Writes `result` (a mobarm.Result) as an MCAP file of ROS 2 messages (see the module's
    header), whole or not at all; returns the path."""
    _write(result, path)
    return output_file("path", path)


def stream_mcap(scenario: Any, path: str | Path, *, duration_s: float | None = None, decimation: int = 1,
                progress: Any = None, cancel: Any = None) -> Path:
    """Runs `scenario` (a preset, a file or a dict) and writes it as write_mcap() does while it
    runs, CHUNK_RECORDS records at a time: memory bounded whatever the length (a 10^7-tick run at
    every tick peaks below 300 MB, bench_python), the file whole or not at all.  `progress(text)`
    hears of each chunk; Ctrl-C (KeyboardInterrupt) or setting `cancel` (mobarm.Cancelled) stops
    it within about 10 ms of simulation, leaving nothing.  Returns the path."""
    import time as _time

    from .. import _core
    from .._checks import ticks, whole
    from ..scenario import load_scenario

    path = output_file("path", path)
    _dependencies()
    sc = _core.validate_scenario(scenario) if isinstance(scenario, dict) else load_scenario(scenario)
    dt = sc["dt"]
    decimation = whole("decimation", decimation, 1, 2**62)
    total = ticks("duration_s", sc["duration_s"] if duration_s is None else duration_s, dt, max_ticks=2**62)
    robot = _core.MobileManipulator(sc)
    # Whole multiples of the decimation: the chunks' records are the whole run's.
    chunk = records.CHUNK_RECORDS  # read at the call: a test sets it smaller
    chunk_ticks = max(1, chunk // decimation) * decimation if decimation <= chunk else decimation
    start = _time.perf_counter()
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        log = McapLog(f, TOPICS)
        writer = _RunWriter(sc, log)
        done = 0
        while done < total:
            n = min(chunk_ticks, total - done)
            if cancel is not None and cancel.is_set():  # between chunks too: a chunk may be shorter than a check
                raise _core.Cancelled(f"stream_mcap: cancelled after {done} of {total} ticks")
            before = robot.tick
            part = robot.run(duration_s=n * dt, decimation=decimation, cancel=cancel)
            if robot.tick - before != n:  # the core's rounding of n * dt is n: a guard, not a path
                raise RuntimeError(f"stream_mcap: ran {robot.tick - before} ticks for {n}")
            writer.records(_Records.of(part))
            del part
            done += n
            if progress is not None:
                rate = done / max(_time.perf_counter() - start, 1e-9)
                progress(f"{done:,} of {total:,} ticks ({100 * done / total:.1f} %), {rate:,.0f} ticks/s, "
                         f"{sum(log.counts.values()):,} messages")
        log.finish()
    return path


def write_rosbag2(result: Any, folder: str | Path) -> Path:
    """Writes `result` as a rosbag2 folder: the MCAP file (`<folder name>_0.mcap`) and the
    `metadata.yaml` that ``ros2 bag info`` and rosbags read (format version 5: topics with their
    types, QoS and message counts, the file's time span).  The folder must not exist yet; it
    appears whole or not at all.  Returns the folder."""
    import os
    import shutil
    import tempfile

    from .._files import output_folder

    folder = output_folder("folder", folder)  # a folder path, inside a writable folder: checked first
    if folder.exists():
        raise ValueError(f"folder = {str(folder)!r}: exists (a rosbag2 folder is written new)")
    folder.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", dir=folder.parent))
    try:
        name = f"{folder.name}_0.mcap"
        counts, span = _write(result, staging / name)
        start, end = span
        topics = "".join(
            f"    - topic_metadata:\n        name: {topic}\n        type: {kind}\n"
            f"        serialization_format: cdr\n        offered_qos_profiles: \"{_qos(topic)}\"\n"
            f"      message_count: {counts[topic]}\n" for topic, kind in TOPICS.items())
        total = sum(counts.values())
        (staging / "metadata.yaml").write_text(
            "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n"
            f"  duration:\n    nanoseconds: {end - start}\n  starting_time:\n    nanoseconds_since_epoch: {start}\n"
            f"  message_count: {total}\n  topics_with_message_count:\n{topics}"
            "  compression_format: \"\"\n  compression_mode: \"\"\n"
            f"  relative_file_paths:\n    - {name}\n  files:\n    - path: {name}\n      starting_time:\n"
            f"        nanoseconds_since_epoch: {start}\n      duration:\n        nanoseconds: {end - start}\n"
            f"      message_count: {total}\n", encoding="utf-8")
        os.replace(staging, folder)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return folder

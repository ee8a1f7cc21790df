# SPDX-License-Identifier: BSD-3-Clause
"""The controller elsewhere: the plant here, its controller on a board, the emulated Cortex-M4F or
another process, one sensor and one actuator frame every tick over a serial line (the protocol of
``include/mobarm/hil/protocol.hpp``; docs/guide/hil.md).

``run(scenario, port)`` steps the scenario's plant, pushes and sensors in C++ and exchanges the
frames over `port`: a device path opened with pyserial (a board's USB serial port, a
pseudo-terminal such as QEMU's ``-serial pty``), ``unix:PATH`` or ``tcp:HOST:PORT`` (a socket:
QEMU's ``-serial unix:PATH,server``), an open file descriptor, file object or socket (anything
with ``fileno()``), or ``"loopback"`` (the float controller in this process, through the same frames:
the split loop without the line, what a board's run is compared with).

- ``mode="lockstep"``: the plant waits for each tick's answer (deterministic); an unanswered
  frame is sent again after `retry_s`.
- ``mode="wall_clock"``: the plant is paced to the wall clock at its tick; late answers are
  counted, a tick without one holds the last command.

A controller silent for `timeout_s` brings the safe state (no wheel voltage, the servos held where
they are, ``FAULT_CONTROLLER_SILENT`` in the records), kept to the end of the run.  A line that
fails ends the run with what was recorded.  A controller of another protocol version or tick is
refused (``LinkError``, naming both)."""
from __future__ import annotations

import operator
import os
import socket
from typing import Any

from . import _core
from .result import Result

#: The protocol's version (C++ ``hil::kProtocolVersion``); a controller of another is refused.
PROTOCOL_VERSION = _core.HIL_PROTOCOL_VERSION
#: How the plant keeps time with the controller: "lockstep" or "wall_clock".
MODES = _core.HIL_MODES
#: The longest frame on the line [bytes] (COBS, CRC and delimiter included).
MAX_FRAME_BYTES = _core.HIL_MAX_FRAME_BYTES
#: The receiving end of one direction of the link (C++ ``hil::FrameReader``).
FrameReader = _core.HilFrameReader

__all__ = ["MAX_FRAME_BYTES", "MODES", "PROTOCOL_VERSION", "FrameReader", "LinkError", "link_text", "open_port", "run"]


class LinkError(RuntimeError):
    """The controller over the link was refused: another protocol version or tick, or no answer
    to the hello."""


def open_port(port: str | os.PathLike[str], baudrate: int = 1_000_000) -> Any:
    """`port` opened: ``unix:PATH`` or ``tcp:HOST:PORT`` as a connected socket (QEMU's
    ``-serial unix:PATH,server``), anything else as a serial device with pyserial, 8N1 without
    flow control at `baudrate` (a pseudo-terminal ignores the rate), exclusive where the
    platform allows it."""
    baudrate = _baudrate(baudrate)
    if not isinstance(port, (str, os.PathLike)) or not os.fspath(port):
        raise _core.ParameterError(f"port = {port!r}: expected a device path, unix:PATH, tcp:HOST:PORT, 'loopback' "
                                   f"or an object with fileno()")
    name = os.fspath(port)
    if name.startswith(("unix:", "tcp:")):
        return _connect(name)
    try:
        import serial
    except ImportError as e:  # pragma: no cover - the hil extra
        raise ImportError("mobarm.hil needs pyserial for a serial port: pip install 'mobarm[hil]'") from e
    try:
        return serial.Serial(os.fspath(port), baudrate=baudrate, timeout=0, exclusive=True)
    except serial.SerialException as e:
        raise OSError(f"port = {os.fspath(port)!r}: {e}") from None


def _baudrate(value: Any) -> int:
    """A serial rate: a whole number of bits per second in [50, 1e8] (numpy integers too)."""
    try:
        rate = None if isinstance(value, bool) else operator.index(value)
    except TypeError:
        rate = None
    if rate is None or not 50 <= rate <= 100_000_000:
        raise _core.ParameterError(f"baudrate = {value!r}: expected a whole number of bits per second in [50, 1e8]")
    return rate


def _connect(name: str) -> socket.socket:
    kind, _, where = name.partition(":")
    try:
        if kind == "unix":
            s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            s.connect(where)
        else:
            host, _, number = where.rpartition(":")
            if not host or not number.isdigit() or not 0 < int(number) < 65536:
                raise _core.ParameterError(f"port = {name!r}: expected tcp:HOST:PORT with PORT in [1, 65535]")
            s = socket.create_connection((host, int(number)), timeout=5.0)
            s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            s.settimeout(None)
    except OSError as e:
        raise OSError(f"port = {name!r}: {e}") from None
    return s


def run(scenario: str | dict[str, Any] = "paper", port: Any = "loopback", mode: str = "lockstep",
        duration_s: float | None = None, decimation: int = 1, timeout_s: float | None = None,
        retry_s: float = 0.02, handshake_s: float = 5.0, baudrate: int = 1_000_000, priority: int = 0,
        lock_memory: bool = False, cpu: int | None = None, max_record_bytes: float = _core.DEFAULT_MAX_RECORD_BYTES,
        cancel: Any = None, progress: Any = None) -> Result:
    """Runs `scenario`'s plant against the controller behind `port` (see the module's text) for
    `duration_s` (default the scenario's), recording every `decimation`-th tick.  `timeout_s`
    defaults to 2 s in lockstep (the line's time is not the robot's: a dead controller, not a
    slow one) and 0.1 s on the wall clock; `priority`, `lock_memory` and `cpu` pace a wall-clock
    run as ``run_realtime`` does.  The link's statistics are the result's ``link`` (frames sent,
    sent again, received by kind, late, held, the safe-stop tick, frames per second; a wall-clock run's pacer
    statistics are the result's ``realtime``); Ctrl-C or `cancel` returns the run so far with ``link["interrupted"]`` True.
    `progress(ticks)` hears every simulated second."""
    baudrate = _baudrate(baudrate)
    if mode not in MODES:
        raise _core.ParameterError(f"mode = {mode!r}: expected one of {', '.join(repr(m) for m in MODES)}")
    opened = None
    if isinstance(port, str) and port == "loopback":
        line: Any = "loopback"
    elif isinstance(port, int) and not isinstance(port, bool):
        line = port
    elif hasattr(port, "fileno"):
        line = port.fileno()
    else:
        opened = open_port(port, baudrate)
        line = opened.fileno()
    try:
        core, stats = _core.hil_run(scenario, line, mode=mode, duration_s=duration_s, decimation=decimation,
                                    timeout_s=timeout_s, retry_s=retry_s, handshake_s=handshake_s, priority=priority,
                                    lock_memory=lock_memory, cpu=cpu, max_record_bytes=max_record_bytes,
                                    cancel=cancel, progress=progress)
    finally:
        if opened is not None:
            opened.close()
    if stats["end"] == "refused":
        raise LinkError(stats["message"])
    if stats["end"] == "port_lost" and stats["ticks"] == 0:  # nothing ran: nothing to keep
        raise OSError(f"port = {port!r}: {stats['message']}")
    return Result(core, stats.pop("pacing"), stats)


def link_text(stats: dict[str, Any]) -> str:
    """A run's link statistics as lines of text (the CLI's)."""
    r = stats["received"]
    bad = {k: r[k] for k in ("corrupted", "truncated", "oversized", "malformed", "duplicated", "missing") if r[k]}
    lines = [f"  link ({stats['mode']}): {stats['ticks']} ticks in {stats['wall_s']:.3f} s wall, "
             f"{stats['frames_per_s']:.0f} frames/s; {stats['sent']} frames sent ({stats['resent']} again), "
             f"{r['accepted']} received" + (" (interrupted)" if stats["interrupted"] else ""),
             "  dropped by kind: " + (", ".join(f"{k} {v}" for k, v in bad.items()) or "none")]
    if stats["mode"] == "wall_clock":
        lines.append(f"  late answers {stats['late']}, ticks holding the last command {stats['held']}")
    if stats["safe_stop_tick"] >= 0:
        lines.append(f"  the controller fell silent: safe state from tick {stats['safe_stop_tick']} "
                     f"(timeout {stats['timeout_s']:g} s)")
    if stats["end"] == "port_lost":
        lines.append(f"  {stats['message']}: the run ended there, its records kept")
    return "\n".join(lines)

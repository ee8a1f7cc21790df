# SPDX-License-Identifier: BSD-3-Clause
"""The controller on the emulated Cortex-M4F, the plant on the host: examples/firmware_hil.cpp
under QEMU (mps2-an386) answering mobarm.hil.run in lockstep, over QEMU's standard streams
(semihosting: frames in bulk) or over the board's UART0 (QEMU's character device: a byte at a
time), compared with the same split loop inside this process ("loopback").  Prints the table of
docs/guide/hil.md.

    make firmware && .venv/bin/python examples/hil_emulated.py           the 10 s drive
    .venv/bin/python examples/hil_emulated.py --paper                     the paper's 120 s (minutes)
"""
from __future__ import annotations

import argparse
import os
import shutil
import socket
import subprocess
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

import numpy as np

import mobarm
import mobarm.hil

ROOT = Path(__file__).resolve().parents[1]
FIRMWARE = ROOT / "build" / "cortex-m4f" / "firmware_hil.elf"
#: The board's `--short-drive` scenario (examples/hil_board.hpp): a drive through every mode in 10 s.
SHORT_DRIVE = {"waypoints": [[0.0, 0.0], [0.3, 0.1]], "duration_s": 10.0, "pushes": []}
TRANSPORTS = ("stdio", "uart")


def scenario(short_drive: bool = True) -> mobarm.Scenario:
    return mobarm.load_scenario("paper", **(SHORT_DRIVE if short_drive else {}))


def qemu_command(transport: str, short_drive: bool, chardev_path: str | None = None) -> list[str]:
    args = ["firmware_hil"] + (["--stdio"] if transport == "stdio" else []) + (["--short-drive"] if short_drive else [])
    config = "enable=on,target=native," + ",".join(f"arg={a}" for a in args)
    serial = (["-serial", "none"] if transport == "stdio" else
              ["-chardev", f"socket,id=link,path={chardev_path},server=on,wait=on", "-serial", "chardev:link"])
    return ["qemu-system-arm", "-M", "mps2-an386", "-cpu", "cortex-m4", "-nographic", "-monitor", "none", *serial,
            "-semihosting-config", config, "-kernel", str(FIRMWARE)]


@contextmanager
def emulated_board(transport: str = "stdio", short_drive: bool = True) -> Iterator[socket.socket]:
    """QEMU running the board; yields the connected end of its link (a socket) and stops QEMU
    after.  `transport` "stdio" gives QEMU one end of a socket pair as its standard input and
    output; "uart" connects to the UART0 chardev QEMU serves on a Unix socket."""
    if transport not in TRANSPORTS:
        raise ValueError(f"transport = {transport!r}: expected one of {TRANSPORTS}")
    if not FIRMWARE.exists():
        raise FileNotFoundError(f"{FIRMWARE}: build it first (make firmware)")
    if shutil.which("qemu-system-arm") is None:
        raise FileNotFoundError("qemu-system-arm is not installed (Debian qemu-system-arm; make test installs it)")
    with tempfile.TemporaryDirectory(prefix="mobarm-hil-") as tmp:
        path = os.path.join(tmp, "uart0.sock")
        if transport == "stdio":
            ours, theirs = socket.socketpair()
            qemu = subprocess.Popen(qemu_command(transport, short_drive), stdin=theirs, stdout=theirs,
                                    stderr=subprocess.PIPE)
            theirs.close()
        else:
            qemu = subprocess.Popen(qemu_command(transport, short_drive, path), stdin=subprocess.DEVNULL,
                                    stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
            ours = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            deadline = time.monotonic() + 10.0
            while True:  # QEMU creates the socket, then waits for us before the board starts
                try:
                    ours.connect(path)
                    break
                except (FileNotFoundError, ConnectionRefusedError):
                    if qemu.poll() is not None or time.monotonic() > deadline:
                        raise RuntimeError(f"QEMU did not serve {path}: {qemu.stderr.read().decode()[-2000:]}")
                    time.sleep(0.02)
        try:
            yield ours
        finally:
            ours.close()
            qemu.kill()
            qemu.wait()
            qemu.stderr.close()


def run_emulated(transport: str = "stdio", short_drive: bool = True, **options: Any) -> mobarm.Result:
    """mobarm.hil.run of the board's scenario against the emulated board."""
    with emulated_board(transport, short_drive) as port:
        return mobarm.hil.run(scenario(short_drive), port, **options)


def mode_switches(result: mobarm.Result) -> dict[str, int]:
    """The first recorded tick of each mode after driving (-1: never)."""
    out = {}
    for name in ("braking", "arm", "done"):
        hits = np.flatnonzero(result.mode == getattr(mobarm.Mode, name).value)
        out[name] = int(hits[0]) if hits.size else -1
    return out


def report(short_drive: bool = True, uart_window_s: float = 0.3) -> list[str]:
    """The docs' table: the board over each transport against the loopback split loop."""
    loop = mobarm.hil.run(scenario(short_drive))
    lines = ["| run | ticks | wall [s] | frames/s | mode switches (braking, arm, done) | max pose difference to loopback [m] |",
             "|---|---|---|---|---|---|"]

    def row(name: str, r: mobarm.Result, reference: mobarm.Result) -> str:
        n = len(r)
        d = np.max(np.hypot(*(r.pose[:, :2] - reference.pose[:n, :2]).T))
        s = mode_switches(r)
        return (f"| {name} | {r.link['ticks']} | {r.link['wall_s']:.2f} | {r.link['frames_per_s']:,.0f} | "
                f"{s['braking']}, {s['arm']}, {s['done']} | {d:.1e} |")

    lines.append(row("loopback (this process, x86-64 float)", loop, loop))
    board = run_emulated("stdio", short_drive)
    lines.append(row("emulated M4F, semihosted stdio", board, loop))
    uart = run_emulated("uart", short_drive, duration_s=uart_window_s)
    lines.append(row(f"emulated M4F, UART0 chardev (first {uart_window_s:g} s)", uart, loop))
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--paper", action="store_true", help="the paper scenario's 120 s over semihosted stdio")
    args = parser.parse_args()
    if args.paper:
        r = run_emulated("stdio", short_drive=False, progress=lambda k: print(f"  {k / 1e4:.0f} s", flush=True)
                         if k % 100_000 == 0 else None)
        print(mobarm.hil.link_text(r.link))
        print(r.summary_text, end="")
        return
    print("\n".join(report()))


if __name__ == "__main__":
    main()

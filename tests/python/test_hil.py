# SPDX-License-Identifier: BSD-3-Clause
"""The controller over the link (mobarm.hil): the host board program over a pseudo-terminal and the
emulated Cortex-M4F over QEMU against the split loop in this process; the receiver on a faulty
pseudo-terminal; a silent board, a board that disappears, one of another version; the arguments."""
import importlib.util
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import mobarm
import mobarm.hil as hil

ROOT = Path(__file__).resolve().parents[2]
BOARD = ROOT / "build" / "release" / "examples" / "hil_controller"
_spec = importlib.util.spec_from_file_location("hil_emulated", ROOT / "examples" / "hil_emulated.py")
emulated = importlib.util.module_from_spec(_spec)
sys.modules["hil_emulated"] = emulated
_spec.loader.exec_module(emulated)


def short(**changes):
    return mobarm.load_scenario("paper", **{**emulated.SHORT_DRIVE, **changes})


@pytest.fixture(scope="module")
def loopback():
    return hil.run(short())


class HostBoard:
    """examples/hil_controller.cpp on the slave of a fresh pseudo-terminal; the master is ours."""

    def __init__(self, short_drive=True):
        if not BOARD.exists():
            pytest.fail(f"{BOARD}: build it first (make build)")
        # The slave stays open here too until close(): a pseudo-terminal whose slave no process holds
        # reads as a hang-up, and the board may not have opened it yet when the run starts.
        self.master, self.slave = os.openpty()
        args = [str(BOARD)] + (["--short-drive"] if short_drive else []) + [os.ttyname(self.slave)]
        self.process = subprocess.Popen(args, stderr=subprocess.PIPE, text=True)

    def close(self):
        if self.master is not None:
            os.close(self.master)
            os.close(self.slave)
            self.master = None
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        with self.process.stderr:
            return self.process.stderr.read()


def same_records(a, b, n=None):
    n = len(a) if n is None else n
    return all(np.array_equal(getattr(a, s)[:n], getattr(b, s)[:n], equal_nan=True) for s in mobarm.Result.SIGNALS)


def test_loopback_is_the_whole_robot_within_a_tick_and_a_micrometre(loopback):
    whole = mobarm.run(short())
    assert len(loopback) == len(whole) == 100_000
    assert emulated.mode_switches(loopback) == emulated.mode_switches(whole)
    assert np.max(np.hypot(*(loopback.pose[:, :2] - whole.pose[:, :2]).T)) < 1e-6
    assert loopback.summary["final_mode"] == "done"
    link = loopback.link
    assert link["end"] == "completed" and link["ticks"] == 100_000
    assert link["received"]["accepted"] == 100_001 and link["resent"] == 0
    # What only the controller knows is not on the link: NaN, never a made-up value.
    assert np.isnan(loopback.wheel_reference).all() and np.isnan(loopback.joint_reference).all()


def test_host_board_over_a_pseudo_terminal_is_the_loopback_bit_for_bit(loopback):
    board = HostBoard()
    try:
        r = hil.run(short(), board.master)
    finally:
        text = board.close()
    assert r.link["end"] == "completed"
    assert same_records(r, loopback)
    assert "100000 steps" in text and "corrupted 0" in text


def test_emulated_m4f_lockstep_is_deterministic_and_the_host_split_run_within_a_tick(loopback):
    first = emulated.run_emulated("stdio")
    second = emulated.run_emulated("stdio")
    assert same_records(first, second)  # two runs, the same records bit for bit
    assert first.link["end"] == "completed" and len(first) == 100_000
    assert not any(v for k, v in first.link["received"].items() if k != "accepted")  # nothing lost or refused
    a, b = emulated.mode_switches(first), emulated.mode_switches(loopback)
    assert all(v > 0 for v in b.values())
    assert all(abs(a[k] - b[k]) <= 1 for k in b), (a, b)
    assert np.max(np.hypot(*(first.pose[:, :2] - loopback.pose[:, :2]).T)) <= 1e-5
    # Not bit-identical to x86-64: the M4F contracts a * b + c into VFMA and newlib's sinf differs.
    assert not same_records(first, loopback)


def test_emulated_uart_gives_the_records_of_the_fast_link():
    """The transport carries bytes; in lockstep what it carries them with changes nothing."""
    uart = emulated.run_emulated("uart", duration_s=0.2)
    stdio = emulated.run_emulated("stdio", duration_s=0.2)
    assert len(uart) == len(stdio) == 2000
    assert same_records(uart, stdio)
    assert uart.link["frames_per_s"] < stdio.link["frames_per_s"]


def inject(frames, rng):
    """1 % each: a bit flipped (anywhere, the delimiter included), dropped, sent twice, cut short."""
    line = bytearray()
    for f in frames:
        fault = rng.integers(100)
        if fault == 1:
            continue
        b = bytearray(f)
        if fault == 0:
            bit = int(rng.integers(8 * len(b)))
            b[bit // 8] ^= 1 << (bit % 8)
        elif fault == 2:
            line += b
        elif fault == 3:
            keep = int(rng.integers(1, len(b) - 1))
            b = b[:keep] + b[-1:]
        line += b
    return bytes(line)


def expected_from_model(line, frames):
    """Split the faulted stream at its zeros: a chunk equal to a frame as sent is that frame (new, or
    a duplicate), any other chunk must be dropped."""
    number = {f: i + 1 for i, f in enumerate(frames)}
    taken, duplicates, bad, last = [], 0, 0, 0
    for chunk in line.split(b"\0")[:-1]:
        if not chunk:
            continue
        n = number.get(chunk + b"\0")
        if n is None:
            bad += 1
        elif n <= last:
            duplicates += 1
        else:
            taken.append(n)
            last = n
    return taken, duplicates, bad


def test_receiver_on_a_faulty_pseudo_terminal_takes_exactly_the_good_frames():
    rng = np.random.default_rng(36)
    frames = [mobarm._core.hil_encode_sensor(n, n, np.arange(14) * 0.5 + n) for n in range(1, 100_001)]
    line = inject(frames, rng)
    taken, duplicates, bad = expected_from_model(line, frames)
    master, slave = os.openpty()
    mobarm._core  # the terminal in raw mode, as the link uses it
    import termios
    import tty
    tty.setraw(slave, termios.TCSANOW)
    reader = hil.FrameReader()
    got = []

    def read():
        while True:
            data = os.read(slave, 65536)
            got.extend(reader.feed(data))
            if len(got) == len(taken) and reader.counters["duplicated"] == duplicates:
                return

    thread = threading.Thread(target=read, daemon=True)
    thread.start()
    for i in range(0, len(line), 4096):
        os.write(master, line[i:i + 4096])
    os.write(master, b"\0")
    thread.join(timeout=120)
    os.close(master)
    os.close(slave)
    c = reader.counters
    assert [f["sequence"] for f in got] == taken
    # None applied that was not sent so: each frame taken carries what its number was sent with.
    for f in got[::97]:
        n = f["sequence"]
        assert f["tick"] == n and f["measurements"]["pose"][3] == pytest.approx(11 * 0.5 + n, rel=1e-6)  # component 11
    assert c["accepted"] == len(taken)
    assert c["corrupted"] + c["truncated"] + c["oversized"] + c["malformed"] == bad
    assert c["duplicated"] == duplicates
    assert c["missing"] == taken[-1] - taken[0] + 1 - len(taken)
    assert min(c["corrupted"], c["truncated"], c["duplicated"]) > 500 and c["missing"] > 2000


def test_a_silent_board_brings_the_safe_state_and_a_lost_port_ends_the_run():
    board = HostBoard()
    timer = threading.Timer(1.0, lambda: os.kill(board.process.pid, signal.SIGSTOP))
    timer.start()
    try:
        r = hil.run(short(duration_s=10.0), board.master, timeout_s=0.2)
    finally:
        timer.cancel()
        os.kill(board.process.pid, signal.SIGCONT)
        board.close()
    k = r.link["safe_stop_tick"]
    assert r.link["end"] == "completed" and 0 < k < 100_000
    assert (r.faults[k:] & mobarm.FAULT_CONTROLLER_SILENT).all() and not (r.faults[:k] & mobarm.FAULT_CONTROLLER_SILENT).any()
    assert (r.wheel_voltage[k:] == 0).all()
    assert (r.servo_command[k:] == r.servo_command[k]).all()
    # Killed: the port goes (its last holder closes it), the run ends there with what it recorded.
    board = HostBoard()
    os.close(board.slave)
    board.slave = os.open(os.devnull, os.O_RDONLY)  # keeps close() simple
    time.sleep(0.3)  # the board opens the terminal
    threading.Timer(1.0, board.process.kill).start()
    try:
        r = hil.run(short(), board.master)
    finally:
        board.close()
    assert r.link["end"] == "port_lost"
    assert 0 < len(r) == r.link["ticks"] < 100_000
    assert np.isfinite(r.pose).all()


def test_another_protocol_version_is_refused_naming_both():
    ours, theirs = socket.socketpair()

    def peer():
        reader = hil.FrameReader()
        while True:
            data = theirs.recv(4096)
            if not data:
                return
            if any(f["type"] == "hello" for f in reader.feed(data)):
                theirs.sendall(mobarm._core.hil_encode_hello(version=hil.PROTOCOL_VERSION + 1))

    thread = threading.Thread(target=peer, daemon=True)
    thread.start()
    with pytest.raises(hil.LinkError, match=rf"simulator speaks {hil.PROTOCOL_VERSION}, the controller "
                                            rf"{hil.PROTOCOL_VERSION + 1}"):
        hil.run(short(), ours, handshake_s=2.0)
    ours.close()
    thread.join(timeout=10)
    theirs.close()
    silent_ours, silent = socket.socketpair()
    with silent_ours, silent, pytest.raises(hil.LinkError, match="no controller answered the hello within 0.2"):
        hil.run(short(), silent_ours, handshake_s=0.2)


def test_wall_clock_mode_paces_and_with_a_prompt_controller_equals_lockstep(loopback):
    r = hil.run(short(duration_s=0.3), mode="wall_clock")
    assert r.link["mode"] == "wall_clock" and r.realtime["periods"] == 3000
    assert r.link["wall_s"] >= 0.3 * 0.99
    assert r.link["late"] + r.link["held"] <= 3000
    # The in-process controller answers at once, so no tick holds an old command.
    assert r.link["held"] == 0 and same_records(r, loopback, 3000)


@pytest.mark.parametrize("kwargs, message", [
    ({"mode": "fast"}, "mode"),
    ({"timeout_s": float("nan")}, "timeout_s"),
    ({"timeout_s": -1.0}, "timeout_s"),
    ({"timeout_s": 0.0}, "timeout_s"),
    ({"timeout_s": float("inf")}, "timeout_s"),
    ({"timeout_s": 1e308}, "timeout_s"),
    ({"timeout_s": "1"}, "timeout_s"),
    ({"retry_s": 0.0}, "retry_s"),
    ({"retry_s": 5e-324}, "retry_s"),
    ({"timeout_s": 5e-324}, "timeout_s"),
    ({"handshake_s": -0.0}, "handshake_s"),
    ({"baudrate": 0}, "baudrate"),
    ({"handshake_s": True}, "handshake_s"),
    ({"duration_s": 1e6}, "duration_s"),  # 1e10 ticks: past the frames' 32-bit tick
    ({"duration_s": float("nan")}, "duration_s"),
    ({"decimation": 0}, "decimation"),
    ({"decimation": 2**70}, "decimation"),
    ({"priority": 100}, "priority"),
    ({"cpu": -1}, "cpu"),
    ({"progress": 3}, "progress"),
    ({"cancel": 3}, "cancel"),
])
def test_hostile_arguments_are_refused_naming_them(kwargs, message):
    with pytest.raises((mobarm.ParameterError, ValueError, TypeError), match=message):
        hil.run(short(), "loopback", **kwargs)


@pytest.mark.parametrize("port, message", [
    (3.5, "port"), (None, "port"), ("", "port"), (True, "port"), (-1, "line"), (2**40, "line"),
    ("tcp:localhost:99999", "PORT"), ("tcp:nohost", "PORT"),
])
def test_hostile_ports_are_refused_naming_them(port, message):
    with pytest.raises((mobarm.ParameterError, ValueError, TypeError, OSError), match=message):
        hil.run(short(), port)


def test_a_port_that_fails_before_the_first_tick_is_an_os_error():
    r, w = os.pipe()
    os.close(r)  # writing to a pipe nobody reads fails at once
    with pytest.raises(OSError, match="the line failed"):
        hil.run(short(), w)
    os.close(w)


def test_numpy_scalars_are_numbers():
    r = hil.run(short(duration_s=np.float64(0.01)), "loopback", timeout_s=np.float32(1.0), decimation=np.int64(2),
                retry_s=np.float64(0.01))
    assert len(r) == 50


def test_ctrl_c_returns_the_run_so_far():
    def interrupt(ticks):
        if ticks >= 20_000:
            os.kill(os.getpid(), signal.SIGINT)

    r = hil.run(short(), "loopback", progress=interrupt)
    assert r.link["interrupted"] and 20_000 <= len(r) < 100_000


def test_cli_writes_a_run_over_the_link(tmp_path):
    """`mobarm hil --port` on one end of a pseudo-terminal pair (socat links two), the host board on
    the other: the command a user types for a board on /dev/ttyACM0."""
    a, b = tmp_path / "sim.pty", tmp_path / "board.pty"
    relay = subprocess.Popen(["socat", f"pty,raw,echo=0,link={a}", f"pty,raw,echo=0,link={b}"],
                             stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 10
        while not (a.exists() and b.exists()) and time.monotonic() < deadline:
            time.sleep(0.02)
        board = subprocess.Popen([str(BOARD), "--short-drive", str(b)], stderr=subprocess.PIPE, text=True)
        done = subprocess.run([sys.executable, "-m", "mobarm", "hil", "paper", "--set", "waypoints=[[0,0],[0.3,0.1]]",
                               "--set", "duration_s=10", "--set", "pushes=[]", "--port", str(a), "--out",
                               str(tmp_path / "out")], capture_output=True, text=True, timeout=300)
    finally:
        relay.terminate()
        relay.wait()
    board.wait(timeout=10)
    board.stderr.close()
    assert done.returncode == 0, done.stderr
    assert "link (lockstep): 100000 ticks" in done.stdout
    assert (tmp_path / "out" / "paper_signals.csv").exists() and (tmp_path / "out" / "paper_link.json").exists()
    bad = subprocess.run([sys.executable, "-m", "mobarm", "hil", "paper", "--port", str(tmp_path / "none"),
                          "--out", str(tmp_path / "x")], capture_output=True, text=True, timeout=60)
    assert bad.returncode != 0 and "none" in bad.stderr

# SPDX-License-Identifier: BSD-3-Clause
"""A careless or hostile user: interruption, threads, arguments of every kind, files on a full disk."""
import json
import resource
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import mobarm
from conftest import interruptible

# --------------------------------------------------------------------------------------------
# Ctrl-C: the child measures the time from SIGINT to KeyboardInterrupt itself (no interpreter
# start-up or import in the figure), and the work left would take far longer than the bound.

_SIGINT_CHILD = """
import os, signal, sys, threading, time
import mobarm
sent = []
def fire():
    sent.append(time.monotonic())
    os.kill(os.getpid(), signal.SIGINT)
threading.Timer({delay}, fire).start()
try:
    {call}
except KeyboardInterrupt:
    print("stopped_after", time.monotonic() - sent[0])
    sys.exit(0)
print("finished without interruption")
sys.exit(3)
"""


@pytest.mark.parametrize("label, call, delay", [
    ("run", "mobarm.run('paper', duration_s=1e5, decimation=100000)", 0.5),
    ("verify", "mobarm.verify('paper')", 2.0),  # mid-stage: each stage takes seconds
    ("run_batch", "mobarm.run_batch(['paper'] * 4, duration_s=2e4, decimation=100000)", 0.5),
    ("simulate", "import numpy as np; p = mobarm.RobotPlant(); "
                 "p.simulate(np.zeros((20_000_000, 2)), np.zeros((20_000_000, 4)))", 0.5),
])
def test_ctrl_c_raises_keyboard_interrupt_within_a_second(label, call, delay):
    code = interruptible(_SIGINT_CHILD.format(call=call, delay=delay))
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, f"{label}: {done.stdout}{done.stderr}"
    elapsed = float(done.stdout.split()[-1])
    assert elapsed < 1.0, f"{label}: KeyboardInterrupt {elapsed:.3f} s after SIGINT"


_CLI_SIGINT_CHILD = """
import os, signal, sys, threading, time
from mobarm import cli
sent = []
def fire():
    sent.append(time.monotonic())
    os.kill(os.getpid(), signal.SIGINT)
threading.Timer({delay}, fire).start()
code = cli.main({argv!r})
print("exit", code, time.monotonic() - sent[0])
"""


# `run --verify` verifies on a thread of its own beside the figures: Ctrl-C while they are drawn
# (2.5 s) and while the report is awaited (8 s) stops both, the process exits cleanly (no abort
# from a native thread left running) and writes no report.  A Ctrl-C that matplotlib's teardown
# swallowed (a weakref callback) is raised at the next progress line, one figure later: the
# bound is the longest figure's time, not the second of the other cases.
@pytest.mark.parametrize("delay, bound", [(2.5, 5.0), (8.0, 1.0)])
def test_ctrl_c_stops_run_with_its_verification(tmp_path, delay, bound):
    argv = ["run", "paper", "--out", str(tmp_path), "--verify"]
    code = interruptible(_CLI_SIGINT_CHILD.format(delay=delay, argv=argv))
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    _, status, elapsed = done.stdout.split()[-3:]
    assert status == "130" and float(elapsed) < bound, done.stdout + done.stderr
    assert "mobarm: interrupted" in done.stderr
    assert not (tmp_path / "paper_verification.txt").exists()


def test_a_ctrl_c_a_finaliser_swallowed_is_raised_at_the_next_progress_line():
    code = interruptible("""
import os, signal, sys
from mobarm.cli import common
class Finalised:
    def __del__(self):  # Python drops what is raised here ("Exception ignored in"), as in a weakref callback
        os.kill(os.getpid(), signal.SIGINT)
        for _ in range(100000):
            pass
with common._ctrl_c_kept():
    Finalised()
    try:
        common._progress("the next stage")
    except KeyboardInterrupt:
        print("raised")
        sys.exit(0)
print("lost")
sys.exit(3)
""")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and "raised" in done.stdout, done.stdout + done.stderr
    assert "Exception ignored" in done.stderr  # the case: the first KeyboardInterrupt was dropped


def test_cancel_event_stops_a_run_from_another_thread():
    cancel = threading.Event()
    threading.Timer(0.2, cancel.set).start()
    robot = mobarm.MobileManipulator("paper")
    with pytest.raises(mobarm.Cancelled, match="run cancelled"):
        robot.run(duration_s=1e5, decimation=100000, cancel=cancel)
    assert robot.time_s < 1e5
    with pytest.raises(mobarm.ParameterError, match="cancel = 5: expected an object with is_set"):
        robot.run(duration_s=1.0, cancel=5)


def test_cancel_event_stops_verify():
    cancel = threading.Event()
    threading.Timer(0.5, cancel.set).start()
    start = time.monotonic()
    with pytest.raises(mobarm.Cancelled, match="verify cancelled"):
        mobarm.verify("paper", cancel=cancel)
    assert time.monotonic() - start < 60  # the full report is minutes of CPU


def test_a_failing_run_in_a_batch_stops_the_others():
    # The second scenario's run is refused up front (names its index) before any run starts.
    with pytest.raises(mobarm.ScenarioError, match=r"scenarios\[1\]"):
        mobarm.run_batch(["paper", "moon"], duration_s=1.0)
    with pytest.raises(ValueError, match="scenarios is empty"):
        mobarm.run_batch([])
    with pytest.raises(mobarm.ParameterError, match="decimation = 0"):
        mobarm.run_batch(["paper"], duration_s=1.0, decimation=0)
    seen = []
    mobarm.run_batch(["paper", "battery"], duration_s=1.0, progress=lambda done, total: seen.append((done, total)))
    assert seen[-1] == (2, 2)


# --------------------------------------------------------------------------------------------
# One object, two threads.

def test_robot_plant_from_two_threads_is_refused_not_corrupted():
    plant = mobarm.RobotPlant()
    n = 10_000_000
    u, c = np.zeros((n, 2)), np.zeros((n, 4))
    started = threading.Event()
    result = {}

    def simulate():
        started.set()
        result["out"] = plant.simulate(u, c)

    worker = threading.Thread(target=simulate)
    worker.start()
    started.wait()
    refused = 0
    while worker.is_alive() and refused == 0:
        try:
            plant.step([1.0, 1.0], [1.0] * 4)
        except RuntimeError as e:
            assert "RobotPlant is in use by another thread" in str(e)
            refused += 1
    worker.join()
    assert refused == 1, "the simulation ended before a second call could be tried"
    # The simulation saw none of the refused step: zero input from rest stays exactly at rest.
    assert not result["out"]["wheel_speeds"].any()


# --------------------------------------------------------------------------------------------
# Arguments of every kind: a ParameterError naming the parameter and the value, or the result.

@pytest.mark.parametrize("call, message", [
    (lambda: mobarm.ArmKinematics(l0="x"), "l0 = 'x': expected a number"),
    (lambda: mobarm.ArmKinematics(l2=10**400), "l2 = 1000"),
    (lambda: mobarm.DiffDrive(half_track_m=None), "half_track_m = None"),
    (lambda: mobarm.PiController(kc=True, ti_s=1.0, dt=1e-4), "kc = True"),
    (lambda: mobarm.PiController(kc=1.0, ti_s=1.0, dt="1e-4"), "dt = '1e-4'"),
    (lambda: mobarm.PiController(kc=np.bool_(True), ti_s=1.0, dt=1e-4), "kc = np.True_"),
    (lambda: mobarm.MobileManipulator().run(duration_s="1"), "duration_s = '1'"),
    (lambda: mobarm.MobileManipulator().run(duration_s=1.0, decimation=2.5), "decimation = 2.5: expected an integer"),
    (lambda: mobarm.MobileManipulator().run(duration_s=1.0, decimation=2**70), "decimation = 1180591620717411303424"),
    (lambda: mobarm.MobileManipulator().run(duration_s=1.0, decimation=-1), "decimation = -1"),
    (lambda: mobarm.MobileManipulator().run(duration_s=5e-324), "duration_s = 4.94"),
    (lambda: mobarm.MobileManipulator().run(duration_s=1e300), "duration_s"),
    (lambda: mobarm.RobotPlant().servo_command_for(2**70, 1.0), "joint = 1180591620717411303424: must lie in [0, 3]"),
    (lambda: mobarm.RobotPlant().servo_command_for("a", 1.0), "joint = 'a': expected an integer"),
    (lambda: mobarm.RobotPlant().servo_command_for(1, "a"), "angle = 'a'"),
    (lambda: mobarm.RobotPlant().reset([0.0, 0.0], [1.0] * 4), "pose (x, y, heading) has size 2, expected 3"),
    (lambda: mobarm.RobotPlant().reset("abc", [1.0] * 4), "pose (x, y, heading) = 'abc': expected an array"),
    (lambda: mobarm.DiffDrive().twist(["a", "b"]), "wheel_speeds (phi_R, phi_L) = ['a', 'b']"),
    (lambda: mobarm.pade(0.01, 3.0), "order = 3.0: expected an integer"),
    (lambda: mobarm.pade(0.01, 2**80), "order = 1208925819614629174706176: must lie in [1, 10]"),
    (lambda: mobarm.pade(1e308, 3), "delay_s = 1e+308: the result is not representable"),
    (lambda: mobarm.pade(1e-308, 3), "delay_s = 1e-308"),
    (lambda: mobarm.tf2ss([1.0], [5e-324, 1.0]), "den[0] = 4.94"),
    (lambda: mobarm.modulus_optimum(1.0, 1e308, 1e-308), "kc (modulus optimum) = inf"),
    (lambda: mobarm.simc_first_order_dead_time(1e-308, 1e308, 0.0, 1e-308), "kc (SIMC) = inf"),
    (lambda: mobarm.delay_samples(1e308, 5e-324), "delay_s = 1e+308"),
    (lambda: mobarm.load_scenario("paper", servo__delay_s=0.0), "servo.delay_s"),
])
def test_bad_arguments_name_the_parameter_and_value(call, message):
    with pytest.raises(mobarm.ParameterError) as info:
        call()
    assert message in str(info.value)
    assert "Unable to cast" not in str(info.value) and len(str(info.value)) < 400


def test_numbers_of_every_python_kind_are_accepted():
    pi = mobarm.PiController(kc=np.float32(2.0), ti_s=np.int64(1), dt=1e-4)
    assert pi.step(1.0) == 2.0  # kc e, the integrator still at zero
    assert mobarm.pade(np.float64(0.0128), np.int32(3)) == mobarm.pade(0.0128, 3)
    robot = mobarm.MobileManipulator()
    assert robot.run(duration_s=np.float32(0.5), decimation=np.uint8(50)).rows == 100
    # A delay-free servo is fine once its closed-loop time constant is given.
    mobarm.load_scenario("paper", servo__delay_s=0.0, servo_closed_loop_time_constant_s=0.01)


# --------------------------------------------------------------------------------------------
# Files: whole or not at all, checked before the run, never over another scenario's results.

def _strict_json(text):
    def refuse(constant):
        raise ValueError(f"non-standard JSON constant {constant}")
    return json.loads(text, parse_constant=refuse)


def test_npz_returns_the_path_written_and_carries_standard_json(tmp_path):
    result = mobarm.run("paper", duration_s=1.0, decimation=100)
    written = result.to_npz(tmp_path / "x")
    assert written == tmp_path / "x.npz" and written.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.npz"]  # no temporary left behind
    scenario = _strict_json(str(np.load(written)["scenario"]))
    assert scenario["voltage_limit_v"] == "inf"
    # The JSON form reads back as the same scenario.
    assert mobarm.load_scenario("paper", voltage_limit_v=scenario["voltage_limit_v"])["voltage_limit_v"] == float("inf")
    assert result.to_npz(tmp_path / "y.npz") == tmp_path / "y.npz"


def _cli(*args, cwd=None, limit_bytes=None):
    def limit():
        if limit_bytes is not None:
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG
            resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))
    return subprocess.run([sys.executable, "-m", "mobarm", *args], capture_output=True, text=True, cwd=cwd,
                          preexec_fn=limit, timeout=600)


def test_cli_run_on_a_full_disk_leaves_no_partial_file(tmp_path):
    out = tmp_path / "out"
    # 64 kB per file: the summary fits, the CSV (about 1.5 MB at decimation 100) does not.
    done = _cli("run", "paper", "--out", str(out), "--decimation", "100", limit_bytes=64 * 1024)
    assert done.returncode == 2, done.stderr
    assert "mobarm: error:" in done.stderr and "Traceback" not in done.stderr
    names = sorted(p.name for p in out.iterdir())
    assert not [n for n in names if "tmp" in n], names  # no temporary left behind
    assert "paper_signals.csv" not in names  # refused whole, not truncated
    for p in out.iterdir():
        if p.suffix == ".json":
            _strict_json(p.read_text())


def test_cli_checks_the_output_before_simulating(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    done = _cli("run", "paper", "--out", str(blocker))
    assert done.returncode == 2 and "exists and is not a directory" in done.stderr
    assert "simulating" not in done.stderr
    done = _cli("run", "paper", "--out", str(tmp_path / "o"), "--animate", "../escape.gif")
    assert done.returncode == 2 and "--animate '../escape.gif'" in done.stderr and "simulating" not in done.stderr
    done = _cli("run", "paper", "--out", str(tmp_path / "o"), "--animate", "robot.mp4")
    assert done.returncode == 2 and "ending in .gif" in done.stderr
    done = _cli("run", "paper", "--out", str(tmp_path / "o"), "--view", "../escape.html")
    assert done.returncode == 2 and "--view '../escape.html'" in done.stderr and "simulating" not in done.stderr
    done = _cli("run", "paper", "--out", str(tmp_path / "o"), "--view", "replay.htm")
    assert done.returncode == 2 and "ending in .html" in done.stderr
    # A recording beyond the memory limit is refused before the run, and no folder is left behind.
    done = _cli("run", "paper", "--set", "duration_s=1e6", "--decimation", "1", "--out", str(tmp_path / "big"))
    assert done.returncode == 2 and "recording" in done.stderr and not (tmp_path / "big").exists(), done.stderr
    done = _cli("run", "paper", "--out", "/proc/mobarm-results")
    assert done.returncode == 2 and "simulating" not in done.stderr and "Traceback" not in done.stderr


def test_cli_refuses_to_overwrite_another_scenarios_results(tmp_path):
    out = tmp_path / "out"
    first = _cli("run", "paper", "--set", "duration_s=20", "--out", str(out), "--decimation", "1000")
    assert first.returncode == 0, first.stderr
    summary = _strict_json((out / "paper_summary.json").read_text())
    assert summary["scenario"]["duration_s"] == 20.0
    again = _cli("run", "paper", "--set", "duration_s=20", "--out", str(out), "--decimation", "1000")
    assert again.returncode == 0, again.stderr  # the same scenario: its own files are replaced
    other = _cli("run", "paper", "--set", "duration_s=21", "--out", str(out), "--decimation", "1000")
    assert other.returncode == 2 and "different scenario named 'paper'" in other.stderr
    assert "duration_s: 20.0 -> 21.0" in other.stderr and "simulating" not in other.stderr
    assert _strict_json((out / "paper_summary.json").read_text())["scenario"]["duration_s"] == 20.0
    forced = _cli("run", "paper", "--set", "duration_s=21", "--out", str(out), "--decimation", "1000", "--force")
    assert forced.returncode == 0, forced.stderr
    assert _strict_json((out / "paper_summary.json").read_text())["scenario"]["duration_s"] == 21.0


def test_cli_huge_decimation_is_one_line(tmp_path):
    done = _cli("run", "paper", "--out", str(tmp_path), "--decimation", str(2**64))
    assert done.returncode == 2 and "--decimation 18446744073709551616" in done.stderr
    assert "Traceback" not in done.stderr


def test_cpp_demo_checks_the_output_before_simulating(demo_binary, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    done = subprocess.run([str(demo_binary), "--out", str(blocker / "sub")], capture_output=True, text=True)
    assert done.returncode == 2 and "cannot create" in done.stderr
    assert "simulated" not in done.stdout

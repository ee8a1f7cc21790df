# SPDX-License-Identifier: BSD-3-Clause
"""mobarm.run_realtime and mobarm run --realtime: the run paced to the wall clock records what
run() records, bit for bit; its statistics are consistent; an overrun is caught up or skipped as
asked; Ctrl-C and cancel stop it with the statistics so far.  Wall-clock figures are only ever
lower bounds here (the pacer never runs ahead of its deadlines), never upper bounds a loaded
machine could break."""
from __future__ import annotations

import math
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import mobarm
from conftest import interruptible_module
from mobarm.result import realtime_text


def _same(a, b):
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a == b


def test_a_paced_run_records_what_run_records_and_never_runs_ahead():
    start = time.perf_counter()
    paced = mobarm.run_realtime("paper", duration_s=0.4, period_s=1e-3, decimation=7)
    wall = time.perf_counter() - start
    plain = mobarm.run("paper", duration_s=0.4, decimation=7)
    for name in mobarm.Result.SIGNALS:
        assert np.array_equal(getattr(paced, name), getattr(plain, name), equal_nan=True), name
    assert paced.summary.keys() == plain.summary.keys()
    assert all(_same(paced.summary[k], plain.summary[k]) for k in plain.summary)
    s = paced.realtime
    assert s["periods"] == 400 and s["simulated_s"] == pytest.approx(0.4) and not s["interrupted"]
    assert wall >= 0.4 - 1e-3 and s["wall_s"] >= 0.4 - 1e-3  # 400 deadlines of 1 ms, none early
    assert s["real_time_factor"] <= 1.0 + 1e-3
    assert 0 <= s["lateness_p50_s"] <= s["lateness_p99_s"] <= s["lateness_p999_s"] <= s["lateness_max_s"]
    assert 0 <= s["misses"] <= s["periods"] and s["skipped"] == 0 and s["period_s"] == 1e-3
    assert "real-time factor" in realtime_text(s)


@pytest.mark.parametrize("overrun", ["catch_up", "skip"])
def test_an_overrun_is_caught_up_or_skipped(overrun):
    """progress() runs every simulated second; a 0.3 s nap in it is an overrun of the pacer's."""
    result = mobarm.run_realtime("paper", duration_s=2.0, period_s=1e-3, overrun=overrun,
                                 progress=lambda s: time.sleep(0.3) if s["periods"] < 1500 else None)
    s = result.realtime
    assert s["periods"] == 2000 and s["longest_overrun_s"] >= 0.29 and len(result) == 20_000
    if overrun == "catch_up":
        assert s["skipped"] == 0 and s["misses"] >= 250 and s["wall_s"] >= 2.0 - 1e-3
    else:
        assert s["skipped"] >= 290 and s["wall_s"] >= 2.29 and s["real_time_factor"] < 1.0


def test_cancel_stops_it_with_the_statistics_so_far():
    stop = threading.Event()
    result = mobarm.run_realtime("paper", duration_s=30.0, period_s=1e-3, cancel=stop,
                                 progress=lambda s: stop.set())
    s = result.realtime
    assert s["interrupted"] and 1.0 <= s["simulated_s"] < 1.1 and len(result) < 11_000


def test_what_was_asked_for_is_granted_or_reported():
    s = mobarm.run_realtime("paper", duration_s=0.05, priority=10, lock_memory=True, cpu=0).realtime
    for granted, name in (("fifo", "SCHED_FIFO"), ("memory_locked", "mlockall"), ("pinned", "CPU affinity")):
        assert s[granted] or name in s["refused"], (granted, s["refused"])


@pytest.mark.parametrize("kwargs, message", [
    ({"period_s": 1.5e-4}, r"period_s = 0.00015: expected a whole number of ticks of dt"),
    ({"period_s": 0.0}, "period_s = 0.0: "),
    ({"period_s": -1e-3}, "period_s = -0.001: "),
    ({"period_s": float("nan")}, "period_s = nan: "),
    ({"period_s": 1e308}, r"period_s = 1e\+308: "),
    ({"period_s": 5e-324}, "period_s = 5e-324: "),
    ({"period_s": True}, "period_s = True: "),
    ({"overrun": "late"}, "overrun = 'late': expected 'catch_up' or 'skip'"),
    ({"priority": 100}, r"priority = 100: must lie in \[0, 99\]"),
    ({"priority": -1}, r"priority = -1: must lie in \[0, 99\]"),
    ({"priority": 1.5}, "priority = 1.5: "),
    ({"cpu": -1}, r"cpu = -1: must lie in \[0, "),
    ({"cpu": 10**6}, r"cpu = 1000000: must lie in \[0, "),
    ({"lock_memory": "yes"}, "lock_memory = 'yes': "),
    ({"progress": 3}, "progress = 3: expected a callable"),
    ({"duration_s": float("inf")}, "duration_s"),
    ({"decimation": 0}, "decimation = 0: "),
])
def test_realtime_arguments_are_checked_by_name(kwargs, message):
    with pytest.raises(ValueError, match=message):
        mobarm.run_realtime("paper", **{"duration_s": 0.01, **kwargs})


def test_the_cli_paces_writes_and_stops_on_ctrl_c(tmp_path):
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-m", "mobarm", "run", "paper", "--set", "duration_s=0.3", "--realtime",
                           "--period", "0.001", "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "real-time factor" in done.stdout and "lateness p50" in done.stdout
    assert (out / "paper_signals.csv").exists()
    # Ctrl-C: the statistics so far, exit 130, nothing written.
    out2 = tmp_path / "out2"
    child = subprocess.Popen([*interruptible_module("mobarm"), "run", "paper", "--realtime", "--out", str(out2)],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            line = child.stderr.readline()
            if "real-time factor" in line:  # the first progress line: a simulated second has run
                break
        child.send_signal(signal.SIGINT)
        stdout, stderr = child.communicate(timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
            child.communicate()
    assert child.returncode == 130, stderr
    assert "(interrupted)" in stdout and "lateness p50" in stdout
    assert not out2.exists()
    bad = subprocess.run([sys.executable, "-m", "mobarm", "run", "paper", "--priority", "5", "--out", str(tmp_path / "x")],
                         capture_output=True, text=True, timeout=600)
    assert bad.returncode == 2 and "--priority: pacing options, for --realtime" in bad.stderr

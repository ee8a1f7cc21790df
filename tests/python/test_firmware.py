# SPDX-License-Identifier: BSD-3-Clause
"""The float core run on an emulated Cortex-M4F (QEMU mps2-an386) against the host float and
double builds of the same program (examples/firmware_emulated.cpp, examples/firmware_report.py)."""
import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
from tolerances import TARGET_REACHED_M

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("firmware_report", ROOT / "examples" / "firmware_report.py")
report = importlib.util.module_from_spec(_spec)
sys.modules["firmware_report"] = report  # dataclasses look their module up there
_spec.loader.exec_module(report)


@pytest.fixture(scope="module")
def runs():
    return report.runs()


def test_every_run_completes_and_its_checksum_is_its_trace(runs):
    for name, run in runs.items():
        assert run.trace.shape == (1200, len(report.COLUMNS)), name
        assert np.all(np.isfinite(run.trace)), name
        assert run.recomputed_checksum() == run.checksum, name
    assert runs["target"].scalar == "float" and runs["host_double"].scalar == "double"


def test_target_runs_from_static_storage_with_a_small_loop_stack(runs):
    t = runs["target"].values
    assert t["heap_calls_in_loop"] == 0
    assert 0 < t["stack_bytes_loop"] < 2048
    assert t["insn_per_tick"] == pytest.approx(40.0, rel=1e-3)  # 25 MHz SysTick, 1 ns per instruction
    assert 500 < t["plant"] < t["closed_loop"] < t["closed_loop_worst"]
    assert t["double_closed_loop_first_2s"] > 5 * t["closed_loop_first_2s"]


def test_it_fits_a_small_board(runs):
    """Built in place, the robot's start-up needs no more stack than a small part has; at the
    estimated cycles per instruction the step leaves most of the 0.1 ms budget free (instruction
    counts under QEMU's -icount are deterministic: no clock is read)."""
    t = runs["target"].values
    assert t["stack_bytes_startup"] <= 8 * 1024
    budget = report.CLOCK_HZ * report.STEP_S
    assert t["closed_loop"] * report.CPI <= 0.15 * budget
    assert t["closed_loop_worst"] * report.CPI <= 0.30 * budget


def test_switch_and_targets_match_the_host_float_build(runs):
    host = runs["host"]
    for name in ("target", "target_nofma"):
        run = runs[name]
        assert abs(run.switch_tick - host.switch_tick) <= 1, name
        assert np.max(np.abs(np.array(run.targets) - np.array(host.targets))) <= 1e-5, name
        assert max(run.targets) < TARGET_REACHED_M, name  # every target reached


def test_target_differs_from_host_float_far_less_than_float_from_double(runs):
    """The target's trace is not bit-identical to the host's (the checksums differ: FMA contraction
    and newlib's single-precision maths), but its difference is a small fraction of what float
    itself costs against double."""
    host, double = runs["host"], runs["host_double"]
    float_error = report.max_difference(host, double)
    for name in ("target", "target_nofma"):
        d = report.max_difference(runs[name], host)
        assert np.all(d <= 0.2 * float_error + 1e-6), (name, d, float_error)
    # Contraction is part of the difference: with it off, the heading is closer to the host's.
    assert report.max_difference(runs["target_nofma"], host)[2] < report.max_difference(runs["target"], host)[2]


def test_readme_firmware_tables_are_this_run(runs):
    readme = (ROOT / "docs" / "guide" / "firmware.md").read_text()
    for line in report.size_table() + report.tables(runs):
        assert line in readme, f"docs/guide/firmware.md out of date (run examples/firmware_report.py): {line}"

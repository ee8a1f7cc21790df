# SPDX-License-Identifier: BSD-3-Clause
"""Encoder feedback and system identification: the encoder from Python, the closed loop on its
feedback, simulated step-test logs identified back to the model, against an independent fit."""
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.optimize
import scipy.signal

import mobarm
from mobarm.sysid import LogError, identify, read_log, simulate_log
from tolerances import CLOSED_FORM_REL, FEW_ROUNDINGS

PAPER_WHEEL = {"b0": 41.83, "a1": 8.699, "a0": 12.91}
PAPER_SERVO = {"gain": 0.001, "time_constant_s": 0.0271, "delay_s": 0.0128}


@pytest.fixture(scope="module")
def wheel_log(tmp_path_factory) -> Path:
    """The acceptance log: 20 slots, both edges (40 per turn), disk edge errors of 0.01 rad RMS."""
    return simulate_log(tmp_path_factory.mktemp("logs") / "wheel.csv", "wheel", noise=0.01, seed=3)


@pytest.fixture(scope="module")
def servo_log(tmp_path_factory) -> Path:
    return simulate_log(tmp_path_factory.mktemp("logs") / "servo.csv", "servo", noise=0.002, seed=3)


# --- the encoder ---------------------------------------------------------------------------------

def test_encoder_counts_from_the_angle_and_steps_of_the_resolution():
    encoder = mobarm.Encoder("paper")
    assert encoder.edges_per_revolution == 40
    t = np.arange(1, 100001) * 1e-4
    angle = 13.7 * t
    out = encoder.run(angle, np.full_like(t, 6.0))
    exact = np.floor(angle * 40 / (2 * math.pi))
    assert np.max(np.abs(out["count"] - exact)) <= 1
    ratio = out["speed"] / encoder.resolution
    assert np.array_equal(ratio, np.round(ratio))
    assert encoder.resolution == pytest.approx(2 * math.pi / (40 * 0.01), rel=CLOSED_FORM_REL)


def test_encoder_refuses_non_finite_angles_naming_the_row():
    encoder = mobarm.Encoder()
    with pytest.raises(mobarm.ParameterError, match=r"wheel_angle\[2\]"):
        encoder.run([0.0, 0.1, float("nan")], [1.0, 1.0, 1.0])
    with pytest.raises(mobarm.ParameterError, match="voltage rows"):
        encoder.run([0.0, 0.1], [1.0])
    with pytest.raises(mobarm.ParameterError, match="angle"):
        encoder.reset(float("inf"))
    with pytest.raises(mobarm.ParameterError, match=r"wheel_angle\[1\].*within \+-1e12 rad"):
        encoder.run([0.0, 1e13], [1.0, 1.0])


@pytest.mark.parametrize("key, value, message", [
    ("sensors.encoder.slots", 20.5, "must be a whole number"),
    ("sensors.encoder.slots", 0, r"must lie in \[1, "),
    ("sensors.encoder.slots", 1e308, "must lie in"),
    ("sensors.encoder.slots", float("nan"), "must be finite"),
    ("sensors.encoder.slots", True, "expected a number"),
    ("sensors.encoder.edges_per_slot", 4, "one channel: 1 or 2"),
    ("sensors.encoder.sample_period_s", 1.5e-4, "whole number of samples"),
    # Accepted as a value; the timeout in timer ticks then overflows the count.
    ("sensors.encoder.timer_resolution_s", 5e-324, "sensors.encoder.timeout_s"),
    ("sensors.wheel_feedback", "tachometer", "expected one of 'exact' 'encoder'"),
])
def test_bad_sensor_fields_name_the_key(key, value, message):
    with pytest.raises(ValueError, match=message):
        mobarm.MobileManipulator(mobarm.load_scenario("paper", **{key: value}))


def test_closed_loop_on_encoder_feedback_records_counts_and_estimates():
    exact = mobarm.run("paper", decimation=100)
    scenario = mobarm.load_scenario("paper", **{"sensors.wheel_feedback": "encoder",
                                                "sensors.encoder.estimator": "edge_timing",
                                                "sensors.encoder.channels": "quadrature"})
    coarse = mobarm.run(scenario, decimation=100)
    assert coarse.summary["final_mode"] == "done"
    assert coarse.encoder_count.dtype == np.int64
    edge = 2 * math.pi / 40
    # Quadrature sees the direction: the count is the floor of the angle in edges at every record.
    assert np.array_equal(coarse.encoder_count, np.floor(coarse.wheel_angle / edge).astype(np.int64))
    assert np.max(np.abs(coarse.wheel_speed_estimate - coarse.wheel_speed)) > 0.1
    assert abs(coarse.summary["switch_time_s"] - exact.summary["switch_time_s"]) < 5.0
    with pytest.raises(ValueError, match="sensors.wheel_feedback"):
        mobarm.verify(scenario)


# --- identification round trip -----------------------------------------------------------------

def test_wheel_round_trip_within_the_acceptance(wheel_log):
    ident = identify(wheel_log, "wheel")
    for k, v in PAPER_WHEEL.items():
        assert ident.parameters[k] == pytest.approx(v, rel=0.03), k
        assert 0 < ident.standard_errors[k] < 0.05 * v
    assert ident.static_gain == pytest.approx(41.83 / 12.91, rel=0.02)
    assert ident.fit_percent >= 95.0


def test_servo_round_trip_dead_time_within_one_sample(servo_log):
    ident = identify(servo_log, "servo")
    log = read_log(servo_log)
    assert abs(ident.parameters["delay_s"] - PAPER_SERVO["delay_s"]) <= log.sample_period_s
    assert ident.parameters["gain"] == pytest.approx(PAPER_SERVO["gain"], rel=0.03)
    assert ident.parameters["time_constant_s"] == pytest.approx(PAPER_SERVO["time_constant_s"], rel=0.05)
    assert ident.fit_percent >= 95.0
    block = ident.to_toml(1e-4)
    assert "delay_s = 0.0128" in block.replace("0.012800000000000001", "0.0128")


def test_wheel_fit_agrees_with_an_independent_scipy_fit(wheel_log):
    """The same data fitted by scipy.signal.dlsim of the ZOH-discretised transfer function and
    scipy.optimize.curve_fit: the same optimum within 1 %."""
    log = read_log(wheel_log, edges_per_revolution=40)
    ours = identify(log, "wheel")
    dt = log.sample_period_s
    assert np.allclose(np.diff(log.time_s), dt)

    def model(_, b0, a1, a0):
        # Angle = speed integrated: b0 / (s (s^2 + a1 s + a0)).
        ad, bd, cd, dd, _ = scipy.signal.cont2discrete(scipy.signal.tf2ss([b0], [1.0, a1, a0, 0.0]), dt, method="zoh")
        _, y, _ = scipy.signal.dlsim((ad, bd, cd, dd, dt), log.input)
        return y.ravel()

    start = [PAPER_WHEEL[k] * 1.3 for k in ("b0", "a1", "a0")]
    theirs, _ = scipy.optimize.curve_fit(model, log.time_s, log.output, p0=start, maxfev=4000)
    for value, k in zip(theirs, ("b0", "a1", "a0")):
        assert ours.parameters[k] == pytest.approx(value, rel=0.01), k


def test_identified_block_runs_and_reproduces_the_switch_time(wheel_log, servo_log, tmp_path):
    exe = [sys.executable, "-m", "mobarm"]
    done = subprocess.run(exe + ["identify", str(wheel_log), "--model", "wheel", "--out", str(tmp_path)],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    block = tmp_path / "wheel_wheel.toml"
    assert (tmp_path / "wheel_wheel_fit.png").stat().st_size > 10_000
    out = tmp_path / "run"
    done = subprocess.run(exe + ["run", str(block), "--out", str(out), "--decimation", "1000"],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / "wheel_wheel_summary.json").read_text())["summary"]
    original = mobarm.run("paper", decimation=1000).summary["switch_time_s"]
    assert summary["switch_time_s"] == pytest.approx(original, rel=0.01)


# --- bad logs ----------------------------------------------------------------------------------

def _good_rows(n=40):
    return [f"{10 * k},{0 if k < 5 else 6},{max(0, 3 * (k - 6))}" for k in range(n)]


@pytest.mark.parametrize("lines, message", [
    (["time_ms,voltage_v,counts"] + _good_rows()[:3] + ["20,6,0"] + _good_rows()[4:], r"line 5: time_ms = 20 does not increase"),
    (["time_ms,voltage_v,counts"] + _good_rows()[:7] + ["70,nan,3"] + _good_rows()[8:], r"line 9: column 'voltage_v' = nan is not finite"),
    (["time_ms,voltage_v,counts"] + _good_rows()[:10], r"10 data rows; a step test needs at least 20"),
    (["time_ms,voltage_v,counts"] + [f"{10 * k},6,{k}" for k in range(40)], r"no step in the input"),
    (["time_ms,pwm,counts"] + [f"{10 * k},{0 if k < 5 else 300},{k}" for k in range(40)], r"line 7: pwm = 300 outside -255..255"),
    (["time_ms,voltage_v,rpm"] + _good_rows(), r"line 1: unknown column 'rpm'"),
    (["time_ms,voltage_v"] + [r[:r.rfind(",")] for r in _good_rows()], r"expected exactly one output column"),
    (["time_ms,voltage_v,counts"] + _good_rows()[:8] + ["80,6,x"] + _good_rows()[9:], r"line 10: column 'counts' = 'x' is not a number"),
    (["time_ms,voltage_v,counts"] + _good_rows()[:8] + ["80,6,2.5"] + _good_rows()[9:], r"line 10: counts = 2.5 is not a whole number"),
    ([], r"no header row"),
])
def test_bad_logs_get_one_line_naming_the_row_and_nothing_is_written(tmp_path, lines, message):
    log = tmp_path / "bad.csv"
    log.write_text("\n".join(lines) + "\n")
    with pytest.raises(LogError, match=message):
        identify(log, "wheel")
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-m", "mobarm", "identify", str(log), "--model", "wheel", "--out", str(out)],
                          capture_output=True, text=True)
    assert done.returncode == 2
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert "Traceback" not in done.stderr
    assert not out.exists()


def test_saturated_input_is_refused_with_the_limit(tmp_path):
    log = tmp_path / "sat.csv"
    log.write_text("time_ms,voltage_v,counts\n" + "\n".join(_good_rows()).replace(",6,", ",9,") + "\n")
    with pytest.raises(LogError, match=r"line 7: saturated input: voltage_v = 9 beyond the input limit 8.4"):
        identify(log, "wheel", input_limit=8.4)


def test_simulated_logs_refuse_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="sample_period_s"):
        simulate_log(tmp_path / "x.csv", "wheel", sample_period_s=1.5e-4)
    with pytest.raises(ValueError, match="noise"):
        simulate_log(tmp_path / "x.csv", "wheel", noise=float("nan"))
    with pytest.raises(ValueError, match="reorder the edges"):
        simulate_log(tmp_path / "x.csv", "wheel", noise=0.5)
    assert not (tmp_path / "x.csv").exists()


def test_wheel_with_a_dead_time_round_trips_through_wheel_delay_s(tmp_path):
    """A motor with a 5 ms dead time, an 80-edge quadrature encoder logged at 1 ms, identified with
    dead_time=True: the block carries wheel.delay_s and runs.  From counts a dead time trades with
    where the wheel rested in its edge interval (both shift the angle), hence 1.5 ms."""
    scenario = mobarm.load_scenario("paper", **{"wheel.delay_s": 0.005, "sensors.encoder.channels": "quadrature",
                                                "sensors.encoder.edges_per_slot": 4})
    log = simulate_log(tmp_path / "slow.csv", "wheel", scenario, sample_period_s=0.001, noise=0.005, seed=5)
    ident = identify(log, "wheel", dead_time=True, edges_per_revolution=80)
    assert abs(ident.parameters["delay_s"] - 0.005) <= 0.0015
    for k, v in PAPER_WHEEL.items():
        assert ident.parameters[k] == pytest.approx(v, rel=0.03), k
    block = tmp_path / "block.toml"
    block.write_text(ident.to_toml(scenario["dt"]))
    loaded = mobarm.load_scenario(str(block))
    assert loaded["wheel.delay_s"] == pytest.approx(round(ident.parameters["delay_s"] / 1e-4) * 1e-4, abs=FEW_ROUNDINGS)
    mobarm.MobileManipulator(loaded)
    with pytest.raises(ValueError, match="wheel.delay_s"):
        mobarm.verify(loaded)


def test_readme_encoder_table_is_what_the_example_prints(tmp_path):
    """The identification page's table of what 20 slots do is the output of examples/encoder_feedback.py."""
    root = Path(__file__).resolve().parents[2]
    done = subprocess.run([sys.executable, str(root / "examples" / "encoder_feedback.py"), "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    table = [line for line in done.stdout.splitlines() if line.startswith("|")]
    assert len(table) == 7
    readme = (root / "docs" / "guide" / "identification.md").read_text()
    for line in table:
        assert line in readme, f"docs/guide/identification.md out of date (run examples/encoder_feedback.py): {line}"
    rows = {cells[1].strip(): cells for cells in (line.split("|") for line in table[2:])}
    exact = float(rows["exact speed (the paper's model)"][2])
    quadrature = float(rows["20 slots, quadrature x4, edge timing 4 us"][2])
    assert abs(quadrature - exact) < 0.1
    assert (tmp_path / "encoder_feedback.png").stat().st_size > 10_000


@pytest.mark.parametrize("kwargs, message", [
    ({"duration_s": 1e308}, "duration_s"),
    ({"duration_s": 5e-324}, "duration_s"),
    ({"duration_s": True}, "duration_s = True: expected a number"),
    ({"sample_period_s": 1e308}, "sample_period_s"),
    ({"sample_period_s": float("inf")}, "must be finite"),
    ({"noise": -1.0}, "noise"),
    ({"noise": "0.1"}, "noise = '0.1': expected a number"),
    ({"seed": -1}, "seed"),
    ({"seed": 1.5}, "seed"),
    ({"steps": [(0.0, "a")]}, "steps"),
    ({"steps": [(float("nan"), 1.0)]}, "steps"),
    ({"steps": []}, "steps"),
])
def test_simulated_log_arguments_are_checked_by_name(tmp_path, kwargs, message):
    with pytest.raises(ValueError, match=message):
        simulate_log(tmp_path / "x.csv", "wheel", **kwargs)
    assert not (tmp_path / "x.csv").exists()


def test_identify_arguments_are_checked_by_name(wheel_log):
    with pytest.raises(ValueError, match="model"):
        identify(wheel_log, "Wheel")
    with pytest.raises(ValueError, match="dead_time = 'yes'"):
        identify(wheel_log, "wheel", dead_time="yes")
    with pytest.raises(ValueError, match="input_limit = True"):
        identify(wheel_log, "wheel", input_limit=True)
    with pytest.raises(ValueError, match="input_limit"):
        identify(wheel_log, "wheel", input_limit=float("nan"))
    assert identify(wheel_log, "wheel", input_limit=np.float32(12.0)).fit_percent > 95
    with pytest.raises(ValueError, match="edges_per_revolution"):
        identify(wheel_log, "wheel", edges_per_revolution=2**70)
    speed_log = simulate_log(wheel_log.parent / "speed.csv", "wheel", output="speed_rad_s")
    with pytest.raises(LogError, match="servo model needs an angle"):
        identify(speed_log, "servo")

# SPDX-License-Identifier: BSD-3-Clause
"""Hostile input by class, in what the library writes and reads: identification blocks run as written and logs stream in
bounded memory, the replay page stays bounded for any run length, sweeps refuse axes that address
one value twice and create huge stores in bounded memory, the FMUs keep their state machines, and
a number is one definition in the bindings and the Python layer."""
import math
import tracemalloc

import numpy as np
import pytest

import mobarm
from tolerances import CLOSED_FORM_REL, FEW_ROUNDINGS, HELD_ABS

# --------------------------------------------------------------------------------------------
# Identification: every block identify writes runs as written; logs stream.

def _ident(model, parameters, log_path):
    from mobarm.sysid import Identification, read_log

    log = read_log(log_path)
    errors = {k: 0.0 for k in parameters}
    return Identification(model, parameters, errors, 99.0, log, np.zeros(1), 0.0)


@pytest.mark.parametrize("model,parameters", [
    ("servo", {"gain": 0.001, "time_constant_s": 0.03, "delay_s": 0.0, "offset": 0.0}),
    ("servo", {"gain": 0.001, "time_constant_s": 0.03, "delay_s": 0.00004, "offset": 0.0}),  # rounds to 0
    ("servo", {"gain": 0.001, "time_constant_s": 0.03, "delay_s": 0.0128, "offset": 0.0}),
    ("wheel", {"b0": 41.83, "a1": 8.699, "a0": 12.91}),
    ("wheel", {"b0": 41.83, "a1": 8.699, "a0": 12.91, "delay_s": 0.0}),
    ("wheel", {"b0": 41.83, "a1": 8.699, "a0": 12.91, "delay_s": 0.003}),
    ("wheel", {"b0": 400.0, "a1": 4.0, "a0": 100.0}),  # complex poles: no modulus optimum
])
def test_every_identified_block_runs_with_mobarm_run_as_written(tmp_path, model, parameters):
    log = mobarm.sysid.simulate_log(tmp_path / "log.csv", model, output="speed_rad_s" if model == "wheel" else None)
    block = _ident(model, parameters, log).to_toml(1e-4)
    path = tmp_path / "block.toml"
    path.write_text(block)
    scenario = mobarm.load_scenario(str(path))
    result = mobarm.run(scenario, duration_s=0.5, decimation=1000)
    assert len(result) > 0
    prefix = "servo" if model == "servo" else "wheel"
    for key, value in parameters.items():
        if key in ("offset",):
            continue
        expected = round(value / 1e-4) * 1e-4 if key == "delay_s" else value
        assert scenario[f"{prefix}.{key}"] == pytest.approx(expected, rel=CLOSED_FORM_REL, abs=FEW_ROUNDINGS), key


def test_a_servo_turning_against_its_command_is_refused_not_written(tmp_path):
    log = mobarm.sysid.simulate_log(tmp_path / "log.csv", "servo")
    ident = _ident("servo", {"gain": -0.001, "time_constant_s": 0.03, "delay_s": 0.01, "offset": 0.0}, log)
    with pytest.raises(mobarm.sysid.LogError, match="gain = -0.001 <= 0"):
        ident.to_toml()


def test_a_long_log_streams_with_memory_independent_of_its_duration(tmp_path):
    def peak(duration):
        tracemalloc.start()
        mobarm.sysid.simulate_log(tmp_path / f"{duration}.csv", "wheel", duration_s=duration, sample_period_s=0.1)
        _, top = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        return top

    short, long = peak(150.0), peak(600.0)  # 1.5 and 6 million ticks
    assert long < 1.1 * short and long < 128 * 2**20, (short, long)
    rows = (tmp_path / "600.0.csv").read_text().splitlines()
    assert len(rows) == 2 + 6000 and rows[-1].startswith("599900,")


# --------------------------------------------------------------------------------------------
# The replay page: bounded for any run length.

def test_the_replay_keeps_bounded_keyframes_for_a_long_run():
    from mobarm import view

    long = mobarm.run(mobarm.load_scenario("paper", duration_s=1200.0), decimation=10)
    body = view.keyframes(long)
    assert len(body) <= view.MAX_DRIVE_KEYFRAMES + view.MAX_ARM_KEYFRAMES + 16
    for side in (0, 1):
        assert len(view.wheel_keyframes(long, side, body)) <= len(body) + view.MAX_WHEEL_KEYFRAMES
    paper = mobarm.run("paper", decimation=10)
    arm = view.arm_intervals(paper)
    keys = paper.time[view.keyframes(paper)]
    inside = keys[(keys >= arm[0][0]) & (keys <= arm[0][1])]
    assert np.max(np.diff(inside)) <= view.ARM_STEP_S + 1e-9  # the slow motion at full rate
    parked = mobarm.run(mobarm.load_scenario("paper", duration_s=400.0), decimation=10)
    assert len(view.keyframes(parked)) < len(view.keyframes(paper)) + 200  # 270 s done: two keyframes


# --------------------------------------------------------------------------------------------
# Sweeps.

@pytest.mark.parametrize("first,second", [("pushes[0]", "pushes[0][1]"), ("pushes[0][1]", "pushes[00][1]"),
                                          ("pushes", "pushes[1][2]"), ("arm.home", "arm.home[2]")])
def test_axes_addressing_the_same_value_are_refused_naming_both(first, second):
    from mobarm import sweeps

    base = mobarm.load_scenario("paper")
    values = {"pushes[0]": [[10.0, 1.0, 0.0]], "pushes[0][1]": [0.5], "pushes[00][1]": [0.7],
              "pushes": [base["pushes"]], "pushes[1][2]": [0.1], "arm.home": [base["arm.home"]], "arm.home[2]": [1.5]}
    d = {"scenario": base, "axes": [{"field": first, "values": values[first]},
                                    {"field": second, "values": values[second]}]}
    with pytest.raises(sweeps.SweepError) as info:
        sweeps.load_sweep(d)
    assert first in str(info.value) and second in str(info.value)


def test_a_valid_run_of_a_whole_list_axis_is_never_recorded_as_refused():
    from mobarm import sweeps

    base = mobarm.load_scenario("paper", duration_s=0.2)
    reachable = [[0.10, 0.05, 0.10], [0.12, 0.0, 0.08], [0.10, -0.05, 0.10], [0.11, 0.02, 0.09]]
    unreachable = reachable[:3] + [[5.0, 0.0, 0.0]]
    d = {"scenario": base, "signals": [], "axes": [{"field": "arm_targets",
                                                     "values": [reachable, unreachable]}]}
    sw = sweeps.load_sweep(d)
    shape = sweeps.layout(sw)
    assert shape.summaries["target_error_m"][0] == 4
    for engine in ("exact", "batched"):
        out = sweeps.run_chunk([sw.scenario(0), sw.scenario(1)], sw.decimation, shape, engine)
        assert out["status"].tolist() == [sweeps.OK, sweeps.FAILED], (engine, out["error"])
        assert "arm_targets[3]" in out["error"][1]


def test_a_store_of_ten_million_runs_is_created_in_bounded_memory(tmp_path):
    from mobarm import sweeps

    d = {"scenario": mobarm.load_scenario("paper", duration_s=1.0), "signals": [],
         "axes": [{"field": "base.v_max", "grid": {"start": 0.2, "stop": 0.5, "num": 1000}},
                  {"field": "wheel.b0", "grid": {"start": 30.0, "stop": 50.0, "num": 10000}}]}
    import dask.array  # noqa: F401  (imported before the measurement: their modules are not the store's)
    import xarray  # noqa: F401
    import zarr  # noqa: F401

    tracemalloc.start()
    sw = sweeps.load_sweep(d)
    assert sw.runs == 10**7
    sweeps.store._create_store(sw, sweeps.layout(sw), tmp_path / "big.zarr")
    _, top = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert top < 64 * 2**20, top / 2**20  # a few blocks of runs, never one array of all of them
    import xarray as xr

    ds = xr.open_zarr(tmp_path / "big.zarr")
    assert ds.sizes["run"] == 10**7
    for i in (0, 12345, 10**7 - 1):
        assert ds["wheel.b0"][i].values == sw.coordinates(i)["wheel.b0"]
        assert ds["base.v_max"][i].values == sw.coordinates(i)["base.v_max"]
    assert int(ds["status"][9_999_999].values) == sweeps.PENDING


# --------------------------------------------------------------------------------------------
# The plant FMU starts where the closed loop starts and rests at its default inputs.

def test_the_plant_fmu_starts_at_the_closed_loops_t0_and_rests_with_default_inputs(tmp_path):
    fmpy = pytest.importorskip("fmpy")
    from test_fmu import Slave, fmu_path

    robot = mobarm.MobileManipulator("paper")
    robot.step()
    first = robot.last
    for version in (2, 3):
        slave = Slave(fmu_path("plant", version), tmp_path).initialize()
        start = dict(zip(slave.outputs, slave.get()))
        assert start["theta3_rad"] == first.joint_angle[2]
        for i, axis in enumerate("xyz"):
            assert start[f"tool_{axis}_m"] == pytest.approx(first.tool_arm[i], abs=FEW_ROUNDINGS)
        rows = slave.step(0.01, 100)  # 1 s at the default inputs
        end = dict(zip(slave.outputs, rows[-1]))
        for name in ("x_m", "theta1_rad", "theta2_rad", "theta3_rad", "gripper_rad", "tool_z_m"):
            assert end[name] == pytest.approx(start[name], abs=HELD_ABS), name
        assert math.isfinite(end["tool_x_m"])
        assert fmpy  # used


def test_the_fmu_refuses_calls_out_of_sequence_and_steps_past_the_stop_time(tmp_path):
    pytest.importorskip("fmpy")
    import fmpy.fmi1
    from test_fmu import Slave, fmu_path

    for version in (2, 3):
        slave = Slave(fmu_path("closed_loop", version), tmp_path)
        with pytest.raises(fmpy.fmi1.FMICallException):
            slave.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.01)
        assert "illegal call sequence" in slave.log[-1]
        with pytest.raises(fmpy.fmi1.FMICallException):
            slave.fmu.terminate()
        if version == 2:
            slave.fmu.setupExperiment(startTime=0.0, stopTime=0.05)
            slave.fmu.enterInitializationMode()
        else:
            slave.fmu.enterInitializationMode(startTime=0.0, stopTime=0.05)
        slave.fmu.exitInitializationMode()
        slave.step(0.01, 5)
        with pytest.raises(fmpy.fmi1.FMICallException):
            slave.step(0.01, 1)
        assert "past the stopTime" in slave.log[-1]
        with pytest.raises(fmpy.fmi1.FMICallException):
            slave.fmu.exitInitializationMode()
        assert "illegal call sequence" in slave.log[-1]
        slave.fmu.terminate()
        with pytest.raises(fmpy.fmi1.FMICallException):
            slave.step(0.01, 1)
        slave.fmu.reset()


@pytest.mark.parametrize("value", [np.complex128(0.5 + 2j), np.complex64(0.5), np.bool_(True), np.array(0.5j), "0.5"])
def test_a_number_is_one_definition_in_the_bindings_and_the_python_layer(value):
    """A numpy complex scalar has a __float__ that drops its imaginary part: refused, as a bool and
    a string are, by the bindings (an argument, a scenario value) and by the Python layer
    (mobarm.paths' until_s goes through _checks.real) alike; a numpy scalar or a 0-d real array
    is one number in all three."""
    import decimal
    import fractions
    import warnings

    from mobarm._checks import real

    assert not mobarm._core.is_real_number(value)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a ComplexWarning would mean the value was taken
        with pytest.raises(mobarm.ParameterError, match="kc"):
            mobarm.PiController(value, 1.0, 1e-4)
        s = mobarm.load_scenario("paper")
        s["base.v_max"] = value
        with pytest.raises((mobarm.ParameterError, mobarm.ScenarioError), match="base.v_max"):
            mobarm.MobileManipulator(s)
        with pytest.raises(ValueError, match="until_s"):
            real("until_s", value)
    for number in (decimal.Decimal("0.25"), fractions.Fraction(1, 4), np.float32(0.25), np.int16(2), 2**60,
                   np.array(0.25)):
        assert mobarm._core.is_real_number(number)
        assert real("x", number) == float(number)
        assert mobarm.PiController(number, 1.0, 1e-4).integral == 0.0
        if float(number) < 1e3:  # a duration the tick count holds
            s = mobarm.load_scenario("paper")
            s["duration_s"] = number
            assert mobarm.MobileManipulator(s).scenario["duration_s"] == float(number)

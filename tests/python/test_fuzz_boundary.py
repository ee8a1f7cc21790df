# SPDX-License-Identifier: BSD-3-Clause
"""The Python boundary fuzzed: scenario dicts and arrays of hostile values, seeded and bounded.

Hypothesis runs derandomized (the same examples on every run, no example database), so the
test is reproducible in CI; MOBARM_FUZZ_EXAMPLES raises the count for a longer local run. Every
input must give the documented error (ScenarioError / ParameterError, a ValueError naming what
it refused) or a result of the right shape: no crash, no other exception, no hang.
"""
import os

import numpy as np
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import mobarm

EXAMPLES = int(os.environ.get("MOBARM_FUZZ_EXAMPLES", "300"))
FUZZ = settings(max_examples=EXAMPLES, derandomize=True, database=None, deadline=None,
                suppress_health_check=[HealthCheck.too_slow])

# The values careless users type: specials, extremes, numpy scalars, wrong types.
SPECIAL = [float("nan"), float("inf"), -float("inf"), 1e308, -1e308, 5e-324, -0.0, 0, 1, -1, 2**63, 2**64,
           10**400, np.float32(1.5), np.int64(7), np.uint8(3), np.bool_(True), True, None, "", "x", "inf",
           "1e-4", b"1", 1j, [], {}]
scalars = st.one_of(st.sampled_from(SPECIAL), st.floats(allow_nan=True, allow_infinity=True),
                    st.integers(min_value=-(2**70), max_value=2**70), st.text(max_size=4))
values = st.one_of(scalars, st.lists(scalars, max_size=4), st.lists(st.lists(scalars, max_size=4), max_size=3))
keys = st.sampled_from([key for key, *_ in mobarm.scenario_fields()] + ["name", "no.such.key", ""])

PAPER = mobarm.load_scenario("paper")


def _message_is_clear(error):
    text = str(error)
    assert text and len(text) < 600 and "Unable to cast" not in text, text


def _scaled(key, factor):
    """The paper's value of `key` scaled: plausible values that reach the run, not only the checks."""
    value = PAPER.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float, tuple, list)):
        return value
    if isinstance(value, (int, float)):
        return value * factor
    return [_scaled_item(v, factor) for v in value]


def _scaled_item(v, factor):
    if isinstance(v, (list, tuple)):
        return [x * factor if isinstance(x, float) else x for x in v]
    return v * factor if isinstance(v, float) else v


plausible = st.tuples(keys, st.sampled_from([0.0, 0.5, 0.9, 1.0, 1.1, 2.0, 10.0, -1.0, 1e6])).map(
    lambda kf: (kf[0], _scaled(*kf)))
hostile = st.tuples(keys, values)


@FUZZ
@given(st.lists(st.one_of(plausible, hostile), max_size=4))
def test_scenario_dicts(overrides):
    scenario = {**PAPER, **dict(overrides)}
    try:
        robot = mobarm.MobileManipulator(scenario)
    except ValueError as e:  # ScenarioError, ParameterError, UnreachableError
        event(f"refused: {type(e).__name__}")
        _message_is_clear(e)
        return
    event("built and run")
    try:
        result = robot.run(duration_s=0.01, decimation=1)
    except ValueError as e:  # e.g. a dt above 0.01 s: the duration is shorter than one tick
        _message_is_clear(e)
        return
    assert result.rows == robot.tick
    assert np.isfinite(result.time).all()


@FUZZ
@given(st.one_of(st.sampled_from(SPECIAL), st.text(max_size=8), st.lists(scalars, max_size=3)))
def test_scenario_argument_of_any_type(scenario):
    try:
        mobarm.MobileManipulator(scenario)
    except ValueError as e:
        _message_is_clear(e)


dtypes = st.sampled_from([np.float64, np.float32, np.int64, np.int8, np.uint16, np.bool_, np.complex128,
                          np.dtype("U3")])
shapes = hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=5)
arrays = st.one_of(
    dtypes.flatmap(lambda d: hnp.arrays(dtype=d, shape=shapes)),
    st.just(np.array([1.0, "a", None], dtype=object)),
    st.lists(scalars, max_size=4),
    st.lists(st.lists(scalars, max_size=4), max_size=4),
)

ARM = mobarm.ArmKinematics()
DRIVE = mobarm.DiffDrive()


@FUZZ
@given(arrays, st.sampled_from(["inverse_batch", "forward", "forward_joint", "twist", "wheel_speeds"]))
def test_array_functions(values, method):
    target = DRIVE if method in ("twist", "wheel_speeds") else ARM
    width = {"inverse_batch": 3, "forward": 3, "forward_joint": 3, "twist": 2, "wheel_speeds": 2}[method]
    try:
        out = getattr(target, method)(values)
    except ValueError as e:
        _message_is_clear(e)
        return
    out = out[0] if isinstance(out, tuple) else out
    assert out.shape[-1] >= width or out.size == 0


@FUZZ
@given(arrays, arrays)
def test_plant_simulate(voltages, commands):
    plant = mobarm.RobotPlant()
    try:
        out = plant.simulate(voltages, commands)
    except ValueError as e:
        _message_is_clear(e)
        return
    n = out["faults"].shape[0]
    assert out["wheel_speeds"].shape == (n, 2) and out["pose"].shape == (n, 4)
    # Non-finite inputs are held and flagged, never propagated into the state.
    assert np.isfinite(out["wheel_speeds"]).all() and np.isfinite(out["pose"]).all()


@FUZZ
@given(scalars, scalars, st.sampled_from(["pade", "delay_samples", "DelayLine", "modulus_optimum", "PiController"]))
def test_scalar_functions(a, b, name):
    calls = {
        "pade": lambda: mobarm.pade(a, b),
        "delay_samples": lambda: mobarm.delay_samples(a, b),
        "DelayLine": lambda: mobarm.DelayLine(a, b),
        "modulus_optimum": lambda: mobarm.modulus_optimum(a, b, 0.01),
        "PiController": lambda: mobarm.PiController(kc=a, ti_s=b, dt=1e-4),
    }
    try:
        out = calls[name]()
    except ValueError as e:
        _message_is_clear(e)
        return
    if name == "pade":
        assert np.isfinite(out[0]).all() and np.isfinite(out[1]).all()
    if name == "modulus_optimum":
        assert np.isfinite(out).all() and out[0] > 0

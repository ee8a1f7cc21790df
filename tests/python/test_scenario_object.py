# SPDX-License-Identifier: BSD-3-Clause
"""mobarm.Scenario: an attribute for every field of the C++ schema, each set checked on its own,
misspellings named with the nearest field, and round trips through dicts and TOML files that keep
every field bit for bit."""
import math
import pickle

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import mobarm

KINDS = {key: kind for key, kind, _ in mobarm._core.scenario_field_kinds()}


def test_every_field_is_an_attribute_and_setting_one_checks_it():
    s = mobarm.Scenario("paper")
    assert isinstance(s, dict) and s.name == "paper"
    for key in KINDS:
        node = s
        for part in key.split("."):
            node = getattr(node, part)
        assert node == s[key], key
    s.base.v_max = 0.3
    s.sensors.encoder.slots = np.int64(40)  # a numpy integer is read as the loader reads it
    assert s["base.v_max"] == 0.3 and s["sensors.encoder.slots"] == 40
    assert type(s["sensors.encoder.slots"]) is int
    for bad, match in [(-1.0, "base.v_max"), (float("nan"), "base.v_max"), ("fast", "base.v_max"), (None, "base.v_max")]:
        with pytest.raises((mobarm.ScenarioError, mobarm.ParameterError), match=match):
            s.base.v_max = bad
    assert s["base.v_max"] == 0.3  # a refused value changes nothing
    with pytest.raises(mobarm.ScenarioError, match="path.frame"):
        s.path.frame = "floor"
    # The run is the dict's run: the robot is built once from it.
    short = {"duration_s": 2.0}
    s.duration_s = short["duration_s"]
    ours = mobarm.run(s)
    theirs = mobarm.run({**mobarm.load_scenario("paper"), "base.v_max": 0.3, "sensors.encoder.slots": 40,
                         "duration_s": 2.0})
    np.testing.assert_array_equal(ours.pose, theirs.pose)


def test_a_misspelt_attribute_names_the_nearest_field():
    s = mobarm.Scenario("paper")
    with pytest.raises(AttributeError, match=r"'base.v_maks'.*did you mean 'v_max'"):
        s.base.v_maks
    with pytest.raises(AttributeError, match=r"'bsae'.*did you mean 'base'"):
        s.bsae
    with pytest.raises(AttributeError, match=r"'supervisor.robst'.*did you mean 'robust'"):
        s.supervisor.robst = True
    with pytest.raises(AttributeError, match="a group of fields"):
        s.base = 3.0
    with pytest.raises(mobarm.ScenarioError, match=r"'base\.v_maks'.*did you mean 'base\.v_max'"):
        mobarm.load_scenario("paper", base__v_maks=0.3)
    assert "v_max" in dir(s.base) and "sensors" in dir(s)


def test_cross_field_rules_wait_for_the_robot():
    s = mobarm.Scenario("paper")
    s.arm_targets = [[5.0, 0.0, 0.0]]  # a row of numbers: accepted as a row, out of reach for the arm
    with pytest.raises(mobarm.UnreachableError, match="arm_targets"):
        s.validate()
    with pytest.raises(mobarm.UnreachableError):
        mobarm.run(s)


_NUMERIC = [k for k, kind in KINDS.items() if kind == "real"]


@st.composite
def scenarios(draw):
    """Valid scenarios: the paper preset with some real fields scaled (by factors near 1 so that
    most stay valid; the invalid ones are refused and skipped), and negative zeros where zero is."""
    base = mobarm.load_scenario(draw(st.sampled_from(["paper", "battery"])))
    keys = draw(st.lists(st.sampled_from(_NUMERIC), max_size=6, unique=True))
    changed = {}
    for key in keys:
        value = base[key]
        if not isinstance(value, float) or not math.isfinite(value):
            continue
        factor = draw(st.floats(0.7, 1.4, allow_nan=False))
        changed[key] = -0.0 if value == 0.0 else value * factor
    if draw(st.booleans()):
        changed["arm_path"] = [["line", 0.1, 0.0, 0.08], ["grip_width", draw(st.floats(0.0, 0.06))]]
    try:
        return mobarm.Scenario.from_dict({**base, **changed})
    except (mobarm.ScenarioError, mobarm.ParameterError):
        assume(False)


def _bits(s):
    return sorted((k, repr(v)) for k, v in s.items() if k != "name")


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(scenarios())
def test_dicts_and_toml_files_round_trip_every_field_bit_for_bit(tmp_path_factory, s):
    again = mobarm.Scenario.from_dict(s.to_dict())
    assert again == s and _bits(again) == _bits(s)
    path = tmp_path_factory.mktemp("toml") / "s.toml"
    path.write_text(s.to_toml())
    loaded = mobarm.load_scenario(str(path))
    assert _bits(loaded) == _bits(s)
    assert _bits(pickle.loads(pickle.dumps(s))) == _bits(s) and type(pickle.loads(pickle.dumps(s))) is mobarm.Scenario


def test_the_stub_types_every_field():
    from pathlib import Path

    stub = (Path(mobarm.__file__).with_name("scenario.pyi")).read_text()
    assert "class _BaseFields(ScenarioGroup):" in stub and "    v_max: float  #" in stub
    assert "    frame: Literal['arm', 'world']" in stub
    assert "    base: _BaseFields" in stub

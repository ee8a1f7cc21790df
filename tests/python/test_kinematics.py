# SPDX-License-Identifier: BSD-3-Clause
import math

import numpy as np
import pytest

import mobarm
from tolerances import CLOSED_FORM_REL, DOZENS_OF_ROUNDINGS

TARGETS = np.array([[100, 50, 100], [80, 70, 20], [20, 100, 50]]) * 1e-3
DEFAULT_DEG = [[123.479, 100.531, 116.474, 63.993], [139.012, 110.928, 32.162, 112.231],
               [177.543, 97.894, 59.748, 103.546]]


def test_table3_angles():
    arm = mobarm.ArmKinematics("default")
    for p, expected in zip(TARGETS, DEFAULT_DEG):
        q = np.degrees(arm.inverse(p))
        np.testing.assert_allclose(q, expected, atol=5e-4)


def test_batch_ik_and_fk_round_trip():
    arm = mobarm.ArmKinematics()
    grid = np.stack(np.meshgrid(*[np.arange(-200, 201, 20) * 1e-3] * 3), -1).reshape(-1, 3)
    angles, codes = arm.inverse_batch(grid)
    ok = codes == -1
    assert ok.sum() > 100
    assert np.isnan(angles[~ok]).all()
    back = arm.forward(angles[ok, :3])
    np.testing.assert_allclose(back, grid[ok], atol=CLOSED_FORM_REL)
    joint = arm.forward_joint(angles[ok][:, [0, 1, 3]])
    np.testing.assert_allclose(joint, grid[ok], atol=CLOSED_FORM_REL)


def test_unreachable_target_raises_with_limit():
    with pytest.raises(mobarm.UnreachableError, match="four-bar closure"):
        mobarm.ArmKinematics("fig30").inverse(TARGETS[0])
    with pytest.raises(ValueError, match="triangle"):
        mobarm.ArmKinematics().inverse([0.5, 0, 0])


def test_bad_shapes_and_parameters():
    arm = mobarm.ArmKinematics()
    with pytest.raises(mobarm.ParameterError, match="tools has size 2, expected 3"):
        arm.inverse_batch(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="parameter_set = 'nope'"):
        mobarm.ArmKinematics("nope")
    with pytest.raises(mobarm.ParameterError, match="arm.l2 = -0.08"):
        mobarm.ArmKinematics(l2=-0.08)
    with pytest.raises(mobarm.ParameterError, match="half_track_m = 0"):
        mobarm.DiffDrive(half_track_m=0.0)


def test_diff_drive_round_trip_and_arc():
    drive = mobarm.DiffDrive()
    w = np.random.default_rng(3).uniform(-30, 30, (100, 2))
    np.testing.assert_allclose(drive.wheel_speeds(drive.twist(w)), w, rtol=DOZENS_OF_ROUNDINGS)
    x, y, theta, heading = mobarm.propagate([0, 0, 0], 0.2, 0.0, 1.0)
    assert (x, y, theta) == (0.2, 0.0, 0.0)
    x, y, theta, heading = mobarm.propagate([0, 0, 3.0], 0.0, 1.0, 1.0)
    assert heading == 4.0 and theta == pytest.approx(4.0 - 2 * math.pi)


def test_arm_argument_errors_are_parameter_errors():
    with pytest.raises(mobarm.ParameterError, match="parameter_set = 'nope'"):
        mobarm.ArmKinematics("nope")
    with pytest.raises(mobarm.ParameterError, match="arm parameter 'l9'"):
        mobarm.ArmKinematics("default", l9=0.1)
    with pytest.raises(mobarm.ParameterError, match="tool rows"):
        mobarm.ArmKinematics("default").inverse([[0.1, 0.05, 0.1], [0.1, 0.05, 0.1]])

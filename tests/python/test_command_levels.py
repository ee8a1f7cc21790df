# SPDX-License-Identifier: BSD-3-Clause
"""The command levels and the per-step fast path from Python: same results as the slow paths."""
import threading

import numpy as np
import pytest

import mobarm
from tolerances import SETTLED_ABS


def test_plant_stepper_equals_step_with_arrays():
    a, b = mobarm.RobotPlant(), mobarm.RobotPlant()
    for p in (a, b):
        p.reset([0.0, 0.0, 0.0], [1.5, 1.5, 1.5, 1.5])
    step = b.stepper()
    rng = np.random.default_rng(0)
    for _ in range(2000):
        u = rng.uniform(-5, 5, 2)
        c = rng.uniform(1000, 2000, 4)
        assert a.step(u, c) == step(*u, *c)
    assert np.array_equal(a.outputs, b.outputs)
    # The inputs view is what step() without arguments applies; outputs update in place.
    out = b.outputs
    before = out.copy()
    b.inputs[:2] = 4.0, 4.0
    b.step()
    assert out[0] != before[0] and np.array_equal(out, b.outputs)
    assert not out.flags.writeable


@pytest.mark.parametrize("args, error, message", [
    ((True, 0, 0, 0, 0, 0), mobarm.ParameterError, "voltages[right] = True: expected a number"),
    ((0, "x", 0, 0, 0, 0), mobarm.ParameterError, "voltages[left] = 'x'"),
    ((0, 0, 0, 0, 0, None), mobarm.ParameterError, "servo_commands[gripper] = None"),
    ((0, 0), TypeError, "expected no arguments"),
])
def test_plant_stepper_bad_arguments(args, error, message):
    step = mobarm.RobotPlant().stepper()
    with pytest.raises(error) as info:
        step(*args)
    assert message in str(info.value)
    assert step(np.float32(1.0), np.int64(1), 0, 0, 0, 0) == 0  # numpy scalars are numbers


def test_robot_stepper_and_command_views():
    a, b = mobarm.MobileManipulator(), mobarm.MobileManipulator()
    for r in (a, b):
        r.command_level = "setpoints"
        r.command.wheel_reference[:] = 6.0, 4.0
        r.command.joint_reference[:] = 1.4, 1.7, 1.5, 0.4
    step = b.stepper()
    for _ in range(30000):
        a.step()
        step()
    assert a.last.wheel_speed == b.last.wheel_speed and a.last.pose == b.last.pose
    b.step(70000)
    assert b.last.wheel_speed[0] == pytest.approx(6.0, abs=SETTLED_ABS)
    assert b.last.joint_angle[2] == pytest.approx(1.5, abs=SETTLED_ABS)
    with pytest.raises(mobarm.ParameterError, match="command_level = 'torque'"):
        b.command_level = "torque"
    with pytest.raises(mobarm.ParameterError, match="n = -1"):
        b.step(-1)


def test_task_level_from_python_reaches_the_point_and_flags_unreachable_ones():
    robot = mobarm.MobileManipulator()
    robot.command_level = "task"
    cmd = robot.command
    cmd.twist[:] = 0.1, 0.0
    cmd.tool_point[:] = 0.10, 0.05, 0.10
    robot.step(50000)
    assert robot.last.tool_arm == pytest.approx([0.10, 0.05, 0.10], abs=SETTLED_ABS)
    assert robot.last.twist[0] == pytest.approx(0.1, abs=SETTLED_ABS)
    cmd.tool_point[:] = 2.0, 0.0, 0.0
    robot.step(10)
    assert robot.last.faults & mobarm.FAULT_COMMAND_UNREACHABLE


def test_stepper_refuses_while_another_thread_runs_the_object():
    robot = mobarm.MobileManipulator()
    step = robot.stepper()
    started = threading.Event()
    worker = threading.Thread(target=lambda: (started.set(), robot.run(duration_s=500.0, decimation=100000)))
    worker.start()
    started.wait()
    refused = False
    while worker.is_alive() and not refused:
        try:
            step()
        except RuntimeError as e:
            refused = "in use by another thread" in str(e)
    worker.join()
    assert refused

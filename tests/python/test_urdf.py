# SPDX-License-Identifier: BSD-3-Clause
"""The URDF: loaded by yourdfpy (an independent URDF library), its forward kinematics is the
closed form for every named arm set, the four-bar closes, and check_urdf accepts it."""
import math
import shutil
import subprocess

import numpy as np
import pytest

import mobarm
from mobarm import urdf
from tolerances import CLOSED_FORM_REL, FEW_ROUNDINGS

yourdfpy = pytest.importorskip("yourdfpy")


def scenario_for(arm_set: str) -> dict:
    """The paper scenario with the arm lengths of `arm_set` (the sets differ in h1 and l5 only),
    read back from the set's own forward kinematics at theta = (pi/2, pi/2, pi/2)."""
    base = mobarm.load_scenario("paper")
    x, _, z = mobarm.ArmKinematics(arm_set).forward_joint(np.array([[math.pi / 2] * 3]))[0]
    h1 = z - base["arm.l2"]
    l5 = x - base["arm.l0"] - base["arm.l3"] - base["arm.l1"]
    # No arm targets: the paper's are out of reach of some sets, and the URDF does not need them.
    return mobarm.load_scenario("paper", arm__h1=float(h1), arm__l5=float(l5), arm_targets=[])


@pytest.mark.parametrize("arm_set", mobarm.ARM_PARAMETER_SETS)
def test_the_urdf_forward_kinematics_is_the_closed_form(tmp_path, arm_set):
    s = scenario_for(arm_set)
    path = tmp_path / "robot.urdf"
    path.write_text(urdf.urdf(s))
    robot = yourdfpy.URDF.load(str(path), load_meshes=False, build_scene_graph=True)
    arm = mobarm.ArmKinematics(arm_set)
    rng = np.random.default_rng(7)
    model = urdf.robot_model(s)
    worst = closure = drawn = 0.0
    done = 0
    while done < 1000:
        q = rng.uniform(s["arm.servo_min"], s["arm.servo_max"])
        tool = arm.forward(q[None, :])[0]
        if np.isnan(tool).any():  # the four-bar cannot be assembled there: not admissible
            continue
        pose = rng.uniform([-5, -5, -math.pi], [5, 5, math.pi])
        positions = urdf.joint_positions(s, pose, (0.0, 0.0), q)
        robot.update_cfg({k: positions[k] for k in robot.actuated_joint_names})
        in_arm = robot.get_transform("tool", "arm_frame")[:3, 3]
        in_world = robot.get_transform("tool", "world")[:3, 3]
        c, sn = math.cos(pose[2]), math.sin(pose[2])
        p = np.array(s["mount_m"]) + tool
        world = np.array([pose[0] + c * p[0] - sn * p[1], pose[1] + sn * p[0] + c * p[1], p[2]])
        worst = max(worst, np.abs(in_arm - tool).max(), np.abs(in_world - world).max())
        rod_end = robot.get_transform("rod", "link3") @ np.array([0.0, s["arm.l4"], 0.0, 1.0])
        closure = max(closure, np.abs(rod_end[:3] - [0.0, -s["arm.l3_outer"], 0.0]).max())
        # The link poses mobarm draws (the replay, the animation) are yourdfpy's.
        ours = model.link_transforms(positions)
        drawn = max(drawn, max(np.abs(ours[link.name][0] - robot.get_transform(link.name, "world")).max()
                               for link in model.links))
        done += 1
    assert worst < 1e-9, worst
    assert closure < 1e-9, closure
    assert drawn < CLOSED_FORM_REL, drawn


def test_a_different_arm_set_gives_a_different_urdf():
    assert urdf.urdf(scenario_for("fig30")) != urdf.urdf(scenario_for("default"))


def test_check_urdf_accepts_it(tmp_path):
    if shutil.which("check_urdf") is None:
        pytest.fail("check_urdf not found: make test installs liburdfdom-tools")
    path = tmp_path / "robot.urdf"
    path.write_text(urdf.urdf("paper"))
    done = subprocess.run(["check_urdf", str(path)], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "robot name is: mobarm" in done.stdout


def test_joint_positions_take_arrays_and_name_bad_values():
    rng = np.random.default_rng(3)
    s = mobarm.load_scenario("paper")
    q = rng.uniform(s["arm.servo_min"], s["arm.servo_max"], size=(400, 3))
    q = q[~np.isnan(mobarm.ArmKinematics("default").forward(q)).any(axis=1)][:50]
    pose = rng.uniform(-1, 1, size=(50, 3))
    many = urdf.joint_positions(s, pose, np.zeros((50, 2)), q)
    for k in (0, 17, 49):
        one = urdf.joint_positions(s, pose[k], (0.0, 0.0), q[k])
        for name, value in one.items():
            assert many[name][k] == pytest.approx(value, abs=FEW_ROUNDINGS, nan_ok=True), name
    bad = q.copy()
    bad[7, 2] = np.nan
    with pytest.raises(ValueError, match=r"servo_angles\[7, 2\] = nan"):
        urdf.joint_positions(s, pose, np.zeros((50, 2)), bad)
    with pytest.raises(ValueError, match=r"pose\[1\]"):
        urdf.joint_positions(s, (0.0, float("inf"), 0.0))
    unreachable = q.copy()
    unreachable[9] = (1.5, 0.3, 0.1)
    with pytest.raises(mobarm.UnreachableError, match=r"servo_angles\[9\] = \(1.5, 0.3, 0.1\)"):
        urdf.joint_positions(s, pose, np.zeros((50, 2)), unreachable)
    with pytest.raises(ValueError, match="servo_angles: expected 3 values"):
        urdf.joint_positions(s, servo_angles=(1.0, 2.0))

# SPDX-License-Identifier: BSD-3-Clause
"""mobarm replay --bag: the simulated robot driven by a bag's commands against the bag's log.

A bag written by mobarm at every tick holds the commands and what the robot did, so the replay on
the same scenario gives back every signal to rounding (the exact model is the twin of itself);
on a robot whose wheel differs by 10 % the wheel signals' errors grow by orders of magnitude (the
check sees a model mismatch); a SQLite3 copy of the bag replays identically."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import mobarm
from mobarm.replay import ReplayError, replay

pytest.importorskip("rosbags")
pytest.importorskip("mcap")

from rosbags.rosbag2 import StoragePlugin, Writer  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402
from tolerances import CLOSED_FORM_REL

STORE = get_typestore(Stores.ROS2_HUMBLE)
# A short drive, a push, then the arm's three targets: every command and every signal moves.  The
# wheel gains are the robot's own (its firmware's), not re-derived from whichever plant is given.
SCENARIO = {"waypoints": [[0.0, 0.0], [0.02, 0.0]], "duration_s": 4.5, "pushes": [[0.3, 0.02, -0.01]],
            "wheel_gains.kc": 0.553, "wheel_gains.ti_s": 0.527}
SIGNALS = ["odom.x", "odom.y", "odom.yaw", "odom.v", "odom.omega", "theta1.position", "theta2.position",
           "theta3.position", "gripper.position", "wheel_right.position", "wheel_left.position",
           "wheel_right.velocity", "wheel_left.velocity"]


@pytest.fixture(scope="module")
def run_bag(tmp_path_factory):
    scenario = mobarm.load_scenario("paper", **SCENARIO)
    result = mobarm.run(scenario, decimation=1)
    assert result.summary["final_mode"] == "done"
    path = tmp_path_factory.mktemp("replay") / "run.mcap"
    result.to_mcap(path)
    return scenario, path


def test_a_run_replays_on_its_own_robot_to_rounding(run_bag):
    scenario, bag = run_bag
    report = replay(bag, scenario)
    errors = {e.name: e for e in report.errors}
    assert list(errors) == SIGNALS
    for name, e in errors.items():
        assert e.samples == 45_000, name
        # Rounding: the twist from angle increments over one tick, the rest to a few ulp.
        tolerance = 1e-10 if name in ("odom.v", "odom.omega") else 1e-12
        assert e.max_error <= tolerance * max(e.log_rms, 1.0), (name, e)
    moved = {name: np.ptp(report.series[name][1]) for name in SIGNALS if name != "gripper.position"}
    assert all(v > 1e-3 for v in moved.values()), moved  # every signal was exercised (the gripper holds)


def test_a_different_wheel_shows_in_the_wheel_signals(run_bag):
    scenario, bag = run_bag
    exact = {e.name: e for e in replay(bag, scenario).errors}
    wrong = {e.name: e for e in replay(bag, {**scenario, "wheel.b0": scenario["wheel.b0"] * 1.1}).errors}
    for name in ("wheel_right.velocity", "wheel_left.velocity", "odom.v", "odom.x"):
        assert wrong[name].rms_error > 1e4 * max(exact[name].rms_error, 1e-16), name
        assert wrong[name].rms_error > 1e-4 * wrong[name].log_rms, name
    for name in ("theta1.position", "theta2.position"):  # the arm is not the wheel
        assert wrong[name].max_error <= CLOSED_FORM_REL


def _to_sqlite(bag, folder, drop=()):
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader, Writer(folder, version=8, storage_plugin=StoragePlugin.SQLITE3) as w:
        conns = {c.topic: w.add_connection(c.topic, c.msgtype, typestore=STORE)
                 for c in reader.connections if c.topic not in drop}
        for c, ns, raw in reader.messages(connections=[c for c in reader.connections if c.topic in conns]):
            w.write(conns[c.topic], ns, raw)
    return folder


def test_a_sqlite3_copy_replays_identically_through_the_cli(run_bag, tmp_path):
    scenario, bag = run_bag
    folder = _to_sqlite(bag, tmp_path / "copy")
    a = {e.name: e.max_error for e in replay(bag, scenario).errors}
    b = {e.name: e.max_error for e in replay(folder, scenario).errors}
    assert a == b
    toml = tmp_path / "robot.toml"
    toml.write_text('preset = "paper"\nwaypoints = [[0.0, 0.0], [0.02, 0.0]]\nduration_s = 4.5\n'
                    '[wheel_gains]\nkc = 0.553\nti_s = 0.527\n')
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-m", "mobarm", "replay", "--bag", str(folder), "--scenario", str(toml),
                           "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "wheel_right.velocity" in done.stdout
    rows = (out / "copy_replay.csv").read_text().splitlines()
    assert rows[0] == "signal,unit,rms_error,max_error,max_error_at_s,log_rms,samples"
    assert {r.split(",")[0] for r in rows[1:]} == set(SIGNALS)
    assert (out / "copy_replay.png").stat().st_size > 20_000


def test_without_arm_commands_the_arm_holds_and_shows_its_error(run_bag, tmp_path):
    scenario, bag = run_bag
    folder = _to_sqlite(bag, tmp_path / "no_arm", drop=("/arm_controller/commands",))
    errors = {e.name: e for e in replay(folder, scenario).errors}
    assert errors["theta2.position"].max_error > 0.05  # the log's arm moved, the replayed one held
    assert errors["wheel_right.velocity"].max_error < CLOSED_FORM_REL


@pytest.mark.parametrize("kwargs, drop, message", [
    ({"twist": "/base/cmd"}, (), r"no topic /base/cmd for the base commands \(topics: "),
    ({"twist": None, "arm": None}, (), r"no commands to replay"),
    ({}, ("/cmd_vel", "/arm_controller/commands"), r"no commands to replay: neither /cmd_vel nor "
                                                       r"/arm_controller/commands is in it"),
    ({}, ("/odom", "/joint_states"), r"nothing to compare with: no /odom and no /joint_states"),
    ({"arm": "/odom"}, (), r"topic /odom is nav_msgs/msg/Odometry: the arm commands are a "
                           r"std_msgs/msg/Float64MultiArray"),
])
def test_bags_that_cannot_be_replayed_say_why(run_bag, tmp_path, kwargs, drop, message):
    scenario, bag = run_bag
    folder = _to_sqlite(bag, tmp_path / "bag", drop=drop)
    with pytest.raises(ReplayError, match=message):
        replay(folder, scenario, **kwargs)
    out = tmp_path / "out"
    args = []
    for key in ("twist", "arm"):
        if key in kwargs:
            args += [f"--{key}", kwargs[key] or "none"]
    done = subprocess.run([sys.executable, "-m", "mobarm", "replay", "--bag", str(folder), *args, "--out", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 2
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert not out.exists()

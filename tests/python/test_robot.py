# SPDX-License-Identifier: BSD-3-Clause
import json
import subprocess
import sys

import numpy as np
import pytest

import mobarm
from conftest import interruptible
from tolerances import CLOSED_FORM_REL, TARGET_REACHED_M


@pytest.fixture(scope="module")
def paper():
    return mobarm.run("paper", decimation=100)


def test_paper_run_reproduces_the_scenario(paper):
    s = paper.summary
    assert 90 < s["switch_time_s"] < 100
    assert all(e < TARGET_REACHED_M for e in s["target_error_m"])
    assert s["final_mode"] == "done"
    assert s["final_distance_to_goal_m"] == pytest.approx(1.0, abs=0.02)  # the 100 s push is not recovered
    assert len(paper) == 12000


def test_results_are_zero_copy_views(paper):
    for name in mobarm.Result.SIGNALS:
        a = getattr(paper, name)
        assert not a.flags.owndata, name
        assert not a.flags.writeable, name
        assert a.shape[0] == len(paper)
    assert paper.pose.shape == (len(paper), 4)
    assert paper.as_dict()["pose"] is paper.pose


def test_python_and_cpp_runs_are_bit_identical(demo_binary, tmp_path):
    # The same scenario file and override through the C++ demo and through Python: the CSVs hold
    # every signal in round-trip form, so equal bytes mean bit-identical runs.
    path = tmp_path / "my.toml"
    path.write_text('preset = "paper"\nduration_s = 110.0\n[supervisor]\nrobust = true\n')
    subprocess.run([str(demo_binary), "--scenario", str(path), "--set", "base.v_max=0.3", "--out",
                    str(tmp_path / "cpp"), "--decimation", "100"], check=True, capture_output=True)
    scenario = mobarm.load_scenario(path, "base.v_max=0.3")
    assert scenario["base.v_max"] == 0.3 and scenario["duration_s"] == 110.0
    result = mobarm.run(scenario, decimation=100)
    result.to_csv(tmp_path / "py.csv")
    cpp = (tmp_path / "cpp" / "my_signals.csv").read_bytes()
    assert cpp == (tmp_path / "py.csv").read_bytes()
    table = np.loadtxt(tmp_path / "py.csv", delimiter=",", skiprows=1)
    assert table.shape == (len(result), sum(len(labels) for *_, labels in mobarm.signal_fields()))
    assert np.array_equal(table[:, 1], result.pose[:, 0])  # the text round-trips the doubles


def test_signal_schema_is_one_list():
    names = [name for name, *_ in mobarm.signal_fields()]
    assert tuple(names) == mobarm.Result.SIGNALS
    robot = mobarm.MobileManipulator("paper")
    robot.step()
    result = robot.run(duration_s=0.01)
    for name, unit, doc, labels in mobarm.signal_fields():
        column = getattr(result, name)
        width = 1 if column.ndim == 1 else column.shape[1]
        assert width == len(labels), name
        assert hasattr(robot.last, name), name
    assert isinstance(robot.last.mode, mobarm.Mode) and robot.last.mode == mobarm.Mode.driving


def test_step_from_python_matches_run():
    robot = mobarm.MobileManipulator("paper")
    for _ in range(1000):
        robot.step()
    s = robot.last
    reference = mobarm.run("paper", duration_s=0.1)
    assert s.pose[0] == reference.pose[-1, 0] and s.time == reference.time[-1]
    assert s.mode == mobarm.Mode.driving


def test_toml_override_round_trip(tmp_path):
    path = tmp_path / "fast.toml"
    path.write_text('preset = "battery"\nduration_s = 50.0\npushes = [[5.0, 0.5, 0.0]]\n[base]\nv_max = 0.25\n'
                    '[supervisor]\nrobust = true\n')
    scenario = mobarm.load_scenario(path)
    assert scenario["base.v_max"] == 0.25 and scenario["supervisor.robust"] is True
    assert scenario["voltage_limit_v"] == 8.4 and scenario["pushes"] == [[5.0, 0.5, 0.0]]
    assert scenario["name"] == "fast"  # results are filed under the file's name
    assert {**mobarm.MobileManipulator(scenario).scenario, "name": "fast"} == scenario
    again = mobarm.load_scenario("battery", duration_s=50.0, base__v_max=0.25, supervisor__robust=True,
                                 pushes=[[5.0, 0.5, 0.0]])
    again["name"] = scenario["name"]
    assert again == scenario


@pytest.mark.parametrize(
    "text, error, message",
    [
        ("[base]\nvmax = 1.0\n", mobarm.ScenarioError, "unknown scenario key 'base.vmax'"),
        ("[base]\nv_max = 'fast'\n", mobarm.ScenarioError, "'base.v_max' = 'fast'"),
        ("[base]\nv_max = -0.1\n", mobarm.ParameterError, "base.v_max = -0.1"),
        ("dt = 0.0\n", mobarm.ParameterError, "dt = 0"),
        ("waypoints = [[0.0, 0.0]]\n", mobarm.ParameterError, "waypoints has 1 points"),
        ("arm_targets = [[0.5, 0.0, 0.0]]\n", mobarm.UnreachableError, "arm_targets[0]: unreachable, triangle"),
        ("[servo]\ndelay_s = 0.01285\n", mobarm.ParameterError, "128.5"),
        ("[supervisor]\nrobust = 1\n", mobarm.ScenarioError, "expected true or false"),
        ("base.law = 'zigzag'\n", mobarm.ScenarioError, "'move_to_point'"),
        ("preset = 'moon'\n", mobarm.ScenarioError, "preset = 'moon'"),
        ("duration_s = \n", mobarm.ScenarioError, "not valid TOML"),
    ],
)
def test_bad_scenario_files(tmp_path, text, error, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(error) as info:
        mobarm.load_scenario(path)
    assert message in str(info.value)


def test_robot_plant_holds_on_nan():
    plant = mobarm.RobotPlant()
    plant.reset([0, 0, 0], [1.5, 1.5, 1.5, 1.5])
    cmd = [plant.servo_command_for(j, 1.5) for j in range(4)]
    for _ in range(100):
        assert plant.step([2.0, 2.0], cmd) == 0
    assert plant.step([float("nan"), 2.0], cmd) == mobarm.FAULT_NON_FINITE_INPUT
    assert np.isfinite(plant.wheel_speeds).all() and plant.faults & mobarm.FAULT_NON_FINITE_INPUT
    np.testing.assert_allclose(plant.joint_angles, 1.5, rtol=CLOSED_FORM_REL)


# The verification runs on a thread of its own beside the figures (cli/run.py): its report still
# comes whole, after the run's summary, and into its file.
def test_cli_run_with_verify_writes_the_report_it_prints(tmp_path):
    done = subprocess.run([sys.executable, "-m", "mobarm", "run", "paper", "--set", "duration_s=2", "--out",
                           str(tmp_path), "--verify"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    report = (tmp_path / "paper_verification.txt").read_text()
    assert report.startswith("Verification 1") and "Verification 3" in report
    assert report in done.stdout  # printed whole, after the run's summary
    assert done.stdout.index("scenario 'paper'") < done.stdout.index(report)
    assert (tmp_path / "fig13_14_wheel_speeds.png").stat().st_size > 0


def test_cli_run_writes_every_file(tmp_path):
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-m", "mobarm", "run", "paper", "--out", str(out), "--decimation", "200",
                           "--animate", "robot.gif"], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    for name in ["paper_signals.csv", "paper_signals.npz", "paper_summary.json", "fig13_14_wheel_speeds.png",
                 "fig15_17_joint_angles.png", "fig18_disturbance.png", "base_path.png", "tool_path_3d.png",
                 "arm_phase_3d.png", "robot.gif"]:
        assert (out / name).stat().st_size > 0, name
    data = np.load(out / "paper_signals.npz")
    # The animation is time-warped: at least a third of its frames show the arm phase (the records
    # in the arm mode), read back from the frame times the GIF carries.
    from PIL import Image

    with Image.open(out / "robot.gif") as gif:
        frames = json.loads(gif.info["comment"])["frame_times_s"]
        assert gif.n_frames == len(frames) == 240
    arm = data["time"][data["mode"] == int(mobarm.Mode.arm)]
    in_arm = [arm.min() <= t <= arm.max() for t in frames]
    assert sum(in_arm) >= len(frames) / 3, sum(in_arm)
    assert frames == sorted(frames) and frames[0] == 0.0 and frames[-1] == pytest.approx(data["time"][-1], abs=1e-6)
    assert data["pose"].shape[1] == 4
    header = (out / "paper_signals.csv").read_text().splitlines()[0]
    assert header.startswith("time_s,x_m,y_m")


@pytest.mark.parametrize("args, message", [
    (["run", "nowhere.toml"], "cannot read scenario file"),
    (["run", "moon"], "preset = 'moon'"),
    (["params", "paper", "extra"], "unrecognized arguments"),
    (["run", "paper", "--decimation", "0"], "--decimation 0: must lie in [1, 2**63 - 1]"),
])
def test_cli_bad_input_is_one_line_and_nonzero(tmp_path, args, message):
    done = subprocess.run([sys.executable, "-m", "mobarm", *args], capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode != 0
    assert message in done.stderr
    assert "Traceback" not in done.stderr


def test_cli_params_lists_every_key_with_units():
    done = subprocess.run([sys.executable, "-m", "mobarm", "params", "paper"], capture_output=True, text=True)
    assert done.returncode == 0
    for key, unit, _, source in mobarm.scenario_fields():
        assert key in done.stdout and source in done.stdout
    assert "base.v_max" in done.stdout and "m/s" in done.stdout


def test_params_is_the_cpp_table(demo_binary):
    # One table, printed by C++ for both the demo and the Python CLI.
    cpp = subprocess.run([str(demo_binary), "--params", "--set", "base.v_max=0.3"], capture_output=True, text=True)
    py = subprocess.run([sys.executable, "-m", "mobarm", "params", "paper", "--set", "base.v_max=0.3"],
                        capture_output=True, text=True)
    assert cpp.returncode == 0 and py.returncode == 0
    assert cpp.stdout == py.stdout and "0.3" in cpp.stdout


@pytest.mark.parametrize(
    "value, message",
    [("1e400", "expected a number"), ("'x'", "expected a number"), ("-5", "duration_s = -5"),
     ("true", "expected a number"), ("nan", "duration_s = nan"), ("5e-324", "duration_s = 4.94"),
     ("1e300", "duration_s = 1e+300")],
)
def test_set_rejects_bad_values_with_the_key(demo_binary, tmp_path, value, message):
    # 5e-324 s is below one tick and 1e300 s overflows a tick count: both refused, not run empty.
    done = subprocess.run([str(demo_binary), "--out", str(tmp_path), "--set", f"duration_s={value}"],
                          capture_output=True, text=True)
    assert done.returncode == 2 and message in done.stderr, done.stderr
    assert not list(tmp_path.iterdir())


def test_numpy_scalars_and_huge_ints_in_a_scenario_dict():
    scenario = mobarm.load_scenario("paper", base__v_max=np.float32(0.25), duration_s=np.int64(30))
    assert scenario["base.v_max"] == pytest.approx(0.25) and scenario["duration_s"] == 30.0
    with pytest.raises(mobarm.ScenarioError, match="fits a double"):
        mobarm.load_scenario("paper", duration_s=10**400)
    with pytest.raises(mobarm.ScenarioError, match="expected a number"):
        mobarm.load_scenario("paper", duration_s=np.bool_(True))


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"pushes": [[-1.0, 1.0, 0.0]]}, "pushes[].time_s = -1"),
        ({"pushes": [[float("nan"), 1.0, 0.0]]}, "pushes[].time_s = nan"),
        ({"supervisor__wheel_still_rad_s": -1.0}, "supervisor.wheel_still_rad_s = -1"),
        ({"voltage_limit_v": 0.0}, "voltage_limit_v = 0"),
        ({"arm__servo_min": [0.0, 2.0, 0.0], "arm__servo_max": [3.1, 1.0, 3.1]}, "arm.servo_range[theta2]"),
        ({"arm__home": [1.5, 1.5, 0.1]}, "arm.home[theta3_0]"),
        ({"arm__l2": float("inf")}, "arm.l2 = inf"),
        ({"wheel__a0": -12.91}, "wheel.a0 = -12.91"),
        ({"servo__time_constant_s": 0.0}, "servo.time_constant_s = 0"),
        ({"drive__half_track_m": -0.24}, "half_track_m = -0.24"),
        ({"wheel_gains__kc": -1.0}, "wheel_gains.kc = -1"),
        ({"base__law": "polar_pose", "base__polar_k_beta": 0.5}, "base.polar_k_beta = 0.5"),
        ({"servo__delay_s": 0.03}, "capacity 256"),
    ],
)
def test_every_bad_parameter_is_named(overrides, message):
    with pytest.raises(mobarm.ParameterError) as info:
        mobarm.load_scenario("paper", **overrides)
    assert message in str(info.value)


def test_bad_controller_and_discretization_input():
    with pytest.raises(mobarm.ParameterError, match="kc = -1"):
        mobarm.PiController(kc=-1.0, ti_s=1.0, dt=1e-4)
    with pytest.raises(mobarm.ParameterError, match="output_limits"):
        mobarm.PiController(kc=1.0, ti_s=1.0, dt=1e-4, output_min=2.0, output_max=1.0)
    a, b, c, d = mobarm.tf2ss([1.0], [1.0, 1.0])
    with pytest.raises(mobarm.ParameterError, match="prewarp_frequency"):
        mobarm.c2d(a, b, c, d, 0.01, method="tustin", prewarp_frequency=1000.0)
    with pytest.raises(ValueError, match="method = 'euler'"):
        mobarm.c2d(a, b, c, d, 0.01, method="euler")


def test_run_batch_stacks_and_accepts_an_executor():
    from concurrent.futures import ThreadPoolExecutor

    scenarios = [mobarm.load_scenario("paper", duration_s=5.0, base__v_max=v) for v in (0.3, 0.4)]
    with ThreadPoolExecutor(max_workers=2) as pool:
        batch = mobarm.run_batch(scenarios, decimation=100, executor=pool)
    assert batch["pose"].shape == (2, 500, 4)
    for i, s in enumerate(scenarios):
        single = mobarm.run(s, decimation=100)
        assert np.array_equal(batch["pose"][i], single.pose)


def test_plant_refuses_bad_joint_and_reports_a_nan_reset():
    plant = mobarm.RobotPlant()
    assert plant.servo_command_for(np.int64(2), 1.5) == pytest.approx(plant.servo_command_for(2, 1.5))
    for joint in (-1, 4, 100):
        with pytest.raises(mobarm.ParameterError, match=f"joint = {joint}"):
            plant.servo_command_for(joint, 1.0)
    plant.reset([float("nan"), 0.0, 0.0], [1.5, 1.5, 1.5, 1.5])
    assert plant.faults & mobarm.FAULT_NON_FINITE_STATE
    assert plant.step([1.0, 1.0], [1000.0] * 4) & mobarm.FAULT_NON_FINITE_STATE


def test_one_object_from_two_threads_is_refused_not_corrupted():
    import threading

    robot = mobarm.MobileManipulator("paper")
    done = threading.Event()
    worker = threading.Thread(target=lambda: (robot.run(duration_s=2000.0, decimation=10000), done.set()))
    worker.start()
    errors = 0
    while not done.is_set() and errors == 0:
        try:
            robot.step()
        except RuntimeError as e:
            assert "in use by another thread" in str(e)
            errors += 1
    worker.join()
    assert errors == 1 or done.is_set()
    assert errors == 1, "the run finished before the second call could be tried"


def test_ctrl_c_stops_a_long_run_promptly():
    import time

    code = interruptible("import os, signal, threading, mobarm\n"
            "threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT)).start()\n"
            "mobarm.run('paper', duration_s=1e5, decimation=100000)\n")
    start = time.monotonic()
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    elapsed = time.monotonic() - start
    assert done.returncode != 0 and "KeyboardInterrupt" in done.stderr
    assert elapsed < 30, f"took {elapsed:.1f} s to stop (the run alone is ~300 s)"

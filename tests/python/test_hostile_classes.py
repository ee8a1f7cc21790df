# SPDX-License-Identifier: BSD-3-Clause
"""Hostile input by class, on every surface: an error names the parameter the user typed (never a
derived quantity), an argument of the wrong shape is refused, a path is checked before work starts,
a non-finite command never latches, and the task environments hold to the same rules (the rest:
test_hostile_outputs.py)."""
import os
import signal
import subprocess
import sys

import numpy as np
import pytest

import mobarm
from conftest import interruptible

# --------------------------------------------------------------------------------------------
# Errors name what the user typed.

DERIVED = [
    ({"wheel.a1": 1e300}, "wheel.a1"),
    ({"wheel.a0": 1e300}, "wheel.a0"),
    ({"servo.time_constant_s": 5e-324}, "servo.time_constant_s"),
    ({"servo.time_constant_s": 1e-310}, "servo.time_constant_s"),
    ({"servo.gain": 1e-310}, "servo.gain"),
    ({"servo_closed_loop_time_constant_s": 1e-320, "servo.delay_s": 0.0}, "servo"),
]


@pytest.mark.parametrize("fields,name", DERIVED, ids=[str(f) for f, _ in DERIVED])
def test_an_overflowing_coefficient_is_named_as_the_user_typed_it(fields, name):
    overrides = {k.replace(".", "__"): v for k, v in fields.items()}
    with pytest.raises(ValueError) as info:
        mobarm.load_scenario("paper", **overrides)
    message = str(info.value)
    assert name in message, message
    for derived in ("Ad =", "Bd =", "Cd =", "Dd =", "A =", "kc (", "I - A*dt/2"):
        assert not message.startswith(derived) and f" {derived}" not in message, message


def test_c2d_names_its_inputs_not_the_discretised_matrices():
    with pytest.raises(mobarm.ParameterError, match=r"^A \(its largest \|entry\|\) = 1e\+300"):
        mobarm.c2d([[1e300]], [[1.0]], [[1.0]], [[0.0]], dt=1.0)
    with pytest.raises(mobarm.ParameterError, match="method = 3: expected 'zoh', 'tustin' or 'bilinear'"):
        mobarm.c2d([[-1.0]], [[1.0]], [[1.0]], [[0.0]], dt=0.1, method=3)


@pytest.mark.parametrize("value", [np.array([1e-4]), np.array([[1e-4]]), [1e-4], np.zeros((0,))])
def test_one_number_is_never_taken_from_an_array(value):
    with pytest.raises(mobarm.ParameterError, match="dt = "):
        mobarm.c2d([[-1.0]], [[1.0]], [[1.0]], [[0.0]], dt=value)
    with pytest.raises(mobarm.ParameterError, match="delay_s = "):
        mobarm.pade(value, 2)
    assert mobarm.pade(np.float64(0.01), np.int64(2))  # numpy scalars are numbers


@pytest.mark.parametrize("call,message", [
    (lambda: mobarm.tf2ss("41.83", [1, 8.7, 12.9]), "num = '41.83': expected a sequence of numbers"),
    (lambda: mobarm.tf2ss([[41.83]], [1, 8.7, 12.9]), r"num = \[\[41.83\]\]: expected one dimension \(got 2\)"),
    (lambda: mobarm.tf2ss([41.83], [1 + 1j, 8.7, 12.9]), "den = .*: expected an array of real numbers"),
    (lambda: mobarm.c2d(np.zeros((1, 1, 1)), [[1.0]], [[1.0]], [[0.0]], dt=0.1), "A = .*two dimensions"),
    (lambda: mobarm.c2d([[-1.0]], "B", [[1.0]], [[0.0]], dt=0.1), "B = 'B'"),
    (lambda: mobarm.RobotPlant("paper").step([1.0, 2.0, 3.0], [0.0] * 4), "voltages"),
    (lambda: mobarm.RobotPlant("paper").step([1.0, 2.0], np.zeros((2, 4))), "servo_commands"),
])
def test_an_argument_of_the_wrong_shape_or_kind_is_refused_naming_it(call, message):
    with pytest.raises(mobarm.ParameterError, match=message):
        call()


# --------------------------------------------------------------------------------------------
# Paths are checked before any work.

@pytest.fixture(scope="module")
def short_run():
    return mobarm.run("paper", duration_s=0.05, decimation=10)


def bad_paths(tmp_path):
    fifo = tmp_path / "fifo.csv"
    os.mkfifo(fifo)
    folder = tmp_path / "folder.csv"
    folder.mkdir()
    return [("", "empty"), (str(folder), "is a directory"), (str(fifo), "not a regular file"),
            (str(tmp_path / "missing" / "x.csv"), "does not exist"), (3, "expected a file path")]


def test_every_file_writer_checks_its_path_first(tmp_path, short_run):
    writers = [
        lambda p: short_run.to_csv(p), lambda p: short_run.to_npz(p),
        lambda p: mobarm.sysid.simulate_log(p, "servo", duration_s=1e4),  # refused before 10^8 ticks run
    ]
    for path, message in bad_paths(tmp_path):
        for write in writers:
            with pytest.raises(ValueError, match=message):
                write(path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fifo.csv", "folder.csv"]  # nothing left behind


# What each subcommand needs besides the path under test (every subcommand with a path option must
# be here: a new one without an entry fails the test below).
_CLI_REQUIRED = {"run": ["paper"], "log": ["--model", "wheel"], "urdf": [], "fmu": [], "identify": ["x.csv"],
                 "sweep": ["x.toml"], "replay": ["--bag", "x.mcap"], "analyse": [], "tune": [],
                 "hil": ["paper", "--port", "loopback"]}


def _cli_path_options():
    """(subcommand, option) for every option of the CLI whose value is a path it writes."""
    import argparse

    from mobarm.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, command in sub.choices.items():
        for action in command._actions:
            if getattr(action.type, "__name__", "") == "path":
                yield name, action.option_strings[0]


def test_every_cli_path_option_refuses_an_empty_path_naming_it(capsys):
    from mobarm.cli import main

    found = list(_cli_path_options())
    assert {c for c, _ in found} == set(_CLI_REQUIRED), "a subcommand with a path option needs an entry"
    assert ("tune", "--storage") in found and ("replay", "--out") in found and ("analyse", "--out") in found
    for command, option in found:
        with pytest.raises(SystemExit) as done:
            main([command, *_CLI_REQUIRED[command], option, ""])
        assert done.value.code == 2, (command, option)
        assert option in capsys.readouterr().err, (command, option)


def test_an_output_folder_that_is_a_file_is_refused(tmp_path, capsys):
    import mobarm.fmu
    from mobarm.cli import main

    (tmp_path / "file").write_text("x")
    with pytest.raises(SystemExit):
        main(["fmu", "--out", str(tmp_path / "file")])
    assert "exists and is not a directory" in capsys.readouterr().err
    with pytest.raises(ValueError, match="out = .*: exists and is not a directory"):
        mobarm.fmu.write_fmus(tmp_path / "file")


def test_importing_mobarm_leaves_the_umask_alone():
    code = "import os; os.umask(0o027); import mobarm, mobarm.sweeps, mobarm.fmu; print(oct(os.umask(0o027)))"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.stdout.strip() == "0o27", done.stderr


# --------------------------------------------------------------------------------------------
# Commands: a non-finite value never latches (the C++ suite covers every level and the batch).

def test_a_nan_twist_at_the_task_level_does_not_latch_the_wheel_loops():
    robot = mobarm.MobileManipulator("paper")
    robot.command_level = "task"
    cmd = robot.command
    cmd.twist[:] = (float("nan"), 0.0)
    robot.step(10)
    cmd.twist[:] = (0.0, 0.0)
    robot.step(20000)
    result = robot.run(duration_s=1.0, decimation=100)
    assert np.all(np.abs(result.twist[:, 0]) < 1e-6)
    assert np.all(np.isfinite(result.wheel_voltage))
    assert robot.last.faults & mobarm.FAULT_NON_FINITE_COMMAND


# --------------------------------------------------------------------------------------------
# Gymnasium.

def test_every_environment_option_is_checked_when_given():
    import mobarm.gym as mg

    for kwargs, message in [({"threads": -1}, "threads = -1"), ({"threads": 1.5}, "threads = 1.5"),
                            ({"scenario": 5}, "scenario = 5"), ({"max_stepz": 3}, "max_stepz = 3"),
                            ({"pushes": 1}, "pushes = 1"), ({"num_envs": 0}, "num_envs = 0")]:
        with pytest.raises(ValueError, match=message):
            mg.MobarmVectorEnv(**{"num_envs": 2, **kwargs})
    env = mg.MobarmEnv()
    for options, message in [("scenario", "options = 'scenario'"), ({"scenari": {}}, "unknown key 'scenari'"),
                             ({"scenario": 3}, r"options\['scenario'\] = 3"),
                             ({"scenario": "nowhere"}, "nowhere")]:
        with pytest.raises(ValueError, match=message):
            env.reset(options=options)


def test_a_preset_name_is_a_scenario_wherever_a_scenario_is_taken():
    import mobarm.gym as mg

    env = mg.MobarmEnv(task="goto")
    env.reset(seed=3, options={"scenario": "battery"})
    battery = mg.MobarmEnv(task="goto", scenario="battery")
    battery.reset(seed=3)
    action = np.full(6, 0.3, np.float32)
    assert np.array_equal(env.step(action)[0], battery.step(action)[0])


def test_native_vector_env_applies_reset_options_as_the_sync_vector_env():
    import gymnasium as gym

    import mobarm.gym as mg

    n = 3
    native = gym.make_vec(mg.ENV_IDS["reach"], num_envs=n, vectorization_mode="vector_entry_point")
    sync = gym.make_vec(mg.ENV_IDS["reach"], num_envs=n, vectorization_mode="sync")
    options = {"scenario": {"servo.time_constant_s": 0.05}}
    a, _ = native.reset(seed=5, options=options)
    b, _ = sync.reset(seed=5, options=dict(options))
    assert np.array_equal(a, b)
    rng = np.random.default_rng(1)
    for _ in range(30):
        action = rng.uniform(-1, 1, (n, 6)).astype(np.float32)
        ra, rb = native.step(action), sync.step(action)
        assert np.array_equal(ra[0], rb[0]) and np.array_equal(ra[1], rb[1])
    unchanged = gym.make_vec(mg.ENV_IDS["reach"], num_envs=n, vectorization_mode="vector_entry_point")
    unchanged.reset(seed=5)
    assert not np.array_equal(unchanged.step(action)[0], native.step(action)[0])


def test_task_episodes_inherit_no_push_unless_asked():
    import mobarm.gym as mg

    for pushes in (False, True):
        env = mg.MobarmEnv(task="goto", control_period_s=0.5, max_steps=30, pushes=pushes)
        env.reset(seed=1)
        xs = [env.step(np.zeros(6, np.float32))[0][:2] for _ in range(24)]  # 12 s, the paper's push at 10 s
        jumps = np.max(np.abs(np.diff(np.array(xs), axis=0)))
        assert (jumps > 0.5) == pushes, jumps


def test_ctrl_c_stops_a_long_vector_step_within_a_second():
    code = interruptible(
        "import os, signal, sys, threading, time\n"
        "import numpy as np, mobarm.gym as mg\n"
        "env = mg.MobarmVectorEnv(num_envs=64, task='goto', control_period_s=100.0, threads=2)\n"
        "env.reset(seed=0)\n"
        "sent = []\n"
        "threading.Timer(0.5, lambda: (sent.append(time.monotonic()), os.kill(os.getpid(), signal.SIGINT))).start()\n"
        "try:\n"
        "    env.step(np.zeros((64, 6), np.float32))\n"
        "except KeyboardInterrupt:\n"
        "    print('stopped_after', time.monotonic() - sent[0])\n"
        "    try:\n"
        "        env.step(np.zeros((64, 6), np.float32))\n"
        "    except ValueError as e:\n"
        "        print('refused', 'reset' in str(e))\n"
        "    env.reset()\n"
        "    sys.exit(0)\n"
        "sys.exit(3)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    lines = dict(line.split(" ", 1) for line in done.stdout.splitlines())
    assert float(lines["stopped_after"]) < 1.0
    assert lines["refused"] == "True"


def test_a_child_started_with_sigint_ignored_still_stops_on_ctrl_c():
    code = interruptible("import os, signal, mobarm\n"
                         "import threading; threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT)).start()\n"
                         "mobarm.run('paper', duration_s=1e5, decimation=100000)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    assert done.returncode != 0 and "KeyboardInterrupt" in done.stderr

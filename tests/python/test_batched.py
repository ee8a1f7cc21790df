# SPDX-License-Identifier: BSD-3-Clause
"""mobarm.BatchedRobotPlant against one RobotPlant per robot (the reference), at every instruction
level the CPU has, on one and two threads; and every bad argument it can be given."""
from __future__ import annotations

import threading

import numpy as np
import pytest

import mobarm
from tolerances import ENGINES_AGREE_REL

LEVELS = ("build", "x86-64-v3", "x86-64-v4")


def scenarios(n: int, seed: int = 3) -> list[dict]:
    """The paper's robot with its wheel, servo and drive parameters spread by up to 10 %."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        f = rng.uniform(0.9, 1.1, size=6)
        out.append(mobarm.load_scenario("paper", wheel__b0=41.83 * f[0], wheel__a1=8.699 * f[1],
                                        wheel__a0=12.91 * f[2], servo__gain=0.001 * f[3],
                                        servo__time_constant_s=0.0271 * f[4], drive__half_track_m=0.24 * f[5]))
    return out


def inputs(steps: int, n: int, seed: int = 5) -> tuple[np.ndarray, np.ndarray]:
    """Voltages that drive, turn and reverse, servo commands stepping through the range."""
    rng = np.random.default_rng(seed)
    t = np.arange(steps)[:, None] * 1e-4
    phase = rng.uniform(0, 6, size=(1, n))
    u = np.stack([20 * np.sin(3 * t + phase), 20 * np.cos(2 * t + phase)], axis=-1)
    c = np.stack([1000 * (1.5 + np.sin(5 * t + phase + j)) for j in range(4)], axis=-1)
    return u, c


def reference(scens: list[dict], u: np.ndarray, c: np.ndarray, pose, joints) -> dict[str, np.ndarray]:
    outs = []
    for i, s in enumerate(scens):
        plant = mobarm.RobotPlant(s)
        plant.reset(pose[i], joints[i])
        outs.append(plant.simulate(u[:, i], c[:, i]))
    return {k: np.stack([o[k] for o in outs], axis=1) for k in ("wheel_speeds", "wheel_angles", "joint_angles", "pose")}


def worst(a: dict, b: dict) -> float:
    return max(float(np.max(np.abs(a[k] - b[k]) / np.maximum(1.0, np.abs(b[k]))))
               for k in ("wheel_speeds", "wheel_angles", "joint_angles", "pose"))


@pytest.fixture(scope="module")
def case():
    n, steps = 70, 6000  # two batches of 64, the second with 6 robots and 58 padding lanes
    scens = scenarios(n)
    u, c = inputs(steps, n)
    rng = np.random.default_rng(7)
    pose = np.column_stack([rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.uniform(-3, 3, n)])
    joints = rng.uniform(1.2, 1.8, size=(n, 4))
    return scens, u, c, pose, joints, reference(scens, u, c, pose, joints)


def test_every_robot_equals_its_own_robot_plant_at_every_level_and_thread_count(case):
    scens, u, c, pose, joints, ref = case
    batch = mobarm.BatchedRobotPlant(scens)
    assert len(batch) == 70
    widest = batch.instruction_level
    assert widest in LEVELS
    tried = []
    for level in LEVELS:
        try:
            batch.select_instruction_level(level)
        except mobarm.ParameterError as e:
            assert "not supported by this CPU" in str(e)
            continue
        tried.append(level)
        assert batch.instruction_level == level
        for threads in (1, 2):
            batch.reset(pose, joints)
            out = batch.simulate(u, c, threads=threads)
            assert out["pose"].shape == (6000, 70, 4)
            assert worst(out, ref) < ENGINES_AGREE_REL, (level, threads)
            assert np.all(out["faults"] == 0)
    assert "build" in tried and widest in tried


def test_threads_split_the_robots_without_changing_a_bit(case):
    scens, u, c, pose, joints, _ = case
    batch = mobarm.BatchedRobotPlant(scens)
    batch.reset(pose, joints)
    one = batch.simulate(u, c, threads=1)
    batch.reset(pose, joints)
    two = batch.simulate(u, c, threads=np.int64(2))
    for k in ("wheel_speeds", "wheel_angles", "joint_angles", "pose"):
        assert np.array_equal(one[k], two[k])


def test_a_non_finite_input_flags_that_robot_only_and_holds_its_last_input(case):
    scens, u, c, pose, joints, ref = case
    u = u.copy()
    u[100, 5, 1] = np.nan
    batch = mobarm.BatchedRobotPlant(scens)
    batch.reset(pose, joints)
    out = batch.simulate(u, c)
    flagged = np.flatnonzero(out["faults"])
    assert list(flagged) == [5]
    assert out["faults"][5] == mobarm.FAULT_NON_FINITE_INPUT
    others = [i for i in range(70) if i != 5]
    assert worst({k: v[:, others] for k, v in out.items() if k != "faults"},
                 {k: v[:, others] for k, v in ref.items()}) < ENGINES_AGREE_REL
    plant = mobarm.RobotPlant(scens[5])
    plant.reset(pose[5], joints[5])
    alone = plant.simulate(u[:, 5], c[:, 5])
    assert np.max(np.abs(out["pose"][:, 5] - alone["pose"])) < ENGINES_AGREE_REL
    batch.reset(pose, joints)
    assert np.all(batch.faults == 0)


def test_a_non_finite_reset_freezes_that_robot_only():
    batch = mobarm.BatchedRobotPlant(["paper"] * 3)
    pose = np.zeros((3, 3))
    pose[1, 0] = np.inf
    batch.reset(pose, [1.5, 1.5, 1.5, 1.5])
    u, c = inputs(500, 3)
    out = batch.simulate(u, c)
    assert list(out["faults"]) == [0, mobarm.FAULT_NON_FINITE_STATE, 0]
    assert np.all(out["wheel_speeds"][:, 1] == 0) and np.any(out["wheel_speeds"][:, 0] != 0)


def test_cancel_stops_a_long_simulation():
    batch = mobarm.BatchedRobotPlant(["paper"] * 8)
    event = threading.Event()
    event.set()
    u, c = inputs(20_000, 8)
    with pytest.raises(mobarm.Cancelled):
        batch.simulate(u, c, cancel=event)


@pytest.mark.parametrize("bad, message", [
    ([], r"len\(scenarios\) = 0"),
    ("paper", "expected a list of scenarios"),
    ({"duration_s": 1.0}, "expected a list of scenarios"),
    (5, "expected a list of scenarios"),
    (["paper", "no-such-preset"], r"scenarios\[1\]"),
    (["paper", mobarm.load_scenario("paper", servo__delay_s=0.0064)], r"scenarios\[1\].*servo.delay_s"),
    (["paper", mobarm.load_scenario("paper", dt=2e-4)], r"scenarios\[1\].*dt"),
    (["paper", mobarm.load_scenario("paper", wheel__b0=1e308) | {"wheel.b0": float("nan")}], r"scenarios\[1\]"),
])
def test_bad_scenarios_are_refused_naming_the_robot(bad, message):
    with pytest.raises(mobarm.ParameterError, match=message):
        mobarm.BatchedRobotPlant(bad)


def test_too_many_robots_are_refused_before_anything_is_built():
    with pytest.raises(mobarm.ParameterError, match=r"len\(scenarios\) = 16385: must lie in \[1, 16384\]"):
        mobarm.BatchedRobotPlant(["paper"] * 16385)


def test_a_delay_that_differs_in_the_second_batch_is_refused():
    scens = ["paper"] * 64 + [mobarm.load_scenario("paper", servo__delay_s=0.0064)]
    with pytest.raises(mobarm.ParameterError, match=r"scenarios\[64\].*servo.delay_s"):
        mobarm.BatchedRobotPlant(scens)


@pytest.mark.parametrize("voltages, commands, message", [
    (np.zeros((10, 3, 3)), np.zeros((10, 3, 4)), "voltages"),
    (np.zeros((10, 4, 2)), np.zeros((10, 3, 4)), "voltages"),
    (np.zeros((10, 2)), np.zeros((10, 3, 4)), "voltages"),
    (np.zeros((10, 3, 2)), np.zeros((11, 3, 4)), "servo_commands steps"),
    (np.zeros((10, 3, 2), dtype=bool), np.zeros((10, 3, 4)), "dtype bool"),
    (np.zeros((10, 3, 2), dtype=complex), np.zeros((10, 3, 4)), "dtype complex"),
    (np.full((10, 3, 2), "1.0"), np.zeros((10, 3, 4)), "real numbers"),
    ("volts", np.zeros((10, 3, 4)), "voltages"),
])
def test_bad_simulate_arrays_are_refused_by_name(voltages, commands, message):
    batch = mobarm.BatchedRobotPlant(["paper"] * 3)
    with pytest.raises(mobarm.ParameterError, match=message):
        batch.simulate(voltages, commands)


@pytest.mark.parametrize("threads", [0, -1, 257, 1.5, True, "2", None, 2**70])
def test_bad_thread_counts_are_refused(threads):
    batch = mobarm.BatchedRobotPlant(["paper"] * 3)
    with pytest.raises(mobarm.ParameterError, match="threads"):
        batch.simulate(np.zeros((5, 3, 2)), np.zeros((5, 3, 4)), threads=threads)


def test_a_record_beyond_the_limit_is_refused_before_it_is_allocated():
    batch = mobarm.BatchedRobotPlant(["paper"] * 64)
    huge = np.broadcast_to(np.zeros(2), (10_000_000, 64, 2))  # a view: nothing of this size exists
    with pytest.raises(mobarm.ParameterError, match="record bytes"):
        batch.simulate(huge, np.broadcast_to(np.zeros(4), (10_000_000, 64, 4)))


@pytest.mark.parametrize("level", ["avx9", "", 3, None, b"build"])
def test_unknown_instruction_levels_are_refused(level):
    batch = mobarm.BatchedRobotPlant(["paper"])
    with pytest.raises(mobarm.ParameterError, match="instruction_level"):
        batch.select_instruction_level(level)


@pytest.mark.parametrize("pose, joints, message", [
    (np.zeros((2, 3)), np.zeros(4), "pose"),
    (np.zeros(2), np.zeros(4), "pose"),
    (np.zeros(3), np.zeros((3, 4)), "joint_angles"),
    (np.zeros(3), "home", "joint_angles"),
])
def test_bad_reset_rows_are_refused(pose, joints, message):
    batch = mobarm.BatchedRobotPlant(["paper"] * 4)
    with pytest.raises(mobarm.ParameterError, match=message):
        batch.reset(pose, joints)


# --- mobarm.BatchedRobot: the inner PI loops batched in front of the plants (setpoints level) ---

def loop_scenarios(n: int) -> list[dict]:
    """Spread robots; robot 1 saturates at 6 V, robot 2 reads its servos at unit gain, robots 3
    and 4 are pushed on their own ticks (two pushes in one tick for robot 3), robot 5's wheel laws
    read its encoders."""
    out = [{**s, "pushes": []} for s in scenarios(n, seed=11)]
    out[1]["voltage_limit_v"] = 6.0
    out[2]["servo_reading"] = "unit_gain"
    out[3]["pushes"] = [[0.1, 0.2, -0.1], [0.1, 0.0, 0.3], [0.25, -0.4, 0.0]]
    out[4]["pushes"] = [[0.0, 0.05, 0.05], [0.17, 0.1, 0.0]]
    out[5]["sensors.wheel_feedback"] = "encoder"
    return out


def references(steps: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(steps)[:, None] * 1e-4
    i = np.arange(n)[None, :]
    w = np.stack([40 * np.sin(3 * t + i), 30 * np.cos(2 * t + i)], axis=-1)
    q = np.stack([1.5 + 0.3 * np.sin(5 * t + i + j) for j in range(4)], axis=-1)
    return w, q


def loops_reference(scens: list[dict], w: np.ndarray, q: np.ndarray):
    """Each robot as a MobileManipulator at the setpoints level, stepped from Python; the record of
    tick k+1 holds the outputs after step k, with the pushes of tick k+1 (applied before its
    measurement) taken back out. Returns the outputs, the plant inputs, the starting poses
    (x, y, heading) and joint angles."""
    steps = w.shape[0]
    keys = ("wheel_speeds", "joint_angles", "pose", "voltages", "servo_commands")
    out = {k: np.zeros((steps, len(scens), width)) for k, width in zip(keys, (2, 4, 4, 2, 4))}
    starts, homes = [], []
    for i, s in enumerate(scens):
        pushed = {}
        for t, dx, dy in s["pushes"]:
            tick = round(t / s["dt"])
            pushed[tick] = np.add(pushed.get(tick, 0.0), [dx, dy])
        robot = mobarm.MobileManipulator(s)
        robot.command_level = "setpoints"
        cmd = robot.command
        for k in range(steps + 1):
            if k < steps:
                cmd.wheel_reference[:] = w[k, i]
                cmd.joint_reference[:] = q[k, i]
            robot.step()
            r = robot.last
            if k == 0:
                x, y = np.subtract(r.pose[:2], pushed.get(0, 0.0))
                starts.append([x, y, r.pose[3]])
                homes.append(list(r.joint_angle))
            else:
                out["wheel_speeds"][k - 1, i] = r.wheel_speed
                out["joint_angles"][k - 1, i] = r.joint_angle
                out["pose"][k - 1, i] = r.pose
                out["pose"][k - 1, i, :2] -= pushed.get(k, 0.0)
            if k < steps:
                out["voltages"][k, i] = r.wheel_voltage
                out["servo_commands"][k, i] = r.servo_command
    return out, np.array(starts), np.array(homes)


@pytest.fixture(scope="module")
def loops_case():
    scens = loop_scenarios(6)
    w, q = references(3000, 6)
    ref, starts, homes = loops_reference(scens, w, q)
    return scens, w, q, ref, starts, homes


def test_batched_loops_equal_mobile_manipulators_at_the_setpoints_level(loops_case):
    scens, w, q, ref, starts, homes = loops_case
    batch = mobarm.BatchedRobot(scens)
    assert len(batch) == 6
    for level in LEVELS:
        try:
            batch.select_instruction_level(level)
        except mobarm.ParameterError:
            continue
        for threads in (1, 2):
            batch.reset(starts, homes)
            out = batch.simulate(w, q, threads=threads)
            for k, v in ref.items():
                assert out[k].shape == v.shape
                assert np.max(np.abs(out[k] - v) / np.maximum(1.0, np.abs(v))) < ENGINES_AGREE_REL, (k, level)
            assert np.all(out["faults"] == 0)
    assert np.max(np.abs(out["voltages"][:, 1])) <= 6.0  # the limit held (and reached: below)
    assert np.isclose(np.max(np.abs(out["voltages"][:, 1])), 6.0)
    assert np.array_equal(out["servo_commands"][:, 2], q[:, 2])  # unit gain: the references themselves
    assert out["pose"][-1, 3, 1] != 0.0


def test_a_non_finite_reference_flags_that_robot_only(loops_case):
    scens, w, q, ref, starts, homes = loops_case
    w = w.copy()
    w[10, 4, 0] = np.nan
    batch = mobarm.BatchedRobot(scens)
    batch.reset(starts, homes)
    out = batch.simulate(w, q)
    assert list(np.flatnonzero(out["faults"])) == [4]
    assert out["faults"][4] == mobarm.FAULT_NON_FINITE_COMMAND
    others = [0, 1, 2, 3, 5]
    for k in ("pose", "voltages", "wheel_speeds"):
        assert np.max(np.abs(out[k][:, others] - ref[k][:, others]) / np.maximum(1.0, np.abs(ref[k][:, others]))) < ENGINES_AGREE_REL
    # Robot 4's NaN reference was not taken: its last finite references held for that tick (no
    # integrator took the NaN), exactly as if that tick had repeated the one before.
    assert np.all(np.isfinite(out["voltages"][:, 4])) and np.all(np.isfinite(out["wheel_speeds"][:, 4]))
    held = w.copy()
    held[10, 4] = held[9, 4]
    again = mobarm.BatchedRobot(scens)
    again.reset(starts, homes)
    expected = again.simulate(held, q)
    for k in ("pose", "voltages", "wheel_speeds"):
        assert np.array_equal(out[k][:, 4], expected[k][:, 4]), k


@pytest.mark.parametrize("change, message", [
    ({"supervisor.settle_time_s": -1.0}, r"scenarios\[1\].*supervisor.settle_time_s"),
    ({"servo.delay_s": 0.0064}, r"scenarios\[1\].*servo.delay_s"),
])
def test_batched_loops_refuse_what_they_do_not_model_naming_the_robot(change, message):
    with pytest.raises(mobarm.ParameterError, match=message):
        mobarm.BatchedRobot(["paper", {**mobarm.load_scenario("paper"), **change}])


@pytest.mark.parametrize("wheel, joint, message", [
    (np.zeros((10, 2, 3)), np.zeros((10, 2, 4)), "wheel_reference"),
    (np.zeros((10, 2, 2)), np.zeros((9, 2, 4)), "joint_reference steps"),
    (np.zeros((10, 2, 2)), np.zeros((10, 2, 4), dtype=complex), "joint_reference"),
])
def test_bad_reference_arrays_are_refused_by_name(wheel, joint, message):
    with pytest.raises(mobarm.ParameterError, match=message):
        mobarm.BatchedRobot(["paper"] * 2).simulate(wheel, joint)


def test_batched_loops_cancel():
    batch = mobarm.BatchedRobot(["paper"] * 3)
    event = threading.Event()
    event.set()
    with pytest.raises(mobarm.Cancelled):
        batch.simulate(np.zeros((20_000, 3, 2)), np.full((20_000, 3, 4), 1.5), cancel=event)


def test_decimation_keeps_every_dth_step_and_strided_inputs_are_read_in_place(case):
    scens, u, c, pose, joints, ref = case
    batch = mobarm.BatchedRobotPlant(scens)
    batch.reset(pose, joints)
    out = batch.simulate(u, c, decimation=7)
    assert out["pose"].shape == (858, 70, 4)  # steps 0, 7, ..., 5999
    for k in ("wheel_speeds", "wheel_angles", "joint_angles", "pose"):
        assert np.max(np.abs(out[k] - ref[k][::7]) / np.maximum(1.0, np.abs(ref[k][::7]))) < ENGINES_AGREE_REL
    # The same inputs as a Fortran-ordered copy, a reversed view of a reversed copy and big-endian
    # float32-exact values: equal results.
    batch.reset(pose, joints)
    contiguous = batch.simulate(u, c)
    for uu, cc in ((np.asfortranarray(u), np.asfortranarray(c)),
                   (np.ascontiguousarray(u[::-1])[::-1], np.ascontiguousarray(c[:, ::-1])[:, ::-1]),
                   (u.astype(">f8"), c.astype(">f8"))):
        batch.reset(pose, joints)
        again = batch.simulate(uu, cc)
        assert all(np.array_equal(again[k], contiguous[k]) for k in ("wheel_speeds", "pose"))
    one = mobarm.BatchedRobotPlant(["paper"] * 3)
    one.reset([0, 0, 0], [1.5] * 4)
    broadcast = one.simulate(np.broadcast_to([6.0, 5.0], (500, 3, 2)), np.broadcast_to(np.full(4, 1500.0), (500, 3, 4)))
    one.reset([0, 0, 0], [1.5] * 4)
    full = one.simulate(np.tile([6.0, 5.0], (500, 3, 1)), np.full((500, 3, 4), 1500.0))
    assert np.array_equal(broadcast["pose"], full["pose"])


@pytest.mark.parametrize("decimation", [0, -1, 1.5, True, "2", None, 2**70])
def test_bad_decimations_are_refused(decimation):
    for batch in (mobarm.BatchedRobotPlant(["paper"] * 2), mobarm.BatchedRobot(["paper"] * 2)):
        with pytest.raises(mobarm.ParameterError, match="decimation"):
            batch.simulate(np.zeros((5, 2, 2)), np.zeros((5, 2, 4)), decimation=decimation)


def test_a_huge_decimation_keeps_the_first_step_only():
    batch = mobarm.BatchedRobot(["paper"] * 2)
    batch.reset([0, 0, 0], [1.5] * 4)
    out = batch.simulate(np.ones((100, 2, 2)), np.full((100, 2, 4), 1.5), decimation=2**62)
    assert out["pose"].shape == (1, 2, 4) and out["voltages"].shape == (1, 2, 2)
    empty = batch.simulate(np.ones((0, 2, 2)), np.ones((0, 2, 4)))
    assert empty["pose"].shape == (0, 2, 4)


def test_the_monte_carlo_example_brackets_the_nominal_loop_of_a_mobile_manipulator(tmp_path):
    """examples/monte_carlo_batched.py on 96 robots (two batches): its nominal row is the paper's
    loop (gains derived by the scenario, not by the example) stepped by a MobileManipulator."""
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "examples" / "monte_carlo_batched.py"
    done = subprocess.run([sys.executable, str(script), "--robots", "96", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "monte_carlo.png").stat().st_size > 10_000
    rows = {cells[1].strip(): [float(x) for x in cells[2:6]]
            for cells in (line.split("|") for line in done.stdout.splitlines())
            if len(cells) == 7 and cells[2].strip()[:1].isdigit()}
    assert len(rows) == 4
    for nominal, p5, median, p95 in rows.values():
        assert p5 <= median <= p95 and p5 < p95  # the draw spreads the responses
    robot = mobarm.MobileManipulator("paper")
    robot.command_level = "setpoints"
    robot.command.wheel_reference[:] = 20.0, 20.0
    peak = 0.0
    for _ in range(30_000):
        robot.step()
        peak = max(peak, robot.last.wheel_speed[0])
    assert rows["wheel overshoot [%]"][0] == pytest.approx(100 * (peak - 20.0) / 20.0, abs=0.006)

# SPDX-License-Identifier: BSD-3-Clause
"""The arm along spatial paths: the profile against ruckig, the path's duration against toppra,
the closed loop on a line with and without the dead-time preview, the servo speed limit on every
tick, refusals at load, and the batched engine against the exact one."""
import math

import numpy as np
import pytest

import mobarm
from mobarm.paths import path_tracking
from tolerances import CLOSED_FORM_REL, ENGINES_AGREE_REL, FEW_ROUNDINGS, TARGET_REACHED_M

DT = 1e-4
A = (0.100, 0.050, 0.100)  # the paper's first target: where the line below starts
B = (0.100, -0.050, 0.100)  # 100 mm from it along -Y_a


def short_route(**overrides):
    """The paper robot with a 0.3 m drive, so that the arm starts after about 3 s."""
    s = mobarm.load_scenario("paper")
    s.update({"waypoints": [[0.0, 0.0], [0.3, 0.0]], "pushes": [], "duration_s": 12.0})
    s.update(overrides)
    return s


def test_profile_equals_ruckig_over_random_limits():
    ruckig = pytest.importorskip("ruckig")
    rng = np.random.default_rng(35)
    otg = ruckig.Ruckig(1)
    worst = 0.0
    for _ in range(1000):
        distance = 10 ** rng.uniform(-4, 0.5)
        v, a, j = 10 ** rng.uniform(-2, 1), 10 ** rng.uniform(-1, 2), 10 ** rng.uniform(0, 4)
        ours = mobarm.JerkLimitedProfile(distance, v, a, j)
        inp = ruckig.InputParameter(1)
        inp.current_position, inp.target_position = [0.0], [distance]
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [j]
        trajectory = ruckig.Trajectory(1)
        assert otg.calculate(inp, trajectory) in (ruckig.Result.Working, ruckig.Result.Finished)
        worst = max(worst, abs(ours.duration - trajectory.duration))
        # The same peaks: sampled on both, at the same times.
        times = np.linspace(0.0, ours.duration, 101)
        theirs = np.array([trajectory.at_time(t) for t in times])[:, :, 0]
        mine = ours.sample(times)
        assert np.max(np.abs(mine[:, 1])) == pytest.approx(np.max(np.abs(theirs[:, 1])), rel=1e-6, abs=CLOSED_FORM_REL)
        assert ours.peak_speed == pytest.approx(np.max(np.abs(theirs[:, 1])), rel=1e-3)
        assert np.max(np.abs(mine[:, 0] - theirs[:, 0])) <= 1e-9 * max(1.0, distance)
    assert worst <= DT  # within one tick (in fact to rounding)
    assert worst < 1e-9


def line_path(start, end, speed, acceleration, jerk):
    s = short_route()
    s.update({"arm_targets": [list(start)], "arm_path": [["line", *end]], "path.speed_m_s": speed,
              "path.acceleration_m_s2": acceleration, "path.jerk_m_s3": jerk})
    return s


def test_path_durations_against_toppra():
    toppra = pytest.importorskip("toppra")
    from toppra import algorithm, constraint

    toppra.setup_logging("WARNING")
    rng = np.random.default_rng(7)
    arm = mobarm.ArmKinematics()
    omega = mobarm.load_scenario("paper")["path.joint_speed_rad_s"]
    ratios = []
    while len(ratios) < 200:
        start, end = rng.uniform([0.06, -0.1, 0.0], [0.16, 0.1, 0.14], size=(2, 3))
        if not 0.03 < np.linalg.norm(end - start) < 0.15:
            continue
        speed, acceleration = 10 ** rng.uniform(-1.5, 0), 10 ** rng.uniform(-0.5, 1)
        try:
            path = mobarm.ArmPath(line_path(start, end, speed, acceleration, 1e5))
        except mobarm.UnreachableError:
            continue
        # The same path for toppra: the servo angles along it and the arc length as a fourth
        # coordinate, with the servos' speed limit and the tool's speed and acceleration limits.
        length = np.linalg.norm(end - start)
        grid = np.linspace(0.0, length, 400)
        points = start + np.outer(grid / length, end - start)
        angles, codes = arm.inverse_batch(points)
        assert np.all(codes == -1)
        coordinates = np.column_stack([angles[:, :3], grid])
        spline = toppra.SplineInterpolator(grid, coordinates)
        velocity = np.array([[-omega, omega]] * 3 + [[-speed, speed]])
        accel = np.array([[-1e6, 1e6]] * 3 + [[-acceleration, acceleration]])
        instance = algorithm.TOPPRA(
            [constraint.JointVelocityConstraint(velocity), constraint.JointAccelerationConstraint(accel)],
            spline, gridpoints=np.linspace(0.0, length, 1001))
        optimal = instance.compute_trajectory(0, 0)
        ratios.append(path.duration / optimal.duration)
    ratios = np.array(ratios)
    # Never shorter than the optimum (to toppra's discretisation), within 20 % of it.
    assert ratios.min() >= 0.995, ratios.min()
    assert ratios.max() <= 1.2, (ratios.max(), np.percentile(ratios, [50, 90, 99]))


def tool_error_on_line(preview):
    s = line_path(A, B, 0.05, 0.5, 20.0)
    s["path.preview"] = preview
    t = path_tracking(mobarm.run(s))
    return t, t.deviation, t.behind


def test_a_line_at_50_mm_s_with_and_without_preview():
    path, perpendicular, behind = tool_error_on_line(preview=False)
    assert path.lead_s == 0.0
    assert path.time[-1] == pytest.approx(path.duration_s, abs=DT)
    # The joint loops' velocity lag alone (tau_c + theta = 25.6 ms at 50 mm/s) puts the tool over a
    # millimetre behind the reference point.
    assert behind.max() > 1e-3
    path, perpendicular, behind = tool_error_on_line(preview=True)
    assert path.lead_s == pytest.approx(2 * 0.0128, rel=1e-9)
    assert behind.max() <= 0.2e-3, behind.max()
    assert perpendicular.max() <= 0.2e-3


def test_the_preview_extra_lengthens_the_lead_and_the_tool_runs_ahead_by_it():
    s = line_path(A, B, 0.05, 0.5, 20.0)
    s["path.preview_extra_s"] = 0.01
    path = path_tracking(mobarm.run(s))
    assert path.lead_s == pytest.approx(2 * 0.0128 + 0.01, rel=CLOSED_FORM_REL)
    # The model's joints lag by exactly the model's lag, so the extra 10 ms puts the tool ahead of
    # the schedule by 0.01 s x 50 mm/s = 0.5 mm while it cruises.
    direction = (np.asarray(B) - np.asarray(A)) / np.linalg.norm(np.asarray(B) - np.asarray(A))
    ahead = (path.tool - path.reference) @ direction
    cruising = ahead[len(ahead) // 3: 2 * len(ahead) // 3]
    assert np.median(cruising) == pytest.approx(0.5e-3, abs=0.1e-3)


def test_no_servo_exceeds_its_speed_limit_on_the_paper_scenario_with_paths():
    s = mobarm.load_scenario("paper")
    targets = s["arm_targets"]
    s["arm_targets"] = []
    s["arm_path"] = [["move", *t[:3]] for t in targets] + [["grip", 0.6], ["line", 0.02, 0.1, 0.09]]
    limit = s["path.joint_speed_rad_s"]
    result = mobarm.run(s)
    assert result.summary["final_mode"] == "done"
    speeds = np.abs(np.diff(result.joint_reference, axis=0)) / DT
    assert speeds.max() <= limit * (1 + 1e-9), speeds.max()
    # The servos' measured angles follow at the same speeds (the loop neither overshoots nor rings).
    measured = np.abs(np.diff(result.joint_angle, axis=0)) / DT
    assert measured.max() <= limit * 1.05, measured.max()
    # And the tool ends where the path does.
    assert np.linalg.norm(result.tool_arm[-1] - np.array([0.02, 0.1, 0.09])) < TARGET_REACHED_M


@pytest.mark.parametrize("rows, expected", [
    ([["line", 0.04, -0.09, 0.05]], ["arm_path[0]", "unreachable", "first at ("]),
    ([["arc", 0.035, 0.0, 0.05, 0.04, -0.09, 0.05]], ["arm_path[0]", "unreachable"]),
    ([["line", 0.1, 0.0, 0.1], ["via", 0.1, 0.0, 0.05, 0.2], ["line", 0.1, 0.05, 0.05]], ["arm_path[1] = 0.2"]),
    ([["arc", 0.05, 0.09, 0.05, 0.06, 0.09, 0.05]], ["collinear"]),
])
def test_an_unreachable_or_malformed_path_is_refused_at_load(rows, expected):
    s = mobarm.load_scenario("paper")
    s.update({"arm_targets": [[0.04, 0.09, 0.05]], "arm_path": rows})
    with pytest.raises(mobarm.ParameterError) as e:
        mobarm.load_scenario(_toml(s))
    for text in expected:
        assert text in str(e.value)


@pytest.mark.parametrize("row, expected", [
    (["spiral", 0.1, 0.0, 0.1], "unknown kind"),
    (["line", 0.1, 0.0], "3 numbers after 'line'"),
    ([0.1, 0.0, 0.1], "a row starting with a kind"),
    (["line", 0.1, "x", 0.1], "arm_path[0]"),
    (["dwell", -1.0], "arm_path[0] = -1"),
    (["line", 0.1, float("nan"), 0.1], "arm_path[0] = nan"),
])
def test_bad_rows_are_refused_naming_the_row(row, expected):
    with pytest.raises((mobarm.ScenarioError, mobarm.ParameterError)) as e:
        mobarm.load_scenario("paper", f"arm_path=[{_toml_row(row)}]")
    assert expected in str(e.value)


def _toml_row(row):
    row = [v for v in row if v is not None]  # a target's gripper left out

    def value(v):
        if isinstance(v, str):
            return f'"{v}"'
        return "nan" if isinstance(v, float) and math.isnan(v) else repr(v)
    return "[" + ", ".join(value(v) for v in row) + "]"


def _toml(s):
    import tempfile

    lines = ['preset = "paper"', f"arm_targets = [{', '.join(_toml_row(r) for r in s['arm_targets'])}]",
             f"arm_path = [{', '.join(_toml_row(r) for r in s['arm_path'])}]"]
    f = tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False)
    f.write("\n".join(lines) + "\n")
    f.close()
    return f.name


def test_paths_round_trip_through_dicts_and_files():
    s = mobarm.load_scenario("paper", 'arm_path=[["line", 0.1, 0.0, 0.1], ["dwell", 0.5], ["grip", 0.3], '
                                      '["arc", 0.11, 0.02, 0.1, 0.1, 0.04, 0.1], ["via", 0.1, 0.0, 0.08, 0.005], '
                                      '["line", 0.08, 0.0, 0.08], ["move", 0.1, 0.05, 0.1], '
                                      '["arc_centre", 0.1, 0.0, 0.2, 0.0, 0.0, 1.0, -0.5], ["grip_width", 0.02]]')
    assert s["arm_path"][0] == ["line", 0.1, 0.0, 0.1]
    assert s["arm_path"][3] == ["arc", 0.11, 0.02, 0.1, 0.1, 0.04, 0.1]
    assert s["arm_path"][7] == ["arc_centre", 0.1, 0.0, 0.2, 0.0, 0.0, 1.0, -0.5]
    assert s["arm_path"][8] == ["grip_width", 0.02]
    again = mobarm.load_scenario(_toml(s))
    assert again["arm_path"] == s["arm_path"]
    assert mobarm.PATH_SEGMENT_KINDS[1][:2] == ("line", 3)


def test_batched_engine_equals_the_exact_one_on_random_paths():
    rng = np.random.default_rng(64)
    scenarios = []
    while len(scenarios) < 64:
        end = rng.uniform([0.06, -0.08, 0.02], [0.14, 0.08, 0.12])
        via = rng.uniform([0.06, -0.08, 0.02], [0.14, 0.08, 0.12])
        s = short_route(duration_s=16.0, arm_targets=[])
        s["arm_path"] = [["via", *via, 0.004], ["line", *end], ["grip", float(rng.uniform(0.3, 1.5))]]
        try:
            mobarm.ArmPath(s)
        except (mobarm.UnreachableError, mobarm.ParameterError):
            continue
        scenarios.append(s)
    exact = mobarm.run_batch(scenarios, engine="exact", decimation=10)
    batched = mobarm.run_batch(scenarios, engine="batched", decimation=10)
    for name in ("joint_reference", "joint_angle", "tool_arm"):
        x, y = exact[name], batched[name]
        assert x.shape == y.shape and x.shape[0] == 64
        assert np.allclose(x, y, rtol=ENGINES_AGREE_REL, atol=FEW_ROUNDINGS), (name, np.max(np.abs(x - y)))
    # The paths ran: every robot's gripper reached its grip.
    grips = np.array([s["arm_path"][2][1] for s in scenarios])
    assert np.allclose(exact["joint_reference"][:, -1, 3], grips, atol=CLOSED_FORM_REL)


def test_the_paths_page_table_is_the_example_output(tmp_path):
    """docs/guide/paths.md's tracking table is the output of examples/draw_on_paper.py, and the
    line meets the issue's bars: over 1 mm behind without the preview, within 0.2 mm with it."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    out = subprocess.run([sys.executable, str(root / "examples" / "draw_on_paper.py"), "--out", str(tmp_path)],
                         check=True, capture_output=True, text=True).stdout
    page = (root / "docs" / "guide" / "paths.md").read_text()
    rows = [line for line in out.splitlines() if line.startswith("|")]
    assert len(rows) == 6
    for line in rows:
        assert line in page, f"docs/guide/paths.md out of date (run examples/draw_on_paper.py): {line}"
    no_preview, preview = (float(rows[k].split("|")[5]) for k in (2, 3))
    assert no_preview > 1.0 and preview <= 0.2
    assert (tmp_path / "drawing.png").stat().st_size > 10_000


def test_continuous_verification_of_a_path_run_converges_at_first_order():
    """The SUNDIALS reference runs the same path law (the controller's update between the
    continuous stretches): the fixed-step error still halves with the step."""
    s = short_route(waypoints=[[0.0, 0.0], [0.3, 0.2]], arm_targets=[], duration_s=10.0,
                    arm_path=[["move", 0.1, 0.05, 0.1], ["line", 0.1, -0.05, 0.1]])
    path = mobarm.ArmPath(s)
    report = mobarm.verify(s)
    lines = report[report.index("Convergence of the fixed-step error"):].splitlines()[2:6]
    orders = [float(line.split()[2]) for line in lines[1:]]
    assert all(0.9 <= order <= 1.1 for order in orders), report
    # The horizon reaches into the line (the switch at about 7.1 s, the move, then the line).
    switch = float(report[report.index("fixed-step core: ", report.index("Verification 3")):].split()[2])
    assert switch + path.motions[1]["start_s"] < s["duration_s"]


@pytest.mark.parametrize("value", [float("nan"), float("inf"), 1e308, -1e308])
@pytest.mark.parametrize("column", [1, 2, 3, 4, 5, 6, 7])
def test_hostile_coordinates_in_every_kind_are_refused_or_unreachable(value, column):
    for kind in ("move", "line", "arc", "arc_centre", "via", "grip", "grip_width"):
        count = dict((k, n) for k, n, _ in mobarm.PATH_SEGMENT_KINDS)[kind]
        row = [kind] + [0.1, 0.0, 0.1, 0.1, 0.02, 0.1][:count]
        if kind == "via":
            row[4] = 0.002
        if kind == "arc_centre":
            row = [kind, 0.1, 0.0, 0.2, 0.0, 0.0, 1.0, 0.5]
        if column >= len(row):
            continue
        row[column] = value
        rows = [row] + ([["line", 0.1, 0.05, 0.1]] if kind == "via" else [])
        s = mobarm.load_scenario("paper")
        s["arm_path"] = rows
        if kind == "arc_centre" and column in (4, 5, 6) and math.isfinite(value):
            # Any finite axis is a direction (scaled before it is normalised): a circle or a refusal.
            try:
                assert math.isfinite(mobarm.ArmPath(s).duration)
            except (mobarm.ParameterError, mobarm.ScenarioError) as e:
                assert "arm_path[0]" in str(e)
            continue
        with pytest.raises((mobarm.ParameterError, mobarm.ScenarioError)) as e:
            mobarm.ArmPath(s)
        assert "arm_path[0]" in str(e.value), (kind, str(e.value))


@pytest.mark.parametrize("key, value", [("path.speed_m_s", 0.0), ("path.acceleration_m_s2", -1.0),
                                        ("path.jerk_m_s3", float("inf")), ("path.joint_speed_rad_s", float("nan")),
                                        ("path.gripper_speed_rad_s", 5e-324 * 0),
                                        ("gripper.finger_length_m", 0.0), ("gripper.jaw_offset_m", -1e-3),
                                        ("gripper.jaw_offset_m", 0.025), ("gripper.parallel_angle_rad", float("inf")),
                                        ("gripper.servo_min_rad", float("nan")), ("gripper.servo_max_rad", -1.0),
                                        ("path.frame", "'floor'")])
def test_hostile_path_limits_are_refused_naming_the_key(key, value):
    with pytest.raises((mobarm.ParameterError, mobarm.ScenarioError)) as e:
        mobarm.load_scenario("paper", f"{key}={value if isinstance(value, str) else repr(value)}")
    assert key in str(e.value)


def test_tiny_and_huge_but_valid_numbers_give_a_finite_path():
    s = short_route(arm_targets=[[0.1, 0.05, 0.1]])
    s["arm_path"] = [["dwell", 5e-324], ["grip", 1.0], ["line", 0.1, 0.05 - 5e-324, 0.1]]
    s["path.jerk_m_s3"] = 1e308
    path = mobarm.ArmPath(s)
    assert math.isfinite(path.duration) and path.duration > 0
    # A path tracked from a decimated run is refused, naming the result.
    with pytest.raises(mobarm.ParameterError, match="decimation=1"):
        path_tracking(mobarm.run(s, decimation=10))


def test_an_arc_about_an_axis_keeps_its_radius_and_ends_at_the_angle():
    s = short_route(arm_targets=[list(A)])
    s["arm_path"] = [["arc_centre", 0.1, 0.0, 0.3, 0.0, 0.0, 2.0, math.pi / 2]]  # about the vertical through x = 0.1
    path = mobarm.ArmPath(s)
    tool = path.sample(np.linspace(0.0, path.duration, 400))["tool"]
    centre = np.array([0.1, 0.0, 0.1])
    assert np.max(np.abs(np.linalg.norm(tool - centre, axis=1) - 0.05)) < CLOSED_FORM_REL
    np.testing.assert_allclose(tool[-1], [0.05, 0.0, 0.1], atol=CLOSED_FORM_REL)
    # The same quarter circle as the three-point arc through its middle.
    middle = centre + 0.05 * np.array([-math.sin(math.pi / 4), math.cos(math.pi / 4), 0.0])
    s["arm_path"] = [["arc", *middle, 0.05, 0.0, 0.1]]
    other = mobarm.ArmPath(s)
    assert other.duration == pytest.approx(path.duration, rel=1e-9)
    np.testing.assert_allclose(other.sample(np.linspace(0.0, path.duration, 400))["tool"], tool, atol=1e-9)


def claw_width(angle, s):
    """The jaw opening from the claw's geometry, written out independently of the C++."""
    phi = np.asarray(angle) - s["gripper.parallel_angle_rad"]
    w = 2 * (s["gripper.jaw_offset_m"] + s["gripper.finger_length_m"] * np.sin(phi))
    closed = -math.asin(s["gripper.jaw_offset_m"] / s["gripper.finger_length_m"])
    return np.where(phi <= closed, 0.0, np.maximum(w, 0.0))


def test_open_approach_close_and_lift_as_one_motion():
    """A pick: the jaws open to 30 mm, the tool goes down 40 mm, the jaws close to 12 mm (the
    part's width), the tool lifts; the jaw opening follows the claw's geometry on every tick."""
    s = short_route(arm_targets=[[0.1, 0.0, 0.1]], duration_s=14.0)
    s["arm_path"] = [["grip_width", 0.030], ["line", 0.1, 0.0, 0.06], ["grip_width", 0.012], ["line", 0.1, 0.0, 0.1]]
    result = mobarm.run(s)
    assert result.summary["final_mode"] == "done"
    np.testing.assert_allclose(result.jaw_width, claw_width(result.joint_angle[:, 3], s), rtol=0, atol=FEW_ROUNDINGS)
    track = path_tracking(result)
    path = mobarm.ArmPath(s)
    reference = path.sample(track.time)
    starts = [m["start_s"] for m in path.motions] + [path.duration]
    # Each motion in turn: the jaws move only while the arm stands, the arm only while they hold.
    for k, (a, b) in enumerate(zip(starts, starts[1:])):
        inside = (track.time > a) & (track.time < b)
        width, tool = reference["jaw_width"][inside], reference["tool"][inside]
        if k in (0, 2):
            assert np.ptp(tool, axis=0).max() < CLOSED_FORM_REL and np.ptp(width) > 0.005
        else:
            assert np.ptp(width) < CLOSED_FORM_REL and np.ptp(tool[:, 2]) > 0.039
    assert reference["jaw_width"][-1] == pytest.approx(0.012, abs=CLOSED_FORM_REL)
    # The servo follows: the measured opening ends at the part's width.
    assert result.jaw_width[-1] == pytest.approx(0.012, abs=2e-4)
    # A width the claw cannot open to is refused, naming the row and the range.
    s["arm_path"][2] = ["grip_width", 0.07]
    with pytest.raises(mobarm.ParameterError, match=r"arm_path\[2\] = 0.07.*0.06"):
        mobarm.ArmPath(s)


def test_a_world_frame_path_is_the_arm_frame_path_of_the_stand_pose():
    s = short_route(arm_targets=[list(A)])
    s["mount_m"] = [0.02, -0.01, 0.03]
    x, y = s["waypoints"][-1]
    heading = math.atan2(s["waypoints"][-1][1] - s["waypoints"][-2][1], s["waypoints"][-1][0] - s["waypoints"][-2][0])
    c, si = math.cos(heading), math.sin(heading)
    m = np.array(s["mount_m"])

    def world(p):
        q = m + np.asarray(p)
        return [x + c * q[0] - si * q[1], y + si * q[0] + c * q[1], q[2]]

    arm_rows = [["line", *B], ["arc", 0.11, 0.0, 0.1, *A], ["grip_width", 0.02]]
    world_rows = [["line", *world(B)], ["arc", *world([0.11, 0.0, 0.1]), *world(A)], ["grip_width", 0.02]]
    in_arm = mobarm.ArmPath({**s, "arm_path": arm_rows})
    in_world = mobarm.ArmPath({**s, "arm_path": world_rows, "path.frame": "world"})
    times = np.linspace(0.0, in_arm.duration, 300)
    assert in_world.duration == pytest.approx(in_arm.duration, rel=CLOSED_FORM_REL)
    np.testing.assert_allclose(in_world.sample(times)["tool"], in_arm.sample(times)["tool"], atol=CLOSED_FORM_REL)
    # In the loop the tool draws at the world points, up to where the base stopped.
    result = mobarm.run({**s, "arm_path": world_rows, "path.frame": "world"})
    assert result.summary["final_mode"] == "done"
    stop = result.pose[np.argmax(result.mode >= 2)]
    stand_error = math.hypot(stop[0] - x, stop[1] - y) + abs(stop[2] - heading) * 0.2
    assert np.linalg.norm(result.tool_world[-1] - np.array(world(A))) < stand_error + 1e-3
    # A world point out of the stand pose's reach is refused at load, in the arm frame's words.
    with pytest.raises(mobarm.UnreachableError, match=r"arm_path\[0\]"):
        mobarm.ArmPath({**s, "arm_path": [["line", x + 1.0, y, 0.1]], "path.frame": "world"})

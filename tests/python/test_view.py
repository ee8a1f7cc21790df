# SPDX-License-Identifier: BSD-3-Clause
"""The 3D replay: one self-contained file, opened in headless Chromium (Debian's, driven by
Playwright) with the network cut off; scrubbed to the arm phase, the screenshots show the robot
drawn and moving, the page's link poses are the model's, and slow motion plays the arm phase at a
tenth of the speed."""
import io
import json
import re
import shutil

import numpy as np
import pytest

import mobarm
from mobarm import view

playwright = pytest.importorskip("playwright.sync_api")

CHROMIUM_ARGS = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist"]


@pytest.fixture(scope="module")
def paper():
    return mobarm.run("paper", decimation=10)


@pytest.fixture(scope="module")
def page_file(paper, tmp_path_factory):
    return paper.to_html(tmp_path_factory.mktemp("view") / "paper.html")


def test_the_page_is_one_file_under_20_mb_that_loads_nothing(page_file):
    text = page_file.read_text(encoding="utf-8")
    assert page_file.stat().st_size < 20e6
    # No element fetches anything: every script is inline, no stylesheet, image or frame links out.
    assert not re.search(r"<(script|link|img|iframe)\b[^>]*\b(src|href)=", text)
    assert "MeshCat.Viewer" in text and re.search(r"\nthree [0-9.]+ \(MIT\):", text)  # the bundle, its licences


def test_keyframes_cover_the_arm_phase_densely(paper):
    idx = view.keyframes(paper)
    (start, end), = view.arm_intervals(paper)
    t = paper.time[idx]
    in_arm = t[(t >= start) & (t <= end)]
    assert np.diff(in_arm).max() <= view.ARM_STEP_S + 1e-9
    # Outside the arm phase one every DRIVE_STEP_S, but for stretches where nothing moves (the
    # robot done after 100 s): thinned to their two ends.
    for k in np.flatnonzero(np.diff(t) > view.DRIVE_STEP_S + 1e-9):
        a, b = idx[k], idx[k + 1]
        assert np.ptp(paper.pose[a:b + 1, :2], axis=0).max() < 1e-5, (t[k], t[k + 1])
        assert np.ptp(paper.joint_angle[a:b + 1, :3], axis=0).max() < 1e-5, (t[k], t[k + 1])
    for push in paper.scenario["pushes"]:  # the jump itself is kept
        assert np.abs(t - push[0]).min() <= 0.001 + 1e-9
    assert idx[0] == 0 and idx[-1] == len(paper) - 1


def test_the_page_refuses_what_is_not_a_run(tmp_path):
    with pytest.raises(TypeError, match="result: expected a mobarm.Result"):
        view.replay_html({"time": [0.0]})
    with pytest.raises(TypeError, match="title: expected a string"):
        view.replay_html(mobarm.run("paper", duration_s=0.01), title=3)


def test_mobarm_run_view_writes_the_page_and_checks_the_name_first(tmp_path, capsys):
    from mobarm import cli

    out = tmp_path / "out"
    assert cli.main(["run", "paper", "--set", "duration_s=1", "--out", str(out), "--view", "x.gif"]) != 0
    assert "--view 'x.gif': expected a file name ending in .html" in capsys.readouterr().err
    assert not out.exists()
    assert cli.main(["run", "paper", "--set", "duration_s=1", "--out", str(out), "--view", "replay.html"]) == 0
    assert (out / "replay.html").stat().st_size > 500_000


def _pixels(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)


def _changed(a: np.ndarray, b: np.ndarray) -> float:
    """The share of pixels that differ visibly between two screenshots."""
    return float((np.abs(a - b).max(axis=2) > 24).mean())


def test_in_chromium_the_robot_is_drawn_and_the_arm_moves(paper, page_file):
    chromium = shutil.which("chromium")
    if chromium is None:
        pytest.fail("chromium not found: make test installs Debian's chromium")
    (arm_start, arm_end), = view.arm_intervals(paper)
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS)
        try:
            context = browser.new_context(viewport={"width": 960, "height": 640}, offline=True)
            fetched, errors = [], []
            context.route("**/*", lambda route: (route.continue_() if route.request.url.startswith("file:")
                                                 else (fetched.append(route.request.url), route.abort())))
            page = context.new_page()
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.goto(page_file.as_uri())
            page.wait_for_function("window.mobarm !== undefined")

            def scrub(t: float) -> np.ndarray:
                # Through the slider, as a user drags it; then wait for a rendered frame.
                page.eval_on_selector("#time", "(el, t) => { el.value = t; el.dispatchEvent(new Event('input')); }", t)
                page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
                return _pixels(page.screenshot())

            early = scrub(arm_start + 0.05)
            assert page.inner_text("#clock") == f"t = {float(page.eval_on_selector('#time', 'el => el.value')):.3f} s"
            assert page.inner_text("#mode").startswith("arm")
            late = scrub(arm_end - 0.05)
            # The base stands still in the arm phase and the camera follows it: what changes is the arm.
            assert _changed(early, late) > 0.002, "the arm does not move on screen"
            page.evaluate("() => mobarm.viewer.handle_command({type: 'set_property', path: '/meshcat/robot', "
                          "property: 'visible', value: false})")
            hidden = scrub(arm_end - 0.05)
            assert _changed(late, hidden) > 0.05, "the robot is not drawn"
            page.evaluate("() => mobarm.viewer.handle_command({type: 'set_property', path: '/meshcat/robot', "
                          "property: 'visible', value: true})")

            # The page's poses are the model's (the keyframes are exact; between them three.js interpolates).
            idx = view.keyframes(paper)
            k = idx[np.searchsorted(paper.time[idx], arm_start + 0.2)]
            poses = view.link_poses(paper, np.array([k]))
            scrub(float(np.round(paper.time[k], 6)))
            for link in ("link3", "crank", "rod", "base_link"):
                drawn = page.evaluate(f"() => mobarm.viewer.scene_tree.find(['meshcat', 'robot', '{link}'])"
                                      ".object.position.toArray()")
                assert np.abs(np.array(drawn) - poses[link][0, :3, 3]).max() < 2e-5, link

            # The wheels turn while driving.
            wheel = "() => mobarm.viewer.scene_tree.find(['meshcat', 'robot', 'base_link', 'wheel_left']).object.quaternion.toArray()"
            scrub(5.0)
            q0 = np.array(page.evaluate(wheel))
            scrub(5.1)
            assert abs(abs(np.dot(q0, page.evaluate(wheel))) - 1) > 1e-3, "the wheel does not turn"

            # Play from the start of the arm phase at 1x: slow motion runs it at a tenth of that.
            page.select_option("#speed", "1")
            scrub(arm_start + 0.01)
            page.click("#play")
            page.wait_for_timeout(1000)
            page.click("#play")
            advanced = page.evaluate("() => mobarm.time()") - (arm_start + 0.01)
            assert 0.02 < advanced < 0.3, advanced
            assert page.inner_text("#play") == "play"
            assert not fetched, fetched
            assert not errors, errors
        finally:
            browser.close()


def test_the_page_controls_carry_the_run(paper):
    _, controls = view.scene_commands(paper)
    assert controls["duration"] == pytest.approx(paper.time[-1], abs=1e-6)
    assert controls["pushes"] == [p[0] for p in paper.scenario["pushes"]]
    assert json.loads(json.dumps(controls)) == controls


def test_frame_records_warp_time_and_refuse_bad_counts(paper):
    from mobarm import plots

    (start, end), = view.arm_intervals(paper)
    for frames in (3, 60, 241):
        idx = plots.frame_records(paper, frames)
        t = paper.time[idx]
        assert len(idx) == frames and np.all(np.diff(idx) >= 0)
        assert ((t >= start) & (t <= end)).sum() >= frames * plots.ARM_SHARE - 1
    # A run without an arm phase is shown evenly.
    short = mobarm.run("paper", duration_s=10.0, decimation=100)
    idx = plots.frame_records(short, 50)
    assert len(idx) == 50 and not view.arm_intervals(short)
    np.testing.assert_allclose(np.diff(short.time[idx]), 10.0 / 49, atol=0.011)
    for frames in (0, 1, 1.5, True, 10**9, "240"):
        with pytest.raises(ValueError, match=r"frames = .*expected a whole number in \[2, 100000\]"):
            plots.frame_records(paper, frames)
    for share in (float("nan"), 1.0, -0.1):
        with pytest.raises(ValueError, match="arm_share"):
            plots.frame_records(paper, 10, share)
    for fps in (0, 2.5, 1000):
        with pytest.raises(ValueError, match="fps = "):
            plots.animate(paper, "/nonexistent/x.gif", frames=4, fps=fps)

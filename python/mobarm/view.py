# SPDX-License-Identifier: BSD-3-Clause
"""A 3D replay of a run as one self-contained HTML file.

The page inlines meshcat's viewer (the three.js bundle Drake's visualiser uses, shipped in the
`meshcat` wheel) and gives it the robot of ``urdf.robot_model`` (the same links and visuals as the
URDF), the link poses at keyframes as one animation, and the run's base path, waypoints, pushes,
arm targets and tool path.  Its own controls drive the animation: a time slider, play/pause, speed,
slow motion in the arm phase, a camera that follows the robot, and jumps to the arm phase and the
pushes.  It loads nothing from the network."""
from __future__ import annotations

import importlib.metadata
import importlib.util
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from . import _core, urdf
from ._files import output_file, write_text
from .result import MODES, Result

__all__ = [
    "DRIVE_STEP_S", "ARM_STEP_S", "ARM_SLOW_MOTION", "MAX_DRIVE_KEYFRAMES", "MAX_ARM_KEYFRAMES",
    "MAX_WHEEL_KEYFRAMES", "viewer_bundle", "arm_intervals", "keyframes",
    "wheel_keyframes", "link_poses", "scene_commands", "replay_html", "write_html"
]

_ARM = MODES.index("arm")
#: Keyframe spacing of the replay in the drive and parked phases [s].
DRIVE_STEP_S = 0.04
#: Keyframe spacing of the replay in the arm phase [s].
ARM_STEP_S = 0.002
# The wheels (which turn up to ~60 rad/s) have keyframes of their own at least every _WHEEL_STEP
# of turn, so that interpolation never takes a wheel the short way round [rad].
_WHEEL_STEP = 1.0
#: The page's playback rate in the arm phase, relative to the chosen speed ("arm in slow motion").
ARM_SLOW_MOTION = 0.1
_DIGITS = 5  # 10 um and 1e-5 of a quaternion: below a pixel at any sensible zoom


def viewer_bundle() -> tuple[str, str]:
    """meshcat's viewer script and the licence text of what it bundles."""
    spec = importlib.util.find_spec("meshcat")  # the files only: importing meshcat would start nothing but costs ZMQ
    if spec is None or not spec.submodule_search_locations:
        raise ImportError("the 3D replay needs meshcat's viewer: pip install 'mobarm[view]' (or pip install meshcat)")
    dist = Path(next(iter(spec.submodule_search_locations))) / "viewer" / "dist"
    script = (dist / "main.min.js").read_text(encoding="utf-8")
    # meshcat's own licence and the full text of each licence in its bundle (MIT asks for the
    # permission notice in every copy).
    parts = ["meshcat: " + (importlib.metadata.distribution("meshcat").read_text("LICENSE.txt") or "MIT")]
    for package in json.loads((dist / "main.min.js.THIRD_PARTY_LICENSES.json").read_text(encoding="utf-8")):
        parts.append(f"{package.get('name')} {package.get('version')} ({package.get('license')}):\n"
                     f"{package.get('licenseText') or ''}")
    return script, "\n\n".join(parts)


def arm_intervals(result: Result) -> list[tuple[float, float]]:
    """The [start, end] times [s] of each stretch of records in the arm mode."""
    arm = np.concatenate([[False], result.mode == _ARM, [False]])
    edges = np.flatnonzero(np.diff(arm.astype(np.int8)))
    t = result.time
    return [(float(t[a]), float(t[b - 1])) for a, b in zip(edges[::2], edges[1::2])]


# The replay's page is bounded for any run length by the three caps below.  Within them the drive
# phase keeps one keyframe every DRIVE_STEP_S and the arm phase one every ARM_STEP_S (the slow
# motion at full rate); a longer run spaces them evenly wider, and stretches outside the arm phase
# where nothing moves keep only their ends.
#: The most keyframes the replay keeps outside the arm phase (240 s at DRIVE_STEP_S).
MAX_DRIVE_KEYFRAMES = 6000
#: The most keyframes the replay keeps in the arm phase (60 s at ARM_STEP_S).
MAX_ARM_KEYFRAMES = 30000
# Points of the commanded arm path's line (a polyline: 2,000 is finer than the replay can show).
_COMMANDED_PATH_POINTS = 2000
#: The most keyframes of each wheel's own turn (a keyframe per radian, up to 3 rad beyond).
MAX_WHEEL_KEYFRAMES = 12000
# Below this change of every pose coordinate [m, rad] a keyframe adds nothing to the page.
_STILL = 10.0 ** -_DIGITS


def keyframes(result: Result, drive_step_s: float = DRIVE_STEP_S, arm_step_s: float = ARM_STEP_S) -> np.ndarray:
    """Record indices the replay keeps: every drive_step_s, every arm_step_s in the arm mode and
    around each push (the pose jumps there), within MAX_DRIVE_KEYFRAMES and MAX_ARM_KEYFRAMES;
    outside the arm phase, of a stretch where the base and the arm stand still only its two ends."""
    t, n = result.time, len(result)
    if n == 0:
        raise ValueError("the result has no records to replay")
    intervals = arm_intervals(result)
    arm_time = sum(end - start for start, end in intervals)
    arm_step = max(arm_step_s, arm_time / MAX_ARM_KEYFRAMES)
    drive_step = max(drive_step_s, (float(t[-1] - t[0]) - arm_time) / MAX_DRIVE_KEYFRAMES)
    drive = np.searchsorted(t, np.arange(t[0], t[-1], drive_step))
    if intervals:  # the drive keyframes outside the arm phase (the arm keeps its own rate)
        inside = np.zeros(drive.size, bool)
        for start, end in intervals:
            inside |= (t[drive] > start) & (t[drive] < end)
        drive = drive[~inside]
    keep = [drive, [0, n - 1]]
    for start, end in intervals:
        keep.append(np.searchsorted(t, np.arange(start, end + arm_step, arm_step)).clip(max=n - 1))
    pushes = []
    for push in result.scenario["pushes"]:
        k = int(np.searchsorted(t, push[0]))
        pushes.append(np.arange(k - 2, k + 3).clip(0, n - 1))
    idx = np.unique(np.concatenate(keep + pushes).astype(np.int64))
    # Thinned where nothing moves: of a stretch whose pose and joints stay within _STILL of its
    # first keyframe (a parked base, a robot done), only the two ends; the interpolation between
    # them draws the same picture.
    state = np.column_stack([result.pose[idx][:, [0, 1, 3]], result.joint_angle[idx, :3]])
    modes = result.mode[idx]
    # The arm phase keeps every keyframe: it plays in slow motion, at full rate.
    protected = modes == _ARM
    if pushes:
        protected |= np.isin(idx, np.concatenate(pushes))
    keep_mask = np.zeros(idx.size, bool)
    keep_mask[[0, -1]] = True
    anchor = 0
    for i in range(1, idx.size):
        if protected[i] or modes[i] != modes[anchor] or np.any(np.abs(state[i] - state[anchor]) >= _STILL):
            keep_mask[i - 1] = keep_mask[i] = True
            anchor = i
    return idx[keep_mask]


def wheel_keyframes(result: Result, side: int, body: np.ndarray) -> np.ndarray:
    """The body keyframes and a record wherever wheel `side` (0 right, 1 left) has turned another
    _WHEEL_STEP (wider, up to 3 rad, when that would exceed MAX_WHEEL_KEYFRAMES: a keyframe per
    less than half a turn keeps the interpolation turning the right way; beyond that the wheel's
    keyframes are spaced evenly within the cap and a fast wheel may seem to turn back)."""
    angle = result.wheel_angle[:, side]
    # In blocks of records, so that a long run's temporaries stay small (a view, not a copy, of
    # the C++ column; one block's differences at a time).
    block = 1 << 20
    total = 0.0
    for lo in range(0, max(angle.size - 1, 0), block):
        total += float(np.sum(np.abs(np.diff(angle[lo:lo + block + 1]))))
    step = min(3.0, max(_WHEEL_STEP, total / MAX_WHEEL_KEYFRAMES))
    parts = []
    for lo in range(0, max(angle.size - 1, 0), block):
        turn = np.floor(angle[lo:lo + block + 1] / step)
        parts.append(np.flatnonzero(np.diff(turn)) + lo + 1)
    turns = np.concatenate(parts) if parts else np.zeros(0, np.int64)
    if turns.size > MAX_WHEEL_KEYFRAMES:
        turns = turns[np.linspace(0, turns.size - 1, MAX_WHEEL_KEYFRAMES).astype(np.int64)]
    return np.unique(np.concatenate([body, turns]))


def link_poses(result: Result, indices: np.ndarray) -> dict[str, np.ndarray]:
    """World poses (len(indices), 4, 4) of every link of the robot model at the given records."""
    # The continuous heading (pose column 3), so that interpolation never turns the long way round.
    positions = urdf.joint_positions(result.scenario, result.pose[indices][:, [0, 1, 3]], result.wheel_angle[indices],
                                     result.joint_angle[indices, :3])
    return urdf.robot_model(result.scenario).link_transforms(positions)


def _quaternions(rotations: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotation matrices -> (N, 4) quaternions (x, y, z, w), each the sign nearest the one
    before it."""
    m = rotations
    w = np.sqrt(np.maximum(0.0, 1 + m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2])) / 2
    x = np.sqrt(np.maximum(0.0, 1 + m[:, 0, 0] - m[:, 1, 1] - m[:, 2, 2])) / 2
    y = np.sqrt(np.maximum(0.0, 1 - m[:, 0, 0] + m[:, 1, 1] - m[:, 2, 2])) / 2
    z = np.sqrt(np.maximum(0.0, 1 - m[:, 0, 0] - m[:, 1, 1] + m[:, 2, 2])) / 2
    q = np.stack([np.copysign(x, m[:, 2, 1] - m[:, 1, 2]), np.copysign(y, m[:, 0, 2] - m[:, 2, 0]),
                  np.copysign(z, m[:, 1, 0] - m[:, 0, 1]), w], axis=1)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    flips = np.concatenate([[1.0], np.sign(np.einsum("ij,ij->i", q[1:], q[:-1]) + 1e-300)])
    return q * np.cumprod(flips)[:, None]


class _Scene:
    """three.js JSON objects for meshcat's set_object, with deterministic ids."""

    def __init__(self) -> None:
        self.commands: list[dict[str, Any]] = []
        self._ids = 0

    def _id(self) -> str:
        self._ids += 1
        return f"mobarm-{self._ids}"

    def add(self, path: str, geometry: dict[str, Any], material: dict[str, Any], kind: str = "Mesh",
            matrix: np.ndarray | None = None) -> None:
        g, m, o = self._id(), self._id(), self._id()
        obj = {"uuid": o, "type": kind, "geometry": g, "material": m,
               "matrix": _column_major(np.eye(4) if matrix is None else matrix)}
        self.commands.append({"type": "set_object", "path": path, "object": {
            "metadata": {"version": 4.5, "type": "Object"}, "geometries": [dict(geometry, uuid=g)],
            "materials": [dict(material, uuid=m)], "object": obj}})

    def line(self, path: str, points: np.ndarray, color: int, segments: bool = False) -> None:
        geometry = {"type": "BufferGeometry", "data": {"attributes": {"position": {
            "itemSize": 3, "type": "Float32Array", "normalized": False,
            "array": _rounded(np.asarray(points, dtype=float).reshape(-1))}}}}
        self.add(path, geometry, {"type": "LineBasicMaterial", "color": color}, "LineSegments" if segments else "Line")


def _column_major(matrix: np.ndarray) -> list[float]:
    return _rounded(np.asarray(matrix).T.reshape(-1), 9)


def _rounded(values: np.ndarray, digits: int = _DIGITS) -> list[float]:
    return [float(v) for v in np.round(values, digits)]


def _color(rgba: tuple[float, ...]) -> int:
    r, g, b = (int(round(255 * c)) for c in rgba[:3])
    return (r << 16) | (g << 8) | b


def _lambert(color: int) -> dict[str, Any]:
    return {"type": "MeshLambertMaterial", "color": color}


# three.js cylinders and cones run along their y axis, URDF cylinders along z.
_Y_TO_Z = np.array([[1.0, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])


def _robot(scene: _Scene, model: urdf.RobotModel) -> list[str]:
    """The model's visuals under /meshcat/robot/<link> (a wheel under its chassis node); returns the
    links that have any."""
    drawn = []
    parents = {j.child: j.parent for j in model.joints if j.name.startswith("wheel_")}
    for link in model.links:
        node = f"{parents[link.name]}/{link.name}" if link.name in parents else link.name
        for i, v in enumerate(link.visuals):
            material = _lambert(_color(urdf.MATERIALS[v.material]))
            if v.shape == "box":
                geometry = {"type": "BoxGeometry", "width": v.size[0], "height": v.size[1], "depth": v.size[2]}
                matrix = urdf.visual_transform(v)
            else:
                geometry = {"type": "CylinderGeometry", "radiusTop": v.size[0], "radiusBottom": v.size[0],
                            "height": v.size[1], "radialSegments": 32}
                matrix = urdf.visual_transform(v) @ _Y_TO_Z
            scene.add(f"/meshcat/robot/{node}/visual{i}", geometry, material, matrix=matrix)
        if link.visuals:
            drawn.append(link.name)
    return drawn


def _track(times: list[float], poses: np.ndarray, position: bool = True) -> dict[str, Any]:
    tracks = [{"name": ".quaternion", "type": "quaternion", "times": times,
               "values": _rounded(_quaternions(poses[:, :3, :3]).reshape(-1))}]
    if position:
        tracks.append({"name": ".position", "type": "vector3", "times": times,
                       "values": _rounded(poses[:, :3, 3].reshape(-1))})
    return {"name": "default", "fps": 1, "tracks": tracks}


def scene_commands(result: Result) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """meshcat commands for the replay of `result` and the data the page's controls need."""
    s = result.scenario
    idx = keyframes(result)
    times = _rounded(result.time[idx], 6)
    poses = link_poses(result, idx)
    scene = _Scene()
    model = urdf.robot_model(s)
    drawn = _robot(scene, model)
    # The run: the base path, waypoints, pushes, the tool path in the arm phase, the arm targets
    # (in the arm frame, so they ride on the robot like the reach they describe).
    ground = urdf.ground_height(s)
    # meshcat's grid node holds a GridHelper already turned into the x-y plane: lower it to the ground.
    scene.commands.append({"type": "set_transform", "path": "/Grid", "matrix": _column_major(_translation(0, 0, ground))})
    lift = ground + 0.001
    path = np.column_stack([result.pose[idx, :2], np.full(len(idx), lift)])
    scene.line("/meshcat/run/base_path", path, 0x1f4fd0)
    for i, (x, y) in enumerate(np.asarray(s["waypoints"], dtype=float).reshape(-1, 2)):
        scene.add(f"/meshcat/run/waypoints/{i}", {"type": "CylinderGeometry", "radiusTop": 0.04,
                                                   "radiusBottom": 0.04, "height": 0.004, "radialSegments": 24},
                  _lambert(0x2ca02c), matrix=_translation(x, y, lift) @ _Y_TO_Z)
    pushes = []
    for i, (t_push, dx, dy) in enumerate(s["pushes"]):
        k = int(np.searchsorted(result.time, t_push))
        if k >= len(result):
            continue
        start = result.pose[max(k - 1, 0), :2]
        end = start + (dx, dy)
        height = 0.05
        scene.line(f"/meshcat/run/pushes/{i}/shaft", [[*start, height], [*end, height]], 0xd62728)
        heading = math.atan2(dy, dx)
        cone = _translation(*end, height) @ _rotation_z(heading - math.pi / 2)
        scene.add(f"/meshcat/run/pushes/{i}/head", {"type": "ConeGeometry", "radius": 0.02, "height": 0.06,
                                                     "radialSegments": 16}, _lambert(0xd62728),
                  matrix=cone @ _translation(0, -0.03, 0))
        pushes.append(float(t_push))
    arm_records = result.mode == _ARM
    if arm_records.any():
        tool = result.tool_world[arm_records]
        scene.line("/meshcat/run/tool_path", tool[::max(5, -(-len(tool) // MAX_ARM_KEYFRAMES))], 0xff7f0e)
    for i, target in enumerate(s["arm_targets"]):
        scene.add(f"/meshcat/robot/arm_frame/targets/{i}", {"type": "SphereGeometry", "radius": 0.006,
                                                            "widthSegments": 16, "heightSegments": 12},
                  _lambert(0xd62728), matrix=_translation(*target[:3]))
    if s.get("arm_path"):
        # The commanded arm path rides with the arm frame, beside the tool's path.
        commanded = _core.ArmPath(s)
        samples = commanded.sample(np.linspace(0.0, commanded.duration, _COMMANDED_PATH_POINTS))["tool"]
        scene.line("/meshcat/robot/arm_frame/commanded_path", samples, 0x7f7f7f)
    wheels = {j.child: j for j in model.joints if j.name.startswith("wheel_")}
    has_arm_frame = bool(s["arm_targets"]) or bool(s.get("arm_path"))
    animated = [name for name in drawn if name not in wheels] + (["arm_frame"] if has_arm_frame else [])
    animations = [{"path": f"/meshcat/robot/{name}", "clip": _track(times, poses[name])} for name in animated]
    # A wheel rides on the chassis (a child node) and only turns: its own, denser keyframes.
    for side, (name, joint) in enumerate(wheels.items()):
        w = wheel_keyframes(result, side, idx)
        local = np.linalg.inv(link_poses(result, w)[joint.parent]) @ link_poses(result, w)[name]
        path = f"/meshcat/robot/{joint.parent}/{name}"
        scene.commands.append({"type": "set_transform", "path": path, "matrix": _column_major(local[0])})
        animations.append({"path": path, "clip": _track(_rounded(result.time[w], 6), local, position=False)})
    scene.commands.append({"type": "set_animation", "animations": animations,
                           "options": {"play": False, "loopMode": 2200, "repetitions": 1, "clampWhenFinished": True}})
    controls = {"times": times, "modes": [int(m) for m in result.mode[idx]], "mode_names": list(MODES),
                "duration": times[-1], "arm": [list(a) for a in arm_intervals(result)], "pushes": pushes,
                "slow_motion": ARM_SLOW_MOTION, "keyframes": len(idx)}
    return scene.commands, controls


def _translation(x: float, y: float, z: float) -> np.ndarray:
    t = np.eye(4)
    t[:3, 3] = (x, y, z)
    return t


def _rotation_z(angle: float) -> np.ndarray:
    t = np.eye(4)
    c, s = math.cos(angle), math.sin(angle)
    t[:2, :2] = ((c, -s), (s, c))
    return t


def _json(value: Any) -> str:
    # Inside a <script> element nothing may read as a closing tag.
    return json.dumps(value, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")


_PAGE = Path(__file__).with_name("replay.html")


def replay_html(result: Result, title: str = "mobarm replay") -> str:
    """The replay page of `result` (one string, every script inlined)."""
    if not isinstance(title, str):
        raise TypeError(f"title: expected a string, got {type(title).__name__}")
    if not isinstance(result, Result):
        raise TypeError(f"result: expected a mobarm.Result, got {type(result).__name__}")
    script, licences = viewer_bundle()
    commands, controls = scene_commands(result)
    controls["title"] = title
    parts = {"TITLE": _html_escape(title), "LICENCES": licences.replace("--", "- -"), "VIEWER": script,
             "COMMANDS": _json(commands), "CONTROLS": _json(controls)}
    # One pass, so that nothing substituted is read as a placeholder.
    return re.sub(r"@(TITLE|LICENCES|VIEWER|COMMANDS|CONTROLS)@", lambda m: parts[m.group(1)],
                  _PAGE.read_text(encoding="utf-8"))


def _html_escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace('"', "&quot;")


def write_html(result: Result, path: str | Path, title: str = "mobarm replay") -> Path:
    """Writes the replay page of `result` to `path` (whole or not at all)."""
    path = output_file("path", path)
    return write_text(path, replay_html(result, title))

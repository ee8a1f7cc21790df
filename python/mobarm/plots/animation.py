# SPDX-License-Identifier: BSD-3-Clause
"""The robot drawn in 3D: frames of a run's records, the arm's phase, an animated GIF."""
from __future__ import annotations

import json
import math
from pathlib import Path
import matplotlib.pyplot as plt

import numpy as np

from .. import urdf, view
from .._checks import real
from .._files import atomic_path
from ..result import MODES, Result
from .figures import _save


_REACH = 0.25  # half the width of the 3D view around the robot [m]
#: The share of the animation's frames spent in the arm phase (which lasts about a second).
ARM_SHARE = 0.4


def frame_records(result: Result, frames: int = 240, arm_share: float = ARM_SHARE) -> np.ndarray:
    """Record indices of an animation's frames, time-warped: `arm_share` of them evenly in time
    over the arm phases, the rest evenly over the rest of the run (so the drive plays fast and the
    arm in slow motion)."""
    if not isinstance(frames, (int, np.integer)) or isinstance(frames, bool) or not 2 <= frames <= 100_000:
        raise ValueError(f"frames = {frames!r}: expected a whole number in [2, 100000]")
    arm_share = real("arm_share", arm_share)
    if not 0.0 <= arm_share < 1.0:
        raise ValueError(f"arm_share = {arm_share!r}: expected a number in [0, 1)")
    t = result.time
    arm = view.arm_intervals(result)
    arm_time = sum(b - a for a, b in arm)
    n_arm = int(math.ceil(arm_share * frames)) if arm else 0
    # Time outside the arm phases, as one axis with the arm intervals cut out.
    outside = np.ones(len(t), bool)
    for a, b in arm:
        outside &= ~((t >= a) & (t <= b))
    rest = t[outside]
    picked = []
    if len(rest):
        picked.append(np.flatnonzero(outside)[np.searchsorted(rest, np.linspace(rest[0], rest[-1], frames - n_arm))
                                              .clip(max=len(rest) - 1)])
    for a, b in arm:
        share = n_arm * (b - a) / arm_time if arm_time > 0 else n_arm / len(arm)
        picked.append(np.searchsorted(t, np.linspace(a, b, max(int(round(share)), 1))).clip(max=len(t) - 1))
    return np.sort(np.concatenate(picked))[:frames] if picked else np.zeros(frames, dtype=np.int64)


def _box_faces(size, transform: np.ndarray) -> list[np.ndarray]:
    hx, hy, hz = (c / 2 for c in size)
    corners = np.array([[x, y, z, 1.0] for x in (-hx, hx) for y in (-hy, hy) for z in (-hz, hz)]) @ transform.T
    quads = ((0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5))
    return [corners[list(q), :3] for q in quads]


def _cylinder_faces(radius: float, length: float, transform: np.ndarray, segments: int = 18) -> list[np.ndarray]:
    a = np.linspace(0, 2 * math.pi, segments, endpoint=False)
    rings = [np.column_stack([radius * np.cos(a), radius * np.sin(a), np.full(segments, z), np.ones(segments)])
             @ transform.T for z in (-length / 2, length / 2)]
    # Quads only (the caps as fans of degenerate quads): ragged faces make mplot3d pad them.
    faces = []
    for ring in rings:
        centre = ring[:, :3].mean(axis=0)
        faces += [np.array([centre, ring[i, :3], ring[(i + 1) % segments, :3], ring[(i + 1) % segments, :3]])
                  for i in range(segments)]
    faces += [np.array([rings[0][i, :3], rings[0][(i + 1) % segments, :3], rings[1][(i + 1) % segments, :3],
                        rings[1][i, :3]]) for i in range(segments)]
    return faces


def robot_polygons(model, poses: dict[str, np.ndarray], k: int) -> tuple[list[np.ndarray], list[tuple]]:
    """The faces of every visual of the robot model at frame k of `poses` (view.link_poses), and
    their colours: the robot as the URDF and the 3D replay draw it."""
    faces, colours = [], []
    for link in model.links:
        for v in link.visuals:
            t = poses[link.name][k] @ urdf.visual_transform(v)
            f = _box_faces(v.size, t) if v.shape == "box" else _cylinder_faces(v.size[0], v.size[1], t)
            faces += f
            colours += [urdf.MATERIALS[v.material]] * len(f)
    return faces, colours


def _robot_axes(ax, result: Result, centre: np.ndarray, reach: float) -> None:
    ax.set_xlim(centre[0] - reach, centre[0] + reach)
    ax.set_ylim(centre[1] - reach, centre[1] + reach)
    ax.set_zlim(urdf.ground_height(result.scenario), reach * 0.8)
    ax.set_box_aspect((1, 1, 0.4 + 0.4 * (1 - urdf.ground_height(result.scenario) / reach)))
    ax.set_xlabel("X_I [m]", fontsize=8)
    ax.set_ylabel("Y_I [m]", fontsize=8)
    ax.set_zlabel("z [m]", fontsize=8)
    ax.tick_params(labelsize=7)


def _draw_robot(ax, model, poses, k: int, alpha: float = 1.0):
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    faces, colours = robot_polygons(model, poses, k)
    collection = Poly3DCollection(faces, facecolors=[(*c[:3], alpha) for c in colours], edgecolors=(0, 0, 0, 0.15 * alpha),
                                  linewidths=0.3)
    ax.add_collection3d(collection)
    return collection


def _targets_world(result: Result, k: int) -> np.ndarray:
    targets = np.array([t[:3] for t in result.scenario["arm_targets"]], dtype=float).reshape(-1, 3)
    x, y, heading = result.pose[k, 0], result.pose[k, 1], result.pose[k, 3]
    c, s = math.cos(heading), math.sin(heading)
    p = targets + np.asarray(result.scenario["mount_m"], dtype=float)
    return np.column_stack([x + c * p[:, 0] - s * p[:, 1], y + s * p[:, 0] + c * p[:, 1], p[:, 2]])


def arm_phase_3d(result: Result, path: Path, snapshots: int = 6) -> Path:
    """The arm phase in 3D perspective: the robot at a few instants (fading from the first), the
    tool path and the targets."""
    arm = view.arm_intervals(result)
    fig = plt.figure(figsize=(8, 6))
    ax = fig.add_subplot(projection="3d")
    model = urdf.robot_model(result.scenario)
    if arm:
        a, b = arm[0][0], arm[-1][1]
        idx = np.searchsorted(result.time, np.linspace(a, b, snapshots)).clip(max=len(result) - 1)
    else:
        idx = np.array([len(result) - 1])
    poses = view.link_poses(result, idx)
    for i in range(len(idx)):
        _draw_robot(ax, model, poses, i, alpha=0.25 + 0.75 * (i + 1) / len(idx))
    in_arm = result.mode == view.MODES.index("arm")
    tool = result.tool_world[in_arm]
    if len(tool):
        ax.plot(tool[:, 0], tool[:, 1], tool[:, 2], color="tab:orange", lw=1.2, label="tool path")
    targets = _targets_world(result, idx[-1])
    if len(targets):
        ax.scatter(targets[:, 0], targets[:, 1], targets[:, 2], color="tab:red", s=25, label="arm targets",
                   depthshade=False)
    centre = result.pose[idx[-1], :2]
    _robot_axes(ax, result, centre, 0.2)
    ax.view_init(elev=28, azim=-130)
    ax.legend(loc="upper left", fontsize=8)
    times = ", ".join(f"{result.time[k]:.2f}" for k in idx)
    ax.set_title(f"The arm phase on the chassis (t = {times} s)", fontsize=10)
    return _save(fig, path, tight=False)


def animate(result: Result, path: Path, frames: int = 240, fps: int = 20, progress=None) -> Path:
    """GIF: the robot in 3D perspective following the base (left), the whole run from above
    (right) and the time warp (bottom): `frame_records` puts ARM_SHARE of the frames in the arm
    phase. The frames' simulated times are stored in the GIF's comment (JSON, "frame_times_s")."""
    from PIL import Image

    if not isinstance(fps, (int, np.integer)) or isinstance(fps, bool) or not 1 <= fps <= 100:
        raise ValueError(f"fps = {fps!r}: expected a whole number in [1, 100]")
    idx = frame_records(result, frames)
    model = urdf.robot_model(result.scenario)
    poses = view.link_poses(result, idx)
    in_arm = result.mode[idx] == view.MODES.index("arm")
    fig = plt.figure(figsize=(11, 5.6), dpi=80)
    grid = fig.add_gridspec(2, 2, width_ratios=[1.25, 1], height_ratios=[4, 1], hspace=0.35, wspace=0.1)
    robot_ax = fig.add_subplot(grid[:, 0], projection="3d")
    top = fig.add_subplot(grid[0, 1])
    warp = fig.add_subplot(grid[1, 1])
    w = np.asarray(result.scenario["waypoints"], dtype=float).reshape(-1, 2)
    top.plot(result.pose[:, 0], result.pose[:, 1], lw=0.8, color="0.75")
    top.plot(w[:, 0], w[:, 1], "o", color="tab:green", ms=4)
    # What moves is drawn per frame over a background rendered once (blitting): redrawing the two
    # flat panels' axes, ticks and labels for every frame was a third of the animation's time.
    trail, = top.plot([], [], lw=1.2, color="tab:blue", animated=True)
    here, = top.plot([], [], "k^", ms=7, animated=True)
    top.set_aspect("equal", adjustable="datalim")
    top.set_xlabel("X_I [m]", fontsize=8)
    top.set_ylabel("Y_I [m]", fontsize=8)
    top.tick_params(labelsize=7)
    top.grid(alpha=0.3)
    warp.plot(np.arange(len(idx)), result.time[idx], color="tab:blue", lw=1)
    warp.fill_between(np.arange(len(idx)), 0, result.time[-1], where=in_arm, color="tab:orange", alpha=0.3,
                      label="arm phase")
    cursor = warp.axvline(0, color="k", lw=1, animated=True)
    warp.set_xlabel("frame", fontsize=8)
    warp.set_ylabel("t [s]", fontsize=8)
    warp.tick_params(labelsize=7)
    legend = warp.legend(loc="upper left", fontsize=7)
    legend.set_animated(True)  # over the cursor, as in a full redraw
    title = fig.suptitle("", animated=True)
    images = []
    drawn = []
    try:
        # The background: the figure without the 3D view (it turns with the robot) or what moves.
        robot_ax.set_visible(False)
        fig.canvas.draw()
        background = fig.canvas.copy_from_bbox(fig.bbox)
        robot_ax.set_visible(True)
        for i, k in enumerate(idx):
            if progress and i % 40 == 0:
                progress(f"animation frame {i + 1}/{len(idx)}")
            for artist in drawn:
                artist.remove()
            drawn = [_draw_robot(robot_ax, model, poses, i)]
            targets = _targets_world(result, k)
            if len(targets):
                drawn.append(robot_ax.scatter(targets[:, 0], targets[:, 1], targets[:, 2], color="tab:red", s=12,
                                              depthshade=False))
            # The path behind the robot, as far as the view reaches (mplot3d does not clip lines).
            past = result.pose[: k + 1, :2]
            near = past[np.abs(past - result.pose[k, :2]).max(axis=1) < _REACH]
            drawn += robot_ax.plot(near[:, 0], near[:, 1], np.full(len(near), urdf.ground_height(result.scenario)),
                                   color="tab:blue", lw=1)
            _robot_axes(robot_ax, result, result.pose[k, :2], _REACH)
            robot_ax.view_init(elev=25, azim=math.degrees(result.pose[k, 3]) - 130)
            trail.set_data(result.pose[: k + 1, 0], result.pose[: k + 1, 1])
            here.set_data([result.pose[k, 0]], [result.pose[k, 1]])
            cursor.set_xdata([i, i])
            step = result.time[idx[min(i + 1, len(idx) - 1)]] - result.time[idx[max(i - 1, 0)]]
            rate = step / 2 * fps
            speed = f"{rate:.3g}x real time" if rate >= 0.01 else f"slow motion: {1 / rate:.0f}x"
            title.set_text(f"t = {result.time[k]:7.3f} s   mode: {MODES[result.mode[k]]}   ({speed})")
            fig.canvas.restore_region(background)
            fig.draw_artist(robot_ax)
            for artist in (trail, here, cursor, legend, title):
                fig.draw_artist(artist)
            frame = Image.fromarray(np.asarray(fig.canvas.buffer_rgba())[..., :3])
            images.append(frame.quantize(colors=128, method=Image.Quantize.FASTOCTREE))
    finally:
        plt.close(fig)
    comment = json.dumps({"frame_times_s": [round(float(result.time[k]), 6) for k in idx],
                          "arm_intervals_s": view.arm_intervals(result)})
    with atomic_path(path) as tmp:
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0,
                       comment=comment.encode())
    return Path(path)

# SPDX-License-Identifier: BSD-3-Clause
"""The paper's figures (Fig. 13-18) and more, from a Result, with matplotlib's Agg backend."""
from __future__ import annotations

import json
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from . import _core, urdf, view  # noqa: E402
from ._checks import real  # noqa: E402
from ._files import atomic_path  # noqa: E402
from .result import MODES, Result  # noqa: E402

__all__ = [
    "ARM_SHARE", "wheel_speeds", "joint_angles", "disturbance", "base_path", "tool_path", "arm_phase_3d",
    "all_figures", "frame_records", "robot_polygons", "animate", "identification", "sweep"
]

_JOINTS = ("base servo θ1", "shoulder (left) servo θ2", "elbow (right) servo θ3")


def _mark_switch(ax, result: Result) -> None:
    t = result.summary["switch_time_s"]
    if not math.isnan(t):
        ax.axvline(t, color="0.4", ls=":", lw=1)
        ax.annotate("base → arm", (t, 1.0), xycoords=("data", "axes fraction"), ha="right", va="top",
                    fontsize=8, color="0.3", rotation=90)


def _mark_pushes(ax, result: Result) -> None:
    for t, dx, dy in result.scenario["pushes"]:
        ax.axvline(t, color="tab:red", ls="--", lw=0.8)
        ax.annotate(f"push ({dx:+g}, {dy:+g}) m", (t, 0.02), xycoords=("data", "axes fraction"), fontsize=8,
                    color="tab:red", rotation=90, ha="right", va="bottom")


def _save(fig, path: Path, tight: bool = True) -> Path:
    if tight:
        fig.tight_layout()
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=120)
    finally:
        plt.close(fig)
    return Path(path)


def wheel_speeds(result: Result, path: Path) -> Path:
    """Fig. 13 and 14: right and left wheel angular velocity, reference and measured."""
    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for side, (ax, name) in enumerate(zip(axes, ("right", "left"))):
        ax.plot(result.time, result.wheel_reference[:, side], lw=1, label="reference")
        ax.plot(result.time, result.wheel_speed[:, side], lw=1, ls="--", label="measured")
        ax.set_ylabel(f"{name} wheel φ̇ [rad/s]")
        ax.grid(alpha=0.3)
        _mark_switch(ax, result)
        _mark_pushes(ax, result)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle("Wheel angular velocities (paper Fig. 13, 14)")
    return _save(fig, path)


def joint_angles(result: Result, path: Path) -> Path:
    """Fig. 15-17: the three joint angles, reference and measured, around the arm phase."""
    t = result.time
    start = result.summary["switch_time_s"]
    stop = result.summary["done_time_s"]
    window = np.ones_like(t, dtype=bool)
    if not math.isnan(start):
        end = (stop if not math.isnan(stop) else t[-1]) + 0.5
        window = (t >= start - 0.3) & (t <= end)
    fig, axes = plt.subplots(3, 1, figsize=(10, 7.5), sharex=True)
    for j, ax in enumerate(axes):
        ax.step(t[window], np.degrees(result.joint_reference[window, j]), where="post", lw=1, label="reference")
        ax.plot(t[window], np.degrees(result.joint_angle[window, j]), lw=1.2, ls="--", label="measured")
        ax.set_ylabel(f"{_JOINTS[j]} [deg]")
        ax.grid(alpha=0.3)
        _mark_switch(ax, result)
        ax.legend(loc="lower right", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle("Joint angles during the arm phase (paper Fig. 15-17); home until the switch")
    return _save(fig, path)


def disturbance(result: Result, path: Path) -> Path:
    """Fig. 18: the base position along x with the pushes."""
    fig, ax = plt.subplots(figsize=(10, 4))
    ax.plot(result.time, result.pose[:, 0], label="x")
    ax.plot(result.time, result.pose[:, 1], label="y")
    goal = result.scenario["waypoints"][-1]
    ax.axhline(goal[0], color="tab:blue", lw=0.6, ls=":")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("base position [m]")
    ax.grid(alpha=0.3)
    _mark_switch(ax, result)
    _mark_pushes(ax, result)
    ax.legend(loc="upper right")
    ax.set_title("Disturbance along X_I (paper Fig. 18)")
    return _save(fig, path)


def base_path(result: Result, path: Path) -> Path:
    """Top view of the base path with the waypoints and the pushes."""
    fig, ax = plt.subplots(figsize=(9, 5))
    ax.plot(result.pose[:, 0], result.pose[:, 1], lw=1.2, label="base (point A)")
    w = np.asarray(result.scenario["waypoints"])
    ax.plot(w[:, 0], w[:, 1], "o--", color="0.5", lw=0.8, ms=5, label="waypoints")
    for i, (x, y) in enumerate(w):
        ax.annotate(str(i), (x, y), textcoords="offset points", xytext=(4, 4), fontsize=8)
    for t, dx, dy in result.scenario["pushes"]:
        k = int(np.searchsorted(result.time, t))
        if 0 < k < len(result):
            x0, y0 = result.pose[k - 1, :2]
            ax.annotate("", (x0 + dx, y0 + dy), (x0, y0), arrowprops=dict(arrowstyle="->", color="tab:red"))
            ax.annotate(f"push {t:g} s", (x0, y0), color="tab:red", fontsize=8, xytext=(0, -12),
                        textcoords="offset points")
    ax.set_xlabel("X_I [m]")
    ax.set_ylabel("Y_I [m]")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title("Base path, top view")
    return _save(fig, path)


def tool_path(result: Result, path: Path) -> Path:
    """The tool point in 3D (arm frame) with the targets and the commanded arm path."""
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    p = result.tool_arm * 1e3
    ax.plot(p[:, 0], p[:, 1], p[:, 2], lw=1.2, label="tool point")
    if result.scenario.get("arm_path"):
        # The commanded path beside the tool's, sampled every millisecond.
        commanded = _core.ArmPath(result.scenario)
        c = commanded.sample(np.arange(0.0, commanded.duration + 1e-3, 1e-3))["tool"] * 1e3
        ax.plot(c[:, 0], c[:, 1], c[:, 2], lw=0.8, ls="--", color="0.4", label="commanded path")
    targets = np.asarray([t[:3] for t in result.scenario["arm_targets"]], dtype=float) * 1e3
    if len(targets):
        ax.scatter(targets[:, 0], targets[:, 1], targets[:, 2], color="tab:red", label="targets")
        for i, (x, y, z) in enumerate(targets):
            ax.text(x, y, z, f" {i + 1}", color="tab:red")
    ax.set_xlabel("X_a [mm]")
    ax.set_ylabel("Y_a [mm]")
    ax.set_zlabel("Z_a [mm]")
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title("Tool path in the arm frame")
    return _save(fig, path)


def all_figures(result: Result, out_dir: Path, progress=None) -> list[Path]:
    """Every figure; `progress(text)` is called before each."""
    out_dir.mkdir(parents=True, exist_ok=True)
    figures = [
        (wheel_speeds, "fig13_14_wheel_speeds.png"),
        (joint_angles, "fig15_17_joint_angles.png"),
        (disturbance, "fig18_disturbance.png"),
        (base_path, "base_path.png"),
        (tool_path, "tool_path_3d.png"),
        (arm_phase_3d, "arm_phase_3d.png"),
    ]
    written = []
    for i, (draw, name) in enumerate(figures):
        if progress:
            progress(f"figure {i + 1}/{len(figures)}: {name}")
        written.append(draw(result, out_dir / name))
    return written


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
    trail, = top.plot([], [], lw=1.2, color="tab:blue")
    here, = top.plot([], [], "k^", ms=7)
    top.set_aspect("equal", adjustable="datalim")
    top.set_xlabel("X_I [m]", fontsize=8)
    top.set_ylabel("Y_I [m]", fontsize=8)
    top.tick_params(labelsize=7)
    top.grid(alpha=0.3)
    warp.plot(np.arange(len(idx)), result.time[idx], color="tab:blue", lw=1)
    warp.fill_between(np.arange(len(idx)), 0, result.time[-1], where=in_arm, color="tab:orange", alpha=0.3,
                      label="arm phase")
    cursor = warp.axvline(0, color="k", lw=1)
    warp.set_xlabel("frame", fontsize=8)
    warp.set_ylabel("t [s]", fontsize=8)
    warp.tick_params(labelsize=7)
    warp.legend(loc="upper left", fontsize=7)
    title = fig.suptitle("")
    images = []
    drawn = []
    try:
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
            fig.canvas.draw()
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


def identification(ident, path: Path) -> Path:
    """An identified model against its log: data and fit over time, the input, the residual."""
    log = ident.log
    fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True, gridspec_kw={"height_ratios": [3, 1, 1]})
    unit = "rad/s" if log.output_kind == "speed" else "rad"
    label = {"counts": "angle from counts", "speed_rad_s": "speed", "angle_rad": "angle", "angle_deg": "angle"}
    axes[0].plot(log.time_s, log.output, ".", ms=2, color="0.45", label=f"log ({label[log.output_column]})")
    axes[0].plot(log.time_s, ident.fitted, lw=1.2, color="tab:blue", label=f"fit {ident.fit_percent:.2f} %")
    axes[0].set_ylabel(f"output [{unit}]")
    axes[0].legend(loc="best", fontsize=8)
    axes[1].step(log.time_s, log.input, where="post", lw=1, color="tab:orange")
    axes[1].set_ylabel("V" if log.input_column != "command" else "command")
    axes[2].plot(log.time_s, log.output - ident.fitted, lw=0.8, color="tab:red")
    axes[2].set_ylabel(f"residual [{unit}]")
    axes[2].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    p = ident.parameters
    text = ", ".join(f"{k} = {v:.4g}" for k, v in p.items())
    fig.suptitle(f"{ident.model} identified from {Path(log.path).name}: {text}", fontsize=10)
    return _save(fig, path)


def replay(report, path: Path) -> Path:
    """A replay: each compared signal, log against model, with its error below."""
    names = list(report.series)
    cols = 2 if len(names) > 3 else 1
    rows = -(-len(names) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(7 * cols, 2.1 * rows + 0.8), sharex=True, squeeze=False)
    units = {e.name: (e.unit, e.rms_error) for e in report.errors}
    for ax, name in zip(axes.flat, names):
        t, log, sim = report.series[name]
        unit, rms = units[name]
        ax.plot(t, log, ".", ms=1.5, color="0.45", label="log")
        ax.plot(t, sim, lw=1.0, color="tab:blue", label=f"model (RMS error {rms:.3g} {unit})")
        ax.set_ylabel(f"{name} [{unit}]", fontsize=8)
        ax.legend(loc="best", fontsize=7)
        ax.grid(alpha=0.3)
    for ax in axes.flat[len(names):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(f"replay of {Path(report.bag).name} on scenario {report.scenario['name']!r}: model against log",
                 fontsize=10)
    return _save(fig, path)


def loop_analysis(analysis, path: Path) -> Path:
    """Each loop's Bode (gain, phase), Nyquist and Nichols plots, the continuous loop with the
    exact delay, the sampled loop and the Pade loop overlaid; crossovers and -1 marked."""
    import numpy as np

    names = list(analysis.loops)
    fig, axes = plt.subplots(len(names), 4, figsize=(17, 3.3 * len(names)), squeeze=False)
    styles = {"continuous": ("tab:blue", "-", "exact delay"), "sampled": ("tab:orange", "--", "sampled (ZOH, z^-d)"),
              "pade": ("tab:green", ":", f"Pade ({analysis.pade_order},{analysis.pade_order})")}
    for row, name in enumerate(names):
        loop = analysis.loops[name]
        m = analysis.margins[(name, "continuous")]
        centre = m.gain_crossover_rad_s if np.isfinite(m.gain_crossover_rad_s) else 1.0
        w = np.logspace(np.log10(centre) - 3, min(np.log10(centre) + 3, np.log10(loop.nyquist_rad_s()) - 1e-6), 3000)
        ax_mag, ax_phase, ax_nyq, ax_nic = axes[row]
        for kind, (color, style, label) in styles.items():
            L = loop.response(w, kind, analysis.pade_order)
            mag_db = 20 * np.log10(np.abs(L))
            phase = np.degrees(np.unwrap(np.angle(L)))
            ax_mag.semilogx(w, mag_db, style, color=color, lw=1.2, label=label)
            ax_phase.semilogx(w, phase, style, color=color, lw=1.2)
            ax_nyq.plot(L.real, L.imag, style, color=color, lw=1.2)
            ax_nic.plot(phase, mag_db, style, color=color, lw=1.2)
        ax_mag.axhline(0, color="0.6", lw=0.8)
        ax_phase.axhline(-180, color="0.6", lw=0.8)
        low, high = ax_phase.get_ylim()
        ax_phase.set_ylim(max(low, -540), high)  # a dead time's phase falls without end
        for x in (m.gain_crossover_rad_s, m.phase_crossover_rad_s):
            if np.isfinite(x):
                ax_mag.axvline(x, color="0.8", lw=0.8)
                ax_phase.axvline(x, color="0.8", lw=0.8)
        circle = np.exp(1j * np.linspace(0, 2 * np.pi, 400))
        ax_nyq.plot(circle.real, circle.imag, color="0.8", lw=0.8)
        ax_nyq.plot(-1 + circle.real / m.sensitivity_peak, circle.imag / m.sensitivity_peak, color="tab:red", lw=0.8,
                    label=f"1/Ms circle (Ms {m.sensitivity_peak:.3f})")
        ax_nyq.plot([-1], [0], "r+", ms=10)
        ax_nyq.set_xlim(-3, 1.5)
        ax_nyq.set_ylim(-2.5, 2.5)
        ax_nyq.set_aspect("equal")
        ax_nic.plot([-180], [0], "r+", ms=10)
        ax_nic.set_ylim(-40, 40)
        ax_nic.set_xlim(-360, 0)
        ax_mag.set_ylabel(f"{name}\n|L| [dB]")
        ax_phase.set_ylabel("arg L [deg]")
        ax_nyq.set_xlabel("Re L")
        ax_nyq.set_ylabel("Im L")
        ax_nic.set_xlabel("arg L [deg]")
        ax_nic.set_ylabel("|L| [dB]")
        for ax in (ax_mag, ax_phase):
            ax.set_xlabel("omega [rad/s]")
        ax_mag.set_title(f"{loop.description}: PM {m.phase_margin_deg:.1f} deg at {m.gain_crossover_rad_s:.3g} rad/s, "
                         f"GM {m.gain_margin_db:.1f} dB, DM {1e3 * m.delay_margin_s:.4g} ms", fontsize=8, loc="left")
        if row == 0:
            ax_mag.legend(fontsize=7, loc="lower left")
        ax_nyq.legend(fontsize=7, loc="lower right")
        for ax in axes[row]:
            ax.grid(alpha=0.3)
    fig.suptitle(f"Loops of scenario {analysis.scenario['name']!r}: Bode, Nyquist, Nichols", fontsize=11)
    return _save(fig, path)


def sweep(dataset, summary: str, path: Path) -> Path:
    """`summary` (a summary key, or key[i] for one entry of a vector) against the swept axes: a
    map over two grid axes when the sweep has exactly those, otherwise one scatter panel per swept
    field; runs the core refused are counted in the title."""
    from .sweeps import select_summary, swept_fields

    lengths = {n.split(".", 1)[1]: (dataset[n].shape[1] if dataset[n].ndim == 2 else 0)
               for n in dataset.data_vars if n.startswith("summary.")}
    key, index = select_summary(lengths, summary)
    values = dataset[f"summary.{key}"]
    if index is not None:
        values = values[:, index]
    if values.dtype.kind not in "fiub":
        raise ValueError(f"summary {summary!r}: not a number ({values.dtype})")
    status = dataset["status"].values
    y = np.where(status == 1, values.values.astype(float), np.nan)
    swept = swept_fields(dataset)
    dims = list(dict.fromkeys(dataset[n].attrs["sweep_dim"] for n in swept))
    refused, pending = int(np.count_nonzero(status == 2)), int(np.count_nonzero(status == 0))
    note = f"{int(np.count_nonzero(status == 1))} runs" + (f", {refused} refused by the core" if refused else "") + (
        f", {pending} not computed" if pending else "")
    grid = [n for n in swept if dataset[n].attrs["sweep_kind"] in ("grid", "values")
            and dataset[n].dtype.kind in "fiu"]
    if len(dims) == 2 and len(swept) == 2 and len(grid) == 2:
        xs, ys = (np.unique(dataset[n].values) for n in grid)
        image = np.full((len(ys), len(xs)), np.nan)
        ix = np.searchsorted(xs, dataset[grid[0]].values)
        iy = np.searchsorted(ys, dataset[grid[1]].values)
        image[iy, ix] = y
        fig, ax = plt.subplots(figsize=(7, 5.5))
        mesh = ax.pcolormesh(xs, ys, image, shading="nearest")
        fig.colorbar(mesh, ax=ax, label=summary)
        ax.set(xlabel=grid[0], ylabel=grid[1])
    else:
        fig, axes = plt.subplots(1, len(swept), figsize=(4.5 * len(swept), 4), sharey=True, squeeze=False)
        for ax, n in zip(axes[0], swept):
            x = dataset[n].values
            if x.dtype.kind not in "fiub":
                labels, x = np.unique(x, return_inverse=True)
                ax.set_xticks(range(len(labels)), labels, rotation=30, fontsize=7)
            ax.scatter(x, y, s=10, alpha=0.6)
            ax.set_xlabel(n)
            ax.grid(True, alpha=0.3)
        axes[0][0].set_ylabel(summary)
    blank = int(np.count_nonzero((status == 1) & ~np.isfinite(y)))
    if blank:
        note += f", {blank} without a finite value" + (" (blank)" if len(dims) == 2 else "")
    fig.suptitle(f"{summary} over the sweep ({note})")
    return _save(fig, Path(path))

# SPDX-License-Identifier: BSD-3-Clause
"""The paper's figures (Fig. 13-18) and more, from a Result, with matplotlib's Agg backend."""
from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import animation  # noqa: E402

from ._files import atomic_path  # noqa: E402
from .result import MODES, Result  # noqa: E402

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
    """The tool point in 3D (arm frame) with the targets."""
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    p = result.tool_arm * 1e3
    ax.plot(p[:, 0], p[:, 1], p[:, 2], lw=1.2, label="tool point")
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
    ]
    written = []
    for i, (draw, name) in enumerate(figures):
        if progress:
            progress(f"figure {i + 1}/{len(figures)}: {name}")
        written.append(draw(result, out_dir / name))
    return written


def _arm_side_points(result: Result, k: int) -> np.ndarray:
    """Shoulder, elbow and wrist in the arm plane (r, z) [mm] from the measured joint angles."""
    s = result.scenario
    theta2 = result.joint_angle[k, 1]
    theta30 = result.elbow[k, 1]
    l2, l3, h1 = s["arm.l2"], s["arm.l3"], s["arm.h1"]
    shoulder = np.array([0.0, h1])
    elbow = shoulder + l2 * np.array([-math.cos(theta2), math.sin(theta2)])
    wrist = elbow + l3 * np.array([-math.cos(theta2 + theta30), math.sin(theta2 + theta30)])
    return np.vstack([shoulder, elbow, wrist]) * 1e3


def animate(result: Result, path: Path, frames: int = 240, fps: int = 20, progress=None) -> Path:
    """GIF: the base from above (left) and the arm from the side (right), Pillow writer."""
    n = len(result)
    # Spend half the frames on the drive and half on the arm phase, which lasts about a second.
    switch = result.summary["switch_time_s"]
    k_switch = int(np.searchsorted(result.time, switch)) if not math.isnan(switch) else n - 1
    drive = np.linspace(0, max(k_switch - 1, 0), frames // 2).astype(int)
    arm = np.linspace(k_switch, n - 1, frames - frames // 2).astype(int)
    idx = np.concatenate([drive, arm])
    fig, (top, side) = plt.subplots(1, 2, figsize=(11, 4.5), gridspec_kw={"width_ratios": [1.6, 1]})
    w = np.asarray(result.scenario["waypoints"])
    top.plot(w[:, 0], w[:, 1], "o--", color="0.6", lw=0.8, ms=4)
    trail, = top.plot([], [], lw=1)
    body, = top.plot([], [], "k-", lw=2)
    top.set_xlim(w[:, 0].min() - 1, w[:, 0].max() + 2)
    top.set_ylim(w[:, 1].min() - 1, w[:, 1].max() + 1)
    top.set_aspect("equal")
    top.set_xlabel("X_I [m]")
    top.set_ylabel("Y_I [m]")
    top.grid(alpha=0.3)
    arm_line, = side.plot([], [], "o-", lw=3, color="tab:orange")
    side.set_xlim(-100, 180)
    side.set_ylim(-80, 180)
    side.set_aspect("equal")
    side.set_xlabel("r from the shoulder [mm]")
    side.set_ylabel("z [mm]")
    side.grid(alpha=0.3)
    title = fig.suptitle("")
    half_track = result.scenario["drive.half_track_m"]

    def frame(i: int):
        if progress and i % 40 == 0:
            progress(f"animation frame {i + 1}/{len(idx)}")
        k = idx[i]
        x, y, th = result.pose[k, 0], result.pose[k, 1], result.pose[k, 2]
        trail.set_data(result.pose[: k + 1, 0], result.pose[: k + 1, 1])
        nx, ny = -math.sin(th) * half_track, math.cos(th) * half_track
        body.set_data([x - nx, x + nx, x + 0.4 * math.cos(th)], [y - ny, y + ny, y + 0.4 * math.sin(th)])
        pts = _arm_side_points(result, k)
        arm_line.set_data(pts[:, 0], pts[:, 1])
        title.set_text(f"t = {result.time[k]:7.2f} s   mode: {MODES[result.mode[k]]}")
        return trail, body, arm_line, title

    anim = animation.FuncAnimation(fig, frame, frames=len(idx), blit=False)
    try:
        with atomic_path(path) as tmp:
            anim.save(tmp, writer=animation.PillowWriter(fps=fps))
    finally:
        plt.close(fig)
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

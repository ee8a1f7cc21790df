# SPDX-License-Identifier: BSD-3-Clause
"""The paper's figures of a run: wheel speeds, joint angles, the disturbance, the base's and the tool's paths."""
from __future__ import annotations

import math
from pathlib import Path
import matplotlib.pyplot as plt

import numpy as np

from .. import _core
from .._files import atomic_path
from ..result import Result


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

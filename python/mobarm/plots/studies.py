# SPDX-License-Identifier: BSD-3-Clause
"""Figures of studies (an identification's fit, a replay, a loop analysis, a sweep) and every figure of a run at once."""
from __future__ import annotations

from pathlib import Path
import matplotlib.pyplot as plt

import numpy as np

from ..result import Result
from .figures import _save, base_path, disturbance, joint_angles, tool_path, wheel_speeds
from .animation import arm_phase_3d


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
    from ..sweeps import select_summary, swept_fields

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

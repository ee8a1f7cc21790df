# SPDX-License-Identifier: BSD-3-Clause
"""The paper scenario's gains tuned for its switch time within every loop's margins (phase
margin >= 45 deg, Ms <= 1.6): the study, a Markdown table (docs/guide/tuning.md's) and a figure
of the tuned run beside the paper's.

    .venv/bin/python examples/tune_paper.py [--out results/tune]

The candidates run on the exact engine here, so that the study does not depend on the CPU's
vector width (the batched engine agrees to rounding, which a seeded sampler can still amplify
into another path); `mobarm tune` uses the batched engine.
"""
from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import mobarm
from mobarm import analysis, tune

TRIALS, POPULATION, SEED = 96, 16, 1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/tune")
    out = Path(parser.parse_args().out)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as folder:
        result = tune.tune("paper", objective="switch_time_s", trials=TRIALS, population=POPULATION, seed=SEED,
                           storage=Path(folder) / "study.db", engine="exact", threads=2)
    tuned_file = result.to_toml(out / "paper_tuned.toml")
    paper = mobarm.load_scenario("paper")
    tuned = mobarm.load_scenario(str(tuned_file))
    runs = {"paper": mobarm.run(paper, decimation=100), "tuned": mobarm.run(tuned, decimation=100)}
    margins = {name: {n: analysis.margins(loop, "sampled") for n, loop in analysis.loops(s).items()}
               for name, s in (("paper", paper), ("tuned", tuned))}
    print("| | paper | tuned |")
    print("|---|---|---|")
    for key in result.parameters:
        print(f"| `{key}` | {result.baseline[key]:.6g} | {result.parameters[key]:.6g} |")
    for label, get in (("switch to the arm [s]", lambda r: r.summary["switch_time_s"]),
                       ("last arm target reached [s]", lambda r: max(r.summary["target_reached_s"])),
                       ("peak wheel voltage [V]", lambda r: max(r.summary["peak_voltage_v"]))):
        print(f"| {label} | {get(runs['paper']):.4f} | {get(runs['tuned']):.4f} |")
    for loop in margins["paper"]:
        a, b = margins["paper"][loop], margins["tuned"][loop]
        print(f"| {loop} loop: PM [deg] / Ms | {a.phase_margin_deg:.2f} / {a.sensitivity_peak:.3f} | "
              f"{b.phase_margin_deg:.2f} / {b.sensitivity_peak:.3f} |")
    print(f"\nswitch time {result.baseline_objective:.4f} s -> {result.objective:.4f} s "
          f"({100 * (result.objective / result.baseline_objective - 1):+.2f} %) in {result.trials} trials, "
          f"{result.infeasible} infeasible")
    figure(runs, out / "tuned_vs_paper.png")


def figure(runs: dict[str, mobarm.Result], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(13, 7.5))
    for name, style in (("paper", "-"), ("tuned", "--")):
        r = runs[name]
        s = r.summary
        axes[0, 0].plot(r.pose[:, 0], r.pose[:, 1], style, lw=1.2, label=f"{name}: arm at {s['switch_time_s']:.2f} s")
        axes[0, 1].plot(r.time, r.wheel_speed[:, 0], style, lw=1, label=f"{name}, right")
        axes[1, 0].plot(r.time, r.wheel_voltage[:, 0], style, lw=1, label=f"{name}, right")
        for j, label in enumerate(("theta1", "theta2", "theta3")):
            axes[1, 1].plot(r.time, r.joint_angle[:, j], style, lw=1, label=f"{name} {label}" if j == 0 else None)
    axes[0, 0].set_xlabel("x [m]")
    axes[0, 0].set_ylabel("y [m]")
    axes[0, 0].set_aspect("equal")
    axes[0, 0].set_title("base path")
    axes[0, 1].set_ylabel("wheel speed [rad/s]")
    axes[0, 1].set_title("right wheel speed")
    axes[1, 0].set_ylabel("voltage [V]")
    axes[1, 0].set_title("right wheel voltage")
    axes[1, 1].set_ylabel("servo angle [rad]")
    axes[1, 1].set_title("servo angles")
    axes[1, 1].set_xlim(min(runs["tuned"].summary["switch_time_s"], runs["paper"].summary["switch_time_s"]) - 1,
                        max(max(runs[n].summary["target_reached_s"]) for n in runs) + 1)
    for ax in axes.flat:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    for ax in (axes[0, 1], axes[1, 0], axes[1, 1]):
        ax.set_xlabel("time [s]")
    fig.suptitle("The paper's gains and the tuned ones (switch time within PM >= 45 deg, Ms <= 1.6)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


if __name__ == "__main__":
    main()

# SPDX-License-Identifier: BSD-3-Clause
"""What the paper's 20-slot encoders do to its scenario: the closed loop on exact wheel speeds
against the same loop on encoder feedback, as a Markdown table (docs/guide/identification.md's) and a figure.

    .venv/bin/python examples/encoder_feedback.py [--out results/encoder]
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

import mobarm

VARIANTS = [
    ("exact speed (the paper's model)", {}),
    ("20 slots, 1 channel, counts per 10 ms", {"sensors.wheel_feedback": "encoder"}),
    ("20 slots, 1 channel, counts per 50 ms", {"sensors.wheel_feedback": "encoder",
                                               "sensors.encoder.sample_period_s": 0.05}),
    ("20 slots, 1 channel, edge timing 4 us", {"sensors.wheel_feedback": "encoder",
                                               "sensors.encoder.estimator": "edge_timing"}),
    ("20 slots, quadrature x4, edge timing 4 us", {"sensors.wheel_feedback": "encoder",
                                                   "sensors.encoder.estimator": "edge_timing",
                                                   "sensors.encoder.channels": "quadrature",
                                                   "sensors.encoder.edges_per_slot": 4}),
]
DECIMATION = 10  # 1 ms records: chatter below 500 Hz is seen


def smooth(x: np.ndarray, n: int) -> np.ndarray:
    return np.convolve(x, np.ones(n) / n, mode="same")


def measure(result: mobarm.Result, scenario: dict) -> dict[str, float]:
    driving = (result.mode == int(mobarm.Mode.driving)) & (result.time > 1.0)
    u = result.wheel_voltage[:, 0]
    window = int(round(0.1 / (scenario["dt"] * DECIMATION)))
    edges = scenario["sensors.encoder.slots"] * scenario["sensors.encoder.edges_per_slot"]
    exact_count = np.floor(result.wheel_angle[-1] * edges / (2 * math.pi))
    return {
        "switch_s": result.summary["switch_time_s"],
        "ripple": float(np.sqrt(np.mean((result.wheel_speed_estimate[driving, 0] - result.wheel_speed[driving, 0]) ** 2))),
        "chatter": float(np.sqrt(np.mean((u[driving] - smooth(u, window)[driving]) ** 2))),
        "miscount": float(np.max(np.abs(result.encoder_count[-1] - exact_count))),
        "target_mm": 1e3 * max(result.summary["target_error_m"]),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results/encoder")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows, results = [], []
    for name, sets in VARIANTS:
        scenario = mobarm.load_scenario("paper", **sets)
        result = mobarm.run(scenario, decimation=DECIMATION)
        rows.append((name, measure(result, scenario)))
        results.append((name, result))
    print("| wheel feedback | switch [s] | speed-estimate error RMS [rad/s] | voltage chatter RMS [V] "
          "| miscounted edges | worst arm target [mm] |")
    print("|---|---|---|---|---|---|")
    for name, m in rows:
        print(f"| {name} | {m['switch_s']:.3f} | {m['ripple']:.3f} | {m['chatter']:.3f} | {m['miscount']:.0f} "
              f"| {m['target_mm']:.4f} |")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for name, r in results:
        window = (r.time > 20.0) & (r.time < 22.0)
        axes[0].plot(r.time[window], r.wheel_speed_estimate[window, 0] if "slots" in name else r.wheel_speed[window, 0],
                     lw=0.9, label=name)
        axes[1].plot(r.time[window], r.wheel_voltage[window, 0], lw=0.9, label=name)
    axes[0].set_ylabel("right wheel speed the loop reads [rad/s]")
    axes[1].set_ylabel("right wheel voltage [V]")
    axes[1].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="lower right")
    fig.suptitle("Paper scenario, 20 s to 22 s: the wheel loop on exact speed and on 20-slot encoders")
    fig.tight_layout()
    fig.savefig(out / "encoder_feedback.png", dpi=120)
    print(f"wrote {out / 'encoder_feedback.png'}")


if __name__ == "__main__":
    main()

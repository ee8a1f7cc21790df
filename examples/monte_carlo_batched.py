# SPDX-License-Identifier: BSD-3-Clause
"""Monte Carlo over the identified plants: how much the wheel-speed and joint step responses of the
paper's PI loops spread when the wheel plant and the servo lag are only known to +-10 %. Every
robot draws its own wheel b0, a1, a0 and servo gain and time constant; all of them are stepped
together at the setpoints level by mobarm.BatchedRobot (the inner PI loops and plants in vector
instructions). Prints a Markdown table of percentiles and draws the responses' bands.

    .venv/bin/python examples/monte_carlo_batched.py [--robots 2048] [--out results/monte_carlo]
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import mobarm

WHEEL_STEP = 20.0  # rad/s, both wheels
JOINT_STEP = (1.5, 1.8)  # rad, the elbow servo from home to this
DURATION_S = 3.0
DECIMATION = 20  # records every 2 ms


def nominal_gains(s: dict) -> dict[str, float]:
    """The paper's tuning rules applied once, to the nominal plants (as a firmware is tuned): the
    wheel PI by the modulus optimum, the servo PI by SIMC with tau_c = the dead time."""
    poles = np.roots([1.0, s["wheel.a1"], s["wheel.a0"]]).real
    slow, fast = sorted(-1.0 / poles, reverse=True)
    wheel = mobarm.modulus_optimum(s["wheel.b0"] / s["wheel.a0"], slow, fast)
    servo = mobarm.simc_first_order_dead_time(s["servo.gain"], s["servo.time_constant_s"], s["servo.delay_s"],
                                              s["servo.delay_s"])
    return {"wheel_gains.kc": wheel[0], "wheel_gains.ti_s": wheel[1], "servo_gains.kc": servo[0],
            "servo_gains.ti_s": servo[1]}


def draw(robots: int, spread: float, seed: int) -> tuple[list[dict], np.ndarray]:
    """`robots` scenarios with their plant parameters drawn uniformly within +-spread of the paper's,
    every one with the gains tuned on the nominal plants."""
    base = mobarm.load_scenario("paper")
    base = {**base, **nominal_gains(base)}
    keys = ("wheel.b0", "wheel.a1", "wheel.a0", "servo.gain", "servo.time_constant_s")
    factors = np.random.default_rng(seed).uniform(1 - spread, 1 + spread, size=(robots, len(keys)))
    factors[0] = 1.0  # robot 0 is the nominal one
    return [{**base, "pushes": [], **{k: base[k] * f for k, f in zip(keys, row)}} for row in factors], factors


def responses(scenarios: list[dict], threads: int) -> dict[str, np.ndarray]:
    n, steps = len(scenarios), round(DURATION_S / scenarios[0]["dt"])
    batch = mobarm.BatchedRobot(scenarios)
    batch.reset([0.0, 0.0, 0.0], [1.5, 1.5, JOINT_STEP[0], 0.4])
    wheel = np.broadcast_to([WHEEL_STEP, WHEEL_STEP], (steps, n, 2))  # read in place: no copy
    joint = np.broadcast_to([1.5, 1.5, JOINT_STEP[1], 0.4], (steps, n, 4))
    return batch.simulate(wheel, joint, threads=threads, decimation=DECIMATION)


def metrics(out: dict[str, np.ndarray], dt: float) -> dict[str, np.ndarray]:
    """Per robot: the right wheel's overshoot [%] and 2 % settling time [s]; the elbow servo's."""
    t = np.arange(out["pose"].shape[0]) * dt * DECIMATION

    def step_metrics(y: np.ndarray, start: float, target: float) -> tuple[np.ndarray, np.ndarray]:
        size = target - start
        overshoot = 100 * np.maximum(0.0, (y - target) / size).max(axis=0)
        outside = np.abs(y - target) > 0.02 * abs(size)
        last = np.where(outside.any(axis=0), outside.shape[0] - 1 - np.argmax(outside[::-1], axis=0), -1)
        return overshoot, t[np.minimum(last + 1, t.size - 1)]

    w_over, w_settle = step_metrics(out["wheel_speeds"][:, :, 0], 0.0, WHEEL_STEP)
    j_over, j_settle = step_metrics(out["joint_angles"][:, :, 2], *JOINT_STEP)
    return {"wheel overshoot [%]": w_over, "wheel settling time [s]": w_settle,
            "elbow overshoot [%]": j_over, "elbow settling time [s]": j_settle}


def table(m: dict[str, np.ndarray]) -> str:
    lines = ["| metric | nominal | 5 % | median | 95 % |", "|---|---|---|---|---|"]
    for name, v in m.items():
        p5, p50, p95 = np.percentile(v, [5, 50, 95])
        lines.append(f"| {name} | {v[0]:.3g} | {p5:.3g} | {p50:.3g} | {p95:.3g} |")
    return "\n".join(lines)


def figure(out: dict[str, np.ndarray], dt: float, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.arange(out["pose"].shape[0]) * dt * DECIMATION
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
    for ax, y, title, unit, seconds in (
            (axes[0], out["wheel_speeds"][:, :, 0], "right wheel speed", "rad/s", DURATION_S),
            (axes[1], out["joint_angles"][:, :, 2], "elbow servo angle", "rad", 0.25)):
        lo, p25, p75, hi = np.percentile(y, [2.5, 25, 75, 97.5], axis=1)
        ax.fill_between(t, lo, hi, color="tab:blue", alpha=0.2, label="95 % of robots")
        ax.fill_between(t, p25, p75, color="tab:blue", alpha=0.4, label="50 % of robots")
        ax.plot(t, y[:, 0], color="k", lw=1, label="nominal plant")
        ax.set(title=f"{title}, {y.shape[1]} robots", xlabel="time [s]", ylabel=f"{title} [{unit}]",
               xlim=(0, seconds))
        ax.grid(alpha=0.3)
    axes[0].legend(loc="lower right")
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robots", type=int, default=2048)
    parser.add_argument("--spread", type=float, default=0.10, help="relative half-width of the draw")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--out", type=Path, default=Path("results/monte_carlo"))
    args = parser.parse_args()
    scenarios, _ = draw(args.robots, args.spread, args.seed)
    start = time.perf_counter()
    out = responses(scenarios, args.threads)
    seconds = time.perf_counter() - start
    dt = scenarios[0]["dt"]
    args.out.mkdir(parents=True, exist_ok=True)
    figure(out, dt, args.out / "monte_carlo.png")
    print(f"{args.robots} robots x {DURATION_S} s at dt = {dt} s in {seconds:.2f} s "
          f"({mobarm.BatchedRobot(scenarios[:1]).instruction_level}, {args.threads} threads)\n")
    print(table(metrics(out, dt)))


if __name__ == "__main__":
    main()

# SPDX-License-Identifier: BSD-3-Clause
"""Cross-entropy search over a linear policy on the reach task, numpy only.

    python examples/reach_cem.py            # prints the mean return per iteration

The policy maps the goal (the last three observation entries, in the arm frame) to the three arm
joints' setpoints: a[2:5] = tanh(W (10 goal) + b), 12 parameters (the wheels and the gripper get 0). The whole population
is one native vector environment: every candidate drives its own robots, and all of them step in
one C++ call per control period.
"""
from __future__ import annotations

import numpy as np

from mobarm.gym import MobarmVectorEnv

FEATURES = slice(-3, None)  # the goal [m], scaled by 10 to order one
JOINTS = slice(2, 5)
SIZE = 3 * 3 + 3


def evaluate(env: MobarmVectorEnv, weights: np.ndarray, episodes: int, seed: int) -> np.ndarray:
    """Mean return of each policy (rows of `weights`) over `episodes` episodes, with the same goals
    for every policy (environment row c * episodes + e is policy c's episode e)."""
    count = weights.shape[0]
    w = weights[:, :9].reshape(count, 3, 3)
    b = weights[:, 9:]
    obs, _ = env.reset(seed=[seed + e for _ in range(count) for e in range(episodes)])
    returns = np.zeros(count * episodes)
    done = np.zeros(count * episodes, dtype=bool)
    while not done.all():
        features = 10.0 * obs[:, FEATURES].reshape(count, episodes, 3).astype(np.float64)
        actions = np.zeros((count * episodes, 6))
        actions[:, JOINTS] = np.tanh(np.einsum("caf,cef->cea", w, features) + b[:, None, :]).reshape(-1, 3)
        obs, reward, terminated, truncated, _ = env.step(actions)
        returns += np.where(done, 0.0, reward)
        done |= terminated | truncated
    return returns.reshape(count, episodes).mean(axis=1)


def train(iterations: int = 10, population: int = 32, elite: int = 8, episodes: int = 8, seed: int = 0,
          verbose: bool = False) -> list[float]:
    """The mean return of the mean policy on fixed held-out goals, before each iteration and after
    the last."""
    env = MobarmVectorEnv(num_envs=population * episodes, task="reach")
    held_out = MobarmVectorEnv(num_envs=episodes, task="reach")
    rng = np.random.default_rng(seed)
    # Start at the arm's home pose (the first observation's servo angles over their 0..pi range).
    home, _ = held_out.reset(seed=0)
    mean, std = np.zeros(SIZE), np.full(SIZE, 0.3)
    mean[9:] = np.arctanh(np.clip(2.0 * home[0, :3] / np.pi - 1.0, -0.99, 0.99))
    history = []
    for it in range(iterations + 1):
        history.append(float(evaluate(held_out, mean[None, :], episodes, seed=10_000)[0]))
        if verbose:
            print(f"iteration {it:3d}: mean return {history[-1]:9.3f}")
        if it == iterations:
            break
        candidates = mean + std * rng.standard_normal((population, SIZE))
        scores = evaluate(env, candidates, episodes, seed=int(rng.integers(1 << 30)))
        best = candidates[np.argsort(scores)[-elite:]]
        mean, std = best.mean(axis=0), best.std(axis=0) + 0.01
    return history


if __name__ == "__main__":
    train(verbose=True)

# SPDX-License-Identifier: BSD-3-Clause
"""Gymnasium environments on the C++ closed loop, registered on import.

    import gymnasium as gym
    import mobarm.gym  # registers mobarm/Reach-v0, mobarm/GoTo-v0, mobarm/Paper-v0, mobarm/Path-v0

    env = gym.make("mobarm/Reach-v0", command_level="setpoints", control_period_s=0.02)
    envs = gym.make_vec("mobarm/Reach-v0", num_envs=64, vectorization_mode="vector_entry_point")

Tasks, actions, observations and rewards are defined once, in C++ (``mobarm/host/task_episode.hpp``);
the single environment is that batch with one robot, the vector environment the same batch with
N, stepped in one call with the GIL released and split over threads. Actions are six numbers in
[-1, 1] read at the command level chosen (``plant_inputs``, ``setpoints`` or ``task``), held for
the control period (the action repeat, default 20 ms = 200 ticks). Observations are float32 and
hold what the robot measures: servo angles behind their 12.8 ms dead time, wheel speeds, the pose.

The scenario (a preset name, a TOML file or a dict) runs without its pushes unless ``pushes=True``
is given: a task inherits no disturbance by accident.  Every option is checked when the environment
is built; ``reset(options={"scenario": ...})`` takes a preset name, a file or a dict of fields over
the constructor's scenario (``RESET_OPTIONS``), in the single and the vector environment alike.
Ctrl-C stops a step within about 20 ms; the environments must then be reset.
"""
from __future__ import annotations

import math
import os
from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _core
from ._checks import round_ticks, whole
from .scenario import load_scenario

#: The registered Gymnasium ids, by task (``gymnasium.make(ENV_IDS["reach"])``).
ENV_IDS = {"reach": "mobarm/Reach-v0", "goto": "mobarm/GoTo-v0", "paper": "mobarm/Paper-v0", "path": "mobarm/Path-v0"}
_SEED_LIMIT = 2**63
#: The keys ``reset(options=...)`` takes: ``scenario`` (a preset name, a TOML file or a dict of fields
#: over the constructor's scenario), applied from this episode on, as Gymnasium's vector envs pass it.
RESET_OPTIONS = ("scenario",)


def _scenario_of(value: Any, name: str = "scenario") -> dict[str, Any]:
    """A scenario as the environments take it: a preset name or TOML file (str or path), or a dict."""
    if isinstance(value, (str, os.PathLike)):
        return load_scenario(os.fspath(value))
    if isinstance(value, Mapping):
        return dict(value)
    raise mobarm_error(f"{name} = {value!r}: expected a preset name ({', '.join(map(repr, _core.scenario_names()))}), "
                       f"a TOML file or a scenario dict")


def _reset_scenario(options: Any, constructed: Any) -> dict[str, Any] | None:
    """The scenario `reset(options=...)` asks for (None: keep the current one), checked by name.

    ``options["scenario"]`` is a preset name or file (the whole scenario), or a dict of fields
    overriding the scenario the environment was constructed with."""
    if options is None:
        return None
    if not isinstance(options, Mapping):
        raise mobarm_error(f"options = {options!r}: expected a dict (or None)")
    unknown = sorted(set(options) - set(RESET_OPTIONS), key=str)
    if unknown:
        raise mobarm_error(f"options: unknown key {unknown[0]!r} (reset takes {', '.join(map(repr, RESET_OPTIONS))})")
    if "scenario" not in options:
        return None
    given = options["scenario"]
    if isinstance(given, (str, os.PathLike)):
        return _scenario_of(given, "options['scenario']")
    if not isinstance(given, Mapping):
        raise mobarm_error(f"options['scenario'] = {given!r}: expected a preset name, a TOML file or a dict of "
                           f"scenario fields")
    base = _scenario_of(constructed)
    base.update(given)
    return base


def _batch(task: str, scenario: Any, command_level: str, control_period_s: float, num_envs: int,
           autoreset: bool, options: dict[str, Any], engine: str = "exact") -> _core.TaskBatch:
    unknown = sorted(set(options) - set(_core.TASK_OPTIONS))
    if unknown:
        raise mobarm_error(f"{unknown[0]} = {options[unknown[0]]!r}: not an option of the task environments "
                           f"(they take {', '.join(_core.TASK_OPTIONS)})")
    base = _scenario_of(scenario)
    dt = base["dt"]
    try:
        period = float(control_period_s)
    except (TypeError, ValueError):
        period = math.nan
    ticks = round_ticks(period, dt) if math.isfinite(period) and 0 < period / dt < 2**53 else 0
    if ticks < 1 or abs(ticks * dt - period) > 1e-9 * period:
        raise mobarm_error(f"control_period_s = {control_period_s!r}: must be a positive whole number of "
                           f"ticks of dt = {dt} s")
    return _core.TaskBatch(base, task=task, command_level=command_level, num_envs=num_envs,
                           control_ticks=ticks, autoreset=autoreset, engine=engine, **options)


def mobarm_error(message: str) -> Exception:
    return _core.ParameterError(message)


class _Renderer:
    """rgb_array frames with Pillow: the base from above (left), the arm from the side (right)."""

    def __init__(self, width: int = 480, height: int = 240) -> None:
        self.width, self.height = width, height

    def __call__(self, state: dict[str, Any], task: str) -> np.ndarray:
        from PIL import Image, ImageDraw

        image = Image.new("RGB", (self.width, self.height), (255, 255, 255))
        draw = ImageDraw.Draw(image)
        half = self.width // 2
        draw.line([(half, 0), (half, self.height)], fill=(200, 200, 200))
        # Top view, 4 m across, centred on the robot.
        x, y, theta = state["pose"][0], state["pose"][1], state["pose"][2]
        scale = half / 4.0

        def top(px: float, py: float) -> tuple[float, float]:
            return half / 2 + (px - x) * scale, self.height / 2 - (py - y) * scale

        if task == "goto":
            gx, gy, gh = state["goal"]
            cx, cy = top(gx, gy)
            draw.ellipse([cx - 4, cy - 4, cx + 4, cy + 4], outline=(0, 150, 0), width=2)
            draw.line([(cx, cy), top(gx + 0.3 * math.cos(gh), gy + 0.3 * math.sin(gh))], fill=(0, 150, 0), width=2)
        c, s = math.cos(theta), math.sin(theta)
        body = [top(x + 0.2 * c - 0.15 * s, y + 0.2 * s + 0.15 * c), top(x - 0.2 * c - 0.15 * s, y - 0.2 * s + 0.15 * c),
                top(x - 0.2 * c + 0.15 * s, y - 0.2 * s - 0.15 * c), top(x + 0.2 * c + 0.15 * s, y + 0.2 * s - 0.15 * c)]
        draw.polygon(body, outline=(0, 0, 0), fill=(180, 200, 230))
        draw.line([top(x, y), top(x + 0.3 * c, y + 0.3 * s)], fill=(200, 0, 0), width=2)
        # Side view of the arm: radial distance against height, 0.3 m across.
        arm_scale = half / 0.3

        def side(r: float, z: float) -> tuple[float, float]:
            return half + half / 3 + r * arm_scale, self.height * 0.65 - z * arm_scale

        tool = state["tool_arm"]
        r_tool = math.hypot(tool[0], tool[1])
        draw.line([side(0.0, 0.0), side(r_tool, tool[2])], fill=(230, 120, 0), width=4)
        draw.ellipse([*(v - 4 for v in side(r_tool, tool[2])), *(v + 4 for v in side(r_tool, tool[2]))],
                     fill=(230, 120, 0))
        if task in ("reach", "paper", "path"):
            goal = state["goal"]
            gr, gz = side(math.hypot(goal[0], goal[1]), goal[2])
            draw.ellipse([gr - 5, gz - 5, gr + 5, gz + 5], outline=(0, 150, 0), width=2)
        draw.text((4, 4), f"t = {state['time_s']:.2f} s", fill=(0, 0, 0))
        return np.asarray(image, dtype=np.uint8)


class MobarmEnv(gymnasium.Env):
    """One robot on a task ('reach', 'goto', 'paper', 'path'); see the module docstring."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, task: str = "reach", scenario: Any = "paper", command_level: str = "setpoints",
                 control_period_s: float = 0.02, render_mode: str | None = None, **options: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise mobarm_error(f"render_mode = {render_mode!r}: expected None or 'rgb_array'")
        self._args = (task, scenario, command_level, control_period_s, options)
        self._core = _batch(task, scenario, command_level, control_period_s, 1, False, options)
        self.task, self.render_mode = task, render_mode
        self.metadata = {**self.metadata, "render_fps": max(1, round(1.0 / self._core.control_period_s))}
        self.action_space = spaces.Box(-1.0, 1.0, (_core.ACTION_SIZE,), np.float32)
        self.observation_space = spaces.Box(*self._core.observation_bounds, dtype=np.float32)
        self._action = np.zeros((1, _core.ACTION_SIZE))
        self._seeded = False
        self._renderer = _Renderer()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """A new episode; `seed` (an integer in [0, 2**63)) reseeds the episode generator:
        ``(observation, info)``."""
        if seed is not None:
            seed = _seed_value(seed)
        scenario = _reset_scenario(options, self._args[1])
        super().reset(seed=seed)
        if scenario is not None:  # new scenario fields: the batch is rebuilt
            task, _, level, period, extra = self._args
            self._core = _batch(task, scenario, level, period, 1, False, extra)
            self._seeded = False
        if seed is not None:
            self._core.seed(0, seed)
        elif not self._seeded:
            self._core.seed(0, int(self.np_random.integers(_SEED_LIMIT)))
        self._seeded = True
        self._core.reset(0)
        return self._core.observations[0].copy(), {}

    def step(self, action):
        """One action (6 numbers in [-1, 1], read at the command level) held for control_ticks ticks:
        ``(observation, reward, terminated, truncated, info)``."""
        self._action[0] = _checked_action(action, self.action_space.shape)
        self._core.step(self._action, 1)
        return (self._core.observations[0].copy(), float(self._core.rewards[0]), bool(self._core.terminated[0]),
                bool(self._core.truncated[0]), {})

    def render(self):
        """With ``render_mode="rgb_array"``: the current state drawn as an RGB array; else None."""
        if self.render_mode == "rgb_array":
            return self._renderer(self._core.state(0), self.task)
        return None


def _seed_value(seed: Any) -> int:
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < _SEED_LIMIT:
        raise mobarm_error(f"seed = {seed!r}: expected an integer in [0, 2**63)")
    return int(seed)


def _checked_action(action: Any, shape: tuple[int, ...]) -> np.ndarray:
    a = np.asarray(action)
    if a.dtype.kind not in "fiu":
        raise mobarm_error(f"action = {action!r}: expected real numbers (got dtype {a.dtype})")
    if a.shape != shape:
        raise mobarm_error(f"action has shape {a.shape}, expected {shape}")
    return a


class MobarmVectorEnv(VectorEnv):
    """N robots stepped in one C++ call (the GIL released, split over `threads`, 0: one per core),
    next-step autoreset.

    ``engine="exact"`` (the default) steps one closed loop per robot: the same trajectories, bit
    for bit, as ``gymnasium.make_vec(..., vectorization_mode="sync")`` for the same seeds.
    ``engine="batched"`` steps the inner loops and plants of 16 robots at a time in vector lanes
    (every command level: each robot's command taken as its exact closed loop takes it, the task
    level's limiter and IK latch included; the tasks' rewards, goals and observations per robot as
    in the exact engine): the same trajectories within rounding (1e-9 relative), several times
    faster where the task does not read the tool point every tick (``goto``)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, task: str = "reach", scenario: Any = "paper",
                 command_level: str = "setpoints", control_period_s: float = 0.02, threads: int = 0,
                 render_mode: str | None = None, engine: str = "exact", **options: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise mobarm_error(f"render_mode = {render_mode!r}: expected None or 'rgb_array'")
        threads = whole("threads", threads, 0, 4096, error=_core.ParameterError)
        self._args = (task, scenario, command_level, control_period_s, num_envs, options, engine)
        self._core = _batch(task, scenario, command_level, control_period_s, num_envs, True, options, engine)
        self.engine = self._core.engine
        self.num_envs, self.task, self.render_mode, self.threads = self._core.num_envs, task, render_mode, threads
        self.single_action_space = spaces.Box(-1.0, 1.0, (_core.ACTION_SIZE,), np.float32)
        self.single_observation_space = spaces.Box(*self._core.observation_bounds, dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._renderer = _Renderer()
        self._seeded = False

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        """New episodes in every environment; `seed` is one integer (environment i gets seed + i) or
        one per environment: ``(observations, info)``. `options` as the single environment takes
        them, applied to every environment (as ``gymnasium.vector.SyncVectorEnv`` passes them on)."""
        n = self.num_envs
        seeds: list[int | None]
        if seed is None:
            seeds = [None] * n
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, (bool, np.bool_)):
            first = _seed_value(seed)
            seeds = [first + i for i in range(n)]  # what SyncVectorEnv gives its environments
            _seed_value(seeds[-1])
        elif isinstance(seed, (list, tuple, np.ndarray)):
            seeds = [None if s is None else _seed_value(s) for s in seed]
            if len(seeds) != n:
                raise mobarm_error(f"seed has {len(seeds)} entries, expected num_envs = {n}")
        else:
            raise mobarm_error(f"seed = {seed!r}: expected None, an integer or a list of num_envs = {n} integers")
        scenario = _reset_scenario(options, self._args[1])  # everything checked before anything changes
        super().reset(seed=seeds[0] if isinstance(seed, (int, np.integer)) else None)
        if scenario is not None:  # the batch is rebuilt on the new scenario, as each single env is
            task, _, level, period, num_envs, extra, engine = self._args
            self._core = _batch(task, scenario, level, period, num_envs, True, extra, engine)
            self._seeded = False
        for i, s in enumerate(seeds):
            if s is not None:
                self._core.seed(i, s)
            elif not self._seeded:
                self._core.seed(i, int(self.np_random.integers(_SEED_LIMIT)))
            self._core.reset(i)
        self._seeded = True
        return self._core.observations.copy(), {}

    def step(self, actions):
        """One action per environment, shape ``(num_envs, 6)``, stepped on ``threads`` threads with
        next-step autoreset: ``(observations, rewards, terminated, truncated, info)``."""
        self._core.step(_checked_action(actions, self.action_space.shape), self.threads)
        return (self._core.observations.copy(), self._core.rewards.copy(), self._core.terminated.copy(),
                self._core.truncated.copy(), {})

    def render(self):
        """With ``render_mode="rgb_array"``: each environment's state as an RGB array; else None."""
        if self.render_mode == "rgb_array":
            return tuple(self._renderer(self._core.state(i), self.task) for i in range(self.num_envs))
        return None


def _register() -> None:
    for task, env_id in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point="mobarm.gym:MobarmEnv", kwargs={"task": task},
                               vector_entry_point="mobarm.gym:MobarmVectorEnv", disable_env_checker=False)


_register()

__all__ = ["ENV_IDS", "RESET_OPTIONS", "MobarmEnv", "MobarmVectorEnv"]

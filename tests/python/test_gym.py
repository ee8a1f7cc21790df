# SPDX-License-Identifier: BSD-3-Clause
"""Gymnasium environments: the checker, determinism, native vector = sync vector, bad actions,
and a policy that learns."""
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mobarm
import mobarm.gym  # noqa: F401  (registers the environments)
from tolerances import ENGINES_AGREE_REL

LEVELS = ["plant_inputs", "setpoints", "task"]


@pytest.mark.parametrize("env_id", sorted(mobarm.gym.ENV_IDS.values()))
@pytest.mark.parametrize("level", LEVELS)
def test_check_env_passes_without_warnings(env_id, level):
    env = gym.make(env_id, command_level=level, render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=False)
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3


@pytest.mark.parametrize("env_id", sorted(mobarm.gym.ENV_IDS.values()))
def test_same_seed_gives_bit_identical_observations_over_1000_steps(env_id):
    def rollout(seed):
        env = gym.make(env_id)
        obs, _ = env.reset(seed=seed)
        env.action_space.seed(seed)
        out = [obs]
        for _ in range(1000):
            obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            out.append(obs)
            out.append(np.array([reward], np.float32))
            if terminated or truncated:
                out.append(env.reset()[0])
        return np.concatenate(out)

    a, b = rollout(7), rollout(7)
    assert a.dtype == np.float32 and np.array_equal(a, b)
    assert not np.array_equal(a, rollout(8))


@pytest.mark.parametrize("task", ["reach", "goto"])
def test_native_vector_env_equals_sync_vector_env(task):
    n, seed = 4, 11
    env_id = mobarm.gym.ENV_IDS[task]
    native = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")
    sync = gym.make_vec(env_id, num_envs=n, vectorization_mode="sync")
    assert isinstance(native.unwrapped, mobarm.gym.MobarmVectorEnv)
    obs_a, _ = native.reset(seed=seed)
    obs_b, _ = sync.reset(seed=seed)
    assert np.array_equal(obs_a, obs_b)
    rng = np.random.default_rng(0)
    resets = 0
    for _ in range(260):  # the reach episodes are 100 actions: autoreset happens on the way
        actions = rng.uniform(-1, 1, (n, 6)).astype(np.float32)
        a = native.step(actions)
        b = sync.step(actions)
        for x, y in zip(a[:4], b[:4]):
            assert np.array_equal(x, y)
        resets += int(np.sum(a[2] | a[3]))
    if task == "reach":
        assert resets >= n * 2


@pytest.mark.parametrize("task", ["reach", "goto", "paper", "path"])
@pytest.mark.parametrize("level", ["plant_inputs", "setpoints", "task"])
def test_batched_vector_env_follows_sync_vector_env_within_rounding(task, level):
    # 20 robots: a block of 16 lanes and one of 4; reach autoresets on the way (100 actions).
    n, seed = 20, 5
    env_id = mobarm.gym.ENV_IDS[task]
    batched = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", engine="batched", threads=2,
                           command_level=level)
    sync = gym.make_vec(env_id, num_envs=n, vectorization_mode="sync", command_level=level)
    assert batched.unwrapped.engine == "batched"
    obs_a, _ = batched.reset(seed=seed)
    obs_b, _ = sync.reset(seed=seed)
    np.testing.assert_allclose(obs_a, obs_b, rtol=1e-6, atol=1e-7)
    rng = np.random.default_rng(0)
    resets = 0
    for _ in range(210):
        actions = rng.uniform(-1, 1, (n, 6)).astype(np.float32)
        a = batched.step(actions)
        b = sync.step(actions)
        # float32 observations: a rounding apart is one float ulp.
        np.testing.assert_allclose(a[0], b[0], rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(a[1], b[1], rtol=ENGINES_AGREE_REL, atol=ENGINES_AGREE_REL)
        assert np.array_equal(a[2], b[2]) and np.array_equal(a[3], b[3])
        resets += int(np.sum(a[2] | a[3]))
    if task == "reach":
        assert resets >= 2 * n


def test_batched_engine_refuses_bad_engines_and_actions():
    encoder = mobarm.gym.MobarmVectorEnv(num_envs=4, engine="batched", scenario={**mobarm.load_scenario("paper"),
                                                                                "sensors.wheel_feedback": "encoder"})
    assert encoder.engine == "batched"  # the encoder model runs in the batch too
    for bad in ["fast", "", 1, None, True]:
        with pytest.raises(mobarm.ParameterError, match="engine = "):
            mobarm.gym.MobarmVectorEnv(num_envs=4, engine=bad)
    env = mobarm.gym.MobarmVectorEnv(num_envs=4, engine="batched")
    env.reset(seed=0)
    with pytest.raises(mobarm.ParameterError, match=r"actions\[2, 3\] = nan"):
        actions = np.zeros((4, 6))
        actions[2, 3] = np.nan
        env.step(actions)
    env.step(np.zeros((4, 6)))  # still usable


def test_vector_env_threads_do_not_change_results():
    def run(threads):
        env = mobarm.gym.MobarmVectorEnv(num_envs=16, task="reach", threads=threads)
        obs, _ = env.reset(seed=3)
        rng = np.random.default_rng(1)
        for _ in range(50):
            obs, *_ = env.step(rng.uniform(-1, 1, (16, 6)))
        return obs

    assert np.array_equal(run(1), run(2))


@pytest.mark.parametrize("action, message", [
    ([np.nan] * 6, "actions[0, 0] = nan: must lie in [-1, 1]"),
    ([0.0] * 5 + [1.5], "actions[0, 5] = 1.5: must lie in [-1, 1]"),
    ([0.0] * 5, "action has shape (5,), expected (6,)"),
    (["a"] * 6, "expected real numbers"),
    ([0.0] * 5 + [np.inf], "actions[0, 5] = inf"),
])
def test_bad_actions_get_clear_errors(action, message):
    env = mobarm.gym.MobarmEnv("reach")
    env.reset(seed=0)
    with pytest.raises(mobarm.ParameterError) as info:
        env.step(action)
    assert message in str(info.value)
    env.step(np.zeros(6))  # still usable


def test_bad_construction_and_seed_arguments():
    with pytest.raises(mobarm.ParameterError, match="task = 'fly'"):
        mobarm.gym.MobarmEnv("fly")
    with pytest.raises(mobarm.ParameterError, match="task = 5: expected 'reach', 'goto', 'paper' or 'path'"):
        mobarm.gym.MobarmEnv(5)
    with pytest.raises(mobarm.ParameterError, match="command_level = None"):
        mobarm.gym.MobarmEnv("reach", command_level=None)
    with pytest.raises(mobarm.ParameterError, match="command_level = 'scenario'"):
        mobarm.gym.MobarmEnv("reach", command_level="scenario")
    with pytest.raises(mobarm.ParameterError, match="control_period_s = 0.00015"):
        mobarm.gym.MobarmEnv("reach", control_period_s=0.00015)
    with pytest.raises(mobarm.ParameterError, match="control_period_s = 'x'"):
        mobarm.gym.MobarmEnv("reach", control_period_s="x")
    with pytest.raises(mobarm.ParameterError, match="max_voltage_v = -1"):
        mobarm.gym.MobarmEnv("reach", command_level="plant_inputs", max_voltage_v=-1.0)
    with pytest.raises(mobarm.ParameterError, match="num_envs = 0"):
        mobarm.gym.MobarmVectorEnv(num_envs=0)
    env = mobarm.gym.MobarmEnv("reach")
    with pytest.raises(mobarm.ParameterError, match="seed = -1"):
        env.reset(seed=-1)


def test_control_period_and_scenario_options():
    env = mobarm.gym.MobarmEnv("goto", control_period_s=0.05)
    obs, _ = env.reset(seed=0, options={"scenario": {"base.v_max": 0.2}})
    assert env.metadata["render_fps"] == 20
    _, _, _, _, _ = env.step(np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
    state = env.unwrapped._core.state(0)
    # One tick at reset, then the action's 500: the last record is stamped at the start of its tick.
    assert state["time_s"] == pytest.approx(0.05)


def test_plant_inputs_level_applies_voltages_directly():
    env = mobarm.gym.MobarmEnv("goto", command_level="plant_inputs", max_voltage_v=10.0)
    env.reset(seed=0)
    for _ in range(300):  # 6 s at +10 V on both wheels (the slow pole is 0.5 s): straight ahead
        obs, *_ = env.step(np.array([1.0, 1.0, 0.0, 0.0, 0.0, 0.0]))
    k = 41.83 / 12.91  # the wheel plant's DC gain [rad/s per V]
    assert obs[6] == pytest.approx(10.0 * k, rel=1e-3) and obs[7] == pytest.approx(10.0 * k, rel=1e-3)
    assert obs[3] == pytest.approx(0.0, abs=1e-6)  # sin(heading): no turn


def test_cross_entropy_search_improves_the_reach_policy():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "examples" / "reach_cem.py"
    spec = importlib.util.spec_from_file_location("reach_cem", path)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    history = example.train(seed=0)  # seeded: the same search on every run
    # The cost (-∫ distance dt) at least 40 % below the home pose's, on held-out goals.
    assert history[-1] > 0.6 * history[0], history


def test_the_path_task_follows_the_scenarios_path_or_a_random_line():
    from gymnasium.utils.env_checker import check_env

    env = gym.make(mobarm.gym.ENV_IDS["path"])
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=3)
    assert obs.shape == (14,) and obs[-1] == 0.0
    # The scenario's path, from home: a policy that commands the reference ahead earns more than
    # one that holds the arm at home.
    s = mobarm.load_scenario("paper")
    s["arm_path"] = [["line", 0.1, 0.0, 0.08], ["dwell", 0.3]]
    returns = {}
    for policy in ("hold", "follow"):
        env = mobarm.gym.MobarmEnv("path", scenario=s, command_level="task")
        obs, _ = env.reset(seed=0)
        home = np.asarray(obs[4:7], np.float64)  # the arm at home at the reset: the zero action's point
        total, done = 0.0, False
        while not done:
            action = np.zeros(6, np.float32)
            if policy == "follow":
                # The tool point commanded where the reference will be (obs[7:10] is the goal
                # now minus the tool; obs[10:13] the goal one period on minus the tool).
                target = np.asarray(obs[4:7], np.float64) + np.asarray(obs[10:13], np.float64)
                action[2:5] = (target - home) / 0.1
            obs, reward, terminated, truncated, _ = env.step(action)
            total += reward
            done = terminated or truncated
        returns[policy] = (total, terminated)
    assert returns["follow"][1] and not returns["hold"][1]  # following ends at the path's end (+1)
    # The tracking cost (the return without the +1 at the end) is under a fifth of holding still's.
    follow_cost, hold_cost = returns["follow"][0] - 1.0, returns["hold"][0]
    assert hold_cost < 0 and follow_cost > hold_cost / 5

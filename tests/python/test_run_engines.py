# SPDX-License-Identifier: BSD-3-Clause
"""Many runs in one call (mobarm.run_batch, _core.run_scenarios): the batched engine against the
runs one by one, and every argument checked by name."""
import threading

import numpy as np
import pytest

import mobarm
from mobarm import _core
from tolerances import CLOSED_LOOP_ENGINES_AGREE_REL, ENGINES_AGREE_REL, trajectory_relative


def short_runs(n, seed=3, **changes):
    """n runs of the paper's robot on short paths (each reaches its arm targets within 8 s)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        s = mobarm.load_scenario("paper", duration_s=8.0)
        s["waypoints"] = [[0.0, 0.0], [0.4 * rng.uniform(0.9, 1.1), 0.2], [0.6, 0.5 * rng.uniform(0.9, 1.1)]]
        s["base.k_rho"], s["base.k_alpha"] = 2.0 * rng.uniform(0.9, 1.1), 4.0
        s["wheel.b0"] *= rng.uniform(0.9, 1.1)
        s["pushes"] = []
        s.update(changes)
        out.append(s)
    return out


def worst_difference(a, b):
    """The largest relative difference (to at least 1) of two runs' real signals; their integer
    signals must be equal."""
    worst = 0.0
    for name in mobarm.Result.SIGNALS:
        x, y = np.asarray(getattr(a, name)), np.asarray(getattr(b, name))
        assert x.shape == y.shape, name
        if x.dtype.kind == "f":
            worst = max(worst, float(np.max(np.abs(x - y) / np.maximum(1.0, np.abs(y)))))
        else:
            assert np.array_equal(x, y), name
    return worst


def test_the_batched_engine_agrees_with_each_run_alone_and_the_exact_engine_is_it():
    scenarios = short_runs(20)
    scenarios[3]["pushes"] = [[1.0, 0.1, 0.0]]
    scenarios[5]["sensors.wheel_feedback"] = "encoder"  # batched too: its laws read its encoders
    scenarios[7]["dt"] = 2e-4  # a batch of its own
    scenarios[9]["duration_s"] = 3.0
    alone = [_core.MobileManipulator(s).run(decimation=7) for s in scenarios]
    exact = _core.run_scenarios(scenarios, decimation=7, engine="exact", threads=2)
    batched = _core.run_scenarios(scenarios, decimation=7, engine="batched", threads=2)
    assert len(exact) == len(batched) == 20
    for i, (a, e, b) in enumerate(zip(alone, exact, batched)):
        assert worst_difference(e, a) == 0.0, i
        assert worst_difference(b, a) <= CLOSED_LOOP_ENGINES_AGREE_REL, i
        for name in mobarm.Result.SIGNALS:
            if np.asarray(getattr(a, name)).dtype.kind == "f":
                assert trajectory_relative(getattr(b, name), getattr(a, name), axis=0) <= ENGINES_AGREE_REL, (i, name)
        assert b.summary["final_mode"] == a.summary["final_mode"]
        assert b.scenario["duration_s"] == scenarios[i]["duration_s"]
    assert batched[9].rows == alone[9].rows < batched[0].rows


def test_run_batch_with_the_batched_engine_stacks_the_same_runs_in_order():
    scenarios = short_runs(18)
    seen = []
    exact = mobarm.run_batch(scenarios, decimation=100)
    batched = mobarm.run_batch(scenarios, decimation=100, engine="batched",
                               progress=lambda done, total: seen.append((done, total)))
    assert seen[-1] == (18, 18)
    for name in mobarm.Result.SIGNALS:
        np.testing.assert_allclose(batched[name], exact[name], rtol=CLOSED_LOOP_ENGINES_AGREE_REL, atol=CLOSED_LOOP_ENGINES_AGREE_REL, err_msg=name)
        if np.asarray(exact[name]).dtype.kind == "f":  # each run's signal against its own scale
            assert trajectory_relative(batched[name], exact[name], axis=1) <= ENGINES_AGREE_REL, name
    assert [s["final_mode"] for s in batched["summary"]] == [s["final_mode"] for s in exact["summary"]]


def test_duration_and_decimation_apply_to_every_run():
    runs = _core.run_scenarios(["paper", "battery"], duration_s=0.05, decimation=100, engine="batched")
    assert [r.rows for r in runs] == [5, 5]
    assert runs[1].scenario["voltage_limit_v"] == 8.4


BAD = [
    ({"scenarios": "paper"}, "scenarios = 'paper': expected a list"),
    ({"scenarios": {"dt": 1e-4}}, "scenarios = .*: expected a list"),
    ({"scenarios": 3}, "scenarios = 3: expected a list"),
    ({"engine": "fast"}, "engine = 'fast': expected 'exact' or 'batched'"),
    ({"engine": 1}, "engine = 1: expected 'exact' or 'batched'"),
    ({"engine": None}, "engine = None"),
    ({"threads": 0}, r"threads = 0: must lie in \[1, 256\]"),
    ({"threads": 10**30}, "threads = 1000000000000000000000000000000: must lie in"),
    ({"threads": 2.5}, "threads = 2.5: expected an integer"),
    ({"threads": True}, "threads = True: expected an integer"),
    ({"decimation": 0}, r"decimation = 0: must lie in \[1,"),
    ({"decimation": np.float64(3.0)}, r"decimation = np.float64\(3.0\): expected an integer"),
    ({"duration_s": float("nan")}, "duration_s"),
    ({"duration_s": -1.0}, "duration_s"),
    ({"duration_s": float("inf")}, "duration_s"),
    ({"duration_s": 1e308}, "duration_s"),
    ({"duration_s": 5e-324}, "duration_s"),
    ({"duration_s": "1"}, "duration_s = '1': expected a number"),
    ({"max_record_bytes": 10.0}, "max_record_bytes"),
]


@pytest.mark.parametrize("changes,message", BAD, ids=[m[:40] for _, m in BAD])
def test_every_argument_is_checked_by_name(changes, message):
    args = {"scenarios": ["paper"], "duration_s": 0.01, "engine": "batched"}
    args.update(changes)
    scenarios = args.pop("scenarios")
    with pytest.raises(ValueError, match=message):
        _core.run_scenarios(scenarios, **args)


def test_a_refused_scenario_raises_its_error_before_any_run():
    good, bad = short_runs(1)[0], short_runs(1)[0]
    bad["arm_targets"] = [[0.5, 0.5, 0.5, None]]
    with pytest.raises(mobarm.UnreachableError, match="arm_targets"):
        _core.run_scenarios([good, bad], engine="batched")
    with pytest.raises(ValueError, match=r"scenarios\[1\]: .*arm_targets"):
        mobarm.run_batch([good, bad], engine="batched")
    with pytest.raises(ValueError, match="engine = 'vector'"):
        mobarm.run_batch([good], engine="vector")
    assert _core.run_scenarios([], engine="batched") == []


def test_cancel_stops_the_runs():
    cancel = threading.Event()
    cancel.set()
    with pytest.raises(mobarm.Cancelled):
        _core.run_scenarios(["paper"] * 20, engine="batched", threads=2, cancel=cancel)


@pytest.mark.parametrize("engine", _core.ENGINES)
def test_refused_record_builds_each_run_once_and_puts_a_refusal_in_its_place(engine):
    runs = short_runs(4, duration_s=0.05)
    runs[1]["arm_targets"] = [[0.5, 0.5, 0.5, None]]  # refused by its IK, when it is built
    runs[2]["duration_s"] = 1e-9                         # under half a tick: refused before it runs
    got = _core.run_scenarios(runs, decimation=5, engine=engine, refused="record")
    assert isinstance(got[1], mobarm.UnreachableError) and "arm_targets" in str(got[1])
    assert isinstance(got[2], _core.ParameterError) and "duration_s" in str(got[2])
    alone = _core.run_scenarios([runs[0], runs[3]], decimation=5, engine=engine)
    for result, reference in zip([got[0], got[3]], alone):
        np.testing.assert_array_equal(result.pose, reference.pose)
        np.testing.assert_array_equal(result.joint_angle, reference.joint_angle)
    with pytest.raises(ValueError, match="refused = 'later': expected 'raise' or 'record'"):
        _core.run_scenarios(runs, refused="later")
    assert _core.REFUSED_CHOICES == ("raise", "record")


@pytest.mark.parametrize("engine", _core.ENGINES)
def test_a_sweep_chunk_builds_each_run_once(engine, monkeypatch):
    """The sweep's chunk hands each scenario to the core once: a MobileManipulator per run (exact)
    or one run_scenarios call that records refusals (batched), and never validates beforehand; the
    core then validates and builds each run once (tests/robot/test_construction_counts.cpp)."""
    from mobarm import sweeps
    from mobarm.sweeps import run as sweep_run

    calls = {"validate_scenario": 0, "MobileManipulator": 0, "run_scenarios": 0}

    class Counting:
        def __getattr__(self, name):
            target = getattr(_core, name)
            if name not in calls:
                return target

            def counted(*args, **kwargs):
                calls[name] += 1
                return target(*args, **kwargs)
            return counted

    monkeypatch.setattr(sweep_run, "_core", Counting())
    sw = sweeps.load_sweep({"scenario": mobarm.load_scenario("paper", duration_s=0.05), "signals": [],
                            "axes": [{"field": "base.v_max", "values": [0.2, 0.25, 0.3, 0.35, 0.4]}]})
    runs = [sw.scenario(i) for i in range(5)]
    runs[3]["arm_targets"] = [[0.5, 0.5, 0.5, None]]
    out = sweep_run.run_chunk(runs, sw.decimation, sweeps.layout(sw), engine)
    assert calls["validate_scenario"] == 0
    if engine == "exact":
        assert calls == {"validate_scenario": 0, "MobileManipulator": 5, "run_scenarios": 0}
    else:
        assert calls == {"validate_scenario": 0, "MobileManipulator": 0, "run_scenarios": 1}
    assert list(out["status"] != sweep_run.OK) == [False, False, False, True, False]
    assert "arm_targets" in str(out["error"][3])

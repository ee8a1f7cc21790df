# SPDX-License-Identifier: BSD-3-Clause
"""mobarm.tune: the objective lowered within the margins, checked by what does not share its
code (the written scenario file run on the exact engine, its margins recomputed, the step test
against python-control's continuous closed loop); reproducible; a killed study continues."""
from __future__ import annotations

import signal
import sqlite3
import subprocess
import sys
import time

import numpy as np
import pytest

import mobarm
from mobarm import _core, analysis, tune
from tolerances import CLOSED_FORM_REL

pytest.importorskip("optuna")

# A short drive to one waypoint, then the arm: a switch at 7.9 s on the paper's gains.
SHORT = {"waypoints": [[0.0, 0.0], [0.5, 0.3]], "duration_s": 30.0, "pushes": []}


@pytest.fixture(scope="module")
def short():
    return mobarm.load_scenario("paper", **SHORT)


@pytest.fixture(scope="module")
def tuned(short, tmp_path_factory):
    storage = tmp_path_factory.mktemp("tune") / "study.db"
    return tune.tune(short, objective="switch_time_s", trials=48, population=16, storage=storage, seed=3,
                     threads=2), storage


def test_tuning_lowers_the_switch_time_within_the_margins(tuned, tmp_path):
    result, _ = tuned
    assert result.objective < result.baseline_objective - 0.3
    path = result.to_toml(tmp_path / "tuned.toml")
    scenario = mobarm.load_scenario(str(path))
    # The file runs on the exact engine to the switch time the batched engine reported.
    run = mobarm.run(scenario, decimation=100_000)
    assert run.summary["switch_time_s"] == pytest.approx(result.terms["switch_time_s"], abs=CLOSED_FORM_REL)
    for name, loop in analysis.loops(scenario).items():
        m = analysis.margins(loop, "sampled")
        assert m.phase_margin_deg >= 45.0 and m.sensitivity_peak <= 1.6, (name, m)
    # The paper's gains are the first trial; its heading loop (Ms 1.73) is infeasible.
    assert result.baseline_objective == pytest.approx(mobarm.run(mobarm.load_scenario("paper", **SHORT),
                                                                 decimation=100_000).summary["switch_time_s"])
    assert result.history[0][2] is True
    feasible = [value for _, value, bad in result.history if not bad]
    assert result.objective == min(feasible)


def test_a_study_is_reproducible_from_its_seed(short, tmp_path):
    runs = [tune.tune(short, objective={"wheel_iae": 1.0}, parameters=["wheel_gains.kc", "base.k_alpha"], trials=12,
                      population=6, storage=tmp_path / f"s{i}.db", seed=7) for i in range(2)]
    assert runs[0].history == runs[1].history
    assert runs[0].parameters == runs[1].parameters


def test_the_wheel_step_matches_python_control(short):
    """The baseline wheel_iae from the batched sampled loop against the continuous closed loop's
    step response from python-control (dt = 0.1 ms: the two agree to the sampling's order)."""
    control = pytest.importorskip("control")
    values = tune.evaluate([short], ["wheel_iae", "wheel_overshoot", "wheel_settling_s"])
    kc, ti = _core.controller_gains(short)["wheel"]
    loop = control.tf([kc * ti, kc], [ti, 0]) * control.tf([short["wheel.b0"]], [1, short["wheel.a1"], short["wheel.a0"]])
    t = np.linspace(0, 3.0, 300_001)
    _, y = control.step_response(control.feedback(loop, 1), t)
    y = 10 * y
    iae = np.trapezoid(np.abs(10 - y), t)
    assert values["wheel_iae"][0] == pytest.approx(iae, rel=2e-3)
    assert values["wheel_overshoot"][0] == pytest.approx((y.max() - 10) / 10, rel=2e-2)
    outside = np.flatnonzero(np.abs(10 - y) > 0.2)
    assert values["wheel_settling_s"][0] == pytest.approx(t[outside[-1] + 1], abs=2e-3)


def test_robust_tuning_scores_the_monte_carlo_plants(short, tmp_path):
    plants = tune.monte_carlo_plants(short, 6, 0.1, seed=5)
    assert plants[0] == short and plants == tune.monte_carlo_plants(short, 6, 0.1, seed=5)
    for p in plants[1:]:
        for key in tune.PLANT_KEYS:
            assert abs(p[key] / short[key] - 1) <= 0.1
    assert len({p["wheel.b0"] for p in plants}) == 6
    result = tune.tune(short, objective={"joint_settling_s": 1.0}, parameters=["servo_gains.kc", "base.k_alpha"],
                       trials=8, population=8, plants=6, tolerance=0.1, robust="p90", storage=tmp_path / "r.db", seed=1)
    stats = result.robust
    assert stats["worst"] >= stats["p90"] >= 0 and stats["worst"] >= stats["mean"]
    assert result.objective == pytest.approx(stats["p90"])


def _complete(db):
    """Trials stored as complete; 0 while optuna has created the file but not yet its tables."""
    try:
        with sqlite3.connect(db) as c:
            return c.execute("select count(*) from trials where state = 'COMPLETE'").fetchone()[0]
    except sqlite3.OperationalError:
        return 0


def test_a_killed_study_continues_from_its_stored_trials(tmp_path):
    storage, out = tmp_path / "study.db", tmp_path / "out"
    args = [sys.executable, "-m", "mobarm", "tune", "--set", "duration_s=30", "--set", "pushes=[]",
            "--set", "waypoints=[[0.0, 0.0], [0.5, 0.3]]", "--objective", "switch_time_s", "--trials", "40",
            "--population", "8", "--seed", "2", "--storage", str(storage), "--out", str(out), "--threads", "1"]
    first = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and (not storage.exists() or _complete(storage) < 16):
            time.sleep(0.2)
    finally:  # killed and reaped whatever happened above
        first.send_signal(signal.SIGKILL)
        first.wait()
    stored = _complete(storage)
    assert 16 <= stored < 40
    with sqlite3.connect(storage) as c:
        before = c.execute("select trial_id, param_name, param_value from trial_params order by trial_id, "
                           "param_name").fetchall()
    done = subprocess.run(args, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "continuing the study" in done.stderr
    assert _complete(storage) == 40
    with sqlite3.connect(storage) as c:
        after = c.execute("select trial_id, param_name, param_value from trial_params order by trial_id, "
                          "param_name").fetchall()
    kept = {row[0] for row in before}
    assert [r for r in after if r[0] in kept] == before  # the stored trials are the ones continued from
    assert (out / "paper_tuned.toml").exists()


@pytest.mark.parametrize("kwargs, message", [
    ({"trials": 0}, r"trials = 0: must lie in \[1, "),
    ({"population": 1.5}, "population = 1.5: expected a whole number"),
    ({"objective": "speed"}, "objective: unknown term 'speed'"),
    ({"objective": {"switch_time_s": float("nan")}}, r"objective\['switch_time_s'\] = nan: must be finite"),
    ({"objective": {"switch_time_s": -1.0}}, r"must be > 0"),
    ({"parameters": ["wheel.b0"]}, "parameters: 'wheel.b0' is not tunable"),
    ({"parameters": {"base.k_rho": (2.0, 1.0)}}, "low must be below high"),
    ({"parameters": {"base.k_rho": (0.0, 1.0)}}, r"low = 0.0: must be > 0"),
    ({"tolerance": 1.0}, "tolerance = 1.0: must be below 1"),
    ({"tolerance": -0.1}, "tolerance = -0.1: must be >= 0"),
    ({"robust": "median"}, "robust = 'median'"),
    ({"max_voltage_v": 0.0}, "max_voltage_v = 0.0: must be > 0"),
    ({"plants": 10**9}, r"plants = 1000000000: must lie in"),
    ({"seed": -1}, r"seed = -1: must lie in"),
    ({"scenarios": []}, "scenarios = \\[\\]: expected one or more"),
])
def test_tuning_arguments_are_checked_by_name(tmp_path, kwargs, message):
    kwargs = {"scenarios": "paper", **kwargs}
    with pytest.raises(ValueError, match=message):
        tune.tune(storage=tmp_path / "x.db", **kwargs)
    assert not (tmp_path / "x.db").exists()


def test_servo_gains_have_no_loop_without_the_outer_loop():
    with pytest.raises(ValueError, match="servo_gains.kc has no loop to tune under servo_reading = 'unit_gain'"):
        tune.tune(mobarm.load_scenario("paper", servo_reading="unit_gain"), parameters=["servo_gains.kc"], trials=1)


def test_the_cli_refuses_a_bad_weight(tmp_path):
    done = subprocess.run([sys.executable, "-m", "mobarm", "tune", "--objective", "switch_time_s:x", "--out",
                           str(tmp_path / "o")], capture_output=True, text=True, timeout=600)
    assert done.returncode == 2 and "--objective 'switch_time_s:x'" in done.stderr
    assert not (tmp_path / "o").exists()


def test_the_tuning_page_is_what_the_example_prints(tmp_path):
    """docs/guide/tuning.md's table is the output of examples/tune_paper.py (the paper scenario,
    96 trials on the exact engine), which lowers the switch time within every loop's margins."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    done = subprocess.run([sys.executable, str(root / "examples" / "tune_paper.py"),
                           "--out", str(tmp_path)], capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr
    table = [line for line in done.stdout.splitlines() if line.startswith("|")]
    assert len(table) == 15
    page = (root / "docs" / "guide" / "tuning.md").read_text()
    for line in table:
        assert line in page, f"docs/guide/tuning.md out of date (run examples/tune_paper.py): {line}"
    rows = {cells[1].strip(): cells for cells in (line.split("|") for line in table[2:])}
    assert float(rows["switch to the arm [s]"][3]) < float(rows["switch to the arm [s]"][2]) - 5
    for loop in ("wheel", "joint", "heading", "distance"):
        pm, ms = map(float, rows[f"{loop} loop: PM [deg] / Ms"][3].split("/"))
        assert pm >= 45 and ms <= 1.6
    assert mobarm.load_scenario(str(tmp_path / "paper_tuned.toml"))["base.k_rho"] != 0.5
    assert (tmp_path / "tuned_vs_paper.png").stat().st_size > 50_000


def test_a_dask_client_gives_the_same_study(short, tmp_path):
    distributed = pytest.importorskip("distributed")
    kwargs = dict(objective={"switch_time_s": 1.0, "wheel_iae": 0.1}, parameters=["base.k_rho", "wheel_gains.kc"],
                  trials=8, population=8, seed=4)
    alone = tune.tune(short, storage=tmp_path / "a.db", **kwargs)
    with distributed.Client(processes=False, n_workers=2, threads_per_worker=1, dashboard_address=":0") as client:
        spread = tune.tune(short, storage=tmp_path / "b.db", client=client, **kwargs)
    assert spread.history == alone.history


def test_a_voltage_bound_is_a_constraint(short, tmp_path):
    bounded = tune.tune(short, objective="switch_time_s", trials=32, population=16, seed=3, max_voltage_v=25.0,
                        storage=tmp_path / "v.db")
    assert bounded.terms["peak_voltage_v"] <= 25.0
    assert bounded.baseline_terms["peak_voltage_v"] > 25.0  # the paper's gains need 31 V here
    with pytest.raises(tune.TuneError, match=r"and the peak voltage <= 1 V"):
        tune.tune(short, trials=4, population=4, max_voltage_v=1.0, storage=tmp_path / "w.db")

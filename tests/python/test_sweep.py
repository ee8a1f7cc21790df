# SPDX-License-Identifier: BSD-3-Clause
"""Sweeps on a Dask LocalCluster: results bit-identical to the same runs one by one, resumable
after a killed worker, a killed client and Ctrl-C, and a worker writing only its own sweep's store.
The definitions and their checks are test_sweep_definition.py's."""
import copy
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import mobarm
from conftest import interruptible_module
from mobarm import sweeps
from mobarm.sweeps import SweepError
from sweep_cases import DECIMATION, definition, two_short_runs, write_sweep_file
from tolerances import CLOSED_LOOP_ENGINES_AGREE_REL, ENGINES_AGREE_REL, trajectory_relative

distributed = pytest.importorskip("distributed")
xr = pytest.importorskip("xarray")
zarr = pytest.importorskip("zarr")


@pytest.fixture(scope="module")
def client():
    import logging

    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                                       silence_logs=logging.ERROR)
    with distributed.Client(cluster) as c:
        yield c
    cluster.close()


@pytest.fixture(scope="module")
def reference():
    """Every run of definition() one by one, in this process."""
    sw = sweeps.load_sweep(definition())
    return [mobarm.run_one(sw.scenario(i), decimation=DECIMATION) for i in range(sw.runs)]


def assert_same_as_reference(ds, reference, runs=None):
    ds = ds.compute()
    for i in range(len(reference)) if runs is None else runs:
        ref = reference[i]
        assert ds["status"].values[i] == sweeps.OK, ds["error"].values[i]
        for name in mobarm.Result.SIGNALS:
            if name == "time":
                np.testing.assert_array_equal(ds["time"].values, ref["time"])
                continue
            stored = ds[f"signal.{name}"].values[i]
            assert stored.dtype == ref[name].dtype, name
            assert np.array_equal(stored, ref[name], equal_nan=stored.dtype.kind == "f"), (i, name)
        for key, value in ref["summary"].items():
            stored = ds[f"summary.{key}"].values[i]
            value = np.asarray(value)
            assert np.array_equal(stored, value, equal_nan=value.dtype.kind == "f"), (i, key, stored, value)


def test_a_200_run_sweep_on_two_workers_is_bit_identical_to_the_runs_one_by_one(tmp_path, client, reference):
    report = mobarm.sweep(definition(), tmp_path / "s.zarr", client=client, progress=False)
    assert (report.runs, report.computed, report.reused, report.failed, report.lost) == (200, 200, 0, 0, 0)
    assert report.workers == 2
    ds = xr.open_zarr(tmp_path / "s.zarr")
    assert ds.sizes["run"] == 200 and ds.sizes["time"] == len(reference[0]["time"])
    # Coordinates: the grid is the slow axis, the draws the fast one.
    np.testing.assert_array_equal(ds["base.v_max"].values, np.repeat(np.linspace(0.2, 0.5, 5), 40))
    draws = np.random.default_rng([11, 1]).normal(41.83, 3.0, 40)
    np.testing.assert_array_equal(ds["wheel.b0"].values, np.tile(draws, 5))
    assert ds["wheel.b0"].attrs["units"] == "rad/(V s^3)" and ds["wheel.b0"].attrs["sweep_dim"] == "sample"
    assert list(ds["pose_component"].values) == ["x_m", "y_m", "theta_rad", "heading_rad"]
    assert ds["signal.pose"].dims == ("run", "time", "pose_component")
    assert ds["signal.wheel_voltage"].attrs["units"] == "V"
    assert_same_as_reference(ds, reference)
    # The same call again finds everything in the store.
    again = mobarm.sweep(definition(), tmp_path / "s.zarr", client=client, progress=False)
    assert (again.computed, again.reused) == (0, 200)


def assert_close_to_reference(ds, reference, tolerance):
    """As assert_same_as_reference, real values within `tolerance` relative (to at least 1), each
    real signal's trajectory within ENGINES_AGREE_REL of its own scale."""
    ds = ds.compute()
    worst = 0.0
    for i, ref in enumerate(reference):
        assert ds["status"].values[i] == sweeps.OK, ds["error"].values[i]
        for name in mobarm.Result.SIGNALS:
            if name == "time":
                continue
            stored = ds[f"signal.{name}"].values[i]
            if stored.dtype.kind == "f":
                worst = max(worst, float(np.max(np.abs(stored - ref[name]) / np.maximum(1.0, np.abs(ref[name])))))
                assert trajectory_relative(stored, ref[name], axis=0) <= ENGINES_AGREE_REL, (i, name)
            else:
                assert np.array_equal(stored, ref[name]), (i, name)
        for key, value in ref["summary"].items():
            stored, value = ds[f"summary.{key}"].values[i], np.asarray(value)
            if value.dtype.kind == "f":
                np.testing.assert_allclose(stored, value, rtol=tolerance, atol=tolerance, err_msg=key)
            else:
                assert np.array_equal(stored, value), (i, key)
    assert worst <= tolerance, worst


def test_a_batched_sweep_agrees_with_the_runs_one_by_one_and_is_another_store(tmp_path, client, reference):
    batched = definition(engine="batched", chunk_runs=None)
    sw = sweeps.load_sweep(batched)
    assert sw.engine == "batched" and sw.chunk_runs % mobarm.BATCH_ROBOTS == 0
    report = mobarm.sweep(batched, tmp_path / "b.zarr", client=client, progress=False)
    assert (report.runs, report.computed, report.failed) == (200, 200, 0)
    assert_close_to_reference(xr.open_zarr(tmp_path / "b.zarr"), reference, CLOSED_LOOP_ENGINES_AGREE_REL)
    # The engine is part of the definition: an exact sweep does not take the batched store's runs.
    with pytest.raises(SweepError, match="engine"):
        mobarm.sweep(definition(chunk_runs=sw.chunk_runs), tmp_path / "b.zarr", client=client, progress=False)


def test_a_batched_sweep_records_the_refused_runs_as_the_exact_one_does(tmp_path, client):
    axes = [{"field": "wheel.b0", "values": [41.83, -1.0, float("nan"), 30.0]},
            {"field": "sensors.wheel_feedback", "values": ["exact", "encoder"]},
            {"field": "sensors.encoder.slots", "values": [20, 0]}]
    stores = {}
    for engine in ("exact", "batched"):
        d = definition(samples=None, axes=axes, scenario=mobarm.load_scenario("paper", duration_s=0.5),
                       chunk_runs=16, engine=engine)
        report = mobarm.sweep(d, tmp_path / f"{engine}.zarr", client=client, progress=False)
        assert (report.computed, report.failed) == (16, 12)
        stores[engine] = xr.open_zarr(tmp_path / f"{engine}.zarr").compute()
    exact, batched = stores["exact"], stores["batched"]
    assert batched["status"].values.tolist() == exact["status"].values.tolist()
    assert batched["error"].values.tolist() == exact["error"].values.tolist()
    ok = exact["status"].values == sweeps.OK
    np.testing.assert_allclose(batched["signal.pose"].values[ok], exact["signal.pose"].values[ok], rtol=CLOSED_LOOP_ENGINES_AGREE_REL, atol=CLOSED_LOOP_ENGINES_AGREE_REL)
    assert batched["signal.pose"].dims[:2] == ("run", "time")
    assert trajectory_relative(batched["signal.pose"].values[ok], exact["signal.pose"].values[ok], axis=1) <= ENGINES_AGREE_REL
    # Encoder feedback runs in the batch too (the laws read each robot's encoders): to rounding.
    encoder = ok & (exact["sensors.wheel_feedback"].values == "encoder")
    assert encoder.any()
    np.testing.assert_allclose(batched["signal.wheel_voltage"].values[encoder],
                               exact["signal.wheel_voltage"].values[encoder], rtol=CLOSED_LOOP_ENGINES_AGREE_REL, atol=CLOSED_LOOP_ENGINES_AGREE_REL)
    assert trajectory_relative(batched["signal.wheel_voltage"].values[encoder],
                               exact["signal.wheel_voltage"].values[encoder], axis=1) <= ENGINES_AGREE_REL


def test_a_killed_worker_loses_no_completed_run_and_the_rerun_computes_only_the_missing(tmp_path, client,
                                                                                     reference):
    import dask
    import logging

    store = tmp_path / "k.zarr"
    killed = []
    # No retries: the chunks on the killed worker fail (KilledWorker) instead of being rerun
    # elsewhere, which leaves runs missing for the rerun to find.
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                           dashboard_address=":0", silence_logs=logging.CRITICAL)
        with distributed.Client(cluster) as fragile:
            pids = fragile.run(os.getpid)

            def kill_after_the_first_chunks(done, total):
                if done >= 32 and not killed:
                    victim = sorted(pids.values())[0]
                    os.kill(victim, signal.SIGKILL)
                    killed.append(victim)

            report = mobarm.sweep(definition(), store, client=fragile, progress=kill_after_the_first_chunks)
        cluster.close()
    assert killed, "the sweep ended before the worker was killed"
    assert report.lost > 0 and report.computed + report.lost == 200, report
    assert "KilledWorker" in report.lost_error or "killed" in report.lost_error.lower(), report.lost_error
    status = zarr.open_group(str(store), mode="r")["status"][:]
    done = np.flatnonzero(status == sweeps.OK)
    assert len(done) == report.computed and np.count_nonzero(status == sweeps.PENDING) == report.lost
    assert_same_as_reference(xr.open_zarr(store), reference, runs=done)
    rerun = mobarm.sweep(definition(), store, client=client, progress=False)
    assert (rerun.computed, rerun.reused, rerun.lost) == (report.lost, report.computed, 0)
    assert_same_as_reference(xr.open_zarr(store), reference)


def status_of(store: Path) -> np.ndarray:
    try:
        return zarr.open_group(str(store), mode="r")["status"][:]
    except Exception:  # not created yet
        return np.zeros(0, np.int8)


@pytest.mark.parametrize("how", ["SIGKILL", "SIGINT"])
def test_a_killed_or_interrupted_client_keeps_every_stored_run(tmp_path, client, how):
    path = write_sweep_file(tmp_path)
    store = tmp_path / "out" / "study.zarr"
    child = subprocess.Popen([*interruptible_module("mobarm"), "sweep", str(path), "--out", str(tmp_path / "out"),
                              "--workers", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             start_new_session=True)
    deadline = time.monotonic() + 120
    while np.count_nonzero(status_of(store)) < 12:
        assert child.poll() is None, child.communicate()
        assert time.monotonic() < deadline, "no chunk stored within 120 s"
        time.sleep(0.05)
    if how == "SIGKILL":  # the client machine dies: its local cluster with it
        os.killpg(child.pid, signal.SIGKILL)
        child.communicate(timeout=30)
    else:
        sent = time.monotonic()
        child.send_signal(signal.SIGINT)
        out, err = child.communicate(timeout=60)
        assert child.returncode == 130, err
        assert "run the same command again" in err
        assert time.monotonic() - sent < 10, "Ctrl-C took more than 10 s to stop the sweep"
        os.killpg(child.pid, signal.SIGKILL) if _group_alive(child.pid) else None
    stored = status_of(store)
    kept = int(np.count_nonzero(stored))
    assert 12 <= kept < 120, kept
    sw = sweeps.load_sweep(path)
    ds = xr.open_zarr(store).compute()
    for i in np.flatnonzero(stored)[:: max(1, kept // 6)]:  # stored runs are whole and right
        ref = mobarm.run_one(sw.scenario(int(i)), decimation=DECIMATION)
        np.testing.assert_array_equal(ds["signal.pose"].values[i], ref["pose"])
        assert ds["summary.peak_voltage_v"].values[i].tolist() == ref["summary"]["peak_voltage_v"]
    rerun = mobarm.sweep(path, store, client=client, progress=False)
    assert (rerun.computed, rerun.reused) == (120 - kept, kept)
    assert np.all(status_of(store) == sweeps.OK)


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
        return True
    except ProcessLookupError:
        return False


def test_a_refused_run_is_recorded_with_its_error_and_the_others_run(tmp_path, client):
    d = definition(samples=None, axes=[{"field": "wheel.b0", "values": [41.83, -1.0, float("nan"), 30.0]},
                                       {"field": "sensors.encoder.slots", "values": [20, 0]}],
                   scenario=mobarm.load_scenario("paper", duration_s=0.5), chunk_runs=3)
    report = mobarm.sweep(d, tmp_path / "f.zarr", client=client, progress=False)
    assert (report.computed, report.failed) == (8, 6)
    ds = xr.open_zarr(tmp_path / "f.zarr").compute()
    assert ds["status"].values.tolist() == [1, 2, 2, 2, 2, 2, 1, 2]
    errors = ds["error"].values
    assert errors[0] == "" and "wheel.b0" in errors[2] and "-1" in errors[2]
    assert "wheel.b0" in errors[4] and "nan" in errors[4].lower()
    assert "sensors.encoder.slots" in errors[1]
    assert np.isnan(ds["signal.pose"].values[2]).all()
    table = sweeps.failure_table(ds)
    assert "6 runs refused by the core" in table and "sensors.encoder.slots" in table
    csv = sweeps.summary_table(tmp_path / "f.zarr", tmp_path / "f.csv").read_text().splitlines()
    assert len(csv) == 9 and csv[0].startswith("run,status,error,wheel.b0 [rad/(V s^3)],sensors.encoder.slots [1],")
    assert csv[3].split(",")[1] == "2" and "wheel.b0" in csv[3]


def test_a_store_of_another_sweep_is_refused_and_force_replaces_it(tmp_path, client):
    small = two_short_runs()
    store = tmp_path / "a.zarr"
    mobarm.sweep(small, store, client=client, progress=False)
    other = copy.deepcopy(small)
    other["axes"][0]["values"] = [0.3, 0.45]
    with pytest.raises(SweepError, match=r"holds another sweep \(axes\[0\]\.values: \[0\.3, 0\.4\] -> \[0\.3, 0\.45\]\)"):
        mobarm.sweep(other, store, client=client, progress=False)
    replaced = mobarm.sweep(other, store, client=client, progress=False, force=True)
    assert replaced.computed == 2 and xr.open_zarr(store)["base.v_max"].values.tolist() == [0.3, 0.45]
    plain = tmp_path / "plain"
    plain.mkdir()
    (plain / "notes.txt").write_text("mine")
    with pytest.raises(SweepError, match="not a mobarm sweep store"):
        mobarm.sweep(small, plain, client=client, progress=False, force=True)
    assert (plain / "notes.txt").read_text() == "mine"


def test_the_command_line_writes_store_table_and_figure(tmp_path):
    path = write_sweep_file(tmp_path, runs=6, duration=2.0)
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-m", "mobarm", "sweep", str(path), "--out", str(out), "--workers", "1",
                           "--plot", "peak_voltage_v[0]"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "6 runs computed now" in done.stdout
    assert "peak_voltage_v" not in done.stdout.split("summary")[0] and "final_distance_to_goal_m" in done.stdout
    assert (out / "study_peak_voltage_v_0.png").stat().st_size > 10_000
    rows = (out / "study_summary.csv").read_text().splitlines()
    assert len(rows) == 7 and rows[0].split(",")[:4] == ["run", "status", "error", "base.v_max [m/s]"]
    bad = subprocess.run([sys.executable, "-m", "mobarm", "sweep", str(path), "--out", str(tmp_path / "o2"),
                          "--plot", "speed"], capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and "summary 'speed': not a run summary" in bad.stderr
    assert not (tmp_path / "o2").exists()
    for args, message in ((["--workers", "0"], "workers = 0: must lie in [1, 4096]"),
                          (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "workers: an existing cluster"),
                          (["--scheduler", "tcp://127.0.0.1:1"], "scheduler = 'tcp://127.0.0.1:1': cannot connect")):
        refused = subprocess.run([sys.executable, "-m", "mobarm", "sweep", str(path), "--out", str(tmp_path / "o3"),
                                  *args], capture_output=True, text=True, timeout=300,
                                 env={**os.environ, "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "2s"})
        assert refused.returncode == 2 and message in refused.stderr, (args, refused.stderr)
    assert not (tmp_path / "o3" / "study.zarr").exists()


def test_the_command_line_runs_on_an_existing_cluster(tmp_path, client):
    path = write_sweep_file(tmp_path, runs=4, duration=1.0)
    done = subprocess.run([sys.executable, "-m", "mobarm", "sweep", str(path), "--out", str(tmp_path / "out"),
                           "--scheduler", client.scheduler.address], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "4 runs computed now" in done.stdout and "on 2 workers" in done.stdout
    assert np.all(status_of(tmp_path / "out" / "study.zarr") == sweeps.OK)


def test_a_worker_writes_only_into_the_store_of_its_own_sweep(tmp_path, client):
    small = two_short_runs()
    store = tmp_path / "own.zarr"
    mobarm.sweep(small, store, client=client, progress=False)
    sw = sweeps.load_sweep(small)
    shape = sweeps.layout(sw)
    with pytest.raises(SweepError, match=r"is not this sweep's there \(found '[0-9a-f]{32}'\); the store must be a path "
                                         r"every worker sees"):
        sweeps.store_chunk(str(store), "0" * 32, 0, [sw.scenario(0)], sw.decimation, shape)
    with pytest.raises(SweepError, match="found 'unreadable"):
        sweeps.store_chunk(str(tmp_path / "elsewhere.zarr"), sweeps.sweep_id(sw), 0, [sw.scenario(0)], sw.decimation,
                           shape)
    assert not (tmp_path / "elsewhere.zarr").exists()

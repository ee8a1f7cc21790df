# SPDX-License-Identifier: BSD-3-Clause
"""Sweep definitions without a cluster: axes (zips, indices, log grids), numpy scalars, every
sweep key and value checked by name, the arguments checked before anything is written, sweep
files as scenario files with a sweep table, and the summary selection."""

import numpy as np
import pytest

import mobarm
from mobarm import sweeps
from mobarm.sweeps import SweepError
from sweep_cases import definition, write_sweep_file


def test_axes_zip_lists_indices_and_log_grids(tmp_path):
    d = definition(samples=3, axes=[
        {"field": "pushes[0][0]", "values": [5.0, 6.0], "zip": "push"},
        {"field": "pushes[0][1]", "values": [0.5, 1.5], "zip": "push"},
        {"field": "base.k_rho", "grid": {"start": 0.1, "stop": 10.0, "num": 3, "scale": "log"}},
        {"field": "wheel.a0", "uniform": {"low": 12.0, "high": 14.0}},
        {"field": "wheel.a1", "lognormal": {"mu": np.log(8.699), "sigma": 0.05}},
        {"field": "waypoints", "values": [[[0, 0], [1, 1]], [[0, 0], [1, 0], [2, 1]]]},
    ])
    sw = sweeps.load_sweep(d)
    assert sw.dims == (("push", 2), ("base.k_rho", 3), ("sample", 3), ("waypoints", 2))
    assert sw.runs == 36
    s = sw.scenario(35)
    assert s["pushes"][0][:2] == [6.0, 1.5] and s["pushes"][1] == [100.0, 1.0, 0.0]
    assert s["base.k_rho"] == pytest.approx(10.0) and s["waypoints"] == [[0, 0], [1, 0], [2, 1]]
    assert 12.0 <= s["wheel.a0"] <= 14.0
    assert sweeps.load_sweep(d).scenario(7) == sw.scenario(7)  # the draws depend on the seed only
    # A longer waypoint list gives a longer summary vector; the base's is padded with NaN.
    shape = sweeps.layout(sw)
    assert shape.summaries["waypoint_time_s"][0] == 7
    values = np.geomspace(0.1, 10.0, 3)
    assert [sw.coordinates(i)["base.k_rho"] for i in (0, 6, 12)] == values.tolist()


def test_numpy_scalars_are_taken_as_numbers():
    d = definition(samples=np.int64(4), seed=np.uint32(3), decimation=np.int32(50),
                   axes=[{"field": "base.v_max", "grid": {"start": np.float32(0.25), "stop": np.float64(0.5),
                                                          "num": np.int16(2)}},
                         {"field": "wheel.b0", "normal": {"mean": np.float64(41.8), "std": np.int8(1)}}])
    sw = sweeps.load_sweep(d)
    assert sw.runs == 8 and sw.decimation == 50


HOSTILE = [
    ({"colour": 1}, "sweep.colour = 1: unknown sweep key"),
    ({"axes": []}, r"sweep.axes = \[\]: expected a non-empty list"),
    ({"axes": "base.v_max"}, "sweep.axes = 'base.v_max'"),
    ({"axes": [{"field": 3, "values": [1]}]}, r"sweep.axes\[0\].field = 3"),
    ({"axes": [{"field": "base.vmax", "values": [1]}]}, "unknown scenario key 'base.vmax'"),
    ({"axes": [{"field": "name", "values": ["x"]}]}, "unknown scenario key 'name'"),
    ({"axes": [{"field": "pushes[2][0]", "values": [1.0]}]}, "index 2 out of range"),
    ({"axes": [{"field": "base.v_max[0]", "values": [1.0]}]}, "base.v_max is not a list"),
    ({"axes": [{"field": "pushes[-1]", "values": [1.0]}]}, "optionally indexed"),
    ({"axes": [{"field": "base.v_max"}]}, "give exactly one of values, grid"),
    ({"axes": [{"field": "base.v_max", "values": [1], "grid": {}}]}, "got values, grid"),
    ({"axes": [{"field": "base.v_max", "values": []}]}, r"values = \[\]: expected a non-empty list"),
    ({"axes": [{"field": "base.v_max", "values": [1], "step": 2}]}, r"axes\[0\].step = 2: unknown axis key"),
    ({"axes": [{"field": "base.v_max", "grid": {"start": 0, "stop": 1}}]}, "no 'num'"),
    ({"axes": [{"field": "base.v_max", "grid": {"start": 0, "stop": 1, "num": 0}}]}, r"num = 0: must lie in \[1,"),
    ({"axes": [{"field": "base.v_max", "grid": {"start": 0, "stop": 1, "num": 3.0}}]}, "num = 3.0: expected a whole"),
    ({"axes": [{"field": "base.v_max", "grid": {"start": 0, "stop": 1, "num": True}}]}, "num = True"),
    ({"axes": [{"field": "base.v_max", "grid": {"start": 0, "stop": 1, "num": 10**30}}]}, "must lie in"),
    ({"axes": [{"field": "base.v_max", "grid": {"start": float("nan"), "stop": 1, "num": 2}}]},
     "start = nan: must be finite"),
    ({"axes": [{"field": "base.v_max", "grid": {"start": 0, "stop": float("inf"), "num": 2}}]}, "stop = inf"),
    ({"axes": [{"field": "base.v_max", "grid": {"start": -1e308, "stop": 1e308, "num": 3}}]}, "overflows"),
    ({"axes": [{"field": "base.v_max", "grid": {"start": "0", "stop": 1, "num": 2}}]}, "start = '0': expected a number"),
    ({"axes": [{"field": "base.v_max", "grid": {"start": -1, "stop": 1, "num": 2, "scale": "log"}}]},
     "a log grid needs start > 0"),
    ({"axes": [{"field": "base.v_max", "grid": {"start": 1, "stop": 2, "num": 2, "scale": "db"}}]}, "scale = 'db'"),
    ({"samples": 3, "axes": [{"field": "wheel.b0", "normal": {"mean": 41.0, "std": -1.0}}]}, "std = -1.0: must be >= 0"),
    ({"samples": 3, "axes": [{"field": "wheel.b0", "normal": {"mean": 41.0, "std": float("nan")}}]}, "std = nan"),
    ({"samples": 3, "axes": [{"field": "wheel.b0", "normal": {"mean": 41.0}}]}, "no 'std'"),
    ({"samples": 3, "axes": [{"field": "wheel.b0", "normal": {"mean": 1.0, "std": 1.0, "sd": 2}}]}, "sd = 2: unknown"),
    ({"samples": 3, "axes": [{"field": "wheel.b0", "uniform": {"low": 2.0, "high": 1.0}}]}, "low = 2.0 > high = 1.0"),
    ({"samples": 3, "axes": [{"field": "wheel.b0", "lognormal": {"mu": 800.0, "sigma": 1.0}}]}, "overflow"),
    ({"samples": 3, "axes": [{"field": "wheel.b0", "normal": [41.0, 1.0]}]}, "expected {mean = ..., std = ...}"),
    ({"samples": None, "axes": [{"field": "wheel.b0", "normal": {"mean": 41.0, "std": 1.0}}]},
     "a random axis needs sweep.samples"),
    ({"samples": 4, "axes": [{"field": "wheel.b0", "values": [1.0]}]}, "no random axis to draw"),
    ({"samples": 0, "axes": [{"field": "wheel.b0", "values": [1.0]}]}, r"samples = 0: must lie in \[1,"),
    ({"samples": 2.5}, "samples = 2.5: expected a whole number"),
    ({"seed": -1}, r"seed = -1: must lie in \[0,"),
    ({"seed": 2**64}, "seed = 18446744073709551616: must lie in"),
    ({"seed": "7"}, "seed = '7': expected a whole number"),
    ({"decimation": 0}, r"decimation = 0: must lie in \[1,"),
    ({"decimation": 2**63}, "decimation = 9223372036854775808: must lie in"),
    ({"chunk_runs": 0}, r"chunk_runs = 0: must lie in \[1,"),
    ({"engine": "fast"}, "sweep.engine = 'fast': expected 'exact' or 'batched'"),
    ({"engine": 1}, "sweep.engine = 1: expected 'exact' or 'batched'"),
    ({"engine": None}, "sweep.engine = None: expected"),
    ({"signals": ["pose", "velocity"]}, "unknown signal 'velocity'"),
    ({"signals": ["time"]}, "time is the store's time coordinate"),
    ({"signals": ["pose", "pose"]}, "a signal is listed twice"),
    ({"signals": "pose"}, "expected a list of signal names"),
    ({"samples": None, "axes": [{"field": "base.v_max", "values": [1.0, 2.0], "zip": "z"},
                                {"field": "base.k_rho", "values": [1.0], "zip": "z"}]},
     "'base.k_rho' has 1 values, the other axes of zip 'z' 2"),
    ({"samples": 2, "axes": [{"field": "wheel.b0", "normal": {"mean": 1.0, "std": 1.0}, "zip": "z"}]},
     "random axes already advance together"),
    ({"samples": None, "axes": [{"field": "base.v_max", "values": [1.0], "zip": "run"}]}, "zip = 'run': taken"),
    ({"samples": None, "axes": [{"field": "base.v_max", "values": [1.0], "zip": "a-b"}]}, "zip = 'a-b'"),
    ({"samples": None, "axes": [{"field": "base.v_max", "values": [1.0]}, {"field": "base.v_max", "values": [2.0]}]},
     "'base.v_max' and 'base.v_max' set the same value"),
    ({"samples": None, "axes": [{"field": "pushes", "values": [[]]}, {"field": "pushes[0][0]", "values": [2.0]}]},
     "'pushes' and 'pushes\\[0\\]\\[0\\]' set overlapping values"),
    ({"samples": None, "axes": [{"field": "dt", "values": [1e-4, 2e-4]}]}, "dt is swept"),
    ({"samples": None, "axes": [{"field": "base.v_max", "grid": {"start": 0.1, "stop": 1, "num": 10**5}},
                                {"field": "base.k_rho", "grid": {"start": 0.1, "stop": 1, "num": 10**5}}]},
     "100000 x 100000 runs, at most 10000000"),
    ({"scenario": 3}, "scenario = 3: expected a preset name"),
    ({"scenario": "mars"}, "preset = 'mars'"),
]


@pytest.mark.parametrize("changes,message", HOSTILE, ids=[m[:40] for _, m in HOSTILE])
def test_every_sweep_key_and_value_is_checked_by_name(changes, message):
    with pytest.raises(SweepError if "preset" not in message else ValueError, match=message):
        sweeps.load_sweep(definition(**changes))


def test_arguments_of_sweep_are_checked_before_anything_is_written(tmp_path):
    with pytest.raises(SweepError, match="store = 3"):
        mobarm.sweep(definition(), 3)
    with pytest.raises(SweepError, match="force = 'yes'"):
        mobarm.sweep(definition(), tmp_path / "x.zarr", force="yes")
    with pytest.raises(SweepError, match="max_chunk_bytes = nan"):
        mobarm.sweep(definition(), tmp_path / "x.zarr", max_chunk_bytes=float("nan"))
    with pytest.raises(SweepError, match="progress = 'bar'"):
        mobarm.sweep(definition(), tmp_path / "x.zarr", progress="bar")
    with pytest.raises(SweepError, match="workers = 0"):
        mobarm.sweep(definition(), tmp_path / "x.zarr", workers=0)
    with pytest.raises(SweepError, match="client = 'local'"):
        mobarm.sweep(definition(), tmp_path / "y.zarr", client="local")
    # The memory plan: every tick of a 120 s run in a chunk is refused before any run.
    with pytest.raises(SweepError, match=r"a chunk of 8 runs holds .* MiB .*raise sweep.decimation"):
        mobarm.sweep(definition(decimation=1, scenario="paper"), tmp_path / "z.zarr")
    with pytest.raises(SweepError, match="expected a sweep file"):
        mobarm.sweep(12.5, tmp_path / "w.zarr")
    assert not (tmp_path / "z.zarr").exists() and not (tmp_path / "y.zarr").exists()
    assert not (tmp_path / "w.zarr").exists()


def test_a_sweep_file_is_a_scenario_file_with_a_sweep_table(tmp_path):
    path = write_sweep_file(tmp_path, runs=3)
    sw = sweeps.load_sweep(path)
    assert sw.name == "study" and sw.base["base.k_rho"] == 0.6 and sw.base["duration_s"] == 12.0
    assert sw.signals == ("pose", "mode") and sw.chunk_runs == 3
    (tmp_path / "bad.toml").write_text("preset = 'paper'\n[sweep]\nsamples = 'x'\n")
    with pytest.raises(SweepError, match="samples = 'x'"):
        sweeps.load_sweep(tmp_path / "bad.toml")
    (tmp_path / "none.toml").write_text("preset = 'paper'\n")
    with pytest.raises(SweepError, match=r"no \[sweep\] table"):
        sweeps.load_sweep(tmp_path / "none.toml")
    (tmp_path / "broken.toml").write_text("[sweep\n")
    with pytest.raises(SweepError, match="not valid TOML"):
        sweeps.load_sweep(tmp_path / "broken.toml")
    (tmp_path / "typo.toml").write_text("[base]\nvmax = 1\n[sweep]\naxes = [{field = 'dt', values = [1e-4]}]\n")
    with pytest.raises(ValueError, match="unknown scenario key 'base.vmax'"):
        sweeps.load_sweep(tmp_path / "typo.toml")


def test_summary_selection_names_the_choices():
    lengths = {"switch_time_s": 0, "peak_voltage_v": 2}
    assert sweeps.select_summary(lengths, "peak_voltage_v[1]") == ("peak_voltage_v", 1)
    for text, message in [("peak_voltage_v", r"name one, peak_voltage_v\[0\]"), ("peak_voltage_v[2]", "out of range"),
                          ("switch_time_s[0]", "a single value"), ("speed", "not a run summary"), (3, "expected")]:
        with pytest.raises(SweepError, match=message):
            sweeps.select_summary(lengths, text)

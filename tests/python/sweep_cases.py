# SPDX-License-Identifier: BSD-3-Clause
"""The sweep definitions the sweep tests share (tests/python/test_sweep*.py)."""
from pathlib import Path

import mobarm

DECIMATION = 100


def definition(**changes):
    """200 runs of 12 s (the first push at 10 s included): a grid of 5 speeds x 40 draws of b0."""
    d = {
        "scenario": mobarm.load_scenario("paper", duration_s=12.0),
        "decimation": DECIMATION,
        "samples": 40,
        "seed": 11,
        "chunk_runs": 8,
        "axes": [
            {"field": "base.v_max", "grid": {"start": 0.2, "stop": 0.5, "num": 5}},
            {"field": "wheel.b0", "normal": {"mean": 41.83, "std": 3.0}},
        ],
    }
    d.update(changes)
    return d


def two_short_runs():
    return definition(samples=None, scenario=mobarm.load_scenario("paper", duration_s=0.2),
                      axes=[{"field": "base.v_max", "values": [0.3, 0.4]}])


def write_sweep_file(folder: Path, runs: int = 120, duration: float = 12.0, extra: str = "") -> Path:
    path = folder / "study.toml"
    path.write_text(f"""preset = "paper"
duration_s = {duration}
[base]
k_rho = 0.6

[sweep]
decimation = {DECIMATION}
signals = ["pose", "mode"]
chunk_runs = 4
{extra}
[[sweep.axes]]
field = "base.v_max"
grid = {{start = 0.2, stop = 0.5, num = {runs}}}
""")
    return path

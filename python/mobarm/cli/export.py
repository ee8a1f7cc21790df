# SPDX-License-Identifier: BSD-3-Clause
"""`mobarm replay`, `urdf`, `fmu` and `bench`: the robot taken out as a replay, a URDF, FMUs, and the benchmarks."""
from __future__ import annotations

import argparse
import shutil
import subprocess
from pathlib import Path

from ..scenario import ScenarioError, load_scenario
from .common import _progress, _report, _wrote


def cmd_replay(args: argparse.Namespace) -> int:
    from ..replay import replay

    scenario = load_scenario(args.scenario, *args.set)
    report = replay(args.bag, scenario, twist=None if args.twist == "none" else args.twist,
                    arm=None if args.arm == "none" else args.arm, time=args.time, progress=_progress)
    out, stem = Path(args.out) if args.out else Path(args.bag).parent, Path(args.bag).stem
    _report(report, out / f"{stem}_replay.csv", out / f"{stem}_replay.png", "drawing model against log")
    return 0


def cmd_urdf(args: argparse.Namespace) -> int:
    from .. import urdf

    print(f"wrote {urdf.write_urdf(args.out, load_scenario(args.scenario, *args.set))}")
    return 0


def cmd_fmu(args: argparse.Namespace) -> int:
    from .. import fmu

    models = fmu.MODELS if args.model == "all" else (args.model,)
    versions = fmu.VERSIONS if args.fmi == "all" else (int(args.fmi),)
    _wrote(fmu.write_fmus(args.out, models, versions))
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    root = Path(__file__).resolve().parents[2]
    if not (root / "CMakePresets.json").exists() or shutil.which("ctest") is None:
        raise ScenarioError("the benchmarks run from a source checkout: make bench")
    return subprocess.call(["ctest", "--preset", "bench"], cwd=root)

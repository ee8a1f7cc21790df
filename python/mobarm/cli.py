# SPDX-License-Identifier: BSD-3-Clause
"""python -m mobarm / mobarm: run, verify, params, sweep, identify, replay, analyse, tune, log, fmu, bench."""
from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Sequence

from . import _core
from ._files import jsonable, output_file, output_folder, to_json, write_text
from .result import Result
from .scenario import ScenarioError, load_scenario

# Indices below 2**63: what the core's tick counter and the C++ argument can hold.
_MAX_COUNT = 2**63 - 1


def _wrote(paths: Sequence[Path]) -> None:
    """The files a command wrote, as its last lines."""
    print("wrote:")
    for p in paths:
        print(f"  {p}")


def _report(report: Any, table: Path, figure: Path, drawing: str) -> None:
    """A report's table printed, then written as CSV beside its figure (analyse, replay)."""
    print(report.table())
    table.parent.mkdir(parents=True, exist_ok=True)
    written = [report.to_csv(table)]
    _progress(drawing)
    written.append(report.plot(figure))
    _wrote(written)


def _progress(text: str) -> None:
    print(f"  ... {text}", file=sys.stderr, flush=True)


def _path_type(flag: str, check):
    """An argparse type: the path checked as `check` does, before any work, the error naming `flag`."""
    def convert(text: str) -> Path:
        try:
            return check(flag, text)
        except ValueError as e:
            raise argparse.ArgumentTypeError(str(e)) from None
    convert.__name__ = "path"
    return convert


def _check_output(out: Path, name: str, scenario: dict[str, Any], files: dict[str, tuple[str | None, str]],
                  force: bool) -> None:
    """Everything about the output folder that can fail, before the simulation runs: it can be
    created and written, the extra files (flag -> (name, suffix)) are file names in it, and it
    holds no results of a different scenario under the same name (unless --force)."""
    if out.exists() and not out.is_dir():
        raise ScenarioError(f"--out {str(out)!r}: exists and is not a directory")
    # The folder is created after the run (a refused run leaves nothing behind); here its nearest
    # existing ancestor must take a file.
    existing = out
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        raise ScenarioError(f"--out {str(out)!r}: {str(existing)!r} is not a directory")
    with tempfile.TemporaryFile(dir=existing):  # raises OSError naming the folder if it is not writable
        pass
    for flag, (file, suffix) in files.items():
        if file is not None and (Path(file).suffix.lower() != suffix or Path(file).name != file):
            raise ScenarioError(f"{flag} {file!r}: expected a file name ending in {suffix} (written into --out)")
    summary = out / f"{name}_summary.json"
    if force:
        return
    if summary.exists():
        try:
            previous = json.loads(summary.read_text())["scenario"]
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise ScenarioError(f"{summary}: unreadable results summary ({e}); use --force to overwrite") from e
        current = jsonable(scenario)
        changed = sorted(k for k in set(previous) | set(current) if previous.get(k) != current.get(k))
        if changed:
            shown = ", ".join(f"{k}: {previous.get(k)!r} -> {current.get(k)!r}" for k in changed[:3])
            more = f" and {len(changed) - 3} more" if len(changed) > 3 else ""
            raise ScenarioError(f"{out} holds results of a different scenario named {name!r} ({shown}{more}); "
                                f"use another --out, or --force to overwrite them")
    elif (out / f"{name}_signals.csv").exists():
        raise ScenarioError(f"{out / (name + '_signals.csv')} exists without its summary (another tool's run?); "
                            f"use another --out, or --force to overwrite it")


def cmd_run(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario, *args.set)
    if args.verify and scenario["duration_s"] > _core.VERIFY_MAX_HORIZON_S:
        raise ScenarioError(f"duration_s = {scenario['duration_s']}: the verification covers at most "
                            f"{_core.VERIFY_MAX_HORIZON_S} s (run without --verify)")
    out = Path(args.out)
    name = scenario["name"]
    pacing = [flag for flag, given in (("--period", args.period is not None), ("--overrun", args.overrun != "catch_up"),
                                       ("--priority", args.priority != 0), ("--lock-memory", args.lock_memory),
                                       ("--cpu", args.cpu is not None)) if given]
    if pacing and not args.realtime:
        raise ScenarioError(f"{', '.join(pacing)}: pacing options, for --realtime")
    if args.realtime and args.stream:
        raise ScenarioError("--realtime with --stream: a paced run is recorded in memory; run it without --stream")
    if args.stream:
        return _run_streamed(args, scenario, out)
    _check_output(out, name, scenario, {"--animate": (args.animate, ".gif"), "--view": (args.view, ".html"),
                                        "--mcap": (args.mcap, ".mcap")}, args.force)
    if args.mcap:
        from . import ros

        try:
            ros._dependencies()
        except ImportError as e:
            raise ScenarioError(f"--mcap: {e}") from None
    if args.view:
        from . import view

        try:
            view.viewer_bundle()
        except ImportError as e:
            raise ScenarioError(f"--view: {e}") from None
    _progress("loading matplotlib")
    from . import plots  # matplotlib only when figures are made

    start = time.perf_counter()
    robot = _core.MobileManipulator(scenario)
    if args.realtime:
        from .result import realtime_text

        _progress(f"simulating {scenario['duration_s']} s at dt = {scenario['dt']} s, paced to the wall clock")
        core, stats = robot.run_realtime(
            decimation=args.decimation, period_s=args.period, overrun=args.overrun, priority=args.priority,
            lock_memory=args.lock_memory, cpu=args.cpu,
            progress=lambda s: _progress(f"{s['simulated_s']:.0f} s, real-time factor {s['real_time_factor']:.4f}, "
                                         f"lateness max {s['lateness_max_s'] * 1e6:.0f} us, {s['misses']} missed"))
        print(realtime_text(stats))
        if stats["interrupted"]:
            print("mobarm: interrupted (nothing written)", file=sys.stderr)
            return 130
        result = Result(core, stats)
    else:
        _progress(f"simulating {scenario['duration_s']} s at dt = {scenario['dt']} s")
        result = Result(robot.run(decimation=args.decimation))
    wall = time.perf_counter() - start
    print(result.summary_text, end="")
    print(f"  {len(result)} records (every {args.decimation} ticks), {wall:.2f} s wall")
    out.mkdir(parents=True, exist_ok=True)
    # The summary first: it names the scenario the folder's files belong to.
    written = [write_text(out / f"{name}_summary.json",
                          to_json({"summary": result.summary, "scenario": scenario}))]
    written += [result.to_csv(out / f"{name}_signals.csv"), result.to_npz(out / f"{name}_signals.npz")]
    written += plots.all_figures(result, out, progress=_progress)
    if args.animate:
        written.append(plots.animate(result, out / args.animate, progress=_progress))
    if args.view:
        _progress("writing the 3D replay")
        written.append(result.to_html(out / args.view, title=f"mobarm replay: {name}"))
    if args.mcap:
        _progress("writing the MCAP log")
        written.append(result.to_mcap(out / args.mcap))
    if args.verify:
        report = _core.verify(scenario, progress=_progress)
        written.append(write_text(out / f"{name}_verification.txt", report))
        print("\n" + report)
    _wrote(written)
    return 0


def _run_streamed(args: argparse.Namespace, scenario: dict[str, Any], out: Path) -> int:
    """run --stream: only the MCAP, written while the run goes (memory bounded whatever its length)."""
    from . import ros

    others = [flag for flag, given in (("--animate", args.animate), ("--view", args.view), ("--verify", args.verify))
              if given]
    if not args.mcap:
        raise ScenarioError("--stream writes the run as it goes into --mcap FILE.mcap: give --mcap")
    if others:
        raise ScenarioError(f"--stream keeps no run in memory, so {', '.join(others)} cannot be made from it: "
                            f"run without --stream for those")
    try:
        ros._dependencies()
    except ImportError as e:
        raise ScenarioError(f"--mcap: {e}") from None
    # The folder and the file name as a full run checks them; no summary is written, none compared.
    _check_output(out, scenario["name"], scenario, {"--mcap": (args.mcap, ".mcap")}, force=True)
    target = out / args.mcap
    if target.exists() and not args.force:
        raise ScenarioError(f"{target} exists; use another --out or name, or --force to overwrite it")
    _progress(f"simulating {scenario['duration_s']} s at dt = {scenario['dt']} s into {target}")
    start = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    ros.stream_mcap(scenario, target, decimation=args.decimation, progress=_progress)
    print(f"scenario {scenario['name']!r}: {scenario['duration_s']} s streamed, a record every {args.decimation} "
          f"ticks, {time.perf_counter() - start:.2f} s wall")
    _wrote([target])
    return 0


def cmd_params(args: argparse.Namespace) -> int:
    # The C++ table, the same text as `mobarm_demo --params`.
    print(_core.describe_parameters(load_scenario(args.scenario, *args.set)), end="")
    return 0


def cmd_verify(args: argparse.Namespace) -> int:
    print(_core.verify(load_scenario(args.scenario, *args.set), progress=_progress))
    return 0


def cmd_identify(args: argparse.Namespace) -> int:
    from .sysid import identify

    if (args.log is None) == (args.bag is None):
        raise ScenarioError("identify: give a CSV log or --bag FILE (one of them)")
    source = args.log if args.bag is None else args.bag
    if args.bag is None and (args.input or args.output):
        raise ScenarioError("--input/--output name a bag's signals: use them with --bag")
    if args.bag is not None and not (args.input and args.output):
        raise ScenarioError("--bag needs --input and --output: the signals as TOPIC[:FIELD][@UNIT], e.g. "
                            "--input /wheel_right/voltage@V --output /joint_states:velocity[wheel_right]")
    dt = load_scenario(args.scenario)["dt"]
    ident = identify(source, args.model, dead_time=args.dead_time or None,
                     edges_per_revolution=args.edges_per_revolution, pwm_full_scale_v=args.pwm_full_scale_v,
                     input_limit=args.input_limit, input=args.input, output=args.output, time=args.time)
    print(ident.summary())
    block = ident.to_toml(dt)
    print("\n" + block, end="")
    stem = Path(source).stem
    out = Path(args.out) if args.out else Path(source).parent
    out.mkdir(parents=True, exist_ok=True)
    written = [write_text(out / f"{stem}_{args.model}.toml", block)]
    _progress("drawing the fit")
    written.append(ident.plot(out / f"{stem}_{args.model}_fit.png"))
    _wrote(written)
    return 0


def cmd_analyse(args: argparse.Namespace) -> int:
    from .analysis import analyse

    scenario = load_scenario(args.scenario, *args.set)
    report = analyse(scenario, pade_order=args.pade_order)
    _report(report, Path(args.out) / f"{scenario['name']}_margins.csv", Path(args.out) / f"{scenario['name']}_loops.png",
            "drawing Bode, Nyquist and Nichols plots")
    return 0


def cmd_tune(args: argparse.Namespace) -> int:
    from .tune import TuneError, tune

    objective: dict[str, float] = {}
    for item in args.objective or ["switch_time_s"]:
        term, sep, weight = item.partition(":")
        try:
            objective[term] = float(weight) if sep else 1.0
        except ValueError:
            raise TuneError(f"--objective {item!r}: expected TERM or TERM:WEIGHT (a number)") from None
    scenarios = [load_scenario(s, *args.set) for s in (args.scenario or ["paper"])]
    out = Path(args.out)
    storage = Path(args.storage) if args.storage else out / f"{scenarios[0]['name']}_tuning.db"
    parameters = args.parameters.split(",") if args.parameters else None
    new_study, new_out = not storage.exists(), not out.exists()
    _progress(f"{'a new study' if new_study else 'continuing the study'} in {storage}")
    out.mkdir(parents=True, exist_ok=True)
    try:
        result = tune(scenarios, objective=objective, parameters=parameters, trials=args.trials,
                      population=args.population, storage=storage, seed=args.seed,
                      min_phase_margin_deg=args.min_phase_margin, max_sensitivity_peak=args.max_ms,
                      max_voltage_v=args.max_voltage, plants=args.plants, tolerance=args.tolerance,
                      robust=args.robust, threads=args.threads, progress=_progress)
    except (ValueError, OSError):
        # A refused request leaves nothing (a study interrupted by Ctrl-C is kept, to continue).
        if new_study:
            storage.unlink(missing_ok=True)
        if new_out and not any(out.iterdir()):
            out.rmdir()
        raise
    print(result.summary())
    written = [result.to_toml(out / f"{scenarios[0]['name']}_tuned.toml"), storage]
    _wrote(written)
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    from .replay import replay

    scenario = load_scenario(args.scenario, *args.set)
    report = replay(args.bag, scenario, twist=None if args.twist == "none" else args.twist,
                    arm=None if args.arm == "none" else args.arm, time=args.time, progress=_progress)
    out, stem = Path(args.out) if args.out else Path(args.bag).parent, Path(args.bag).stem
    _report(report, out / f"{stem}_replay.csv", out / f"{stem}_replay.png", "drawing model against log")
    return 0


def cmd_log(args: argparse.Namespace) -> int:
    from .sysid import simulate_log

    steps = None
    if args.steps:
        steps = []
        for item in args.steps.split(","):
            when, sep, value = item.partition(":")
            try:
                steps.append((float(when), float(value)))
            except ValueError:
                raise ScenarioError(f"--steps {args.steps!r}: expected TIME:VALUE pairs separated by commas, "
                                    f"e.g. 0:0,0.5:6") from None
            if not sep:
                raise ScenarioError(f"--steps item {item!r}: expected TIME:VALUE")
    scenario = load_scenario(args.scenario, *args.set)
    path = simulate_log(args.out, args.model, scenario, steps=steps, duration_s=args.duration,
                        sample_period_s=args.sample_period, output=args.output, noise=args.noise, seed=args.seed)
    print(f"wrote {path}")
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from . import sweeps

    definition = sweeps.load_sweep(args.sweep)
    out = Path(args.out)
    store = out / f"{definition.name}.zarr"
    where = f"cluster {args.scheduler}" if args.scheduler else \
        f"a local cluster of {args.workers or (os.cpu_count() or 1)} workers"
    print(f"sweep {definition.name!r}: {definition.runs} runs ({' x '.join(f'{n} {d}' for d, n in definition.dims)}), "
          f"chunks of {definition.chunk_runs}, on {where} -> {store}")
    plot = args.plot or "switch_time_s"
    # A misspelt summary fails before the sweep, not after it.
    sweeps.select_summary({k: n for k, (n, _) in sweeps.layout(definition).summaries.items()}, plot)
    try:
        report = sweeps.sweep(definition, store, scheduler=args.scheduler, workers=args.workers, progress=True,
                              force=args.force)
    except KeyboardInterrupt:
        print(f"mobarm: interrupted; every completed chunk is in {store}: run the same command again to "
              f"compute the rest", file=sys.stderr)
        return 130
    rate = report.computed / report.wall_s if report.wall_s > 0 else math.inf
    print(f"  {report.computed} runs computed now ({rate:.1f} runs/s on {report.workers} workers, "
          f"{report.wall_s:.1f} s), {report.reused} already in the store, {report.failed} refused by the core")
    from . import plots

    written = [store, sweeps.summary_table(store, out / f"{definition.name}_summary.csv")]
    ds = sweeps.open_sweep(store)
    written.append(plots.sweep(ds, plot, out / f"{definition.name}_{plot.replace('[', '_').rstrip(']')}.png"))
    print(sweeps.statistics_table(ds) + sweeps.failure_table(ds), end="")
    _wrote(written)
    if report.lost:
        print(f"mobarm: {report.lost} runs were not computed ({report.lost_error}); run the same command again "
              f"to compute them", file=sys.stderr)
        return 3
    return 0


def cmd_urdf(args: argparse.Namespace) -> int:
    from . import urdf

    print(f"wrote {urdf.write_urdf(args.out, load_scenario(args.scenario, *args.set))}")
    return 0


def cmd_fmu(args: argparse.Namespace) -> int:
    from . import fmu

    models = fmu.MODELS if args.model == "all" else (args.model,)
    versions = fmu.VERSIONS if args.fmi == "all" else (int(args.fmi),)
    _wrote(fmu.write_fmus(args.out, models, versions))
    return 0


def cmd_bench(args: argparse.Namespace) -> int:
    root = Path(__file__).resolve().parents[2]
    if not (root / "CMakePresets.json").exists() or shutil.which("ctest") is None:
        raise ScenarioError("the benchmarks run from a source checkout: make bench")
    return subprocess.call(["ctest", "--preset", "bench"], cwd=root)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="mobarm", description=__doc__)
    parser.add_argument("--version", action="version", version=_core.__version__)
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run a scenario (preset or TOML file), write signals, summary and figures")
    run.add_argument("scenario", help="paper, battery, or a .toml file")
    run.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a field (repeatable)")
    run.add_argument("--out", default="results", type=_path_type("--out", output_folder),
                     help="output folder (default: results)")
    run.add_argument("--decimation", type=int, default=10, help="record every N-th tick (default 10)")
    run.add_argument("--animate", metavar="FILE.gif", help="also write an animation into the output folder")
    run.add_argument("--view", metavar="FILE.html",
                     help="also write a 3D replay (one self-contained page, opens offline) into the output folder")
    run.add_argument("--mcap", metavar="FILE.mcap",
                     help="also write the run as an MCAP file of ROS 2 messages into the output folder")
    run.add_argument("--realtime", action="store_true",
                     help="pace the run to the wall clock and report its lateness (Ctrl-C: the statistics so far)")
    run.add_argument("--period", type=float, metavar="S", help="--realtime: a deadline every S seconds, whole ticks "
                     "(default: every tick)")
    run.add_argument("--overrun", choices=("catch_up", "skip"), default="catch_up",
                     help="--realtime: after a deadline is missed, keep every deadline or drop those past")
    run.add_argument("--priority", type=int, default=0, help="--realtime: SCHED_FIFO priority 1..99 (0: not asked)")
    run.add_argument("--lock-memory", action="store_true", help="--realtime: mlockall, where permitted")
    run.add_argument("--cpu", type=int, help="--realtime: pin the run to this CPU")
    run.add_argument("--stream", action="store_true",
                     help="write only the --mcap file, while the run goes: memory bounded for runs of any length")
    run.add_argument("--verify", action="store_true", help="also run the SUNDIALS verification and print its report")
    run.add_argument("--force", action="store_true",
                     help="overwrite results of a different scenario with the same name in --out")
    run.set_defaults(func=cmd_run)
    verify = sub.add_parser("verify", help="print the SUNDIALS verification report")
    verify.add_argument("scenario")
    verify.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a field")
    verify.set_defaults(func=cmd_verify)
    params = sub.add_parser("params", help="print every parameter with unit and source")
    params.add_argument("scenario")
    params.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a field")
    params.set_defaults(func=cmd_params)
    ident = sub.add_parser("identify", help="fit a wheel or servo model to a logged step test (CSV or ROS 2 bag)")
    ident.add_argument("log", nargs="?", help="CSV with a header: time_s|time_ms|time_us, voltage_v|pwm|command, "
                       "counts|speed_rad_s|angle_rad|angle_deg")
    ident.add_argument("--bag", metavar="BAG", help="a ROS 2 bag instead: an .mcap or .db3 file or a rosbag2 folder "
                       "(with --input and --output)")
    ident.add_argument("--input", metavar="TOPIC[:FIELD][@UNIT]",
                       help="the bag's input signal, e.g. /wheel_right/voltage@V or /arm/commands:data[0]@command")
    ident.add_argument("--output", metavar="TOPIC[:FIELD][@UNIT]",
                       help="the bag's output signal, e.g. /joint_states:velocity[wheel_right], "
                       "/joint_states:position[wheel_right]@counts (on encoder edges)")
    ident.add_argument("--time", choices=("header", "log"), default="header",
                       help="bag: stamp messages by their header (default) or by when the bag got them")
    ident.add_argument("--model", choices=("wheel", "servo"), required=True)
    ident.add_argument("--dead-time", action="store_true", help="wheel: fit a dead time too (the servo always has one)")
    ident.add_argument("--edges-per-revolution", type=int, default=40,
                       help="counts per wheel turn: slots x edges per slot (default 40: 20 slots, both edges)")
    ident.add_argument("--pwm-full-scale-v", type=float, help="voltage at pwm 255 (for a pwm column)")
    ident.add_argument("--input-limit", type=float, help="actuator range in the input's unit: a logged value beyond "
                       "it is a saturated input")
    ident.add_argument("--scenario", default="paper", help="scenario whose dt the servo dead time is rounded to")
    ident.add_argument("--out", type=_path_type("--out", output_folder), help="folder for the TOML block and the figure (default: the log's folder)")
    ident.set_defaults(func=cmd_identify)
    an = sub.add_parser("analyse", help="loop analysis with the exact dead time: margins, Bode, Nyquist, Nichols")
    an.add_argument("scenario", nargs="?", default="paper", help="preset or scenario file (default paper)")
    an.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a field")
    an.add_argument("--pade-order", type=int, default=1, help="order of the Pade loop shown beside (default 1)")
    an.add_argument("--out", default="results", type=_path_type("--out", output_folder),
                    help="folder for NAME_margins.csv and NAME_loops.png (default: results)")
    an.set_defaults(func=cmd_analyse)
    tu = sub.add_parser("tune", help="choose PI and base-law gains for an objective within margin constraints "
                        "(optuna, resumable study in SQLite)")
    tu.add_argument("scenario", nargs="*", help="presets or scenario files (default paper); the first is written out")
    tu.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a field (all scenarios)")
    tu.add_argument("--objective", action="append", metavar="TERM[:WEIGHT]",
                    help="an objective term, weighted (repeatable; default switch_time_s): switch_time_s, arm_time_s, "
                    "peak_voltage_v, wheel_iae, wheel_overshoot, wheel_settling_s, joint_iae, joint_overshoot, "
                    "joint_settling_s")
    tu.add_argument("--parameters", metavar="KEY,KEY", help="the keys to tune (default: every PI and base-law gain)")
    tu.add_argument("--trials", type=int, default=96, help="trials in the study, counting stored ones (default 96)")
    tu.add_argument("--population", type=int, default=16, help="candidates evaluated per batched call (default 16)")
    tu.add_argument("--seed", type=int, default=0)
    tu.add_argument("--storage", metavar="FILE.db", type=_path_type("--storage", output_file), help="the study's SQLite file (default OUT/NAME_tuning.db); an "
                    "existing one is continued")
    tu.add_argument("--min-phase-margin", type=float, default=45.0, help="every loop's phase margin at least [deg]")
    tu.add_argument("--max-ms", type=float, default=1.6, help="every loop's sensitivity peak at most")
    tu.add_argument("--max-voltage", type=float, help="the peak wheel voltage at most [V] (default: unconstrained)")
    tu.add_argument("--plants", type=int, default=1, help="Monte Carlo plants per scenario (robust tuning)")
    tu.add_argument("--tolerance", type=float, default=0.1, help="the plants' spread, +- this fraction")
    tu.add_argument("--robust", choices=("mean", "worst", "p90"), default="mean",
                    help="the statistic over the plants that is minimised")
    tu.add_argument("--threads", type=int, default=os.cpu_count() or 1)
    tu.add_argument("--out", default="results", type=_path_type("--out", output_folder),
                    help="folder for NAME_tuned.toml and the study (default: results)")
    tu.set_defaults(func=cmd_tune)
    rp = sub.add_parser("replay", help="drive the simulated robot with a ROS 2 bag's commands; model-vs-log error "
                        "per signal")
    rp.add_argument("--bag", required=True, metavar="BAG", help="an .mcap or .db3 file or a rosbag2 folder")
    rp.add_argument("--scenario", default="paper", help="the robot to replay on (preset or scenario file)")
    rp.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a field")
    rp.add_argument("--twist", default="/cmd_vel", metavar="TOPIC",
                    help="base commands, geometry_msgs/Twist (default /cmd_vel; none: not commanded)")
    rp.add_argument("--arm", default="/arm_controller/commands", metavar="TOPIC",
                    help="arm joint setpoints, std_msgs/Float64MultiArray (default /arm_controller/commands; none)")
    rp.add_argument("--time", choices=("header", "log"), default="header",
                    help="stamp messages by their header (default) or by when the bag got them")
    rp.add_argument("--out", type=_path_type("--out", output_folder),
                    help="folder for the error table and the figure (default: the bag's folder)")
    rp.set_defaults(func=cmd_replay)
    log = sub.add_parser("log", help="write a simulated step-test log in the format identify reads")
    log.add_argument("--model", choices=("wheel", "servo"), required=True)
    log.add_argument("--out", required=True, metavar="LOG.csv|LOG.mcap", type=_path_type("--out", output_file),
                     help="the log: a CSV, or a ROS 2 bag when it ends in .mcap")
    log.add_argument("--scenario", default="paper")
    log.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a field")
    log.add_argument("--steps", help="input steps TIME:VALUE,... (wheel: volts; servo: commands)")
    log.add_argument("--duration", type=float, help="log length [s] (wheel 10, servo 1)")
    log.add_argument("--sample-period", type=float, help="log period [s] (wheel 0.01, servo 0.001)")
    log.add_argument("--output", choices=("counts", "speed_rad_s", "angle_rad"), help="logged output")
    log.add_argument("--noise", type=float, default=0.0,
                     help="counts: RMS edge-position error of the disk [rad]; otherwise white noise on each sample")
    log.add_argument("--seed", type=int, default=0)
    log.set_defaults(func=cmd_log)
    sw = sub.add_parser("sweep", help="run a sweep or Monte Carlo study on Dask, results into a Zarr store")
    sw.add_argument("sweep", help="sweep file: a scenario file with a [sweep] table")
    sw.add_argument("--out", default="results", type=_path_type("--out", output_folder), help="folder for NAME.zarr, NAME_summary.csv and the figure")
    sw.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask scheduler (default: a local cluster)")
    sw.add_argument("--workers", type=int, help="local cluster: worker processes (default: one per core)")
    sw.add_argument("--plot", metavar="SUMMARY", help="summary to draw against the axes (default switch_time_s; "
                    "key[i] for one entry of a vector)")
    sw.add_argument("--force", action="store_true", help="replace a store that holds a different sweep")
    sw.set_defaults(func=cmd_sweep)
    ur = sub.add_parser("urdf", help="write the robot as a URDF (chassis, wheels, the arm with its four-bar)")
    ur.add_argument("scenario", nargs="?", default="paper", help="preset or scenario file (default paper)")
    ur.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a field")
    ur.add_argument("--out", default="mobarm.urdf", type=_path_type("--out", output_file), help="URDF file to write (default mobarm.urdf)")
    ur.set_defaults(func=cmd_urdf)
    fm = sub.add_parser("fmu", help="write the co-simulation FMUs (FMI 2.0 and 3.0: the plant, the closed loop)")
    fm.add_argument("--out", default="results", type=_path_type("--out", output_folder), help="folder for the .fmu files (default: results)")
    fm.add_argument("--model", choices=("plant", "closed_loop", "all"), default="all")
    fm.add_argument("--fmi", choices=("2", "3", "all"), default="all")
    fm.set_defaults(func=cmd_fmu)
    bench = sub.add_parser("bench", help="run the benchmarks")
    bench.set_defaults(func=cmd_bench)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    decimation = getattr(args, "decimation", 1)
    if not 1 <= decimation <= _MAX_COUNT:
        print(f"mobarm: error: --decimation {decimation}: must lie in [1, 2**63 - 1]", file=sys.stderr)
        return 2
    try:
        return args.func(args)
    except KeyboardInterrupt:
        print("mobarm: interrupted", file=sys.stderr)
        return 130
    except (ValueError, OSError) as e:  # ParameterError, UnreachableError, ScenarioError are ValueErrors
        print(f"mobarm: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

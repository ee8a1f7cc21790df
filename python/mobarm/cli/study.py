# SPDX-License-Identifier: BSD-3-Clause
"""`mobarm identify`, `analyse`, `tune`, `log` and `sweep`: identification, loop analysis, tuning, simulated logs and sweeps."""
from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

from .._files import write_text
from ..scenario import ScenarioError, load_scenario
from .common import _progress, _report, _wrote


def cmd_identify(args: argparse.Namespace) -> int:
    from ..sysid import identify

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
    from ..analysis import analyse

    scenario = load_scenario(args.scenario, *args.set)
    report = analyse(scenario, pade_order=args.pade_order)
    _report(report, Path(args.out) / f"{scenario['name']}_margins.csv", Path(args.out) / f"{scenario['name']}_loops.png",
            "drawing Bode, Nyquist and Nichols plots")
    return 0


def cmd_tune(args: argparse.Namespace) -> int:
    from ..tune import TuneError, tune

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


def cmd_log(args: argparse.Namespace) -> int:
    from ..sysid import simulate_log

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
    from .. import sweeps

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
    from .. import plots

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

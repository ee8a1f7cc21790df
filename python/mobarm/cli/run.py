# SPDX-License-Identifier: BSD-3-Clause
"""`mobarm run`, `mobarm params` and `mobarm verify`: the scenario, its parameters and its verification."""
from __future__ import annotations

import argparse
import sys
import threading
import time
from pathlib import Path
from typing import Any

from .. import _core
from .._files import to_json, write_text
from ..result import Result
from ..scenario import ScenarioError, load_scenario
from .common import _check_output, _progress, _wrote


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
        from .. import ros

        try:
            ros._dependencies()
        except ImportError as e:
            raise ScenarioError(f"--mcap: {e}") from None
    if args.view:
        from .. import view

        try:
            view.viewer_bundle()
        except ImportError as e:
            raise ScenarioError(f"--view: {e}") from None
    _progress("loading matplotlib")
    from .. import plots  # matplotlib only when figures are made

    start = time.perf_counter()
    robot = _core.MobileManipulator(scenario)
    if args.realtime:
        from ..result import realtime_text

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
    # The verification (SUNDIALS, on worker threads) runs beside the figures and the animation
    # (Python, one thread), once the run is done: a paced run is never disturbed by it.
    verification = _InBackground(lambda cancel: _core.verify(scenario, progress=_progress, cancel=cancel)) \
        if args.verify else None
    try:
        wall = time.perf_counter() - start
        written = _write_run(result, scenario, out, args.decimation, wall, plots)
        if args.animate:
            written.append(plots.animate(result, out / args.animate, progress=_progress))
        if args.view:
            _progress("writing the 3D replay")
            written.append(result.to_html(out / args.view, title=f"mobarm replay: {name}"))
        if args.mcap:
            _progress("writing the MCAP log")
            written.append(result.to_mcap(out / args.mcap))
        if verification is not None:
            report = verification.result()
            written.append(write_text(out / f"{name}_verification.txt", report))
            print("\n" + report)
    except BaseException:
        if verification is not None:
            verification.stop()
        raise
    _wrote(written)
    return 0


def _write_run(result: Result, scenario: dict[str, Any], out: Path, decimation: int, wall: float,
               plots: Any) -> list[Path]:
    """What every run writes into `out`: the summary (first: it names the scenario the folder's
    files belong to), the signals as CSV and NPZ, and the figures; returns the paths."""
    name = scenario["name"]
    print(result.summary_text, end="")
    print(f"  {len(result)} records (every {decimation} ticks), {wall:.2f} s wall")
    out.mkdir(parents=True, exist_ok=True)
    written = [write_text(out / f"{name}_summary.json", to_json({"summary": result.summary, "scenario": scenario}))]
    written += [result.to_csv(out / f"{name}_signals.csv"), result.to_npz(out / f"{name}_signals.npz")]
    written += plots.all_figures(result, out, progress=_progress)
    return written


def cmd_hil(args: argparse.Namespace) -> int:
    """`mobarm hil`: the plant here, the controller on the board behind --port."""
    from .. import hil

    scenario = load_scenario(args.scenario, *args.set)
    out = Path(args.out)
    _check_output(out, scenario["name"], scenario, {}, args.force)
    _progress("loading matplotlib")
    from .. import plots

    where = "in this process" if args.port == "loopback" else f"on {args.port}"
    _progress(f"simulating {scenario['duration_s']} s at dt = {scenario['dt']} s against the controller {where} "
              f"({args.mode})")
    start = time.perf_counter()
    try:
        result = hil.run(scenario, args.port, mode=args.mode, decimation=args.decimation, timeout_s=args.timeout,
                         retry_s=args.retry, handshake_s=args.handshake, baudrate=args.baud, priority=args.priority,
                         lock_memory=args.lock_memory, cpu=args.cpu,
                         progress=lambda k: _progress(f"{k * scenario['dt']:.0f} s"))
    except hil.LinkError as e:
        raise ScenarioError(f"--port {args.port}: {e}") from None
    print(hil.link_text(result.link))
    if result.link["interrupted"]:
        print("mobarm: interrupted (nothing written)", file=sys.stderr)
        return 130
    written = _write_run(result, scenario, out, args.decimation, time.perf_counter() - start, plots)
    written.append(write_text(out / f"{scenario['name']}_link.json", to_json(result.link)))
    _wrote(written)
    return 0 if result.link["end"] == "completed" else 1


def _run_streamed(args: argparse.Namespace, scenario: dict[str, Any], out: Path) -> int:
    """run --stream: only the MCAP, written while the run goes (memory bounded whatever its length)."""
    from .. import ros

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


class _InBackground:
    """`work(cancel)` on a thread of its own while the caller goes on; `result()` waits for it
    (Ctrl-C stays with the main thread: it stops the work and is raised) and raises its error;
    `stop()` sets `cancel` and waits, for a caller that fails first.  The waits are on an event
    the work sets when it ends, not on Thread.join: a join interrupted by Ctrl-C can return early
    the next time, and an interpreter that exits under a running native thread aborts."""

    def __init__(self, work: Any) -> None:
        self._cancel = threading.Event()
        self._done = threading.Event()
        self._value: Any = None
        self._error: BaseException | None = None
        threading.Thread(target=self._run, args=(work,), name="mobarm-verify", daemon=True).start()

    def _run(self, work: Any) -> None:
        try:
            self._value = work(self._cancel)
        except BaseException as e:  # handed to the thread that asks for the result
            self._error = e
        finally:
            self._done.set()

    def result(self) -> Any:
        try:
            while not self._done.wait(0.05):  # a bounded wait: the main thread keeps taking Ctrl-C
                pass
        except BaseException:
            self.stop()
            raise
        if self._error is not None:
            raise self._error
        return self._value

    def stop(self) -> None:
        self._cancel.set()
        while True:  # the work stops within milliseconds; a second Ctrl-C meanwhile waits for it too
            try:
                self._done.wait()
                return
            except KeyboardInterrupt:
                continue

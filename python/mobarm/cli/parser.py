# SPDX-License-Identifier: BSD-3-Clause
"""The command line's parser and entry point."""
from __future__ import annotations

import argparse
import os
import sys
from typing import Sequence

from .. import _core
from .._files import output_file, output_folder
from .common import _MAX_COUNT, _ctrl_c_kept, _path_type
from .run import cmd_hil, cmd_params, cmd_run, cmd_verify
from .study import cmd_analyse, cmd_identify, cmd_log, cmd_sweep, cmd_tune
from .export import cmd_bench, cmd_fmu, cmd_replay, cmd_urdf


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
    hil = sub.add_parser("hil", help="run the plant here against a controller board on a serial port (the link "
                         "protocol), in lockstep or on the wall clock")
    hil.add_argument("scenario", help="paper, battery, or a .toml file: the one the board was built with")
    hil.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a field (repeatable)")
    hil.add_argument("--port", required=True, metavar="PORT",
                     help="the board's serial port (/dev/ttyACM0, a pseudo-terminal such as QEMU's -serial pty), "
                     "unix:PATH or tcp:HOST:PORT for a socket (QEMU's -serial unix:PATH,server), or loopback "
                     "(the float controller in this process)")
    hil.add_argument("--mode", choices=_core.HIL_MODES, default="lockstep",
                     help="lockstep: the plant waits for every answer (deterministic); wall_clock: paced to the "
                     "wall clock, late answers counted and the last command held")
    hil.add_argument("--baud", type=int, default=1_000_000, help="a serial port's rate in bit/s (default 1000000)")
    hil.add_argument("--timeout", type=float, metavar="S",
                     help="silence after which the safe state holds (default 2 s lockstep, 0.1 s wall_clock)")
    hil.add_argument("--retry", type=float, default=0.02, metavar="S",
                     help="lockstep: send an unanswered frame again after S seconds (default 0.02)")
    hil.add_argument("--handshake", type=float, default=5.0, metavar="S",
                     help="how long the board may take to answer the hello (default 5 s)")
    hil.add_argument("--priority", type=int, default=0, help="wall_clock: SCHED_FIFO priority 1..99 (0: not asked)")
    hil.add_argument("--lock-memory", action="store_true", help="wall_clock: mlockall, where permitted")
    hil.add_argument("--cpu", type=int, help="wall_clock: pin the run to this CPU")
    hil.add_argument("--out", default="results", type=_path_type("--out", output_folder),
                     help="output folder (default: results)")
    hil.add_argument("--decimation", type=int, default=10, help="record every N-th tick (default 10)")
    hil.add_argument("--force", action="store_true",
                     help="overwrite results of a different scenario with the same name in --out")
    hil.set_defaults(func=cmd_hil)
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
        with _ctrl_c_kept():
            return args.func(args)
    except KeyboardInterrupt:
        print("mobarm: interrupted", file=sys.stderr)
        return 130
    except (ValueError, OSError) as e:  # ParameterError, UnreachableError, ScenarioError are ValueErrors
        print(f"mobarm: error: {e}", file=sys.stderr)
        return 2

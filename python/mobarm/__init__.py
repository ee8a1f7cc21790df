# SPDX-License-Identifier: BSD-3-Clause
"""mobarm: real-time simulation core for a differential-drive base carrying a 4-DOF servo arm.

The C++ core (header-only, fixed 0.1 ms step) with numpy in and out. SI units throughout.
"""
from . import _core
from ._core import (
    ArmKinematics,
    ArmPath,
    BatchedRobot,
    BatchedRobotPlant,
    Cancelled,
    DelayLine,
    DiffDrive,
    Encoder,
    JerkLimitedProfile,
    MobileManipulator,
    Mode,
    ParameterError,
    PiController,
    RobotPlant,
    RunResult,
    ScenarioError,
    Signals,
    UnreachableError,
    __version__,
    c2d,
    delay_samples,
    jaw_width,
    modulus_optimum,
    pade,
    plant_input_fields,
    plant_output_fields,
    propagate,
    scenario_fields,
    scenario_names,
    signal_fields,
    simc_first_order_dead_time,
    summary_fields,
    tf2ss,
    verify,
)
from .batch import run_batch, run_group, run_one
from .sysid import Identification, LogError, identify, read_bag, read_log, simulate_log
from .result import Result, run, run_realtime
from .scenario import Scenario, ScenarioGroup, load_scenario
from .sweeps import SweepError, load_sweep, open_sweep, sweep

# The core's constants, with the documentation the reference shows (values from C++).
#: The named arm parameter sets (docs/model.md section 8); ``ArmKinematics(name)`` takes one.
ARM_PARAMETER_SETS = _core.ARM_PARAMETER_SETS
#: Default ceiling of a recording's memory [bytes] (``run(..., max_record_bytes=)`` raises it).
DEFAULT_MAX_RECORD_BYTES = _core.DEFAULT_MAX_RECORD_BYTES
#: Fault bit: a step input was NaN or inf; the last valid one was held.
FAULT_NON_FINITE_INPUT = _core.FAULT_NON_FINITE_INPUT
#: Fault bit: the four-bar could not be assembled at the measured angles (no tool point).
FAULT_TOOL_POINT_UNAVAILABLE = _core.FAULT_TOOL_POINT_UNAVAILABLE
#: Fault bit: a state left the finite range; the outputs are frozen.
FAULT_NON_FINITE_STATE = _core.FAULT_NON_FINITE_STATE
#: Fault bit: the reference integrator failed (verification plants); the outputs are frozen.
FAULT_INTEGRATOR_FAILED = _core.FAULT_INTEGRATOR_FAILED
#: Robots stepped together by the batched engine (``run_batch(..., engine="batched")``, a sweep's
#: ``engine = "batched"``, vector environments, ``BatchedRobot``): C++ ``robot::kBatchRobots``.
BATCH_ROBOTS = _core.BATCH_ROBOTS
#: The engines of run_batch, sweeps and vector environments: "exact" (one loop per robot, the
#: single robot's results bit for bit) and "batched" (16 at a time in vector lanes).
ENGINES = _core.ENGINES
#: Fault bit: a task-level tool point was outside the workspace; the last reachable one is held.
FAULT_COMMAND_UNREACHABLE = _core.FAULT_COMMAND_UNREACHABLE
#: The kinds of an ``arm_path`` row as (name, numbers after it, what they are): move, line, arc,
#: arc_centre, via, dwell, grip, grip_width (C++ ``control::kPathSegmentKinds``).
PATH_SEGMENT_KINDS = _core.PATH_SEGMENT_KINDS
#: Fault bit: a command of the level in force was NaN or inf; the field's last finite value is held.
FAULT_NON_FINITE_COMMAND = _core.FAULT_NON_FINITE_COMMAND
#: Fault bit: a controller over the link (mobarm.hil) fell silent; the safe state holds.
FAULT_CONTROLLER_SILENT = _core.FAULT_CONTROLLER_SILENT

__all__ = [
    "ARM_PARAMETER_SETS",
    "DEFAULT_MAX_RECORD_BYTES",
    "ENGINES",
    "FAULT_COMMAND_UNREACHABLE",
    "FAULT_CONTROLLER_SILENT",
    "FAULT_INTEGRATOR_FAILED",
    "FAULT_NON_FINITE_COMMAND",
    "FAULT_NON_FINITE_INPUT",
    "FAULT_NON_FINITE_STATE",
    "FAULT_TOOL_POINT_UNAVAILABLE",
    "BATCH_ROBOTS",
    "PATH_SEGMENT_KINDS",
    "ArmKinematics",
    "ArmPath",
    "Cancelled",
    "DelayLine",
    "DiffDrive",
    "Encoder",
    "Identification",
    "JerkLimitedProfile",
    "LogError",
    "MobileManipulator",
    "Mode",
    "ParameterError",
    "PiController",
    "Result",
    "RobotPlant",
    "BatchedRobot",
    "BatchedRobotPlant",
    "RunResult",
    "Scenario",
    "ScenarioError",
    "ScenarioGroup",
    "Signals",
    "SweepError",
    "UnreachableError",
    "__version__",
    "c2d",
    "delay_samples",
    "jaw_width",
    "identify",
    "load_scenario",
    "load_sweep",
    "modulus_optimum",
    "open_sweep",
    "pade",
    "plant_input_fields",
    "plant_output_fields",
    "propagate",
    "read_bag",
    "run_realtime",
    "read_log",
    "run",
    "run_batch",
    "run_group",
    "run_one",
    "scenario_fields",
    "scenario_names",
    "signal_fields",
    "simulate_log",
    "sweep",
    "simc_first_order_dead_time",
    "summary_fields",
    "tf2ss",
    "verify",
]

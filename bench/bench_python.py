# SPDX-License-Identifier: BSD-3-Clause
"""Python-side benchmarks: run() and step() against the same work in C++, workload W against scipy,
python-control and Drake, and the batch speed-up; then the studies' (bench_python_studies.py).
Ratios are measured in this one process."""
from __future__ import annotations

import os
import statistics
from concurrent.futures import ThreadPoolExecutor

import numpy as np

import mobarm
from mobarm import _core

from bench_python_log import DT, STEPS, log, timed
from bench_python_studies import (batched_plants, fmus, identification, realtime, streamed_logs, sweeps, tuning,
                                  vector_envs)


def workload_inputs(steps: int) -> tuple[np.ndarray, np.ndarray]:
    return np.tile([1.0, 0.8], (steps, 1)), np.full((steps, 4), 1000.0)


def w_scipy(steps: int) -> dict[str, np.ndarray]:
    """W with scipy.signal: cont2discrete + dlsim per plant, the pose by the exact arc in numpy."""
    import scipy.signal as sig

    wheel = sig.cont2discrete(sig.tf2ss([41.83], [1, 8.699, 12.91]), DT, method="zoh")
    servo = sig.cont2discrete(sig.tf2ss([0.001], [0.0271, 1]), DT, method="zoh")
    speeds = []
    for u in (1.0, 0.8):
        y = sig.dlsim(wheel, np.full(steps + 1, u), np.arange(steps + 1) * DT)[1][:, 0]
        speeds.append(y[1:])
    lag = sig.dlsim(servo, np.full(steps + 1, 1000.0), np.arange(steps + 1) * DT)[1][:, 0]
    angle = np.concatenate([np.zeros(128), lag])[1: steps + 1]
    # Exact wheel-angle increments: ZOH of the wheel augmented with its integral.
    a, b, c, _ = sig.tf2ss([41.83], [1, 8.699, 12.91])
    aug_a = np.block([[a, np.zeros((2, 1))], [c, np.zeros((1, 1))]])
    aug = sig.cont2discrete((aug_a, np.vstack([b, [[0.0]]]), np.eye(3), np.zeros((3, 1))), DT, method="zoh")
    increments = []
    for u in (1.0, 0.8):
        x = sig.dlsim(aug, np.full(steps + 1, u), np.arange(steps + 1) * DT)[2]
        increments.append(np.diff(x[:, 2]))
    v = 0.0095 * (increments[0] + increments[1]) / (2 * DT)
    omega = 0.0095 * (increments[0] - increments[1]) / (2 * 0.24 * DT)
    theta0 = np.concatenate([[0.0], np.cumsum(omega * DT)[:-1]])
    half = omega * DT / 2
    chord = v * DT * np.sinc(half / np.pi)
    x = np.cumsum(chord * np.cos(theta0 + half))
    y = np.cumsum(chord * np.sin(theta0 + half))
    return {"wheel": np.column_stack(speeds), "servo": angle, "x": x, "y": y, "heading": np.cumsum(omega * DT)}


def w_control(steps: int) -> np.ndarray:
    """W's plants with python-control: c2d + forced_response per plant (the pose as in w_scipy)."""
    import control

    wheel = control.c2d(control.tf([41.83], [1, 8.699, 12.91]), DT, method="zoh")
    servo = control.c2d(control.tf([0.001], [0.0271, 1]), DT, method="zoh")
    t = np.arange(steps + 1) * DT
    outs = [control.forced_response(wheel, t, np.full(steps + 1, u)).outputs for u in (1.0, 0.8)]
    outs += [control.forced_response(servo, t, np.full(steps + 1, 1000.0)).outputs for _ in range(4)]
    return np.column_stack(outs)


def w_drake(steps: int) -> tuple[np.ndarray, np.ndarray]:
    """W's plants in Drake: one discrete LinearSystem (the six ZOH plants, block-diagonal, at DT),
    its servo outputs through a DiscreteTimeDelay of 128 steps, both logged every step by Drake's
    Simulator.  Returns (wheel speeds, delayed servo angles) at t_0 .. t_steps."""
    import scipy.linalg
    import scipy.signal as sig
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import (ConstantVectorSource, Demultiplexer, DiscreteTimeDelay, LinearSystem,
                                            LogVectorOutput)

    wheel = sig.cont2discrete(sig.tf2ss([41.83], [1, 8.699, 12.91]), DT, method="zoh")
    servo = sig.cont2discrete(sig.tf2ss([0.001], [0.0271, 1]), DT, method="zoh")
    blocks = [wheel, wheel] + [servo] * 4
    a, b, c, d = (scipy.linalg.block_diag(*[m[k] for m in blocks]) for k in range(4))
    builder = DiagramBuilder()
    source = builder.AddSystem(ConstantVectorSource([1.0, 0.8, 1000.0, 1000.0, 1000.0, 1000.0]))
    plants = builder.AddSystem(LinearSystem(a, b, c, d, time_period=DT))
    split = builder.AddSystem(Demultiplexer([2, 4]))
    delay = builder.AddSystem(DiscreteTimeDelay(update_sec=DT, delay_time_steps=128, vector_size=4))
    builder.Connect(source.get_output_port(), plants.get_input_port())
    builder.Connect(plants.get_output_port(), split.get_input_port())
    builder.Connect(split.get_output_port(1), delay.get_input_port())
    wheels = LogVectorOutput(split.get_output_port(0), builder, publish_period=DT)
    servos = LogVectorOutput(delay.get_output_port(), builder, publish_period=DT)
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(steps * DT)
    context = simulator.get_context()
    return wheels.FindLog(context).data().T, servos.FindLog(context).data().T


def main() -> None:
    # run(): the paper scenario through Python against the same run timed inside C++.
    core = [_core._time_core_run("paper") for _ in range(5)]
    py = timed(lambda: mobarm.run("paper", decimation=100), 5)
    log("paper scenario: C++ robot.run() (s)", core, "s")
    log("paper scenario: Python mobarm.run(decimation=100) (s)", py, "s",
        statistics.median(py) / statistics.median(core), "C++ run")

    # W through RobotPlant: Python simulate() against the same loop in C++.
    u, c = workload_inputs(STEPS)
    cpp_w = [_core._time_plant_run("paper", STEPS) for _ in range(5)]

    def simulate():
        plant = mobarm.RobotPlant()
        plant.reset([0, 0, 0], [0, 0, 0, 0])
        return plant.simulate(u, c)

    py_w = timed(simulate, 5)
    log("W: C++ RobotPlant loop (ns/step)", [t / STEPS * 1e9 for t in cpp_w], "ns")
    log("W: Python RobotPlant.simulate (ns/step)", [t / STEPS * 1e9 for t in py_w], "ns",
        statistics.median(py_w) / statistics.median(cpp_w), "C++ loop")
    ours = simulate()

    # step() from a Python loop against a bare pybind11 call.
    n = 200_000
    robot = mobarm.MobileManipulator("paper")
    step = robot.step
    noop = _core._noop

    def steps():
        for _ in range(n):
            step()

    def noops():
        for _ in range(n):
            noop()

    plant = mobarm.RobotPlant()
    plant.reset([0, 0, 0], [1.5, 1.5, 1.5, 1.5])
    volts = np.array([1.0, 0.8])
    commands = np.full(4, 1500.0)
    plant_step = plant.step

    def plant_steps():
        for _ in range(n):
            plant_step(volts, commands)

    t_step = [t / n * 1e9 for t in timed(steps, 5)]
    t_noop = [t / n * 1e9 for t in timed(noops, 5)]
    t_plant = [t / n * 1e9 for t in timed(plant_steps, 5)]
    log("bare pybind11 call from a Python loop (ns)", t_noop, "ns")
    log("MobileManipulator.step() from a Python loop (ns)", t_step, "ns",
        statistics.median(t_step) / statistics.median(t_noop), "bare call")
    log("RobotPlant.step(voltages, commands) from a Python loop (ns)", t_plant, "ns",
        statistics.median(t_plant) / statistics.median(t_noop), "bare call")

    # The per-step fast path (issue target: a step from a Python loop costs at most the C++ step
    # plus 1.3 bare calls). The C++ step is timed in this process; the stepper is set as a
    # controller sets it: six numbers per call for the plant, the command view for the robot.
    fast_plant = plant.stepper()
    fast_robot = mobarm.MobileManipulator("paper").stepper()

    def plant_fast():
        for _ in range(n):
            fast_plant(1.0, 0.8, 1500.0, 1500.0, 1500.0, 1500.0)

    def robot_fast():
        for _ in range(n):
            fast_robot()

    cpp_plant_step = [t / STEPS * 1e9 for t in (_core._time_plant_run("paper", STEPS) for _ in range(5))]
    cpp_robot_step = [t / STEPS * 1e9 for t in (_core._time_core_run("paper") for _ in range(5))]
    t_noop2 = [t / n * 1e9 for t in timed(noops, 5)]
    t_plant_fast = [t / n * 1e9 for t in timed(plant_fast, 5)]
    t_robot_fast = [t / n * 1e9 for t in timed(robot_fast, 5)]
    bare = statistics.median(t_noop2)
    log("C++ RobotPlant step (ns)", cpp_plant_step, "ns")
    log("RobotPlant.stepper()(6 numbers) from a Python loop (ns)", t_plant_fast, "ns",
        (statistics.median(t_plant_fast) - statistics.median(cpp_plant_step)) / bare, "bare calls above the C++ step")
    log("C++ MobileManipulator step (ns)", cpp_robot_step, "ns")
    log("MobileManipulator.stepper()() from a Python loop (ns)", t_robot_fast, "ns",
        (statistics.median(t_robot_fast) - statistics.median(cpp_robot_step)) / bare, "bare calls above the C++ step")

    batched_plants()
    vector_envs()
    identification()
    fmus()
    sweeps()
    streamed_logs()
    tuning()
    realtime()

    # W with the peers, checked against mobarm's outputs first.
    ref = w_scipy(STEPS)
    err = max(np.max(np.abs(ref["wheel"] - ours["wheel_speeds"])) / np.max(np.abs(ref["wheel"])),
              np.max(np.abs(ref["servo"] - ours["joint_angles"][:, 0])) / np.max(np.abs(ref["servo"])),
              np.max(np.abs(ref["x"] - ours["pose"][:, 0])) / np.max(np.abs(ref["x"])),
              np.max(np.abs(ref["heading"] - ours["pose"][:, 3])) / np.max(np.abs(ref["heading"])))
    print(f"W: scipy and mobarm outputs agree to {err:.2e} (relative)")
    assert err < 1e-9, "scipy's W is not the same work"
    t_scipy = timed(lambda: w_scipy(STEPS), 3)
    log("W: scipy.signal cont2discrete + dlsim (ns/step)", [t / STEPS * 1e9 for t in t_scipy], "ns",
        statistics.median(t_scipy) / statistics.median(py_w), "mobarm (Python simulate)")
    ctrl = w_control(STEPS)
    # forced_response gives y at t_k, mobarm the output after step k (y at t_k+1); the servo adds
    # the 128-sample delay that python-control's lag does not have.
    err_c = max(np.max(np.abs(ctrl[1:, 0] - ours["wheel_speeds"][:, 0])) / np.max(np.abs(ctrl[:, 0])),
                np.max(np.abs(ctrl[: STEPS - 127, 2] - ours["joint_angles"][127:, 0])) / np.max(np.abs(ctrl[:, 2])))
    print(f"W: python-control and mobarm plant outputs agree to {err_c:.2e} (relative)")
    assert err_c < 1e-9, "python-control's W is not the same work"
    t_control = timed(lambda: w_control(STEPS), 3)
    log("W: python-control c2d + forced_response (ns/step)", [t / STEPS * 1e9 for t in t_control], "ns",
        statistics.median(t_control) / statistics.median(py_w), "mobarm (Python simulate)")
    # Drake is installed by make bench (not a test dependency); run by hand without it, say so.
    try:
        import pydrake  # noqa: F401
    except ImportError:
        print("W with Drake: not run, pydrake is not installed (make bench installs it: pip install drake)")
    else:
        wheels, servos = w_drake(STEPS)
        # Logged at t_k like forced_response: mobarm's wheel speed after step k is Drake's at
        # t_k+1; Drake's delay output is read before its update, one step later again (t_k+2).
        err_d = max(np.max(np.abs(wheels[1:, 0] - ours["wheel_speeds"][:, 0])) / np.max(np.abs(wheels[:, 0])),
                    np.max(np.abs(wheels[1:, 1] - ours["wheel_speeds"][:, 1])) / np.max(np.abs(wheels[:, 1])),
                    np.max(np.abs(servos[2:, 0] - ours["joint_angles"][:-1, 0])) / np.max(np.abs(servos[:, 0])))
        print(f"W: Drake and mobarm plant outputs agree to {err_d:.2e} (relative)")
        assert err_d < 1e-9, "Drake's W is not the same work"
        t_drake = timed(lambda: w_drake(STEPS), 3)
        log("W: Drake LinearSystem + DiscreteTimeDelay in Simulator (ns/step)", [t / STEPS * 1e9 for t in t_drake],
            "ns", statistics.median(t_drake) / statistics.median(py_w), "mobarm (Python simulate)")

    # Batch: eight 60 s runs (about 70 ms of work each, so that handing out a task costs nothing
    # next to it), serial against run_batch on every core, interleaved so both see the same load.
    scenarios = [mobarm.load_scenario("paper", duration_s=60.0, base__v_max=0.3 + 0.02 * i) for i in range(8)]
    serial, parallel = [], []
    with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        for _ in range(5):
            serial += timed(lambda: [mobarm.run_one(s, decimation=100) for s in scenarios], 1)
            parallel += timed(lambda: mobarm.run_batch(scenarios, decimation=100, executor=pool), 1)
    log("batch of 8 runs, serial (s)", serial, "s")
    log(f"batch of 8 runs, run_batch on {os.cpu_count()} cores (s)", parallel, "s",
        statistics.median(serial) / statistics.median(parallel), "speed-up over serial")


if __name__ == "__main__":
    main()

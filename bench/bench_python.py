# SPDX-License-Identifier: BSD-3-Clause
"""Python-side benchmarks: run() and step() against the same work in C++, workload W against scipy,
python-control and Drake, and the batch speed-up.  Ratios are measured in this one process."""
from __future__ import annotations

import json
import os
import statistics
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

import mobarm
from mobarm import _core

STEPS = 1_200_000
DT = 1e-4
# ctest sets MOBARM_BENCH_JSON to the build tree; run by hand, the results go there too, not to the
# repository's top level.
LOG = os.environ.get("MOBARM_BENCH_JSON",
                     os.path.join(os.path.dirname(__file__), "..", "build", "bench_results.jsonl"))


def log(name: str, values: list[float], unit: str, ratio: float | None = None, ratio_to: str = "") -> None:
    v = sorted(values)
    row = {"bench": "python", "name": name, "unit": unit, "median": statistics.median(v),
           "p99": v[min(len(v) - 1, int(0.99 * len(v)))], "max": v[-1], "min": v[0], "samples": len(v),
           "ratio": -1 if ratio is None else ratio, "ratio_to": ratio_to}
    os.makedirs(os.path.dirname(os.path.abspath(LOG)), exist_ok=True)
    with open(LOG, "a") as f:
        f.write(json.dumps(row) + "\n")
    extra = f"   ratio {ratio:.3f} x {ratio_to}" if ratio is not None else ""
    print(f"{name:58} median {row['median']:12.2f}  max {row['max']:12.2f} {unit}{extra}")


def timed(f, repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        out.append(time.perf_counter() - t)
    return out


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


def identification() -> None:
    """mobarm identify on the 10 s, 1000-row, 20-slot log of `mobarm log` (the acceptance asks for
    under 2 s), against an independent fit of the same log: scipy.signal.dlsim of the ZOH
    discretisation inside scipy.optimize.curve_fit."""
    import tempfile

    import scipy.optimize
    import scipy.signal

    from mobarm.sysid import identify, read_log, simulate_log

    with tempfile.TemporaryDirectory() as tmp:
        path = simulate_log(os.path.join(tmp, "wheel.csv"), "wheel", noise=0.01, seed=3)
        ours = timed(lambda: identify(path, "wheel"), 5)
        log_ = read_log(path, edges_per_revolution=40)
    dt = log_.sample_period_s

    def model(_, b0, a1, a0):
        ad, bd, cd, dd, _ = scipy.signal.cont2discrete(scipy.signal.tf2ss([b0], [1.0, a1, a0, 0.0]), dt, method="zoh")
        return scipy.signal.dlsim((ad, bd, cd, dd, dt), log_.input)[1].ravel()

    theirs = timed(lambda: scipy.optimize.curve_fit(model, log_.time_s, log_.output, p0=[54.4, 11.3, 16.8],
                                                    maxfev=4000), 3)
    log("identify wheel, 10 s log at 10 ms (s)", ours, "s")
    log("  same fit by scipy dlsim + curve_fit (s)", theirs, "s", statistics.median(theirs) / statistics.median(ours),
        "mobarm.identify")


def batched_plants() -> None:
    """256 robots with their own wheel gains for 2 s: BatchedRobotPlant.simulate against 256
    RobotPlant.simulate calls (the same outputs, checked), then on two threads against one. The
    inputs are contiguous arrays (a broadcast view would be copied by every call) and every variant
    runs once before the timed rounds: the first 490 MB record of a process is mostly page faults."""
    n, steps = 256, 20_000
    scenarios = [mobarm.load_scenario("paper", wheel__b0=b0) for b0 in np.linspace(38.0, 46.0, n)]
    volts = np.ascontiguousarray(np.broadcast_to([6.0, 5.0], (steps, n, 2)))
    commands = np.ascontiguousarray(np.broadcast_to(np.full(4, 1500.0), (steps, n, 4)))
    batch = mobarm.BatchedRobotPlant(scenarios)
    plants = [mobarm.RobotPlant(s) for s in scenarios]
    volts_one, commands_one = np.ascontiguousarray(volts[:, 0]), np.ascontiguousarray(commands[:, 0])

    def one_by_one():
        out = []
        for p in plants:
            p.reset([0, 0, 0], [1.5] * 4)
            out.append(p.simulate(volts_one, commands_one))
        return out

    def batched(threads: int):
        batch.reset([0, 0, 0], [1.5] * 4)
        return batch.simulate(volts, commands, threads=threads)

    ref, out = one_by_one(), batched(1)
    err = max(float(np.max(np.abs(out["pose"][:, i] - ref[i]["pose"]))) for i in range(n))
    print(f"batched plant: {n} robots agree with RobotPlant.simulate to {err:.2e}")
    assert err < 1e-12, "the batch is not the same work"
    del ref, out
    batched(2)
    t_plants, t_one, t_two = [], [], []
    for _ in range(5):  # interleaved
        t_plants += timed(one_by_one, 1)
        t_one += timed(lambda: batched(1), 1)
        t_two += timed(lambda: batched(2), 1)
    per = n * steps / 1e9
    log(f"{n} RobotPlant.simulate calls (ns per robot-step)", [t / per for t in t_plants], "ns")
    log(f"BatchedRobotPlant.simulate, {batch.instruction_level}, 1 thread (ns per robot-step)",
        [t / per for t in t_one], "ns", statistics.median(t_plants) / statistics.median(t_one), "RobotPlant.simulate")
    log("BatchedRobotPlant.simulate, 2 threads (ns per robot-step)", [t / per for t in t_two], "ns",
        statistics.median(t_one) / statistics.median(t_two), "one thread")


def vector_envs() -> None:
    """N = 64 robots on the reach task at a 20 ms control period: the native vector environment
    against Gymnasium's SyncVectorEnv over the single environment, one thread against two, and the
    wrapper against stepping the C++ batch directly."""
    import gymnasium as gym

    import mobarm.gym

    envs, steps = 64, 50
    actions = np.random.default_rng(0).uniform(-1, 1, (envs, 6))
    # At one tick per action the Python side is all there is to measure: the native batch's gain
    # over SyncVectorEnv is the wrapper cost it saves.  At 20 ms (200 ticks) the simulation work
    # itself (about 200 x the C++ step per env step) bounds the ratio.
    for period, label in ((1e-4, "0.1 ms"),):
        fast = mobarm.gym.MobarmVectorEnv(num_envs=envs, task="reach", control_period_s=period, threads=1)
        fast_sync = gym.make_vec("mobarm/Reach-v0", num_envs=envs, vectorization_mode="sync",
                                 control_period_s=period)

        def roll(env, n=200) -> None:
            env.reset(seed=0)
            for _ in range(n):
                env.step(actions)

        tn = [envs * 200 / t for t in timed(lambda: roll(fast), 5)]
        tsy = [envs * 200 / t for t in timed(lambda: roll(fast_sync), 3)]
        log(f"vector env N=64, {label}: SyncVectorEnv (env steps/s)", tsy, "1/s")
        log(f"vector env N=64, {label}: native, 1 thread (env steps/s)", tn, "1/s",
            statistics.median(tn) / statistics.median(tsy), "SyncVectorEnv")

    def rollout(env) -> None:
        env.reset(seed=0)
        for _ in range(steps):
            env.step(actions)

    native = {t: mobarm.gym.MobarmVectorEnv(num_envs=envs, task="reach", threads=t) for t in (1, 2)}
    sync = gym.make_vec("mobarm/Reach-v0", num_envs=envs, vectorization_mode="sync")
    core = native[2].unwrapped._core

    def direct() -> None:
        for i in range(envs):
            core.seed(i, i)
            core.reset(i)
        for _ in range(steps):
            core.step(actions, 2)

    per_step = envs * steps
    t1 = [per_step / t for t in timed(lambda: rollout(native[1]), 5)]
    t2 = [per_step / t for t in timed(lambda: rollout(native[2]), 5)]
    ts = [per_step / t for t in timed(lambda: rollout(sync), 3)]
    td = [per_step / t for t in timed(direct, 5)]
    m = statistics.median
    log("vector env N=64, 20 ms: SyncVectorEnv (env steps/s)", ts, "1/s")
    log("vector env N=64, 20 ms: native, 1 thread (env steps/s)", t1, "1/s", m(t1) / m(ts), "SyncVectorEnv")
    log("vector env N=64, 20 ms: native, 2 threads (env steps/s)", t2, "1/s", m(t2) / m(t1), "one thread")
    log("vector env N=64, 20 ms: C++ batch stepped directly (env steps/s)", td, "1/s", m(td) / m(t2),
        "the native vector env (wrapper overhead)")

    # The batched engine against the exact one, one thread each, the same actions: goto reads no
    # tool point, so its ticks are the batch's; reach adds each robot's forward kinematics per tick.
    for task in ("goto", "reach"):
        exact = mobarm.gym.MobarmVectorEnv(num_envs=envs, task=task, threads=1)
        batched = mobarm.gym.MobarmVectorEnv(num_envs=envs, task=task, threads=1, engine="batched")
        te = [per_step / t for t in timed(lambda: rollout(exact), 5)]
        tb = [per_step / t for t in timed(lambda: rollout(batched), 5)]
        log(f"vector env N=64, 20 ms, {task}: exact engine, 1 thread (env steps/s)", te, "1/s")
        log(f"vector env N=64, 20 ms, {task}: batched engine, 1 thread (env steps/s)", tb, "1/s", m(tb) / m(te),
            "the exact engine")


def fmus() -> None:
    """The closed-loop FMU (FMI 3.0) through FMPy's co-simulation master, per communication step,
    against the native Python run of the same simulated time (mobarm.run, recording at the same
    points), at 10 ms over the paper scenario and at 0.1 ms over its first 12 s."""
    import fmpy

    path = os.path.join(os.path.dirname(__file__), "..", "build", "release", "fmu", "mobarm_closed_loop-fmi3.fmu")
    if not os.path.exists(path):
        print("FMU: skipped, build the target mobarm_fmus first")
        return
    for step, stop, label in ((1e-2, 120.0, "10 ms"), (1e-4, 12.0, "0.1 ms")):
        steps = round(stop / step)
        ours = timed(lambda: mobarm.run("paper", duration_s=stop, decimation=round(step / DT)), 3)
        theirs = timed(lambda: fmpy.simulate_fmu(path, stop_time=stop, step_size=step, output_interval=step), 3)
        log(f"closed loop, {label} steps: native mobarm.run (us/step)", [t / steps * 1e6 for t in ours], "us")
        log(f"closed loop, {label} steps: the FMU through FMPy (us/step)", [t / steps * 1e6 for t in theirs], "us",
            statistics.median(theirs) / statistics.median(ours), "the native run")


_SWEEP_CLIENT = """
import json, logging, resource, sys, tempfile
import distributed, mobarm
definition, workers = json.loads(sys.argv[1]), int(sys.argv[2])
definition["scenario"] = mobarm.load_scenario("paper", duration_s=definition.pop("duration_s"))
with tempfile.TemporaryDirectory() as folder:
    cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1, dashboard_address=":0",
                                       silence_logs=logging.ERROR)
    with distributed.Client(cluster) as client:
        report = mobarm.sweep(definition, folder + "/s.zarr", client=client, progress=False)
        held = mobarm.sweeps.layout(mobarm.load_sweep(definition)).chunk_bytes(report.runs)
        stored = sum(f.stat().st_size for f in __import__("pathlib").Path(folder).rglob("*") if f.is_file())
    cluster.close()
# VmHWM is this process's own peak; ru_maxrss also counts the forking parent's resident set, which
# Linux carries across execve (the benchmark process holding a gigabyte made it read 1.5 GB).
hwm = [line.split()[1] for line in open("/proc/self/status") if line.startswith("VmHWM:")]
peak = int(hwm[0]) * 1024 if hwm else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
print(json.dumps({"runs": report.computed, "wall_s": report.wall_s, "peak_bytes": peak, "stored_bytes": stored,
                  "result_bytes": held}))
"""

_PLAIN_RUNS = """
import sys, time, mobarm
s = mobarm.load_scenario("paper", duration_s=float(sys.argv[1]))
t = time.perf_counter()
for _ in range(int(sys.argv[2])):
    mobarm._core.MobileManipulator(s).run(decimation=int(sys.argv[3]))
print(time.perf_counter() - t)
"""


def sweeps() -> None:
    """mobarm.sweep on a LocalCluster, each client in a child process (its peak memory is the
    client's alone: workers are its children, the scheduler is in it).  Monte Carlo over the wheel
    plant's b0 on 30 s of the paper scenario, every signal at 10 ms (decimation 100) and the
    summaries; the work per run is fixed, so runs/s compare.  Beside it the same runs in one and
    in two plain processes: the parallel ceiling of this machine."""
    import subprocess
    import sys

    def run(runs: int, workers: int, engine: str = "exact") -> dict:
        d = {"duration_s": 30.0, "decimation": 100, "samples": runs, "seed": 1, "engine": engine,
             "axes": [{"field": "wheel.b0", "normal": {"mean": 41.83, "std": 2.0}}]}
        out = subprocess.run([sys.executable, "-c", _SWEEP_CLIENT, json.dumps(d), str(workers)], check=True,
                             capture_output=True, text=True).stdout
        return json.loads(out.strip().splitlines()[-1])

    def plain(processes: int, runs: int) -> float:
        children = [subprocess.Popen([sys.executable, "-c", _PLAIN_RUNS, "30.0", str(runs), "100"],
                                     stdout=subprocess.PIPE, text=True) for _ in range(processes)]
        return processes * runs / max(float(c.communicate()[0]) for c in children)

    # Interleaved, three times each, medians: the shared machine's speed drifts between minutes.
    r1, r2, b2, p1, p2 = [], [], [], [], []
    for _ in range(3):
        one, two, batched = run(320, 1), run(320, 2), run(320, 2, "batched")
        r1.append(one["runs"] / one["wall_s"])
        r2.append(two["runs"] / two["wall_s"])
        b2.append(batched["runs"] / batched["wall_s"])
        p1.append(plain(1, 160))
        p2.append(plain(2, 160))
    m = statistics.median
    log("sweep, 320 runs of 30 s, 1 worker (runs/s)", r1, "1/s")
    log("sweep, 320 runs of 30 s, 2 workers (runs/s)", r2, "1/s", m(r2) / m(r1), "one worker")
    log("sweep, 320 runs of 30 s, 2 workers, engine batched (runs/s)", b2, "1/s", m(b2) / m(r2),
        "the exact engine on 2 workers")
    log("  the same runs in 1 plain process (runs/s)", p1, "1/s")
    log("  the same runs in 2 plain processes (runs/s)", p2, "1/s", m(p2) / m(p1), "one process (the machine's ceiling)")
    big = run(2000, 2)
    log("sweep, 2000 runs of 30 s on 2 workers: client peak memory (MB)", [big["peak_bytes"] / 1e6], "MB",
        big["result_bytes"] / big["peak_bytes"], "the results' size in memory / client peak")
    log("  the results' size in memory, as numpy arrays (MB)", [big["result_bytes"] / 1e6], "MB")
    log("  the Zarr store on disk (MB)", [big["stored_bytes"] / 1e6], "MB")
    log("sweep, 2000 runs of 30 s on 2 workers (runs/s)", [big["runs"] / big["wall_s"]], "1/s")


_STREAM_CLIENT = """
import json, os, sys, tempfile, time
import mobarm
from mobarm import ros
ticks = int(sys.argv[1])
with tempfile.TemporaryDirectory() as folder:
    path = os.path.join(folder, "run.mcap")
    t = time.perf_counter()
    ros.stream_mcap(mobarm.load_scenario("paper", duration_s=ticks * 1e-4), path, decimation=1)
    wall = time.perf_counter() - t
    size = os.path.getsize(path)
hwm = [line.split()[1] for line in open("/proc/self/status") if line.startswith("VmHWM:")]
print(json.dumps({"wall_s": wall, "peak_bytes": int(hwm[0]) * 1024, "file_bytes": size}))
"""


def streamed_logs() -> None:
    """A 10^7-tick run (1,000 s of the paper scenario at 0.1 ms) written as MCAP at every tick by
    ros.stream_mcap, in a child process: its peak resident memory (bar: below 300 MB) against
    what the run's records alone would take held in memory, and its rate."""
    import subprocess
    import sys

    ticks = 10**7
    out = subprocess.run([sys.executable, "-c", _STREAM_CLIENT, str(ticks)], check=True, capture_output=True,
                         text=True).stdout
    r = json.loads(out.strip().splitlines()[-1])
    held = ticks * sum(int(np.prod(getattr(mobarm.run("paper", duration_s=1e-3), name).shape[1:]) or 1) * 8
                       for name in mobarm.Result.SIGNALS)
    log("MCAP of a 10^7-tick run at every tick, streamed: peak memory (MB)", [r["peak_bytes"] / 1e6], "MB",
        r["peak_bytes"] / held, "the run's records held in memory as float64")
    log("  the MCAP file (MB)", [r["file_bytes"] / 1e6], "MB")
    log("  streamed (ticks/s)", [ticks / r["wall_s"]], "1/s")


def tuning() -> None:
    """mobarm tune's candidates: a population of 32 gain sets on the paper scenario (switch time,
    the full 120 s closed loop) through tune.evaluate on the batched engine, against the same
    candidates run one by one with mobarm.run on the exact engine."""
    from mobarm import tune

    base = mobarm.load_scenario("paper")
    rng = np.random.default_rng(0)
    gains = {k: tune._in_force(base, k) for k in tune.PARAMETERS}
    candidates = [tune._with(base, {k: v * float(np.exp(rng.uniform(-0.3, 0.3))) for k, v in gains.items()})
                  for _ in range(32)]
    threads = os.cpu_count() or 1
    batched = timed(lambda: tune.evaluate(candidates, ["switch_time_s"], threads=threads), 3)
    exact = timed(lambda: [mobarm.run(c, decimation=1_200_000) for c in candidates], 3)
    check = tune.evaluate(candidates[:4], ["switch_time_s"])["switch_time_s"]
    assert all(abs(a - mobarm.run(c, decimation=1_200_000).summary["switch_time_s"]) < 1e-9
               for a, c in zip(check, candidates[:4]))
    m = statistics.median
    log(f"tune: 32 candidates on the paper scenario, batched engine, {threads} threads (candidates/s)",
        [32 / t for t in batched], "1/s", m(exact) / m(batched), "one by one on the exact engine")
    log("tune: the same candidates one by one, mobarm.run (candidates/s)", [32 / t for t in exact], "1/s")


def realtime() -> None:
    """mobarm.run_realtime: 3 s of the paper scenario paced at every tick (10 kHz), as the process
    runs and with SCHED_FIFO, locked memory and CPU 1 where granted; lateness in microseconds."""
    for label, kwargs in (("as the process runs", {}),
                          ("SCHED_FIFO 50, mlockall, CPU 1", {"priority": 50, "lock_memory": True,
                                                              "cpu": min(1, (os.cpu_count() or 1) - 1)})):
        s = mobarm.run_realtime("paper", duration_s=3.0, decimation=1000, **kwargs).realtime
        granted = "" if not s["refused"] else f" (refused: {s['refused']})"
        for key, name in (("lateness_p50_s", "p50"), ("lateness_p99_s", "p99"), ("lateness_p999_s", "p99.9"),
                          ("lateness_max_s", "max")):
            log(f"real time, 10 kHz, {label}: lateness {name} (us){granted}", [s[key] * 1e6], "us")
        log(f"  deadlines missed of {s['periods']}, real-time factor {s['real_time_factor']:.5f}", [s["misses"]], "1")


if __name__ == "__main__":
    main()

# SPDX-License-Identifier: BSD-3-Clause
"""The Python benchmarks of the studies built on the core: identification, batched plants, vector
environments, FMUs, sweeps, streamed logs, tuning and the real-time runner (bench_python.py runs
them after its own)."""
from __future__ import annotations

import json
import os
import statistics

import numpy as np

import mobarm

from bench_python_log import DT, log, timed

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

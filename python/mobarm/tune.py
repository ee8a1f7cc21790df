# SPDX-License-Identifier: BSD-3-Clause
"""Gain tuning: PI gains (and the base law's) chosen to minimise a stated objective over one or
more scenarios, subject to the loops' margins (mobarm.analysis) and a voltage limit, with whole
populations of candidates evaluated per call on the batched engines.

The optimiser is optuna's TPE sampler with the margins as constraints (``Trial.set_constraint``),
its study kept in SQLite: a study resumes where it stopped after Ctrl-C, a kill or a crash, and a
seed makes it reproducible.  optuna rather than ``scipy.optimize``: the objective is a simulation
(noisy in its switch time, flat where the supervisor's thresholds decide, refused where a loop is
too close to instability), which TPE handles without gradients, and its ask-and-tell interface
hands out a population at a time, which is what a batched engine wants.

Objective terms (each a mean over the scenarios, or over the Monte Carlo plants, see `robust`):

=====================  =====  =========================================================
``switch_time_s``      s      when the base is at rest and the arm starts (the scenario run)
``arm_time_s``         s      from the switch to the last arm target reached
``peak_voltage_v``     V      the larger wheel's peak voltage over the scenario run
``wheel_iae``          rad    integral of the absolute error of a 10 rad/s wheel-speed step, 3 s
``wheel_overshoot``    1      its overshoot, as a fraction of the step
``wheel_settling_s``   s      its 2 % settling time
``joint_iae``          rad s  integral of the absolute error of a 0.1 rad joint step, 0.3 s
``joint_overshoot``    1      its overshoot
``joint_settling_s``   s      its 2 % settling time
=====================  =====  =========================================================

A candidate whose sampled loops are unstable, or have a phase margin below
`min_phase_margin_deg` or a sensitivity peak above `max_sensitivity_peak`, or whose peak voltage exceeds `max_voltage_v`,
is infeasible; one that never switches to the arm scores +inf.  The scenario's own gains are the
first trial (the baseline the result is compared with).
"""
from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from ._checks import real, whole
from .scenario import scenario_toml

__all__ = ["TERMS", "PARAMETERS", "TuneError", "TuneResult", "tune", "evaluate", "monte_carlo_plants",
           "scenario_toml"]

#: Objective term -> (unit, what it measures); see the module's header.
TERMS: dict[str, tuple[str, str]] = {
    "switch_time_s": ("s", "when the base is at rest and the arm starts"),
    "arm_time_s": ("s", "from the switch to the last arm target reached"),
    "peak_voltage_v": ("V", "the larger wheel's peak voltage over the scenario run"),
    "wheel_iae": ("rad", "integral of the absolute error of a 10 rad/s wheel-speed step over 3 s"),
    "wheel_overshoot": ("1", "overshoot of that step, as a fraction of it"),
    "wheel_settling_s": ("s", "2 % settling time of that step"),
    "joint_iae": ("rad s", "integral of the absolute error of a 0.1 rad joint step over 0.3 s"),
    "joint_overshoot": ("1", "overshoot of that step"),
    "joint_settling_s": ("s", "2 % settling time of that step"),
}
_SCENARIO_TERMS = ("switch_time_s", "arm_time_s", "peak_voltage_v")
#: Tunable scenario key -> (lowest, highest) factor on the value in force (log-uniform).
PARAMETERS: dict[str, tuple[float, float]] = {
    "wheel_gains.kc": (0.5, 2.0), "wheel_gains.ti_s": (0.5, 2.0),
    "servo_gains.kc": (0.5, 1.5), "servo_gains.ti_s": (0.5, 2.0),
    "base.k_rho": (0.5, 2.0), "base.k_alpha": (0.5, 2.0),
}
# The step tests: (size, duration [s]).
_WHEEL_STEP, _JOINT_STEP = (10.0, 3.0), (0.1, 0.3)
_JOINT_HOME = 1.5
#: Plant parameters a Monte Carlo set draws, by default.
PLANT_KEYS = ("wheel.b0", "wheel.a1", "wheel.a0", "servo.gain", "servo.time_constant_s")


class TuneError(ValueError):
    """A tuning request that cannot run: the message names the argument and the value."""


def _in_force(scenario: dict[str, Any], key: str) -> float:
    """The value of a tunable key the scenario runs with (a gain its rules derive, when none)."""
    from . import _core

    if key.startswith(("wheel_gains.", "servo_gains.")):
        loop = "wheel" if key.startswith("wheel") else "servo"
        kc, ti = _core.controller_gains(scenario)[loop]
        return kc if key.endswith(".kc") else ti
    if key in ("base.k_rho", "base.k_alpha") and scenario["base.law"] == "polar_pose":
        return scenario["base.polar_" + key.split(".")[1]]
    return float(scenario[key])


def _key_of(scenario: dict[str, Any], key: str) -> str:
    """The scenario key a tunable parameter sets (the polar law's gains under that law)."""
    if key in ("base.k_rho", "base.k_alpha") and scenario["base.law"] == "polar_pose":
        return "base.polar_" + key.split(".")[1]
    return key


def _with(scenario: dict[str, Any], params: dict[str, float]) -> dict[str, Any]:
    """The scenario with the candidate's values; both gains of a loop pinned, so that a rule
    never re-derives one from the plant."""
    out = dict(scenario)
    for loop in ("wheel_gains", "servo_gains"):
        if any(k.startswith(loop + ".") for k in params):
            for part in ("kc", "ti_s"):
                out[f"{loop}.{part}"] = _in_force(scenario, f"{loop}.{part}")
    for key, value in params.items():
        out[_key_of(scenario, key)] = value
    return out


def _step_metrics(t: np.ndarray, y: np.ndarray, size: float, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """IAE, overshoot fraction and 2 % settling time of responses y (T, n) to a step of `size`."""
    error = size - y
    iae = np.sum(np.abs(error), axis=0) * dt
    overshoot = np.maximum(np.max(y, axis=0) - size, 0.0) / size
    outside = np.abs(error) > 0.02 * abs(size)
    last = outside.shape[0] - 1 - np.argmax(outside[::-1], axis=0)
    settling = np.where(outside.any(axis=0), t[np.minimum(last + 1, t.size - 1)], 0.0)
    settling = np.where(outside[-1], np.inf, settling)
    return iae, overshoot, settling


def evaluate(scenarios: Sequence[dict[str, Any]], terms: Sequence[str], *, threads: int = 1,
             engine: str = "batched") -> dict[str, np.ndarray]:
    """Every term of `terms` for each scenario (one per candidate and plant), in one batched call
    per kind of test: term -> array of len(scenarios)."""
    from . import _core

    n = len(scenarios)
    out: dict[str, np.ndarray] = {}
    if any(t in _SCENARIO_TERMS for t in terms):
        runs = [dict(s) for s in scenarios]
        longest = max(s["duration_s"] for s in runs)
        results = _core.run_scenarios(runs, engine=engine, threads=threads,
                                      decimation=max(1, int(round(longest / runs[0]["dt"]))))
        switch = np.array([r.summary["switch_time_s"] for r in results], dtype=float)
        reached = np.array([max(r.summary["target_reached_s"], default=math.nan) for r in results], dtype=float)
        out["switch_time_s"] = np.where(np.isfinite(switch), switch, np.inf)
        out["arm_time_s"] = np.where(np.isfinite(reached) & np.isfinite(switch), reached - switch, np.inf)
        out["peak_voltage_v"] = np.array([max(r.summary["peak_voltage_v"]) for r in results], dtype=float)
    for loop, (size, duration) in (("wheel", _WHEEL_STEP), ("joint", _JOINT_STEP)):
        if not any(t.startswith(loop + "_") for t in terms):
            continue
        dt = scenarios[0]["dt"]
        ticks = int(round(duration / dt))
        iae, overshoot, settling = np.empty(n), np.empty(n), np.empty(n)
        # One batch per dead time (the batched engine's delay lines are shared by a batch).
        groups: dict[tuple[float, float], list[int]] = {}
        for i, s in enumerate(scenarios):
            groups.setdefault((s["wheel.delay_s"], s["servo.delay_s"]), []).append(i)
        for rows in groups.values():
            robot = _core.BatchedRobot([scenarios[i] for i in rows])
            robot.reset([0.0, 0.0, 0.0], [_JOINT_HOME] * 4)
            m = len(rows)
            wheel = np.zeros((ticks, m, 2))
            joints = np.full((ticks, m, 4), _JOINT_HOME)
            if loop == "wheel":
                wheel[:] = size
                y = robot.simulate(wheel, joints, threads=threads)["wheel_speeds"][:, :, 0]
                ref = size
            else:
                joints[:, :, 0] = _JOINT_HOME + size
                y = robot.simulate(wheel, joints, threads=threads)["joint_angles"][:, :, 0] - _JOINT_HOME
                ref = size
            t = (np.arange(ticks) + 1) * dt
            a, b, c = _step_metrics(t, y, ref, dt)
            iae[rows], overshoot[rows], settling[rows] = a, b, c
        out[f"{loop}_iae"], out[f"{loop}_overshoot"], out[f"{loop}_settling_s"] = iae, overshoot, settling
    return {t: out[t] for t in terms}


def monte_carlo_plants(scenario: dict[str, Any], count: int, tolerance: float, seed: int,
                       keys: Sequence[str] = PLANT_KEYS) -> list[dict[str, Any]]:
    """`count` plants drawn uniformly within +-`tolerance` (a fraction) of the scenario's
    parameters `keys`, seeded; the first is the scenario itself."""
    from . import _core

    rng = np.random.default_rng(seed)
    out = [dict(scenario)]
    for _ in range(count - 1):
        s = dict(scenario)
        for key in keys:
            s[key] = float(scenario[key] * (1 + tolerance * rng.uniform(-1.0, 1.0)))
        out.append(_core.validate_scenario(s) | {"name": scenario["name"]})
    return out


@dataclass
class TuneResult:
    """The tuned gains, the objective before and after, and the study they came from."""

    scenario: dict[str, Any]
    parameters: dict[str, float]
    baseline: dict[str, float]
    objective: float
    baseline_objective: float
    terms: dict[str, float]
    baseline_terms: dict[str, float]
    margins: dict[str, Any]
    trials: int
    infeasible: int
    wall_s: float
    robust: dict[str, float] = field(default_factory=dict)
    history: list[tuple[int, float, bool]] = field(default_factory=list)
    objective_terms: dict[str, float] = field(default_factory=dict)

    @property
    def tuned_scenario(self) -> dict[str, Any]:
        """The scenario with the tuned values."""
        return _with(self.scenario, self.parameters)

    def summary(self) -> str:
        """The result as text: the objective before and after, the gains, the terms, the margins."""
        lines = [f"tuned {len(self.parameters)} parameters of {self.scenario['name']!r} over {self.trials} trials "
                 f"({self.infeasible} infeasible), {self.wall_s:.1f} s",
                 f"  objective {self.objective:.6g} (baseline {self.baseline_objective:.6g}: "
                 f"{100 * (self.objective - self.baseline_objective) / abs(self.baseline_objective or 1):+.2f} %)"]
        for key, value in self.parameters.items():
            lines.append(f"  {key:22s} {value:12.6g}   (was {self.baseline[key]:.6g})")
        for term, value in self.terms.items():
            lines.append(f"  {term:22s} {value:12.6g} {TERMS[term][0]:5s} (was {self.baseline_terms[term]:.6g})"
                         + ("" if term in self.objective_terms else "  [reported, not in the objective]"))
        for name, m in self.margins.items():
            lines.append(f"  {name:9s} PM {m.phase_margin_deg:7.2f} deg, Ms {m.sensitivity_peak:5.3f}, "
                         f"GM {m.gain_margin_db:6.2f} dB, DM {1e3 * m.delay_margin_s:8.4g} ms")
        for key, value in self.robust.items():
            lines.append(f"  over the plants: {key} {value:.6g}")
        return "\n".join(lines)

    def to_toml(self, path: str | Path) -> Path:
        """The tuned scenario as a file `mobarm run` takes (whole or not at all)."""
        from ._files import write_text

        header = (f"# tuned by mobarm tune: objective {self.objective:.6g} (baseline {self.baseline_objective:.6g}), "
                  f"{self.trials} trials")
        return write_text(Path(path), scenario_toml(self.tuned_scenario, header))


def _check_parameters(scenario: dict[str, Any], parameters: Any) -> dict[str, tuple[float, float]]:
    if isinstance(parameters, (list, tuple)):
        parameters = {k: PARAMETERS.get(k, (0.5, 2.0)) for k in parameters}
    if not isinstance(parameters, dict) or not parameters:
        raise TuneError(f"parameters = {parameters!r}: expected a list of keys or a dict key -> (low, high) factors")
    out = {}
    for key, bounds in parameters.items():
        if key not in PARAMETERS:
            raise TuneError(f"parameters: {key!r} is not tunable (tunable: {', '.join(PARAMETERS)})")
        try:
            lo, hi = bounds
        except (TypeError, ValueError):
            raise TuneError(f"parameters[{key!r}] = {bounds!r}: expected (low, high) factors") from None
        lo = real(f"parameters[{key!r}] low", lo, positive=True, error=TuneError)
        hi = real(f"parameters[{key!r}] high", hi, positive=True, error=TuneError)
        if not lo < hi:
            raise TuneError(f"parameters[{key!r}] = {bounds!r}: low must be below high")
        if scenario["servo_reading"] != "outer_loop" and key.startswith("servo_gains."):
            raise TuneError(f"parameters: {key} has no loop to tune under servo_reading = "
                            f"{scenario['servo_reading']!r}")
        out[key] = (lo, hi)
    return out


def _check_objective(objective: Any) -> dict[str, float]:
    if isinstance(objective, str):
        objective = {objective: 1.0}
    if not isinstance(objective, dict) or not objective:
        raise TuneError(f"objective = {objective!r}: expected a term name or a dict term -> weight "
                        f"(terms: {', '.join(TERMS)})")
    out = {}
    for term, weight in objective.items():
        if term not in TERMS:
            raise TuneError(f"objective: unknown term {term!r} (terms: {', '.join(TERMS)})")
        out[term] = real(f"objective[{term!r}]", weight, positive=True, error=TuneError)
    return out


def tune(scenarios: Any = "paper", *, objective: Any = "switch_time_s", parameters: Any = None,
         trials: int = 64, population: int = 16, storage: str | Path | None = None, study_name: str | None = None,
         seed: int = 0, min_phase_margin_deg: float = 45.0, max_sensitivity_peak: float = 1.6,
         max_voltage_v: float | None = None, plants: int = 1, tolerance: float = 0.1, robust: str = "mean",
         threads: int = 1, engine: str = "batched", client: Any = None,
         progress: Callable[[str], None] | None = None) -> TuneResult:
    """Tunes `parameters` (tunable keys, or key -> (low, high) factors on the value in force;
    default every key of PARAMETERS that applies) of `scenarios` (one or more presets, files or
    dicts; the first is the one written out) to minimise `objective` (a term, or term -> weight,
    evaluated on `engine`: 'batched', or 'exact' for results that do not depend on the CPU's
    vector width,
    see TERMS) in `trials` trials asked `population` at a time.  `storage`, a SQLite file, keeps
    the study: called again with it, the study continues from its stored trials.  `plants` > 1
    draws that many plants within +-`tolerance` of each scenario (monte_carlo_plants, the seed's)
    and scores a candidate by their `robust` statistic ('mean', 'worst', 'p90').  The margins are
    those of the sampled loops (mobarm.analysis) of every scenario's nominal plant.  `client`, a
    dask.distributed Client, spreads each population's runs over its workers."""
    try:
        import optuna
    except ImportError as e:
        raise ImportError(f"tuning needs optuna (pip install optuna): {e}") from None
    from . import _core, analysis
    from .scenario import load_scenario

    start = _time.perf_counter()
    if isinstance(scenarios, (str, Path, dict)):
        scenarios = [scenarios]
    if not isinstance(scenarios, (list, tuple)) or not scenarios:
        raise TuneError(f"scenarios = {scenarios!r}: expected one or more presets, files or dicts")
    bases = [_core.validate_scenario(s) | {"name": s.get("name", "scenario")} if isinstance(s, dict)
             else load_scenario(s) for s in scenarios]
    weights = _check_objective(objective)
    if parameters is None:
        parameters = [k for k in PARAMETERS if bases[0]["servo_reading"] == "outer_loop" or not k.startswith("servo")]
    bounds = _check_parameters(bases[0], parameters)
    trials = whole("trials", trials, 1, 10**6, error=TuneError)
    population = whole("population", population, 1, 4096, error=TuneError)
    plants = whole("plants", plants, 1, 4096, error=TuneError)
    seed = whole("seed", seed, 0, 2**32 - 1, error=TuneError)
    threads = whole("threads", threads, 1, 1024, error=TuneError)
    min_pm = real("min_phase_margin_deg", min_phase_margin_deg, error=TuneError)
    max_ms = real("max_sensitivity_peak", max_sensitivity_peak, positive=True, error=TuneError)
    if max_voltage_v is not None:
        max_voltage_v = real("max_voltage_v", max_voltage_v, positive=True, error=TuneError)
    tolerance = real("tolerance", tolerance, positive=True, allow_zero=True, error=TuneError)
    if not tolerance < 1:
        raise TuneError(f"tolerance = {tolerance!r}: must be below 1 (a fraction of each plant parameter)")
    if engine not in ("batched", "exact"):
        raise TuneError(f"engine = {engine!r}: expected 'batched' or 'exact'")
    if robust not in ("mean", "worst", "p90"):
        raise TuneError(f"robust = {robust!r}: expected 'mean', 'worst' or 'p90'")
    if study_name is not None and (not isinstance(study_name, str) or not study_name):
        raise TuneError(f"study_name = {study_name!r}: expected a non-empty string")
    url = None
    if storage is not None:
        from ._files import output_file

        url = f"sqlite:///{output_file('storage', storage)}"
    terms = list(weights)
    # The peak voltage comes with any scenario run: constrained with max_voltage_v, reported always.
    if (max_voltage_v is not None or any(t in _SCENARIO_TERMS for t in terms)) and "peak_voltage_v" not in terms:
        terms.append("peak_voltage_v")
    group = [p for b in bases for p in monte_carlo_plants(b, plants, tolerance, seed)]
    per_candidate = len(group)
    baseline = {k: _in_force(bases[0], k) for k in bounds}

    def score(values: dict[str, np.ndarray], row: int) -> tuple[float, dict[str, float], dict[str, float]]:
        """A candidate's objective from its runs (rows row*per_candidate ...)."""
        part = slice(row * per_candidate, (row + 1) * per_candidate)
        mean_terms = {t: float(np.mean(values[t][part])) for t in terms}
        per_plant = sum(w * values[t][part] for t, w in weights.items())
        stats = {"mean": float(np.mean(per_plant)), "worst": float(np.max(per_plant)),
                 "p90": float(np.percentile(per_plant, 90))}
        return stats[robust], mean_terms, stats

    def margins_of(params: dict[str, float]) -> list[dict[str, Any]]:
        """Each scenario's sampled loops' margins with the candidate's values."""
        return [{name: analysis.margins(loop, "sampled") for name, loop in analysis.loops(_with(b, params)).items()}
                for b in bases]

    def run_population(candidates: list[dict[str, float]]) -> dict[str, np.ndarray]:
        runs = [_with(p, c) for c in candidates for p in group]
        if client is None:
            return evaluate(runs, terms, threads=threads, engine=engine)
        chunk = max(16, -(-len(runs) // max(1, len(client.scheduler_info().get("workers", {})) or 1)))
        futures = [client.submit(evaluate, runs[i:i + chunk], terms, engine=engine, pure=False)
                   for i in range(0, len(runs), chunk)]
        parts = client.gather(futures)
        return {t: np.concatenate([p[t] for p in parts]) for t in terms}

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    name = study_name or f"mobarm-{bases[0]['name']}-{'+'.join(sorted(weights))}"
    sampler = optuna.samplers.TPESampler(seed=seed, n_startup_trials=max(population, 8))
    study = optuna.create_study(study_name=name, storage=url, sampler=sampler, direction="minimize",
                                load_if_exists=True)
    # A stopped run leaves trials it had asked for but not told: failed, and asked again.
    for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        study.tell(t.number, state=optuna.trial.TrialState.FAIL)
    done = [t for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))]
    if not done:
        study.enqueue_trial({k: 1.0 for k in bounds}, user_attrs={"baseline": True})
    infeasible = sum(1 for t in done if t.user_attrs.get("infeasible"))
    while len(done) < trials:
        asked = [study.ask() for _ in range(min(population, trials - len(done)))]
        candidates = []
        for t in asked:
            factors = {k: t.suggest_float(k, lo, hi, log=True) for k, (lo, hi) in bounds.items()}
            candidates.append({k: baseline[k] * f for k, f in factors.items()})
        constraint = []
        for c in candidates:
            every = [x for m in margins_of(c) for x in m.values()]
            # An unstable closed loop is infeasible whatever its crossings say.
            unstable = 0.0 if all(x.stable for x in every) else 1e3
            constraint.append([max(min_pm - x.phase_margin_deg for x in every) + unstable,
                               max(x.sensitivity_peak - max_ms for x in every) + unstable])
        values = run_population(candidates)
        for row, (t, c) in enumerate(zip(asked, candidates)):
            value, mean_terms, stats = score(values, row)
            cons = list(constraint[row])
            if max_voltage_v is not None:
                part = slice(row * per_candidate, (row + 1) * per_candidate)
                cons.append(float(np.max(values["peak_voltage_v"][part])) - max_voltage_v)
            bad = any(x > 0 for x in cons) or not math.isfinite(value)
            infeasible += bad
            for key, c in zip(("phase_margin", "sensitivity_peak", "peak_voltage"), cons):
                t.set_constraint(key, float(c))
            t.set_user_attr("terms", mean_terms)
            t.set_user_attr("stats", stats)
            t.set_user_attr("infeasible", bool(bad))
            study.tell(t, value if math.isfinite(value) else math.inf)
        done = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
        if progress is not None:
            feasible = [x for x in done if not x.user_attrs.get("infeasible")]
            best = min((x.value for x in feasible), default=math.nan)
            progress(f"trials {len(done)} of {trials}: best feasible {best:.6g}, {infeasible} infeasible")
    feasible = [x for x in done if not x.user_attrs.get("infeasible")]
    first = min(done, key=lambda x: x.number)
    if not feasible:
        raise TuneError(f"no feasible candidate in {len(done)} trials: no gains within the bounds keep every loop's "
                        f"phase margin >= {min_pm:g} deg and Ms <= {max_ms:g}"
                        + (f" and the peak voltage <= {max_voltage_v:g} V" if max_voltage_v else "")
                        + " (widen parameters, relax the constraints, or add trials)")
    best = min(feasible, key=lambda x: (x.value, x.number))
    params = {k: baseline[k] * best.params[k] for k in bounds}
    history = [(x.number, float(x.value), bool(x.user_attrs.get("infeasible"))) for x in sorted(done, key=lambda x: x.number)]
    return TuneResult(bases[0], params, baseline, float(best.value), float(first.value), best.user_attrs["terms"],
                      first.user_attrs["terms"], margins_of(params)[0], len(done), infeasible,
                      _time.perf_counter() - start, best.user_attrs["stats"] if plants > 1 else {}, history, weights)

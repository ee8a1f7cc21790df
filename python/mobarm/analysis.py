# SPDX-License-Identifier: BSD-3-Clause
"""Loop analysis with the exact dead time: the robot's feedback loops, their margins and their
frequency responses, for any scenario (so for an identified robot).

Each loop is broken at the plant input; L is controller times plant:

==============  ==============================================================================
``wheel``       a wheel-speed PI (docs/model.md Q4) on b0 e^{-T s} / (s^2 + a1 s + a0), T = wheel.delay_s
``joint``       a joint PI (Q2, servo_reading "outer_loop") on K e^{-lambda s} / (1 + tau s)
``heading``     the base law linearised about straight driving toward a far goal: omega = k_alpha
                alpha through the closed wheel loops, alpha' = -omega: L = k_alpha T_wheel / s
``distance``    likewise v = k_rho rho, rho' = -v: L = k_rho T_wheel / s
==============  ==============================================================================

Each in three forms:

- ``continuous``: the rational part times e^{-sT}, the delay exact (python-control cannot: it
  only has Pade approximants);
- ``sampled``: what the core runs, the plant discretised with a zero-order hold at the scenario's
  step, the delay as whole samples z^{-d}, the PI as the core steps it (forward-Euler integral:
  Kc + Kc dt / Ti / (z - 1)), the base law's integrator as the pose update dt / (z - 1);
- ``pade``: the continuous loop with e^{-sT} replaced by its (n, n) Pade approximant, to show what
  the approximation costs.

Margins (:func:`margins`): gain margin (the smallest 1/abs(L) where L crosses the negative real
axis), phase margin (the smallest 180 deg + arg L where abs(L) = 1), the delay margin (phase margin
over crossover frequency: the extra dead time the loop takes before it goes unstable; in samples
for the sampled loop), the sensitivity peak Ms = max abs(1 / (1 + L)) and the closed-loop bandwidth
(where abs(L / (1 + L)) first falls below 1/sqrt 2), and whether the closed loop is stable at all
(the sampled loop's characteristic polynomial, inner loops included: margins of an unstable loop
mean nothing).  Crossovers are bracketed on a dense logarithmic
grid and refined by Brent's method on the transfer function itself; Ms is refined the same way.
Saturations (voltage limit, v_max, omega_max, servo ranges) and the encoder's speed estimate are
outside a linear analysis: a loop whose scenario has them says so in its notes.
"""
from __future__ import annotations

import cmath
import functools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ._checks import round_ticks

__all__ = ["Loop", "Margins", "LoopAnalysis", "loops", "margins", "analyse", "pade", "KINDS", "LOOPS"]

#: The three forms of each loop.
KINDS = ("continuous", "sampled", "pade")
#: The loops, in the order they are reported.
LOOPS = ("wheel", "joint", "heading", "distance")
# Points per decade of the bracketing grid: crossovers closer than a tenth of that are one.
_PER_DECADE = 2000


def pade(delay_s: float, order: int) -> tuple[np.ndarray, np.ndarray]:
    """The (order, order) Pade approximant of e^{-s delay}: numerator and denominator
    coefficients in s, highest power first (as numpy.polyval takes them)."""
    from ._checks import whole

    n = whole("pade_order", order, 1, 20)
    c = [math.factorial(2 * n - k) * math.factorial(n) / (math.factorial(2 * n) * math.factorial(k)
                                                           * math.factorial(n - k)) * delay_s ** k
         for k in range(n + 1)]
    num = np.array([(-1) ** k * c[k] for k in range(n + 1)][::-1])
    den = np.array(c[::-1])
    return num, den


@dataclass(frozen=True)
class Loop:
    """One feedback loop: its frequency response L(j omega) in each form (see the module's
    header), what it is made of, and notes on what the linear model leaves out."""

    name: str
    description: str
    dt: float
    delay_s: float
    delay_samples: int
    parts: dict[str, float]
    notes: tuple[str, ...]
    _continuous: Callable[[np.ndarray, Callable[[np.ndarray], np.ndarray]], np.ndarray] = field(repr=False)
    _sampled: Callable[[np.ndarray], np.ndarray] = field(repr=False)
    # The sampled closed loop's state matrix, inner loops' states included: all eigenvalues inside
    # the unit circle is internal stability.
    closed_loop: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 0)))

    @functools.cached_property
    def stable(self) -> bool:
        """Whether the sampled closed loop (what the core runs) is stable, inner loops included."""
        return _stable(self.closed_loop)

    def response(self, w: Any, kind: str = "continuous", pade_order: int = 1) -> np.ndarray:
        """L at the angular frequencies `w` [rad/s] (> 0; the sampled form up to Nyquist)."""
        w = np.asarray(w, dtype=float)
        if kind == "continuous":
            return self._continuous(w, lambda s: np.exp(-s * self.delay_s))
        if kind == "pade":
            num, den = pade(self.delay_s, pade_order) if self.delay_s > 0 else (np.ones(1), np.ones(1))
            return self._continuous(w, lambda s: np.polyval(num, s) / np.polyval(den, s))
        if kind == "sampled":
            return self._sampled(w)
        raise ValueError(f"kind = {kind!r}: expected one of {', '.join(KINDS)}")

    def nyquist_rad_s(self) -> float:
        """pi / dt: where the sampled loop's response ends."""
        return math.pi / self.dt


@dataclass(frozen=True)
class Margins:
    """A loop's margins in one form.  Frequencies [rad/s]; a margin that does not exist (no
    crossing) is inf, with its frequency nan."""

    loop: str
    kind: str
    gain_margin: float            # [1] (20 log10 for dB)
    phase_crossover_rad_s: float
    phase_margin_deg: float
    gain_crossover_rad_s: float
    delay_margin_s: float
    delay_margin_samples: float   # delay margin / dt
    sensitivity_peak: float       # Ms
    sensitivity_peak_rad_s: float
    bandwidth_rad_s: float
    stable: bool                  # the sampled closed loop's poles all inside the unit circle

    @property
    def gain_margin_db(self) -> float:
        """The gain margin in dB (20 log10)."""
        return 20 * math.log10(self.gain_margin) if self.gain_margin > 0 else -math.inf


def _zoh(num_s: np.ndarray, den_s: np.ndarray, dt: float) -> tuple[np.ndarray, ...]:
    """The zero-order-hold discretisation of a strictly proper num/den: (A, B, C) of a state
    space, and (num, den) of the same in z."""
    from scipy.signal import cont2discrete, ss2tf, tf2ss

    a, b, c, d = tf2ss(num_s, den_s)
    ad, bd, cd, dd, _ = cont2discrete((a, b, c, d), dt, method="zoh")
    num_z, den_z = ss2tf(ad, bd, cd, dd)
    return ad, bd, cd, np.trim_zeros(np.atleast_1d(num_z[0]), "f"), np.atleast_1d(den_z)


def _closed_pi_loop(kc: float, ti: float, dt: float, a: np.ndarray, b: np.ndarray, c: np.ndarray,
                    d: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The sampled closed loop as the core steps it, state [plant x, integral, delay line]:
    u = Kc (r - C x) + I, I+ = I + Kc dt / Ti (r - C x), the plant fed u from d ticks ago.
    Returns (M, b_r, c_y): state+ = M state + b_r r, y = c_y state.  Its eigenvalues are the
    closed loop's poles, far better conditioned than the roots of its characteristic polynomial."""
    n = a.shape[0]
    size = n + 1 + d
    m = np.zeros((size, size))
    br = np.zeros(size)
    cy = np.zeros(size)
    cy[:n] = c.ravel()
    u_x, u_i, u_r = -kc * c.ravel(), 1.0, kc  # u = u_x x + u_i I + u_r r
    m[:n, :n] = a
    if d == 0:
        m[:n, :n] += np.outer(b.ravel(), u_x)
        m[:n, n] += b.ravel() * u_i
        br[:n] = b.ravel() * u_r
    else:
        m[:n, n + d] = b.ravel()          # the oldest entry of the line reaches the plant
        m[n + 1, :n], m[n + 1, n], br[n + 1] = u_x, u_i, u_r  # the newest is this tick's u
        for k in range(1, d):
            m[n + 1 + k, n + k] = 1.0
    m[n, :n], m[n, n], br[n] = -kc * dt / ti * c.ravel(), 1.0, kc * dt / ti
    return m, br, cy


def _stable(matrix: np.ndarray) -> bool:
    """Every eigenvalue strictly inside the unit circle."""
    return bool(np.max(np.abs(np.linalg.eigvals(matrix))) < 1.0)


def loops(scenario: Any = "paper") -> dict[str, Loop]:
    """The scenario's loops (a preset, a file or a dict), by name (see the module's header); the
    joint loop only under servo_reading 'outer_loop' (otherwise the servo closes its own)."""
    from . import _core
    from .scenario import load_scenario

    sc = _core.validate_scenario(scenario) if isinstance(scenario, dict) else load_scenario(scenario)
    gains = _core.controller_gains(sc)
    dt = sc["dt"]
    out: dict[str, Loop] = {}

    def pi_s(kc: float, ti: float, s: np.ndarray) -> np.ndarray:
        return kc * (1 + 1 / (ti * s))

    def pi_z(kc: float, ti: float, z: np.ndarray) -> np.ndarray:
        return kc + kc * dt / ti / (z - 1)

    def ticks(seconds: float) -> int:
        return round_ticks(seconds, dt)

    # The wheel loop.
    b0, a1, a0, tw = sc["wheel.b0"], sc["wheel.a1"], sc["wheel.a0"], sc["wheel.delay_s"]
    kc_w, ti_w = gains["wheel"]
    dw = ticks(tw)
    aw, bw, cw, nw, denw = _zoh(np.array([b0]), np.array([1.0, a1, a0]), dt)
    wheel_m, wheel_br, wheel_cy = _closed_pi_loop(kc_w, ti_w, dt, aw, bw, cw, dw)
    wheel_notes = []
    if math.isfinite(sc["voltage_limit_v"]):
        wheel_notes.append(f"the voltage limit {sc['voltage_limit_v']:g} V clamps the PI (linear analysis: unclamped)")
    if sc["sensors.wheel_feedback"] == "encoder":
        wheel_notes.append("the loop reads the encoder's speed estimate; its sampling and quantisation are not in "
                           "this model (it reads the wheel's speed)")

    def wheel_c(w: np.ndarray, delay: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
        s = 1j * w
        return pi_s(kc_w, ti_w, s) * b0 / (s * s + a1 * s + a0) * delay(s)

    def wheel_d(w: np.ndarray) -> np.ndarray:
        # Factored: a product of (z - 1) and the plant's poles near z = 1 loses digits expanded.
        z = np.exp(1j * w * dt)
        return pi_z(kc_w, ti_w, z) * np.polyval(nw, z) / np.polyval(denw, z) * z ** (-dw)

    out["wheel"] = Loop("wheel", "wheel-speed PI on the wheel plant (each wheel)", dt, tw, dw,
                        {"kc": kc_w, "ti_s": ti_w, "b0": b0, "a1": a1, "a0": a0}, tuple(wheel_notes), wheel_c, wheel_d,
                        wheel_m)

    if sc["servo_reading"] == "outer_loop":
        k, tau, lam = sc["servo.gain"], sc["servo.time_constant_s"], sc["servo.delay_s"]
        kc_j, ti_j = gains["servo"]
        dj = ticks(lam)
        aj, bj, cj, nj, denj = _zoh(np.array([k]), np.array([tau, 1.0]), dt)

        def joint_c(w: np.ndarray, delay: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
            s = 1j * w
            return pi_s(kc_j, ti_j, s) * k / (1 + tau * s) * delay(s)

        def joint_d(w: np.ndarray) -> np.ndarray:
            z = np.exp(1j * w * dt)
            return pi_z(kc_j, ti_j, z) * np.polyval(nj, z) / np.polyval(denj, z) * z ** (-dj)

        out["joint"] = Loop("joint", "joint PI on the servo (each joint)", dt, lam, dj,
                            {"kc": kc_j, "ti_s": ti_j, "gain": k, "time_constant_s": tau}, (), joint_c, joint_d,
                            _closed_pi_loop(kc_j, ti_j, dt, aj, bj, cj, dj)[0])

    polar = sc["base.law"] == "polar_pose"
    k_alpha = sc["base.polar_k_alpha"] if polar else sc["base.k_alpha"]
    k_rho = sc["base.polar_k_rho"] if polar else sc["base.k_rho"]
    base_notes = ["linearised about straight driving toward a far goal (alpha small, rho large)",
                  f"v_max {sc['base.v_max']:g} m/s and omega_max {sc['base.omega_max']:g} rad/s saturate it "
                  f"(linear analysis: unsaturated)"] + wheel_notes
    if polar:
        base_notes.append("polar law: the k_beta beta term, which couples the goal heading, is left out")
    wheel_loop = out["wheel"]
    for name, gain, what in (("heading", k_alpha, "omega = k_alpha alpha"), ("distance", k_rho, "v = k_rho rho")):
        def base_c(w: np.ndarray, delay: Callable[[np.ndarray], np.ndarray], gain: float = gain) -> np.ndarray:
            lw = wheel_loop._continuous(w, delay)
            return gain * lw / (1 + lw) / (1j * w)

        def base_d(w: np.ndarray, gain: float = gain) -> np.ndarray:
            z = np.exp(1j * w * dt)
            lw = wheel_loop._sampled(w)
            return gain * lw / (1 + lw) * dt / (z - 1)

        # The pose update's integrator around the closed wheel loop: state [wheel loop, alpha],
        # the wheels' reference gain alpha, alpha+ = alpha - dt y.
        size = wheel_m.shape[0]
        base_m = np.zeros((size + 1, size + 1))
        base_m[:size, :size], base_m[:size, size] = wheel_m, gain * wheel_br
        base_m[size, :size], base_m[size, size] = -dt * wheel_cy, 1.0
        out[name] = Loop(name, f"base law {what} through the closed wheel loops", dt, tw, dw,
                         {("k_alpha" if name == "heading" else "k_rho"): gain}, tuple(base_notes), base_c, base_d,
                         base_m)
    return out


def _bracket_roots(f: Callable[[np.ndarray], np.ndarray], w: np.ndarray, values: np.ndarray,
                   valid: np.ndarray) -> list[float]:
    """The roots of f in log-frequency where `values` (f on the grid `w`) changes sign between
    two valid grid points, each refined by Brent's method."""
    from scipy.optimize import brentq

    out = []
    sign = np.sign(values)
    change = np.flatnonzero((sign[:-1] * sign[1:] < 0) & valid[:-1] & valid[1:])
    for i in change:
        lo, hi = math.log(w[i]), math.log(w[i + 1])
        out.append(math.exp(brentq(lambda x: float(f(np.array([math.exp(x)]))[0]), lo, hi, xtol=1e-15, rtol=1e-15,
                                   maxiter=200)))
    return out


def _grid(loop: Loop, kind: str) -> np.ndarray:
    """The bracketing grid: from well below the slowest dynamics to well above the fastest (the
    sampled loop to just below Nyquist)."""
    corners = [1.0 / loop.dt]
    for v in loop.parts.values():
        if v > 0:
            corners += [v, 1.0 / v]
    if loop.delay_s > 0:
        corners.append(1.0 / loop.delay_s)
    lo = max(min(corners) * 1e-4, 1e-8)
    hi = loop.nyquist_rad_s() * (1 - 1e-9) if kind == "sampled" else max(max(corners) * 1e2, 1e3 / loop.dt)
    if kind != "sampled":
        hi = min(hi, 100.0 / loop.dt)
    decades = math.log10(hi / lo)
    return np.logspace(math.log10(lo), math.log10(hi), int(decades * _PER_DECADE) + 1)


def margins(loop: Loop, kind: str = "continuous", pade_order: int = 1) -> Margins:
    """The loop's margins in form `kind` (see the module's header)."""
    from scipy.optimize import minimize_scalar

    def L(w: np.ndarray) -> np.ndarray:
        return loop.response(w, kind, pade_order)

    w = _grid(loop, kind)
    lw = L(w)
    mag = np.abs(lw)
    finite = np.isfinite(lw)
    # Gain crossovers: log |L| = 0.
    gc = _bracket_roots(lambda x: np.log(np.abs(L(x))), w, np.log(np.where(finite, mag, 1.0)), finite)
    pms = [(math.degrees(cmath.phase(complex(L(np.array([x]))[0]) / -1.0)), x) for x in gc]
    # Phase crossovers: L on the negative real axis, Im L = 0 with Re L < 0.
    pc = _bracket_roots(lambda x: np.imag(L(x)) / np.abs(L(x)), w, np.where(finite, lw.imag / np.maximum(mag, 1e-300), 1.0),
                        finite & (lw.real < 0))
    pc = [x for x in pc if complex(L(np.array([x]))[0]).real < 0]
    gms = [(1.0 / abs(complex(L(np.array([x]))[0])), x) for x in pc]
    gm, w180 = min(gms) if gms else (math.inf, math.nan)
    pm, wc = min(pms) if pms else (math.inf, math.nan)
    delays = [math.radians(p) / x for p, x in pms if p > 0]
    dm = min(delays) if delays else (0.0 if pms else math.inf)
    # Ms: the grid's peak, refined between its neighbours.
    s = np.abs(1.0 / (1.0 + lw))
    k = int(np.nanargmax(s))
    lo, hi = math.log(w[max(k - 1, 0)]), math.log(w[min(k + 1, w.size - 1)])
    res = minimize_scalar(lambda x: -abs(1.0 / (1.0 + complex(L(np.array([math.exp(x)]))[0]))), bounds=(lo, hi),
                          method="bounded", options={"xatol": 1e-13})
    ms, wms = (-res.fun, math.exp(res.x)) if -res.fun >= s[k] else (float(s[k]), float(w[k]))
    # Bandwidth: where |T| first falls below 1/sqrt 2.
    t = np.abs(lw / (1.0 + lw))
    below = _bracket_roots(lambda x: np.abs(L(x) / (1 + L(x))) - 1 / math.sqrt(2), w, t - 1 / math.sqrt(2), finite)
    bw = below[0] if below else math.nan
    return Margins(loop.name, kind, gm, w180, pm, wc, dm, dm / loop.dt, ms, wms, bw, loop.stable)


@dataclass
class LoopAnalysis:
    """Every loop of a scenario in every form: margins[(loop, kind)], and the loops themselves."""

    scenario: dict[str, Any]
    loops: dict[str, Loop]
    margins: dict[tuple[str, str], Margins]
    pade_order: int

    def table(self) -> str:
        """The margins as an aligned text table, one row per loop and form, notes below."""
        head = (f"{'loop':9s} {'form':14s} {'GM [dB]':>8s} {'at [rad/s]':>11s} {'PM [deg]':>9s} {'at [rad/s]':>11s} "
                f"{'DM [ms]':>9s} {'DM [samples]':>12s} {'Ms':>6s} {'BW [rad/s]':>10s} stable")
        rows = [f"loops of scenario {self.scenario['name']!r} (dt {self.scenario['dt']:g} s; Pade order "
                f"{self.pade_order})", head]
        for (name, kind), m in self.margins.items():
            form = kind if kind != "pade" else f"pade ({self.pade_order},{self.pade_order})"
            rows.append(f"{name:9s} {form:14s} {m.gain_margin_db:8.3f} {m.phase_crossover_rad_s:11.4g} "
                        f"{m.phase_margin_deg:9.3f} {m.gain_crossover_rad_s:11.4g} {1e3 * m.delay_margin_s:9.4g} "
                        f"{m.delay_margin_samples:12.1f} {m.sensitivity_peak:6.3f} {m.bandwidth_rad_s:10.4g} "
                        f"{'yes' if m.stable else 'NO'}")
        for loop in self.loops.values():
            rows += [f"  {loop.name}: {note}" for note in loop.notes]
        return "\n".join(rows)

    def as_rows(self) -> list[dict[str, Any]]:
        """The margins as records (for CSV or JSON)."""
        from dataclasses import asdict

        return [{**asdict(m), "gain_margin_db": m.gain_margin_db} for m in self.margins.values()]

    def to_csv(self, path: str | Path) -> Path:
        """The margins as CSV (whole or not at all)."""
        from ._files import write_text

        rows = self.as_rows()
        keys = list(rows[0])
        text = ",".join(keys) + "\n" + "".join(",".join(repr(r[k]) if isinstance(r[k], float) else str(r[k])
                                                         for k in keys) + "\n" for r in rows)
        return write_text(Path(path), text)

    def plot(self, path: str | Path) -> Path:
        """Bode, Nyquist and Nichols plots of every loop, the three forms overlaid."""
        from . import plots

        return plots.loop_analysis(self, Path(path))


def analyse(scenario: Any = "paper", *, pade_order: int = 1) -> LoopAnalysis:
    """Every loop of `scenario` in every form, with its margins."""
    pade(1.0, pade_order)  # checks the order by name
    found = loops(scenario)
    from . import _core
    from .scenario import load_scenario

    sc = _core.validate_scenario(scenario) if isinstance(scenario, dict) else load_scenario(scenario)
    result = {(name, kind): margins(loop, kind, pade_order) for name, loop in found.items() for kind in KINDS}
    return LoopAnalysis(sc, found, result, int(pade_order))

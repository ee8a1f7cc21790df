# SPDX-License-Identifier: BSD-3-Clause
"""mobarm.analysis against what does not share its code: the loops written here from the
scenario's parameters in closed form (the sampled plants' ZOH by partial fractions), margins by
brute force on a dense grid; python-control's stability_margins on the Pade loop; the delay
margin confirmed on the core's own closed loop (one sample inside stable, one outside not)."""
from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

import mobarm
from mobarm import _core, analysis
from tolerances import MARGINS_REL

PAPER = mobarm.load_scenario("paper")
DT = PAPER["dt"]


def _pi_s(kc, ti, s):
    return kc * (1 + 1 / (ti * s))


def _pi_z(kc, ti, z):
    return kc + kc * DT / ti / (z - 1)


def _wheel(sc, kind):
    """L of the wheel loop: continuous with e^{-sT}, or sampled (ZOH by partial fractions)."""
    kc, ti = _core.controller_gains(sc)["wheel"]
    b0, a1, a0, T = sc["wheel.b0"], sc["wheel.a1"], sc["wheel.a0"], sc["wheel.delay_s"]
    p = np.roots([1.0, a1, a0]).astype(complex)
    r = [b0 / (p[0] - p[1]), b0 / (p[1] - p[0])]
    d = round(T / DT)

    def L(w):
        if kind == "continuous":
            s = 1j * w
            return _pi_s(kc, ti, s) * b0 / (s * s + a1 * s + a0) * np.exp(-s * T)
        z = np.exp(1j * w * DT)
        g = sum(ri * (np.exp(pi * DT) - 1) / pi / (z - np.exp(pi * DT)) for ri, pi in zip(r, p))
        return _pi_z(kc, ti, z) * g * z ** -d
    return L


def _joint(sc, kind):
    kc, ti = _core.controller_gains(sc)["servo"]
    k, tau, lam = sc["servo.gain"], sc["servo.time_constant_s"], sc["servo.delay_s"]
    d = round(lam / DT)

    def L(w):
        if kind == "continuous":
            s = 1j * w
            return _pi_s(kc, ti, s) * k / (1 + tau * s) * np.exp(-s * lam)
        z = np.exp(1j * w * DT)
        a = math.exp(-DT / tau)
        return _pi_z(kc, ti, z) * k * (1 - a) / (z - a) * z ** -d
    return L


def _brute_force(L, lo, hi, points=3_000_000):
    """Crossovers by linear interpolation on a dense log grid; Ms as the grid's maximum."""
    w = np.logspace(math.log10(lo), math.log10(hi), points)
    x = np.log(w)
    v = L(w)
    lm = np.log(np.abs(v))
    i = np.flatnonzero(np.sign(lm[:-1]) != np.sign(lm[1:]))
    wc = np.exp(x[i] - lm[i] * (x[i + 1] - x[i]) / (lm[i + 1] - lm[i]))
    pm = [math.degrees(np.angle(-L(np.array([c]))[0])) for c in wc]
    im = v.imag
    j = np.flatnonzero((np.sign(im[:-1]) != np.sign(im[1:])) & (v.real[:-1] < 0))
    w180 = np.exp(x[j] - im[j] * (x[j + 1] - x[j]) / (im[j + 1] - im[j]))
    gm = [1 / abs(L(np.array([c]))[0]) for c in w180]
    k = int(np.argmin(pm))
    out = {"phase_margin_deg": pm[k], "gain_crossover_rad_s": wc[k],
           "sensitivity_peak": float(np.max(np.abs(1 / (1 + v))))}
    if gm:
        g = int(np.argmin(gm))
        out.update(gain_margin=gm[g], phase_crossover_rad_s=w180[g])
    return out


@pytest.mark.parametrize("name, make, kind, lo, hi", [
    ("wheel", _wheel, "continuous", 1e-3, 1e5),
    ("wheel", _wheel, "sampled", 1e-3, math.pi / DT * (1 - 1e-9)),
    ("joint", _joint, "continuous", 1e-1, 1e5),
    ("joint", _joint, "sampled", 1e-1, math.pi / DT * (1 - 1e-9)),
])
def test_margins_equal_a_brute_force_sweep(name, make, kind, lo, hi):
    scenario = mobarm.load_scenario("paper", **({"wheel.delay_s": 0.004} if name == "wheel" else {}))
    ours = analysis.margins(analysis.loops(scenario)[name], kind)
    reference = _brute_force(make(scenario, kind), lo, hi)
    for key, value in reference.items():
        assert getattr(ours, key) == pytest.approx(value, rel=MARGINS_REL), key
    # The delay margin is the phase margin over the crossover.
    assert ours.delay_margin_s == pytest.approx(math.radians(reference["phase_margin_deg"])
                                                / reference["gain_crossover_rad_s"], rel=MARGINS_REL)


def test_the_pade_loop_agrees_with_python_control():
    control = pytest.importorskip("control")
    for order in (1, 3):
        joint = analysis.loops(PAPER)["joint"]
        ours = analysis.margins(joint, "pade", pade_order=order)
        kc, ti = _core.controller_gains(PAPER)["servo"]
        num, den = control.pade(PAPER["servo.delay_s"], order)
        loop = (control.tf([kc * ti, kc], [ti, 0]) * control.tf([PAPER["servo.gain"]], [PAPER["servo.time_constant_s"], 1])
                * control.tf(num, den))
        gm, pm, _, wpc, wgc, _ = control.stability_margins(loop)
        assert ours.gain_margin == pytest.approx(gm, rel=MARGINS_REL)
        assert ours.phase_margin_deg == pytest.approx(pm, rel=MARGINS_REL)
        assert ours.phase_crossover_rad_s == pytest.approx(wpc, rel=MARGINS_REL)
        assert ours.gain_crossover_rad_s == pytest.approx(wgc, rel=MARGINS_REL)
    exact = analysis.margins(analysis.loops(PAPER)["joint"], "continuous")
    first = analysis.margins(analysis.loops(PAPER)["joint"], "pade", pade_order=1)
    assert first.gain_margin_db - exact.gain_margin_db > 1.0  # what a first-order Pade hides: over 1 dB of margin


def _rms_trend(error, parts=5):
    q = error.size // parts
    return [float(np.sqrt(np.mean(error[i * q:(i + 1) * q] ** 2))) for i in range(parts)]


@pytest.mark.parametrize("loop", ["joint", "wheel"])
def test_the_delay_margin_holds_on_the_core_closed_loop(loop):
    """Gains raised until the delay margin fits the core's delay lines (256 samples): with the
    dead time increased by the margin less one sample the step response dies out on the core's
    own closed loop; increased by the margin plus one sample it grows."""
    gains = _core.controller_gains(PAPER)
    if loop == "joint":
        pinned = {"servo_gains.kc": 2 * gains["servo"][0], "servo_gains.ti_s": gains["servo"][1]}
        key, base_samples = "servo.delay_s", 128
    else:
        pinned = {"wheel_gains.kc": 20 * gains["wheel"][0], "wheel_gains.ti_s": gains["wheel"][1]}
        key, base_samples = "wheel.delay_s", 50
    scenario = mobarm.load_scenario("paper", **pinned, **{key: base_samples * DT})
    margin = analysis.margins(analysis.loops(scenario)[loop], "sampled").delay_margin_samples
    assert 40 < margin < 120
    ticks = 200_000
    trends = {}
    for extra in (math.floor(margin) - 1, math.ceil(margin) + 1):
        s = mobarm.load_scenario("paper", **pinned, **{key: (base_samples + extra) * DT})
        robot = _core.BatchedRobot([s])
        robot.reset([0, 0, 0], [1.5] * 4)
        joints = np.full((ticks, 1, 4), 1.5)
        if loop == "joint":
            joints[:, 0, 0] = 1.51
            out = robot.simulate(np.zeros((ticks, 1, 2)), joints)
            error = out["joint_angles"][:, 0, 0] - 1.51
        else:
            out = robot.simulate(np.ones((ticks, 1, 2)), joints)
            error = out["wheel_speeds"][:, 0, 0] - 1.0
        trends[extra] = _rms_trend(error)
    inside, outside = trends.values()
    assert all(b < a for a, b in zip(inside[1:], inside[2:])), inside     # dies out
    assert all(b > a for a, b in zip(outside[1:], outside[2:])), outside  # grows


def test_loops_follow_the_scenario():
    unit = analysis.loops(mobarm.load_scenario("paper", servo_reading="unit_gain"))
    assert "joint" not in unit  # the servo closes its own loop
    polar = analysis.loops(mobarm.load_scenario("paper", **{"base.law": "polar_pose"}))
    assert polar["heading"].parts == {"k_alpha": PAPER["base.polar_k_alpha"]}
    assert any("k_beta" in n for n in polar["heading"].notes)
    encoder = analysis.loops(mobarm.load_scenario("paper", **{"sensors.wheel_feedback": "encoder",
                                                              "voltage_limit_v": 8.4}))
    assert any("encoder" in n for n in encoder["wheel"].notes) and any("8.4 V" in n for n in encoder["wheel"].notes)
    # A faster closed wheel loop raises the heading loop's crossover towards k_alpha.
    slow = analysis.margins(analysis.loops(PAPER)["heading"])
    fast = analysis.margins(analysis.loops(mobarm.load_scenario(
        "paper", **{"wheel_gains.kc": 3.0, "wheel_gains.ti_s": 0.5267740388080369}))["heading"])
    assert fast.gain_crossover_rad_s > slow.gain_crossover_rad_s


@pytest.mark.parametrize("order", [0, 21, 1.5, True, "2", np.float64(2.0)])
def test_pade_order_is_checked_by_name(order):
    with pytest.raises(ValueError, match=r"pade_order = "):
        analysis.analyse("paper", pade_order=order)


def test_mobarm_analyse_writes_the_table_and_the_figure(tmp_path):
    done = subprocess.run([sys.executable, "-m", "mobarm", "analyse", "paper", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    rows = (tmp_path / "paper_margins.csv").read_text().splitlines()
    assert len(rows) == 1 + 4 * 3
    assert rows[0].startswith("loop,kind,gain_margin,")
    assert "joint     continuous" in done.stdout
    assert (tmp_path / "paper_loops.png").stat().st_size > 50_000
    bad = subprocess.run([sys.executable, "-m", "mobarm", "analyse", "paper", "--pade-order", "0", "--out",
                          str(tmp_path / "x")], capture_output=True, text=True, timeout=600)
    assert bad.returncode == 2 and "pade_order = 0" in bad.stderr and not (tmp_path / "x").exists()


def test_stability_is_that_of_the_core_closed_loop():
    """The sampled loop's poles against a simulation of the core's closed loop: a wheel loop with
    a 10 ms dead time is stable at Kc = 5 and not at Kc = 20 (its response grows); an unstable
    wheel loop makes the base loops around it unstable too, whatever their crossings say."""
    for kc, stable in ((5.0, True), (20.0, False)):
        s = mobarm.load_scenario("paper", **{"wheel_gains.kc": kc, "wheel_gains.ti_s": 0.5, "wheel.delay_s": 0.01})
        found = analysis.loops(s)
        assert found["wheel"].stable is stable and found["heading"].stable is stable
        assert found["distance"].stable is stable and found["joint"].stable
        robot = _core.BatchedRobot([s])
        robot.reset([0, 0, 0], [1.5] * 4)
        speed = robot.simulate(np.ones((40_000, 1, 2)), np.full((40_000, 1, 4), 1.5))["wheel_speeds"][:, 0, 0]
        trend = _rms_trend(speed - 1.0, 4)
        assert (trend[-1] < trend[1]) is stable, trend
    assert all(m.stable for m in analysis.analyse("paper").margins.values())

# SPDX-License-Identifier: BSD-3-Clause
import numpy as np
import pytest
import scipy.signal

import control
import mobarm
from tolerances import CLOSED_FORM_REL, DOZENS_OF_ROUNDINGS, FEW_ROUNDINGS


def random_stable(rng, n, m, p):
    a = rng.uniform(-1, 1, (n, n))
    a -= (np.linalg.norm(a, 2) + 0.2) * np.eye(n)
    return a, rng.uniform(-1, 1, (n, m)), rng.uniform(-1, 1, (p, n)), rng.uniform(-1, 1, (p, m))


@pytest.mark.parametrize("n,m,p", [(1, 1, 1), (2, 1, 1), (3, 2, 1), (4, 2, 3), (6, 1, 2)])
@pytest.mark.parametrize("method", ["zoh", "bilinear"])
def test_c2d_agrees_with_scipy(n, m, p, method):
    rng = np.random.default_rng(1000 * n + 10 * m + p)
    a, b, c, d = random_stable(rng, n, m, p)
    dt = 0.05
    ours = mobarm.c2d(a, b, c, d, dt, method=method)
    theirs = scipy.signal.cont2discrete((a, b, c, d), dt, method=method)[:4]
    for x, y in zip(ours, theirs):
        np.testing.assert_allclose(x, y, rtol=CLOSED_FORM_REL, atol=DOZENS_OF_ROUNDINGS)


def test_c2d_agrees_with_python_control():
    rng = np.random.default_rng(7)
    a, b, c, d = random_stable(rng, 3, 1, 1)
    sys = control.ss(a, b, c, d)
    for method, name in (("zoh", "zoh"), ("tustin", "tustin")):
        ref = control.c2d(sys, 0.01, method=name)
        ours = mobarm.c2d(a, b, c, d, 0.01, method=method)
        np.testing.assert_allclose(ours[0], ref.A, rtol=CLOSED_FORM_REL, atol=DOZENS_OF_ROUNDINGS)
        np.testing.assert_allclose(ours[1], ref.B, rtol=CLOSED_FORM_REL, atol=DOZENS_OF_ROUNDINGS)


def test_wheel_zoh_matches_model_md():
    a, b, c, d = mobarm.tf2ss([41.83], [1.0, 8.699, 12.91])
    ad, bd, _, _ = mobarm.c2d(a, b, c, d, 1e-4)
    np.testing.assert_allclose(ad, [[0.999999935468714, 9.995651545862682e-05],
                                    [-0.001290438614570872, 0.9991304137407394]], rtol=0, atol=FEW_ROUNDINGS)
    np.testing.assert_allclose(bd.ravel(), [4.99855042814137e-09, 9.99565154586268e-05], rtol=0, atol=FEW_ROUNDINGS)


@pytest.mark.parametrize("order", range(1, 11))
def test_pade_agrees_with_python_control(order):
    num, den = mobarm.pade(0.0128, order)
    ref_num, ref_den = control.pade(0.0128, order)
    np.testing.assert_allclose(num, ref_num, rtol=1e-10)
    np.testing.assert_allclose(den, ref_den, rtol=1e-10)


def test_tf2ss_matches_transfer_function():
    num, den = [2.0, 3.0], [1.0, 4.0, 5.0]
    a, b, c, d = mobarm.tf2ss(num, den)
    for w in (0.1, 1.0, 10.0):
        s = 1j * w
        g = (c @ np.linalg.solve(s * np.eye(2) - a, b) + d)[0, 0]
        assert abs(g - np.polyval(num, s) / np.polyval(den, s)) < CLOSED_FORM_REL


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: mobarm.tf2ss([1.0], [0.0, 1.0, 2.0]), "den[0] = 0"),
        (lambda: mobarm.tf2ss([1.0, 0.0, 0.0, 1.0], [1.0, 1.0, 1.0]), "improper"),
        (lambda: mobarm.tf2ss([float("nan")], [1.0, 1.0]), "num = nan"),
        (lambda: mobarm.c2d(np.eye(2), np.ones((2, 1)), np.ones((1, 2)), np.zeros((1, 1)), -1e-4), "dt = -0.0001"),
        (lambda: mobarm.c2d(np.eye(2), np.ones((3, 1)), np.ones((1, 2)), np.zeros((1, 1)), 1e-4), "B rows"),
        (lambda: mobarm.pade(0.0128, 11), "order = 11"),
        (lambda: mobarm.delay_samples(0.01285, 1e-4), "128.5"),
        (lambda: mobarm.DelayLine(-0.001, 1e-4), "delay_s = -0.001"),
    ],
)
def test_bad_lti_input_raises_parameter_error(call, message):
    with pytest.raises(mobarm.ParameterError, match=None) as info:
        call()
    assert message in str(info.value)
    assert isinstance(info.value, ValueError)


def test_delay_line_is_exact():
    line = mobarm.DelayLine(0.0128, 1e-4)
    assert line.samples == 128
    out = [line.step(1.0 if k == 0 else 0.0) for k in range(200)]
    assert out.index(1.0) == 128

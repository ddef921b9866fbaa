"""Eq. (23): exactness, convergence order and noise gain of the classic scheme."""

import numpy as np

from ehservo.differentiators import CentralDifference
from ehservo.differentiators.testing import sine


def test_quadratic_is_differentiated_exactly_about_the_previous_sample():
    dt = 1e-3
    t = np.arange(50) * dt
    x = 2.0 + 3.0 * t - 4.0 * t**2
    z = CentralDifference(dt, order=2).run(x)
    # (x[k] - x[k-2]) / (2 dt) is the exact derivative at t[k-1] for a quadratic
    np.testing.assert_allclose(z[2:, 1], 3.0 - 8.0 * t[1:-1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(z[4:, 2], -8.0, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(z[:, 0], x)


def _max_err(dt, lagged):
    s = sine(1.0, 1.0, duration=2.0, dt=dt)
    z = CentralDifference(dt, order=1).run(s.y)
    w = 2 * np.pi
    ref = np.cos(w * (s.t - dt)) * w if lagged else s.v
    return np.abs(z[2:, 1] - ref[2:]).max()


def test_convergence_order():
    """As an estimate at t[k] the scheme lags one sample: first order. About t[k-1] it is the
    central difference: second order."""
    dts = np.array([4e-3, 2e-3, 1e-3, 5e-4])
    at_k = np.array([_max_err(h, False) for h in dts])
    at_km1 = np.array([_max_err(h, True) for h in dts])
    p_k = np.polyfit(np.log(dts), np.log(at_k), 1)[0]
    p_km1 = np.polyfit(np.log(dts), np.log(at_km1), 1)[0]
    assert abs(p_k - 1.0) < 0.1, p_k
    assert abs(p_km1 - 2.0) < 0.1, p_km1


def test_noise_gain_matches_theory():
    """White noise of std s: velocity noise std s / (sqrt(2) dt), cascaded acceleration
    noise std s sqrt(6) / (4 dt^2) ((x[k] - 2 x[k-2] + x[k-4]) / (4 dt^2))."""
    dt, s = 1e-3, 1e-5
    n = np.random.default_rng(7).normal(0.0, s, 200_000)
    z = CentralDifference(dt, order=2).run(n)
    assert abs(z[10:, 1].std() / (s / (np.sqrt(2) * dt)) - 1) < 0.02
    assert abs(z[10:, 2].std() / (s * np.sqrt(6) / (4 * dt**2)) - 1) < 0.02

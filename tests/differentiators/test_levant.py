"""Levant's differentiator: discretisation order, accuracy vs noise, arbitrary order."""

import numpy as np
import pytest

from ehservo.differentiators import Levant, SuperTwisting
from ehservo.differentiators.testing import exp_sine, polynomial, rms_errors, sine


def test_discretisation_error_scales_as_L_dt_power():
    """Noise-free, the sampled differentiator's error is mu_i L dt^(n+1-i) (Levant's
    accuracy asymptotics): halving dt divides the error on f^(i) by 2^(n+1-i)."""
    L = 20.0
    dts = np.array([2e-3, 1e-3, 5e-4])
    errs = []
    for dt in dts:
        s = sine(0.5, 0.4, duration=6.0, dt=dt)   # |f'''| = 7.9 < L
        errs.append(rms_errors(Levant(dt, order=2, L=L).run(s.y), s, t0=2.0))
    errs = np.array(errs)
    for i, expected in enumerate((3.0, 2.0, 1.0)):
        p = np.polyfit(np.log(dts), np.log(errs[:, i]), 1)[0]
        assert abs(p - expected) < 0.15, (i, p)


@pytest.mark.parametrize("order", [1, 2, 3, 4, 5])
def test_arbitrary_order_tracks_polynomial_and_exp_sine(order):
    """Order n with L above |f^(n+1)|: every derivative up to f'' converges, noise-free."""
    s = exp_sine(duration=6.0)
    # bound on |f^(n+1)| of A e^{-dt} sin(wt): A (w + d)^(n+1)
    L = 2.0 * 0.05 * (2 * np.pi * 0.7 + 0.2) ** (order + 1)
    z = Levant(1e-3, order=order, L=L).run(s.y)
    e = rms_errors(z, s, t0=2.0)
    scale = np.array([0.05, 0.05 * 4.6, 0.05 * 4.6**2])
    k = min(order + 1, 3)
    assert np.all(e[:k] < 1e-2 * scale[:k]), e


@pytest.mark.parametrize("order", [1, 2, 3])
def test_polynomial_error_is_the_discretisation_error(order):
    """A cubic (|f^(n+1)| <= 4.6 < L): after convergence only the discrete sliding error
    mu_i L dt^(n+1-i) remains; mu_i of a few units (20 allowed)."""
    dt, L = 1e-3, 50.0
    p = polynomial((0.3, -1.0, 0.5, 0.2), duration=3.0, dt=dt)
    e = rms_errors(Levant(dt, order=order, L=L).run(p.y), p, t0=1.5)
    bound = np.array([20 * L * dt ** (order + 1 - i) for i in range(len(e))])
    assert np.all(e < bound), (e, bound)


def test_super_twisting_equals_levant_order_one():
    s = sine(0.1, 1.0)
    np.testing.assert_array_equal(SuperTwisting(1e-3, L=5.0).run(s.y),
                                  Levant(1e-3, order=1, L=5.0).run(s.y))


def test_error_vs_noise_amplitude_slopes():
    """|z_i - f^(i)| ~ L^(i/3) eps^((3-i)/3): velocity error ~ eps^(2/3), acceleration error
    ~ eps^(1/3), over the decades where noise dominates the discretisation error."""
    dt = 1e-3
    s = sine(0.1, 0.5, duration=10.0, dt=dt)
    eps = np.geomspace(1e-6, 1e-3, 7)
    ev, ea = [], []
    for e in eps:
        n = np.random.default_rng(11).uniform(-e, e, s.t.size)
        err = rms_errors(Levant(dt, order=2, L=2 * s.jerk_max).run(s.y + n), s, t0=2.0)
        ev.append(err[1])
        ea.append(err[2])
    pv = np.polyfit(np.log(eps), np.log(ev), 1)[0]
    pa = np.polyfit(np.log(eps), np.log(ea), 1)[0]
    assert abs(pv - 2 / 3) < 0.1, pv  # the issue asks +-0.2; measured within 0.02
    assert abs(pa - 1 / 3) < 0.1, pa

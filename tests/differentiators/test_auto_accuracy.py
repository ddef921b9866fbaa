"""Acceptance of the Kalman differentiators (issue 11) on bench-like signals.

Measurement: 1 kHz sampling, uniform noise +-10 um, quantisation to 5 um (16-bit ADC over
330 mm), via :func:`~ehservo.differentiators.testing.measure`; errors are RMS over t >= 1 s.
"Oracle Kalman": the better of :class:`KalmanDifferentiator` of order 4 and 5 with the best q
of a half-decade grid and r at the true noise variance, chosen with the true derivatives
(separately for velocity and acceleration). ``auto`` is told nothing.
"""

import functools

import numpy as np
import pytest

from ehservo.differentiators import ARD, AutoKalman, KalmanDifferentiator
from ehservo.differentiators.testing import (
    measure,
    noise_variance,
    oracle_kalman,
    quintic_move,
    rms_errors,
    sine,
)

DT = 1e-3
R = noise_variance()  # true variance of the measurement error [m^2]

CASES = {
    "100mm-0.5Hz": lambda: sine(0.1, 0.5, duration=6.0),
    "1mm-0.5Hz": lambda: sine(1e-3, 0.5, duration=6.0),
    "100mm-0.1Hz": lambda: sine(0.1, 0.1, duration=12.0),
    "20mm-2Hz": lambda: sine(0.02, 2.0, duration=6.0),
    "quintic-50mm-1s": lambda: quintic_move(0.05, 1.0, hold=1.0, duration=4.0),
}


@functools.cache
def _case(case, seed):
    s = CASES[case]()
    x = measure(s.y, np.random.default_rng(seed))
    return s, x, oracle_kalman(x, s, DT, R)


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("case", sorted(CASES))
def test_auto_within_1p25_of_oracle_kalman(case, seed):
    s, x, (best_v, best_a, _, _) = _case(case, seed)
    e = rms_errors(AutoKalman(DT).run(x), s)
    assert e[1] <= 1.25 * best_v, (e[1] / best_v, e[1], best_v)
    assert e[2] <= 1.25 * best_a, (e[2] / best_a, e[2], best_a)


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(CASES))
def test_auto_within_1p25_of_oracle_kalman_for_every_seed_0_to_9(case):
    """The bound on every seed 0-9 (issue 20), each with its own oracle (the grid's filters
    are built once and shared, :func:`~ehservo.differentiators.testing.oracle_kalman`)."""
    worst = []
    for seed in range(10):
        s, x, (best_v, best_a, _, _) = _case(case, seed)
        e = rms_errors(AutoKalman(DT).run(x), s)
        worst.append((e[1] / best_v, e[2] / best_a, seed))
    worst = np.array(worst)
    assert worst[:, 0].max() <= 1.25 and worst[:, 1].max() <= 1.25, worst


def test_oracle_is_not_at_the_edge_of_its_grid():
    """The oracle's q lies inside its grid (otherwise the grid, not the filter, limits it)."""
    from ehservo.differentiators.testing import _ORACLE_RHO

    for case in CASES:
        s, x, (_, _, (nv, qv), (na, qa)) = _case(case, 0)
        for n, q in ((nv, qv), (na, qa)):
            rho = q * DT ** (2 * n - 1) / R
            assert _ORACLE_RHO[1] <= rho <= _ORACLE_RHO[-2], (case, n, rho)


def test_kalman_beats_ard_on_the_base_case():
    """The issue's premise, measured: the tuned Kalman filter beats the ARD on smooth signals."""
    s, x, (best_v, best_a, _, _) = _case("100mm-0.5Hz", 0)
    e = rms_errors(ARD(DT).run(x), s)
    assert e[1] > 2 * best_v and e[2] > 2 * best_a


def test_noise_estimate_includes_quantisation():
    """The online r, averaged over the run (every 0.25 s from t = 1 s), matches the variance
    of uniform noise plus rounding within 10 % on every signal."""
    for case in CASES:
        s, x, _ = _case(case, 0)
        d = AutoKalman(DT)
        st, rs = None, []
        for k in range(0, x.size, 250):
            _, st = d.run(x[k:k + 250], state=st, return_state=True)
            if k >= 1000:
                rs.append(d.noise_variance(st))
        assert abs(np.mean(rs) / R - 1.0) < 0.1, (case, np.mean(rs) / R)


def test_spike_recovers_within_10_ms():
    """A 1 mm single-sample glitch in the 100 mm sine: from 10 ms after it, the estimates
    differ from those without the glitch by less than their steady RMS error (so they are
    back within 2x of it). The tuned Kalman filter and the ARD take far longer (measured,
    reported, not bounded here)."""
    s = sine(0.1, 0.5, duration=6.0)
    x = measure(s.y, np.random.default_rng(0))
    k = 3000
    xs = x.copy()
    xs[k] += 1e-3
    zc = AutoKalman(DT).run(x)
    zs = AutoKalman(DT).run(xs)
    e = rms_errors(zc, s)
    dev = np.abs(zs - zc)
    for j in (1, 2):
        late = np.nonzero(dev[:, j] > e[j])[0]
        assert late.size == 0 or late.max() < k + 10, (j, late.max() - k)


def test_noise_switch_within_1p5_of_oracle_for_second_half():
    """Noise bound 10 um for 4 s, then 100 um: from 1 s after the switch, within 1.5x of the
    oracle Kalman tuned (q, order, and r = the second half's variance) for that window."""
    s = sine(0.1, 0.5, duration=8.0)
    rng = np.random.default_rng(0)
    x = np.concatenate([measure(s.y[:4000], rng), measure(s.y[4000:], rng, noise=100e-6)])
    best_v, best_a, _, _ = oracle_kalman(x, s, DT, noise_variance(100e-6), t0=5.0)
    e = rms_errors(AutoKalman(DT).run(x), s, t0=5.0)
    assert e[1] <= 1.5 * best_v, (e[1] / best_v)
    assert e[2] <= 1.5 * best_a, (e[2] / best_a)


@pytest.mark.parametrize("seed", [0, 1])
def test_fast_move_after_rest_no_worse_than_ard(seed):
    """At rest for 1.5 s, then 50 mm in 0.2 s: RMS errors no larger than the ARD's."""
    s = quintic_move(0.05, 0.2, hold=1.5, duration=3.0)
    x = measure(s.y, np.random.default_rng(seed))
    e = rms_errors(AutoKalman(DT).run(x), s)
    e_ard = rms_errors(ARD(DT).run(x), s)
    assert e[1] <= e_ard[1] and e[2] <= e_ard[2], (e / e_ard)


def test_units_do_not_matter():
    """Scale-equivariant (no constant with a unit): the signal in millimetres gives 1000x the
    estimates, to rounding (x1000 is not exact in binary)."""
    for case in ("quintic-50mm-1s", "1mm-0.5Hz"):
        s, x, _ = _case(case, 1)
        d = AutoKalman(DT)
        z = d.run(x)
        dev = np.abs(d.run(1000.0 * x) / 1000.0 - z).max(axis=0) / np.abs(z).max(axis=0)
        assert np.all(dev < 1e-9), dev  # measured: ~1e-14


def test_bounded_for_one_hour():
    """3.6 M samples of the noisy base signal in 1-minute chunks: no NaN; after the first
    minute, no minute's RMS errors exceed 2x the second minute's, and the noise estimate
    does not drift."""
    d = AutoKalman(DT)
    rng = np.random.default_rng(0)
    w = 2 * np.pi * 0.5
    state, errs = None, []
    for k in range(60):
        t = (np.arange(60_000) + 60_000 * k) * DT
        z, state = d.run(measure(0.1 * np.sin(w * t), rng), state=state, return_state=True)
        assert np.all(np.isfinite(z))
        ev = np.sqrt(np.mean((z[:, 1] - 0.1 * w * np.cos(w * t)) ** 2))
        ea = np.sqrt(np.mean((z[:, 2] + 0.1 * w * w * np.sin(w * t)) ** 2))
        errs.append((ev, ea))
        # no drift: the noise estimate (a 0.2 s mean, so +-20 % from sample to sample)
        # stays within a factor 1.5 of the truth
        assert 1 / 1.5 < d.noise_variance(state) / R < 1.5
    errs = np.array(errs)
    assert np.all(errs[2:] <= 2.0 * errs[1]), errs


def test_kalman_matches_a_textbook_filter():
    """The compiled filter equals the full covariance recursion (numpy) from the same
    diffuse prior, to rounding."""
    import math

    n, q = 4, 1e2
    s = sine(0.1, 0.5, duration=1.0)
    x = measure(s.y, np.random.default_rng(0))
    z = KalmanDifferentiator(DT, n, q=q, r=R).run(x)
    F = np.array([[DT ** (j - i) / math.factorial(j - i) if j >= i else 0.0
                   for j in range(n)] for i in range(n)])
    Q = np.array([[q * DT ** (2 * n - 1 - i - j)
                   / ((2 * n - 1 - i - j) * math.factorial(n - 1 - i) * math.factorial(n - 1 - j))
                   for j in range(n)] for i in range(n)])
    T = np.diag(DT ** -np.arange(n))
    P = 1e10 * R * T @ T
    st = np.array([x[0], 0.0, 0.0, 0.0])
    ref = []
    for k, y in enumerate(x):
        if k:
            st, P = F @ st, F @ P @ F.T + Q
        K = P[:, 0] / (P[0, 0] + R)
        st = st + K * (y - st[0])
        A = np.eye(n) - np.outer(K, np.eye(n)[0])
        P = A @ P @ A.T + R * np.outer(K, K)
        ref.append(st)
    ref = np.array(ref)
    m = s.t >= 0.05  # the first samples carry the 1e10 prior's rounding
    dev = np.abs(z[m] - ref[m]).max(axis=0) / np.abs(ref[m]).max(axis=0)
    # measured 2e-10, 2e-8, 8e-7, 8e-6 (f to the jerk): the 1e10 prior's rounding in both
    assert np.all(dev < [1e-9, 1e-7, 4e-6, 4e-5]), dev


def test_kalman_steady_gain_is_reached():
    d = KalmanDifferentiator(DT, 5, q=1e3, r=R)
    assert 0 < d.n_diffuse < 5000
    x = measure(sine(0.1, 0.5, duration=3.0).y, np.random.default_rng(0))
    z1, st = d.run(x[:2000], return_state=True)
    z2 = d.run(x[2000:], state=st)
    np.testing.assert_array_equal(np.concatenate([z1, z2]), d.run(x))

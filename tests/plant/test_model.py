import math

import numpy as np
import pytest
from scipy.optimize import brentq

from ehservo.plant import BenchParams, friction_total, integrate, rest_state, rhs


def test_rhs_python_control_style():
    p = BenchParams()
    x = rest_state(p, 0.03)
    dx = rhs(0.0, x, 0.0, p)
    assert dx.shape == (6,)
    np.testing.assert_allclose(dx, 0.0, atol=1e-9)
    # dict params (python-control passes dicts) and array input
    dx2 = rhs(0.0, x, np.array([0.1]), {"beta": 1.2e9})
    assert dx2[5] != 0.0  # the spool starts to move


def test_static_equilibrium_rest_state_does_not_drift():
    p = BenchParams()
    x0 = rest_state(p, 0.02)
    X = integrate(x0, np.zeros(1000), params=p)
    assert np.max(np.abs(X[:, 0] - 0.02)) < 1e-9


def test_static_equilibrium_sinks_then_holds():
    """Equal pressures, u = 0: sealed chambers, the piston sinks until S dp = M g."""
    p = BenchParams()
    pm = 0.5 * (p.pP + p.pT)
    x0 = np.array([0.0, 0.0, pm, pm, 0.0, 0.0])
    X = integrate(x0, np.zeros(1000), params=p)
    dp = X[-1, 2] - X[-1, 3]
    assert p.S * dp == pytest.approx(p.M * 9.81, rel=1e-3)
    # expected sink: d(p1 - p2) = beta S dy (1/V1 + 1/V2) -> dy = -M g / (beta S^2 Sigma)
    sig = 2.0 / p.V0
    dy = -p.M * 9.81 / (p.beta * p.S**2 * sig)
    assert X[-1, 0] == pytest.approx(dy, rel=0.02)
    assert abs(X[-1, 1]) < 1e-7
    assert abs(X[-1, 0] - X[500, 0]) < 1e-9  # holds


def test_mass_balance_closed_valves():
    """u = 0, no leakage: p_i - p_i0 = -beta ln(V_i / V_i0) (integral of dp = -beta dV / V)."""
    p = BenchParams(C_leak=0.0)
    x0 = np.array([0.01, 0.3, 40e5, 30e5, 0.0, 0.0])
    # 8 sub-steps: the identity is the model's; the integrator's own error adds to the
    # residual as h^4 (at the default 4 sub-steps 1.9 Pa, at 8 0.1 Pa)
    X = integrate(x0, np.zeros(200), n_sub=8, params=p)
    v1, v2 = p.volumes(X[:, 0])
    assert np.ptp(X[:, 0]) > 5e-5  # it really moves
    r1 = X[:, 2] - x0[2] + p.beta * np.log(v1 / v1[0])
    r2 = X[:, 3] - x0[3] + p.beta * np.log(v2 / v2[0])
    assert np.max(np.abs(r1)) < 1.0  # Pa, against swings of ~1e6 Pa
    assert np.max(np.abs(r2)) < 1.0
    assert np.ptp(X[:, 2]) > 1e5


def _expected_velocity(p, direction):
    """Steady velocity at full opening: Q1 = Q2 = S v, pP - p1 = p2 - pT (u=+1)."""

    def resid(v):
        force = friction_total(v, p.to_array()) - p.M * p.g_y  # load the pressure must carry
        dpl = force / p.S  # p1 - p2
        drop = 0.5 * (p.pP - p.pT - direction * dpl)
        return abs(v) - p.R_total * math.sqrt(drop) / p.S

    lo, hi = (1e-3, 2.0) if direction > 0 else (-2.0, -1e-3)
    return brentq(lambda v: resid(v), lo, hi, xtol=1e-12)


@pytest.mark.parametrize("u", [1.0, -1.0])
def test_open_loop_step_velocity(u):
    p = BenchParams()
    x0 = rest_state(p, -0.1 if u > 0 else 0.1)
    X = integrate(x0, np.full(300, u), params=p)
    v_exp = _expected_velocity(p, u)
    assert abs(v_exp) == pytest.approx(0.50, rel=0.03)  # ~ 2 R sqrt(35 bar) / S
    assert X[-1, 1] == pytest.approx(v_exp, rel=2e-3)
    assert np.all((X[:, 2] >= p.p_min) & (X[:, 2] <= p.pP))


def test_saturation_of_input():
    p = BenchParams()
    x0 = rest_state(p, -0.1)
    a = integrate(x0, np.full(50, 1.0), params=p)
    b = integrate(x0, np.full(50, 7.0), params=p)
    np.testing.assert_array_equal(a, b)


def test_end_stop_holds_and_pressures_physical():
    p = BenchParams()
    x0 = rest_state(p, 0.0)
    u = np.concatenate([np.ones(800), -np.ones(1200)])
    X = integrate(x0, u, params=p)
    assert np.all(np.isfinite(X))
    assert X[799, 0] == pytest.approx(p.l / 2, abs=2e-3)
    assert abs(X[799, 1]) < 1e-3
    assert X[-1, 0] == pytest.approx(-p.l / 2, abs=2e-3)
    assert np.all(X[:, 2:4] >= p.p_min) and np.all(X[:, 2:4] <= p.pP)


def test_spool_small_fast_large_slow():
    """5 % step follows the 1 kHz 2nd-order model; a 100 % step is rate limited (slower)."""
    from scipy import signal

    p = BenchParams()
    x = np.array([0.0, 0.0, 36e5, 36e5, 0.0, 0.0])
    dt = 2e-5
    t = np.arange(101) * dt

    def resp(amp):
        return integrate(x, np.full(100, amp), dt=dt, n_sub=2, params=p)[:, 4] / amp

    w, z = p.omega_v, p.zeta_v
    _, lin = signal.step(signal.lti([w * w], [1.0, 2 * z * w, w * w]), T=t)
    np.testing.assert_allclose(resp(0.05), lin, atol=0.01)
    t90 = lambda r: t[np.argmax(r >= 0.9)]  # noqa: E731
    assert t90(resp(0.05)) < 0.5e-3
    assert t90(resp(1.0)) > 1.5 * t90(resp(0.05))


def test_friction_is_the_tanh_formula_to_rounding():
    """friction_dry computes tanh from one exp and multiplies by reciprocals (speed, issue
    12): it must stay the formula of eq. (8) corrected to within rounding (here 1e-13 N of
    F_S = 60 N), odd in v, exactly 0 at v = 0, and saturate to the Coulomb level."""
    from ehservo.plant import friction_dry

    p = BenchParams()
    arr = p.to_array()
    v = np.concatenate([np.geomspace(1e-12, 10.0, 2001), [0.0]])
    v = np.concatenate([v, -v])
    ref = (p.F_C + (p.F_S - p.F_C) * np.exp(-np.abs(v) / p.v_s)) * np.tanh(v / p.v_tanh)
    got = np.array([friction_dry(x, arr) for x in v])
    assert np.max(np.abs(got - ref)) < 1e-13
    half = v.size // 2
    np.testing.assert_array_equal(got[:half], -got[half:])
    assert friction_dry(0.0, arr) == 0.0
    assert friction_dry(1e3, arr) == p.F_C  # tanh saturates to exactly 1
    assert math.isnan(friction_dry(math.nan, arr))  # a diverged state stays visible

"""Tests of the backstepping law, eqs. (16)-(21)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from ehservo.control import Backstepping, backstepping_gains, backstepping_u, design_params
from ehservo.plant import BenchParams, advance, f3_nb, g3_nb, rest_state, rhs_scalar
from ehservo.trajectories import Sine

C = (30.0, 500.0, 500.0)
# plant == design model: near-exact orifice root (p_reg tiny) so eq. (10) holds exactly
P_EXACT = BenchParams(p_reg=1.0)


def _errors(t, x, traj, c, p):
    c1, c2, _ = c
    yd, vd, ad, _ = traj.evaluate(t)
    a = rhs_scalar(x[0], x[1], x[2], x[3], x[4], x[5], 0.0, p)[1]
    e1 = x[0] - yd
    e2 = x[1] - (vd - c1 * e1)
    e3 = a - (ad + (c1 * c1 - 1.0) * e1 - (c1 + c2) * e2)
    return e1, e2, e3


def test_gains_k_corrected():
    c1, c2, c3 = 2.0, 3.0, 5.0
    k1, k2, k3 = backstepping_gains(c1, c2, c3)
    assert k1 == pytest.approx(c1**3 - 2 * c1 - c2)
    assert k2 == pytest.approx(2 - c1**2 - c1 * c2 - c2**2)
    assert k3 == pytest.approx(c1 + c2 + c3)
    assert Backstepping(c1, c2, c3, model=P_EXACT).k == pytest.approx((k1, k2, k3))


@pytest.mark.parametrize("t, y_off, v_off, dp_off", [(0.1, 2e-4, 3e-3, 2e4),
                                                    (0.7, -1e-4, -2e-3, -3e4),
                                                    (1.3, 5e-5, 1e-3, 1e4)])
def test_lyapunov_identity(t, y_off, v_off, dp_off):
    """V' from the closed-loop rhs (valve instantaneous: xs = u) equals -sum c_i e_i^2."""
    p = P_EXACT.to_array()
    traj = Sine(amplitude=0.05, frequency=0.5)
    bs = Backstepping(*C, model=P_EXACT)
    yd, vd, ad, jd = traj.evaluate(t)
    x = rest_state(P_EXACT, yd + y_off)
    x[1] = vd + v_off
    x[2] += dp_off
    x[3] -= dp_off
    a = rhs_scalar(*x, 0.0, p)[1]
    u = bs((yd, vd, ad, jd), x[0], x[2], x[3], P_EXACT.pP, P_EXACT.pT, x[1], a)
    assert 0.0 < abs(u) < 1.0  # unsaturated, so the identity must hold
    x[4] = u  # spool removed: the valve opening is the input
    xd = np.array(rhs_scalar(*x, u, p))
    xd[4] = xd[5] = 0.0

    def V(tt, xx):
        return 0.5 * sum(e * e for e in _errors(tt, xx, traj, C, p))

    h = 1e-7
    vdot = (V(t + h, x + h * xd) - V(t - h, x - h * xd)) / (2 * h)
    e1, e2, e3 = _errors(t, x, traj, C, p)
    expected = -(C[0] * e1**2 + C[1] * e2**2 + C[2] * e3**2)
    assert expected < 0
    assert vdot == pytest.approx(expected, rel=1e-5)


def test_branch_matches_sign_of_u():
    """Unsaturated u solves g3(sign u) u = w exactly, on both branches."""
    pm = P_EXACT.to_array()
    g = Backstepping(*C, model=P_EXACT).gains_array()
    k1, k2, k3 = backstepping_gains(*C)
    rng = np.random.default_rng(1)
    seen = set()
    for _ in range(200):
        y, v, a = rng.uniform(-0.1, 0.1), rng.uniform(-0.2, 0.2), rng.uniform(-5, 5)
        p1, p2 = rng.uniform(10e5, 60e5, 2)
        yd, vd, ad, jd = y + rng.normal(0, 1e-4), v + rng.normal(0, 1e-3), 0.0, 0.0
        u = backstepping_u(yd, vd, ad, jd, y, v, a, p1, p2, 71e5, 1e5, g, pm)
        if abs(u) >= 1.0:
            continue
        c1, c2, _ = C
        e1 = y - yd
        e2 = v - (vd - c1 * e1)
        e3 = a - (ad + (c1 * c1 - 1) * e1 - (c1 + c2) * e2)
        w = -f3_nb(y, v, a, p1, p2, pm) + jd - k1 * e1 - k2 * e2 - k3 * e3
        assert g3_nb(y, p1, p2, 71e5, 1e5, u, pm) * u == pytest.approx(w, rel=1e-10)
        seen.add(np.sign(u))
    assert seen == {-1.0, 1.0}


@njit(cache=True)
def _run(x, yd, n, gains, pm, p):
    err = np.empty(n)
    umax = 0.0
    for k in range(n):
        a = rhs_scalar(x[0], x[1], x[2], x[3], x[4], x[5], 0.0, p)[1]  # exact a (plant)
        u = backstepping_u(yd, 0.0, 0.0, 0.0, x[0], x[1], a, x[2], x[3], p[7], p[8], gains, pm)
        umax = max(umax, abs(u))
        advance(x, u, 1e-3, 20, p)
        err[k] = x[0] - yd
    return err, umax


@pytest.mark.parametrize("y0", [0.0, 0.05])
def test_regulation_exact_states(y0):
    P = BenchParams()
    bs = Backstepping()  # default design model: the plant with smoothed dry friction
    x = rest_state(P, y0)
    err, umax = _run(x, y0 + 1e-3, 500, bs.gains_array(), bs.model_array(), P.to_array())
    assert abs(err[0]) > 5e-4
    assert np.abs(err[-50:]).max() < 1e-7
    assert umax <= 1.0


def test_singularity_finite_and_bounded():
    P = BenchParams()
    bs = Backstepping(model=P)
    pP, pT = P.pP, P.pT
    for p1, p2 in [(pP, pT), (pT, pP), (pP + 1e3, pT - 1e3), (pP, pP), (pT, pT)]:
        for e in (-1e-3, -1e-6, 0.0, 1e-6, 1e-3):
            u = bs((0.0, 0.0, 0.0, 0.0), e, p1, p2, pP, pT, 0.0, 0.0)
            assert math.isfinite(u) and abs(u) <= 1.0
    # at chi_1 = chi_2 = 0 a tiny demand gives a small, not infinite, u (g3 floored)
    u = bs((0.0, 0.0, 0.0, 0.0), -1e-9, pP, pT, pP, pT, 0.0, 0.0)
    assert 0.0 < u < 1.0


fin = st.floats(allow_nan=False, allow_infinity=False, width=64)


@settings(max_examples=300, deadline=None)
@given(yd=fin, vd=fin, ad=fin, jd=fin, y=st.floats(-0.2, 0.2), v=fin, a=fin,
       p1=st.floats(0.0, 2e7), p2=st.floats(0.0, 2e7), pP=st.floats(0.0, 3e7),
       pT=st.floats(0.0, 3e7))
def test_random_inputs_bounded(yd, vd, ad, jd, y, v, a, p1, p2, pP, pT):
    bs = Backstepping()
    u = backstepping_u(yd, vd, ad, jd, y, v, a, p1, p2, pP, pT, bs.gains_array(),
                       bs.model_array())
    assert math.isfinite(u) and -1.0 <= u <= 1.0


def test_class_equals_njit():
    bs = Backstepping(c1=40.0, c2=300.0, c3=600.0, eps_g=0.1)
    ref = (0.01, 0.02, 0.3, -1.0)
    args = (0.0102, 40e5, 32e5, 71e5, 1e5, 0.025, 0.1)
    want = backstepping_u(*ref, args[0], args[5], args[6], *args[1:5], bs.gains_array(),
                          bs.model_array())
    assert bs(ref, *args) == want
    assert np.array_equal(bs.gains_array(), [40.0, 300.0, 600.0, 0.1])


def test_default_model_is_design_params():
    bs = Backstepping()
    assert bs.model == design_params(BenchParams())
    assert bs.model.v_tanh == pytest.approx(0.02)
    assert design_params(BenchParams(v_tanh=0.05)).v_tanh == 0.05  # never sharpens
    assert np.array_equal(bs.model_array(), bs.model.to_array())


@pytest.mark.parametrize("kw, name", [({"c1": 0.0}, "c1"), ({"c2": -1.0}, "c2"),
                                      ({"c3": math.nan}, "c3"), ({"eps_g": 0.0}, "eps_g"),
                                      ({"eps_g": 2.0}, "eps_g"), ({"c1": "a"}, "c1"),
                                      ({"model": {"M": 1.0}}, "model")])
def test_bad_parameters(kw, name):
    with pytest.raises(ValueError, match=name):
        Backstepping(**kw)
    with pytest.raises(ValueError, match="plant_params"):
        design_params("bench")

"""Tests of the linear state feedback, eq. (22) with the sign fixed."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from ehservo.control import LinearStateFeedback, default_poles, design_params, linear_u
from ehservo.plant import BenchParams, advance, linearize, rest_state, rhs_scalar

POLES = np.array([-60.0, -400.0 + 1500.0j, -400.0 - 1500.0j])


@pytest.mark.parametrize("y0", [0.0, 0.03, -0.1])
def test_eigenvalues_land_where_placed(y0):
    mp = design_params()
    lsf = LinearStateFeedback.design(mp, y0=y0, poles=POLES)
    lm = linearize(mp, y0=y0)
    ev = np.linalg.eigvals(lm.A - lm.B @ lsf.K[None, :])
    np.testing.assert_allclose(np.sort_complex(ev), np.sort_complex(POLES), rtol=1e-9)


def test_default_and_char_poly():
    mp = design_params()
    lm = linearize(mp, y0=0.0)
    lsf = LinearStateFeedback.design(mp)
    ev = np.linalg.eigvals(lm.A - lm.B @ lsf.K[None, :])
    np.testing.assert_allclose(np.sort_complex(ev), np.sort_complex(default_poles(lm)),
                               rtol=1e-9)
    w = 40.0
    cp = LinearStateFeedback.design(mp, char_poly=[1.0, 3 * w, 3 * w * w, w**3])
    np.testing.assert_allclose(np.linalg.eigvals(lm.A - lm.B @ cp.K[None, :]), -w, atol=1e-2)
    assert cp.K_y == pytest.approx(w**3 / lm.b0)
    assert cp.K_v == pytest.approx((3 * w * w - lm.a2) / lm.b0)
    assert cp.K_a == pytest.approx((3 * w - lm.a1) / lm.b0)


def test_python_control_agrees():
    control = pytest.importorskip("control")
    mp = design_params()
    lm = linearize(mp, y0=0.03)
    lsf = LinearStateFeedback.design(mp, y0=0.03, poles=POLES)
    np.testing.assert_allclose(np.asarray(control.place(lm.A, lm.B, POLES)).ravel(), lsf.K,
                               rtol=1e-6)


@njit(cache=True)
def _run(x, yd, n, gains, p):
    err = np.empty(n)
    for k in range(n):
        a = rhs_scalar(x[0], x[1], x[2], x[3], x[4], x[5], 0.0, p)[1]
        u = linear_u(yd, 0.0, 0.0, 0.0, x[0], x[1], a, gains)
        advance(x, u, 1e-3, 20, p)
        err[k] = x[0] - yd
    return err


@pytest.mark.parametrize("mode", ["paper", "tracking"])
def test_regulation_on_plant(mode):
    P = BenchParams()
    lsf = LinearStateFeedback.design(design_params(P), mode=mode)
    err = _run(rest_state(P), 1e-3, 400, lsf.gains_array(), P.to_array())
    assert abs(err[0]) > 5e-4 and np.abs(err[-50:]).max() < 1e-6


def test_modes_and_feedforward():
    lsf = LinearStateFeedback.design(mode="tracking")
    ref = (0.01, 0.1, 0.5, 2.0)
    ff = (ref[3] + lsf.a1 * ref[2] + lsf.a2 * ref[1]) / lsf.b0
    assert lsf(ref, 0.01, 0, 0, 0, 0, 0.1, 0.5) == pytest.approx(lsf.u_e + ff)
    paper = LinearStateFeedback.design()
    y, v, a = 0.0105, 0.05, -0.2
    want = paper.u_e - paper.K_y * (y - 0.01) - paper.K_v * v - paper.K_a * a
    assert paper(ref, y, 0, 0, 0, 0, v, a) == pytest.approx(want)
    assert paper((0.0, 0, 0, 0), 1.0, 0, 0, 0, 0, 0.0, 0.0) == -1.0  # saturated
    assert paper((1.0, 0, 0, 0), 0.0, 0, 0, 0, 0, 0.0, 0.0) == 1.0


def test_class_equals_njit():
    lsf = LinearStateFeedback.design(mode="tracking", poles=POLES, u_e=0.01)
    ref = (0.01, 0.02, 0.3, -1.0)
    assert lsf(ref, 0.0102, 1, 2, 3, 4, 0.025, 0.1) == linear_u(*ref, 0.0102, 0.025, 0.1,
                                                                   lsf.gains_array())
    g = lsf.gains_array()
    assert g[4] == 1.0 and np.array_equal(g[1:4], lsf.K) and np.array_equal(lsf.gains, g)


fin = st.floats(allow_nan=False, allow_infinity=False, width=64)


@settings(max_examples=200, deadline=None)
@given(r=st.tuples(fin, fin, fin, fin), y=fin, v=fin, a=fin, mode=st.sampled_from([0, 1]))
def test_random_inputs_bounded(r, y, v, a, mode):
    g = LinearStateFeedback.design().gains_array()
    g[4] = mode
    u = linear_u(*r, y, v, a, g)
    assert math.isfinite(u) and -1.0 <= u <= 1.0


@pytest.mark.parametrize("kw, match", [
    ({"K_y": 0.0, "K_v": 0.0, "K_a": 0.0}, "K_y"),
    ({"K_y": 1.0, "K_v": math.inf, "K_a": 0.0}, "K_v"),
    ({"K_y": 1.0, "K_v": 0.0, "K_a": 0.0, "u_e": 2.0}, "u_e"),
    ({"K_y": 1.0, "K_v": 0.0, "K_a": 0.0, "mode": "fast"}, "mode"),
    ({"K_y": 1.0, "K_v": 0.0, "K_a": 0.0, "b0": 0.0}, "b0"),
])
def test_bad_parameters(kw, match):
    with pytest.raises(ValueError, match=match):
        LinearStateFeedback(**kw)


@pytest.mark.parametrize("kw", [{"poles": [1.0, -2.0, -3.0]}, {"poles": [-1.0, -2.0]},
                                {"poles": [-1.0, -2.0 + 1j, -3.0 + 1j]},
                                {"char_poly": [1.0, -1.0, 1.0, 1.0]},
                                {"poles": [-1.0, -2.0, -3.0], "char_poly": [1, 6, 11, 6]},
                                {"model_params": "bench"}])
def test_bad_design(kw):
    with pytest.raises(ValueError):
        LinearStateFeedback.design(**kw)

"""The existing laws on single-rod cylinders (issue 19, ``BenchParams.area_ratio``): each law's
model identity at area ratios 1.0, 0.6 and 0.5, and tracking of a 0.6 single rod."""

import math

import numpy as np
import pytest

from ehservo.control import (
    Backstepping,
    DesiredCompensation,
    LinearStateFeedback,
    design_params,
    hydraulic_stiffness_nb,
)
from ehservo.plant import BenchParams, friction_dry_slope, linearize, rest_state, rhs_scalar
from ehservo.trajectories import (
    PAPER_QUINTIC_DISTANCE,
    PAPER_QUINTIC_DURATION,
    PAPER_SINE_AMPLITUDE,
    PAPER_SINE_FREQUENCY,
    Quintic,
    Sine,
)

RATIOS = (1.0, 0.6, 0.5)
CASES = [(0.1, 2e-4, 3e-3, 2e4), (0.7, -1e-4, -2e-3, -3e4), (1.3, 5e-5, 1e-3, 1e4)]


def _exact(ar):
    # plant == design model: near-exact orifice root (p_reg tiny) so eq. (10) holds exactly
    return BenchParams(p_reg=1.0, area_ratio=ar)


def _state(P, traj, t, y_off, v_off, dp_off):
    yd, vd, ad, jd = traj.evaluate(t)
    x = rest_state(P, yd + y_off)
    x[1] = vd + v_off
    x[2] += dp_off
    x[3] -= dp_off
    return x, (yd, vd, ad, jd)


def _vdot(V, t, x, u, p):
    """dV/dt along the closed-loop rhs with the valve instantaneous (xs = u)."""
    x = x.copy()
    x[4] = u
    xd = np.array(rhs_scalar(*x, u, p))
    xd[4] = xd[5] = 0.0
    h = 1e-7
    return (V(t + h, x + h * xd) - V(t - h, x - h * xd)) / (2 * h), x


@pytest.mark.parametrize("ar", RATIOS)
@pytest.mark.parametrize("t, y_off, v_off, dp_off", CASES)
def test_backstepping_lyapunov_identity(ar, t, y_off, v_off, dp_off):
    """Eq. (16)'s identity V' = -c1 e1^2 - c2 e2^2 - c3 e3^2 holds for unequal areas: the
    law's f3/g3 are the single-rod plant's (docs/single-rod.md)."""
    C = (30.0, 500.0, 500.0)
    P = _exact(ar)
    p = P.to_array()
    traj = Sine(amplitude=0.05, frequency=0.5)
    law = Backstepping(*C, model=P)
    x, ref = _state(P, traj, t, y_off, v_off, dp_off)

    def errors(tt, xx):
        yd, vd, ad, _ = traj.evaluate(tt)
        a = rhs_scalar(*xx[:6], 0.0, p)[1]
        e1 = xx[0] - yd
        e2 = xx[1] - (vd - C[0] * e1)
        return e1, e2, a - (ad + (C[0] ** 2 - 1.0) * e1 - (C[0] + C[1]) * e2)

    a = rhs_scalar(*x, 0.0, p)[1]
    u = law(ref, x[0], x[2], x[3], P.pP, P.pT, x[1], a)
    assert 0.0 < abs(u) < 1.0  # unsaturated, so the identity must hold
    vdot, x = _vdot(lambda tt, xx: 0.5 * sum(e * e for e in errors(tt, xx)), t, x, u, p)
    e1, e2, e3 = errors(t, x)
    expected = -(C[0] * e1**2 + C[1] * e2**2 + C[2] * e3**2)
    assert expected < 0
    assert vdot == pytest.approx(expected, rel=1e-5)


@pytest.mark.parametrize("ar", RATIOS)
@pytest.mark.parametrize("t, y_off, v_off, dp_off", CASES)
def test_desired_compensation_lyapunov_identity(ar, t, y_off, v_off, dp_off):
    """The desired-compensation identity (tests/control/test_desired_compensation.py) with
    the single rod's stiffness g2 = S^2 beta / M (1/V1 + alpha^2/V2)."""
    C, G1 = (40.0, 150.0, 250.0), 900.0
    P = _exact(ar)
    p = P.to_array()
    traj = Sine(amplitude=0.05, frequency=0.5, offset=0.02)
    law = DesiredCompensation(*C, gamma1=G1, model=P)
    x, ref = _state(P, traj, t, y_off, v_off, dp_off)

    def errors(tt, xx):
        yd, vd, ad, _ = traj.evaluate(tt)
        a = rhs_scalar(*xx[:6], 0.0, p)[1]
        e1 = xx[0] - yd
        e2 = xx[1] - (vd - C[0] * e1)
        return e1, e2, a - (ad + (C[0] ** 2 - G1) * e1 - (C[0] + C[1]) * e2)

    def V(tt, xx):
        e1, e2, e3 = errors(tt, xx)
        g2 = hydraulic_stiffness_nb(xx[0], p)
        return 0.5 * e1 * e1 + 0.5 * e2 * e2 / G1 + 0.5 * e3 * e3 / (G1 * g2)

    a = rhs_scalar(*x, 0.0, p)[1]
    u = law(ref, x[0], x[2], x[3], P.pP, P.pT, x[1], a)
    assert 0.0 < abs(u) < 1.0
    vdot, x = _vdot(V, t, x, u, p)
    e1, e2, e3 = errors(t, x)
    g2 = hydraulic_stiffness_nb(x[0], p)
    dy = 1e-6
    g2dot = (hydraulic_stiffness_nb(x[0] + dy, p) - hydraulic_stiffness_nb(x[0] - dy, p)) / (
        2 * dy) * x[1]

    def a1(v):
        return (P.b + friction_dry_slope(v, p)) / P.M

    delta = a1(x[1]) * rhs_scalar(*x, u, p)[1] - a1(ref[1]) * ref[2]
    expected = (-C[0] * e1**2 - C[1] * e2**2 / G1 - (C[2] + g2dot / (2 * g2)) * e3**2 / (G1 * g2)
                - e3 * delta / (G1 * g2))
    assert expected < 0
    assert vdot == pytest.approx(expected, rel=1e-5)


@pytest.mark.parametrize("ar", RATIOS)
@pytest.mark.parametrize("y0", [0.0, 0.05])
def test_linear_poles_on_the_single_rod_pressure_model(ar, y0):
    """Eq. (22) designed on the single rod's [y, v, a] model, closed around the plant's own
    4-state pressure linearisation (a = (A1 p1 - A2 p2 - b v) / M): the placed poles are
    there, plus the common-mode pressure's (at 0 without leakage)."""
    poles = np.array([-60.0, -400.0 + 1500.0j, -400.0 - 1500.0j])
    P = BenchParams(area_ratio=ar)
    law = LinearStateFeedback.design(P, y0=y0, poles=poles)
    pf = linearize(P, y0=y0, form="pressure")
    Ky, Kv, Ka = law.K
    # u = -Ky y - Kv v - Ka a with a = (S p1 - A2 p2 - b v) / M in pressure coordinates
    K = np.array([Ky, Kv - Ka * P.b / P.M, Ka * P.S / P.M, -Ka * P.A2 / P.M])
    ev = np.linalg.eigvals(pf.A - pf.B @ K[None, :])
    ev = ev[np.argsort(np.abs(ev))]
    assert abs(ev[0]) < 1e-6 * np.abs(poles).max()
    np.testing.assert_allclose(np.sort_complex(ev[1:]), np.sort_complex(poles), rtol=1e-8)


def test_error_sensitivity_poles_single_rod():
    """error_sensitivity (continuous) of desired compensation on a 0.6 single rod has the
    roots of the law's error polynomial (as tests/control/test_desired_compensation.py for
    the double rod)."""
    import control
    from ehservo.analysis import error_sensitivity

    plant = BenchParams(b=0.0, omega_v=2 * math.pi * 50e3, area_ratio=0.6)
    for y0 in (0.0, 0.05):
        law = DesiredCompensation(40.0, 150.0, 250.0, gamma1=900.0, model=design_params(plant))
        poles = np.sort_complex(control.poles(error_sensitivity(law, y0, params=plant,
                                                                dt=None)))
        want = np.roots(law.char_poly(y0))
        slow = poles[np.abs(poles) < 2 * np.abs(want).max()]
        np.testing.assert_allclose(np.sort_complex(slow), np.sort_complex(want), rtol=0.02)


@pytest.mark.slow
def test_single_rod_tracked_within_twice_the_double_rod():
    """Desired compensation on the typical bench as a 0.6 single rod tracks the paper's sine
    and quintic within 2x the double rod's RMS and maximum errors (seed 0, ARD)."""
    from ehservo.simulation import simulate

    sine = Sine(PAPER_SINE_AMPLITUDE, PAPER_SINE_FREQUENCY, phase=-math.pi / 2, duration=4.0)
    quintic = Quintic(PAPER_QUINTIC_DISTANCE, PAPER_QUINTIC_DURATION,
                      start=-0.5 * PAPER_QUINTIC_DISTANCE)
    for traj, duration in ((sine, 4.0), (quintic, 2.5)):
        m = {}
        for ar in (1.0, 0.6):
            r = simulate(traj, "desired_compensation", "ard", duration=duration, seed=0,
                         plant_params=BenchParams.typical_bench(area_ratio=ar),
                         metrics_from=0.5)
            m[ar] = r.metrics
        for k in ("rms_error_m", "max_abs_error_m"):
            assert m[0.6][k] <= 2.0 * m[1.0][k], (traj, k, m)

"""Tests of the servo baseline (ehservo.control.servo)."""

import math

import numpy as np
import pytest

from ehservo import simulate
from ehservo.control import Servo, design_params, get_controller
from ehservo.control.servo import servo_u
from ehservo.plant import BenchParams, linearize
from ehservo.trajectories import HoldMoveHold, Sine

SINE = Sine(0.05, 0.5, phase=-math.pi / 2, duration=10.0)


def test_gains_follow_the_stated_rule():
    mp = design_params()
    lm = linearize(mp, y0=0.0)
    law = Servo()
    assert law.K == pytest.approx(lm.a1 / 2)
    assert law.K_vu == pytest.approx(lm.b0 / lm.a2)
    assert law.T_ff == pytest.approx(lm.a1 / lm.a2 + 2 * mp.zeta_v / mp.omega_v)
    # the valve's velocity gain n R sqrt((pP - pT) / 2) / S per unit input at no load; the
    # linearisation holds gravity (load pressure), which takes 0.3 % of it
    no_load = mp.n_valves * mp.R * math.sqrt((mp.pP - mp.pT) / 2) / mp.S
    assert 0.99 * no_load < law.K_vu < no_load
    assert Servo(K=50.0).K == 50.0


def test_kernel_formula_and_saturation():
    law = Servo(K=40.0, K_vu=0.5, T_ff=1e-3, u_e=0.01)
    g = law.gains_array()
    u = servo_u(0.01, 0.05, 2.0, 99.0, 0.0099, g)
    assert u == pytest.approx(0.01 + (40.0 * 1e-4 + 0.05 + 1e-3 * 2.0) / 0.5, rel=1e-14)
    assert servo_u(0.0, 5.0, 0.0, 0.0, 0.0, g) == 1.0
    assert servo_u(0.0, -5.0, 0.0, 0.0, 0.0, g) == -1.0
    assert servo_u(0.0, math.nan, 0.0, 0.0, 0.0, g) == 0.0


@pytest.mark.parametrize("bad", [dict(K=0.0), dict(K_vu=-1.0), dict(T_ff=-1e-3), dict(u_e=2.0),
                                 dict(K=math.inf)])
def test_bad_options(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        Servo(**bad)


def test_position_sensor_only():
    """The law reads no estimate: ARD and the exact states give the same run bit for bit,
    and so do any pressures."""
    a = simulate(SINE, "servo", "ard", duration=2.0)
    b = simulate(SINE, "servo", "exact", duration=2.0)
    np.testing.assert_array_equal(a.u, b.u)
    law = Servo()
    assert law((0.01, 0.02, 0.3, 0.0), 0.0, 1e5, 7e6, 7e6, 1e5, 9.0, -9.0) == law(
        (0.01, 0.02, 0.3, 0.0), 0.0, 5e6, 2e6, 1e5, 1e5, 0.0, 0.0)
    assert get_controller("servo").cls is Servo


def test_feedforward_removes_the_velocity_lag():
    """A proportional loop alone lags by v_d / K (0.157 / 25.4 = 6.2 mm on the sine); the
    feedforward leaves a small fraction of it; the gain keeps the loop stable on the bench."""
    r = simulate(SINE, "servo", "ard")
    law = Servo()
    lag = 2 * math.pi * 0.5 * 0.05 / law.K
    assert not r.metrics["diverged"]
    assert r.metrics["max_abs_error_m"] < 0.02 * lag
    p_only = simulate(SINE, "servo", "ard", controller_options={"T_ff": 0.0, "K_vu": 1e6})
    assert p_only.metrics["max_abs_error_m"] > 0.5 * lag


def test_hold_on_typical_bench_is_stable():
    r = simulate(HoldMoveHold(0.05, 1.0, hold_before=1.0, hold_after=2.0), "servo", "ard",
                 plant_params=BenchParams.typical_bench())
    assert not r.metrics["diverged"]
    assert r.metrics["static_error_m"] < 1e-3


@pytest.mark.parametrize("ar", [1.0, 0.6, 0.5])
def test_single_rod_velocity_gains_are_the_no_load_speeds(ar):
    """Issue 19: on a single rod the defaults are the model's steady no-load speed per unit u
    each way (module docstring); the double rod keeps b0 / a2 both ways; a given K_vu is
    used both ways unless K_vu_ret is given too."""
    mp = design_params(BenchParams(area_ratio=ar))
    law = Servo(model=mp)
    if ar == 1.0:
        lm = linearize(mp)
        assert law.K_vu == law.K_vu_ret == lm.b0 / lm.a2
    else:
        assert (law.K_vu, law.K_vu_ret) == mp.velocity_capacity()
        assert law.K_vu_ret < law.K_vu  # a symmetric valve retracts a single rod slower
    assert Servo(K_vu=0.4, model=mp).K_vu_ret == 0.4
    assert Servo(K_vu=0.4, K_vu_ret=0.3, model=mp).gains_array()[-1] == 0.3
    with pytest.raises(ValueError, match="K_vu_ret"):
        Servo(K_vu_ret=0.0)


@pytest.mark.parametrize("ar", [0.6, 0.5])
def test_single_rod_steady_speed_is_linear_in_u_each_way(ar):
    """The plant itself (no friction) at constant openings from rest: the steady speed is
    u K_vu extending and u K_vu_ret retracting to 0.1 % (the pressures the force balance
    sets do not depend on u), the premise of the feedforward v_d / K_vu."""
    from scipy.integrate import solve_ivp

    from ehservo.plant import rest_state, rhs_scalar

    P = BenchParams(area_ratio=ar, F_C=0.0, F_S=0.0, b=0.0)
    law = Servo(K=1.0, model=P)  # K: any (a1 = 0 without damping); only K_vu's are used
    p = P.to_array()
    for u in (0.5, 0.2, -0.2, -0.5):
        sol = solve_ivp(lambda t, x, uu: rhs_scalar(*x, uu, p), (0.0, 0.15),
                        rest_state(P, -0.08 if u > 0 else 0.08), method="LSODA", rtol=1e-9,
                        atol=[1e-9, 1e-9, 1.0, 1.0, 1e-9, 1e-6], dense_output=True, args=(u,))
        v = sol.sol(np.linspace(0.1, 0.15, 20))[1]
        np.testing.assert_allclose(v, u * (law.K_vu if u > 0 else law.K_vu_ret), rtol=1e-3)


def test_single_rod_sine_feedforward_gains():
    """The paper's sine on the ideal bench as a 0.6 single rod (design model = bench): the
    direction's no-load speeds as velocity gains track it over 10x better (RMS) than the
    double rod's single gain b0 / a2, which is not the single rod's steady velocity gain
    (measured: 32 um against 1.33 mm RMS; the double rod: 16 um)."""
    from ehservo.trajectories import PAPER_SINE_AMPLITUDE, PAPER_SINE_FREQUENCY

    sine = Sine(PAPER_SINE_AMPLITUDE, PAPER_SINE_FREQUENCY, phase=-math.pi / 2, duration=4.0)
    P = BenchParams(area_ratio=0.6)
    mp = design_params(P)
    lm = linearize(mp)
    m = [simulate(sine, "servo", "ard", plant_params=P, model_params=mp, seed=0,
                  controller_options=o, metrics_from=0.5).metrics
         for o in ({}, {"K_vu": lm.b0 / lm.a2})]
    assert m[1]["rms_error_m"] > 10.0 * m[0]["rms_error_m"], m

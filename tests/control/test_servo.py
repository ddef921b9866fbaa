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

"""Integral action of the linear and desired-compensation laws (ehservo.control.integral)."""

import numpy as np
import pytest

from ehservo import simulate
from ehservo.control import DesiredCompensation, LinearStateFeedback
from ehservo.control.integral import integral_u
from ehservo.plant import BenchParams
from ehservo.trajectories import HoldMoveHold

QUINTIC = HoldMoveHold(0.05, 1.0, hold_before=1.0, hold_after=2.0)


def test_clamp_and_conditional_integration():
    st = np.zeros(1)
    integ = np.array([100.0, 0.02])
    for _ in range(1000):  # e < 0 integrates upwards until the clamp
        u = integral_u(0.1, -1e-3, st, integ, 1e-3)
    assert st[0] == 0.02 and u == pytest.approx(0.12)
    st[0] = 0.01
    u = integral_u(1.0, -1e-3, st, integ, 1e-3)  # saturated, increment pushes further: frozen
    assert u == 1.0 and st[0] == 0.01
    u = integral_u(1.0, 1e-3, st, integ, 1e-3)  # saturated, increment pulls back: integrates
    assert st[0] == pytest.approx(0.01 - 1e-4)
    st[0] = 0.0
    assert integral_u(-1.0, 1e-3, st, integ, 1e-3) == -1.0 and st[0] == 0.0


def test_default_is_off_and_bit_identical():
    """k_i = 0 (default): the run is the law's without integral, bit for bit."""
    tb = BenchParams.typical_bench()
    a = simulate(QUINTIC, "desired_compensation", "ard", plant_params=tb, duration=2.0)
    b = simulate(QUINTIC, "desired_compensation", "ard", plant_params=tb, duration=2.0,
                 controller_options={"k_i": 0.0, "u_i_max": 0.3})
    np.testing.assert_array_equal(a.y, b.y)
    assert a.estimates == {} and b.estimates == {}


def _final_hold_mean(r):
    return float(np.mean((r.y - r.y_ref)[r.t >= 2.2]))  # after the move (ends at 2 s) + 0.2 s


@pytest.mark.parametrize("law", ["desired_compensation", "linear"])
def test_integral_removes_the_null_bias_error(law):
    """Typical bench (0.72 % null bias): the mean error of the quintic's final hold (-72 um
    for both laws: the bias over the position gain) drops below 5 um. The linear law (no
    feedforward, 2 mm behind during the move) winds the integral up during the move and needs
    k_i = 1000 /(m s) to have it back within the 1 s of the hold (300 leaves +32 um)."""
    tb = BenchParams.typical_bench()
    ref = simulate(QUINTIC, law, "ard", plant_params=tb)
    k_i = 300.0 if law == "desired_compensation" else 1000.0
    r = simulate(QUINTIC, law, "ard", plant_params=tb, controller_options={"k_i": k_i})
    assert not r.metrics["diverged"]
    assert _final_hold_mean(ref) < -50e-6
    assert abs(_final_hold_mean(r)) < 5e-6


def test_options_are_checked():
    with pytest.raises(ValueError, match="k_i"):
        DesiredCompensation(k_i=-1.0)
    with pytest.raises(ValueError, match="u_i_max"):
        LinearStateFeedback.design(k_i=1.0, u_i_max=0.0)
    assert "k_i" in repr(LinearStateFeedback.design(k_i=2.0))

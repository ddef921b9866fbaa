"""Estimator faults and whole-run metrics in ``simulate`` (issue 20, item 3)."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from ehservo.plant import BenchParams
from ehservo.simulation import METRIC_NAMES, simulate
from ehservo.simulation.faults import (
    ESTIMATOR_MARGIN,
    estimator_bounds,
    estimator_bounds_by_direction,
    estimator_fault,
)
from ehservo.trajectories import Sine


def _sine(duration=2.0):
    return Sine(0.05, 0.5, phase=-math.pi / 2, duration=duration)


def test_bounds_from_the_datasheet():
    """v_max: 2 valves of 19 l/min at 35 bar per land, at 70.9 bar over the annulus of a
    50/30 mm piston; a_max: 70.9 bar on that annulus plus breakaway friction and gravity on
    5.9 kg."""
    v_max, a_max = estimator_bounds(BenchParams())
    area = math.pi / 4 * (0.05**2 - 0.03**2)
    assert v_max == pytest.approx(2 * 19e-3 / 60 * math.sqrt(70.9 / 35) / area, rel=1e-12)
    assert a_max == pytest.approx((70.9e5 * area + 60.0 + 5.9 * 9.81) / 5.9, rel=1e-12)


def test_a_good_run_has_no_fault_and_its_estimates_stay_far_inside():
    r = simulate(_sine(), "backstepping", "ard")
    assert tuple(r.metrics) == METRIC_NAMES
    assert r.metrics["estimator_fault"] is False and r.estimator_fault is None
    v_max, a_max = estimator_bounds(BenchParams())
    assert np.abs(r.v_hat).max() < 0.5 * v_max and np.abs(r.a_hat).max() < 0.5 * a_max


def test_an_injected_fault_is_found_at_its_tick():
    """The issue's case: an estimate of 7.3e6 m/s in an otherwise fine run is flagged."""
    r = simulate(_sine(), "backstepping", "ard")
    for col, value, word in (("v_hat", 7.3e6, "v_hat"), ("a_hat", 1.3e9, "a_hat")):
        v, a = r.v_hat.copy(), r.a_hat.copy()
        (v if col == "v_hat" else a)[1234] = value
        m, reason = estimator_fault(r.t, v, a, BenchParams())
        assert m == {"estimator_fault": True, "estimator_fault_at_s": r.t[1234]}
        assert word in reason and f"{r.t[1234]:.4g} s" in reason
    # NaN is a fault too; ticks after `completed` are not looked at
    v = r.v_hat.copy()
    v[1500] = np.nan
    assert estimator_fault(r.t, v, r.a_hat, BenchParams())[0]["estimator_fault_at_s"] == r.t[1500]
    assert not estimator_fault(r.t, v, r.a_hat, BenchParams(), completed=1500)[0][
        "estimator_fault"]
    # just inside the margin is no fault
    v_max = estimator_bounds(BenchParams())[0]
    v = r.v_hat.copy()
    v[100] = 0.99 * ESTIMATOR_MARGIN * v_max
    assert not estimator_fault(r.t, v, r.a_hat, BenchParams())[0]["estimator_fault"]


def test_a_noisy_estimator_in_the_loop_is_flagged_although_the_loop_did_not_diverge():
    """Levant with L = 1e8 m/s^3 (far beyond the signal's jerk) amplifies the noise to
    ~10 m/s: the loop stays within the stroke (diverged False), the fault says why."""
    r = simulate(_sine(), "backstepping", "levant", differentiator_options={"L": 1e8})
    m = r.metrics
    assert m["diverged"] is False
    assert m["estimator_fault"] is True and 0.0 <= m["estimator_fault_at_s"] < 0.1
    assert "velocity the valves can drive" in r.estimator_fault


def test_whole_run_error_sees_what_the_window_hides():
    """Start 20 mm off the reference: the transient is outside the 1 s window, inside the
    whole-run maximum."""
    from ehservo.plant import rest_state

    plant = BenchParams()
    x0 = rest_state(plant, 0.02 - 0.05)   # the sine starts at -50 mm
    r = simulate(_sine(), "backstepping", "ard", x0=x0)
    m = r.metrics
    assert m["max_abs_error_whole_m"] == pytest.approx(np.abs(r.error).max())
    assert m["max_abs_error_whole_m"] >= 0.019 > 10 * m["max_abs_error_m"]


def test_cli_run_exits_with_the_diverged_status_on_a_fault(tmp_path):
    out = tmp_path / "o"
    r = subprocess.run([sys.executable, "-m", "ehservo.cli", "run", "--differentiator",
                        "levant", "--L", "1e8", "--duration", "2", "--out", str(out)],
                       capture_output=True, text=True, timeout=300)
    from ehservo.cli._common import EXIT_DIVERGED

    assert r.returncode == EXIT_DIVERGED, r.stdout + r.stderr
    assert "ESTIMATOR FAULT" in r.stderr and "Traceback" not in r.stderr
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["metrics"]["estimator_fault"] is True
    assert doc["estimator_fault"].startswith("estimator fault at t = ")


def test_single_rod_bounds_by_direction():
    """Issue 19: a single rod's filling chamber is A1 extending, A2 = 0.6 A1 retracting, so the
    speed bound retracting is 1/0.6 times the extending one; the force bound each way is one
    chamber at supply, the other at the cavitation floor. The double rod's pairs are equal and
    bit-identical to the symmetric formulas."""
    P = BenchParams(area_ratio=0.6)
    (v_ext, v_ret), (a_pos, a_neg) = estimator_bounds_by_direction(P)
    q = P.n_valves * P.R * math.sqrt(P.pP - P.p_min)
    assert v_ext == pytest.approx(q / P.S, rel=1e-12)
    assert v_ret == pytest.approx(q / (0.6 * P.S), rel=1e-12)
    extra = P.F_S + P.M * abs(P.g_y)
    assert a_pos == pytest.approx((P.S * P.pP - 0.6 * P.S * P.p_min + extra) / P.M, rel=1e-12)
    assert a_neg == pytest.approx((0.6 * P.S * P.pP - P.S * P.p_min + extra) / P.M, rel=1e-12)
    assert estimator_bounds(P) == (v_ret, a_pos)
    (ve, vr), (ap, an) = estimator_bounds_by_direction(BenchParams())
    assert ve == vr and ap == an and estimator_bounds(BenchParams()) == (ve, ap)


def test_single_rod_fault_is_judged_by_direction():
    """On the 0.6 single rod a speed 1.2 x the margin of the extending bound is a fault
    extending and none retracting (below the retracting bound's margin, 1.67 x)."""
    P = BenchParams(area_ratio=0.6)
    (v_ext, v_ret), (a_pos, a_neg) = estimator_bounds_by_direction(P)
    t = np.arange(10) * 1e-3
    a = np.zeros(10)
    v = np.zeros(10)
    v[3] = -1.2 * ESTIMATOR_MARGIN * v_ext
    assert -v[3] < ESTIMATOR_MARGIN * v_ret
    assert estimator_fault(t, v, a, P)[0]["estimator_fault"] is False
    v[5] = -v[3]
    m, reason = estimator_fault(t, v, a, P)
    assert m["estimator_fault_at_s"] == t[5] and "extending" in reason
    v[:] = 0.0
    a[4] = -1.01 * ESTIMATOR_MARGIN * a_neg  # below the downward bound, above the upward's
    assert a_neg < a_pos
    m, reason = estimator_fault(t, v, a, P)
    assert m["estimator_fault_at_s"] == t[4] and "downwards" in reason
    a[4] = 1.01 * ESTIMATOR_MARGIN * a_neg
    assert estimator_fault(t, v, a, P)[0]["estimator_fault"] is False


@pytest.mark.parametrize("ar", [1.0, 0.6, 0.5])
def test_full_opening_from_rest_no_load_speed_and_bounds(ar):
    """The plant itself at u = +1 and u = -1 from rest (no friction, gravity only): the steady
    speed is velocity_capacity's derivation of the module docstring (the no-load speed,
    different each way on a single rod) to 0.1 %, below the direction's bound; the start-up
    overshoot (no damping here) stays inside the margin of that bound."""
    from scipy.integrate import solve_ivp

    from ehservo.plant import rest_state, rhs_scalar

    P = BenchParams(area_ratio=ar, F_C=0.0, F_S=0.0, b=0.0)
    p = P.to_array()
    cap = P.velocity_capacity()
    v_bound = estimator_bounds_by_direction(P)[0]
    for u, y0, want, bound in ((1.0, -0.12, cap[0], v_bound[0]),
                               (-1.0, 0.12, cap[1], v_bound[1])):
        sol = solve_ivp(lambda t, x, uu: rhs_scalar(*x, uu, p), (0.0, 0.12), rest_state(P, y0),
                        method="LSODA", rtol=1e-9, atol=[1e-9, 1e-9, 1.0, 1.0, 1e-9, 1e-6],
                        dense_output=True, args=(u,))
        v_end = u * sol.sol(np.linspace(0.06, 0.12, 20))[1]
        np.testing.assert_allclose(v_end, want, rtol=1e-3)
        assert want < bound
        assert np.abs(sol.y[1]).max() <= ESTIMATOR_MARGIN * bound
    if ar < 1.0:  # a symmetric valve extends a single rod faster than it retracts it
        assert cap[1] < cap[0]

"""Feasibility and health warnings of simulate (ehservo.simulation.health)."""

import math
import warnings

import numpy as np
import pytest

from ehservo import simulate
from ehservo.plant import BenchParams
from ehservo.simulation import HEALTH_METRIC_NAMES, METRIC_NAMES, HealthWarning
from ehservo.simulation.health import valve_velocity_limit
from ehservo.trajectories import HoldMoveHold, Sine


def test_paper_runs_are_healthy():
    with warnings.catch_warnings():
        warnings.simplefilter("error", HealthWarning)
        for law in ("backstepping", "desired_compensation", "adaptive_robust", "servo"):
            r = simulate(Sine(0.05, 0.5, phase=-math.pi / 2), law, "ard", duration=2.0)
            assert all(r.metrics[k] == 0 for k in HEALTH_METRIC_NAMES)
    assert tuple(r.metrics) == METRIC_NAMES


def test_supply_sensor_clipping_is_reported():
    """The issue's case: a 141 bar supply on the 100 bar sensor clips on every tick."""
    with pytest.warns(HealthWarning, match=r"supply pressure pP sensor reading outside its "
                                           r"range .* \(clipped\) at 2001 tick\(s\) from t = 0 s"):
        r = simulate(Sine(0.05, 0.5), "desired_compensation", "ard", duration=2.0,
                     plant_params=BenchParams(pP=141e5))
    assert r.metrics["sensor_clipped_ticks"] == r.t.size


def test_reference_outside_the_stroke():
    P = BenchParams()
    tr = HoldMoveHold(0.2, 1.0, hold_before=0.2, hold_after=0.5)  # 0 -> 0.2 m: past l / 2
    with pytest.warns(HealthWarning, match=r"reference position y_d outside the stroke") as rec:
        r = simulate(tr, "servo", "ard")
    t_first = float(r.t[np.argmax(np.abs(r.y_ref) > 0.5 * P.l)])
    assert any(f"from t = {t_first:.4g} s" in str(w.message) for w in rec)
    assert r.metrics["ref_outside_stroke_ticks"] == int(np.sum(np.abs(r.y_ref) > 0.5 * P.l)) > 0


def test_reference_faster_than_the_valve():
    P = BenchParams()
    vmax = valve_velocity_limit(P)
    assert vmax == pytest.approx(P.n_valves * P.R * math.sqrt((P.pP - P.pT) / 2) / P.S)
    tr = Sine(0.02, 5.0)  # 0.63 m/s peak
    with pytest.warns(HealthWarning, match=r"reference velocity v_d faster than the valve"):
        r = simulate(tr, "servo", "ard", duration=1.5)
    assert r.metrics["ref_too_fast_ticks"] == int(np.sum(np.abs(r.v_ref) > vmax)) > 0


def test_sensor_units_come_from_the_declarations():
    from ehservo.fields import field_unit
    from ehservo.plant import BenchParams
    from ehservo.plant.sensors import SENSOR_CHANNELS
    from ehservo.simulation.result import SimulationResult, signal_unit

    assert {k: signal_unit(k) for k in SENSOR_CHANNELS} == {
        "y": field_unit(SimulationResult, "y"), "p1": field_unit(SimulationResult, "p1"),
        "p2": field_unit(SimulationResult, "p2"), "pP": field_unit(BenchParams, "pP"),
        "pT": field_unit(BenchParams, "pT")}
    assert signal_unit("j_d") == field_unit(SimulationResult, "jerk_ref") == "m/s^3"
    with pytest.raises(KeyError, match="no_such"):
        signal_unit("no_such")

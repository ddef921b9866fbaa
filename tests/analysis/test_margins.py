"""ehservo.analysis.margins: the sampled loop broken at the valve input."""

import numpy as np
import pytest

from ehservo import simulate
from ehservo.analysis import error_sensitivity, margins, margins_table
from ehservo.analysis.margins import _freq, _loop
from ehservo.control import design_params
from ehservo.plant import BenchParams
from ehservo.trajectories import HoldMoveHold

P = BenchParams()


def _radius_scaled(controller, y0, k, delay=0):
    Ao, Bo, Co = _loop(controller, y0, P, None, delay, 1e-3, None, False)
    return float(np.max(np.abs(np.linalg.eigvals(Ao - k * np.outer(Bo, Co)))))


@pytest.mark.parametrize("controller, y0, delay", [("desired_compensation", 0.0, 0),
                                                   ("desired_compensation", 0.1, 0),
                                                   ("backstepping", 0.0, 0),
                                                   ("servo", 0.0, 1),
                                                   ("adaptive_robust", 0.05, 0)])
def test_gain_margin_puts_a_pole_on_the_unit_circle(controller, y0, delay):
    """Scaling the loop gain by the gain margin (from the frequency response) puts a
    closed-loop pole on the unit circle (from the eigenvalues); a little less keeps them all
    inside, a little more puts one outside."""
    m = margins(controller, y0, delay=delay)
    assert m["pole_radius"] < 1.0
    k = 10 ** (m["gain_margin_db"] / 20)
    assert k > 1.0
    assert _radius_scaled(controller, y0, k, delay) == pytest.approx(1.0, abs=1e-7)
    assert _radius_scaled(controller, y0, 0.99 * k, delay) < 1.0
    assert _radius_scaled(controller, y0, 1.01 * k, delay) > 1.0


def test_phase_margin_at_the_gain_crossover_and_the_modulus_margin():
    m = margins("desired_compensation", 0.0)
    Ao, Bo, Co = _loop("desired_compensation", 0.0, P, None, 0, 1e-3, None, False)
    w = 2 * np.pi * m["phase_margin_hz"] * 1e-3
    L = _freq(Ao, Bo, Co, np.array([w]))[0]
    assert abs(L) == pytest.approx(1.0, rel=1e-9)
    assert 180 + np.degrees(np.angle(L)) == pytest.approx(m["phase_margin_deg"], rel=1e-9)
    # the modulus margin bounds |1 + L| from below on any frequency
    ws = np.pi * np.random.default_rng(0).random(2000)
    assert np.min(np.abs(1 + _freq(Ao, Bo, Co, ws))) >= m["modulus_margin"] - 1e-9


def test_closed_loop_is_error_sensitivitys():
    """Without delay the closed-loop poles are those of error_sensitivity's sampled loop."""
    sys = error_sensitivity("desired_compensation", 0.1)
    r = np.max(np.abs(np.linalg.eigvals(np.asarray(sys.A))))
    assert margins("desired_compensation", 0.1)["pole_radius"] == pytest.approx(r, rel=1e-12)


def test_issue_numbers_of_desired_compensation_and_eq16():
    """The issue's measurements: desired compensation 16.7 dB / 27 deg (295 Hz) at mid-stroke,
    unstable at 0.15 m and with a one-sample delay; eq. (16) 1.67 dB at 15 Hz."""
    m = margins("desired_compensation", 0.0)
    assert m["gain_margin_db"] == pytest.approx(16.7, abs=0.1)
    assert m["phase_margin_deg"] == pytest.approx(27, abs=0.5)
    assert m["phase_margin_hz"] == pytest.approx(295, abs=2)
    assert margins("desired_compensation", 0.15)["pole_radius"] > 1.0
    assert margins("desired_compensation", 0.0, delay=1)["pole_radius"] > 1.0
    b = margins("backstepping", 0.0)
    assert b["gain_margin_db"] == pytest.approx(1.67, abs=0.02)
    assert b["gain_margin_hz"] == pytest.approx(15.0, abs=0.5)


def test_servo_default_gain_keeps_modulus_margin():
    """The servo's gain rule (K = a1 / 2) keeps a modulus margin >= 0.5 over |y| <= 0.15 m,
    with and without a one-sample delay."""
    for y0 in (-0.15, -0.1, 0.0, 0.1, 0.15):
        for d in (0, 1):
            m = margins("servo", y0, delay=d)
            assert m["pole_radius"] < 1.0 and m["modulus_margin"] >= 0.5, (y0, d, m)


def test_eq16_limit_cycle_onset_from_its_gain_margin():
    """Eq. (16) divides by the model's g3, so a model valve gain R_m scales its loop by R / R_m:
    the gain margin at mid-stroke predicts a limit cycle below R_m / R = 10^(-GM / 20). The
    simulated onset (exact states, hold at mid-stroke after a 2 mm move; limit cycle: the
    position's peak-to-peak over the last second above 100 um, against < 25 um without) is
    within 10 % of it."""
    pred = 10 ** (-margins("backstepping", 0.0)["gain_margin_db"] / 20)
    tr = HoldMoveHold(0.002, 0.3, hold_before=0.2, hold_after=3.0, start=-0.001)

    def cycles(ratio):
        r = simulate(tr, "backstepping", "exact",
                     model_params=design_params(P).replace(R=ratio * P.R))
        w = r.t >= r.t[-1] - 1.0
        return np.ptp(r.y[w]) > 100e-6

    lo, hi = 0.6, 1.0  # cycles at lo, not at hi
    assert cycles(lo) and not cycles(hi)
    for _ in range(6):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if cycles(mid) else (lo, mid)
    onset = 0.5 * (lo + hi)
    assert abs(onset / pred - 1.0) < 0.10, (onset, pred)


def test_table():
    df = margins_table("servo", positions=(0.0, 0.1), errors={"nominal": {}, "R low": {"R": 0.8}},
                       delays=(0, 1))
    assert len(df) == 8
    assert {"error", "y0_m", "delay", "gain_margin_db", "modulus_margin",
            "pole_radius"} <= set(df.columns)
    # the servo divides by K_vu built on the model's R: R_m = 0.8 R scales its loop by 1.25
    a = df[(df.error == "nominal") & (df.y0_m == 0.0) & (df.delay == 0)].iloc[0]
    b = df[(df.error == "R low") & (df.y0_m == 0.0) & (df.delay == 0)].iloc[0]
    assert a.gain_margin_db - b.gain_margin_db == pytest.approx(20 * np.log10(1.25), abs=1e-6)


def test_bad_arguments():
    with pytest.raises(ValueError, match="delay"):
        margins("servo", 0.0, delay=-1)
    with pytest.raises(TypeError, match="plant_params"):
        margins("servo", 0.0, plant_params={})


@pytest.mark.parametrize("area_ratio", [1.0, 0.6])
def test_pole_radius_equals_error_sensitivity_loop_single_rod_too(area_ratio):
    """The loop broken at the valve input closes into error_sensitivity's loop: same largest
    pole, for the double rod and a 0.6 single rod (the pressures' share of the force
    balance, (1 + area_ratio) S, in both)."""
    from ehservo.analysis import error_sensitivity

    plant = BenchParams.typical_bench(area_ratio=area_ratio)
    for law in ("desired_compensation", "backstepping"):
        m = margins(law, 0.02, plant_params=plant)
        sys = error_sensitivity(law, 0.02, params=plant)
        assert m["pole_radius"] == pytest.approx(float(np.max(np.abs(sys.poles()))), rel=1e-9)

"""ehservo.identify.fit (issue 19) on a simulated log: accuracy on one bench, input checks."""

import numpy as np
import pytest

from ehservo.identify import FITTABLE, fit
from ehservo.plant import BenchParams, natural_frequency


def _log(n=3000):
    t = np.arange(n) * 1e-3
    return {"t": t, "u": 0.01 * np.sin(7 * t), "y": 0.01 * np.sin(3 * t),
            "p1": 36e5 + 1e5 * np.sin(5 * t), "p2": 35e5 - 1e5 * np.sin(5 * t)}


@pytest.mark.parametrize("change, match", [
    (lambda d: d.pop("p1"), "no column 'p1'"),
    (lambda d: d.__setitem__("y", np.zeros(3000)), "'y' is constant"),
    (lambda d: d["u"].__setitem__(7, np.inf), "'u' has non-finite"),
    (lambda d: d["t"].__setitem__(9, 0.0), "'t' must be strictly increasing"),
    (lambda d: d.__setitem__("p2", np.ones(10)), "'p2' has 10 rows"),
])
def test_log_checks_name_the_column(change, match):
    d = _log()
    change(d)
    with pytest.raises(ValueError, match=match):
        fit(d, BenchParams())


def test_option_checks():
    with pytest.raises(ValueError, match="unknown key"):
        fit(_log(), {"beta_x": 1.0})
    with pytest.raises(ValueError, match="fit must name"):
        fit(_log(), None, fit=("gamma",))
    with pytest.raises(ValueError, match="2000"):
        fit(_log(1000), None)
    with pytest.raises(ValueError, match="at least 4"):
        fit(_log(), None, window=1.0)
    assert set(FITTABLE) == {"R", "null_bias", "K_c0", "beta", "F_C", "F_S", "b"}


@pytest.mark.slow
def test_fit_recovers_a_single_rod_bench():
    """The tutorial's case: a 0.6 single rod with beta, R, null bias and friction 15-30 %
    off the datasheet values, a shortened plan, 3x sensor noise. The issue's accuracy
    criteria hold for it (R 2 %, null bias 0.05 % of rated, hydraulic frequency 3 %, F_C
    10 %, b 20 %), and the held-out position score is within 2 noise RMS."""
    from ehservo.control import design_params
    from ehservo.identify import experiment
    from ehservo.plant import SensorParams
    from ehservo.simulation import simulate

    known = BenchParams.typical_bench(area_ratio=0.6)
    true = known.replace(beta=1.2 * known.beta, R=0.85 * known.R,
                         null_bias=1.3 * known.null_bias, F_C=1.2 * known.F_C,
                         b=0.8 * known.b)
    plan = experiment(known, n_speeds=3, n_holds=3, chirp_time=8.0)
    r = simulate(plan, "desired_compensation", "ard", plant_params=true, seed=0,
                 model_params=design_params(known),
                 sensor_params=SensorParams(y_noise=30e-6, p_acc=0.003))
    res = fit({"t": r.t, "u": r.u, "y": r.y_meas, "p1": r.p1_meas, "p2": r.p2_meas}, known)
    e = res.estimates
    assert e["R"] == pytest.approx(true.R, rel=0.02)
    assert abs(e["null_bias"] - true.null_bias) < 5e-4
    assert natural_frequency(res.params, 0.03) == pytest.approx(natural_frequency(true, 0.03),
                                                                rel=0.03)
    assert e["F_C"] == pytest.approx(true.F_C, rel=0.10)
    assert e["b"] == pytest.approx(true.b, rel=0.20)
    assert res.validation["score"] < 2.0
    for k, (lo, hi) in res.intervals.items():
        assert lo <= e[k] <= hi
    assert res.params.area_ratio == 0.6 and res.params.S == known.S
    # the valve is symmetric: the per-direction equation-error gains agree
    assert res.directional["R_extend"] == pytest.approx(res.directional["R_retract"], rel=0.03)

"""The sampled-data closed loop: plumbing, what the controllers see, and the issue's claims."""

import math
from dataclasses import replace

import numpy as np
import pytest

from ehservo import simulate
from ehservo.control import LinearStateFeedback, design_params, linear_u
from ehservo.differentiators import ARD, CentralDifference
from ehservo.experiments import paper_trajectories
from ehservo.experiments.studies import LAWS, MISMATCH_CASES
from ehservo.plant import BenchParams, SensorParams
from ehservo.simulation import METRIC_NAMES
from ehservo.trajectories import Sine

PERFECT = SensorParams(y_noise=0.0, p_acc=0.0, pP_acc=0.0, pT_acc=0.0, adc_bits=40)
TRAJ = paper_trajectories(quick=True)


def _ideal_plant():
    """A bench the design model describes: valve 20x faster than the bench's, orifice
    square root not regularised (the model's chi of eq. (10) is the exact root)."""
    return replace(BenchParams(), omega_v=2 * math.pi * 20e3, rate_v=1e7, p_reg=1.0)


def test_plumbing_perfect_measurements_and_matching_model():
    """Noise-free sensors, the controller's model = the plant, the ARD in the loop: as the
    control period shrinks the sampled loop approaches the continuous design and the error
    on the sine goes to zero (below 10 um at 20 kHz; about first order in dt)."""
    p = _ideal_plant()
    tr = Sine(0.05, 0.5, phase=-math.pi / 2, duration=3.0)
    errs = {}
    for dt in (1e-4, 5e-5):
        r = simulate(tr, "backstepping", "ard", sensor_params=PERFECT, plant_params=p,
                     model_params=p, dt=dt, n_sub=int(round(dt / 5e-6)))
        errs[dt] = r.metrics
        assert not r.metrics["diverged"]
    assert errs[5e-5]["max_abs_error_m"] < 10e-6
    assert errs[5e-5]["mean_abs_error_m"] < 0.7 * errs[1e-4]["mean_abs_error_m"]


def test_controller_sees_only_measurements_and_estimates():
    """The recorded input is the control law applied to the recorded measured position and
    the estimates (no true velocity or acceleration), and the estimates are the
    differentiator run on the measured position alone."""
    law = LinearStateFeedback.design(design_params(BenchParams()))
    tr = TRAJ["sine"]
    for delay in (False, True):
        r = simulate(tr, law, "ard", seed=3, delay=delay)
        z = ARD(1e-3).run(r.y_meas)
        np.testing.assert_array_equal(z[:, 1], r.v_hat)
        np.testing.assert_array_equal(z[:, 2], r.a_hat)
        g = law.gains_array()
        u = np.array([linear_u(r.y_ref[k], r.v_ref[k], r.a_ref[k], r.jerk_ref[k], r.y_meas[k],
                               r.v_hat[k], r.a_hat[k], g) for k in range(r.t.size)])
        if delay:
            np.testing.assert_array_equal(r.u[1:], u[:-1])
            assert r.u[0] == 0.0
        else:
            np.testing.assert_array_equal(r.u, u)
    rc = simulate(tr, law, "central", seed=3)
    np.testing.assert_array_equal(CentralDifference(1e-3).run(rc.y_meas)[:, 1], rc.v_hat)


def test_runs_repeat_exactly_with_a_seed():
    a = simulate(TRAJ["quintic"], "backstepping", "ard", seed=7)
    b = simulate(TRAJ["quintic"], "backstepping", "ard", seed=7)
    c = simulate(TRAJ["quintic"], "backstepping", "ard", seed=8)
    np.testing.assert_array_equal(a.y, b.y)
    assert not np.array_equal(a.y_meas, c.y_meas)


def test_metrics_names_and_static_error_window():
    rs = simulate(TRAJ["sine"], "linear", "ard")
    rq = simulate(TRAJ["quintic"], "linear", "ard")
    assert tuple(rs.metrics) == METRIC_NAMES
    assert rs.metrics["static_error_m"] is None  # no hold after a motion
    hold = TRAJ["quintic"].hold_mask(rq.t, settle=0.2)
    assert rq.metrics["static_error_m"] == pytest.approx(np.mean(np.abs(rq.error[hold])))
    for m in (rs.metrics, rq.metrics):
        assert all(v is None or isinstance(v, bool) or math.isfinite(v) for v in m.values())
    tv = np.sum(np.abs(np.diff(rs.u[rs.t >= 1.0]))) / (rs.t[-1] - 1.0)
    assert rs.metrics["u_total_variation_per_s"] == pytest.approx(tv)


def test_divergence_is_flagged_not_hidden():
    """A destabilising design (negative velocity feedback gain: positive feedback) drives the
    piston into an end stop; that is reported as diverged, with finite metrics."""
    law = LinearStateFeedback(K_y=100.0, K_v=-50.0, K_a=0.0)
    r = simulate(TRAJ["sine"], law, "ard")
    assert r.metrics["diverged"]
    assert all(v is None or isinstance(v, bool) or math.isfinite(v)
               for v in r.metrics.values())


@pytest.mark.parametrize("controller", ["linear", "backstepping"])
def test_ard_chatters_less_than_central_difference(controller):
    tr = paper_trajectories()["sine"]
    ard = simulate(tr, controller, "ard").metrics
    cd = simulate(tr, controller, "central").metrics
    assert ard["u_total_variation_per_s"] < cd["u_total_variation_per_s"]
    assert ard["acc_rms_error"] < cd["acc_rms_error"]


def test_backstepping_tracks_the_sine_better_than_linear():
    tr = paper_trajectories()["sine"]
    lin = simulate(tr, "linear", "ard").metrics
    bs = simulate(tr, "backstepping", "ard").metrics
    assert bs["mean_abs_error_m"] < lin["mean_abs_error_m"]


MISMATCH = MISMATCH_CASES  # the cases ehservo paper reports


@pytest.fixture(scope="module")
def nominal_max_error():
    return {(c, n): simulate(paper_trajectories()[n], c, "ard").metrics["max_abs_error_m"]
            for c in LAWS for n in ("sine", "quintic")}


@pytest.mark.parametrize("controller", LAWS)
@pytest.mark.parametrize("case", sorted(MISMATCH))
def test_robust_to_20_percent_model_errors(controller, case, nominal_max_error):
    """Both loops stay stable with the controller's model 20 % off. With beta or friction
    off, the error at most doubles; a valve-gain (R) error shifts the backstepping law's
    feedforward and loop gain by 20-25 %: stability only is asserted there (the errors are
    reported by ``ehservo paper``). The desired-compensation law's feedforward also scales
    with 1/R: its error grows to |1 - R_m/R| v_d / c1 (0.63 mm on the sine), which
    tests/simulation/test_desired_compensation_loop.py checks; stability only here."""
    plant = BenchParams()
    model = replace(design_params(plant), **MISMATCH[case](plant))
    for name in ("sine", "quintic"):
        m = simulate(paper_trajectories()[name], controller, "ard",
                     model_params=model).metrics
        assert not m["diverged"], (name, m)
        if not (controller != "linear" and "R" in MISMATCH[case](plant)):
            assert m["max_abs_error_m"] <= 2.0 * nominal_max_error[(controller, name)], m


def test_backstepping_with_exact_states_does_not_chatter():
    """The default gains must work with the true states too (not only behind the ARD's
    low-pass): tracking the paper's sine with the plant's v and a fed to the law."""
    m = simulate(paper_trajectories()["sine"], "backstepping", "exact").metrics
    assert not m["diverged"]
    assert m["u_total_variation_per_s"] < 2.0  # a chattering loop shows hundreds
    assert m["max_abs_error_m"] < 0.2e-3


def test_result_to_pandas_and_plot(tmp_path):
    r = simulate(TRAJ["quintic"], "backstepping", "ard")
    pytest.importorskip("pandas")
    df = r.to_pandas()
    assert list(df.columns)[:3] == ["y_ref", "y", "y_meas"] and len(df) == r.t.size
    assert df.attrs["units"]["v_hat"] == "m/s" and df.attrs["units"]["t"] == "s"
    assert df.attrs["metrics"] == r.metrics and df.attrs["config"]["dt_s"] == 1e-3
    named = r.to_pandas(units_in_names=True)
    assert named.index.name == "t [s]" and "a_hat [m/s^2]" in named.columns
    np.testing.assert_array_equal(named["p1 [Pa]"].to_numpy(), r.p1)
    r.plot(tmp_path / "r.png")
    assert (tmp_path / "r.png").stat().st_size > 10_000


def test_bad_arguments_raise_clear_errors():
    with pytest.raises(ValueError, match="unknown controller"):
        simulate(TRAJ["sine"], "pid")
    with pytest.raises(ValueError, match="differentiator_options"):
        simulate(TRAJ["sine"], "linear", "levant")
    with pytest.raises(ValueError, match="no acceleration"):
        simulate(TRAJ["sine"], "linear", CentralDifference(1e-3, order=1))
    with pytest.raises(ValueError, match="duration"):
        simulate(TRAJ["sine"], "linear", duration=-1.0)


def test_linear_law_error_matches_its_transfer_function():
    """The paper-form linear law lags a sine by its closed-loop error transfer function
    1 - b0 K_y / D(s); the simulated nonlinear loop with sensors and the ARD must land on
    that linear prediction."""
    from ehservo.experiments.discussion import linear_sine_error_prediction

    law = LinearStateFeedback.design(design_params(BenchParams()))
    pred = linear_sine_error_prediction(law, 0.05, 0.5)
    m = simulate(paper_trajectories()["sine"], law, "ard").metrics
    assert m["mean_abs_error_m"] == pytest.approx(pred, rel=0.05)


@pytest.mark.parametrize("name", ["auto", "kalman"])
def test_kalman_differentiators_in_the_compiled_loop(name):
    """The compiled loop runs the Kalman kernels: the recorded estimates are the
    differentiator's own run() on the recorded measured position. Plumbing only: how well
    the loop tracks with these estimates is a study (report.md). ``"auto"`` by name runs
    the bank restricted to the filters the loop tolerates (ehservo.simulation.loop_safe):
    the offline check uses the same members."""
    from ehservo.differentiators import AutoKalman, KalmanDifferentiator

    opts = {"q": 1e2, "r": 3.5e-11} if name == "kalman" else {}
    tr = TRAJ["sine"]
    r = simulate(tr, "backstepping", name, seed=3, differentiator_options=opts)
    d = (AutoKalman(1e-3, members=(0, 1, 2, 3, 19, 20, 21, 22, 23)) if name == "auto"
         else KalmanDifferentiator(1e-3, **opts))
    z = d.run(r.y_meas)
    np.testing.assert_array_equal(z[:, 1], r.v_hat)
    np.testing.assert_array_equal(z[:, 2], r.a_hat)
    assert np.all(np.isfinite(r.a_hat))


def test_kalman_in_the_loop_needs_q_and_r():
    with pytest.raises(ValueError, match="differentiator_options"):
        simulate(TRAJ["sine"], "backstepping", "kalman")


@pytest.mark.parametrize("kwargs, exc, fragment", [
    ({"n_sub": 0}, ValueError, "n_sub must be an integer >= 1, got 0"),
    ({"n_sub": -3}, ValueError, "n_sub must be an integer >= 1"),
    ({"n_sub": 2.7}, TypeError, "n_sub must be an integer, got float 2.7"),
    ({"n_sub": 20.0}, TypeError, "n_sub must be an integer"),
    ({"n_sub": True}, TypeError, "n_sub must be an integer"),
    ({"metrics_from": np.nan}, ValueError, "metrics_from must be finite"),
    ({"metrics_from": -1.0}, ValueError, "metrics_from must be >= 0"),
    ({"metrics_from": "1"}, TypeError, "metrics_from must be a real number"),
    ({"static_settle": np.inf}, ValueError, "static_settle must be finite"),
    ({"x0": np.full(6, np.nan)}, ValueError, "x0 must be finite; entry 0"),
    ({"x0": np.zeros(5)}, ValueError, r"x0 must have shape \(6,\)"),
    ({"seed": -1}, ValueError, "seed must be an integer >= 0"),
    ({"seed": 1.5}, TypeError, "seed must be an integer"),
    ({"dt": True}, ValueError, "dt must be a number of seconds"),
    ({"dt": 0.0}, ValueError, "dt must be a finite sampling period"),
    ({"delay": 1}, TypeError, "delay must be a bool"),
    ({"duration": np.nan}, ValueError, "duration must be a positive number"),
    ({"sensor_params": {}}, TypeError, "sensor_params must be a SensorParams"),
    ({"differentiator": 3}, TypeError, "differentiator must be a method name"),
    ({"differentiator": "super_twisting"}, ValueError,
     "'super_twisting' has no compiled closed-loop kernel"),
])
def test_numeric_arguments_are_validated(kwargs, exc, fragment):
    """Issue 14.5: n_sub=0 used to freeze the plant and report a result, n_sub=2.7 was
    truncated, metrics_from=nan accepted, x0=nan raised IndexError."""
    with pytest.raises(exc, match=fragment):
        simulate(TRAJ["sine"], **{"controller": "linear", **kwargs})


def test_options_are_keyword_only():
    with pytest.raises(TypeError, match="positional"):
        simulate(TRAJ["sine"], "linear", "ard", 2.0)


def test_runs_in_threads_give_the_serial_results():
    """The compiled loop releases the GIL (numba nogil): simulate() calls in a thread pool
    run their loops in parallel. Each works on its own arrays, so the results must be the
    serial ones, bit for bit."""
    from concurrent.futures import ThreadPoolExecutor

    traj = Sine(0.05, 0.5)
    serial = [simulate(traj, duration=1.5, seed=s) for s in range(4)]
    with ThreadPoolExecutor(2) as ex:
        threaded = list(ex.map(lambda s: simulate(traj, duration=1.5, seed=s), range(4)))
    for a, b in zip(serial, threaded, strict=True):
        np.testing.assert_array_equal(a.y, b.y)
        np.testing.assert_array_equal(a.u, b.u)
        assert a.metrics == b.metrics

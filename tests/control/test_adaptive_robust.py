"""Tests of the adaptive robust law (ehservo.control.adaptive_robust): the V' identity of
the Lyapunov design, the projection, the reduction to desired compensation, and the
issue's acceptance runs (typical bench, valve-gain error, ideal bench, large sines)."""

import functools
import math

import numpy as np
import pytest

from ehservo import simulate
from ehservo.control import AdaptiveRobust, DesiredCompensation, design_params
from ehservo.control.adaptive_robust import adaptive_robust_u, arc_vdot_terms
from ehservo.control.desired_compensation import hydraulic_stiffness_nb
from ehservo.plant import BenchParams, friction_dry_slope, rest_state, rhs_scalar
from ehservo.trajectories import HoldMoveHold, Sine

C = (40.0, 150.0, 250.0)
G1 = 900.0
P_EXACT = BenchParams(p_reg=1.0)  # near-exact orifice root: eq. (10) holds exactly
SINE = Sine(0.05, 0.5, phase=-math.pi / 2, duration=10.0)  # the paper's sine
QUINTIC = HoldMoveHold(0.05, 1.0, hold_before=1.0, hold_after=2.0)


def _errors(t, x, traj, p, a):
    c1, c2, _ = C
    yd, vd, ad, _ = traj.evaluate(t)
    e1 = x[0] - yd
    e2 = x[1] - (vd - c1 * e1)
    e3 = a - (ad + (c1 * c1 - G1) * e1 - (c1 + c2) * e2)
    return e1, e2, e3


def _V_dc(t, x, traj, p, plant_p):
    a = rhs_scalar(x[0], x[1], x[2], x[3], x[4], x[5], 0.0, plant_p)[1]
    e1, e2, e3 = _errors(t, x, traj, p, a)
    g2 = hydraulic_stiffness_nb(x[0], p)
    return 0.5 * e1 * e1 + 0.5 * e2 * e2 / G1 + 0.5 * e3 * e3 / (G1 * g2)


@pytest.mark.parametrize("ar", [1.0, 0.6, 0.5])
@pytest.mark.parametrize("t, y_off, v_off, dp_off, theta", [
    (0.1, 2e-4, 3e-3, 2e4, (1.04, -0.004)),
    (0.7, -1e-4, -2e-3, -3e4, (0.95, 0.006)),
    (1.3, 5e-5, 1e-3, 1e4, (1.1, 0.0)),
])
def test_lyapunov_identity(t, y_off, v_off, dp_off, theta, ar):
    """V_a' = V_DC' + theta~^T Gamma^-1 theta^' along the bench (valve gain theta_1 R_m,
    null bias giving theta_2, valve instantaneous, exact states) equals the expression of
    the module docstring, term by term (the e3 tuning without smoothing, where it is exact),
    on the double rod and single rods of area ratio 0.6 and 0.5 (issue 19: f3, g3 and the
    stiffness gamma2 are the single rod's, docs/single-rod.md)."""
    th1, th2_true = 1.15, -1.15 * 0.004  # bench R = 1.15 R_m, null bias 0.4 %
    model = P_EXACT.replace(area_ratio=ar)
    plant = model.replace(R=model.R * th1, null_bias=0.004)
    pm = model.to_array()
    pp = plant.to_array()
    traj = Sine(amplitude=0.05, frequency=0.5, offset=0.02)
    Gamma = np.array([300.0, 50.0])
    law = AdaptiveRobust(*C, gamma1=G1, gamma_R=Gamma[0], gamma_d=Gamma[1], f_tau=None,
                         tuning="e3", R_bounds=(0.5, 1.5), d_bounds=(-0.05, 0.05),
                         model=model)
    yd, vd, ad, jd = traj.evaluate(t)
    x = rest_state(plant, yd + y_off)
    x[1] = vd + v_off
    x[2] += dp_off
    x[3] -= dp_off
    a = rhs_scalar(*x, 0.0, pp)[1]
    state = np.array([theta[0], theta[1], 0.0])
    s0 = state.copy()
    u = adaptive_robust_u(yd, vd, ad, jd, x[0], x[1], a, x[2], x[3], plant.pP, plant.pT,
                          law.gains_array(), pm, state, 1e-3)
    assert 0.0 < abs(u) < 1.0  # unsaturated
    theta_dot = (state[:2] - s0[:2]) / 1e-3
    assert np.all(theta_dot != 0.0)  # inside the bounds: no projection
    x[4] = u - plant.null_bias  # spool removed: the opening is the command less the bias
    xd = np.array(rhs_scalar(*x, u, pp))
    xd[4] = xd[5] = 0.0
    h = 1e-7
    vdot_dc = (_V_dc(t + h, x + h * xd, traj, pm, pp)
               - _V_dc(t - h, x - h * xd, traj, pm, pp)) / (2 * h)
    theta_err = np.array([theta[0] - th1, theta[1] - th2_true])
    vdot = vdot_dc + float(np.dot(theta_err, theta_dot / Gamma))
    # the terms, from the model
    e1, e2, e3 = _errors(t, x, traj, pm, a)
    g2 = hydraulic_stiffness_nb(x[0], pm)
    dy = 1e-6
    g2dot = (hydraulic_stiffness_nb(x[0] + dy, pm) - hydraulic_stiffness_nb(x[0] - dy, pm)) / (
        2 * dy) * x[1]

    def a1(v):
        return (model.b + friction_dry_slope(v, pm)) / model.M

    from ehservo.plant import f3_nb, g3_nb
    g = g3_nb(x[0], x[2], x[3], plant.pP, plant.pT, u, pm)
    ff = -f3_nb(x[0], vd, ad, x[2], x[3], pm) + jd
    u_d = (ff / g - theta[1]) / theta[0]
    tau = g * np.array([u_d, 1.0]) * e3 / (G1 * g2)
    # theta_dot comes from (theta^+ - theta^) / dt: the rounding of theta^+ over dt
    np.testing.assert_allclose(theta_dot, Gamma * tau, rtol=1e-12,
                               atol=4.0 * np.finfo(float).eps * np.abs(s0[:2]).max() / 1e-3)
    expected = arc_vdot_terms(e1, e2, e3, a1(x[1]) * a - a1(vd) * ad, g2dot, theta_err,
                              theta_dot, tau, u, u_d, g, *C, G1, g2, law.k_r, Gamma)
    assert vdot == pytest.approx(expected, rel=1e-5)


@pytest.mark.parametrize("ar", [1.0, 0.6, 0.5])
def test_g_nom_is_g3_at_balanced_pressures(ar):
    """The floor's reference and the robust gain's g_nom is the model's own g3 at
    p1 = p2 = (pP + pT) / 2, on the double and single rods (issue 19), along the stroke."""
    from ehservo.control.adaptive_robust import _g_nom
    from ehservo.plant import g3_nb

    P = BenchParams(area_ratio=ar)
    pm, pc = P.to_array(), 0.5 * (P.pP + P.pT)
    for y in (-0.08, 0.0, 0.05):
        want = g3_nb(y, pc, pc, P.pP, P.pT, 1.0, pm)
        assert _g_nom(y, P.pP, P.pT, pm) == pytest.approx(want, rel=1e-12)
        assert g3_nb(y, pc, pc, P.pP, P.pT, -1.0, pm) == pytest.approx(want, rel=1e-12)
    law = AdaptiveRobust(model=P)
    assert law.k_r == pytest.approx(g3_nb(0.0, pc, pc, P.pP, P.pT, 1.0, pm) * law.h ** 2
                                    / (4.0 * law.eps_r), rel=1e-12)


def test_projection_holds_the_estimates_in_their_bounds():
    """A large error with huge rates drives each estimate to a bound and holds it there while
    the update points outwards (discontinuous projection); the opposite error moves it off."""
    law = AdaptiveRobust(gamma_R=1e9, gamma_d=1e9, R_bounds=(0.8, 1.2), d_bounds=(-0.02, 0.01))
    g, pm = law.gains_array(), law.model_array()
    P = BenchParams()
    x = rest_state(P, 0.0)
    st = law.initial_state()
    args = (x[2], x[3], P.pP, P.pT, g, pm, st, 1e-3)
    for _ in range(5):  # measured position 1 mm above: e1 > 0 pushes theta_2 up
        adaptive_robust_u(0.0, 0.2, 0.0, 0.0, 1e-3, 0.2, 0.0, *args)
        assert 0.8 <= st[0] <= 1.2 and -0.02 <= st[1] <= 0.01
    assert st[1] == 0.01 and st[0] in (0.8, 1.2)
    held = st[:2].copy()
    adaptive_robust_u(0.0, 0.2, 0.0, 0.0, 1e-3, 0.2, 0.0, *args)
    np.testing.assert_array_equal(st[:2], held)
    for _ in range(200):  # the opposite error: theta_2 leaves the upper bound
        adaptive_robust_u(0.0, 0.2, 0.0, 0.0, -1e-3, 0.2, 0.0, *args)
    assert st[1] == -0.02


def test_without_adaptation_it_is_desired_compensation():
    """Rates 0, estimates at (1, 0) and a vanishing robust term: u is desired
    compensation's to rounding, on random states."""
    arc = AdaptiveRobust(gamma_R=0.0, gamma_d=0.0, eps_r=1e300)
    dc = DesiredCompensation()
    rng = np.random.default_rng(3)
    P = BenchParams()
    n = 0
    for _ in range(300):
        y = rng.uniform(-0.1, 0.1)
        ref = (y + rng.normal(0, 1e-4), rng.uniform(-0.2, 0.2), rng.uniform(-3, 3),
               rng.uniform(-50, 50))
        p1, p2 = rng.uniform(10e5, 60e5, 2)
        v, a = ref[1] + rng.normal(0, 1e-3), ref[2] + rng.normal(0, 1.0)
        u_dc = dc(ref, y, p1, p2, P.pP, P.pT, v, a)
        u_arc = arc(ref, y, p1, p2, P.pP, P.pT, v, a)
        assert u_arc == pytest.approx(u_dc, rel=1e-12, abs=1e-15)
        n += abs(u_dc) < 1.0
    assert n > 100


def test_options_are_checked():
    for bad in (dict(R_bounds=(1.1, 1.3)), dict(d_bounds=(0.01, 0.02)), dict(gamma_R=-1.0),
                dict(eps_r=0.0), dict(R_scale0=1.5), dict(tuning="e2"), dict(f_tau=0.0)):
        with pytest.raises(ValueError, match=next(iter(bad)).split("0")[0]):
            AdaptiveRobust(**bad)


def test_estimates_recorded_and_in_pandas():
    r = simulate(Sine(0.05, 0.5, duration=1.5), "adaptive_robust", "ard")
    assert set(r.estimates) == {"R_scale", "u_offset"}
    assert r.estimates["R_scale"].shape == r.t.shape
    assert r.estimates["R_scale"][0] == 1.0 and r.estimates["u_offset"][0] == 0.0
    df = r.to_pandas(units_in_names=True)
    assert df.attrs["units"]["R_scale [-]"] == "-" and "u_offset [-]" in df.columns
    assert simulate(Sine(0.05, 0.5, duration=1.5), "desired_compensation").estimates == {}


def _final_hold(r):
    m = r.t >= 2.2  # the final hold after the move (ends at 2 s) and 0.2 s to settle
    return (r.y - r.y_ref)[m]


@functools.cache
def _typical_holds():
    """Final-hold errors [m] of the adaptive law on the typical bench, seeds 0-9."""
    tb = BenchParams.typical_bench()
    return tuple(_final_hold(simulate(QUINTIC, "adaptive_robust", "ard", plant_params=tb,
                                      seed=seed)) for seed in range(10))


def test_typical_bench_hold():
    """Issue 18: typical bench, quintic then hold, seeds 0-9: final-hold mean error <= 5 um
    (desired compensation: -73 to -71 um)."""
    for seed, e in enumerate(_typical_holds()):
        assert abs(e.mean()) <= 5e-6, (seed, e.mean())


@pytest.mark.xfail(strict=True, reason="issue 18's 40 um is not met: the hunting in the "
                   "valve's play reaches 41.1 um on one of seeds 0-9 with the default 4 "
                   "sub-steps and 40.2 um with 16 (near the exact solution); "
                   "docs/adaptive-robust.md")
def test_typical_bench_hold_peak_to_peak():
    """Issue 18: final-hold peak-to-peak <= 40 um on seeds 0-9 (desired compensation:
    34-39 um). Over seeds 0-9 it is 34.8-41.1 um (4 sub-steps per tick) and 35.5-40.2 um
    (16); it passed with 6 sub-steps (34.8-39.9 um) only by the hunting's phase."""
    for seed, e in enumerate(_typical_holds()):
        assert np.ptp(e) <= 40e-6, (seed, np.ptp(e))


@pytest.mark.parametrize("factor", [0.8, 1.2])
def test_valve_gain_error(factor):
    """Model R 20 % off the bench: over t >= 5 s mean |e| <= 10 um and max <= 50 um, and
    R_scale within 5 % of the true ratio by t = 5 s (desired compensation: 0.63 mm max)."""
    P = BenchParams()
    mp = design_params(P).replace(R=P.R * factor)
    r = simulate(Sine(0.05, 0.5), "adaptive_robust", "ard", duration=10.0, model_params=mp)
    e = np.abs(r.y - r.y_ref)[r.t >= 5.0]
    assert e.mean() <= 10e-6 and e.max() <= 50e-6, (e.mean(), e.max())
    true = 1.0 / factor
    k5 = np.searchsorted(r.t, 5.0)
    assert abs(r.estimates["R_scale"][k5] / true - 1.0) <= 0.05


def test_ideal_bench_matches_desired_compensation():
    """Ideal bench: within 10 % of desired compensation on the sine and the quintic (mean and
    max error); with exact states the input's total variation <= 2 /s."""
    for traj in (SINE, QUINTIC):
        dc = simulate(traj, "desired_compensation", "ard").metrics
        arc = simulate(traj, "adaptive_robust", "ard").metrics
        for key in ("mean_abs_error_m", "max_abs_error_m"):
            assert arc[key] <= 1.1 * dc[key], (traj, key, arc[key], dc[key])
        ex = simulate(traj, "adaptive_robust", "exact").metrics
        assert ex["u_total_variation_per_s"] <= 2.0


@pytest.mark.parametrize("amplitude", [0.10, 0.15])
def test_large_sines(amplitude):
    """Sines of 100 and 150 mm at 0.5 Hz, ideal bench: no more than 2x desired compensation's
    error (mean and max)."""
    traj = Sine(amplitude, 0.5, phase=-math.pi / 2, duration=10.0)
    dc = simulate(traj, "desired_compensation", "ard").metrics
    arc = simulate(traj, "adaptive_robust", "ard").metrics
    assert not arc["diverged"]
    for key in ("mean_abs_error_m", "max_abs_error_m"):
        assert arc[key] <= 2.0 * dc[key], (key, arc[key], dc[key])


@pytest.mark.slow
def test_one_hour_hold_typical_bench():
    """One hour at hold on the typical bench (one simulate call, ~20 s): every estimate inside
    its bounds, R_scale moves < 2 %, and the hunting does not grow: the last minute's
    peak-to-peak error is inside the range of the first ten minutes' (minute-to-minute
    spread of the noise; the literal 'last <= first' is a coin toss between two draws of it,
    see docs/adaptive-robust.md)."""
    law = AdaptiveRobust()
    r = simulate(HoldMoveHold(0.05, 1.0, hold_before=1.0, hold_after=3598.0),
                 "adaptive_robust", "ard", plant_params=BenchParams.typical_bench())
    R, d = r.estimates["R_scale"], r.estimates["u_offset"] * r.estimates["R_scale"]
    assert law.R_bounds[0] <= R.min() and R.max() <= law.R_bounds[1]
    assert law.d_bounds[0] <= d.min() and d.max() <= law.d_bounds[1]
    assert R.max() - R.min() < 0.02
    e = r.y - r.y_ref
    s, k = int(np.searchsorted(r.t, 2.2)), 60_000
    minutes = [np.ptp(e[s + j * k: s + (j + 1) * k]) for j in range(10)]
    assert np.ptp(e[-k:]) <= max(minutes)


def test_run_command_writes_the_estimates(tmp_path):
    from ehservo.cli import main

    out = tmp_path / "run"
    main(["run", "--controller", "adaptive_robust", "--trajectory", "quintic", "--out",
          str(out)], prog_name="ehservo", standalone_mode=False)
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert header[-2:] == ["R_scale [-]", "u_offset [-]"]


def test_single_rod_sine_within_twice_the_double_rod():
    """Issue 19's tracking criterion for the adaptive law: the typical bench as a 0.6 single
    rod (design model from that bench) tracks the paper's sine within 2x the double rod's RMS
    and max errors (measured, ARD, seed 0, from t = 0.5 s: RMS 18.5 um against 17.9 um, max
    41.6 um against 37.1 um)."""
    sine = Sine(0.05, 0.5, phase=-math.pi / 2, duration=4.0)
    m = {}
    for ar in (1.0, 0.6):
        P = BenchParams.typical_bench(area_ratio=ar)
        m[ar] = simulate(sine, "adaptive_robust", "ard", plant_params=P,
                         model_params=design_params(P), seed=0, metrics_from=0.5).metrics
    assert not m[0.6]["diverged"]
    for k in ("rms_error_m", "max_abs_error_m"):
        assert m[0.6][k] <= 2.0 * m[1.0][k], (k, m)

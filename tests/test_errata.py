"""Each erratum of the paper that the code corrects, checked so that reverting it fails.

The derivations are on the docs page "The paper, corrected" (docs/paper-corrected.md); each
test below is named there beside its erratum. Only the public API is used.
"""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from ehservo import simulate
from ehservo.control import Backstepping, LinearStateFeedback
from ehservo.differentiators import ARD, ARDParams
from ehservo.experiments import paper_trajectories
from ehservo.experiments.paper import SINE_FREQUENCY
from ehservo.plant import BenchParams, linearize, rest_state, rhs
from ehservo.trajectories import Quintic, Sine

DT = 1e-3  # [s]


# --- eq. (17): k1 and k2 swapped ------------------------------------------------------------
def _vdot_residual(c, k, e):
    """(V' + sum c_i e_i^2) / sum c_i e_i^2 for the design chain y^(3) = a_d' - k.e.

    ``e = T delta`` with ``delta = x - x_d`` (y, v, a errors) by the definitions of alpha_1
    and alpha_2 (eq. (18)); ``delta' = [delta_2, delta_3, -k.e]`` because eq. (16),
    unsaturated, makes ``a' = f3 + g3 u = a_d' - k.e``. Zero means the identity of (21) holds.
    """
    c1, c2, c3 = c
    T = np.array([[1.0, 0.0, 0.0],
                  [c1, 1.0, 0.0],
                  [1.0 - c1 * c1 + (c1 + c2) * c1, c1 + c2, 1.0]])
    delta = np.linalg.solve(T, e)
    edot = T @ np.array([delta[1], delta[2], -np.dot(k, e)])
    target = c1 * e[0] ** 2 + c2 * e[1] ** 2 + c3 * e[2] ** 2
    return float(e @ edot + target) / target


@pytest.mark.parametrize("c", [(2.0, 3.0, 5.0), (50.0, 700.0, 700.0), (0.5, 1.2, 0.8)])
def test_eq17_lyapunov_identity_holds_with_corrected_gains_only(c):
    k = np.array(Backstepping(*c).k)  # the gains the controller uses
    c1, c2, c3 = c
    printed = np.array([2 - c1**2 - c2**2 - c1 * c2, c1**3 - 2 * c1 - c2, c1 + c2 + c3])
    rng = np.random.default_rng(1)
    es = rng.normal(size=(20, 3))
    corrected = max(abs(_vdot_residual(c, k, e)) for e in es)
    as_printed = max(abs(_vdot_residual(c, printed, e)) for e in es)
    assert corrected < 1e-9  # V' = -c1 e1^2 - c2 e2^2 - c3 e3^2 identically
    assert as_printed > 0.5  # the printed (17) leaves cross terms e1 e3, e2 e3 in V'


# --- eq. (8): the Tustin / Stribeck friction law --------------------------------------------
def _friction_from_plant(p, v):
    """-M v' - b v at velocity v, gravity balanced, valves closed: the dry friction h(v) [N]."""
    x = rest_state(p, 0.0)
    x[1] = v
    return -p.M * rhs(0.0, x, 0.0, p)[1] - p.b * v


def test_eq8_friction_is_tustin_breakaway_to_coulomb():
    p = BenchParams(F_C=40.0, F_S=60.0, v_s=0.01, v_tanh=1e-6)
    h_small = _friction_from_plant(p, 1e-4)  # |v| = 100 v_tanh, 0.01 v_s
    h_large = _friction_from_plant(p, 0.5)  # 50 v_s
    assert h_small == pytest.approx(p.F_S, rel=0.02)  # breakaway force at low speed
    assert h_large == pytest.approx(p.F_C, rel=1e-6)  # Coulomb force at speed
    # the printed form [F_sdyn + (F_sdyn - F_C) e^(-C|v|)] starts at 2 F_S - F_C, ends at F_S
    assert abs(h_small - (2 * p.F_S - p.F_C)) > 0.2 * p.F_S
    assert abs(h_large - p.F_S) > 0.2 * p.F_S
    for v in (2e-3, 1e-2, 3e-2):
        expected = (p.F_C + (p.F_S - p.F_C) * math.exp(-v / p.v_s)) * math.tanh(v / p.v_tanh)
        assert _friction_from_plant(p, v) == pytest.approx(expected, rel=1e-9)


def test_eq8_sign_smoothing_is_in_velocity_units():
    """tanh(v) of eq. (8) with v in m/s is ~v, not a sign: the code smooths over v_tanh."""
    p = BenchParams()
    h = _friction_from_plant(p, 0.01)  # 1 cm/s: well past the smoothing, close to F_S e^-1..
    assert h > 0.9 * p.F_C  # full dry friction; tanh(0.01) F would be < 1 N
    assert math.tanh(0.01) * p.F_S < 1.0


# --- eqs. (7) and (13): friction opposes motion ---------------------------------------------
@pytest.mark.parametrize("v", [-0.2, -0.01, 0.01, 0.2])
def test_eq7_eq13_friction_opposes_motion(v):
    p = BenchParams()
    x = rest_state(p, 0.0)
    x[1] = v
    vdot = rhs(0.0, x, 0.0, p)[1]  # pressures hold gravity, valves closed: only friction acts
    assert vdot * v < 0  # eq. (7) as printed (+h(v)) would push the load along its motion
    assert -p.M * vdot * v >= p.F_C * abs(v) * 0.99  # dissipates at least the Coulomb power


# --- eq. (22): sign of the position term ----------------------------------------------------
def test_eq22_position_feedback_is_negative():
    model = BenchParams()
    ctrl = LinearStateFeedback.design(model)
    ref = (0.0, 0.0, 0.0, 0.0)
    pr = (model.pP, model.pT, model.pP, model.pT)  # p1, p2, pP, pT: ignored by the law
    dy = 1e-5  # [m]
    K_y_seen = -(ctrl(ref, dy, *pr, 0.0, 0.0) - ctrl(ref, 0.0, *pr, 0.0, 0.0)) / dy
    assert K_y_seen == pytest.approx(ctrl.K_y, rel=1e-6) and K_y_seen > 0
    lm = linearize(model, y0=0.0, form="yva")
    assert lm.b0 > 0  # u > 0 drives the piston up, so du/dy must be < 0
    A, B = np.asarray(lm.A), np.asarray(lm.B).reshape(3, 1)
    K = np.array([[K_y_seen, ctrl.K_v, ctrl.K_a]])
    assert np.all(np.linalg.eigvals(A - B @ K).real < 0)
    K_printed = np.array([[-K_y_seen, ctrl.K_v, ctrl.K_a]])  # u = u_e + K_y (y - y_d) - ...
    assert np.max(np.linalg.eigvals(A - B @ K_printed).real) > 0  # q0 = -b0 K_y < 0


# --- section 5: 330 mm sine amplitude and the "0.15 %" of the stroke -------------------------
def test_sine_amplitude_330mm_cannot_fit_the_stroke():
    """Driven on the bench, the printed 330 mm sine slams the piston into its end stop and the
    loop loses the reference by tens of millimetres; the amplitude the reproduction uses stays
    clear of the stops and tracks."""
    p = BenchParams()
    half = p.l / 2  # the end stops are at |y| = l / 2 [m]
    printed = simulate(Sine(0.330, SINE_FREQUENCY, phase=-math.pi / 2, duration=3.0),
                       "desired_compensation", "ard", seed=0)
    assert np.max(np.abs(printed.y)) > 0.98 * half  # on the stop
    assert np.max(np.abs(printed.y - printed.y_ref)) > 0.1  # [m]: the reference is lost
    ours = simulate(paper_trajectories(quick=True)["sine"], "desired_compensation", "ard",
                    seed=0)
    assert np.max(np.abs(ours.y)) < 0.5 * half
    assert ours.metrics["max_abs_error_m"] < 1e-3


def test_quintic_distance_is_15_percent_not_0p15_percent_of_stroke():
    """The paper's other figure, v_max = 0.0938 m/s, is what the reproduction's quintic
    (50 mm, 15 % of the stroke, in 1 s) reaches; read as 0.15 % of the stroke (0.5 mm), a move
    at that peak velocity lasts about 10 ms, nothing like the paper's figures."""
    p = BenchParams()
    tr = paper_trajectories(quick=True)["quintic"]
    t = np.arange(0.0, tr.t_end, DT)
    y_d, v_d = tr(t)[:2]
    assert (y_d.max() - y_d.min()) / p.l == pytest.approx(0.1515, abs=1e-3)
    assert v_d.max() == pytest.approx(0.0938, rel=2e-3)  # the paper's printed v_max
    small = 0.0015 * p.l  # "0.15 %": 0.5 mm [m]
    duration = brentq(lambda T: Quintic(small, T).v_max - 0.0938, 1e-4, 1.0)
    assert duration < 0.011  # [s]


# --- eq. (5): the adaptation law depends on the unit of the signal --------------------------
def test_eq5_paper_law_is_unit_dependent_default_law_is_not():
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 2.0, DT)
    x = 0.05 * np.sin(2 * np.pi * 0.5 * t) + 1e-5 * rng.standard_normal(t.size)  # [m]
    k = 1000.0  # m -> mm
    paper = ARD(DT, adaptation="paper")
    _, g_m, _ = paper.run_with_gains(x[:3])
    _, g_mm, _ = paper.run_with_gains(k * x[:3])
    # one Euler step of lambda_0' = |s0|^(5/3): its growth scales as k^(5/3) ...
    growth_ratio = (g_mm[2, 0] - g_mm[1, 0]) / (g_m[2, 0] - g_m[1, 0])
    assert growth_ratio == pytest.approx(k ** (5 / 3), rel=1e-6)
    # ... while lambda_0 |s0|^(2/3) [U/s] needs lambda_0 to scale as k^(1/3)
    assert growth_ratio / k ** (1 / 3) > 1e3
    # the default law is scale-equivariant: same estimates in mm / 1000, gains as k^(1/3)
    d = ARD(DT)
    z_m, gd_m, _ = d.run_with_gains(x)
    z_mm, gd_mm, _ = d.run_with_gains(k * x)
    np.testing.assert_allclose(z_mm / k, z_m, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(gd_mm[-1, 0] / gd_m[-1, 0], k ** (1 / 3), rtol=1e-9)


# --- eqs. (2), (5): lambda indices 0..2 (the text says 1..3) --------------------------------
def test_lambda_indices_follow_the_equations_0_to_2():
    names = {f for f in ARDParams.__dataclass_fields__ if f.startswith("lambda")}
    assert names == {"lambda0_init", "lambda1_init", "lambda2_init"}
    lam0 = 3.0
    d = ARD(DT, adaptation="paper", lambda0_init=lam0, lambda1_init=0.7, lambda2_init=0.2)
    x = np.array([0.0, 1e-3, 1e-3])  # [m]
    z, g, _ = d.run_with_gains(x)
    np.testing.assert_allclose(g[0], [lam0, 0.7, 0.2])
    s0 = 0.0 - 1e-3  # s0 = z0 - f at the second sample, eq. (3)
    # lambda_0 is the gain of |s0|^(2/3) in v0 (eq. (2)) ...
    assert z[2, 0] == pytest.approx(DT * lam0 * abs(s0) ** (2 / 3), rel=1e-12)
    # ... and adapts from s0 by eq. (5): lambda_0' = |s0|^(5/3)
    assert g[2, 0] - g[1, 0] == pytest.approx(DT * abs(s0) ** (5 / 3), rel=1e-12)


# --- eq. (2): lambda_2 belongs inside the integral ------------------------------------------
def test_eq2_lambda2_inside_the_integral():
    """z2' = -lambda_2 sign(s1): each sample moves the acceleration estimate by exactly
    dt lambda_2, however the gain adapts; lambda_2 * integral(sign) (as printed) jumps by
    (Delta lambda_2) * integral whenever the gain changes."""
    t = np.arange(0.0, 3.0, DT)
    move = np.clip((t - 1.0) / 0.2, 0.0, 1.0)
    x = 0.05 * move**3 * (10 - 15 * move + 6 * move**2)  # rest, 50 mm in 0.2 s, rest [m]
    x = x + 1e-5 * np.random.default_rng(0).standard_normal(t.size)
    z, g, _ = ARD(DT).run_with_gains(x)
    k = np.arange(2, t.size)
    dz2 = np.abs(np.diff(z[:, 2]))[k - 1]  # |z2_k - z2_(k-1)|
    np.testing.assert_allclose(dz2, DT * g[k - 1, 2], rtol=1e-9, atol=1e-15)
    # the printed form with the same gains and signs: a = -lambda_2 * I, I = -sum dt sign
    signs = -np.sign(np.diff(z[:, 2]))[k - 1]  # sign(s1) of each sample
    integral = np.cumsum(DT * signs)  # I = integral of sign(s1)
    a_printed = -g[k - 1, 2] * integral  # -lambda_2 I, eq. (2) as printed
    assert g[:, 2].max() / g[k, 2].min() > 10  # the gain does adapt on this signal
    jumps = np.abs(np.diff(a_printed))
    assert jumps.max() > 5 * (DT * g[k, 2]).max()

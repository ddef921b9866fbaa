"""Exported servo and adaptive robust laws against their numba kernels, through the compiled
main.c filter: on random states and on the states a closed-loop run visits (for the
adaptive law the state carries over from line to line, so the estimates are compared too)."""

from __future__ import annotations

import numpy as np
import pytest
from cexport_helpers import REL_TOL, SANITIZE, rel_diff, require_sanitizers, run_filter
from test_laws_c import MISMATCH, random_states

from ehservo import simulate
from ehservo.control import AdaptiveRobust, DesiredCompensation, Servo, design_params
from ehservo.control.adaptive_robust import adaptive_robust_u
from ehservo.control.servo import servo_u
from ehservo.export import generate_c
from ehservo.plant import BenchParams
from ehservo.trajectories import Sine

CASES = {
    "servo": (dict(controller="servo"), lambda: Servo()),
    "servo_tuned": (dict(controller="servo", options={"K": 40.0, "T_ff": 1e-3, "u_e": 0.01}),
                    lambda: Servo(K=40.0, T_ff=1e-3, u_e=0.01)),
    # single rod (issue 19): the velocity gain differs by direction (K_vu, K_vu_ret)
    "servo_single_rod": (dict(controller="servo", options={"area_ratio": 0.6}),
                         lambda: Servo(model=design_params().replace(area_ratio=0.6))),
    "adaptive_robust": (dict(controller="adaptive_robust"), lambda: AdaptiveRobust()),
    "adaptive_robust_tuned": (
        dict(controller="adaptive_robust",
             options={"gamma_R": 8e4, "gamma_d": 2e3, "tuning": "e3", "f_tau": 50.0,
                      "eps_r": 1e9, "R_scale0": 1.1, "u_offset0": 0.005, **MISMATCH}),
        lambda: AdaptiveRobust(gamma_R=8e4, gamma_d=2e3, tuning="e3", f_tau=50.0, eps_r=1e9,
                               R_scale0=1.1, u_offset0=0.005,
                               model=design_params().replace(**MISMATCH))),
    # single rod (issue 19): f3, g3, the stiffness and the floor's g_nom take area_ratio
    "adaptive_robust_single_rod": (
        dict(controller="adaptive_robust", options={"area_ratio": 0.6, "eps_g": 0.5}),
        lambda: AdaptiveRobust(eps_g=0.5, model=design_params().replace(area_ratio=0.6))),
}


def python_run(law, X):
    """The numba kernel, row by row, with the state carried over; (N, 1) or (N, 3)."""
    g = law.gains_array()
    if isinstance(law, Servo):
        return np.array([[servo_u(*row[:5], g)] for row in X])
    pm = law.model_array()
    st = law.initial_state()
    out = np.empty((len(X), 3))
    for i, row in enumerate(X):
        out[i, 0] = adaptive_robust_u(*row, g, pm, st, law.dt)
        out[i, 1:] = st[:2]
    return out


def loop_states(controller):
    r = simulate(Sine(0.05, 0.5), controller, "ard", duration=3.0, seed=4,
                 model_params=design_params(BenchParams()).replace(R=BenchParams().R * 0.85))
    n = r.t.size
    p = BenchParams()
    return np.column_stack([r.y_ref, r.v_ref, r.a_ref, r.jerk_ref, r.y_meas, r.v_hat, r.a_hat,
                            r.p1_meas, r.p2_meas, np.full(n, p.pP), np.full(n, p.pT)])


def _n_out(key):
    return 1 if key.startswith("servo") else 3


@pytest.mark.parametrize("key", sorted(CASES))
def test_filter_matches_python_kernel_on_random_states(key, built):
    kw, make = CASES[key]
    exe, res = built(key, **kw)
    X = random_states(30_000, seed=7)
    ref = python_run(make(), X)
    c = run_filter(exe, X, _n_out(key))
    d = rel_diff(c, ref)
    assert np.all(d <= REL_TOL), f"{key}: relative differences {d}"
    sat = np.mean(np.abs(ref[:, 0]) == 1.0)
    assert 0.0 < sat < 0.95


@pytest.mark.parametrize("key", ["servo", "adaptive_robust"])
def test_filter_matches_python_kernel_on_closed_loop_states(key, built):
    """The inputs a closed-loop run of the law itself saw (model R 15 % low, so the
    estimates move); the C filter gives the kernel's u and estimates."""
    kw, make = CASES[key]
    exe, res = built(key, **kw)
    X = loop_states(key)
    ref = python_run(make(), X)
    c = run_filter(exe, X, _n_out(key))
    assert np.all(rel_diff(c, ref) <= REL_TOL)
    assert np.mean(np.abs(ref[:, 0]) < 1.0) > 0.5
    if key == "adaptive_robust":
        assert ref[-1, 1] > 1.1  # R_scale learnt (true 1 / 0.85 = 1.18)


@pytest.mark.parametrize("key", ["servo", "adaptive_robust_tuned"])
def test_sanitizers_and_O0(key, built, tmp_path):
    kw, make = CASES[key]
    X = random_states(5_000, seed=5)
    ref = python_run(make(), X)
    exe, _ = built(key, opt="-O0", **kw)
    assert np.all(rel_diff(run_filter(exe, X, _n_out(key)), ref) <= REL_TOL)
    require_sanitizers(tmp_path)
    exe, _ = built(key, opt="-O1", extra=SANITIZE, **kw)
    assert np.all(rel_diff(run_filter(exe, X, _n_out(key)), ref) <= REL_TOL)


def test_integral_action_has_no_template():
    with pytest.raises(NotImplementedError, match="integral"):
        generate_c(controller=DesiredCompensation(k_i=10.0))

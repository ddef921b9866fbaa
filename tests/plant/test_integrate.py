import numpy as np
import pytest
from numba import njit
from scipy.integrate import solve_ivp

from ehservo.plant import DEFAULT_SUBSTEPS, BenchParams, advance, integrate, rest_state, rhs
from ehservo.plant.integrate import (
    FLUSH_BELOW,
    MAX_STABLE_SUBSTEPS,
    stable_substeps,
    tick_substeps,
)


def _input(n, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 1e-3
    return 0.3 * np.sin(2 * np.pi * 0.5 * t) + 0.02 * rng.standard_normal(n)


def _paper_inputs():
    """(id, x0, u) of the paper's closed-loop runs: each run's applied input, replayed open
    loop (the integrator's own accuracy, without the feedback and the ADC quantisation)."""
    from ehservo.experiments.paper import EXPERIMENTS, run_experiment

    for e in EXPERIMENTS:
        r = run_experiment(e)
        yield e.id, np.array([r.y[0], r.v[0], r.p1[0], r.p2[0], 0.0, 0.0]), r.u[:-1].copy()


def test_default_within_1um_and_0p1_percent_of_4x_substeps_on_the_paper_runs():
    # issue 21 item 2's criterion: over the paper's runs (the sine and the quintic, each law)
    # the default is within 1 um in position and 0.1 % in the pressures (pointwise, relative)
    # of the same input integrated with 4x the sub-steps; measured (bench_plant_accuracy.py):
    # at most 0.19 um and 0.054 % (0.33 um and 0.098 % without tick_substeps' doubling)
    p = BenchParams()
    for name, x0, u in _paper_inputs():
        a = integrate(x0, u, n_sub=DEFAULT_SUBSTEPS, params=p)
        b = integrate(x0, u, n_sub=4 * DEFAULT_SUBSTEPS, params=p)
        assert np.ptp(a[:, 0]) > 0.04, name  # a real motion
        assert np.max(np.abs(a[:, 0] - b[:, 0])) < 1e-6, name
        assert np.max(np.abs(a[:, 2:4] - b[:, 2:4]) / b[:, 2:4]) < 1e-3, name


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("n_sub", [
    pytest.param(DEFAULT_SUBSTEPS, marks=pytest.mark.xfail(
        strict=True, reason="the default 4 sub-steps miss 1 um on this rougher-than-paper "
        "input (1.0-1.4 um); over the paper's runs they are within 0.2 um "
        "(the test above, benchmarks/bench_plant_accuracy.py)")),
    6])
def test_noisy_input_against_4x_substeps_over_10s(seed, n_sub):
    # a rougher input than any paper run: white noise on u at every tick, so the velocity
    # crosses the friction's steep zone (|v| < v_tanh) about every 10 ms. Measured against
    # 4x the sub-steps: 1.0-1.4 um at the default (4), 0.49-0.66 um with 6 sub-steps (the
    # default before issue 21); the pressures differ by 0.17-0.28 % with either
    p = BenchParams()
    x0 = rest_state(p)
    u = _input(10_000, seed)
    a = integrate(x0, u, n_sub=n_sub, params=p)
    b = integrate(x0, u, n_sub=4 * n_sub, params=p)
    assert np.ptp(a[:, 0]) > 0.05  # a real motion
    assert np.max(np.abs(a[:, 0] - b[:, 0])) < 1e-6


def test_friction_zone_crossing_doubles_the_substeps():
    arr = BenchParams().to_array()
    n = DEFAULT_SUBSTEPS
    # at rest, or moving fast far from v = 0: the minimum
    assert tick_substeps(0.0, 0.0, 0.0, 1e-3, n, arr) == n
    assert tick_substeps(0.0, 0.05, 5.0, 1e-3, n, arr) == n
    # a reversal through the steep zone within the tick (|dv| = 20 mm/s > v_s): doubled
    assert tick_substeps(0.0, 0.005, -20.0, 1e-3, n, arr) == 2 * n
    # a slower change inside the zone (|dv| = 5 mm/s < v_s) is resolved by the minimum
    assert tick_substeps(0.0, 0.002, -5.0, 1e-3, n, arr) == n
    # never beyond the cap, nor below a caller's larger minimum
    assert tick_substeps(0.0, 0.005, -20.0, 1e-3, 150, arr) == MAX_STABLE_SUBSTEPS
    assert tick_substeps(0.0, 0.005, -20.0, 1e-3, 500, arr) == 500


@pytest.mark.parametrize("u_push", [1.0, -1.0, 0.3])
@pytest.mark.parametrize("n_sub", [1, 4, DEFAULT_SUBSTEPS])
def test_end_stop_contact_stable_whatever_n_sub(u_push, n_sub):
    # pushed into an end stop for 5 s: the piston must settle at rest against the stop (a
    # fixed step of 4 sub-steps without the stability bound oscillates there at 2.7 cm/s)
    p = BenchParams()
    X = integrate(rest_state(p), np.full(5000, u_push), n_sub=n_sub, params=p)
    ref = integrate(rest_state(p), np.full(5000, u_push), n_sub=80, params=p)
    half = 0.5 * p.l
    assert np.all(np.isfinite(X))
    assert np.sign(u_push) * X[-1, 0] > half  # in contact
    assert np.max(np.abs(X[-2000:, 1])) < 1e-6  # at rest [m/s]
    assert np.max(np.abs(X[-2000:, 0] - ref[-2000:, 0])) < 1e-7
    assert np.max(np.ptp(X[-2000:, 2:4], axis=0)) < 1.0  # pressures steady [Pa]


def test_stability_bound_rises_near_the_stops():
    arr = BenchParams().to_array()
    mid = stable_substeps(0.0, 0.0, 1e-3, arr)
    edge = stable_substeps(0.165, 0.0, 1e-3, arr)
    assert mid <= 6 and edge >= 3 * mid
    # |lambda| h of the small chamber's orifice mode at the stop stays below RK4's 2.785
    p = BenchParams()
    lam = p.beta / p.V_D * p.n_valves * p.R / np.sqrt(p.p_reg)
    assert lam * 1e-3 / edge < 2.785


def _stable_substeps_per_tick(y, v, dt, q):
    """stable_substeps as it was before substep_constants: every term from the parameters
    at each call, in Python floats (the same IEEE operations in the same order)."""
    import math

    S, M, beta, half = q.S, q.M, q.beta, 0.5 * q.l
    yb = abs(y) + abs(v) * dt
    v0 = q.V_D + S * half
    a2 = S * q.area_ratio
    v_small = max(min(v0 - S * yb, q.V_D + a2 * half - a2 * yb), 0.1 * q.V_D)
    v_big = v0 + S * yb
    lam_p = beta / v_small * (q.n_valves * q.R / math.sqrt(q.p_reg) + q.C_leak
                              + 2.0 * q.n_valves * q.K_c0)
    lam_f = (max(q.F_C, q.F_S) / q.v_tanh + abs(q.F_S - q.F_C) / q.v_s + q.b) / M
    lam_h = math.sqrt(beta * S * S / M * (1.0 / v_small + 1.0 / v_big))
    lam = max(lam_p, max(lam_h, q.omega_v))
    if yb > half - 1e-3:
        lam = max(lam, q.c_stop / M + math.sqrt(q.k_stop / M))
    n = max(lam * dt / 2.5, lam_f * dt / 2.7)
    return MAX_STABLE_SUBSTEPS if not n < MAX_STABLE_SUBSTEPS else max(math.ceil(n), 1)


@pytest.mark.parametrize("q", [BenchParams(), BenchParams(area_ratio=0.6, K_c0=1e-12,
                                                          C_leak=1e-13, M=2.0)],
                         ids=["paper", "single-rod-leaky"])
def test_hoisted_constants_give_the_per_tick_bound(q):
    # substep_constants (once per run) changes no sub-step count: over states from mid-
    # stroke to the stops and speeds up to 1 m/s, the same counts as the per-tick formula
    rng = np.random.default_rng(3)
    arr = q.to_array()
    for y, v in zip(rng.uniform(-0.166, 0.166, 400), rng.normal(0.0, 0.3, 400), strict=True):
        for dt in (1e-3, 2e-4):
            assert stable_substeps(y, v, dt, arr) == _stable_substeps_per_tick(y, v, dt, q)


def test_stability_bound_is_capped_for_absurd_parameters():
    arr = BenchParams(M=1e-9).to_array()  # would ask for ~2e10 sub-steps per tick
    assert stable_substeps(0.0, 0.0, 1e-3, arr) == MAX_STABLE_SUBSTEPS


def test_constant_input_flushes_subnormals():
    # a constant input makes the spool velocity decay exponentially; without the flush it
    # would pass through subnormal floats (100x slower arithmetic)
    p = BenchParams()
    X = integrate(rest_state(p), np.zeros(3000), params=p)
    tiny = (X != 0.0) & (np.abs(X) < FLUSH_BELOW)
    assert not tiny.any()
    assert X[-1, 4] == 0.0 and X[-1, 5] == 0.0


def test_matches_solve_ivp():
    p = BenchParams()
    x0 = rest_state(p)
    u = _input(100)
    X = integrate(x0, u, n_sub=20, params=p)  # fine step: compares the RK4 itself
    x = x0.copy()
    for k in range(u.size):
        sol = solve_ivp(rhs, (0.0, 1e-3), x, args=(u[k], p), rtol=1e-10, atol=1e-12,
                        method="DOP853")
        x = sol.y[:, -1]
    assert X[-1, 0] == pytest.approx(x[0], abs=1e-8)
    assert X[-1, 1] == pytest.approx(x[1], abs=5e-5)  # 285 Hz ripple, converges as h^4
    np.testing.assert_allclose(X[-1, 2:4], x[2:4], rtol=2e-5)


@njit
def _closed_loop(x, yref, kp, n, p, out):
    for k in range(n):
        u = kp * (yref - x[0])
        advance(x, u, 1e-3, 20, p)
        out[k] = x[0]


def test_advance_from_numba_closed_loop():
    p = BenchParams()
    arr = p.to_array()
    x = rest_state(p)
    out = np.empty(1000)
    _closed_loop(x, 0.01, 20.0, 1000, arr, out)
    assert out[-1] == pytest.approx(0.01, abs=2e-4)
    # in place, and consistent with integrate()
    x2 = rest_state(p)
    y = advance(x2, 0.1, 1e-3, 20, arr)
    assert y is x2
    np.testing.assert_array_equal(x2, integrate(rest_state(p), [0.1], n_sub=20, params=p)[1])


def test_bad_integrate_arguments():
    with pytest.raises(ValueError, match="x0"):
        integrate(np.zeros(5), [0.0])
    with pytest.raises(ValueError, match="n_sub"):
        integrate(rest_state(), [0.0], n_sub=0)
    with pytest.raises(TypeError, match="n_sub must be an integer"):
        integrate(rest_state(), [0.0], n_sub=2.5)
    with pytest.raises(ValueError, match="x0 must be finite"):
        integrate(np.full(6, np.nan), [0.0])
    with pytest.raises(TypeError, match="positional"):
        integrate(rest_state(), [0.0], 1e-3)

"""Bench imperfections: null bias, input play (hysteresis), valve-centre leakage (issue 10)."""

import json
import math

import numpy as np
import pytest

from ehservo.plant import (
    DEFAULT_SUBSTEPS,
    N_PARAMS,
    PARAM_NAMES,
    BenchParams,
    advance,
    integrate,
    linearize,
    rest_state,
    rhs,
)
from ehservo.plant import params as P
from ehservo.plant.hydraulics import spool_play, valve_centre_leakage

OLD_LAYOUT = ("M S l beta V_D R n_valves pP pT p_min p_reg C_leak F_C F_S v_s v_tanh b g_y "
              "omega_v zeta_v rate_v k_stop c_stop").split()


def test_new_fields_appended_and_indexed():
    assert PARAM_NAMES[:len(OLD_LAYOUT)] == tuple(OLD_LAYOUT)
    assert PARAM_NAMES[P.I_NULLB] == "null_bias"
    assert PARAM_NAMES[P.I_HYST] == "hysteresis"
    assert PARAM_NAMES[P.I_KC0] == "K_c0"
    assert PARAM_NAMES[P.I_AR] == "area_ratio"  # issue 19, appended after them
    assert N_PARAMS == len(OLD_LAYOUT) + 4
    p = BenchParams.typical_bench()
    assert BenchParams.from_array(p.to_array()) == p


def test_ideal_preset_is_todays_default():
    assert BenchParams.ideal() == BenchParams()
    p = BenchParams()
    assert p.null_bias == 0.0 and p.hysteresis == 0.0 and p.K_c0 == 0.0


def test_ideal_preset_bit_identical():
    """Open loop and four closed loops on the ideal preset reproduce, bit for bit, the
    digests written from the plant before the imperfections existed (commit 7175266; the
    digests were rewritten once for a rounding-level change of the friction's arithmetic,
    see ideal_reference.py)."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from ideal_reference import REF, digests

    ref = json.loads(REF.read_text())
    assert digests(BenchParams.ideal()) == ref


def test_typical_bench_from_datasheet_constants():
    p = BenchParams.typical_bench()
    assert p.null_bias == pytest.approx(0.02 * 20 / 55.6)
    assert p.hysteresis == 0.005
    assert p.K_c0 == pytest.approx(0.5e-3 / 60 / (2 * 210e5))
    assert P.centre_leakage_coefficient(1e-5, 1e7) == pytest.approx(5e-13)
    with pytest.raises(ValueError, match="p_s"):
        P.centre_leakage_coefficient(1e-5, 0.0)
    with pytest.raises(ValueError, match="Q_c"):
        P.centre_leakage_coefficient(-1.0, 1e7)
    assert BenchParams.typical_bench(null_bias=-0.01).null_bias == -0.01


@pytest.mark.parametrize("kw, match", [({"null_bias": 0.3}, "null_bias"),
                                       ({"null_bias": math.nan}, "null_bias"),
                                       ({"hysteresis": -0.01}, "hysteresis"),
                                       ({"hysteresis": 0.6}, "hysteresis"),
                                       ({"K_c0": -1e-13}, "K_c0")])
def test_validation(kw, match):
    with pytest.raises(ValueError, match=match):
        BenchParams(**kw)


def test_play_operator_loop_and_threshold():
    p = BenchParams(hysteresis=0.04).to_array()  # half width 0.02
    w, out = 0.0, []
    u = np.concatenate([np.linspace(0, 0.1, 11), np.linspace(0.1, -0.1, 21),
                        np.linspace(-0.1, 0.1, 21)])
    for uk in u:
        w = spool_play(uk, w, p)
        out.append(w)
    out = np.array(out)
    # rising: lags by h; after the reversal at 0.1 the output holds until u = 0.1 - 2h
    assert out[10] == pytest.approx(0.08)
    i_rev = 10 + np.argmax(u[10:32] <= 0.06 + 1e-12)
    assert np.all(out[10:i_rev + 1] == pytest.approx(0.08))
    assert out[31] == pytest.approx(-0.08)  # falling: leads by h
    # loop width: at u = 0 the rising and falling branches differ by the full width H
    up, down = out[42], out[21]
    assert u[42] == pytest.approx(0.0) and u[21] == pytest.approx(0.0)
    assert down - up == pytest.approx(0.04)
    # saturation first, identity for the ideal valve
    assert spool_play(3.0, 0.0, p) == pytest.approx(0.98)
    ideal = BenchParams().to_array()
    assert spool_play(0.37, -0.2, ideal) == 0.37


def test_integrate_applies_play_per_tick():
    bp = BenchParams(hysteresis=0.02, null_bias=0.01)
    p = bp.to_array()
    rng = np.random.default_rng(1)
    u = np.repeat(rng.uniform(-0.05, 0.05, 30), 5)
    x0 = rest_state(bp, 0.0)
    got = integrate(x0, u, params=bp)
    x, w = x0.copy(), 0.0
    for k, uk in enumerate(u):
        w = spool_play(uk, w, p)
        advance(x, w, 1e-3, DEFAULT_SUBSTEPS, p)
        assert np.array_equal(x, got[k + 1])


def test_null_bias_moves_the_spool_null():
    b = 0.02
    bp = BenchParams(null_bias=b)
    x = rest_state(bp, 0.0)
    # spool at -b, still: at u = 0 it stays open by -b (no acceleration) ...
    x[4] = -b
    assert rhs(0.0, x, 0.0, bp)[5] == 0.0
    # ... and u = b brings it to null: starting closed, it is not driven
    x[4] = 0.0
    assert rhs(0.0, x, b, bp)[5] == pytest.approx(0.0, abs=1e-6)
    assert rhs(0.0, x, 0.0, bp)[5] < 0.0


def test_centre_leakage_flows_and_load_coefficient():
    bp = BenchParams(K_c0=1e-12)
    p = bp.to_array()
    pm = 0.5 * (bp.pP + bp.pT)
    l1, l2 = valve_centre_leakage(pm, pm, p)
    assert l1 == 0.0 and l2 == 0.0
    d = 1e5  # load pressure p1 - p2 [Pa]
    l1, l2 = valve_centre_leakage(pm + d / 2, pm - d / 2, p)
    # Q_L = (L1 + L2) / 2 = -n K_c0 (p1 - p2)
    assert 0.5 * (l1 + l2) == pytest.approx(-bp.n_valves * bp.K_c0 * d)


@pytest.mark.parametrize("kw", [{"K_c0": 1e-12}, {"K_c0": 5e-13, "C_leak": 3e-13,
                                                   "null_bias": 0.01}])
def test_linearize_matches_rhs_with_leakage(kw):
    """The operating point of linearize holds the plant (rhs = 0) and its pressure-form A
    is the Jacobian of rhs (central differences)."""
    bp = BenchParams(**kw)
    y0 = 0.02
    lm = linearize(bp, y0=y0, form="pressure")
    x = lm.x_op.copy()
    f0 = rhs(0.0, x, lm.u_op, bp)
    # relative to the flow terms' size (beta / V * S * 1 mm/s ~ 7e6 Pa/s)
    assert np.max(np.abs(f0[:4])) < 1e-3 * (bp.beta / bp.V0 * bp.S * 1e-3)
    steps = [1e-6, 1e-5, 10.0, 10.0]
    J = np.empty((4, 4))
    for j, h in enumerate(steps):
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        J[:, j] = (rhs(0.0, xp, lm.u_op, bp)[:4] - rhs(0.0, xm, lm.u_op, bp)[:4]) / (2 * h)
    # rows of the pressures (the velocity row differs by the dry-friction slope, which
    # linearize leaves out by default)
    for i in (2, 3):
        for j in range(4):
            scale = max(abs(lm.A[i, j]), 1e-3 * np.max(np.abs(lm.A[i])))
            assert abs(J[i, j] - lm.A[i, j]) <= 2e-3 * scale, (i, j, J[i, j], lm.A[i, j])


def test_yva_form_carries_the_leakage_damping_at_mid_stroke():
    bp = BenchParams(K_c0=1e-12, C_leak=2e-13)
    lm3 = linearize(bp, y0=0.0, form="yva")
    lm4 = linearize(bp, y0=0.0, form="pressure")
    pair = np.roots([1.0, lm3.a1, lm3.a2])
    ev = np.linalg.eigvals(lm4.A)
    for r in pair:
        assert np.min(np.abs(ev - r)) < 1e-6 * abs(r)
    # and the leakage raises the damping against the ideal valve
    assert lm3.a1 > linearize(BenchParams(), y0=0.0).a1


def test_spool_play_class_agrees_with_kernel_and_chunks():
    from ehservo.plant.hydraulics import SpoolPlay

    bp = BenchParams(hysteresis=0.03)
    p = bp.to_array()
    u = np.random.default_rng(4).uniform(-1.2, 1.2, 200).cumsum() * 0.01
    w, ref = 0.0, []
    for uk in u:
        w = spool_play(uk, w, p)
        ref.append(w)
    sp = SpoolPlay(bp)
    assert np.array_equal(sp.run(u), np.array(ref))
    a, st = SpoolPlay(bp).run(u[:77], return_state=True)
    b = SpoolPlay(bp).run(u[77:], state=st)
    assert np.array_equal(np.concatenate([a, b]), np.array(ref))
    one = SpoolPlay(bp)
    assert [one.step(x) for x in u[:10]] == ref[:10]

"""Single-rod cylinders (issue 19): ``BenchParams.area_ratio`` = A2 / A1 in the plant, the
design model f3/g3 (docs/single-rod.md) and its linearisation."""

import math

import numpy as np
import pytest

from ehservo.plant import (
    BenchParams,
    f3,
    g3,
    linearize,
    natural_frequency,
    rest_state,
    rhs,
)

RATIOS = (1.0, 0.6, 0.5)


def test_default_is_the_double_rod_and_presets_take_it():
    assert BenchParams().area_ratio == 1.0
    assert BenchParams(area_ratio=1.0) == BenchParams()
    p = BenchParams.typical_bench(area_ratio=0.6)
    assert p.area_ratio == 0.6 and p.A2 == pytest.approx(0.6 * p.A1) and p.A1 == p.S
    assert p.null_bias > 0  # still the typical bench
    assert BenchParams.from_array(p.to_array()) == p
    for bad in (0.0, -0.5, math.nan, 11.0):
        with pytest.raises(ValueError, match="area_ratio"):
            BenchParams(area_ratio=bad)


@pytest.mark.parametrize("ar", RATIOS)
def test_volumes_forces_and_flows(ar):
    """The plant's rhs: V1 = V_D + A1 (l/2 + y), V2 = V_D + A2 (l/2 - y), force A1 p1 - A2 p2,
    p1' = beta/V1 (Q1 - A1 v), p2' = beta/V2 (-Q2 + A2 v) (no leakage, spool closed)."""
    p = BenchParams(area_ratio=ar, F_C=0.0, F_S=0.0, b=0.0)
    A1, A2 = p.S, ar * p.S
    y, v, p1, p2 = 0.04, 0.1, 45e5, 28e5
    V1 = p.V_D + A1 * (p.l / 2 + y)
    V2 = p.V_D + A2 * (p.l / 2 - y)
    np.testing.assert_allclose(p.volumes(y), (V1, V2), rtol=1e-14)
    d = rhs(0, [y, v, p1, p2, 0.0, 0.0], 0.0, p)
    assert d[1] == pytest.approx((A1 * p1 - A2 * p2) / p.M + p.g_y, rel=1e-13)
    assert d[2] == pytest.approx(p.beta / V1 * (-A1 * v), rel=1e-13)
    assert d[3] == pytest.approx(p.beta / V2 * (A2 * v), rel=1e-13)


@pytest.mark.parametrize("ar", RATIOS)
def test_rest_state_is_an_equilibrium(ar):
    """rest_state holds gravity with S (p1 - alpha p2) = -M g_y, p1 + p2 = pP + pT; with the
    valve-centre and seal leakage the input u_op of linearize holds it too (the model's
    exact root: the plant's regularised one moves the point by ~100 Pa/s)."""
    p = BenchParams(area_ratio=ar)
    x = rest_state(p, 0.03)
    assert x[2] + x[3] == pytest.approx(p.pP + p.pT, rel=1e-15)
    np.testing.assert_allclose(rhs(0, x, 0.0, p)[:4], 0.0, atol=1e-9)
    q = BenchParams(area_ratio=ar, K_c0=2e-12, C_leak=1e-13, p_reg=1e-3)  # eq. (10)'s root
    lm = linearize(q, y0=0.03)
    x = lm.x_op.copy()
    d = rhs(0, x, lm.u_op, q)
    assert abs(d[1]) < 1e-9 and abs(d[2]) < 1e-3 and abs(d[3]) < 1e-3  # Pa/s


@pytest.mark.parametrize("ar", RATIOS)
@pytest.mark.parametrize("u", [0.4, -0.3])
@pytest.mark.parametrize("C_leak, K_c0", [(0.0, 0.0), (2e-12, 0.0), (0.0, 1e-11)])
def test_f3_g3_match_plant_jerk(ar, u, C_leak, K_c0):
    """a' of the plant (spool held at u) equals f3 + g3 u for unequal areas (Yao et al. 2000's
    model; derivation in docs/single-rod.md), leakage included."""
    p = BenchParams(p_reg=1e-3, C_leak=C_leak, K_c0=K_c0, area_ratio=ar)
    x = np.array([0.04, 0.12, 45e5, 28e5, u, 0.0])
    f = rhs(0, x, u, p)
    eps = 1e-8
    jerk = (rhs(0, x + eps * f, u, p)[1] - rhs(0, x - eps * f, u, p)[1]) / (2 * eps)
    X = np.array([x[0], x[1], f[1]])
    model = f3(X, x[2], x[3], p) + g3(X, x[2], x[3], p.pP, p.pT, u, p) * u
    assert model == pytest.approx(jerk, rel=1e-5)


def _jacobian(fun, x0, steps):
    J = np.zeros((len(fun(x0)), len(x0)))
    for i, h in enumerate(steps):
        e = np.zeros(len(x0))
        e[i] = h
        J[:, i] = (fun(x0 + e) - fun(x0 - e)) / (2 * h)
    return J


@pytest.mark.parametrize("ar", (0.6, 0.5))
@pytest.mark.parametrize("y0", (0.0, 0.05))
def test_linearize_pressure_form_is_the_jacobian(ar, y0):
    """form="pressure" equals the numerical Jacobian of the plant in (y, v, p1, p2, u), leakage
    included (p_reg tiny: eq. (10)'s root)."""
    p = BenchParams(area_ratio=ar, p_reg=1e-3, K_c0=2e-12, C_leak=1e-13)
    lm = linearize(p, y0=y0, form="pressure", dry_friction=True)
    x0 = lm.x_op

    def f(z):
        x = x0.copy()
        x[:4] = z[:4]
        x[4] = z[4]  # spool opening = the input (valve instantaneous)
        return rhs(0, x, lm.u_op, p)[:4]

    z0 = np.append(x0[:4], x0[4])
    J = _jacobian(f, z0, (1e-6, 1e-7, 10.0, 10.0, 1e-6))
    scale = np.abs(J).max(axis=1, keepdims=True)
    np.testing.assert_allclose(lm.A / scale, J[:, :4] / scale, atol=1e-5)
    np.testing.assert_allclose(lm.B[:, 0] / scale[:, 0], J[:, 4] / scale[:, 0], atol=1e-6)


def _tf(m, s):
    return (m.C @ np.linalg.solve(s * np.eye(m.A.shape[0]) - m.A, m.B))[0, 0]


@pytest.mark.parametrize("ar", (0.6, 0.5))
def test_linearize_yva_is_the_pressure_form_without_leakage(ar):
    """Without leakage the [y, v, a] model has the pressure form's y-response exactly: the
    same transfer function y/u (the common-mode pressure is uncontrollable from u in y)."""
    p = BenchParams(area_ratio=ar)
    for y0 in (0.0, 0.06):
        yva = linearize(p, y0=y0)
        pf = linearize(p, y0=y0, form="pressure")
        for s in (10j, 300j, 2000j, 1e4j):
            assert _tf(yva, s) == pytest.approx(_tf(pf, s), rel=1e-9)
        # the hydraulic frequency is sqrt(a2): natural_frequency's beta/M (A1^2/V1 + A2^2/V2)
        assert math.sqrt(yva.a2) / (2 * math.pi) == pytest.approx(natural_frequency(p, y0))


def test_linearize_equal_area_branch_agrees_with_the_general_formula():
    """The single-rod formulas at area_ratio -> 1 give the double rod's (the double rod keeps
    its own code so the reference digests stay bit-identical)."""
    q = BenchParams(K_c0=2e-12, C_leak=1e-13)
    a = linearize(q, y0=0.0)
    b = linearize(q.replace(area_ratio=1.0 - 1e-12), y0=0.0)
    for k in ("a1", "a2", "b0", "u_op"):
        assert getattr(b, k) == pytest.approx(getattr(a, k), rel=1e-8, abs=1e-15)


@pytest.mark.parametrize("ar", (0.6, 0.5))
def test_with_natural_frequency_single_rod(ar):
    f0 = natural_frequency(BenchParams(area_ratio=ar), 0.03)  # below 285 Hz: A2 < A1
    assert f0 < 285.0
    p = BenchParams.with_natural_frequency(0.9 * f0, 0.03, area_ratio=ar)
    assert p.V_D > BenchParams().V_D
    assert natural_frequency(p, 0.03) == pytest.approx(0.9 * f0, rel=1e-10)
    with pytest.raises(ValueError, match="dead volume"):
        BenchParams.with_natural_frequency(285.0, 0.03, area_ratio=ar)

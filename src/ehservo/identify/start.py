r"""The equation-error start of :func:`ehservo.identify.fit` (step 1 of its route).

With the velocity v and the acceleration a of the position estimated by the toolkit's Kalman
differentiator run forwards and backwards (:func:`ehservo.differentiators.differentiate`,
``"kalman"``; the two passes averaged, so the estimates have no lag), the pressures smoothed
by a zero-phase Butterworth filter and the spool opening reconstructed from the logged input
through the known play and spool model, the pressure equations

    V1 p1' / beta + A1 v + Q_L = R_t chi_1 (x - nb) + k (pP + pT - 2 p1)
    V2 p2' / beta - A2 v - Q_L = -R_t chi_2 (x - nb) - k (2 p2 - pP - pT)

are linear in ``(1/beta, R_t, R_t nb, k)`` (``R_t = n_valves R``, ``k = n_valves K_c0``,
``x`` the opening without null bias) and the low-passed force balance
``A1 p1 - A2 p2 + M g_y - M a = F_C T + (F_S - F_C) E T + b v`` (``T = tanh(v / v_tanh)``,
``E = exp(-|v| / v_s)``) is linear in ``(F_C, F_S - F_C, b)``. The regressors carry the
estimates' noise and lag (``p1'`` noise makes beta come out high, the low-pass smears the
Stribeck curve), so these values only start the output-error refinement
(:mod:`ehservo.identify.shooting`).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["equation_error", "friction_start", "kalman_zero_phase", "lowpass"]


def kalman_zero_phase(x, dt, order):
    """Forward-backward average of the toolkit's Kalman differentiator (no lag)."""
    from ..differentiators import differentiate

    d1 = np.diff(x, 2)
    r = max(float(np.median(np.abs(d1))) / 0.6745, 1e-30) ** 2 / 6.0  # white-noise level
    kw = {"q": 1e5 * (np.std(x) / 0.05) ** 2 if order else 1.0, "r": r}
    zf = differentiate(x, dt, method="kalman", order=2, **kw)
    zb = differentiate(x[::-1], dt, method="kalman", order=2, **kw)[::-1]
    return 0.5 * (zf[:, 0] + zb[:, 0]), 0.5 * (zf[:, 1] - zb[:, 1]), 0.5 * (zf[:, 2] + zb[:, 2])


def lowpass(x, dt, fc):
    """Zero-phase 4th-order Butterworth low-pass of ``x`` at ``fc`` [Hz] (tick ``dt`` [s])."""
    from scipy.signal import butter, sosfiltfilt

    sos = butter(4, min(fc * 2.0 * dt, 0.95), output="sos")
    return sosfiltfilt(sos, x)


def _chi(p1, p2, pP, pT, xs):
    pos = xs >= 0
    c1 = np.sqrt(np.abs(np.where(pos, pP - p1, p1 - pT)))
    c2 = np.sqrt(np.abs(np.where(pos, p2 - pT, pP - p2)))
    return c1, c2


def equation_error(d, dt, kn, sig):
    """Linear least-squares start of the pressure equations (module docstring, step 1)."""
    A1, A2 = kn.A1, kn.A2
    y, v = sig["y"], sig["v"]
    p1, p2 = sig["p1"], sig["p2"]
    dp1, dp2 = np.gradient(p1, dt), np.gradient(p2, dt)
    V1, V2 = kn.volumes(y)
    ps = kn.pP + kn.pT
    x = sig["x0"]  # opening without null bias
    ok = ((p1 > kn.p_min + 2e5) & (p1 < kn.pP - 2e5) & (p2 > kn.p_min + 2e5)
          & (p2 < kn.pP - 2e5) & (np.abs(x) < 0.95))
    ok[:200] = ok[-200:] = False
    ql = kn.C_leak * (p1 - p2)
    nb = 0.0
    for _ in range(3):  # the branch of eq. (10) follows the opening's sign
        c1, c2 = _chi(p1, p2, kn.pP, kn.pT, x - nb)
        X = np.vstack([np.column_stack([V1 * dp1, -c1 * x, c1, -(ps - 2 * p1)]),
                       np.column_stack([V2 * dp2, c2 * x, -c2, (2 * p2 - ps)])])
        rhs = np.concatenate([-A1 * v - ql, A2 * v + ql])
        m = np.concatenate([ok, ok])
        th = np.linalg.lstsq(X[m], rhs[m], rcond=None)[0]
        nb = th[2] / th[1] if th[1] > 0 else 0.0
    inv_beta, rt, _, k = th
    n = kn.n_valves
    # the valve gain per flow direction (opening > 0: chamber 1 fed, extending), a check of
    # the symmetric valve the plant assumes
    pos = np.concatenate([x - nb >= 0, x - nb >= 0])
    Xd = np.column_stack([X[:, 0], X[:, 1] * pos, X[:, 1] * ~pos, X[:, 2] * pos,
                          X[:, 2] * ~pos, X[:, 3]])
    thd = np.linalg.lstsq(Xd[m], rhs[m], rcond=None)[0]
    return {"R": max(rt / n, 1e-12), "null_bias": float(np.clip(nb, -0.2, 0.2)),
            "K_c0": max(k / n, 0.0), "beta": 1.0 / inv_beta if inv_beta > 0 else kn.beta,
            "R_extend": thd[1] / n, "R_retract": thd[2] / n}


def friction_start(d, dt, kn, sig, names):
    """Friction from the low-passed force balance (module docstring): the start values of
    the fitted ``names`` among F_C, F_S, b [N, N, N s/m] and the velocity dither RMS [m/s]
    (the spread of the velocity within the low-pass, fitted as a Gaussian smearing of the
    friction curve)."""
    from scipy.optimize import minimize_scalar
    from scipy.special import erf

    fc = 20.0  # [Hz] the force balance low-passed: what is left of a is quasi-static
    p1, p2 = lowpass(d["p1"], dt, fc), lowpass(d["p2"], dt, fc)
    v, a = lowpass(sig["v"], dt, fc), lowpass(sig["a"], dt, fc)
    rhs = kn.A1 * p1 - kn.A2 * p2 + kn.M * kn.g_y - kn.M * a
    m = (np.abs(a) < 1.0) & (np.abs(sig["y"]) < 0.5 * kn.l - 1e-3)
    m[:300] = m[-300:] = False
    E = np.exp(-np.abs(v) / kn.v_s)

    def solve(log_sigma):
        sg = math.exp(log_sigma)
        T = erf(v / (math.sqrt(2.0) * math.hypot(sg, kn.v_tanh)))
        cols = {"F_C": T - E * T, "F_S": E * T, "b": v}
        r = rhs.copy()
        for k in ("F_C", "F_S", "b"):
            if k not in names:
                r -= getattr(kn, k) * cols[k]
        X = np.column_stack([cols[k] for k in names])[m]
        c = np.linalg.lstsq(X, r[m], rcond=None)[0]
        return c, r[m] - X @ c

    opt = minimize_scalar(lambda ls: float(np.sum(solve(ls)[1] ** 2)),
                          bounds=(math.log(1e-5), math.log(0.05)), method="bounded",
                          options={"xatol": 1e-3})
    c = solve(opt.x)[0]
    return {k: float(max(c[i], 0.0)) for i, k in enumerate(names)}, math.exp(opt.x)



"""Scalar numba kernels of the bench physics: orifice flows, friction, volumes, spool, stops.

All functions take the parameter array ``p = BenchParams().to_array()`` (layout in
:mod:`ehservo.plant.params`) and return SI quantities.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .params import (
    I_AR,
    I_B,
    I_CSTOP,
    I_FC,
    I_FS,
    I_HYST,
    I_KC0,
    I_KSTOP,
    I_L,
    I_NULLB,
    I_NV,
    I_PP,
    I_PREG,
    I_PT,
    I_R,
    I_RV,
    I_S,
    I_VD,
    I_VS,
    I_VTANH,
    I_WV,
    I_ZV,
    as_param_array,
)

__all__ = [
    "sqrt_reg",
    "valve_flows",
    "friction_dry",
    "friction_dry_slope",
    "friction_total",
    "chamber_volumes",
    "spool_accel",
    "SpoolPlay",
    "spool_play",
    "stop_force",
    "valve_centre_leakage",
]


@njit(cache=True, error_model="numpy")
def sqrt_reg(dp, p_reg):
    """Regularised signed root [Pa^1/2]: ``dp / (dp^2 + p_reg^2)^(1/4)``.

    Equals ``sign(dp) sqrt(|dp|)`` of eq. (10) to within 1e-4 relative for
    ``|dp| > 50 p_reg`` and is linear (laminar-like) for ``|dp| << p_reg``, so its slope is
    finite (``1/sqrt(p_reg)``) at zero pressure drop. ``p_reg = 0`` gives eq. (10) exactly.
    """
    if p_reg == 0.0:
        return math.copysign(math.sqrt(abs(dp)), dp)
    return dp / math.sqrt(math.sqrt(dp * dp + p_reg * p_reg))


@njit(cache=True, error_model="numpy")
def valve_flows(xs, p1, p2, p):
    """Turbulent orifice flows of eqs. (9)-(10) for ``n_valves`` identical valves [m^3/s].

    Parameters
    ----------
    xs : float
        Normalised spool opening [-] (clipped to [-1, 1] here).
    p1 : float
        Chamber-1 pressure [Pa].
    p2 : float
        Chamber-2 pressure [Pa].
    p : numpy.ndarray
        Shape (N_PARAMS,) float64 parameter array.

    Returns
    -------
    Q1 : float
        Flow into chamber 1 [m^3/s]. The valve is symmetric (equal metering lands), so a
        single-rod cylinder (``area_ratio`` != 1) has the same orifice flows: only what the
        chambers do with them differs (docs/single-rod.md).
    Q2 : float
        Flow out of chamber 2 [m^3/s]. With ``R_tot = n_valves R``:
        ``Q1 = R_tot chi_1 xs``, ``Q2 = R_tot chi_2 xs`` (eq. (9)).
    """
    x = min(max(xs, -1.0), 1.0)
    rt = p[I_NV] * p[I_R]
    pP = p[I_PP]
    pT = p[I_PT]
    pr = p[I_PREG]
    if x >= 0.0:
        q1 = rt * x * sqrt_reg(pP - p1, pr)
        q2 = rt * x * sqrt_reg(p2 - pT, pr)
    else:
        q1 = rt * x * sqrt_reg(p1 - pT, pr)
        q2 = rt * x * sqrt_reg(pP - p2, pr)
    return q1, q2


@njit(cache=True, error_model="numpy")
def _tanh(x):
    """tanh(x) from one ``exp``: ``(1 - t) / (1 + t)`` with ``t = exp(-2|x|)``, sign of x.

    Within 2.3e-16 absolute of ``math.tanh`` (measured on 1e6 arguments from 1e-3 to 5;
    below |x| ~ 1e-3 the relative error grows as ~1e-16 / |x|, an absolute error of the
    same 1e-16). In the plant's friction this is ~1e-14 N, far below the integrator's
    truncation. The C library's tanh (and expm1) is slow for the mid-range arguments of a
    hold (|v| ~ v_tanh) and lies on the critical path of every RK4 stage, where exp is
    table-driven and fast: with the reciprocals of :func:`friction_dry`, 10 s of the plant
    went from 12 to 7.7 ms (``benchmarks/bench_plant.py``).
    """
    t = math.exp(-2.0 * abs(x))
    return math.copysign((1.0 - t) / (1.0 + t), x)


@njit(cache=True, error_model="numpy")
def friction_dry(v, p):
    """Dry (Stribeck/Tustin) friction h(v) [N], eq. (8) corrected (docs/paper-corrected.md).

    ``h(v) = [F_C + (F_S - F_C) exp(-|v| / v_s)] tanh(v / v_tanh)``; it OPPOSES motion:
    ``M a = S dp - h(v) - b v + M g_y`` (eq. (7) prints ``+h``; we use the sign of eq. (13)).
    """
    fc = p[I_FC]
    # reciprocals of parameters: loop-invariant, so the compiler can hoist them out of the
    # integrator's loops and each RK4 stage multiplies instead of dividing on its critical
    # path (results differ in the last bit)
    stribeck = math.exp(-abs(v) * (1.0 / p[I_VS]))
    return (fc + (p[I_FS] - fc) * stribeck) * _tanh(v * (1.0 / p[I_VTANH]))


@njit(cache=True, error_model="numpy")
def friction_dry_slope(v, p):
    """dh/dv [N s/m] of :func:`friction_dry`; ``hdot = h'(v) a`` in eq. (13)."""
    fc = p[I_FC]
    dfs = p[I_FS] - fc
    vs = p[I_VS]
    vt = p[I_VTANH]
    e = math.exp(-abs(v) / vs)
    th = math.tanh(v / vt)
    sgn = 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)
    return -dfs * e * sgn / vs * th + (fc + dfs * e) * (1.0 - th * th) / vt


@njit(cache=True, error_model="numpy")
def friction_total(v, p):
    """Total friction force h(v) + b v [N], opposing motion."""
    return friction_dry(v, p) + p[I_B] * v


@njit(cache=True, error_model="numpy")
def chamber_volumes(y, p):
    """Chamber volumes [m^3], eq. (15): ``V1 = V0 + S y``, ``V2 = V0 - S y``, V0 = V_D + S l/2.

    With unequal areas (single rod, ``area_ratio = A2 / A1``, docs/single-rod.md) chamber 2
    has ``A2 = area_ratio S``: ``V2 = V_D + A2 l / 2 - A2 y`` (the same numbers as eq. (15)
    for ``area_ratio = 1``, bit for bit). Floored at ``V_D / 10`` so an end-stop
    penetration cannot make them vanish.
    """
    S = p[I_S]
    a2 = S * p[I_AR]
    v0 = p[I_VD] + 0.5 * S * p[I_L]
    v02 = p[I_VD] + 0.5 * a2 * p[I_L]
    vmin = 0.1 * p[I_VD]
    return max(v0 + S * y, vmin), max(v02 - a2 * y, vmin)


@njit(cache=True, error_model="numpy")
def spool_accel(xs, vs, u, p):
    """Spool acceleration [1/s^2] of the rate-limited second-order valve model.

    ``xs'' = 2 zeta w (sat_r(w (u - xs) / (2 zeta)) - xs')`` with the smooth saturation
    ``sat_r(q) = q / sqrt(1 + (q / r)^2)`` (cheaper than ``r tanh(q / r)``): for small signals
    this is the
    linear ``xs'' = w^2 (u - xs) - 2 zeta w xs'`` (w = omega_v, the paper's 1 kHz at 5 %);
    for large signals the spool velocity saturates smoothly at ``r = rate_v`` (full openings
    per second), so large steps are slower (about 300 Hz bandwidth at 100 % for the defaults).
    ``u`` is saturated to [-1, 1] first (the amplifier's rated current), then the null bias
    is subtracted: the spool is at null for ``u = null_bias`` (the datasheet definition: the
    input needed to bring the valve to null), so its command is ``sat(u) - null_bias``.
    """
    us = min(max(u, -1.0), 1.0) - p[I_NULLB]
    w = p[I_WV]
    z = p[I_ZV]
    # parameter quotients as factors: loop-invariant, hoisted out of the integrator's loops,
    # so each RK4 stage multiplies instead of dividing (the divider, shared with sqrt, is
    # the busiest unit of a stage)
    q = (us - xs) * (w / (2.0 * z))
    qr = q * (1.0 / p[I_RV])
    vd = q / math.sqrt(1.0 + qr * qr)
    return 2.0 * z * w * (vd - vs)


@njit(cache=True, error_model="numpy")
def stop_force(y, v, p):
    """End-stop force [N]: spring-damper acting only beyond ``|y| = l / 2``.

    ``F = -k_stop d - c_stop v min(d / 1e-4, 1)`` with penetration ``d``; the damping is ramped
    in over the first 0.1 mm so the force is continuous at contact.
    """
    half = 0.5 * p[I_L]
    if y > half:
        d = y - half
        return -p[I_KSTOP] * d - p[I_CSTOP] * v * min(d * 1e4, 1.0)
    if y < -half:
        d = -half - y
        return p[I_KSTOP] * d - p[I_CSTOP] * v * min(d * 1e4, 1.0)
    return 0.0


@njit(cache=True, error_model="numpy")
def valve_centre_leakage(p1, p2, p):
    """Leakage across the spool lands at null, per chamber [m^3/s] (not in the paper).

    Each land of each valve passes ``K_c0`` [m^3 s^-1 Pa^-1] times its pressure drop
    (laminar, i.e. linearised about null): chamber 1 gains ``n K_c0 [(pP - p1) - (p1 - pT)]``
    from the supply land and loses to the return land; chamber 2 likewise. Returns
    ``(L1, L2)``: L1 into chamber 1, L2 OUT of chamber 2 (the signs of Q1, Q2 in eq. (9)),
    ``L1 = n K_c0 (pP + pT - 2 p1)``, ``L2 = n K_c0 (2 p2 - pP - pT)``. The load-flow
    coefficient ``-d((L1 + L2) / 2) / d(p1 - p2)`` is ``n K_c0``: the valve's null
    flow-pressure coefficient (Merritt's K_c0), which adds to ``C_leak`` (piston seal) in the
    damping. Its dependence on the spool opening (the leak of the closing land falls within
    a few radial clearances of travel) is neglected: beyond null it is < 1 % of the flow.
    """
    k = p[I_NV] * p[I_KC0]
    s = p[I_PP] + p[I_PT]
    return k * (s - 2.0 * p1), k * (2.0 * p2 - s)


@njit(cache=True, error_model="numpy")
def spool_play(u, w, p):
    """Play (backlash) operator of full width ``H = hysteresis`` on the valve input [-].

    ``w_new = min(max(w, sat(u) - H/2), sat(u) + H/2)`` with ``sat`` the [-1, 1] saturation
    and ``w`` the play's previous output: the spool command follows the input only after
    the input has moved by H since its last reversal, which gives a hysteresis loop of width
    H and a threshold of H. The loop's input is held over each tick (ZOH), and a play is
    rate independent, so applying it once per tick to the held value is exact (no time
    constant, no extra plant state; :func:`ehservo.plant.integrate_nb` and the closed loop
    carry ``w``). ``H = 0`` returns ``u`` unchanged. Why not a plant state: a play has no
    ODE in terms of u (its output moves with du/dt on the band's edges), so a state form needs
    the input's rate or a regularising time constant (an approximation), and a 7th state
    would change the state layout every kernel, sensor and export reads.
    """
    h = 0.5 * p[I_HYST]
    if h <= 0.0:
        return u
    us = min(max(u, -1.0), 1.0)
    return min(max(w, us - h), us + h)


@njit(cache=True, error_model="numpy")
def _play_run(u, w0, p, out):
    w = w0
    for k in range(u.shape[0]):
        w = spool_play(u[k], w, p)
        out[k] = w
    return w


class SpoolPlay:
    """Stateful play of the valve input (thin wrapper of :func:`spool_play`).

    ``step(u)`` returns the spool command for one held input; ``run(u, state=None,
    return_state=False)`` processes a sequence and continues exactly in chunks.

    Parameters
    ----------
    params : BenchParams or numpy.ndarray
        The bench, or its (N_PARAMS,) parameter array (``hysteresis`` = full width of the
        play [-]).
    w0 : float
        Initial play output [-] (0: centred, as the closed loop starts).
    """

    def __init__(self, params, w0=0.0):
        self._p = as_param_array(params)
        if not math.isfinite(float(w0)):
            raise ValueError(f"w0 must be finite, got {w0!r}")
        self.w = float(w0)

    def step(self, u):
        """Spool command [-] for the held input ``u`` [-]; updates the state."""
        self.w = float(spool_play(float(u), self.w, self._p))
        return self.w

    def run(self, u, state=None, return_state=False):
        """Commands (N,) for inputs ``u`` (N,); ``state`` (float) starts from it instead of
        the object's state, which is left as it was in that case."""
        u = np.ascontiguousarray(u, dtype=np.float64).reshape(-1)
        out = np.empty_like(u)
        w0 = self.w if state is None else float(state)
        w = float(_play_run(u, w0, self._p, out))
        if state is None:
            self.w = w
        return (out, w) if return_state else out

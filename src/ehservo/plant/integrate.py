"""Fixed-step integration of the bench plant: classic RK4, sub-steps inside each ZOH interval.

The closed loop (1 kHz) calls :func:`advance` once per tick from numba::

    p = BenchParams().to_array()
    x = rest_state()                         # (6,) float64
    for k in range(n):                       # inside an @njit loop
        u = controller(...)                  # held constant over the tick (ZOH)
        advance(x, u, 1e-3, 4, p)            # x updated in place to t + 1 ms

Default: 4 sub-steps per 1 ms (h = 250 us), the fewest RK4 keeps stable away from the end
stops: the Stribeck/tanh friction near v = 0, whose slope F_S / v_tanh / M ~ 1e4 1/s is the
stiffest term there (coupled with the hydraulic stiffness, the plant's fastest mode at v = 0
is -9.9e3 1/s, |lambda| h = 2.48 against RK4's 2.785). A tick whose velocity reverses through
the friction's steep zone takes twice the sub-steps (:func:`tick_substeps`). Accuracy: over
the paper's runs (each run's input replayed open loop) the position stays within 0.19 um and
the pressures within 0.054 % of the same input with 4x the sub-steps (issue 21's criterion:
1 um, 0.1 %; ``benchmarks/bench_plant_accuracy.py``, tests/plant/test_integrate.py); on a
rougher 10 s noisy-sine input (white noise on u at every tick) 1.0-1.4 um (0.49-0.66 um
with 6 sub-steps, the default before issue 21). ``n_sub`` is a *minimum*: each tick raises
it to the RK4 stability bound :func:`stable_substeps` of the current state, so near the end
stops (the small chamber's regularised orifice has an eigenvalue near -4.7e4 1/s there, and
RK4 is stable only for |lambda| h < 2.78) the tick takes about 20 sub-steps and contact
stays stable whatever ``n_sub`` is.

Subnormal floats: under a constant input the spool velocity (and at rest the piston's)
decays exponentially into subnormal numbers, whose arithmetic is ~100x slower on x86; the
state is flushed to zero below :data:`FLUSH_BELOW` after every tick (physically zero in
every unit used: m, m/s, Pa, 1, 1/s).

Kernels use ``error_model="numpy"`` (no zero-division checks; all divisors are validated
parameters or floored volumes), which makes them about 20 % faster.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..checks import check_dt, check_integer, check_state_vector
from .hydraulics import spool_accel, spool_play
from .model import N_STATES, X, as_param_array, rhs_scalar
from .params import (
    I_AR,
    I_B,
    I_BETA,
    I_CLEAK,
    I_CSTOP,
    I_FC,
    I_FS,
    I_KC0,
    I_KSTOP,
    I_L,
    I_M,
    I_NV,
    I_PMIN,
    I_PP,
    I_PREG,
    I_R,
    I_S,
    I_VD,
    I_VS,
    I_VTANH,
    I_WV,
)

__all__ = ["DEFAULT_SUBSTEPS", "FLUSH_BELOW", "MAX_STABLE_SUBSTEPS", "advance",
           "advance_constants", "advance_from", "advance_from_constants", "integrate",
           "substep_constants"]

#: minimum RK4 sub-steps per 1 ms tick (raised per tick by :func:`stable_substeps`)
DEFAULT_SUBSTEPS = 4
#: state components smaller in magnitude than this are set to 0 after each tick (SI units;
#: keeps subnormal floats out of the arithmetic)
FLUSH_BELOW = 1e-150
#: RK4 is stable on the negative real axis for lambda h > -2.785; margin kept below it
_RK4_REAL_LIMIT = 2.5
#: the same for the dry friction's slope, whose estimate is the larger upper bound: at v = 0
#: the plant's fastest mode, friction coupled with the hydraulic stiffness, is -9.9e3 1/s on
#: the paper bench against the slope's 1.06e4 (eigenvalues of the Jacobian), so |lambda| h
#: stays below 2.5 at the 4 sub-steps this limit allows there
_RK4_FRICTION_LIMIT = 2.7
#: most sub-steps the stability bound may ask for per tick: the paper bench needs about 20
#: at an end stop; parameters needing more (e.g. a mass of 1e-9 kg) are beyond a fixed-step
#: RK4 at this tick, and such a run diverges (and says so) instead of hanging
MAX_STABLE_SUBSTEPS = 200


@njit(cache=True, error_model="numpy")
def substep_constants(dt, p):
    """The parameter-only terms of :func:`stable_substeps` and :func:`tick_substeps`, once.

    A run computes them once from its parameter array and tick (the closed loop, before its
    first tick) and passes them to :func:`tick_substeps_from` at every tick; each term is
    computed with the same operations in the same order as before, so the sub-step counts
    (and every result) are bit-identical to computing them per tick.

    Parameters
    ----------
    dt : float
        Tick [s].
    p : numpy.ndarray
        Shape (N_PARAMS,) float64 parameter array (``BenchParams.to_array()``).

    Returns
    -------
    tuple of float
        ``(S [m^2], half [m], v0 [m^3], v2_0 [m^3], a2 [m^2], vmin_floor [m^3], beta [Pa],
        k_p [m^3/(s Pa)], c_h [m^3/s^2], omega_v [1/s], half_stop [m],
        lam_stop [1/s], n_f [-], zone [m/s], dv_min [m/s])``: the piston area, half the
        stroke, chamber 1's and chamber 2's mid-stroke volumes, chamber 2's area, the volume
        floor, the bulk modulus, the orifice's pressure-slope factor, ``beta S^2 / M``, the
        spool's bandwidth, ``half - 1e-3``, the end stop's rate, the friction's sub-step
        count ``lam_f dt / 2.7``, and the friction zone's half-width and velocity change of
        :func:`tick_substeps`.
    """
    S = p[I_S]
    M = p[I_M]
    beta = p[I_BETA]
    half = 0.5 * p[I_L]
    v0 = p[I_VD] + S * half
    vmin_floor = 0.1 * p[I_VD]
    a2 = S * p[I_AR]  # single rod: chamber 2's area (docs/single-rod.md)
    v2_0 = p[I_VD] + a2 * half
    k_p = p[I_NV] * p[I_R] / np.sqrt(p[I_PREG]) + p[I_CLEAK] + 2.0 * p[I_NV] * p[I_KC0]
    fc = p[I_FC]
    fs = p[I_FS]
    lam_f = (max(fc, fs) / p[I_VTANH] + abs(fs - fc) / p[I_VS] + p[I_B]) / M
    c_h = beta * S * S / M
    lam_stop = p[I_CSTOP] / M + np.sqrt(p[I_KSTOP] / M)
    vt = p[I_VTANH]
    return (S, half, v0, v2_0, a2, vmin_floor, beta, k_p, c_h, p[I_WV], half - 1e-3,
            lam_stop, lam_f * dt / _RK4_FRICTION_LIMIT, p[I_VS] + 3.0 * vt, max(p[I_VS], vt))


@njit(cache=True, error_model="numpy")
def stable_substeps_from(y, v, dt, c):
    """:func:`stable_substeps` given :func:`substep_constants` ``c`` of the same ``dt``."""
    S, half, v0, v2_0, a2, vmin_floor, beta, k_p, c_h, wv, half_stop, lam_stop, n_f = c[:13]
    yb = abs(y) + abs(v) * dt
    v_small = max(min(v0 - S * yb, v2_0 - a2 * yb), vmin_floor)
    v_big = v0 + S * yb
    lam_p = beta / v_small * k_p
    lam_h = np.sqrt(c_h * (1.0 / v_small + 1.0 / v_big))
    lam = max(lam_p, max(lam_h, wv))
    if yb > half_stop:
        lam = max(lam, lam_stop)
    n = max(lam * dt / _RK4_REAL_LIMIT, n_f)
    if not n < MAX_STABLE_SUBSTEPS:  # also NaN
        return MAX_STABLE_SUBSTEPS
    return max(int(np.ceil(n)), 1)


@njit(cache=True, error_model="numpy")
def stable_substeps(y, v, dt, p):
    """Smallest number of RK4 sub-steps over ``dt`` [s] that is stable from state ``(y, v)``.

    Bounds the magnitudes of the plant's fastest eigenvalues over the tick [1/s]: the
    chamber pressure through the regularised orifice, ``beta / V_min (n R / sqrt(p_reg) +
    C_leak + 2 n K_c0)`` with ``V_min`` the smaller chamber at ``|y| + |v| dt`` (eq. (15),
    floored as in the model); the dry friction's slope at v = 0, ``(max(F_C, F_S) /
    v_tanh + |F_S - F_C| / v_s + b) / M``; the hydraulic mode ``sqrt(beta S^2 / M (1/V1 +
    1/V2))``; the spool ``omega_v``; the end stop ``c_stop / M + sqrt(k_stop / M)`` once
    within 1 mm of it. The largest, times ``dt``, over 2.5 (RK4's real-axis limit is
    2.785; 2.7 for the friction's slope, :data:`_RK4_FRICTION_LIMIT`), rounded up, at most
    :data:`MAX_STABLE_SUBSTEPS`. The parameter-only terms are :func:`substep_constants`
    (a loop computes them once and calls :func:`stable_substeps_from`).

    Parameters
    ----------
    y : float
        Position from mid-stroke [m].
    v : float
        Velocity [m/s].
    dt : float
        Tick [s].
    p : numpy.ndarray
        Shape (N_PARAMS,) float64 parameter array (``BenchParams.to_array()``).

    Returns
    -------
    int
        The number of sub-steps, >= 1.
    """
    return stable_substeps_from(y, v, dt, substep_constants(dt, p))


@njit(cache=True, error_model="numpy")
def tick_substeps_from(y, v, a, dt, n_sub, c):
    """:func:`tick_substeps` given :func:`substep_constants` ``c`` of the same ``dt``."""
    n = max(n_sub, stable_substeps_from(y, v, dt, c))
    zone = c[13]
    dv = a * dt
    v1 = v + dv
    if min(v, v1) < zone and max(v, v1) > -zone and abs(dv) > c[14]:
        n = min(2 * n, max(n, MAX_STABLE_SUBSTEPS))
    return n


@njit(cache=True, error_model="numpy")
def tick_substeps(y, v, a, dt, n_sub, p):
    """RK4 sub-steps of one tick: ``max(n_sub, stable_substeps)``, doubled across the friction.

    The dry friction of eq. (8) (corrected) changes over two velocity scales, ``v_tanh``
    (the tanh smoothing) and ``v_s`` (Stribeck). A tick whose velocity, extrapolated from
    its start with the acceleration ``a`` (``v`` to ``v + a dt``), comes within
    ``v_s + 3 v_tanh`` of zero while changing by more than ``max(v_s, v_tanh)`` crosses the
    steep part of the friction law faster than a fixed step resolves it (a reversal of the
    sine): that tick takes twice the sub-steps (at most ``max(n_sub,
    MAX_STABLE_SUBSTEPS)``). On the paper's runs this is 0-4.4 % of the ticks, and it
    lowers the worst difference from a 4x-sub-step reference at the default from 0.33 to
    0.19 um and from 0.098 to 0.054 % in the pressures (``benchmarks/bench_plant_accuracy.py``).

    Parameters
    ----------
    y : float
        Position from mid-stroke [m].
    v : float
        Velocity [m/s].
    a : float
        Acceleration dv/dt at the tick's start [m/s^2].
    dt : float
        Tick [s].
    n_sub : int
        The caller's minimum number of sub-steps.
    p : numpy.ndarray
        Shape (N_PARAMS,) float64 parameter array.

    Returns
    -------
    int
        The tick's number of sub-steps, >= 1.
    """
    return tick_substeps_from(y, v, a, dt, n_sub, substep_constants(dt, p))


@njit(cache=True, error_model="numpy")
def advance(x, u, dt, n_sub, p):
    """Integrate the plant over one zero-order-hold interval, in place.

    Parameters
    ----------
    x : numpy.ndarray
        Shape (6,) float64, state ``[y, v, p1, p2, xs, vs]`` (SI); overwritten with the
        state at ``t + dt``.
    u : float
        Valve input held over the interval (normalised; saturated to [-1, 1]).
    dt : float
        Interval [s] (1e-3 for the 1 kHz loop).
    n_sub : int
        Minimum number of RK4 sub-steps; raised to :func:`stable_substeps` of the state at
        the start of the tick and doubled across the friction's steep zone
        (:func:`tick_substeps`; step ``dt`` over that count).
    p : numpy.ndarray
        Shape (N_PARAMS,) float64 parameter array (``BenchParams.to_array()``).

    Returns
    -------
    numpy.ndarray
        ``x``, the same array (for chaining). After each sub-step p1, p2 are clamped to
        ``[p_min, pP]``; after the tick, components below :data:`FLUSH_BELOW` in magnitude
        are set to 0 (no subnormal arithmetic).
    """
    return advance_constants(x, u, dt, n_sub, p, substep_constants(dt, p))


@njit(cache=True, error_model="numpy")
def advance_constants(x, u, dt, n_sub, p, c):
    """:func:`advance` given ``c = substep_constants(dt, p)``, computed once by a caller that
    steps many ticks with the same ``dt`` and ``p`` (:func:`integrate_nb`, the
    identification's windows); bit-identical to :func:`advance`.

    Parameters
    ----------
    x : numpy.ndarray
        Shape (6,) float64 state (SI), overwritten with the state at ``t + dt``.
    u : float
        Valve input held over the interval (normalised).
    dt : float
        Interval [s], the ``dt`` that ``c`` was computed with.
    n_sub : int
        Minimum number of RK4 sub-steps (raised by :func:`tick_substeps_from`).
    p : numpy.ndarray
        Shape (N_PARAMS,) float64 parameter array.
    c : tuple of float
        :func:`substep_constants` of ``(dt, p)``.

    Returns
    -------
    numpy.ndarray
        ``x``, the same array.
    """
    f0, f1, f2, f3, f4, _f5 = rhs_scalar(x[X.y], x[X.v], x[X.p1], x[X.p2], x[X.xs], x[X.vs],
                                         u, p)
    return advance_from_constants(x, u, dt, n_sub, p, c, f0, f1, f2, f3, f4)


@njit(cache=True, error_model="numpy")
def advance_from(x, u, dt, n_sub, p, f0, f1, f2, f3, f4):
    """:func:`advance` given the input-independent derivatives at the start of the tick.

    The first RK4 stage of the first sub-step is ``rhs_scalar`` at ``x`` itself; its first
    five components do not depend on ``u`` (only the spool's acceleration does), so a caller
    that already evaluated them at ``x`` (the closed loop, for the true acceleration ``dv/dt``
    it records) passes them here and the tick costs one plant evaluation less, with the
    same arithmetic (results bit-identical to :func:`advance`).

    Parameters
    ----------
    x : numpy.ndarray
        Shape (6,) float64, state ``[y, v, p1, p2, xs, vs]`` (SI); overwritten with the
        state at ``t + dt``.
    u : float
        Valve input held over the interval (normalised; saturated to [-1, 1]).
    dt : float
        Interval [s].
    n_sub : int
        Minimum number of RK4 sub-steps (raised by :func:`tick_substeps`).
    p : numpy.ndarray
        Shape (N_PARAMS,) float64 parameter array (``BenchParams.to_array()``).
    f0 : float
        dy/dt at ``x`` [m/s] (``rhs_scalar(*x, u, p)[0]``, any ``u``).
    f1 : float
        dv/dt at ``x`` [m/s^2].
    f2 : float
        dp1/dt at ``x`` [Pa/s].
    f3 : float
        dp2/dt at ``x`` [Pa/s].
    f4 : float
        dxs/dt at ``x`` [1/s].

    Returns
    -------
    numpy.ndarray
        ``x``, the same array.
    """
    return advance_from_constants(x, u, dt, n_sub, p, substep_constants(dt, p), f0, f1, f2,
                                  f3, f4)


@njit(cache=True, error_model="numpy")
def advance_from_constants(x, u, dt, n_sub, p, c, f0, f1, f2, f3, f4):
    """:func:`advance_from` given ``c = substep_constants(dt, p)``, computed once per run.

    Bit-identical to :func:`advance_from` (the same sub-step counts and arithmetic); the
    closed loop computes ``c`` before its first tick instead of at each tick.

    Parameters
    ----------
    x : numpy.ndarray
        Shape (6,) float64 state (SI), overwritten with the state at ``t + dt``.
    u : float
        Valve input held over the interval (normalised).
    dt : float
        Interval [s], the ``dt`` that ``c`` was computed with.
    n_sub : int
        Minimum number of RK4 sub-steps (raised by :func:`tick_substeps_from`).
    p : numpy.ndarray
        Shape (N_PARAMS,) float64 parameter array.
    c : tuple of float
        :func:`substep_constants` of ``(dt, p)``.
    f0 : float
        dy/dt at ``x`` [m/s].
    f1 : float
        dv/dt at ``x`` [m/s^2].
    f2 : float
        dp1/dt at ``x`` [Pa/s].
    f3 : float
        dp2/dt at ``x`` [Pa/s].
    f4 : float
        dxs/dt at ``x`` [1/s].

    Returns
    -------
    numpy.ndarray
        ``x``, the same array.
    """
    n_sub = tick_substeps_from(x[0], x[1], f1, dt, n_sub, c)
    h = dt / n_sub
    h2 = 0.5 * h
    h6 = h / 6.0
    pmin = p[I_PMIN]
    pP = p[I_PP]
    y, v, p1, p2, xs, vs = x[X.y], x[X.v], x[X.p1], x[X.p2], x[X.xs], x[X.vs]
    a0, a1, a2, a3, a4 = f0, f1, f2, f3, f4
    a5 = spool_accel(xs, vs, u, p)
    for i in range(n_sub):
        if i > 0:
            a0, a1, a2, a3, a4, a5 = rhs_scalar(y, v, p1, p2, xs, vs, u, p)
        b0, b1, b2, b3, b4, b5 = rhs_scalar(
            y + h2 * a0, v + h2 * a1, p1 + h2 * a2, p2 + h2 * a3, xs + h2 * a4, vs + h2 * a5, u, p
        )
        c0, c1, c2, c3, c4, c5 = rhs_scalar(
            y + h2 * b0, v + h2 * b1, p1 + h2 * b2, p2 + h2 * b3, xs + h2 * b4, vs + h2 * b5, u, p
        )
        d0, d1, d2, d3, d4, d5 = rhs_scalar(
            y + h * c0, v + h * c1, p1 + h * c2, p2 + h * c3, xs + h * c4, vs + h * c5, u, p
        )
        y += h6 * (a0 + 2.0 * (b0 + c0) + d0)
        v += h6 * (a1 + 2.0 * (b1 + c1) + d1)
        p1 += h6 * (a2 + 2.0 * (b2 + c2) + d2)
        p2 += h6 * (a3 + 2.0 * (b3 + c3) + d3)
        xs += h6 * (a4 + 2.0 * (b4 + c4) + d4)
        vs += h6 * (a5 + 2.0 * (b5 + c5) + d5)
        p1 = min(max(p1, pmin), pP)
        p2 = min(max(p2, pmin), pP)
    x[X.y], x[X.v], x[X.p1], x[X.p2], x[X.xs], x[X.vs] = y, v, p1, p2, xs, vs
    for i in range(6):
        if abs(x[i]) < FLUSH_BELOW:
            x[i] = 0.0
    return x


@njit(cache=True, error_model="numpy")
def integrate_nb(x0, u_seq, dt, n_sub, p, out):
    """numba kernel of :func:`integrate`: ``out`` (N+1, 6) receives the states at the ticks.

    Each held input first passes the valve's play (``hysteresis``, exact per held value,
    :func:`ehservo.plant.hydraulics.spool_play`), started centred (``w = 0``).
    """
    x = x0.copy()
    w = 0.0  # play output (bench imperfections; identity for the ideal valve)
    c = substep_constants(dt, p)
    for j in range(x.shape[0]):
        out[0, j] = x[j]
    for k in range(u_seq.shape[0]):
        w = spool_play(u_seq[k], w, p)
        advance_constants(x, w, dt, n_sub, p, c)
        for j in range(x.shape[0]):
            out[k + 1, j] = x[j]


def integrate(x0, u_sequence, *, dt=1e-3, n_sub=DEFAULT_SUBSTEPS, params=None):
    """Simulate the plant under a zero-order-hold input sequence.

    Parameters
    ----------
    x0 : array_like, shape (6,)
        Initial state ``[y (m), v (m/s), p1 (Pa), p2 (Pa), xs (m), vs (m/s)]``, finite.
    u_sequence : array_like, shape (N,)
        Valve input per control interval (normalised, -).
    dt : float
        Control period [s] (the ZOH interval), finite and > 0.
    n_sub : int
        Minimum RK4 sub-steps per interval, an integer >= 1 (raised per interval to the
        stability bound and doubled across the friction's steep zone, :func:`tick_substeps`).
    params : BenchParams, dict, numpy.ndarray or None
        The bench (default: the paper's); an array is ``BenchParams.to_array()``'s layout.

    Returns
    -------
    numpy.ndarray, shape (N + 1, 6)
        State at ``t_k = k dt``, ``k = 0..N`` (row 0 = x0).
    """
    p = as_param_array(params)
    x0 = check_state_vector("x0", x0, N_STATES)
    u = np.ascontiguousarray(u_sequence, dtype=np.float64).reshape(-1)
    n_sub = check_integer("n_sub", n_sub, minimum=1)
    dt = check_dt(dt)
    out = np.empty((u.shape[0] + 1, N_STATES))
    integrate_nb(x0, u, dt, n_sub, p, out)
    return out

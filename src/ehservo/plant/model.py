"""Right-hand side of the bench plant (what the simulation integrates).

State vector ``x`` (shape (6,), SI):

====  =====  ===========================================================
 idx  name   meaning
====  =====  ===========================================================
 0    y      piston position from mid-stroke [m], positive up
 1    v      velocity [m/s]
 2    p1     chamber-1 pressure, absolute [Pa] (chamber 1 grows with y)
 3    p2     chamber-2 pressure, absolute [Pa]
 4    xs     normalised spool opening of the (identical) valves [-]
 5    vs     spool velocity [1/s]
====  =====  ===========================================================

Equations: eq. (7) with friction opposing motion and end stops,
``M v' = A1 p1 - A2 p2 - h(v) - b v + M g_y + F_stop(y, v)``; eqs. (9)-(10) with a regularised
root; eq. (15); ``p1' = beta/V1 (Q1 - A1 v - Q_L)``, ``p2' = beta/V2 (-Q2 + A2 v + Q_L)``
(``A1 = S``, ``A2 = area_ratio S``: equal for the paper's double rod; docs/single-rod.md), with
``Q_L = C_leak (p1 - p2)`` (piston seal) and Q1, Q2 including the valve-centre leakage
(:func:`ehservo.plant.hydraulics.valve_centre_leakage`, ``K_c0``). The spool command is
``sat(u) - null_bias``. ``u`` here is the input AFTER the play of ``hysteresis`` (a
rate-independent memory, applied per held input by
:func:`ehservo.plant.hydraulics.spool_play` in the ZOH integrators; the ideal valve has
none). Pressures are kept in ``[p_min, pP]``: the derivative is made
one-sided at the bounds here and the integrator clamps the state after each step.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np
from numba import njit

from .hydraulics import (
    chamber_volumes,
    friction_total,
    spool_accel,
    stop_force,
    valve_centre_leakage,
    valve_flows,
)
from .params import (
    I_AR,
    I_BETA,
    I_CLEAK,
    I_GY,
    I_KC0,
    I_M,
    I_PMIN,
    I_PP,
    I_S,
    BenchParams,
    as_param_array,
)

__all__ = ["STATE_NAMES", "N_STATES", "X", "rhs", "rhs_scalar", "rhs_array", "as_param_array",
           "rest_state"]

STATE_NAMES = ("y", "v", "p1", "p2", "xs", "vs")
#: index of each state in the state vector (``x[X.p1]``), generated from STATE_NAMES
X = IntEnum("X", STATE_NAMES, start=0)
N_STATES = len(STATE_NAMES)


@njit(cache=True, error_model="numpy", inline="always")
def rhs_scalar(y, v, p1, p2, xs, vs, u, p):
    """Plant derivatives as a tuple of 6 floats (no allocation; for numba callers).

    Parameters
    ----------
    y : float
        Piston position from mid-stroke [m].
    v : float
        Velocity [m/s].
    p1 : float
        Chamber-1 pressure, absolute [Pa].
    p2 : float
        Chamber-2 pressure, absolute [Pa].
    xs : float
        Normalised spool opening [-].
    vs : float
        Spool velocity [1/s].
    u : float
        Valve input, normalised, saturated to [-1, 1].
    p : numpy.ndarray
        Shape (N_PARAMS,) float64 parameter array (``BenchParams.to_array()``).

    Returns
    -------
    tuple of float
        ``(dy [m/s], dv [m/s^2], dp1 [Pa/s], dp2 [Pa/s], dxs [1/s], dvs [1/s^2])``.
    """
    M = p[I_M]
    S = p[I_S]
    beta = p[I_BETA]
    q1, q2 = valve_flows(xs, p1, p2, p)
    if p[I_KC0] != 0.0:  # valve-centre leakage (branch: the ideal valve's sums are unchanged)
        l1, l2 = valve_centre_leakage(p1, p2, p)
        q1 += l1
        q2 += l2
    ql = p[I_CLEAK] * (p1 - p2)
    v1, v2 = chamber_volumes(y, p)
    bv = beta / (v1 * v2)  # one division for beta / V1 = bv V2 and beta / V2 = bv V1
    dp1 = bv * v2 * (q1 - S * v - ql)
    ar = p[I_AR]  # single rod: A2 = ar S (docs/single-rod.md); ar = 1 is bit-identical
    dp2 = bv * v1 * (-q2 + S * ar * v + ql)
    # one-sided derivatives keep p in [p_min, pP] (cavitation floor / supply ceiling)
    pmin = p[I_PMIN]
    pP = p[I_PP]
    if (p1 <= pmin and dp1 < 0.0) or (p1 >= pP and dp1 > 0.0):
        dp1 = 0.0
    if (p2 <= pmin and dp2 < 0.0) or (p2 >= pP and dp2 > 0.0):
        dp2 = 0.0
    force = S * (p1 - ar * p2) - friction_total(v, p) + M * p[I_GY] + stop_force(y, v, p)
    return v, force * (1.0 / M), dp1, dp2, vs, spool_accel(xs, vs, u, p)


@njit(cache=True, error_model="numpy")
def rhs_array(x, u, p, dx):
    """Array form of :func:`rhs_scalar`: writes dx/dt of ``x`` (6,) into ``dx`` (6,)."""
    r = rhs_scalar(x[X.y], x[X.v], x[X.p1], x[X.p2], x[X.xs], x[X.vs], u, p)
    for i in range(N_STATES):
        dx[i] = r[i]


def rhs(t, x, u, params=None):
    """Plant dynamics dx/dt in python-control style (``updfcn(t, x, u, params)``).

    Parameters
    ----------
    t : float
        Time [s] (unused: the plant is time invariant).
    x : array_like
        Shape (6,), state ``[y, v, p1, p2, xs, vs]`` (SI, see the module docstring).
    u : float or array_like
        Valve input, normalised, saturated to [-1, 1] (a float or shape (1,)).
    params : BenchParams, dict, numpy.ndarray or None
        The bench; an array in ``BenchParams.to_array()`` layout (None: the paper bench).

    Returns
    -------
    numpy.ndarray
        Shape (6,), dx/dt [m/s, m/s^2, Pa/s, Pa/s, 1/s, 1/s^2].
    """
    p = as_param_array(params)
    x = np.asarray(x, dtype=np.float64)
    if x.shape != (N_STATES,):
        raise ValueError(f"state must have shape ({N_STATES},), got {x.shape}")
    uu = float(np.asarray(u, dtype=np.float64).reshape(-1)[0])
    return np.array(rhs_scalar(x[X.y], x[X.v], x[X.p1], x[X.p2], x[X.xs], x[X.vs], uu, p))


def rest_state(params=None, y=0.0):
    """State at rest at ``y`` [m] with balanced pressures holding gravity, spool closed.

    ``p1 + p2 = pP + pT`` and ``S (p1 - p2) = -M g_y`` (u = 0 keeps this equilibrium
    without leakage and null bias; with them the input that holds it is ``linearize(...).u_op``
    and ``ehservo.experiments.imperfections.rest_input``). A single rod (``area_ratio`` alpha)
    holds ``S (p1 - alpha p2) = -M g_y`` with the same ``p1 + p2 = pP + pT`` (both chambers'
    valve and leakage flows then balance with one spool opening, docs/single-rod.md).
    Returns a (6,) float64 array.
    """
    p = BenchParams() if params is None else params
    if not isinstance(p, BenchParams):
        p = BenchParams.from_array(as_param_array(p))
    if p.area_ratio != 1.0:
        ps = p.pP + p.pT
        p1 = (-p.M * p.g_y / p.S + p.area_ratio * ps) / (1.0 + p.area_ratio)
        return np.array([y, 0.0, p1, ps - p1, 0.0, 0.0])
    dp = -p.M * p.g_y / p.S
    pm = 0.5 * (p.pP + p.pT)
    return np.array([y, 0.0, pm + 0.5 * dp, pm - 0.5 * dp, 0.0, 0.0])

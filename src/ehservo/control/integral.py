r"""Integral action at the valve input, an option of the linear (eq. (22)) and the
desired-compensation laws.

Rule (k_i [1 / (m s)], u_i_max [-], e = y - y_d [m] with the MEASURED position, dt [s])::

    u_k     = sat(u_law,k + u_I,k)                      sat: clip to [-1, 1]
    u_I,k+1 = clip(u_I,k - k_i e_k dt, -u_i_max, u_i_max)   unless the anti-windup holds it

Anti-windup (two rules, both always on): the integral is clamped to ``|u_I| <= u_i_max`` (a
fraction of the rated input, sized like the null bias it should cancel: MOOG G761 null shift
< 2 %), and it is frozen (conditional integration) on a tick where the output is saturated
(``|u_k| >= 1``) and the increment would push it further into saturation. The integral is an
additive offset to the law's own (saturated) output; with ``k_i = 0`` (the default) the
loop never calls :func:`integral_u` and the law's result is unchanged bit for bit.

The state is one number, ``u_I`` [-], starting at 0.
"""

from __future__ import annotations

import math

from numba import njit

__all__ = ["INTEGRAL_LAYOUT"]

#: layout of the loop's integral array: k_i [1/(m s)], u_i_max [-]
INTEGRAL_LAYOUT = ("k_i", "u_i_max")


@njit(cache=True, error_model="numpy")
def integral_u(u_law, e, state, integ, dt):
    """Add the integral to the law's output, then advance the integral (module docstring).

    Parameters
    ----------
    u_law : float
        The law's output [-], in [-1, 1].
    e : float
        Measured position error y - y_d [m].
    state : numpy.ndarray, shape (>= 1,)
        ``state[0] = u_I`` [-], updated in place.
    integ : numpy.ndarray, shape (2,)
        ``[k_i, u_i_max]`` (:data:`INTEGRAL_LAYOUT`) [1/(m s), -].
    dt : float
        Control period [s].

    Returns
    -------
    float
        u in [-1, 1].
    """
    u_i = state[0]
    u = u_law + u_i
    if not math.isfinite(u):
        u = 0.0
    u = min(max(u, -1.0), 1.0)
    du = -integ[0] * e * dt
    if not ((u >= 1.0 and du > 0.0) or (u <= -1.0 and du < 0.0)) and math.isfinite(du):
        lim = integ[1]
        state[0] = min(max(u_i + du, -lim), lim)
    return u

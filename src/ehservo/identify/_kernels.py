"""numba kernels of the identification: windowed re-simulation (multiple shooting) and the
valve's spool filter on a logged input."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..plant.hydraulics import spool_accel
from ..plant.integrate import advance_constants, substep_constants


@njit(cache=True, error_model="numpy")
def spool_run(w, dt, n_sub, p, out):
    """Spool opening and velocity (N, 2) for the held commands ``w`` (after the play): the
    plant's own spool model (``spool_accel``, rate limit included), ``n_sub`` RK4 steps per
    tick, the null bias of ``p`` included (``p`` the parameter array). The spool's equation
    does not involve the piston's state, so with the plant's sub-steps these are the spool
    states the plant's own RK4 (:func:`ehservo.plant.advance`) computes."""
    xs = 0.0
    vs = 0.0
    h = dt / n_sub
    for k in range(w.shape[0]):
        out[k, 0] = xs
        out[k, 1] = vs
        u = w[k]
        for _ in range(n_sub):
            a1 = spool_accel(xs, vs, u, p)
            x2, v2 = xs + 0.5 * h * vs, vs + 0.5 * h * a1
            a2 = spool_accel(x2, v2, u, p)
            x3, v3 = xs + 0.5 * h * v2, vs + 0.5 * h * a2
            a3 = spool_accel(x3, v3, u, p)
            x4, v4 = xs + h * v3, vs + h * a3
            a4 = spool_accel(x4, v4, u, p)
            xs += h / 6.0 * (vs + 2.0 * v2 + 2.0 * v3 + v4)
            vs += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)


@njit(cache=True, error_model="numpy", nogil=True)
def windows_run(starts, length, x0s, w, dt, n_sub, p, out):
    """Re-simulate the plant over windows: window j starts at tick ``starts[j]`` from the
    state ``x0s[j]`` (6,) and runs ``length`` ticks on the held commands ``w``; ``out[j, i]``
    (y, p1, p2) is the state after ``i + 1`` ticks. Returns False if a state went
    non-finite (the rest of that window is then NaN). Each tick is the plant's
    :func:`~ehservo.plant.integrate.advance_constants` (:func:`~ehservo.plant.advance` with
    the sub-step bound's parameter-only terms computed once); windows are independent, and
    the GIL is released, so threads may run disjoint sets of windows at once
    (:func:`ehservo.identify.shooting.run_windows`)."""
    ok = True
    x = np.empty(6)
    sc = substep_constants(dt, p)
    for j in range(starts.shape[0]):
        for c in range(6):
            x[c] = x0s[j, c]
        k0 = starts[j]
        bad = False
        for i in range(length):
            if not bad:
                advance_constants(x, w[k0 + i], dt, n_sub, p, sc)
                if not (math.isfinite(x[0]) and math.isfinite(x[2]) and math.isfinite(x[3])):
                    bad = True
                    ok = False
            if bad:
                out[j, i, 0] = np.nan
                out[j, i, 1] = np.nan
                out[j, i, 2] = np.nan
            else:
                out[j, i, 0] = x[0]
                out[j, i, 1] = x[2]
                out[j, i, 2] = x[3]
    return ok

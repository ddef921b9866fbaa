"""Estimator faults in the closed loop: an estimate the bench cannot physically produce.

A differentiator that blows up inside the loop does not always make the loop diverge (the
valve saturates, the error may stay within the stroke), so the run must say so itself. The
bounds come from the plant's parameters, not from the run:

- velocity: the flow the valves pass fully open from supply into a chamber at the cavitation
  floor, over the piston area, ``v_max = n_valves R sqrt(pP - p_min) / S`` [m/s] (eqs. (9)-(10);
  0.72 m/s on the paper's bench);
- acceleration: the largest hydraulic force, the full pressure range across the piston, plus
  static friction and gravity, over the moving mass,
  ``a_max = ((pP - p_min) S + F_S + M |g_y|) / M`` [m/s^2] (1.5e3 m/s^2 on the paper's bench).

An estimate beyond ``ESTIMATOR_MARGIN`` times either bound is a fault: the true motion cannot
be there, so the estimator is wrong, whatever the error it causes.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["ESTIMATOR_MARGIN", "estimator_bounds", "estimator_fault"]

#: factor between the physical bound and the fault threshold [-] (pressure overshoot above
#: supply in compression transients and the estimators' noise stay well inside it)
ESTIMATOR_MARGIN = 2.0


def estimator_bounds(plant) -> tuple[float, float]:
    """Physical bounds of the bench's motion (module docstring).

    Parameters
    ----------
    plant : BenchParams
        The simulated bench.

    Returns
    -------
    tuple of float
        (v_max [m/s], a_max [m/s^2]).
    """
    dp = plant.pP - plant.p_min
    v_max = plant.n_valves * plant.R * math.sqrt(dp) / plant.S
    a_max = (dp * plant.S + plant.F_S + plant.M * abs(plant.g_y)) / plant.M
    return v_max, a_max


def estimator_fault(t, v_hat, a_hat, plant, *, completed=None, margin=ESTIMATOR_MARGIN):
    """First tick where an estimate exceeds ``margin`` times the bench's physical bound.

    Parameters
    ----------
    t : numpy.ndarray
        Shape (N,), tick times [s].
    v_hat : numpy.ndarray
        Shape (N,), velocity estimates [m/s].
    a_hat : numpy.ndarray
        Shape (N,), acceleration estimates [m/s^2].
    plant : BenchParams
        The simulated bench (:func:`estimator_bounds`).
    completed : int, optional
        Ticks the simulation completed (later ticks are not looked at).
    margin : float
        Factor on the bounds [-].

    Returns
    -------
    tuple
        (metrics, reason): ``metrics`` has ``estimator_fault`` (bool) and
        ``estimator_fault_at_s`` (time of the first faulty tick [s], or None); ``reason`` is
        a sentence naming the estimate, its value and the bound, or None.
    """
    n = t.size if completed is None else int(completed)
    v_max, a_max = estimator_bounds(plant)
    vh, ah = np.asarray(v_hat[:n]), np.asarray(a_hat[:n])
    with np.errstate(invalid="ignore"):
        bad_v = ~(np.abs(vh) <= margin * v_max)    # NaN counts as beyond
        bad_a = ~(np.abs(ah) <= margin * a_max)
    kv = int(np.argmax(bad_v)) if bad_v.any() else n
    ka = int(np.argmax(bad_a)) if bad_a.any() else n
    k = min(kv, ka)
    if k >= n:
        return {"estimator_fault": False, "estimator_fault_at_s": None}, None
    if kv <= ka:
        what = (f"|v_hat| = {abs(vh[k]):.3g} m/s exceeds {margin:g} x {v_max:.3g} m/s, the "
                "velocity the valves can drive at supply pressure")
    else:
        what = (f"|a_hat| = {abs(ah[k]):.3g} m/s^2 exceeds {margin:g} x {a_max:.3g} m/s^2, the "
                "acceleration the full supply pressure can give the moving mass")
    reason = f"estimator fault at t = {float(t[k]):.4g} s: {what}"
    return {"estimator_fault": True, "estimator_fault_at_s": float(t[k])}, reason

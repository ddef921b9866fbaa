"""Estimator faults in the closed loop: an estimate the bench cannot physically produce.

A differentiator that blows up inside the loop does not always make the loop diverge (the
valve saturates, the error may stay within the stroke), so the run must say so itself. The
bounds come from the plant's parameters, not from the run:

- velocity: the flow the valves pass fully open from supply into the FILLING chamber at the
  cavitation floor, over that chamber's area (eqs. (9)-(10)): extending (v > 0) chamber 1
  fills, ``v_ext = n_valves R sqrt(pP - p_min) / A1``; retracting (v < 0) chamber 2 fills,
  ``v_ret = n_valves R sqrt(pP - p_min) / A2`` with ``A2 = area_ratio A1``
  (docs/single-rod.md). Both are 0.72 m/s on the paper's double-rod bench; a single rod of
  area ratio 0.6 retracts up to 1/0.6 times faster than it extends by this bound.
  The valve's steady no-load speeds are lower and differ by direction too
  (:meth:`~ehservo.plant.BenchParams.velocity_capacity`): at u = +1, ``A1 v = R_tot sqrt(pP -
  p1)``, ``A2 v = R_tot sqrt(p2 - pT)`` and the force balance ``A1 p1 - A2 p2 = -M g_y`` give
  ``v^2 = R_tot^2 (A1 pP - A2 pT + M g_y) / (A1^3 + A2^3)``, at u = -1 ``v^2 = R_tot^2 (A2 pP
  - A1 pT - M g_y) / (A1^3 + A2^3)``: without load the retraction is sqrt(area_ratio) times
  the extension (with pT = 0), 0.50 m/s each way on the paper's bench. They are not bounds
  (an overrunning load or the mass's momentum drives the piston faster, the filling chamber
  then drops towards p_min), so the fault test uses the filling-chamber limit above, which
  is above the no-load speed in each direction. Nor is that limit absolute: from rest at full
  opening without friction the piston's start-up overshoot reaches 0.96, 1.17 and 1.23 times
  it extending at area ratios 1.0, 0.6 and 0.5 (tests/simulation/test_estimator_faults.py),
  inside ``ESTIMATOR_MARGIN``;
- acceleration: the largest hydraulic force each way, one chamber at supply and the other at
  the cavitation floor, plus static friction and gravity, over the moving mass:
  ``a_pos = (A1 pP - A2 p_min + F_S + M |g_y|) / M``, ``a_neg = (A2 pP - A1 p_min + F_S + M
  |g_y|) / M`` [m/s^2] (both ``((pP - p_min) S + F_S + M |g_y|) / M``, 1.5e3 m/s^2, on the
  paper's double-rod bench).

An estimate beyond ``ESTIMATOR_MARGIN`` times either bound is a fault: the true motion cannot
be there, so the estimator is wrong, whatever the error it causes.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["ESTIMATOR_MARGIN", "estimator_bounds", "estimator_bounds_by_direction",
           "estimator_fault"]

#: factor between the physical bound and the fault threshold [-] (pressure overshoot above
#: supply in compression transients and the estimators' noise stay well inside it)
ESTIMATOR_MARGIN = 2.0


def estimator_bounds_by_direction(plant) -> tuple[tuple[float, float], tuple[float, float]]:
    """Physical bounds of the bench's motion in each direction (module docstring).

    Parameters
    ----------
    plant : BenchParams
        The simulated bench (its ``area_ratio`` sets chamber 2's area).

    Returns
    -------
    tuple
        ``((v_ext, v_ret), (a_pos, a_neg))``: the largest speed extending (v > 0) and
        retracting (v < 0) [m/s], the largest acceleration up (a > 0) and down (a < 0)
        [m/s^2], each > 0. Equal pairs for the double rod.
    """
    dp = plant.pP - plant.p_min
    a1, a2 = plant.S, plant.S * plant.area_ratio
    q = plant.n_valves * plant.R * math.sqrt(dp)
    extra = plant.F_S + plant.M * abs(plant.g_y)
    if plant.area_ratio == 1.0:  # the double rod's formulas, bit for bit
        v = q / plant.S
        a = (dp * plant.S + extra) / plant.M
        return (v, v), (a, a)
    return ((q / a1, q / a2),
            ((a1 * plant.pP - a2 * plant.p_min + extra) / plant.M,
             (a2 * plant.pP - a1 * plant.p_min + extra) / plant.M))


def estimator_bounds(plant) -> tuple[float, float]:
    """Physical bounds of the bench's motion, the larger of the two directions (module
    docstring; :func:`estimator_bounds_by_direction` gives each direction's).

    Parameters
    ----------
    plant : BenchParams
        The simulated bench.

    Returns
    -------
    tuple of float
        (v_max [m/s], a_max [m/s^2]).
    """
    (v_ext, v_ret), (a_pos, a_neg) = estimator_bounds_by_direction(plant)
    return max(v_ext, v_ret), max(a_pos, a_neg)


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
        The simulated bench (:func:`estimator_bounds_by_direction`: each sign of an estimate
        is held to its own direction's bound, which differ on a single rod).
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
    (v_ext, v_ret), (a_pos, a_neg) = estimator_bounds_by_direction(plant)
    vh, ah = np.asarray(v_hat[:n]), np.asarray(a_hat[:n])
    with np.errstate(invalid="ignore"):  # NaN counts as beyond
        if n and (vh.max() <= margin * v_ext and vh.min() >= -margin * v_ret
                  and ah.max() <= margin * a_pos and ah.min() >= -margin * a_neg):
            # every estimate inside (a NaN makes a comparison False: the exact test below)
            return {"estimator_fault": False, "estimator_fault_at_s": None}, None
        bad_v = ~((vh <= margin * v_ext) & (vh >= -margin * v_ret))
        bad_a = ~((ah <= margin * a_pos) & (ah >= -margin * a_neg))
    kv = int(np.argmax(bad_v)) if bad_v.any() else n
    ka = int(np.argmax(bad_a)) if bad_a.any() else n
    k = min(kv, ka)
    if k >= n:
        return {"estimator_fault": False, "estimator_fault_at_s": None}, None
    if kv <= ka:
        ret = vh[k] < 0.0
        way = "" if v_ext == v_ret else (" retracting" if ret else " extending")
        what = (f"|v_hat| = {abs(vh[k]):.3g} m/s exceeds {margin:g} x "
                f"{v_ret if ret else v_ext:.3g} m/s, the velocity the valves can drive{way} "
                "at supply pressure")
    else:
        neg = ah[k] < 0.0
        way = "" if a_pos == a_neg else (" downwards" if neg else " upwards")
        what = (f"|a_hat| = {abs(ah[k]):.3g} m/s^2 exceeds {margin:g} x "
                f"{a_neg if neg else a_pos:.3g} m/s^2, the acceleration the full supply "
                f"pressure can give the moving mass{way}")
    reason = f"estimator fault at t = {float(t[k]):.4g} s: {what}"
    return {"estimator_fault": True, "estimator_fault_at_s": float(t[k])}, reason

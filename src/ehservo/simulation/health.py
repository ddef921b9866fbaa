"""Feasibility and health checks of a run: what :func:`ehservo.simulate` warns about.

- the reference leaves the stroke (``|y_d| > l / 2``): no law can follow it, and the run
  would only show up as "diverged";
- the reference is faster than the valve can drive at the supply pressure:
  ``|v_d| > v_max = n_valves R sqrt((pP - pT) / 2) / S`` [m/s], the no-load velocity at full
  opening (any load makes one direction slower still);
- a sensor reading outside its range (true value plus noise beyond the ADC's range): the
  reading is clipped, and a law that uses it sees a wrong number (a 100 bar supply sensor on
  a 141 bar supply reads 100 bar).

Each finding is a :class:`HealthWarning` naming the quantity, the first time and the number
of ticks; the counts are metrics (:data:`HEALTH_METRIC_NAMES`).
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from ..plant.sensors import SN
from .result import signal_unit

__all__ = ["HEALTH_METRIC_NAMES", "HealthWarning", "health_metrics"]

#: the count metrics (ticks) added to ``SimulationResult.metrics``
HEALTH_METRIC_NAMES = (
    "ref_outside_stroke_ticks",  # ticks with |y_d| > l / 2 [-]
    "ref_too_fast_ticks",  # ticks with |v_d| > the valve's no-load velocity at pP [-]
    "sensor_clipped_ticks",  # ticks with at least one sensor reading clipped to its range [-]
)

#: the sensors' names in the messages, by noise column (SN)
_SENSOR_NAMES = {"y": "position y", "p1": "chamber pressure p1", "p2": "chamber pressure p2",
                 "pP": "supply pressure pP", "pT": "tank pressure pT"}


class HealthWarning(UserWarning):
    """A run asked for something the bench cannot do, or a sensor clipped."""


def valve_velocity_limit(plant) -> float:
    """No-load piston velocity at full valve opening and the bench's supply pressure [m/s]."""
    return plant.n_valves * plant.R * math.sqrt(max(0.5 * (plant.pP - plant.pT), 0.0)) / plant.S


def _first(t, mask):
    return float(t[int(np.argmax(mask))])


def _reference_findings(t, ref, plant):
    msgs, counts = [], {}
    half = 0.5 * plant.l
    out = np.abs(ref[:, 0]) > half
    counts["ref_outside_stroke_ticks"] = int(out.sum())
    if out.any():
        msgs.append(f"reference position y_d outside the stroke (|y_d| <= {half:g} m) at "
                    f"{int(out.sum())} tick(s) from t = {_first(t, out):.4g} s (max |y_d| = "
                    f"{float(np.max(np.abs(ref[:, 0]))):.4g} m)")
    vmax = valve_velocity_limit(plant)
    fast = np.abs(ref[:, 1]) > vmax
    counts["ref_too_fast_ticks"] = int(fast.sum())
    if fast.any():
        msgs.append(f"reference velocity v_d faster than the valve can drive at the supply "
                    f"pressure (|v_d| <= {vmax:.4g} m/s) at {int(fast.sum())} tick(s) from "
                    f"t = {_first(t, fast):.4g} s (max |v_d| = "
                    f"{float(np.max(np.abs(ref[:, 1]))):.4g} m/s)")
    return msgs, counts


def _sensor_findings(t, true_values, noise, adc, n):
    msgs = []
    any_clip = np.zeros(n, dtype=bool)
    for key, name in _SENSOR_NAMES.items():
        unit = signal_unit(key)
        i = int(getattr(SN, key))
        tv = true_values[i]
        x = (tv[:n] if np.ndim(tv) else tv) + noise[:n, i]
        lo, hi = adc[i]
        with np.errstate(invalid="ignore"):
            if x.size and x.min() >= lo and x.max() <= hi:  # all inside (a NaN: not here)
                continue
            clip = (x < lo) | (x > hi)
        if clip.any():
            any_clip |= clip
            msgs.append(f"{name} sensor reading outside its range [{lo:.6g}, {hi:.6g}] {unit} "
                        f"(clipped) at {int(clip.sum())} tick(s) from t = "
                        f"{_first(t, clip):.4g} s")
    return msgs, {"sensor_clipped_ticks": int(any_clip.sum())}


def health_metrics(t, ref, rec_cols, noise, adc, plant, completed, *, warn=True):
    """The health counts of a run, and a :class:`HealthWarning` per finding.

    Parameters
    ----------
    t : numpy.ndarray
        Shape (N,), tick times [s].
    ref : numpy.ndarray
        Shape (N, 4), the reference (y_d [m], v_d [m/s], ...).
    rec_cols : dict
        The run's true series ``y`` [m], ``p1``, ``p2`` [Pa] (shape (N,)).
    noise : numpy.ndarray
        Shape (N, 5), the sensors' noise [m, Pa, Pa, Pa, Pa].
    adc : numpy.ndarray
        Shape (5, 2), the sensors' ranges.
    plant : BenchParams
        The bench.
    completed : int
        Ticks the run completed.
    warn : bool
        Issue the warnings (default True).

    Returns
    -------
    dict
        The counts of :data:`HEALTH_METRIC_NAMES` [ticks].
    """
    n = int(completed)
    msgs, counts = _reference_findings(t, ref, plant)
    true_values = [None] * 5  # in the order of the noise columns (pP, pT: constant)
    true_values[SN.y], true_values[SN.p1], true_values[SN.p2] = (rec_cols["y"], rec_cols["p1"],
                                                                 rec_cols["p2"])
    true_values[SN.pP], true_values[SN.pT] = plant.pP, plant.pT
    m2, c2 = _sensor_findings(t, true_values, noise, adc, n)
    counts.update(c2)
    if warn:
        for m in msgs + m2:
            warnings.warn(f"simulate: {m}", HealthWarning, stacklevel=3)
    return {k: counts[k] for k in HEALTH_METRIC_NAMES}

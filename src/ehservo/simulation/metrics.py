"""Closed-loop performance measures (SI units; names as used in reports and metrics.json)."""

from __future__ import annotations

import numpy as np

from .health import HEALTH_METRIC_NAMES

__all__ = ["METRIC_NAMES", "METRIC_UNITS", "compute_metrics"]

#: (name, SI unit) of each metric, declared once: METRIC_NAMES and METRIC_UNITS read it (a
#: unit of None: a flag, not a quantity)
_METRICS = (
    ("mean_abs_error_m", "m"),  # mean |y - y_d|
    ("max_abs_error_m", "m"),  # max |y - y_d|
    ("rms_error_m", "m"),  # RMS of y - y_d
    ("static_error_m", "m"),  # mean |y - y_d| while the reference holds after a motion (or None)
    ("u_rms", "-"),  # RMS of the valve input (normalised)
    ("u_total_variation_per_s", "1/s"),  # sum |u[k] - u[k-1]| / duration: the chattering measure
    ("vel_rms_error", "m/s"),  # RMS of v_hat - v
    ("acc_rms_error", "m/s^2"),  # RMS of a_hat - a
    ("diverged", None),  # any non-finite value, |y - y_d| beyond the stroke, or an end stop hit
    ("diverged_at_s", "s"),  # time of the first diverged tick, None if the run did not diverge
    ("max_abs_error_whole_m", "m"),  # max |y - y_d| over every tick up to the first non-finite
    ("estimator_fault", None),  # an estimate beyond the bench's physical bound (simulate)
    ("estimator_fault_at_s", "s"),  # time of the first faulty estimate, None without a fault
) + tuple((n, "-") for n in HEALTH_METRIC_NAMES)  # tick counts (health.py)
METRIC_NAMES = tuple(n for n, _ in _METRICS)
#: metric name -> SI unit (None for the flags ``diverged``, ``estimator_fault``)
METRIC_UNITS = dict(_METRICS)


def _rms(x, max_abs=None):
    """RMS without overflow for huge finite values (scaled by max |x|); None if empty.
    ``max_abs``: max |x| if the caller has it (the same value, not computed again)."""
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return None
    m = float(np.max(np.abs(x))) if max_abs is None else float(max_abs)
    if m == 0.0:
        return 0.0
    q = x / m
    np.square(q, out=q)  # in place: the same values as np.square(x / m)
    return float(m * np.sqrt(np.mean(q)))


def compute_metrics(t, y, y_ref, u, v, a, v_hat, a_hat, *, stroke, t_from=0.0,
                    hold_mask=None, completed=None):
    """Metrics of one run over ``t_from <= t < diverged_at_s``.

    Parameters
    ----------
    t : numpy.ndarray
        Shape (N,), tick times [s].
    y : numpy.ndarray
        Shape (N,), true position [m].
    y_ref : numpy.ndarray
        Shape (N,), desired position [m].
    u : numpy.ndarray
        Shape (N,), input applied [-].
    v : numpy.ndarray
        Shape (N,), true velocity [m/s].
    a : numpy.ndarray
        Shape (N,), true acceleration [m/s^2].
    v_hat : numpy.ndarray
        Shape (N,), velocity estimate [m/s].
    a_hat : numpy.ndarray
        Shape (N,), acceleration estimate [m/s^2].
    stroke : float
        Cylinder stroke [m]: an error beyond it, or the piston reaching an end stop
        (|y| >= stroke / 2, never asked by a reference inside the stroke), counts as
        divergence.
    t_from : float
        Start of the evaluation window [s] (skips the start-up transient).
    hold_mask : numpy.ndarray or None
        Shape (N,) bool, where the reference holds after a motion (static error).
    completed : int or None
        Ticks the simulation completed (fewer than N: diverged at tick ``completed``).

    Returns
    -------
    dict
        The keys of ``METRIC_NAMES`` but the health counts (which ``simulate`` adds,
        :mod:`ehservo.simulation.health`) and the estimator-fault ones (also added by
        ``simulate``, :func:`ehservo.simulation.faults.estimator_fault`).
        ``max_abs_error_whole_m`` is the largest |y - y_d| over every tick up to the first
        non-finite value, whatever the window. A run diverges at the first tick with a non-finite
        value (y, u, v_hat, a_hat), an error beyond the stroke or an end-stop contact
        (``diverged_at_s`` is its time). Every measure is computed only over the ticks of the
        window *before* that tick, so no error metric ever includes a non-finite or
        runaway sample; a measure with no tick left (divergence before ``t_from``) is None,
        as is ``static_error_m`` without a hold phase.
    """
    n = t.size if completed is None else int(completed)
    yy, uu, vh, ah = y[:n], u[:n], v_hat[:n], a_hat[:n]
    e_all = yy - y_ref[:n]
    ae_all = np.abs(e_all)
    whole = None  # max |e| over every tick, when all are finite (_max_abs_error_whole)
    with np.errstate(invalid="ignore", over="ignore"):
        # a run without a bad tick, the usual case, in five reductions: each max compares
        # False with a NaN, each sum is finite only if every term is (an overflow to inf
        # of finite terms only takes the exact test below)
        if n and (ae_all.max() <= stroke and np.abs(yy).max() < 0.5 * stroke
                  and np.isfinite(np.sum(uu) + np.sum(vh) + np.sum(ah))):
            first = n if n < t.size else None
            whole = float(ae_all.max())
        else:
            bad = ~(np.isfinite(yy) & np.isfinite(uu) & np.isfinite(vh) & np.isfinite(ah))
            bad |= ae_all > stroke
            bad |= np.abs(yy) >= 0.5 * stroke
            first = int(np.argmax(bad)) if bad.any() else (n if n < t.size else None)
    diverged = first is not None
    end = first if diverged else n
    w = np.zeros(t.size, dtype=bool)
    w[:end] = t[:end] >= t_from
    idx = np.flatnonzero(w)
    if idx.size and idx[-1] - idx[0] + 1 == idx.size:  # one block (sorted t): views, no copies
        w = slice(int(idx[0]), int(idx[-1]) + 1)
        e, ae = e_all[w], ae_all[w]
    else:
        e, ae = e_all[w[:n]], ae_all[w[:n]]
    uw = u[w]
    static = None
    if hold_mask is not None:
        hm = np.asarray(hold_mask, dtype=bool).copy()
        hm[end:] = False
        if hm.any():
            static = float(np.mean(ae_all[hm[:n]]))
    if uw.size > 1:
        tw = t[w]
        duration = float(tw[-1] - tw[0])
        tv = float(np.sum(np.abs(np.diff(uw))) / duration)
    else:
        tv = None
    max_ae = float(np.max(ae)) if e.size else None
    out = {
        "mean_abs_error_m": float(np.mean(ae)) if e.size else None,
        "max_abs_error_m": max_ae,
        "rms_error_m": _rms(e, max_ae),
        "static_error_m": static,
        "u_rms": _rms(uw),
        "u_total_variation_per_s": tv,
        "vel_rms_error": _rms(v_hat[w] - v[w]),
        "acc_rms_error": _rms(a_hat[w] - a[w]),
        "diverged": bool(diverged),
        "diverged_at_s": float(t[first]) if diverged else None,
        "max_abs_error_whole_m": (whole if whole is not None
                                  else _max_abs_error_whole(e_all, yy)),
    }
    return out


def _max_abs_error_whole(e_all, y):
    """max |y - y_d| over every tick from the first one to the last finite one [m] (no window:
    a blow-up outside the metrics window or the piston at an end stop shows here); None if
    the first tick is already non-finite."""
    finite = np.isfinite(e_all) & np.isfinite(y)
    k = int(np.argmin(finite)) if not finite.all() else e_all.size
    return float(np.max(np.abs(e_all[:k]))) if k else None

"""``ehservo diff`` on long signals: estimates of every sample, the summary on a bounded window.

A signal longer than :data:`SUMMARY_MAX` samples gets every method's estimates for every
sample, but the judges (noise, lag, integrated-velocity residual), their Savitzky-Golay
reference and the plot on its central :data:`SUMMARY_MAX` samples, so their memory and time
stay bounded whatever the length; the output says so. An estimated L and the reference
columns of ``--compare`` are computed from the whole signal, block by block (each block with
half a window more on both sides: the values are the whole signal's).
"""

from __future__ import annotations

import numpy as np

from ..differentiators import Comparison, MethodRun, SkippedMethod, get_method, method_names
from ..differentiators.comparison import MethodUnavailable, run_method

__all__ = ["SUMMARY_MAX", "compare_long"]

#: longest signal judged whole [samples]; a longer one gets its estimates for every sample,
#: but the summary (reference, judges) and the plot on its central SUMMARY_MAX samples, so
#: their memory and time stay bounded (2**20 samples: 17.5 min at 1 kHz)
SUMMARY_MAX = 1 << 20
#: samples of the reference computed per block (with ref_window // 2 more on each side)
_REF_BLOCK = 1 << 20


def _reference_blocks(x, dt, ref_window, columns):
    """:func:`savgol_reference` of a long ``x`` block by block (each block with half a window
    more on both sides, so every value is the whole signal's): yields (slice, block)."""
    from ..differentiators.judges import savgol_reference

    n, h = x.size, ref_window // 2
    for i in range(0, n, _REF_BLOCK):
        lo, hi = max(0, i - h), min(n, i + _REF_BLOCK + h)
        if hi - lo < ref_window:  # a last sliver: take more on the left
            lo = max(0, hi - ref_window)
        block = savgol_reference(x[lo:hi], dt, ref_window)[:, columns]
        j = min(n, i + _REF_BLOCK)
        yield slice(i, j), block[i - lo:j - lo]


def compare_long(sig, order, method, lipschitz, opts, compare, ref_window, unit):
    """``compare_methods`` for a signal longer than :data:`SUMMARY_MAX`: every method on every
    sample (an estimated L from the whole signal's reference, computed block by block), the
    judges on the central :data:`SUMMARY_MAX` samples. Returns (Comparison of the window,
    the full runs, the full reference columns 0..2 or None, a note for the output).

    Raises
    ------
    MethodUnavailable
        When the one method asked for cannot run (without ``compare``).
    ValueError
        When no method could run, or L cannot be estimated.
    """
    from ..differentiators.judges import estimate_L, judge, savgol_reference

    x, dt, n = sig.x, sig.dt, sig.x.size
    lo = (n - SUMMARY_MAX) // 2
    win = slice(lo, lo + SUMMARY_MAX)
    ref_win = savgol_reference(x[win], dt, ref_window)
    max_lag = max(1, min(SUMMARY_MAX // 4, 500))
    l_cache = {}

    def l_estimate(o: int) -> float:
        if o not in l_cache:
            if o + 1 >= ref_win.shape[1]:
                return estimate_L(ref_win, o)  # its message: give L
            peak = max(float(np.max(np.abs(b))) for _, b in
                       _reference_blocks(x, dt, ref_window, [o + 1]))
            l_cache[o] = estimate_L(np.array([[0.0] * (o + 1) + [peak]]), o)
        return l_cache[o]

    names = method_names() if compare else [get_method(method).name]
    full, judged, skipped = [], [], []
    for name in names:
        try:
            r = run_method(name, x, dt, order, L=lipschitz, L_estimate=l_estimate, opts=opts,
                           allow_lower_order=compare)
        except MethodUnavailable as exc:
            if not compare:
                raise
            skipped.append(SkippedMethod(name, str(exc)))
            continue
        full.append(r)
        judged.append(MethodRun(r.name, r.order, r.options, r.z[win], r.note,
                                judge(r.z[win], x[win], dt, ref_win, ref_window, max_lag)))
    if not full:
        raise ValueError("no method could run: " + "; ".join(s.reason for s in skipped))
    ref = None
    if compare:
        ref = np.empty((n, 3))
        for sl, b in _reference_blocks(x, dt, ref_window, [0, 1, 2]):
            ref[sl] = b
    t = sig.t[win]
    result = Comparison(x=x[win], dt=dt, runs=tuple(judged), skipped=tuple(skipped),
                        reference=ref_win, ref_window=ref_window, max_lag=max_lag, unit=unit,
                        t=t)
    note = (f"summary and plot: the central {SUMMARY_MAX} of the {n} "
            f"samples (rows {lo + 1}-{lo + SUMMARY_MAX}, t = {t[0]:.6g}-{t[-1]:.6g} s; the "
            f"integrated-velocity residual starts at its first sample); the estimates in the "
            f"output are of every sample")
    return result, tuple(full), ref, note

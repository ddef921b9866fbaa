"""``auto`` in the loop: its bank restricted to the filters the law tolerates.

Put alone inside the sampled loop linearised at rest (:func:`ehservo.analysis.error_sensitivity`
with ``differentiator=``), most filters of the ``auto`` bank make eq. (16) with its default
gains (50, 700, 700) unstable: every filter from 0.8 to 40 Hz (largest pole modulus up to
1.027 per tick); only the fastest order-4 filter (47 Hz, 0.996) and the slowest (< 0.7 Hz,
0.9996, too slow to follow a motion) keep it stable. In the loop the bank's likelihood then
feeds itself: a filter that destabilises the loop makes the motion it explains best (on the
sine, seed 0, the fastest order-5 filter won and the loop oscillated at 24 mm, on seeds 1-8
the fastest order-4 filter won: 35-40 um). The desired-compensation and linear laws are
stable with every filter. So :func:`ehservo.simulate`, given ``"auto"`` by name, keeps only
the filters with which the loop linearised at the reference's lowest, middle and highest
positions is stable (:func:`ehservo.analysis.loop_safe_members`); an ``AutoKalman`` object
is used as given.
"""

from __future__ import annotations

import numpy as np

__all__ = ["loop_safe_auto"]


#: (law, plant, dt, bank options, positions) -> (members, radii): a sweep of many runs of
#: one law pays the analysis (~0.2 s) once
_CACHE: dict = {}


def _law_key(law):
    """A hashable description of the law from every attribute, or None (then no cache)
    when one is not a plain number, string, tuple or parameter set."""
    from ..plant import BenchParams

    items = []
    for k, v in sorted(vars(law).items()):
        if isinstance(v, bool | int | float | str | BenchParams | type(None)):
            items.append((k, v))
        elif isinstance(v, tuple) and all(isinstance(e, bool | int | float | str) for e in v):
            items.append((k, v))
        else:
            return None
    return (type(law).__module__, type(law).__qualname__, tuple(items))


def loop_safe_auto(diff, law, plant, y_ref):
    """The bank of ``diff`` restricted to the filters the linearised loop tolerates.

    Parameters
    ----------
    diff : AutoKalman
        The bank built from the name ``"auto"`` and its options.
    law : object
        The loop's control law (its model inside).
    plant : BenchParams
        The simulated bench.
    y_ref : numpy.ndarray
        The reference positions [m]; the loop is linearised at their min, middle and max.

    Returns
    -------
    tuple
        (AutoKalman, note): the restricted bank (``diff`` itself when every filter is
        safe, or when none is: then the note says so) and a sentence for the run's config.
    """
    from ..analysis import loop_safe_members
    from ..differentiators import AutoKalman

    lo, hi = float(np.min(y_ref)), float(np.max(y_ref))
    y0s = sorted({lo, 0.5 * (lo + hi), hi})
    key = _law_key(law)
    if key is not None:
        key = (key, plant, diff.dt, diff.params, tuple(y0s))
    if key is not None and key in _CACHE:
        members, radii = _CACHE[key]
    else:
        members, radii = loop_safe_members(law, diff, y0s, params=plant)
        if key is not None:
            if len(_CACHE) >= 256:
                _CACHE.pop(next(iter(_CACHE)))
            _CACHE[key] = (members, radii)
    full = diff.bank_size
    if len(members) == full:
        return diff, f"all {full} filters keep the linearised loop stable"
    if not members:
        return diff, (f"no filter of the bank keeps the linearised loop stable (smallest "
                      f"largest pole modulus {radii.min():.4f}); the whole bank is used")
    kept = AutoKalman(diff.dt, diff.params, members=members)
    where = ", ".join(f"{y:.3g}" for y in y0s)
    return kept, (f"{len(members)} of {full} filters keep the linearised loop stable "
                  f"(every pole inside the unit circle at y = {where} m): {members}")

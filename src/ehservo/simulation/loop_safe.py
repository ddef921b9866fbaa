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
    members, radii = loop_safe_members(law, diff, y0s, params=plant)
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

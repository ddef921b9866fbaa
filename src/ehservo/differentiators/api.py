"""One call signature for every differentiation method (the PyNumDiff idea)."""

from __future__ import annotations

import difflib

import numpy as np

from . import central

__all__ = ["METHODS", "differentiate", "make_differentiator"]


def _central(dt, order, **opts):
    return central.CentralDifference(dt, order=order, **opts)


#: method name -> factory(dt, order, **opts) returning a Differentiator
METHODS = {
    "central": _central,
}


def make_differentiator(method: str, dt: float, order: int = 2, **opts):
    """Build the differentiator called ``method`` (see :data:`METHODS`).

    Parameters
    ----------
    method : str
        One of ``METHODS`` (e.g. ``"ard"``, ``"levant"``, ``"super_twisting"``, ``"central"``).
    dt : float
        Sampling period [s].
    order : int
        Highest derivative wanted; the result has ``order + 1`` columns.
    **opts
        Method options (e.g. ``L`` for Levant and super-twisting, in units of x per s^(n+1)).
    """
    key = str(method).lower().replace("-", "_")
    if key not in METHODS:
        close = difflib.get_close_matches(key, list(METHODS), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ValueError(
            f"unknown differentiation method {method!r}{hint} (choose from {sorted(METHODS)})"
        )
    return METHODS[key](dt, order, **opts)


def differentiate(x, dt: float, method: str = "ard", order: int = 2, **opts) -> np.ndarray:
    """Estimate f and its first ``order`` derivatives from samples ``x``, causally.

    Parameters
    ----------
    x : array_like, shape (N,) or (N, C)
        Samples of f (unit U) at the constant period ``dt``.
    dt : float
        Sampling period [s].
    method : str
        ``"ard"`` (default: the paper's adaptive differentiator, needs no signal knowledge),
        ``"levant"`` (needs ``L``), ``"super_twisting"`` (order 1, needs ``L``), ``"central"``
        (eq. (23)).
    order : int
        Highest derivative estimated.
    **opts
        Passed to the method's class.

    Returns
    -------
    numpy.ndarray, shape (N, order + 1) or (N, C, order + 1)
        Column j estimates f^(j) in U/s^j.
    """
    return make_differentiator(method, dt, order, **opts).run(x)

"""One call signature for every differentiation method (the PyNumDiff idea), read from the
registry (:mod:`ehservo.differentiators.registry`), and the one builder from a method's name
(or an object) to a differentiator, :func:`build_differentiator`, that every consumer calls
(differentiate, compare, simulate, the C and FMU export, the CLI)."""

from __future__ import annotations

import numpy as np

from ..checks import check_dt
from ..registry import OptionError
from ._base import Differentiator
from .registry import METHODS, MethodInfo

__all__ = ["build_differentiator", "differentiate", "make_differentiator", "method_of"]


def method_of(d) -> MethodInfo | None:
    """The registry entry of a differentiator object (its exact class first, then a base
    class, in registry order), or None for a class that is not registered.

    Parameters
    ----------
    d : Differentiator
        The object.

    Returns
    -------
    MethodInfo or None
        The entry.
    """
    return METHODS.find(d)


def build_differentiator(spec, *, dt=None, order=2, **options) -> Differentiator:
    """The differentiator ``spec``: a method's name resolved once and built, or an object
    checked and returned.

    Parameters
    ----------
    spec : str or Differentiator
        A registered name or alias (:func:`~ehservo.differentiators.method_names`; case and
        ``-``/``_`` do not matter), or an already-built
        :class:`~ehservo.differentiators.Differentiator` (used as it is).
    dt : float, optional
        Sampling period [s]; required for a name; for an object, if given, it must be the
        object's ``dt``.
    order : int or None
        Highest derivative wanted (default 2); None: the method's own (``max_order``, else
        2). For an object, if given, the object must estimate at least this order.
    **options
        The method's keyword options (:attr:`MethodInfo.options`, e.g. ``L``, a bound on
        ``|f^(order+1)|`` [U/s^(order+1)], for Levant); none with an object.

    Returns
    -------
    Differentiator
        A fresh instance (for a name) or ``spec`` itself.

    Raises
    ------
    TypeError
        If ``spec`` is neither a str nor a Differentiator, or ``dt`` is missing for a name.
    ValueError
        For an unknown method (with the closest name and the choices), an order the method
        cannot estimate, a bad option value, options given with an object, or an object
        whose ``dt`` or order does not fit; :class:`ehservo.registry.OptionError` (a
        ValueError) for a missing or unknown option.
    """
    if isinstance(spec, Differentiator):
        if options:
            raise ValueError(f"give the options either in the {type(spec).__name__} object or "
                             f"as options, not both (got {', '.join(sorted(options))})")
        if dt is not None and spec.dt != check_dt(dt):
            raise ValueError(f"differentiator dt = {spec.dt} s differs from dt = {dt} s")
        if order is not None and spec.order < order:
            raise ValueError(f"{spec!r} estimates derivatives up to order {spec.order}; "
                             f"order {order} is needed")
        return spec
    if not isinstance(spec, str):
        raise TypeError("a differentiator must be a registered method name or a "
                        f"Differentiator, got {type(spec).__name__} {spec!r}")
    info = METHODS.get(spec)
    if dt is None:
        raise TypeError(f"dt (the sampling period, s) is needed to build method {info.name!r}")
    if order is None:
        order = info.max_order or 2
    try:
        return info.build(dt, order, **options)
    except TypeError as exc:  # a required option missing, or an unknown one
        raise OptionError(f"method {info.name!r}: {exc} (options: "
                         f"{', '.join(info.options) or 'none'})") from None


def make_differentiator(method: str, dt: float, order: int = 2, **options):
    """Build the differentiator called ``method`` (:func:`build_differentiator` with a name).

    Parameters
    ----------
    method : str
        A registered name or alias (:func:`~ehservo.differentiators.method_names`, e.g.
        ``"ard"``, ``"levant"``, ``"super_twisting"``, ``"central"``); case and ``-``/``_``
        do not matter.
    dt : float
        Sampling period [s].
    order : int
        Highest derivative wanted; the result has at least ``order + 1`` columns.
    **options
        Method options, e.g. ``L`` for Levant and super-twisting, a bound on
        ``|f^(order+1)|`` [U/s^(order+1)].

    Returns
    -------
    Differentiator
        A fresh instance.

    Raises
    ------
    ValueError
        For an unknown method (with the closest name and the choices), an order the method
        cannot estimate, or a missing, unknown or bad option.
    """
    return build_differentiator(method, dt=dt, order=order, **options)


def differentiate(x, dt: float, method="ard", order: int = 2, **options) -> np.ndarray:
    """Estimate f and its first ``order`` derivatives from samples ``x``, causally.

    Parameters
    ----------
    x : array_like, shape (N,) or (N, C)
        Samples of f (unit U) at the constant period ``dt``.
    dt : float
        Sampling period [s].
    method : str or Differentiator
        A registered method (:func:`~ehservo.differentiators.method_names`): ``"ard"``
        (default: the paper's adaptive differentiator, needs no signal knowledge),
        ``"levant"`` (needs ``L``), ``"super_twisting"`` (order 1, needs ``L``),
        ``"central"`` (eq. (23)), ``"kalman"`` (needs ``q`` [U^2/s^(2n-1)] and ``r`` [U^2];
        ``model_order`` = n states, default 4), ``"auto"`` (order <= 2: a self-tuning bank of
        Kalman filters, needs nothing); or a differentiator object with this ``dt`` (run
        from a fresh state).
    order : int
        Highest derivative estimated.
    **options
        Passed to the method's class (none with an object).

    Returns
    -------
    numpy.ndarray, shape (N, order + 1) or (N, C, order + 1)
        Column j estimates f^(j) in U/s^j.
    """
    z = build_differentiator(method, dt=dt, order=order, **options).run(x)
    return z[..., : order + 1]

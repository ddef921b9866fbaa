"""One registered method (or a differentiator object) run on one signal: the builder that
supplies ``L`` and lower orders (:func:`build_for_signal`), :func:`run_method`, and what
:func:`ehservo.differentiators.compare` makes of its ``methods`` and ``options``."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ._base import Differentiator
from .api import build_differentiator, method_of
from .registry import get_method

__all__ = ["MethodRun", "MethodUnavailable", "build_for_signal", "run_method"]


class MethodUnavailable(ValueError):
    """A method cannot run on this signal with the options at hand (the message says why)."""


@dataclass(frozen=True)
class MethodRun:
    """One method's estimates of a signal.

    Attributes
    ----------
    name : str
        The method's registry name.
    order : int
        Highest derivative estimated (may be below the order asked for, see ``note``).
    options : dict
        The options the method was built with (including an estimated ``L``).
    z : numpy.ndarray, shape (N, order + 1)
        Column j is the estimate of f^(j) [U/s^j].
    note : str
        How it was built: ``"L=... (estimated)"``, ``"order 1 only"``, ``"L not used"``.
    metrics : dict or None
        The judges of :func:`ehservo.differentiators.judges.judge` against the reference
        (None without a reference).
    """

    name: str
    order: int
    options: dict
    z: np.ndarray
    note: str = ""
    metrics: dict | None = None

    def __post_init__(self):
        z = np.asarray(self.z)
        if z.ndim != 2 or z.shape[1] < 1:
            raise ValueError(f"MethodRun.z must have shape (N, order + 1), got {z.shape}")


def build_for_signal(
    method: str,
    dt: float,
    order: int,
    *,
    L: float | None = None,
    L_estimate: Callable[[int], float] | None = None,
    opts: dict | None = None,
    allow_lower_order: bool = False,
):
    """Construct a registered method for one signal (through
    :func:`~ehservo.differentiators.build_differentiator`), supplying ``L`` when it needs one.

    The options tried, in turn: with a user ``L``: ``{**opts, L}`` then ``opts`` (for methods
    without L); without: for methods that need L (``MethodInfo.needs_L``) the estimated
    ``L`` first, otherwise ``opts`` first, then the estimate. With ``allow_lower_order``
    lower orders are tried too (e.g. super-twisting is order 1 only).

    Parameters
    ----------
    method : str
        Registered name or alias.
    dt : float
        Sampling period [s].
    order : int
        Highest derivative wanted.
    L : float, optional
        A bound on |f^(order+1)| [U/s^(order+1)] given by the user.
    L_estimate : callable, optional
        ``L_estimate(order) -> L`` when ``L`` is not given (raises ValueError if it cannot).
    opts : dict, optional
        Other options of the method.
    allow_lower_order : bool
        Try lower orders when ``order`` is not possible.

    Returns
    -------
    tuple
        The Differentiator, the order used (int), the options used (dict) and the origin of
        L (``"given"``, ``"estimated"`` or ``""``).

    Raises
    ------
    MethodUnavailable
        When no combination works; the message collects the reasons.
    """
    opts = dict(opts or {})
    try:
        info = get_method(method)
    except (TypeError, ValueError) as exc:
        raise MethodUnavailable(str(exc)) from None
    orders = [order] + (list(range(order - 1, 0, -1)) if allow_lower_order else [])
    reasons: list[str] = []
    takes_L = info.needs_L or "L" in info.options  # never an L the class has no use for
    for o in orders:
        if not takes_L:
            plan = [("", None)]
        elif L is not None:
            plan = [("given", L), ("", None)]
        elif info.needs_L:
            plan = [("estimated", None), ("", None)]
        else:
            plan = [("", None), ("estimated", None)]
        for origin, value in plan:
            kw = dict(opts)
            if origin == "estimated":
                if L_estimate is None:
                    continue
                try:
                    value = L_estimate(o)
                except ValueError as exc:
                    reasons.append(str(exc))
                    continue
            if origin:
                kw["L"] = value
            try:
                return build_differentiator(info.name, dt=dt, order=o, **kw), o, kw, origin
            except (TypeError, ValueError) as exc:
                reasons.append(str(exc))
    uniq = list(dict.fromkeys(reasons))
    raise MethodUnavailable(f"method {info.name!r} cannot run: " + "; ".join(uniq))


def run_method(method: str, x: np.ndarray, dt: float, order: int, **kwargs) -> MethodRun:
    """Build a method (see :func:`build_for_signal`) and run it on ``x``.

    Parameters
    ----------
    method : str
        Registered name or alias.
    x : numpy.ndarray, shape (N,)
        The signal [U].
    dt : float
        Sampling period [s].
    order : int
        Highest derivative wanted.
    **kwargs
        The keyword arguments of :func:`build_for_signal` (``L``, ``L_estimate``,
        ``opts``, ``allow_lower_order``).

    Returns
    -------
    MethodRun
        The estimates (without metrics).

    Raises
    ------
    MethodUnavailable
        If it cannot be built, ``x`` is shorter than the method's ``min_samples``, or its
        estimates diverge (overflow) on this signal.
    """
    d, o, kw, origin = build_for_signal(method, dt, order, **kwargs)
    name = get_method(method).name
    need = int(getattr(d, "min_samples", 1))
    if x.shape[0] < need:
        raise MethodUnavailable(
            f"method {name!r} needs at least {need} samples; the signal has {x.shape[0]}"
        )
    note = []
    if "L" in kw:
        note.append(f"L={kw['L']:.3g} ({origin})")
    if o != order:
        note.append(f"order {o} only")
    if kwargs.get("L") is not None and "L" not in kw:
        note.append("L not used")
    try:
        z = d.run(x)
    except ArithmeticError as exc:  # DivergedError: the estimates overflowed
        raise MethodUnavailable(f"method {name!r} diverged: {exc}") from None
    return MethodRun(name, o, kw, z, ", ".join(note))


def _run_object(d: Differentiator, label: str, x: np.ndarray, order: int) -> MethodRun:
    """Run a differentiator given as an object, as it is (its own dt, order and options),
    keeping at most ``order`` derivatives."""
    need = int(getattr(d, "min_samples", 1))
    if x.shape[0] < need:
        raise MethodUnavailable(
            f"method {label!r} needs at least {need} samples; the signal has {x.shape[0]}")
    try:
        z = d.run(x)
    except ArithmeticError as exc:  # DivergedError: the estimates overflowed
        raise MethodUnavailable(f"method {label!r} diverged: {exc}") from None
    o = min(z.shape[1] - 1, order)
    note = ["given as an object"] + ([f"order {o} only"] if o != order else [])
    return MethodRun(label, o, {}, z[:, :o + 1], ", ".join(note))


def _labelled(methods, dt: float) -> list[tuple]:
    """``(label, name or object)`` of each method: a name resolved in the registry, an
    object checked (registered class, the signal's ``dt``); the label is the registry name,
    ``-2``, ``-3``, ... added to a repeated one."""
    out, seen = [], {}
    for i, m in enumerate(methods):
        if isinstance(m, Differentiator):
            info = method_of(m)
            if info is None:
                raise ValueError(f"methods[{i}]: {type(m).__name__} is not a registered "
                                 "differentiator class")
            if m.dt != dt:
                raise ValueError(f"methods[{i}]: the {info.name} object has dt = {m.dt:g} s, "
                                 f"the signal's dt is {dt:g} s")
            base, spec = info.name, m
        else:
            base = spec = get_method(m).name
        seen[base] = seen.get(base, 0) + 1
        out.append((base if seen[base] == 1 else f"{base}-{seen[base]}", spec))
    return out


def _route_options(names: list[str], options: dict | None) -> dict[str, dict]:
    """Per method, the options of ``options`` its class takes (``registry`` ``options``).

    Raises
    ------
    TypeError
        if ``options`` is not a dict.
    ValueError
        for an option that none of the methods takes (naming it and the methods).
    """
    if options is None:
        options = {}
    if not isinstance(options, dict):
        raise TypeError(f"options must be a dict, got {type(options).__name__} {options!r}")
    infos = {name: get_method(name) for name in names}
    unused = [k for k in options if not any(k in i.options for i in infos.values())]
    if unused:
        raise ValueError(f"option(s) {', '.join(map(repr, unused))} taken by none of the "
                         f"methods {', '.join(names)}")
    return {name: {k: v for k, v in options.items() if k in i.options}
            for name, i in infos.items()}

"""Argument checks shared by the packages: each names the argument and says what was wrong.

Numbers that must be integers (sub-steps, seeds, sample counts) are refused when given as a
float or a bool (``TypeError``), never truncated; reals must be finite. A wrong value raises
``ValueError``, a wrong type ``TypeError``.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from .fields import bounds_text, settings_fields

__all__ = ["DT_RANGE", "MAX_DURATION_S", "MAX_RK4_STEPS", "MAX_SUBSTEPS", "check_dt",
           "check_fields", "check_finite", "check_integer", "check_positive",
           "check_state_vector", "normalise_name"]


#: sampling periods [s] accepted everywhere (library and CLI, from this one definition):
#: diff's reference divides by dt^3, which must stay a normal float, a period below 1 ps
#: makes the differentiators' gains overflow (the ARD at dt = 1e-300 gives NaN), and a
#: period beyond 1e9 s (30 years) is a mistake
DT_RANGE = (1e-12, 1e9)
#: longest simulated run [s] (``simulate(duration=)``, ``ehservo run --duration``): an hour
#: at 1 kHz is 3.6e6 ticks, some 600 MB of recorded columns
MAX_DURATION_S = 3600.0
#: most plant RK4 sub-steps per control tick (``n_sub``): the integrator raises the count by
#: itself where the plant is stiff, so more than 1000 (a 1 us step at 1 kHz) only burns time
MAX_SUBSTEPS = 1000
#: most plant RK4 sub-steps in one ``simulate`` call (ticks x ``n_sub``): 1e8 take about a
#: minute (measured 0.48 us per sub-step), the longest a compiled loop may keep running after
#: Ctrl-C has interrupted the call; the longest default run (3600 s at 1 kHz, n_sub = 4)
#: needs 1.4e7
MAX_RK4_STEPS = 100_000_000


def _real(name: str, value) -> float:
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__} {value!r}")
    return float(value)


def check_dt(dt, name: str = "dt") -> float:
    """Return a sampling period as float after checking it is finite and > 0.

    Parameters
    ----------
    dt : float
        The period [s].
    name : str
        Argument name used in the messages.

    Returns
    -------
    float
        ``dt`` [s].

    Raises
    ------
    ValueError
        If ``dt`` is not a number, not finite, <= 0 or outside :data:`DT_RANGE` (a bool or
        a string is refused too).
    """
    if isinstance(dt, str | bytes):
        raise ValueError(f"{name} must be a number of seconds, got {dt!r}")
    if isinstance(dt, bool | np.bool_):
        raise ValueError(f"{name} must be a number of seconds, got {dt!r}")
    try:
        dt = float(dt)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number of seconds, got {dt!r}") from None
    if not math.isfinite(dt) or dt <= 0.0:
        raise ValueError(f"{name} must be a finite sampling period > 0 s, got {dt!r}")
    if not DT_RANGE[0] <= dt <= DT_RANGE[1]:
        raise ValueError(f"{name} = {dt!r} s is outside {DT_RANGE[0]:g} .. {DT_RANGE[1]:g} s, "
                         "the sampling periods ehservo accepts")
    return dt


def check_positive(name: str, value, *, allow_zero: bool = False) -> float:
    """Return ``value`` as float after checking it is finite and > 0 (or >= 0).

    Parameters
    ----------
    name : str
        Argument name used in the messages.
    value : float
        The value.
    allow_zero : bool
        Accept 0.

    Returns
    -------
    float
        The value.

    Raises
    ------
    ValueError
        If it is not a number (a bool or a string is refused too), not finite, or out of
        range.
    """
    if isinstance(value, bool | np.bool_ | str | bytes):
        raise ValueError(f"{name} must be a number, got {value!r}")
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    ok = math.isfinite(value) and (value >= 0.0 if allow_zero else value > 0.0)
    if not ok:
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be finite and {bound}, got {value!r}")
    return value


def check_finite(name: str, value, *, minimum: float | None = None) -> float:
    """Return a real ``value`` as float after checking it is finite (and >= ``minimum``).

    Parameters
    ----------
    name : str
        Argument name used in the messages.
    value : float
        The value.
    minimum : float, optional
        Smallest value allowed.

    Returns
    -------
    float
        The value.

    Raises
    ------
    TypeError
        If it is not a real number (bools are refused).
    ValueError
        If it is NaN, infinite, or below ``minimum``.
    """
    v = _real(name, value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if minimum is not None and v < minimum:
        raise ValueError(f"{name} must be >= {minimum:g}, got {value!r}")
    return v


def check_integer(name: str, value, *, minimum: int | None = None,
                  maximum: int | None = None) -> int:
    """Return ``value`` as int after checking it is an integer (not a float, not a bool).

    Parameters
    ----------
    name : str
        Argument name used in the messages.
    value : int
        The value.
    minimum : int, optional
        Smallest value allowed.
    maximum : int, optional
        Largest value allowed.

    Returns
    -------
    int
        The value.

    Raises
    ------
    TypeError
        If it is not an integer type (``2.0``, ``2.7``, ``True`` and ``"2"`` are refused).
    ValueError
        If it is below ``minimum`` or above ``maximum``.
    """
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {type(value).__name__} {value!r}")
    v = int(value)
    if minimum is not None and v < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {v}")
    if maximum is not None and v > maximum:
        raise ValueError(f"{name} must be an integer <= {maximum}, got {v}")
    return v


def check_state_vector(name: str, value, size: int) -> np.ndarray:
    """Return a finite float64 vector of shape (size,) (a copy).

    Parameters
    ----------
    name : str
        Argument name used in the messages.
    value : array_like, shape (size,)
        The vector.
    size : int
        Required length.

    Returns
    -------
    numpy.ndarray, shape (size,)
        A float64 copy.

    Raises
    ------
    ValueError
        On a wrong shape, a non-numeric entry, or a NaN/inf entry (the first bad index is
        named).
    """
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {size} numbers, got {value!r}") from None
    if arr.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got {arr.shape}")
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        raise ValueError(f"{name} must be finite; entry {int(bad[0])} is {arr[bad[0]]!r}")
    return arr


def _choices_text(choices) -> str:
    items = [repr(c) for c in choices]
    return " or ".join(items) if len(items) <= 2 else "one of " + ", ".join(items)


def check_fields(obj, *, prefix: str | None = None, names=None) -> None:
    """Check every field of a settings dataclass against what it declares.

    Reads the metadata of :func:`ehservo.fields.quantity` (choices, whole number, bounds,
    None allowed); fields declared without it are not checked. Called from the dataclasses'
    ``__post_init__``; cross-field checks (``p_min < pT``) stay with the class.

    Parameters
    ----------
    obj : dataclass instance
        The settings.
    prefix : str, optional
        Put before each field name in the messages (default ``"ClassName."``).
    names : iterable of str, optional
        Check only these fields (default: all declared ones).

    Raises
    ------
    ValueError
        Naming the field (``"BenchParams.beta must be > 0, got -1.0"``): a value outside
        the choices, a numeric field given something else than a real number (bools and
        strings are refused), a NaN or infinite value, a fraction where a whole number is
        needed, a value out of bounds.
    """
    pre = f"{type(obj).__name__}." if prefix is None else prefix
    for info in settings_fields(obj):
        if names is not None and info.name not in names:
            continue
        v = getattr(obj, info.name)
        if v is None and info.optional:
            continue
        if info.choices is not None:
            if isinstance(v, bool | np.bool_) or v not in info.choices:
                raise ValueError(f"{pre}{info.name} must be {_choices_text(info.choices)}, "
                                 f"got {v!r}")
            continue
        if info.unit is None and info.bounds is None and not info.integer:
            continue  # not a number (a model): the class checks it
        if isinstance(v, tuple | list | np.ndarray):  # a fixed set of numbers: each entry
            for k, x in enumerate(v):
                _check_number(pre, f"{info.name}[{k}]", x, info)
        else:
            _check_number(pre, info.name, v, info)


def _check_number(pre: str, name: str, v, info) -> None:
    if type(v) is not float and (isinstance(v, bool | np.bool_)
                                 or not isinstance(v, numbers.Real)):
        raise ValueError(f"{pre}{name} must be a real number, got {v!r}")
    if not math.isfinite(v):
        raise ValueError(f"{pre}{name} must be finite, got {v!r}")
    if info.integer and int(v) != v:
        rng = bounds_text(info)
        raise ValueError(f"{pre}{name} must be an integer{' ' + rng if rng else ''}, "
                         f"got {v!r}")
    if info.bounds is not None:
        lo, hi = info.bounds
        s = info.strict
        bad = ((lo is not None and (v <= lo if s in ("low", "both") else v < lo))
               or (hi is not None and (v >= hi if s in ("high", "both") else v > hi)))
        if bad:
            kind = "an integer " if info.integer else ""
            raise ValueError(f"{pre}{name} must be {kind}{bounds_text(info)}, got {v!r}")


def normalise_name(name, *, what: str = "method") -> str:
    """Canonical spelling of a registered name: lower case, ``-`` -> ``_``, stripped.

    The one normaliser of the registries (:class:`ehservo.registry.Registry`).

    Parameters
    ----------
    name : str
        The name as typed by a user (e.g. ``"Super-Twisting"``).
    what : str
        What is named, for the error message (``"method"``, ``"controller"``).

    Returns
    -------
    str
        The normalised key (e.g. ``"super_twisting"``).

    Raises
    ------
    TypeError
        If ``name`` is not a str.

    Examples
    --------
    >>> normalise_name(" Super-Twisting ")
    'super_twisting'
    """
    if not isinstance(name, str):
        raise TypeError(f"a {what} name must be a str, got {type(name).__name__} {name!r}")
    return name.strip().lower().replace("-", "_")

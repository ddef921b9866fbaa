"""Compare differentiation methods on one signal without ground truth:
:func:`compare` runs every registered method (or a chosen list) and judges each against a
zero-phase Savitzky-Golay reference (:mod:`ehservo.differentiators.judges`).

Example
-------
>>> import numpy as np
>>> from ehservo.differentiators import compare
>>> t = np.arange(2000) * 1e-3
>>> c = compare(np.sin(2 * np.pi * t), 1e-3, ["central"])
>>> round(c["central"].metrics["v_lag"], 1)   # eq. (23) lags one sample per stage
1.0
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..checks import check_dt, check_integer
from ._base import check_signal
from .api import build_differentiator
from .judges import (
    DEFAULT_REF_WINDOW,
    estimate_L,
    judge,
    reference_description,
    savgol_reference,
)
from .registry import get_method, method_names

__all__ = [
    "Comparison",
    "MethodRun",
    "MethodUnavailable",
    "SkippedMethod",
    "build_for_signal",
    "compare",
    "run_method",
]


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


@dataclass(frozen=True)
class SkippedMethod:
    """A method that could not run on the signal.

    Attributes
    ----------
    name : str
        The method's registry name.
    reason : str
        Why (cannot be built with these options, too few samples, diverged, ...).
    """

    name: str
    reason: str


#: columns of :meth:`Comparison.to_pandas` -> (metric key, unit template; U = signal unit)
_COLUMNS = (
    ("v noise RMS", "v_noise", "{u}/s"),
    ("v lag", "v_lag", "samples"),
    ("v match", "v_match", "-"),
    ("a noise RMS", "a_noise", "{u}/s^2"),
    ("a lag", "a_lag", "samples"),
    ("a match", "a_match", "-"),
    ("integrated-v residual RMS", "residual", "{u}"),
)


@dataclass(frozen=True)
class Comparison:
    """The result of :func:`compare`.

    Attributes
    ----------
    x : numpy.ndarray, shape (N,)
        The signal [U].
    dt : float
        Sampling period [s].
    runs : tuple of MethodRun
        The methods that ran, in registry order.
    skipped : tuple of SkippedMethod
        The methods that could not run, each with its reason.
    reference : numpy.ndarray, shape (N, 4), or None
        Savitzky-Golay f, f', f'', f''' [U, U/s, U/s^2, U/s^3]; None if not computed.
    ref_window : int
        Reference window [samples].
    max_lag : int
        Largest lag searched [samples].
    unit : str or None
        Unit label U of the signal (labels only).
    t : numpy.ndarray, shape (N,), or None
        Sample times [s] for the plot (None: ``k dt``).
    config : dict
        The settings of the call (order, L, options, ref_window, allow_lower_order, methods).
    """

    x: np.ndarray
    dt: float
    runs: tuple = ()
    skipped: tuple = ()
    reference: np.ndarray | None = None
    ref_window: int = DEFAULT_REF_WINDOW
    max_lag: int = 1
    unit: str | None = None
    t: np.ndarray | None = field(default=None, repr=False)
    config: dict = field(default_factory=dict)

    def __getitem__(self, name: str) -> MethodRun:
        for r in self.runs:
            if r.name == name:
                return r
        raise KeyError(f"no run of method {name!r} (ran: {[r.name for r in self.runs]}; "
                       f"skipped: {[s.name for s in self.skipped]})")

    @property
    def reference_description(self) -> str:
        """What the reference is (method, window in samples and seconds)."""
        return reference_description(self.ref_window, self.dt)

    def to_pandas(self):
        """One row per method (skipped ones included, with their reason), units in the column
        names and in ``DataFrame.attrs["units"]``.

        Returns
        -------
        pandas.DataFrame
            Index ``method``; columns ``status`` ("ok" / "skipped"), ``order``, ``note``
            (or the reason of a skip), the noise RMS [U/s, U/s^2], the lags [samples] and
            [s], the match coefficients [-] and the integrated-velocity residual [U].
            ``attrs``: ``units`` (column -> unit), ``dt_s``, ``reference``,
            ``ref_window``, ``max_lag``, ``config`` (the call's settings).
        """
        import pandas as pd

        u = self.unit or "U"
        names = {k: f"{label} [{unit.format(u=u)}]" for label, k, unit in _COLUMNS}
        rows = []
        for r in self.runs:
            m = r.metrics or {}
            row = {"method": r.name, "status": "ok", "order": r.order, "note": r.note}
            for k, col in names.items():
                row[col] = np.nan if m.get(k) is None else m[k]
                if k.endswith("_lag"):
                    row[col.replace("[samples]", "[s]")] = (
                        np.nan if m.get(k) is None else m[k] * self.dt)
            rows.append(row)
        for s in self.skipped:
            rows.append({"method": s.name, "status": "skipped", "order": None,
                         "note": s.reason})
        df = pd.DataFrame(rows).set_index("method")
        units = {c: c[c.rindex("[") + 1:-1] for c in df.columns if c.endswith("]")}
        df.attrs.update({"units": units, "dt_s": self.dt, "reference":
                         self.reference_description, "ref_window": self.ref_window,
                         "max_lag": self.max_lag, "config": dict(self.config)})
        return df

    def plot(self, path=None, *, title: str = "", ax=None):
        """One panel per derivative: the signal, each method's estimates and the reference.

        Parameters
        ----------
        path : str or pathlib.Path, optional
            Image file to write (format from the suffix); None returns the figure unsaved.
        title : str
            Figure title.
        ax : sequence of matplotlib.axes.Axes, optional
            Axes to draw into, one per derivative panel (``order + 1`` of them); None makes a
            new figure.

        Returns
        -------
        matplotlib.figure.Figure
            The figure (of ``ax[0]`` when ``ax`` is given).
        """
        from ._plot import plot_estimates

        t = np.arange(self.x.size) * self.dt if self.t is None else self.t
        return plot_estimates(path, t, self.x, self.runs, ref=self.reference,
                              ref_label="Savitzky-Golay reference", unit=self.unit, title=title,
                              ax=ax)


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


def compare(x, dt, methods: Sequence[str] | None = None, *, order: int = 2,
            L: float | None = None, options: dict | None = None,
            ref_window: int = DEFAULT_REF_WINDOW, allow_lower_order: bool = True,
            unit: str | None = None, t=None) -> Comparison:
    """Run several differentiation methods on one signal and judge them without ground truth.

    Each method is judged against a zero-phase Savitzky-Golay reference (cubic,
    ``ref_window`` samples): the RMS of its high-pass part (noise), its lag behind the
    reference by least-squares cross-correlation (with the correlation at that lag), and the
    RMS of the signal minus its integrated velocity estimate
    (:func:`ehservo.differentiators.judges.judge`). Methods that need ``L`` get the given
    one, or ``L_SAFETY`` times the reference's max ``|f^(order+1)|``.

    Parameters
    ----------
    x : array_like, shape (N,)
        The signal [U], N >= ``ref_window``.
    dt : float
        Sampling period [s].
    methods : sequence of str, optional
        Registered names or aliases; default every registered method.
    order : int
        Highest derivative wanted (a method that cannot reach it runs at a lower order when
        ``allow_lower_order``).
    L : float, optional
        Bound on |f^(order+1)| [U/s^(order+1)] for the methods that need it.
    options : dict, optional
        Options, each passed only to the methods whose class takes it (e.g. ``q`` and ``r``
        to kalman); an option that none of ``methods`` takes is refused.
    ref_window : int
        Odd window of the reference [samples], >= 5.
    allow_lower_order : bool
        Run a method at a lower order rather than skipping it.
    unit : str, optional
        Unit label U of the signal (labels of :meth:`Comparison.to_pandas` and the plot).
    t : array_like, shape (N,), optional
        Sample times [s] for the plot (default ``k dt``): N finite numbers.

    Returns
    -------
    Comparison
        The runs with their metrics, the skipped methods with their reasons, the reference.

    Raises
    ------
    ValueError
        For a bad signal, period or window, an unknown method, or when no method could run.
    """
    x = check_signal(x)
    if x.ndim != 1:
        raise ValueError(f"x must be one signal of shape (N,), got shape {x.shape}")
    dt = check_dt(dt)
    order = check_integer("order", order, minimum=1)
    ref_window = check_integer("ref_window", ref_window, minimum=5)
    if ref_window % 2 == 0:
        raise ValueError(f"ref_window must be odd, got {ref_window}")
    n = x.shape[0]
    if n < ref_window:
        raise ValueError(f"x has {n} samples; the reference needs at least ref_window = "
                         f"{ref_window}")
    if t is not None:
        t = np.asarray(t)
        if t.dtype.kind not in "iuf" or t.shape != (n,) or not np.all(np.isfinite(t)):
            raise ValueError(f"t must be {n} finite sample times [s] (one per sample of x), "
                             f"got {t.dtype} of shape {t.shape}")
    names = method_names() if methods is None else [get_method(m).name for m in methods]
    taken = _route_options(names, options)
    ref = savgol_reference(x, dt, ref_window)
    max_lag = max(1, min(n // 4, 500))
    kw = dict(L=L, L_estimate=lambda o: estimate_L(ref, o),
              allow_lower_order=allow_lower_order)
    runs, skipped = [], []
    for name in names:
        try:
            r = run_method(name, x, dt, order, opts=taken[name], **kw)
        except MethodUnavailable as exc:
            skipped.append(SkippedMethod(name, str(exc)))
            continue
        runs.append(MethodRun(r.name, r.order, r.options, r.z, r.note,
                              judge(r.z, x, dt, ref, ref_window, max_lag)))
    if not runs:
        raise ValueError("no method could run: " + "; ".join(s.reason for s in skipped))
    return Comparison(x=x, dt=dt, runs=tuple(runs), skipped=tuple(skipped), reference=ref,
                      ref_window=ref_window, max_lag=max_lag, unit=unit,
                      t=None if t is None else np.asarray(t, dtype=float),
                      config={"methods": names, "order": order, "L": L,
                              "options": dict(options or {}), "ref_window": ref_window,
                              "allow_lower_order": bool(allow_lower_order)})



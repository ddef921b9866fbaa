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

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..checks import check_dt, check_integer
from ._base import check_signal
from .judges import (
    DEFAULT_REF_WINDOW,
    estimate_L,
    judge,
    reference_description,
    savgol_reference,
)
from .registry import method_names
from .runs import (
    MethodRun,
    MethodUnavailable,
    _labelled,
    _route_options,
    _run_object,
    build_for_signal,
    run_method,
)

__all__ = [
    "Comparison",
    "MethodRun",
    "MethodUnavailable",
    "SkippedMethod",
    "build_for_signal",
    "compare",
    "run_method",
]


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


def compare(x, dt, methods: Sequence | None = None, *, order: int = 2,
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
    methods : sequence of str or Differentiator, optional
        Registered names or aliases, resolved once, or differentiator objects of registered
        classes (run as they are: their own ``dt``, which must be the signal's, order and
        options; ``options``, ``L`` and ``allow_lower_order`` are for the names); default
        every registered method. A run is labelled by its registry name, ``-2``, ``-3``...
        added to a repeated one (``["ard", ARD(dt)]`` gives ``"ard"`` and ``"ard-2"``).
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
    entries = _labelled(method_names() if methods is None else methods, dt)
    names = list(dict.fromkeys(spec for _, spec in entries if isinstance(spec, str)))
    taken = _route_options(names, options)
    ref = savgol_reference(x, dt, ref_window)
    max_lag = max(1, min(n // 4, 500))
    kw = dict(L=L, L_estimate=lambda o: estimate_L(ref, o),
              allow_lower_order=allow_lower_order)
    runs, skipped = [], []
    for label, spec in entries:
        try:
            r = (run_method(spec, x, dt, order, opts=taken[spec], **kw)
                 if isinstance(spec, str) else _run_object(spec, label, x, order))
        except MethodUnavailable as exc:
            skipped.append(SkippedMethod(label, str(exc)))
            continue
        runs.append(MethodRun(label, r.order, r.options, r.z, r.note,
                              judge(r.z, x, dt, ref, ref_window, max_lag)))
    if not runs:
        raise ValueError("no method could run: " + "; ".join(s.reason for s in skipped))
    return Comparison(x=x, dt=dt, runs=tuple(runs), skipped=tuple(skipped), reference=ref,
                      ref_window=ref_window, max_lag=max_lag, unit=unit,
                      t=None if t is None else np.asarray(t, dtype=float),
                      config={"methods": [label for label, _ in entries], "order": order, "L": L,
                              "options": dict(options or {}), "ref_window": ref_window,
                              "allow_lower_order": bool(allow_lower_order)})



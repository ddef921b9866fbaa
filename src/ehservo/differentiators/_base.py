"""Common machinery of every differentiator: validation, state handling, step/run.

Each method is written as two numba kernels on a flat float64 state vector (the filterpy
pattern: a pure function of (state, input, params)):

``step_kernel(state, x_k, params, out)``
    advances ``state`` in place by one sample ``x_k`` and writes the estimates into ``out``;
``run_kernel(x, state, params, out)``
    the same over a whole 1-D array (a loop over ``step_kernel`` compiled into one function).

The thin :class:`Differentiator` class on top validates input, owns the state for
sample-by-sample use (:meth:`step`) and offers a batch :meth:`run` that, like
``scipy.signal.lfilter(b, a, x, zi)``, accepts and returns the state so that a signal processed
in chunks gives exactly the result of one call.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable

import numpy as np

from ..checks import check_dt, check_positive

__all__ = [
    "Differentiator",
    "DifferentiatorState",
    "DivergedError",
    "check_dt",
    "check_positive",
    "check_signal",
]


class DivergedError(ArithmeticError):
    """A differentiator's estimates left the floating-point range (never a silent NaN)."""


def _check_finite_output(out: np.ndarray, name: str) -> None:
    if not np.all(np.isfinite(out)):
        k = int(np.argwhere(~np.isfinite(out))[0][0])
        raise DivergedError(
            f"{name} diverged at sample {k}: its estimates overflowed (an explicit "
            "discretisation with unbounded gains); use other gains or method"
        )


def check_scale_range(x: np.ndarray, name: str, *, what: str, x_max: float,
                      spread_min: float) -> None:
    """Refuse samples outside the range where a method stays exactly scale-equivariant.

    The ARD and method ``"auto"`` square their innovations: beyond ``x_max`` the squares
    overflow, and a variation (max - min, per channel) below ``spread_min`` makes them
    subnormal.

    Parameters
    ----------
    x : numpy.ndarray, shape (N,) or (N, channels)
        The samples (signal unit U).
    name : str
        The argument named in the messages (``"x"``, ``"sample x_k"``).
    what : str
        The method named in the messages (``"the ARD"``).
    x_max : float
        Largest magnitude accepted [U].
    spread_min : float
        Smallest non-zero variation accepted [U].

    Raises
    ------
    ValueError
        Naming ``name``, the bound and the remedy (rescale the signal).
    """
    with np.errstate(invalid="ignore"):
        big = float(np.max(np.abs(x))) if x.size else 0.0
    if big > x_max:
        raise ValueError(
            f"{name}: |sample| up to {big:.3g} exceeds {x_max:g}, the largest magnitude "
            f"{what} handles exactly (it squares its innovations); rescale the signal "
            "(e.g. change its unit) and scale the estimates back")
    if x.shape[0] > 1:
        spread = np.atleast_1d(np.ptp(x, axis=0))
        tiny = spread[(spread > 0.0) & (spread < spread_min)]
        if tiny.size:
            raise ValueError(
                f"{name}: the signal varies by only {float(tiny.max()):.3g} (max - min), "
                f"below {spread_min:g}, the smallest variation {what} handles exactly "
                "(squared innovations would be subnormal floats); rescale the signal "
                "(e.g. change its unit) and scale the estimates back")


def check_signal(x, *, name: str = "x", min_samples: int = 1) -> np.ndarray:
    """Validate a signal of shape (N,) or (N, channels) and return it as float64.

    Raises
    ------
    ValueError
        on an empty or too short signal, a wrong number of dimensions, or a NaN/inf sample
        (the message names the first bad index).
    """
    arr = np.asarray(x)
    if arr.dtype == object or not (
        np.issubdtype(arr.dtype, np.number) or arr.dtype == np.bool_
    ):
        raise ValueError(f"{name} must be numeric, got dtype {arr.dtype}")
    if np.iscomplexobj(arr):
        raise ValueError(f"{name} must be real-valued, got complex dtype {arr.dtype}")
    arr = np.asarray(arr, dtype=np.float64)
    if arr.ndim not in (1, 2):
        raise ValueError(
            f"{name} must have shape (N,) or (N, channels), got shape {arr.shape}"
        )
    if arr.shape[0] == 0 or arr.size == 0:
        raise ValueError(f"{name} is empty: need at least {min_samples} sample(s)")
    if arr.shape[0] < min_samples:
        raise ValueError(
            f"{name} has {arr.shape[0]} samples; this method needs at least {min_samples}"
        )
    if arr.ndim == 2 and arr.shape[1] > max(8, 4 * arr.shape[0]):
        warnings.warn(
            f"{name} has shape {arr.shape}: read as {arr.shape[0]} sample(s) of "
            f"{arr.shape[1]} channels (rows are samples, columns channels); pass x.T if "
            "the rows are the channels",
            UserWarning,
            stacklevel=3,
        )
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = np.argwhere(bad)[0]
        where = f"index {idx[0]}" if arr.ndim == 1 else f"index {idx[0]}, channel {idx[1]}"
        n_bad = int(bad.sum())
        raise ValueError(
            f"{name} has {n_bad} non-finite sample(s) (NaN or inf); first at {where}"
        )
    return arr


class DifferentiatorState(np.ndarray):
    """A differentiator's state (a float64 array) that remembers what made it.

    ``made_by`` is ``(class name, order, layout options, channels)``: a state is accepted
    only by a differentiator of the same class and order, with the same options that change
    the state's layout (e.g. the ARD's ``adaptation``), for the same number of channels
    (None for 1-D input). Plain arrays carry no such record and are refused by
    :meth:`Differentiator.run`. Arithmetic and slicing give plain arrays.
    """

    made_by: tuple = ()

    @classmethod
    def wrap(cls, array, made_by: tuple) -> DifferentiatorState:
        """``array`` (float64) as a state made by ``made_by``."""
        out = np.asarray(array, dtype=np.float64).view(cls)
        out.made_by = tuple(made_by)
        return out

    def __array_finalize__(self, obj):
        self.made_by = ()

    def __array_wrap__(self, arr, context=None, return_scalar=False):
        return np.asarray(arr) if arr.shape else arr[()]

    def __getitem__(self, key):
        return np.asarray(self).__getitem__(key)

    def copy(self, order="C"):
        return DifferentiatorState.wrap(np.asarray(self).copy(order), self.made_by)

    def __reduce__(self):
        return (DifferentiatorState.wrap, (np.asarray(self).copy(), self.made_by))


def _describe(made_by) -> str:
    if not made_by:
        return "a plain array (no record of the differentiator that made it)"
    name, order, layout, channels = made_by
    opts = "".join(f", {k}={v!r}" for k, v in layout)
    ch = "1-D input" if channels is None else f"{channels} channels"
    return f"{name}(order={order}{opts}) for {ch}"


class Differentiator:
    """Base class: a causal estimator of f, f', ..., f^(order) from samples of f.

    Subclasses set ``order``, ``_params`` (float64 array), ``_state_size`` and the two kernels
    ``_step_kernel`` and ``_run_kernel`` (see the module docstring).

    Parameters
    ----------
    dt : float
        Sampling period [s], finite and > 0.
    """

    order: int
    _state_size: int
    _params: np.ndarray
    _step_kernel: Callable
    _run_kernel: Callable
    #: smallest number of samples for which run() makes sense
    min_samples: int = 1

    def __init__(self, dt: float):
        self.dt = check_dt(dt)
        self._state = np.asarray(self.initial_state()).copy()

    def kernel_params(self) -> np.ndarray:
        """The flat float64 parameter array the compiled kernels take (a copy).

        Returns
        -------
        numpy.ndarray, shape (P,)
            The layout is the method's own (see its kernel module).
        """
        return np.array(self._params, dtype=np.float64, copy=True)

    # --- state -----------------------------------------------------------------------------
    def _layout_options(self) -> tuple:
        """``((name, value), ...)`` of the options that change the state's layout (none by
        default; the ARD has ``adaptation``)."""
        return ()

    def _made_by(self, channels: int | None) -> tuple:
        return (type(self).__name__, int(self.order), self._layout_options(), channels)

    def initial_state(self, channels: int | None = None) -> DifferentiatorState:
        """Fresh state, shape (S,) or (channels, S).

        Parameters
        ----------
        channels : int, optional
            Number of channels of 2-D input; None for 1-D input.

        Returns
        -------
        DifferentiatorState
            Zeros (its first entry, a flag, is 0 until the first sample initialises the
            estimates: f estimate = first sample, derivatives = 0), tagged with this
            differentiator's class, order, layout options and ``channels``.
        """
        shape = (self._state_size,) if channels is None else (channels, self._state_size)
        return DifferentiatorState.wrap(np.zeros(shape), self._made_by(channels))

    @property
    def state(self) -> DifferentiatorState:
        """Copy of the state used by :meth:`step` (shape (S,))."""
        return DifferentiatorState.wrap(self._state.copy(), self._made_by(None))

    def reset(self) -> None:
        """Forget all samples seen by :meth:`step`."""
        self._state = np.asarray(self.initial_state()).copy()

    # --- streaming -------------------------------------------------------------------------
    def step(self, x_k: float) -> np.ndarray:
        """Process one sample and return the estimates at its time.

        Parameters
        ----------
        x_k : float
            The new sample of f (any unit U).

        Returns
        -------
        numpy.ndarray, shape (order + 1,)
            ``[f, f', ..., f^(order)]`` estimates, in U, U/s, U/s^2, ...
            The same numbers as the matching row of :meth:`run`.
        """
        if isinstance(x_k, (str, bytes, bool, np.bool_)):
            raise ValueError(f"sample x_k must be a number, got {x_k!r}")
        try:
            xk = float(x_k)
        except (TypeError, ValueError):
            raise ValueError(f"sample x_k must be a number, got {x_k!r}") from None
        if not math.isfinite(xk):
            raise ValueError(f"sample x_k must be finite, got {x_k!r}")
        out = np.empty(self.order + 1)
        self._step_kernel(self._state, xk, self._params, out)
        if not math.isfinite(out.sum()):  # one cheap test; NaN/inf propagate into the sum
            _check_finite_output(out[None, :], repr(self))
        return out

    # --- batch -----------------------------------------------------------------------------
    def run(self, x, state: np.ndarray | None = None, return_state: bool = False):
        """Differentiate a whole array, causally, sample after sample.

        Parameters
        ----------
        x : array_like, shape (N,) or (N, C)
            Samples of f at the period ``dt``; with 2-D input, each column is a channel.
        state : DifferentiatorState, optional
            State to start from, shape (S,) or (C, S), as returned by an earlier call with
            ``return_state=True`` (or by :meth:`initial_state`, :attr:`state`) of a
            differentiator of the same class, order and layout options, for the same number
            of channels; anything else is refused. Default: a fresh state (the first sample
            initialises). Not modified.
        return_state : bool
            If True, also return the final state (the scipy ``lfilter`` ``zf`` idea), so that
            ``run(x2, state=run(x1, return_state=True)[1])`` continues exactly.

        Returns
        -------
        z : numpy.ndarray, shape (N, order + 1) or (N, C, order + 1)
            Column j is the j-th derivative estimate (unit of x per s^j).
        state : numpy.ndarray
            Only if ``return_state``: the final state.

        Raises
        ------
        ValueError
            for a bad signal, fewer than :attr:`min_samples` samples, or a state made by
            another method, order, layout or channel count.
        DivergedError
            if an estimate overflowed (possible only with the paper's unbounded gain law).

        Notes
        -----
        ``run`` does not touch the state used by :meth:`step`.
        """
        x = check_signal(x, min_samples=int(self.min_samples))
        channels = None if x.ndim == 1 else x.shape[1]
        st = self._prepare_state(state, channels)
        if channels is None:
            out = np.empty((x.shape[0], self.order + 1))
            self._run_kernel(x, st, self._params, out)
        else:
            out = np.empty((x.shape[0], channels, self.order + 1))
            tmp = np.empty((x.shape[0], self.order + 1))
            for c in range(channels):
                row = st[c].copy()
                self._run_kernel(np.ascontiguousarray(x[:, c]), row, self._params, tmp)
                st[c] = row
                out[:, c, :] = tmp
        _check_finite_output(out, repr(self))
        if return_state:
            return out, DifferentiatorState.wrap(st, self._made_by(channels))
        return out

    def _prepare_state(self, state, channels=None) -> np.ndarray:
        """A fresh state, or a validated float64 copy of ``state`` (what made it, shape and
        finiteness), as a plain array for the kernels."""
        want = self._made_by(channels)
        fresh = np.asarray(self.initial_state(channels)).copy()
        if state is None:
            return fresh
        got = getattr(state, "made_by", ())
        if got != want:
            raise ValueError(
                f"state was made by {_describe(got)}; this is {_describe(want)}: pass the "
                "state returned by run(..., return_state=True) of the same method, order, "
                "options and number of channels"
            )
        st = np.array(state, dtype=np.float64, copy=True)
        if st.shape != fresh.shape:
            raise ValueError(
                f"state has shape {st.shape}; this {type(self).__name__} and input need "
                f"{fresh.shape}"
            )
        if not np.all(np.isfinite(st)):
            raise ValueError("state contains NaN or inf")
        return st

    def __repr__(self) -> str:
        return f"{type(self).__name__}(dt={self.dt!r}, order={self.order})"

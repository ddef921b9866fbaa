"""Tuning-free multiple-model Kalman differentiator (``method="auto"``).

A bank of steady-state Kalman differentiators (:mod:`.kalman`) of model orders 4 and 5 over a
grid of process-noise levels runs on every sample; the one whose innovations are most likely
over a sub-second window gives the estimates f, f', f'' (multiple-model adaptive estimation,
Magill 1965, with selection by windowed likelihood).

DESIGN (each choice with the measurement behind it; bench-like signals of the acceptance
tests, tests/differentiators/test_auto_accuracy.py: 1 kHz, +-10 um uniform noise, 5 um
quantisation, RMS over t > 1 s; "ratios" = auto / oracle Kalman, worst over the 5 signals x
2 seeds, velocity / acceleration)

1. Bank of *steady-state* filters. The gain of a filter depends only on
   rho = q dt^(2n-1) / r, so one fixed set of gains serves every signal scale and noise
   level; no input normalisation is needed and the algorithm is scale-equivariant (x -> c x
   gives every estimate times c, to 1e-14; tested). The grid is set by the filters'
   bandwidths rho^(1/(2n)) / (2 pi dt) from ``bandwidth_min`` = 0.2 Hz to
   ``bandwidth_max`` = 60 Hz (capped at 0.1 / dt), ``per_decade`` = 1 filter per decade of
   q: 20 of order 4 + 25 of order 5. The oracle's best q lies at bandwidths of about 1 to
   15 Hz. One filter per decade of q against two: ratios 1.11 / 1.19 against 1.10 / 1.19,
   for half the run time.
2. Measurement noise r estimated online from the third difference of the samples (variance
   20 r for white noise; a smooth signal adds its third derivative times dt^3, 1e-9 of the
   noise here): an exponential mean over ``tau_r`` = 0.2 s, each term clipped at
   ``guard_sigmas``^2 r. It includes the quantisation error when the noise dithers the ADC
   (measured r / truth 0.92-1.09). tau_r = 0.5 s was too slow for the noise-switch case:
   for 0.5 s after the switch r was too small, every normalised innovation too large, and
   the fastest filter won (see item 4 for the numbers). A floor
   from the smallest step seen between samples (lsb^2 / 12) was tried and dropped: the
   smallest step stays well above one LSB for seconds and held r at 3.8x the truth.
3. Scores: exponential mean over ``tau_ll`` = 1 s of -(e_i^2 / (r s_i) + ln s_i), with
   r s_i the filter's steady innovation variance (Gaussian log-likelihood up to constants),
   each term capped at 4 guard_sigmas^2. Output: the posterior-weighted mean of the filters
   (weights exp((score_i - best) / (2 (1 - lambda))), negligible ones skipped); plain
   selection of the best measured about the same (1.08 / 1.17 against 1.10 / 1.19).
   With the earlier gaps 3 / 1 of item 4 and tau_r = 0.5 s, tau_ll = 0.3 s gave ratios
   1.27 / 1.60 (the choice hops between neighbours), 0.5 s 1.17 / 1.33, 1 s 1.09 / 1.17.
4. Re-initialisation: a filter whose score trails the best by more than ``reset_gap`` = 0.3
   takes the best filter's state and a score ``reset_to`` = 0.1 below it. Without it, a
   slow filter spent seconds converging from the start, and the scores could not turn round
   after a regime change (overtaking from a gap G at a per-sample advantage D takes
   tau_ll ln((G + D) / D)): with gaps 3 / 1 (tau_ll = 1 s, tau_r = 0.5 s) the
   noise-switch case measured 1.74 / 2.69, with 0.3 / 0.1 1.47 / 2.64, and with tau_r
   = 0.2 s as well 1.17 / 1.30 (two filters per decade; 1.19 / 1.35 with the default one).
5. Start-up: each filter uses the growing-memory least-squares gains of its order (the
   q = 0 diffuse start, data-independent, one table per order) until they fall below its
   steady gain, then its steady gain. Starting on steady gains gave ratios up to 9.7 / 96
   (100 mm @ 0.1 Hz: the slow filters had not converged by t = 1 s).
6. Outlier guard: a sample whose normalised innovation exceeds ``guard_sigmas``^2 = 25 is
   not used by that filter (prediction only, clipped score) for at most ``guard_run`` = 3
   consecutive samples; the filter then takes every sample until its innovation is back
   below the threshold (letting it reject 3 of every 4 samples made lagging filters
   diverge). A 1 mm single-sample glitch then changes no estimate by more than its steady
   RMS error (0 ms to recover, tested); the tuned Kalman filter needs 260 ms, the ARD
   170 ms.
7. No scores during the first ``warmup`` = 50 ms (r is then a plain mean of its first
   terms); the fastest order-4 filter is output meanwhile.

Known limit (measured, report.md study): in the closed loop with the default backstepping
gains (50, 700, 700), ``auto`` selects its fastest filters on the loop's own high-frequency
motion and the loop oscillates (sine, seed 0: 17 mm mean error against 68 um with the ARD);
with the high gains (30, 1000, 1000) it beats the ARD (25 um against 33 um), with desired
compensation it equals it (4.5 um).
"""

from __future__ import annotations

import functools
import math
from dataclasses import asdict, dataclass

import numpy as np

from ._base import Differentiator, _check_finite_output, check_positive, check_signal
from ._kalman_kernels import (
    P_HEAD,
    S_BEST,
    S_HEAD,
    S_R,
    auto_run,
    auto_step,
)
from .ard import SPREAD_MIN, X_MAX
from .kalman import diffuse_gains, steady_state
from .registry import register_method

#: longest start-up table [samples]
_MAX_START = 20_000

__all__ = ["AutoKalman", "AutoKalmanParams"]


@dataclass(frozen=True)
class AutoKalmanParams:
    """Settings of :class:`AutoKalman`; times in s, frequencies in Hz, others dimensionless.

    Attributes
    ----------
    bandwidth_min : float
        Lowest filter bandwidth of the bank, rho^(1/(2n)) / (2 pi dt) [Hz].
    bandwidth_max : float
        Highest filter bandwidth of the bank [Hz]; also capped at 0.1 / dt.
    per_decade : float
        Filters per decade of q (process-noise level), each order.
    orders : tuple of int
        Model orders (numbers of states) of the bank.
    tau_ll : float
        Likelihood window (time constant of the exponential mean) [s].
    tau_r : float
        Time constant of the noise-variance estimate [s].
    guard_sigmas : float
        Outlier threshold, in innovation standard deviations.
    guard_run : int
        Longest run of samples a filter may reject [samples].
    warmup : float
        Time without the outlier guard at the start [s].
    reset_gap : float
        Score gap (per-sample mean log-likelihood, dimensionless) beyond which a trailing
        filter takes the best filter's state.
    reset_to : float
        Score gap a re-initialised filter is given.
    blend : float
        Output weights exp(blend (score_i - best) / (2 (1 - lambda))); 1 = the posterior,
        0 = selection of the best filter.
    """

    bandwidth_min: float = 0.2
    bandwidth_max: float = 60.0
    per_decade: float = 1.0
    orders: tuple = (4, 5)
    tau_ll: float = 1.0
    tau_r: float = 0.2
    guard_sigmas: float = 5.0
    guard_run: int = 3
    warmup: float = 0.05
    reset_gap: float = 0.3
    reset_to: float = 0.1
    blend: float = 1.0

    def __post_init__(self):
        for name in ("bandwidth_min", "bandwidth_max", "per_decade", "tau_ll", "tau_r",
                     "guard_sigmas", "warmup"):
            check_positive(name, getattr(self, name))
        if self.bandwidth_min >= self.bandwidth_max:
            raise ValueError(f"bandwidth_min ({self.bandwidth_min} Hz) must be below "
                             f"bandwidth_max ({self.bandwidth_max} Hz)")
        if tuple(sorted(set(self.orders))) != tuple(self.orders) or not set(
                self.orders) <= {4, 5} or not self.orders:
            raise ValueError(f"orders must be (4,), (5,) or (4, 5), got {self.orders!r}")
        if int(self.guard_run) != self.guard_run or self.guard_run < 0:
            raise ValueError(f"guard_run must be an integer >= 0, got {self.guard_run!r}")


def _bank(n, dt, bandwidth_min, bandwidth_max, per_decade):
    """Steady gains (SI, shape (n, M)), innovation ratios s (M,) and rho (M,) of one order's
    filters."""
    # a filter faster than a tenth of the sampling rate is only a noise amplifier
    f_hi = min(bandwidth_max, 0.1 / dt)
    if f_hi <= bandwidth_min:
        raise ValueError(f"bandwidth_min ({bandwidth_min:g} Hz) must be below "
                         f"min(bandwidth_max, 0.1 / dt) = {f_hi:g} Hz at dt = {dt:g} s")
    lo = 2 * n * math.log10(2 * math.pi * dt * bandwidth_min)
    hi = 2 * n * math.log10(2 * math.pi * dt * f_hi)
    m = max(1, int(math.floor((hi - lo) * per_decade + 1e-9)) + 1)
    rhos = 10.0 ** np.linspace(lo, lo + (m - 1) / per_decade, m)
    K = np.empty((n, m))
    s = np.empty(m)
    to_si = dt ** -np.arange(n, dtype=float)
    for i, rho in enumerate(rhos):
        k, s[i] = steady_state(n, rho)
        K[:, i] = k * to_si
    return K, s, rhos


@functools.cache
def _least_squares_gains(n):
    """Growing-memory least-squares gains (q = 0, diffuse prior) of order n, per-sample
    coordinates, shape (_MAX_START, n); read-only (shared)."""
    g = diffuse_gains(n, 0.0, np.zeros(n), max_rows=_MAX_START)
    g.flags.writeable = False
    return g


@dataclass(frozen=True)
class _Tables:
    """The data-independent part of the whole bank for one (dt, bank options): built once;
    arrays read-only (shared by every instance)."""

    m4: int
    m5: int
    rhos4: np.ndarray
    rhos5: np.ndarray
    K4: np.ndarray        # (4, m4) steady gains [SI]
    K5: np.ndarray        # (5, m5)
    s_all: np.ndarray     # (m4 + m5,) innovation variance / r
    sw: np.ndarray        # (m4 + m5,) sample at which each filter takes its steady gain
    T4: np.ndarray        # (nt, 4) start-up gains [SI]
    T5: np.ndarray        # (nt, 5)

    def body(self, members=None):
        """Kernel params after the head (K4, K5, s, log s, sw, T4, T5) for the filters
        ``members`` (indices, order 4 first; None: all), and the start-up table length."""
        if members is None:
            k4, k5, s, sw = self.K4, self.K5, self.s_all, self.sw
        else:
            idx = np.asarray(members, dtype=int)
            k4 = self.K4[:, idx[idx < self.m4]]
            k5 = self.K5[:, idx[idx >= self.m4] - self.m4]
            s, sw = self.s_all[idx], self.sw[idx]
        nt = int(sw.max()) + 1 if sw.size else 1
        return np.concatenate([k4.ravel(), k5.ravel(), s, np.log(s), sw,
                               self.T4[:nt].ravel(), self.T5[:nt].ravel()]), nt


@functools.lru_cache(maxsize=64)
def _tables(dt, bandwidth_min, bandwidth_max, per_decade, orders):
    """Gains, innovation ratios and start-up tables of the bank at period dt [s] (cached:
    the steady gains cost one Riccati solve per filter, 45 by default)."""
    banks = {n: _bank(n, dt, bandwidth_min, bandwidth_max, per_decade) if n in orders else
             (np.empty((n, 0)), np.empty(0), np.empty(0)) for n in (4, 5)}
    (K4, s4, r4), (K5, s5, r5) = banks[4], banks[5]
    s_all = np.concatenate([s4, s5])
    # start-up: the growing-memory least-squares gains (q = 0, diffuse prior) of each
    # order until they fall below the filter's steady gain
    ls = {n: _least_squares_gains(n) * dt ** -np.arange(n, dtype=float) for n in (4, 5)}
    sw = []
    for n, K in ((4, K4), (5, K5)):
        for i in range(K.shape[1]):
            below = np.nonzero(ls[n][:, 0] <= K[0, i])[0]
            sw.append(float(below[0]) if below.size else float(_MAX_START))
    sw = np.array(sw)
    nt = int(sw.max()) + 1 if sw.size else 1
    t = _Tables(K4.shape[1], K5.shape[1], r4, r5, K4, K5, s_all, sw, ls[4][:nt].copy(),
                ls[5][:nt].copy())
    for name in ("rhos4", "rhos5", "K4", "K5", "s_all", "sw", "T4", "T5"):
        getattr(t, name).flags.writeable = False
    return t


@register_method("auto", max_order=2, loop_kind=auto_step, options=tuple(
    AutoKalmanParams.__dataclass_fields__), summary="self-tuning bank of Kalman filters "
    "(needs nothing)")
class AutoKalman(Differentiator):
    """Tuning-free differentiator: a self-selecting bank of Kalman filters (f, f', f'').

    Parameters
    ----------
    dt : float
        Sampling period [s].
    params : AutoKalmanParams, optional
        Settings (module docstring); the defaults need no knowledge of the signal or noise.
    members : sequence of int, optional
        Keep only these filters of the bank (indices, order 4 first, each order slow to
        fast; default all). :func:`ehservo.simulate` keeps the filters with which the
        linearised loop is stable (:func:`ehservo.analysis.loop_safe_members`).
    **overrides
        Fields of :class:`AutoKalmanParams` to change.
    """

    order = 2
    _step_kernel = staticmethod(auto_step)
    _run_kernel = staticmethod(auto_run)

    def __init__(self, dt: float, params: AutoKalmanParams | None = None, *,
                 members=None, **overrides):
        base = params if params is not None else AutoKalmanParams()
        if overrides:
            unknown = set(overrides) - set(asdict(base))
            if unknown:
                raise ValueError(f"unknown auto option(s) {sorted(unknown)}; valid: "
                                 f"{sorted(asdict(base))}")
            base = AutoKalmanParams(**{**asdict(base), **overrides})
        self.params = base
        dt_ = float(dt) if isinstance(dt, int | float) else dt
        from ._base import check_dt
        dt_ = check_dt(dt_)
        tables = _tables(dt_, base.bandwidth_min, base.bandwidth_max, base.per_decade,
                         tuple(base.orders))
        for name, tau in (("tau_ll", base.tau_ll), ("tau_r", base.tau_r)):
            if tau <= dt_:
                raise ValueError(f"{name} ({tau:g} s) must exceed dt = {dt_:g} s")
        full = tables.m4 + tables.m5
        if members is not None:
            try:
                members = tuple(sorted({int(i) for i in members}))
            except (TypeError, ValueError):
                raise ValueError(f"members must be filter indices (integers), got "
                                 f"{members!r}") from None
            if not members or members[0] < 0 or members[-1] >= full:
                raise ValueError(f"members must be a non-empty set of indices in "
                                 f"0..{full - 1} (the bank of {full} filters), got {members!r}")
            if len(members) == full:
                members = None
        #: indices (in the whole bank, order 4 first) of the filters kept; None: all
        self.members = members
        body, nt = tables.body(members)
        keep = np.arange(full) if members is None else np.asarray(members)
        self.rhos = {4: tables.rhos4[keep[keep < tables.m4]],
                     5: tables.rhos5[keep[keep >= tables.m4] - tables.m4]}
        self.m4, self.m5 = len(self.rhos[4]), len(self.rhos[5])
        m = self.m4 + self.m5
        self._state_size = S_HEAD + 4 * self.m4 + 5 * self.m5 + 2 * m
        head = np.zeros(P_HEAD)
        head[:] = [self.m4, self.m5, dt_, math.exp(-dt_ / base.tau_ll),
                   1.0 - math.exp(-dt_ / base.tau_r), base.guard_sigmas**2,
                   float(base.guard_run), math.ceil(base.warmup / dt_), base.reset_gap,
                   base.reset_to, nt,
                   base.blend * 0.5 / (1.0 - math.exp(-dt_ / base.tau_ll))]
        # a fresh (writable) array per instance; the tables themselves stay read-only
        self._params = np.concatenate([head, body])
        super().__init__(dt_)

    def _check_range(self, x: np.ndarray, name: str) -> None:
        """Refuse samples outside the range where the bank stays scale-equivariant (the
        same bounds as the ARD's: it squares innovations and third differences)."""
        big = float(np.max(np.abs(x))) if x.size else 0.0
        if big > X_MAX:
            raise ValueError(f"{name}: |sample| up to {big:.3g} exceeds {X_MAX:g}, the largest "
                             "magnitude method 'auto' handles exactly (it squares its "
                             "innovations); rescale the signal (e.g. change its unit)")
        if x.shape[0] > 1:
            spread = np.atleast_1d(np.ptp(x, axis=0))
            tiny = spread[(spread > 0.0) & (spread < SPREAD_MIN)]
            if tiny.size:
                raise ValueError(f"{name}: the signal varies by only {float(tiny.max()):.3g} "
                                 f"(max - min), below {SPREAD_MIN:g}, the smallest variation "
                                 "method 'auto' handles exactly; rescale the signal (e.g. "
                                 "change its unit)")

    def step(self, x_k: float) -> np.ndarray:
        """Process one sample (see :meth:`Differentiator.step`); ``|x_k|`` must not exceed
        :data:`~ehservo.differentiators.ard.X_MAX`.

        Parameters
        ----------
        x_k : float
            The new sample (unit U).

        Returns
        -------
        numpy.ndarray, shape (3,)
            Estimates of f, f', f'' [U, U/s, U/s^2].
        """
        try:
            xk = float(x_k)
        except (TypeError, ValueError):
            raise ValueError(f"sample x_k must be a number, got {x_k!r}") from None
        if not math.isfinite(xk):
            raise ValueError(f"sample x_k must be finite, got {x_k!r}")
        if abs(xk) > X_MAX:
            self._check_range(np.array([xk]), "sample x_k")
        # the base class's step, inlined (one Python call less: step() is the real-time path)
        out = np.empty(3)
        auto_step(self._state, xk, self._params, out)
        if not math.isfinite(out[0] + out[1] + out[2]):
            _check_finite_output(out[None, :], repr(self))
        return out

    def run(self, x, state: np.ndarray | None = None, return_state: bool = False):
        """Differentiate an array (see :meth:`Differentiator.run`).

        Parameters
        ----------
        x : array_like, shape (N,) or (N, C)
            Samples (unit U) at the period ``dt``.
        state : numpy.ndarray, optional
            State to continue from (``return_state=True`` of an earlier call).
        return_state : bool
            Also return the final state.

        Returns
        -------
        numpy.ndarray or tuple
            Estimates (N, 3) or (N, C, 3) [U, U/s, U/s^2], and the state if asked.

        Raises
        ------
        ValueError
            Also if ``|x|`` exceeds 1e150 or a channel's variation (max - min) in this call
            is non-zero but below 1e-130 (the ARD's bounds; the message names ``x``).
        """
        xa = check_signal(x)
        self._check_range(xa, "x")
        return super().run(xa, state=state, return_state=return_state)

    def selected(self, state: np.ndarray | None = None) -> tuple[int, float]:
        """The filter selected (best score) at the last sample.

        Parameters
        ----------
        state : numpy.ndarray, optional
            A state from ``run(..., return_state=True)``; default: the state of :meth:`step`.

        Returns
        -------
        tuple
            (model order n, q / r [1/s^(2n-1)]).
        """
        st = self._state if state is None else np.asarray(state)
        b = int(st[S_BEST])
        n, i = (4, b) if b < self.m4 else (5, b - self.m4)
        return n, float(self.rhos[n][i] / self.dt ** (2 * n - 1))

    @property
    def bank_size(self) -> int:
        """Number of filters of the bank (order 4 first, then order 5, each slow to fast)."""
        return self.m4 + self.m5

    def bank_filter(self, index: int):
        """Filter ``index`` of the bank alone, as a linear Kalman differentiator.

        Its steady-state gain equals the bank member's (the gain depends on q / r only);
        for the linear analysis (:func:`ehservo.analysis.error_sensitivity`) and studies.

        Parameters
        ----------
        index : int
            0 .. ``bank_size - 1``; the numbering of :meth:`selected` (order 4 first).

        Returns
        -------
        KalmanDifferentiator
            Of the member's order, q / r [1/s^(2n-1)] (r = 1 in the signal's unit squared),
            returning f, f', f''.
        """
        from .kalman import KalmanDifferentiator

        m = self.m4 + self.m5
        if isinstance(index, bool) or not isinstance(index, int | np.integer) or not (
                -m <= index < m):
            raise ValueError(f"index must be an integer in 0..{m - 1}, got {index!r}")
        i = int(index) % m
        n, j = (4, i) if i < self.m4 else (5, i - self.m4)
        rho = float(self.rhos[n][j])
        return KalmanDifferentiator(self.dt, n, q=rho / self.dt ** (2 * n - 1), r=1.0,
                                    derivatives=2)

    def bank_gain(self, index: int) -> tuple[int, np.ndarray]:
        """Model order and steady gain [SI: 1, 1/s, 1/s^2, ...] of filter ``index`` (the
        numbering of :meth:`bank_filter`), read from the kernel's parameters (no solve)."""
        m = self.m4 + self.m5
        i = int(index)
        if not 0 <= i < m:
            raise ValueError(f"index must be in 0..{m - 1}, got {index!r}")
        o = P_HEAD
        if i < self.m4:
            return 4, self._params[o:o + 4 * self.m4].reshape(4, self.m4)[:, i].copy()
        o += 4 * self.m4
        return 5, self._params[o:o + 5 * self.m5].reshape(5, self.m5)[:, i - self.m4].copy()

    def noise_variance(self, state: np.ndarray | None = None) -> float:
        """Current estimate of the measurement-noise variance r [U^2].

        Parameters
        ----------
        state : numpy.ndarray, optional
            A state from ``run(..., return_state=True)``; default: the state of :meth:`step`.

        Returns
        -------
        float
            r in the signal's unit squared.
        """
        st = self._state if state is None else np.asarray(state)
        return float(st[S_R])

    def __repr__(self) -> str:
        kept = "" if self.members is None else f", members={self.members!r}"
        return f"AutoKalman(dt={self.dt!r}, filters={self.m4 + self.m5}{kept})"

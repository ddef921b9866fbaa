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
   takes the best filter's state and a score ``reset_to`` = 0.1 below it, only at a sample
   the best filter took (its innovation within the guard, item 6): a state that has been
   predicting open loop is never copied. Without re-initialisation, a slow filter spent
   seconds converging from the start, and the scores could not turn round after a regime
   change (overtaking from a gap G at a per-sample advantage D takes tau_ll ln((G + D) /
   D)): with gaps 3 / 1 (tau_ll = 1 s, tau_r = 0.5 s) the noise-switch case measured
   1.74 / 2.69, with 0.3 / 0.1 1.47 / 2.64, and with tau_r = 0.2 s as well 1.17 / 1.30 (two
   filters per decade; 1.19 / 1.35 with the default one).
5. Start-up: each filter uses the growing-memory least-squares gains of its order (the
   q = 0 diffuse start, data-independent, one table per order) until they fall below its
   steady gain, then its steady gain. Starting on steady gains gave ratios up to 9.7 / 96
   (100 mm @ 0.1 Hz: the slow filters had not converged by t = 1 s).
6. Outlier guard: a sample whose normalised innovation exceeds ``guard_sigmas``^2 = 25 is
   not used by that filter (prediction only) for at most ``guard_run`` = 3 consecutive
   samples; the filter then takes every sample until its innovation is back below the
   threshold (letting it reject 3 of every 4 samples made lagging filters diverge). The
   score of a rejected sample is that of its real innovation (capped at 4 guard_sigmas^2,
   as every term), so rejecting never scores better than taking the sample. A 1 mm
   single-sample glitch then changes no estimate by more than its steady RMS error (0 ms to
   recover, tested); the tuned Kalman filter needs 260 ms, the ARD 170 ms.
   Restart after a jump: when every filter's innovation exceeds twice the guard (z > 4
   guard_sigmas^2, the score cap) at the sample right after its guard_run rejections, the
   signal has jumped and no filter's state explains it: every filter restarts from that
   sample as at the first one (state [y, 0, ...], start-up gains from row 0, the outlier guard
   off for the next ``warmup`` samples as at the start, since the start-up gains' innovations
   exceed the steady ones; scores and r kept). Waiting instead for the fastest filter to
   settle took 80 ms (median) to 220 ms after a step of 1000 noise bounds; restarting, 10-18
   ms. With the restart but the guard on during its start-up: up to 52 ms (rejected
   start-up samples). The restart needs 4 guard_sigmas^2 in every filter: at guard_sigmas^2
   (with the guard on during the start-up) it also fired on steps of 3 noise bounds and
   slowed them (worst 21 -> 55 ms).
7. No scores during the first ``warmup`` = 50 ms (r is then a plain mean of its first
   terms); the fastest order-4 filter is output meanwhile.

Bounded by construction (issue 20). Before items 4 and 6 took their present form, a
rejected sample was scored guard_sigmas^2 (25) while a taken large innovation scored up to
100, so the best filter was usually one that was rejecting, i.e. extrapolating open loop;
re-initialisation copied that state into every trailing filter and reset their rejection
counters, so the bank as a whole rejected about 92 % of the samples for ever (measured on the
issue's 1 mm step in +-10 um noise: every filter had a rejection run going on 90-92 % of the
samples after t = 1 s) and extrapolated polynomials: 1.3e8 m/s. Either change alone removes
it (score alone: 0.23 m/s; re-initialisation alone: 1.7 m/s); with both, 0.23 m/s (ARD: 0.21
m/s). Now every filter is a steady-state Kalman filter that predicts open loop for at most
``guard_run`` samples in a row, re-initialisation copies only a state that took the current
sample, and the output is a convex blend of the filters' estimates. Tested with hypothesis
over random piecewise signals (steps, ramps, sines, spikes, plateaus at a limit, noise
switching): peak |v_hat| never above max(1.5 x the ARD's, 5 ptp(x) / dt); after a noisy step
back within the fastest filter's steady error within 50 ms (the issue's target; the restart
of item 6): 9-15 ms for the issue's steps (0.1-10 mm in +-10 um; 16-94 ms before the
restart), and over 300 random step times and noise draws each, 1 and 10 mm: median 12 ms,
worst 20 ms (before: median 51 / 80 ms, worst 244 / 221 ms). Steps of about 6-17 noise
bounds (10-30 sigma) often do not trigger the restart and recover as before: median 14-16
ms, but 1 noise realisation in 60 at 6 bounds needs 100 ms and 1 in 300 of the 0.1 mm steps
112 ms, unchanged from before (benchmarks/auto_recovery.py); tests/differentiators/
test_auto_bounded.py.

Built once: the bank's gains and start-up tables depend only on (dt, bandwidth_min,
bandwidth_max, per_decade, orders) and are cached (``_tables``); a later ``AutoKalman`` (or
``differentiate(..., method="auto")``) at the same dt costs about 1 ms instead of 0.6 s
(benchmarks/bench_auto.py).

In the closed loop (measured, tests/simulation/test_auto_in_loop.py, report.md): each filter
alone inside the loop linearised at rest (:func:`ehservo.analysis.error_sensitivity` with
``differentiator=``) shows that eq. (16) with its default gains (50, 700, 700) is unstable
with every filter from 0.8 to 40 Hz (largest pole modulus up to 1.028 per tick); the bank's
likelihood then favours the filter that explains the loop's own oscillation, and on 6 of 50
seeds of the sine the bank locked onto the fastest order-5 filter and oscillated at 22-28 mm.
:func:`ehservo.simulate` given ``"auto"`` by name therefore keeps only the filters with which
the linearised loop is stable (``members``; 9 of 45 for eq. (16), all 45 for desired
compensation and the linear law): eq. (16) + auto then stays within 0.27 mm over every whole
run of seeds 0-49 on the sine and the quintic (31-32 um mean error on the sine, against 68 um
with the ARD); desired compensation is unchanged (4.5 um).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..checks import check_fields
from ..fields import document_fields, quantity
from ._auto_bank import _MAX_START, _tables  # noqa: F401 (_MAX_START: the table length)
from ._base import (
    Differentiator,
    _check_finite_output,
    check_scale_range,
    check_signal,
)
from ._kalman_kernels import (
    P_HEAD,
    S_BEST,
    S_HEAD,
    S_R,
    auto_run,
    auto_step,
)
from .ard import SPREAD_MIN, X_MAX
from .registry import register_method

__all__ = ["AutoKalman", "AutoKalmanParams"]


@document_fields
@dataclass(frozen=True)
class AutoKalmanParams:
    """Settings of :class:`AutoKalman`; times in s, frequencies in Hz, others dimensionless.

    Each field declares its unit, range and meaning once (:func:`ehservo.fields.quantity`).
    """

    bandwidth_min: float = quantity(0.2, unit="Hz", doc="lowest filter bandwidth of the bank, "
                                    "rho^(1/(2n)) / (2 pi dt)", bounds=(0, None), strict="low")
    bandwidth_max: float = quantity(60.0, unit="Hz", doc="highest filter bandwidth of the "
                                    "bank; also capped at 0.1 / dt", bounds=(0, None),
                                    strict="low")
    per_decade: float = quantity(1.0, unit="-", doc="filters per decade of q (process-noise "
                                 "level), each order", bounds=(0, None), strict="low")
    orders: tuple = quantity((4, 5), unit="-", doc="model orders (numbers of states) of the "
                             "bank: (4,), (5,) or (4, 5)", integer=True)
    tau_ll: float = quantity(1.0, unit="s", doc="likelihood window (time constant of the "
                             "exponential mean)", bounds=(0, None), strict="low")
    tau_r: float = quantity(0.2, unit="s", doc="time constant of the noise-variance estimate",
                            bounds=(0, None), strict="low")
    guard_sigmas: float = quantity(5.0, unit="-", doc="outlier threshold, in innovation "
                                   "standard deviations", bounds=(0, None), strict="low")
    guard_run: int = quantity(3, unit="samples", doc="longest run of samples a filter may "
                              "reject", bounds=(0, None), integer=True)
    warmup: float = quantity(0.05, unit="s", doc="time without the outlier guard at the start",
                             bounds=(0, None), strict="low")
    reset_gap: float = quantity(0.3, unit="-", doc="score gap (per-sample mean "
                                "log-likelihood) beyond which a trailing filter takes the "
                                "best filter's state (0 = never)", bounds=(0, None))
    reset_to: float = quantity(0.1, unit="-", doc="score gap a re-initialised filter is given")
    blend: float = quantity(1.0, unit="-", doc="output weights exp(blend (score_i - best) / "
                            "(2 (1 - lambda))); 1 = the posterior, 0 = selection of the best "
                            "filter", bounds=(0, None))

    def __post_init__(self):
        check_fields(self)
        if self.bandwidth_min >= self.bandwidth_max:
            raise ValueError(f"bandwidth_min ({self.bandwidth_min} Hz) must be below "
                             f"bandwidth_max ({self.bandwidth_max} Hz)")
        if tuple(sorted(set(self.orders))) != tuple(self.orders) or not set(
                self.orders) <= {4, 5} or not self.orders:
            raise ValueError(f"orders must be (4,), (5,) or (4, 5), got {self.orders!r}")


@register_method("auto", max_order=2, loop_kind=auto_step, options=tuple(
    AutoKalmanParams.__dataclass_fields__), summary="self-tuning bank of Kalman filters "
    "(needs nothing)", c_emitter="ehservo.export._auto_c:auto_module")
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

    #: the attributes, after ``dt`` and the params fields, that set the exported C code (its
    #: banner lists them, :func:`ehservo.export.generate_c`)
    EXPORT_FIELDS = ("filters", "members")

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

    def _layout_options(self) -> tuple:
        """A restricted bank's states belong to that bank only (same size, other filters)."""
        return () if self.members is None else (("members", self.members),)

    def _check_range(self, x: np.ndarray, name: str) -> None:
        check_scale_range(x, name, what="method 'auto'", x_max=X_MAX, spread_min=SPREAD_MIN)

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
    def filters(self) -> list:
        """``[m4, m5]``: the number of filters of the bank of model order 4 and of order 5."""
        return [self.m4, self.m5]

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

"""The data-independent part of the ``auto`` bank (:mod:`.auto`): steady gains, innovation
ratios and start-up tables, built once per (dt, bank options) and cached."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from .kalman import diffuse_gains, steady_state

#: longest start-up table [samples]
_MAX_START = 20_000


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

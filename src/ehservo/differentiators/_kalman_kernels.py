"""Compiled per-sample kernels of the Kalman differentiators (see :mod:`.kalman`, :mod:`.auto`).

Standard signatures of the package: ``step(state, x_k, params, out)`` and
``run(x, state, params, out)``; state and params are flat float64 vectors.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_NB = {"cache": True, "error_model": "numpy"}

# ---------------------------------------------------------------------------------------------
# Kalman: params = [n, n_diffuse, n_out, F (n*n, row-major), K_ss (n), K_table (nd*n)]
# state = [flag, k (samples seen), x_0 .. x_(n-1)]
# ---------------------------------------------------------------------------------------------
KF_HEAD = 2


@njit(**_NB)
def kalman_run(x, state, params, out):
    """Kalman differentiator over x (N,): state (2 + n,) updated in place, out (N, n_out)
    receives the first n_out states [f, f', ...]."""
    n = int(params[0])
    nd = int(params[1])
    nout = int(params[2])
    F = params[3:3 + n * n]
    kss = params[3 + n * n:3 + n * n + n]
    ktab = params[3 + n * n + n:]
    s = state[KF_HEAD:KF_HEAD + n]
    p = np.empty(n)
    k = int(state[1])
    for t in range(x.shape[0]):
        y = x[t]
        if state[0] == 0.0:
            # first sample: prior mean [y, 0, ...] with a diffuse covariance (the gains of the
            # table assume it); the update then leaves x = [y, 0, ...]
            state[0] = 1.0
            s[0] = y
            for j in range(1, n):
                s[j] = 0.0
            k = 0
            p[:] = s
        else:
            for i in range(n):
                acc = 0.0
                for j in range(i, n):
                    acc += F[i * n + j] * s[j]
                p[i] = acc
        e = y - p[0]
        if k < nd:
            for i in range(n):
                s[i] = p[i] + ktab[k * n + i] * e
        else:
            for i in range(n):
                s[i] = p[i] + kss[i] * e
        if k < nd:
            k += 1
        for i in range(nout):
            out[t, i] = s[i]
    state[1] = float(k)


@njit(**_NB)
def riccati_gains(F, Q, P, k_ss, tol, max_rows, out):
    """Gains of the covariance recursion from prior P (r = 1) until within ``tol`` (relative)
    of ``k_ss``; rows written into ``out`` (max_rows, n); returns their number."""
    n = F.shape[0]
    A = np.empty((n, n))
    for row in range(max_rows):
        s = P[0, 0] + 1.0
        done = True
        for i in range(n):
            K = P[i, 0] / s
            out[row, i] = K
            sc = abs(k_ss[i]) if k_ss[i] != 0.0 else 1e-300
            if abs(K - k_ss[i]) > tol * sc:
                done = False
        if done:
            return row
        K = out[row]
        for i in range(n):
            for j in range(n):
                A[i, j] = (1.0 if i == j else 0.0) - (K[i] if j == 0 else 0.0)
        P = A @ P @ A.T + np.outer(K, K)
        P = F @ P @ F.T + Q
        P = 0.5 * (P + P.T)
    return max_rows


@njit(**_NB)
def kalman_step(state, xk, params, out):
    """One sample of :func:`kalman_run`; ``out`` (n_out,) receives [f, f', ...]."""
    xs = np.empty(1)
    xs[0] = xk
    nout = int(params[2])
    o = np.empty((1, nout))
    kalman_run(xs, state, params, o)
    for i in range(nout):
        out[i] = o[0, i]


# ---------------------------------------------------------------------------------------------
# Auto (multiple-model bank). Layout documented in auto.py (_P_* and _S_* offsets there).
# ---------------------------------------------------------------------------------------------
# params head
(P_M4, P_M5, P_DT, P_LAM_LL, P_LAM_R, P_GUARD2, P_GUARD_RUN, P_WARM, P_GAP, P_GAP_TO, P_NT,
 P_BETA) = range(12)
P_HEAD = 12
# state head
# S_ROW: row of the start-up gain tables for this sample (the sample index, capped at the
# tables' length; 0 again at a restart after a jump)
(S_FLAG, S_R, S_X1, S_X2, S_X3, S_N, S_ROW, S_BEST, S_XLAST) = range(9)
S_HEAD = 9


@njit(inline="always", **_NB)
def _argmax(v):
    b = 0
    bv = v[0]
    for i in range(1, v.shape[0]):
        if v[i] > bv:
            bv = v[i]
            b = i
    return b


@njit(**_NB)
def auto_run(x, state, params, out):
    """Bank of steady-state Kalman filters (orders 4 and 5) over x (N,); out (N, 3)."""
    m4 = int(params[P_M4])
    m5 = int(params[P_M5])
    m = m4 + m5
    dt = params[P_DT]
    lam_ll = params[P_LAM_LL]
    lam_r = params[P_LAM_R]
    guard2 = params[P_GUARD2]
    guard_run = params[P_GUARD_RUN]
    warm = params[P_WARM]
    gap = params[P_GAP]
    gap_to = params[P_GAP_TO]
    zmax = 4.0 * guard2
    beta = params[P_BETA]
    o = P_HEAD
    K4 = params[o:o + 4 * m4].reshape((4, m4))
    o += 4 * m4
    K5 = params[o:o + 5 * m5].reshape((5, m5))
    o += 5 * m5
    s_rel = params[o:o + m]          # innovation variance / r of each filter
    o += m
    logs = params[o:o + m]           # log(s_rel)
    o += m
    sw = params[o:o + m]             # sample index at which each filter takes its steady gain
    o += m
    nt = int(params[P_NT])           # rows of the start-up gain tables
    T4 = params[o:o + 4 * nt].reshape((nt, 4))
    o += 4 * nt
    T5 = params[o:o + 5 * nt].reshape((nt, 5))
    # state views
    o = S_HEAD
    X4 = state[o:o + 4 * m4].reshape((4, m4))
    o += 4 * m4
    X5 = state[o:o + 5 * m5].reshape((5, m5))
    o += 5 * m5
    LL = state[o:o + m]
    o += m
    RUN = state[o:o + m]
    W4 = np.empty((4, m4))
    W5 = np.empty((5, m5))
    d1 = dt
    d2 = dt * dt / 2.0
    d3 = dt * dt * dt / 6.0
    d4 = dt * dt * dt * dt / 24.0
    for t in range(x.shape[0]):
        y = x[t]
        if state[S_FLAG] == 0.0:
            state[:] = 0.0
            state[S_FLAG] = 1.0
            state[S_X1] = y
            state[S_X2] = y
            state[S_X3] = y
            state[S_XLAST] = y
            for i in range(m4):
                X4[0, i] = y
            for i in range(m5):
                X5[0, i] = y
            out[t, 0] = y
            out[t, 1] = 0.0
            out[t, 2] = 0.0
            continue
        # --- measurement-noise variance from the 3rd difference (variance 20 r for white
        # noise), each term clipped at guard2 times the current estimate (outliers, steps)
        nseen = state[S_N]
        d = y - 3.0 * state[S_X1] + 3.0 * state[S_X2] - state[S_X3]
        state[S_X3] = state[S_X2]
        state[S_X2] = state[S_X1]
        state[S_X1] = y
        r = state[S_R]
        if nseen >= 3.0:
            v = d * d / 20.0
            if nseen > 3.0 + warm:
                if v > guard2 * r:
                    v = guard2 * r
                r += lam_r * (v - r)
            else:
                # warm-up: plain running mean over the first samples
                r += (v - r) / (nseen - 2.0)
        # floor: the float resolution of the signal (never 0, so never 0/0)
        ef = 1e-30 * y * y + 1e-300
        if r < ef:
            r = ef
        state[S_R] = r
        state[S_N] = nseen + 1.0
        wr = 1.0 / r
        guarding = nseen > 3.0 + warm
        kidx = int(state[S_ROW]) + 1          # start-up row of this sample (the first: 0)
        if kidx <= nt:
            state[S_ROW] = kidx
        # the outlier guard: off during the warm-up, and after a restart (below) for as many
        # start-up samples (the start-up gains' innovations exceed the steady ones)
        reject = guarding and kidx > warm
        jumped = reject and guard_run > 0.0   # every filter's guard run exhausted (below)
        # gains of this sample: the steady ones, or during the start-up the least-squares
        # gains for the filters that have not reached their steady gain yet
        if kidx < nt:
            for i in range(m4):
                for q in range(4):
                    W4[q, i] = T4[kidx, q] if kidx < sw[i] else K4[q, i]
            for i in range(m5):
                for q in range(5):
                    W5[q, i] = T5[kidx, q] if kidx < sw[m4 + i] else K5[q, i]
            G4 = W4
            G5 = W5
        else:
            G4 = K4
            G5 = K5
        # --- order-4 filters
        for i in range(m4):
            g0, g1, g2, g3 = G4[0, i], G4[1, i], G4[2, i], G4[3, i]
            a0 = X4[0, i]
            a1 = X4[1, i]
            a2 = X4[2, i]
            a3 = X4[3, i]
            p0 = a0 + d1 * a1 + d2 * a2 + d3 * a3
            p1 = a1 + d1 * a2 + d2 * a3
            p2 = a2 + d1 * a3
            e = y - p0
            z = e * e * wr / s_rel[i]
            if z <= guard2:
                RUN[i] = 0.0
                jumped = False
            elif reject and RUN[i] < guard_run:
                jumped = False
                # outlier: prediction only (the score still sees the innovation); after
                # guard_run rejections the filter takes every sample until its innovation is
                # back below the threshold
                RUN[i] += 1.0
                e = 0.0
            elif z <= zmax:
                jumped = False
            X4[0, i] = p0 + g0 * e
            X4[1, i] = p1 + g1 * e
            X4[2, i] = p2 + g2 * e
            X4[3, i] = a3 + g3 * e
            if guarding:
                c = min(z, zmax) + logs[i]
                LL[i] = lam_ll * LL[i] - (1.0 - lam_ll) * c
        # --- order-5 filters
        for i in range(m5):
            j = m4 + i
            g0, g1, g2, g3, g4 = G5[0, i], G5[1, i], G5[2, i], G5[3, i], G5[4, i]
            a0 = X5[0, i]
            a1 = X5[1, i]
            a2 = X5[2, i]
            a3 = X5[3, i]
            a4 = X5[4, i]
            p0 = a0 + d1 * a1 + d2 * a2 + d3 * a3 + d4 * a4
            p1 = a1 + d1 * a2 + d2 * a3 + d3 * a4
            p2 = a2 + d1 * a3 + d2 * a4
            p3 = a3 + d1 * a4
            e = y - p0
            z = e * e * wr / s_rel[j]
            if z <= guard2:
                RUN[j] = 0.0
                jumped = False
            elif reject and RUN[j] < guard_run:
                jumped = False
                RUN[j] += 1.0
                e = 0.0
            elif z <= zmax:
                jumped = False
            X5[0, i] = p0 + g0 * e
            X5[1, i] = p1 + g1 * e
            X5[2, i] = p2 + g2 * e
            X5[3, i] = p3 + g3 * e
            X5[4, i] = a4 + g4 * e
            if guarding:
                c = min(z, zmax) + logs[j]
                LL[j] = lam_ll * LL[j] - (1.0 - lam_ll) * c
        if jumped:
            # a jump: for every filter this sample is beyond twice its guard (z > zmax = 4
            # guard2) right after guard_run rejected ones. Restart every filter from this
            # sample as at the first one (state [y, 0, ...], start-up gains from row 0) rather
            # than wait for one to settle; the scores and r are kept
            state[S_ROW] = 0.0
            for i in range(m4):
                X4[0, i] = y
                for q in range(1, 4):
                    X4[q, i] = 0.0
                RUN[i] = 0.0
            for i in range(m5):
                X5[0, i] = y
                for q in range(1, 5):
                    X5[q, i] = 0.0
                RUN[m4 + i] = 0.0
        # before the noise estimate is usable: no scores, the fastest order-4 filter
        b = _argmax(LL) if guarding else m4 - 1
        state[S_BEST] = b
        # re-initialisation: a filter whose score trails the best by more than ``gap`` takes
        # the best filter's state (its score set ``gap_to`` below the best), so a slow filter
        # does not spend seconds converging from a poor start or after a motion it lagged
        if gap > 0.0 and guarding and RUN[b] == 0.0:
            lim = LL[b] - gap
            for i in range(m):
                if LL[i] < lim:
                    LL[i] = LL[b] - gap_to
                    RUN[i] = 0.0
                    for j in range(4):
                        v = X4[j, b] if b < m4 else X5[j, b - m4]
                        if i < m4:
                            X4[j, i] = v
                        else:
                            X5[j, i - m4] = v
                    if i >= m4:
                        X5[4, i - m4] = X5[4, b - m4] if b >= m4 else 0.0
        if beta > 0.0 and guarding:
            # posterior-weighted mean (weights exp(beta (score_i - best)), negligible ones
            # skipped)
            lb = LL[b]
            sw_ = 0.0
            o0 = 0.0
            o1 = 0.0
            o2 = 0.0
            for i in range(m):
                u = beta * (LL[i] - lb)
                if u > -30.0:
                    w = math.exp(u)
                    sw_ += w
                    if i < m4:
                        o0 += w * X4[0, i]
                        o1 += w * X4[1, i]
                        o2 += w * X4[2, i]
                    else:
                        o0 += w * X5[0, i - m4]
                        o1 += w * X5[1, i - m4]
                        o2 += w * X5[2, i - m4]
            out[t, 0] = o0 / sw_
            out[t, 1] = o1 / sw_
            out[t, 2] = o2 / sw_
        elif b < m4:
            out[t, 0] = X4[0, b]
            out[t, 1] = X4[1, b]
            out[t, 2] = X4[2, b]
        else:
            out[t, 0] = X5[0, b - m4]
            out[t, 1] = X5[1, b - m4]
            out[t, 2] = X5[2, b - m4]


@njit(**_NB)
def auto_step(state, xk, params, out):
    """One sample of :func:`auto_run`; ``out`` (3,) receives [f, f', f'']."""
    xs = np.empty(1)
    xs[0] = xk
    o = np.empty((1, 3))
    auto_run(xs, state, params, o)
    out[0] = o[0, 0]
    out[1] = o[0, 1]
    out[2] = o[0, 2]


__all__ = ["kalman_run", "kalman_step", "auto_run", "auto_step"]

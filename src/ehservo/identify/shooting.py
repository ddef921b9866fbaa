r"""The output-error refinement of :func:`ehservo.identify.fit`: multiple shooting.

The plant (:func:`ehservo.plant.advance`, the simulator's own model) is re-simulated from the
logged input over short windows; the residuals are the measured position and pressures less
the re-simulated ones, each over its noise level. Each window's initial position, velocity
and pressures are unknowns fitted with the bench's parameters (the spool's state follows
from the logged input through the known spool model), so no estimate of the state enters
the model: a window started from the smoothed measured state carries the smoother's error
through all of its samples, and the parameters that damp a transient (the centre leakage,
the bulk modulus) come out biased to absorb it (the double rod's K_c0 3-10x too high).

The problem has ``n_theta + 4 n_windows`` unknowns but a block-arrow Jacobian (a window's
residuals depend on the parameters and on its own initial state only): a forward-difference
Jacobian costs ``n_theta + 4`` re-simulations whatever the number of windows, and a
Levenberg-Marquardt step is solved exactly by eliminating the windows' 4 x 4 blocks
(:meth:`Shooting.solve`). Why not :func:`scipy.optimize.least_squares` with
``jac_sparsity``: its sparse trust-region steps go through the iterative ``lsmr``, which on
a 60 s log took as long as all the re-simulations together (31 s of 86 s measured).

The initial states are first fitted window by window (:meth:`Shooting.window_states`, each
window its own damped 4-unknown problem) and, for the windows whose velocity passes near
zero, again from rest (:meth:`Shooting.fit_states_multi`): across the dry friction's steep
zone a window's cost has local minima in its initial velocity that the joint step cannot
leave, and a window left in one biases the friction to absorb its misfit (measured on the
acceptance log of the single rod, seed 0: the states' cost from the smoothed measured state
was 62681 against 47934 from the true state, and F_S came out 3.5 standard errors high;
with the two starts 47820, and F_S 0.8).

95 % intervals: ``1.96`` standard deviations of the parameters from the delete-one-window
jackknife (:meth:`Shooting.covariance`), the initial states profiled out: ``(n_w - 1) / n_w
sum_w d_w d_w^T`` with ``d_w = (B - B_w)^-1 g_w``, ``B = sum_w B_w``, ``B_w = J_tw^T J_tw -
J_tw^T J_sw (J_sw^T J_sw)^-1 J_sw^T J_tw`` (the Schur complement of the states' block),
``J_tw``, ``J_sw`` window w's Jacobian in the parameters and in its initial state and ``g_w =
J_tw^T r_w`` (less its projection on the states). Windows share no samples and the sensor
noise is white, so the windows are independent whatever the correlation inside one; the
window-clustered sandwich ``B^-1 (sum_w g_w g_w^T) B^-1`` assumes besides that no window
holds a large share of the information, which a slow stop through the Stribeck zone can
break (:meth:`Shooting.covariance`).
"""

from __future__ import annotations

import os
import threading

import numpy as np

from ..plant.integrate import stable_substeps
from ..plant.params import I_NULLB
from ._kernels import spool_run, windows_run

__all__ = ["Shooting"]

#: scales of the fitted parameters (the unknowns are value / scale)
SCALES = {"R": 1e-7, "null_bias": 1e-3, "K_c0": 1e-13, "beta": 1e9, "F_C": 10.0,
          "F_S": 10.0, "b": 100.0}
#: the fitted initial state of a window: position, velocity, pressures (columns of x0)
N_STATE = 4
#: a re-simulation of at least this many ticks (all windows together) is split over the
#: cores, one thread per core (each thread costs about 0.1 ms to start; 10 000 ticks take
#: about 7 ms)
THREADED_TICKS = 10_000


def _cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def run_windows(starts, W, x0, w, dt, n_sub, arr, out) -> bool:
    """:func:`~ehservo.identify._kernels.windows_run`, the windows split into contiguous
    blocks run at once in threads, one per core, when there are at least
    :data:`THREADED_TICKS` ticks in all (the kernel releases the GIL and the windows are
    independent, so the numbers are one call's, bit for bit). Threads are started per call,
    so a process forked later has nothing to inherit.

    Parameters
    ----------
    starts : numpy.ndarray
        First tick of each window, shape (n_w,), int.
    W : int
        Window length [ticks].
    x0 : numpy.ndarray
        Initial state of each window, shape (n_w, 6) (SI, the plant's state order).
    w : numpy.ndarray
        Spool commands after the play, shape (N,) [fraction of rated input].
    dt : float
        Tick [s].
    n_sub : int
        Minimum RK4 sub-steps per tick.
    arr : numpy.ndarray
        The bench's parameter array (``BenchParams.to_array()``).
    out : numpy.ndarray
        Output, shape (n_w, W, 3): ``y`` [m], ``p1``, ``p2`` [Pa] after each tick.

    Returns
    -------
    bool
        False if a window's state went non-finite (its rest is NaN).
    """
    nw = starts.size
    k = min(_cores(), nw) if nw * W >= THREADED_TICKS else 1
    if k <= 1:
        return bool(windows_run(starts, W, x0, w, dt, n_sub, arr, out))
    edges = np.linspace(0, nw, k + 1).astype(int)
    oks, errors = [], []

    def block(a, b):
        try:
            oks.append(bool(windows_run(starts[a:b], W, x0[a:b], w, dt, n_sub, arr, out[a:b])))
        except BaseException as exc:  # re-raised in the calling thread
            errors.append(exc)

    threads = []
    try:
        for i in range(1, k):
            t = threading.Thread(target=block, args=(edges[i], edges[i + 1]), daemon=True)
            t.start()
            threads.append(t)
        block(edges[0], edges[1])
    finally:
        for t in threads:
            t.join()
    if errors:
        raise errors[0]
    return all(oks)


class Shooting:
    """Windows of a log re-simulated from fitted initial states (module docstring).

    Parameters
    ----------
    kn : BenchParams
        The known bench (fields not in ``names`` stay as given).
    names : tuple of str
        Fitted fields.
    w : numpy.ndarray
        Spool commands after the play, shape (N,).
    dt : float
        Tick [s].
    starts : numpy.ndarray
        First tick of each window, shape (n_w,).
    W : int
        Window length [ticks].
    B : int
        Ticks at a window's start left out of the residuals.
    x_guess : numpy.ndarray
        Smoothed measured state ``y, v, p1, p2`` at each start, shape (n_w, 4) (SI).
    meas : numpy.ndarray
        Measured ``y, p1, p2`` after each tick of each window, shape (n_w, W, 3) (SI).
    sigma : numpy.ndarray
        Noise levels of ``y, p1, p2`` [m, Pa, Pa], shape (3,).
    n_sub : int
        Minimum RK4 sub-steps per tick.
    """

    def __init__(self, kn, names, w, dt, starts, W, B, x_guess, meas, sigma, n_sub):
        self.kn, self.names, self.w, self.dt = kn, tuple(names), w, dt
        self.starts, self.W, self.B, self.n_sub = starts, W, B, n_sub
        self.x_guess, self.meas, self.sigma = x_guess, meas, np.asarray(sigma, float)
        self.nw = starts.size
        self.nt = len(self.names)
        self.mw = 3 * (W - B)  # residuals per window
        # initial-state unknowns are deviations from x_guess in these units
        self.s_scale = np.array([sigma[0], 1e-3, sigma[1], sigma[2]])
        self.nfev = 0.0  # re-simulations of all windows so far
        self._sp_key, self._sp = None, None

    # ---- model ---------------------------------------------------------------------------
    def params_of(self, theta):
        """The bench with the fitted fields set from the scaled ``theta``."""
        return self.kn.replace(**{k: float(theta[i] * SCALES[k])
                                  for i, k in enumerate(self.names)})

    def simulate(self, p, s=None, x_guess=None, starts=None):
        """Re-simulated ``y, p1, p2`` (n_w, W, 3) of bench ``p`` from the initial states
        ``x_guess + s * s_scale`` (``s`` (n_w, 4) scaled deviations; None: zero)."""
        starts = self.starts if starts is None else starts
        xg = self.x_guess if x_guess is None else x_guess
        arr = p.to_array()
        sp = self._spool(arr)
        x0 = xg if s is None else xg + s * self.s_scale
        x0 = np.column_stack([x0, sp[starts, 0], sp[starts, 1]])
        out = np.empty((starts.size, self.W, 3))
        run_windows(starts, self.W, x0, self.w, self.dt, self.n_sub, arr, out)
        return out

    def _spool(self, arr):
        """Spool states (N, 2) of the parameter array ``arr`` (cached for the last null
        bias, the only fitted parameter the spool's equation involves; the spool runs over
        the whole log, not only the windows re-simulated)."""
        key = float(arr[I_NULLB])
        if self._sp_key != key:
            sp = np.empty((self.w.size, 2))
            # the plant's sub-steps at rest (the count its RK4 uses away from the end stops)
            n = max(self.n_sub, int(stable_substeps(0.0, 0.0, self.dt, arr)))
            spool_run(self.w, self.dt, n, arr, sp)
            self._sp_key, self._sp = key, sp
        return self._sp

    def residual_of(self, theta, s, idx):
        """Scaled residuals (len(idx), mw) of the windows ``idx`` alone, from their scaled
        initial-state deviations ``s`` (len(idx), 4); counted as a fraction of one
        re-simulation of all windows in :attr:`nfev`."""
        self.nfev += idx.size / self.nw
        try:
            p = self.params_of(theta)
        except ValueError:
            return np.full((idx.size, self.mw), 1e3)
        out = self.simulate(p, s, self.x_guess[idx], self.starts[idx])
        r = ((self.meas[idx, self.B:] - out[:, self.B:]) / self.sigma).reshape(idx.size, -1)
        return np.where(np.isfinite(r), r, 1e3)

    def residual(self, z):
        """Scaled residuals, window-major (n_w * mw,), of ``z = [theta, s.ravel()]``."""
        theta, s = z[:self.nt], z[self.nt:].reshape(self.nw, N_STATE)
        self.nfev += 1
        try:
            p = self.params_of(theta)
        except ValueError:  # outside BenchParams' validation
            return np.full(self.nw * self.mw, 1e3)
        out = self.simulate(p, s)
        r = (self.meas[:, self.B:] - out[:, self.B:]) / self.sigma
        r = r.ravel()
        return np.where(np.isfinite(r), r, 1e3)

    # ---- solvers -------------------------------------------------------------------------
    def fit_states(self, theta, s, iters=3, trials=3):
        """:meth:`window_states`' states and their total cost ``(s, cost)``."""
        s, c = self.window_states(theta, s, iters, trials)
        return s, float(np.sum(c))

    def fit_states_multi(self, theta, s, zone, iters=8):
        """:meth:`window_states`, then for the windows ``zone`` (bool (n_w,): those whose
        velocity passes near zero) again from the initial velocity at rest, each window
        keeping the better (a window near a reversal or a breakaway can sit in a local
        minimum of its velocity several mm/s from the truth: measured on the single rod,
        seed 0, a window starting at 2.8 mm/s ended 30 mm/s off from the smoothed
        velocity, at 9x its cost from the true state). Returns ``(s, cost)``."""
        s_a, c_a = self.window_states(theta, s, iters)
        iz = np.flatnonzero(zone)
        s_b = s.copy()
        s_b[:, 1] = -self.x_guess[:, 1] / self.s_scale[1]
        s_b, c_b = self.window_states(theta, s_b, iters, idx=iz)
        b = np.zeros(self.nw, bool)
        b[iz] = c_b[iz] < c_a[iz]
        s_a[b] = s_b[b]
        return s_a, float(np.sum(np.where(b, c_b, c_a)))

    def window_states(self, theta, s, iters=3, trials=3, idx=None):
        """Levenberg-Marquardt on the initial states alone (``theta`` fixed), each window its
        own 4-unknown problem with its own damping (a window starting in or crossing the dry
        friction's steep zone near v = 0 is far from linear in its initial velocity, and an
        undamped Gauss-Newton step from the smoothed measured state there is rejected every
        time: measured on the acceptance log of the single rod, seed 0, such windows kept
        costs 2-24x their value at the true state). Each iteration: one forward-difference
        Jacobian (one re-simulation per state component) and up to ``trials`` damped steps,
        a window taking its first step that lowers its cost; a window stops once a step
        lowers its cost by less than 1e-3 (the costs are sums of squared noise-scaled
        residuals) or none of its steps lowers it. Only the windows ``idx`` (default: all)
        are fitted. Returns ``(s, c)``, ``c`` each window's cost (n_w,) (0 outside ``idx``)."""
        s = s.copy()
        idx = np.arange(self.nw) if idx is None else np.asarray(idx)
        c_all = np.zeros(self.nw)
        if idx.size == 0:
            return s, c_all
        ss = s[idx]
        r0 = self.residual_of(theta, ss, idx)
        c0 = np.sum(r0 * r0, axis=1)
        lam = np.full(idx.size, 1e-3)
        act = np.ones(idx.size, bool)
        h = 1e-3
        eye = np.eye(N_STATE)
        for _ in range(iters):
            a = np.flatnonzero(act)
            if a.size == 0:
                break
            ia = idx[a]
            J = np.empty((a.size, self.mw, N_STATE))
            for c in range(N_STATE):
                sc = ss[a].copy()
                sc[:, c] += h
                J[:, :, c] = (self.residual_of(theta, sc, ia) - r0[a]) / h
            A = np.einsum("wmi,wmj->wij", J, J)
            d = np.einsum("wii->wi", A).copy()
            d[d <= 0] = 1.0
            g = np.einsum("wmi,wm->wi", J, r0[a])
            pend = np.ones(a.size, bool)
            gain = np.zeros(a.size)
            for _t in range(trials):
                p_ = np.flatnonzero(pend)
                M = A[p_] + (lam[a[p_]] + 1e-12)[:, None, None] * d[p_][:, :, None] * eye
                step = -np.linalg.solve(M, g[p_][..., None])[..., 0]
                r1 = self.residual_of(theta, ss[a[p_]] + step, ia[p_])
                c1 = np.sum(r1 * r1, axis=1)
                ok = c1 < c0[a[p_]]
                q = a[p_[ok]]
                gain[p_[ok]] = c0[q] - c1[ok]
                ss[q] += step[ok]
                r0[q] = r1[ok]
                c0[q] = c1[ok]
                lam[q] = np.maximum(lam[q] / 5.0, 1e-9)
                lam[a[p_[~ok]]] *= 8.0
                pend[p_[ok]] = False
                if not pend.any():
                    break
            act[a[gain < 1e-3]] = False
        s[idx] = ss
        c_all[idx] = c0
        return s, c_all

    def jacobian(self, z, r0):
        """Forward-difference Jacobian blocks at ``z`` (``r0`` its residuals): ``Jt`` (n_w,
        mw, n_t) in the parameters, ``Js`` (n_w, mw, 4) of each window in its own initial
        state; ``n_t + 4`` re-simulations (every window's state is perturbed at once)."""
        nt, nw, mw = self.nt, self.nw, self.mw
        r0 = r0.reshape(nw, mw)
        Jt = np.empty((nw, mw, nt))
        for i in range(nt):
            h = 1e-3 * max(1.0, abs(z[i]))
            zi = z.copy()
            zi[i] += h
            Jt[:, :, i] = (self.residual(zi).reshape(nw, mw) - r0) / h
        Js = np.empty((nw, mw, N_STATE))
        for c in range(N_STATE):
            zc = z.copy()
            zc[nt + c::N_STATE] += 1e-3
            Js[:, :, c] = (self.residual(zc).reshape(nw, mw) - r0) / 1e-3
        return Jt, Js

    def solve(self, theta0, s0, lo, hi, max_nfev, ftol=1e-7, xtol=0.02):
        """Joint least squares in the parameters and all initial states: Levenberg-Marquardt
        (Marquardt's diagonal scaling) whose normal equations are solved exactly through the
        block-arrow structure (the 4 x 4 blocks of the states eliminated, then the n_t x n_t
        Schur complement), the parameters kept in ``[lo, hi]`` by projection. Stops when the
        Gauss-Newton step would move every parameter by less than ``xtol`` of its
        standard error, when an accepted step lowers the cost by less than ``ftol`` of
        it, or after ``max_nfev`` trial
        evaluations. Returns ``(z, r, Jt, Js)`` at the solution (``z = [theta,
        s.ravel()]``, ``r`` its residuals, the Jacobian blocks there)."""
        nt, nw, mw = self.nt, self.nw, self.mw
        z = np.concatenate([theta0, s0.ravel()])
        r = self.residual(z)
        cost = float(r @ r)
        lam = 1e-3
        n_try = 0
        eye = np.eye(N_STATE)
        while True:
            Jt, Js = self.jacobian(z, r)
            rw = r.reshape(nw, mw)
            Att = np.einsum("wmi,wmj->ij", Jt, Jt)
            Ast = np.einsum("wmi,wmj->wij", Js, Jt)
            Ass = np.einsum("wmi,wmj->wij", Js, Js)
            gt = np.einsum("wmi,wm->i", Jt, rw)
            gs = np.einsum("wmi,wm->wi", Js, rw)
            dt_ = np.diag(Att).copy()
            ds = np.einsum("wii->wi", Ass).copy()
            dt_[dt_ <= 0] = 1.0
            ds[ds <= 0] = 1.0
            # converged when the undamped (Gauss-Newton) step would move every parameter by
            # less than xtol of its standard error (both from the Schur complement)
            A0 = Ass + 1e-12 * ds[:, :, None] * eye
            S0 = Att - np.einsum("wki,wkj->ij", Ast, np.linalg.solve(A0, Ast))
            rhs0 = -gt + np.einsum("wki,wk->i", Ast, np.linalg.solve(A0, gs[..., None])[..., 0])
            C0 = np.linalg.pinv(S0)
            sd = np.sqrt(np.abs(np.diag(C0)) * cost / r.size)
            if np.all(np.abs(C0 @ rhs0) < xtol * sd):
                return z, r, Jt, Js
            accepted = False
            while n_try < max_nfev:
                A = Ass + lam * ds[:, :, None] * eye
                x_t = np.linalg.solve(A, Ast)  # A^-1 Ast, (n_w, 4, n_t)
                x_g = np.linalg.solve(A, gs[..., None])[..., 0]
                S = Att + lam * np.diag(dt_) - np.einsum("wki,wkj->ij", Ast, x_t)
                rhs = -gt + np.einsum("wki,wk->i", Ast, x_g)
                d_t = np.linalg.solve(S, rhs)
                d_s = -x_g - np.einsum("wkj,j->wk", x_t, d_t)
                z_new = z.copy()
                z_new[:nt] = np.clip(z[:nt] + d_t, lo, hi)
                z_new[nt:] += d_s.ravel()
                r_new = self.residual(z_new).reshape(nw, mw)
                # a window whose old initial state fits the new parameters better keeps it
                # (the joint step is linear in the states; a hold's friction is not)
                z_old = z_new.copy()
                z_old[nt:] = z[nt:]
                r_old = self.residual(z_old).reshape(nw, mw)
                keep = np.sum(r_old * r_old, axis=1) < np.sum(r_new * r_new, axis=1)
                z_new[nt:].reshape(nw, N_STATE)[keep] = z[nt:].reshape(nw, N_STATE)[keep]
                r_new[keep] = r_old[keep]
                r_new = r_new.ravel()
                n_try += 1
                c_new = float(r_new @ r_new)
                if c_new < cost:
                    accepted = True
                    lam = max(lam / 5.0, 1e-9)
                    break
                lam *= 4.0
            if not accepted:
                return z, r, Jt, Js
            done = cost - c_new < ftol * cost
            z, r, cost = z_new, r_new, c_new
            if done or n_try >= max_nfev:
                Jt, Js = self.jacobian(z, r)
                return z, r, Jt, Js

    def covariance(self, Jt, Js, r, method="jackknife"):
        """Covariance of the scaled parameters (n_t, n_t), the initial states profiled out.

        ``method="sandwich"``: the window-clustered sandwich (module docstring).
        ``"jackknife"`` (default): the delete-one-window jackknife in its one-step form (the
        cluster-robust CR3 estimator), ``(n_w - 1) / n_w sum_w d_w d_w^T`` with ``d_w =
        (B - B_w)^-1 g_w``, ``B_w`` window w's Schur complement: the shift of the estimate
        when window w is left out. It equals the sandwich when every window holds a small
        share of the information, and is wider when one window carries most of it, where
        the sandwich is too narrow: measured on the single rod, seed 3, one window (a slow
        stop through the Stribeck zone, whose negative slope makes the model locally
        unstable, so its sensitivities grow over the window) held 97 % of F_C's
        information and 80 % of F_S's; the sandwich put the truth 7.3 and 2.5 standard
        errors off, the jackknife 0.3 and 0.4 (benchmarks/identify_acceptance.py).
        """
        nt, nw, mw = self.nt, self.nw, self.mw
        rw = r.reshape(nw, mw)
        Ass = np.einsum("wmi,wmj->wij", Js, Js) + 1e-12 * np.eye(N_STATE)
        Ast = np.einsum("wmi,wmj->wij", Js, Jt)
        Att = np.einsum("wmi,wmj->wij", Jt, Jt)
        schur = Att - np.einsum("wki,wkj->wij", Ast, np.linalg.solve(Ass, Ast))
        info = schur.sum(axis=0)
        bread = np.linalg.pinv(info)
        # scores of the parameters with the states profiled out (the states' own scores
        # J_sw^T r_w vanish at the optimum; subtracting their projection keeps it exact
        # when the optimiser stopped short)
        gs = np.einsum("wmi,wm->wi", Js, rw)
        gt = np.einsum("wmi,wm->wi", Jt, rw)
        g = gt - np.einsum("wki,wk->wi", Ast, np.linalg.solve(Ass, gs[..., None])[..., 0])
        if method == "sandwich":
            return bread @ (g.T @ g) @ bread * nw / max(nw - nt, 1)
        if method != "jackknife":
            raise ValueError(f"method must be 'jackknife' or 'sandwich', got {method!r}")
        d = np.stack([np.linalg.pinv(info - schur[w]) @ g[w] for w in range(nw)])
        return d.T @ d * (nw - 1) / nw

r"""Identification of a bench's parameters from a log of ``t, u, y, p1, p2``.

The route (the issue's suggestion, chosen because the model's structure makes the start
cheap and the refinement honest):

1. **Equation error** (:mod:`ehservo.identify.start`, linear least squares): the pressure
   equations are linear in ``(1/beta, R, R nb, K_c0)`` and the low-passed force balance in
   ``(F_C, F_S, b)`` once the velocity and acceleration are estimated by the toolkit's own
   (zero-phase) Kalman differentiator. The regressors carry the estimates' noise and lag,
   so these values are biased; they only start step 2.
2. **Output error** (:mod:`ehservo.identify.shooting`, :func:`scipy.optimize.least_squares`):
   the plant (the simulator's own model) re-simulated from the logged input over short
   windows (multiple shooting: the integrating position cannot drift away over the log),
   every fitted parameter (the friction too) and each window's initial position, velocity
   and pressures fitted together against the measured position and pressures, each over its
   noise level; first on the windows cut in parts of about 0.1 s (a less nonlinear cost:
   the right basin), then on the whole windows from there; before each stage and after the
   last each window's initial state is fitted alone, from two starts near v = 0 (a local
   minimum there biased the friction, :mod:`ehservo.identify.shooting`). Every fourth
   window is held out for validation (re-simulated from the smoothed measured state,
   nothing fitted to it).

With the initial states fitted, the refinement is a plain (weighted) least-squares estimator
of the simulator's own model under white sensor noise: no estimate of v, a or of the state
enters it, so it has no bias from the differentiator's lag or noise. Its 95 % intervals are
``1.96`` standard deviations from the delete-one-window jackknife with the initial states
profiled out (:mod:`ehservo.identify.shooting`). Their coverage is measured in
``benchmarks/identify_acceptance.py`` and tested on a synthetic bench in
``tests/identify/test_coverage.py``.

Only the log's five columns are read.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from threadpoolctl import threadpool_limits

from ..plant import SpoolPlay
from ..plant.integrate import DEFAULT_SUBSTEPS
from ._kernels import spool_run
from .inputs import LOG_COLUMNS, check_against, known_params, read_log
from .result import FitResult
from .shooting import SCALES, Shooting
from .start import equation_error, friction_start, kalman_zero_phase, lowpass

__all__ = ["FITTABLE", "LOG_COLUMNS", "FitResult", "fit"]

#: parameters :func:`fit` can estimate (BenchParams fields)
FITTABLE = ("R", "null_bias", "K_c0", "beta", "F_C", "F_S", "b")
_FRICTION = ("F_C", "F_S", "b")


def fit(log, known=None, fit=FITTABLE, *, window=0.25, burn_in=0.0, max_nfev=40,
        n_sub=DEFAULT_SUBSTEPS):
    """Estimate a bench's parameters from a log (module docstring for the method).

    Parameters
    ----------
    log : mapping or object
        Columns ``t`` [s] (evenly spaced), ``u`` [fraction of rated input], ``y`` [m],
        ``p1``, ``p2`` [Pa, absolute], by key (dict, DataFrame, npz) or attribute.
    known : BenchParams | dict | None
        What is known of the bench (areas ``S`` and ``area_ratio``, stroke, mass, supply
        and tank pressures, dead volume, valves, spool data, ``hysteresis``...); fields not
        given take ``BenchParams()``'s values. The fitted fields' values here are ignored
        (except as a fallback start of ``beta`` and ``K_c0``).
    fit : tuple of str
        Fields to estimate, among :data:`FITTABLE`.
    window : float
        Length of the re-simulated windows [s]. Each window's fitted initial state is an
        incidental parameter; in closed loop (the input reacts to the measurement noise)
        profiling it biases the parameters by an amount that falls with the window's length
        and does not average out over windows. Measured on the acceptance log of the double
        rod, seed 1: with 0.1 s windows the null bias and K_c0 came out 2.8 and -2.9
        standard errors off (with the pressure noise shifted against the input by 5 s: -0.2
        and 0.4), with 0.25 s 0.7 and -0.4; 0.5 s was slower and put R 3 off (the longer
        open-loop windows are harder to fit).
    burn_in : float
        Start of each window left out of the residuals [s] (0: none; the initial states
        are fitted, so there is no transient to skip).
    max_nfev : int
        Most trial steps of each stage of the refinement (each two re-simulations of the
        training windows; each Jacobian costs ``len(fit) + 4`` more).
    n_sub : int
        Minimum RK4 sub-steps per tick of the re-simulation (default: the simulator's,
        :data:`ehservo.plant.integrate.DEFAULT_SUBSTEPS`; the plant raises it to its
        stability bound). With 4 the dry friction's stiff slope near v = 0 (``F_S / v_tanh /
        M``, about 9e3 1/s on some benches) sat at ``lambda h`` = 2.3, near RK4's limit of
        2.8; the integrator is part of the fitted model.

    Returns
    -------
    FitResult

    Notes
    -----
    A re-simulation of at least :data:`ehservo.identify.shooting.THREADED_TICKS` ticks runs
    in one thread per core (the same numbers as in one thread, bit for bit). BLAS is held to
    one thread for the process during the fit (threadpoolctl; two fits at once in threads of
    one process restore each other's limit when they end).
    """
    d, dt = read_log(log)
    kn = known_params(known)
    check_against(d, kn)
    fit = tuple(dict.fromkeys(fit))  # a name given twice is one parameter, not two
    bad = [f for f in fit if f not in FITTABLE]
    if bad or not fit:
        raise ValueError(f"fit must name some of {list(FITTABLE)}, got {list(fit)}")
    if not (isinstance(window, (int, float)) and 10 * dt <= window <= 10.0):
        raise ValueError(f"window must be in [10 dt, 10 s], got {window!r}")
    W = int(round(window / dt))
    B = int(round(burn_in / dt)) if isinstance(burn_in, (int, float)) else -1
    if not 0 <= B < W - 10:
        raise ValueError(f"burn_in must be in [0, window - 10 dt), got {burn_in!r}")
    # the linear algebra is on small blocks: BLAS threads only spin (measured 1.5 s of CPU
    # of 10 on the tutorial's log); the re-simulations use the cores instead (run_windows)
    with threadpool_limits(limits=1, user_api="blas"):
        return _estimate(d, dt, kn, fit, window, W, B, max_nfev, n_sub)


def _estimate(d, dt, kn, fit, window, W, B, max_nfev, n_sub):
    """:func:`fit` on a checked log ``d`` (its columns, tick ``dt`` [s]) and bench ``kn``;
    ``W`` and ``B`` the window and burn-in [ticks]."""
    # ---- signals: smoothed state, spool command through the known play --------------------
    ys, v, a = kalman_zero_phase(d["y"], dt, 2)
    sig = {"y": ys, "v": v, "a": a, "p1": lowpass(d["p1"], dt, 150.0),
           "p2": lowpass(d["p2"], dt, 150.0)}
    w = SpoolPlay(kn).run(d["u"])
    sp0 = np.empty((w.size, 2))
    spool_run(w, dt, n_sub, replace(kn, null_bias=0.0).to_array(), sp0)
    sig["x0"] = sp0[:, 0]
    noise = {"y": float(np.sqrt(np.mean((d["y"] - ys) ** 2))),
             "p": float(np.sqrt(0.5 * np.mean((d["p1"] - sig["p1"]) ** 2
                                              + (d["p2"] - sig["p2"]) ** 2)))}
    # ---- step 1: starts ----------------------------------------------------------------
    fric = tuple(k for k in fit if k in _FRICTION)
    f_start, dither = friction_start(d, dt, kn, sig, fric) if fric else ({}, 0.0)
    kn = replace(kn, **f_start)
    eq = equation_error(d, dt, kn, sig)
    # the bulk modulus and the centre leakage rest on the pressure rates, whose noise
    # biases their equation-error values (errors in variables): they start from `known`
    # unless that is far from them (a factor of 3)
    for k in ("beta", "K_c0"):
        ref = getattr(kn, k)
        if ref > 0 and not (ref / 3 <= eq[k] <= 3 * ref):
            eq[k] = ref
    directional = {k: float(eq[k]) for k in ("R_extend", "R_retract")}
    start = {k: float(f_start[k] if k in _FRICTION else eq[k]) for k in fit}
    # ---- step 2: multiple shooting -----------------------------------------------------
    starts = np.arange(1, d["t"].size - W - 1, W)
    if starts.size < 4:
        raise ValueError(f"window {window!r} s leaves {starts.size} window(s) in the log of "
                         f"{d['t'].size} rows; need at least 4 (every fourth is held out)")
    held = np.arange(starts.size) % 4 == 3
    train = ~held
    idx = starts[:, None] + 1 + np.arange(W)[None, :]
    meas = np.stack([d[k][idx] for k in ("y", "p1", "p2")], axis=-1)
    x_guess = np.column_stack([ys[starts], v[starts], sig["p1"][starts], sig["p2"][starts]])
    sy, spr = max(noise["y"], 1e-7), max(noise["p"], 10.0)
    sig3 = (sy, spr, spr)
    sh = Shooting(kn, fit, w, dt, starts[train], W, B, x_guess[train], meas[train], sig3,
                  n_sub)
    # stage 1 on the training windows cut in k parts (about 0.1 s: shorter open-loop
    # windows make a less nonlinear cost, so the refinement finds the right basin), stage 2
    # on the whole windows from its result (less of the initial states' bias, fit's
    # docstring)
    k_cut = max(1, int(round(W * dt / 0.1)))
    W1 = W // k_cut
    if k_cut > 1 and W1 > B + 10:
        st1 = (starts[train][:, None] + W1 * np.arange(k_cut)[None, :]).ravel()
        idx1 = st1[:, None] + 1 + np.arange(W1)[None, :]
        sh1 = Shooting(kn, fit, w, dt, st1, W1, B,
                       np.column_stack([ys[st1], v[st1], sig["p1"][st1], sig["p2"][st1]]),
                       np.stack([d[k][idx1] for k in ("y", "p1", "p2")], axis=-1), sig3,
                       n_sub)
    else:
        sh1 = sh
    # windows whose smoothed velocity comes within the dry friction's zone (v_s + 3 v_tanh,
    # as the plant's tick_substeps) of zero: their initial velocity gets a second start
    vz = np.abs(v) < kn.v_s + 3.0 * kn.v_tanh

    def in_zone(st, n):
        return vz[st[:, None] + np.arange(n + 1)[None, :]].any(axis=1)

    zone = in_zone(starts[train], W)
    zone1 = in_zone(sh1.starts, sh1.W)
    theta0 = np.array([start[k] / SCALES[k] for k in fit])
    lo = np.array([-0.25 / SCALES[k] if k == "null_bias" else 0.0 for k in fit])
    hi = np.array([0.25 / SCALES[k] if k == "null_bias" else np.inf for k in fit])
    lo[[i for i, k in enumerate(fit) if k in ("R", "beta")]] = 1e-3
    theta0 = np.clip(theta0, lo + 1e-9, np.where(np.isfinite(hi), hi - 1e-9, np.inf))
    s0 = np.zeros((sh1.nw, 4))
    if "beta" in fit:  # the bulk modulus' cost has local minima (the hydraulic mode's
        # phase): start it from the best of a scan over a factor of 2 either way, each
        # point with its own initial states
        ib = fit.index("beta")
        best = (math.inf, None, None)
        for zb in theta0[ib] * np.geomspace(0.5, 2.0, 11):
            th = theta0.copy()
            th[ib] = zb
            s_, c_ = sh1.fit_states(th, s0, iters=2)
            if c_ < best[0]:
                best = (c_, th, s_)
        theta0, s0 = best[1], best[2]
    # each window's states from two starts (Shooting.fit_states_multi: windows near v = 0
    # have local minima in their initial velocity that the joint step cannot leave)
    s0 = sh1.fit_states_multi(theta0, s0, zone1)[0]
    z, r, Jt, Js = sh1.solve(theta0, s0, lo, hi, max_nfev)
    if sh1 is not sh:
        theta1 = z[:sh.nt]
        s0 = sh.fit_states_multi(theta1, np.zeros((sh.nw, 4)), zone)[0]
        z, r, Jt, Js = sh.solve(theta1, s0, lo, hi, max_nfev)
        sh.nfev += sh1.nfev
    # the states again at the fitted parameters (the joint step moves a window's state only
    # as far as its linearisation allows), each from two starts, and if that lowered the
    # cost the joint solve once more from there (measured on the single rod, seed 0: the
    # states' cost fell by 55 and the re-solve moved b by 0.5 standard errors)
    theta = z[:sh.nt]
    s2, c2 = sh.fit_states_multi(theta, z[sh.nt:].reshape(sh.nw, 4), zone)
    if c2 < float(r @ r):
        z, r, Jt, Js = sh.solve(theta, s2, lo, hi, max_nfev)
    theta, s_fit = z[:sh.nt], z[sh.nt:].reshape(sh.nw, 4)
    sd = np.sqrt(np.maximum(np.diag(sh.covariance(Jt, Js, r)), 0.0))
    est = {k: float(theta[i] * SCALES[k]) for i, k in enumerate(fit)}
    iv = {k: (est[k] - 1.96 * sd[i] * SCALES[k], est[k] + 1.96 * sd[i] * SCALES[k])
          for i, k in enumerate(fit)}
    pfit = sh.params_of(theta)
    out_tr = sh.simulate(pfit, s_fit)
    out_ho = sh.simulate(pfit, None, x_guess[held], starts[held])
    if not np.isfinite(out_ho).any():  # nothing to score (and no warning of an empty mean)
        raise ValueError("the re-simulation of the fitted bench did not stay finite")
    names = ("y", "p1", "p2")
    residuals = {k: meas[train][..., i] - out_tr[..., i] for i, k in enumerate(names)}
    rms = {k: float(np.sqrt(np.nanmean((meas[held][..., i] - out_ho[..., i]) ** 2)))
           for i, k in enumerate(names)}
    validation = {"y_rms": rms["y"], "p1_rms": rms["p1"], "p2_rms": rms["p2"],
                  "y_noise_rms": noise["y"], "p_noise_rms": noise["p"],
                  "score": rms["y"] / max(noise["y"], 1e-300)}
    held_out = {"t": d["t"][idx[held]],
                "meas": {k: meas[held][..., i] for i, k in enumerate(names)},
                "sim": {k: out_ho[..., i] for i, k in enumerate(names)}}
    if not math.isfinite(validation["score"]):
        raise ValueError("the re-simulation of the fitted bench did not stay finite")
    validation["velocity_dither_rms"] = dither
    return FitResult(pfit, est, iv, start, residuals, validation, held_out, round(sh.nfev),
                     directional)

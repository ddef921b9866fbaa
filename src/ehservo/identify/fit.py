r"""Identification of a bench's parameters from a log of ``t, u, y, p1, p2``.

The route (the issue's suggestion, chosen because the model's structure makes the start
cheap and the refinement honest):

1. **Equation error** (linear least squares, the start). With the velocity v and the
   acceleration a of the position estimated by the toolkit's Kalman differentiator run
   forwards and backwards (:func:`ehservo.differentiators.differentiate`, ``"kalman"``; the
   two passes averaged, so the estimates have no lag), the pressures and their rates
   smoothed by a zero-phase Butterworth filter, and the spool opening reconstructed from the
   logged input through the known play and spool model, the pressure equations

       V1 p1' / beta + A1 v + Q_L = R_t chi_1 (x - nb) + k (pP + pT - 2 p1)
       V2 p2' / beta - A2 v - Q_L = -R_t chi_2 (x - nb) - k (2 p2 - pP - pT)

   are linear in ``(1/beta, R_t, R_t nb, k)`` (``R_t = n_valves R``, ``k = n_valves
   K_c0``, ``x`` the opening without null bias) and the force balance
   ``A1 p1 - A2 p2 + M g_y - M a = F_C T + (F_S - F_C) E T + b v`` (``T = tanh(v /
   v_tanh)``, ``E = exp(-|v| / v_s)``) is linear in ``(F_C, F_S - F_C, b)``. The
   regressors carry the estimates' noise, so these values are biased (``p1'`` noise makes
   beta come out high); they only start step 2.
2. **Output error** (:func:`scipy.optimize.least_squares`): the plant
   (:func:`ehservo.plant.advance`, the simulator's own model) re-simulated from the logged
   input over short windows (multiple shooting: each window starts from the smoothed
   measured state, so the integrating position cannot drift away over the log), the
   residuals being the measured position and pressures less the re-simulated ones, each
   over its noise level. Every fourth window is held out for validation.

The 95 % intervals are ``1.96`` standard deviations: for the output-error parameters the
cluster-robust (sandwich) covariance ``(J^T J)^-1 (sum_w g_w g_w^T) (J^T J)^-1`` at the
optimum, ``g_w = J_w^T r_w`` the gradient of window w's residuals (one window's residuals are
correlated through its initial state); for the friction the least-squares covariance inflated
by the residuals' lag-1 autocorrelation rho, ``(1 + rho) / (1 - rho)``. They describe the
noise, not a bias of the model or of the estimated initial states: measured coverage in
``benchmarks/identify_acceptance.py``.

Only the log's five columns are read.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from ..plant import BenchParams, SpoolPlay
from ._kernels import spool_run, windows_run

__all__ = ["FITTABLE", "LOG_COLUMNS", "FitResult", "fit"]

#: parameters :func:`fit` can estimate (BenchParams fields)
FITTABLE = ("R", "null_bias", "K_c0", "beta", "F_C", "F_S", "b")
#: the log's columns: time [s], valve input [-], position [m], pressures [Pa]
LOG_COLUMNS = ("t", "u", "y", "p1", "p2")
_SCALES = {"R": 1e-7, "null_bias": 1e-3, "K_c0": 1e-13, "beta": 1e9, "F_C": 10.0,
           "F_S": 10.0, "b": 100.0}
_UNITS = {"R": "m^3 s^-1 Pa^-1/2", "null_bias": "-", "K_c0": "m^3 s^-1 Pa^-1", "beta": "Pa",
          "F_C": "N", "F_S": "N", "b": "N s/m"}


def _columns(log):
    out = {}
    for name in LOG_COLUMNS:
        try:
            val = log[name]
        except (KeyError, IndexError, TypeError):
            val = getattr(log, name, None)
        if val is None:
            raise ValueError(f"log has no column {name!r} (needs {list(LOG_COLUMNS)})")
        a = np.asarray(val, dtype=np.float64)
        if a.ndim != 1:
            raise ValueError(f"log column {name!r} must be 1-D, got shape {a.shape}")
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise ValueError(f"log column {name!r} has non-finite values (first at row "
                             f"{bad[0]})")
        out[name] = a
    n = out["t"].size
    for name, a in out.items():
        if a.size != n:
            raise ValueError(f"log column {name!r} has {a.size} rows, column 't' {n}")
    if n < 2000:
        raise ValueError(f"log has {n} rows; identification needs at least 2000 (2 s at 1 kHz)")
    step = np.diff(out["t"])
    if np.any(step <= 0):
        k = int(np.flatnonzero(step <= 0)[0]) + 1
        raise ValueError(f"log column 't' must be strictly increasing (row {k})")
    dt = float(np.median(step))
    if np.max(np.abs(step - dt)) > 1e-3 * dt:
        raise ValueError("log column 't' must be evenly spaced (within 0.1 % of its median "
                         "step)")
    for name in ("u", "y", "p1", "p2"):
        if np.ptp(out[name]) == 0.0:
            raise ValueError(f"log column {name!r} is constant: nothing to identify from it")
    return out, dt


def _check_against(d, kn):
    """The log in the bench's units and convention: the position within the stroke (from
    mid-stroke, as ``BenchParams``), the valve input within twice the rated one, each
    pressure's median between the plant's floor
    ``p_min`` and the supply ``pP`` (absolute Pa). A log from one end of the stroke, in mm or
    in bar would otherwise be fitted into a nonsense bench."""
    half = 0.5 * kn.l
    peak = float(np.max(np.abs(d["y"])))
    if peak > half + 0.01 * kn.l:
        raise ValueError(f"log column 'y' reaches |y| = {peak:.4g} m, beyond the stroke "
                         f"(+-{half:.4g} m from mid-stroke, known l = {kn.l:g} m): the "
                         "position must be in m from mid-stroke (not from one end, not in mm)")
    u_peak = float(np.max(np.abs(d["u"])))
    if u_peak > 2.0:  # the valve saturates at +-1 (rated): twice that is another unit
        raise ValueError(f"log column 'u' reaches |u| = {u_peak:.4g}: the valve input must "
                         "be a fraction of the rated input (+-1 = rated, the model saturates "
                         "there), not %, mA or V")
    for name in ("p1", "p2"):
        med = float(np.median(d[name]))
        if not kn.p_min <= med <= kn.pP:
            raise ValueError(f"log column {name!r} has a median of {med:.4g}, outside "
                             f"[{kn.p_min:g}, {kn.pP:g}] Pa (known p_min .. pP): the "
                             "pressures must be absolute, in Pa (not bar, not gauge)")


def _known(known):
    if known is None:
        return BenchParams()
    if isinstance(known, BenchParams):
        return known
    if isinstance(known, dict):
        names = {f.name for f in fields(BenchParams)}
        bad = sorted(set(known) - names)
        if bad:
            raise ValueError(f"known has unknown key(s) {bad} (BenchParams fields)")
        return BenchParams(**known)
    raise ValueError(f"known must be a BenchParams, a dict of its fields or None, got "
                     f"{type(known).__name__}")


def _kalman_zero_phase(x, dt, order):
    """Forward-backward average of the toolkit's Kalman differentiator (no lag)."""
    from ..differentiators import differentiate

    d1 = np.diff(x, 2)
    r = max(float(np.median(np.abs(d1))) / 0.6745, 1e-30) ** 2 / 6.0  # white-noise level
    kw = {"q": 1e5 * (np.std(x) / 0.05) ** 2 if order else 1.0, "r": r}
    zf = differentiate(x, dt, method="kalman", order=2, **kw)
    zb = differentiate(x[::-1], dt, method="kalman", order=2, **kw)[::-1]
    return 0.5 * (zf[:, 0] + zb[:, 0]), 0.5 * (zf[:, 1] - zb[:, 1]), 0.5 * (zf[:, 2] + zb[:, 2])


def _lowpass(x, dt, fc):
    from scipy.signal import butter, sosfiltfilt

    sos = butter(4, min(fc * 2.0 * dt, 0.95), output="sos")
    return sosfiltfilt(sos, x)


def _chi(p1, p2, pP, pT, xs):
    pos = xs >= 0
    c1 = np.sqrt(np.abs(np.where(pos, pP - p1, p1 - pT)))
    c2 = np.sqrt(np.abs(np.where(pos, p2 - pT, pP - p2)))
    return c1, c2


def _equation_error(d, dt, kn, sig):
    """Linear least-squares start of the pressure equations (module docstring, step 1)."""
    A1, A2 = kn.A1, kn.A2
    y, v = sig["y"], sig["v"]
    p1, p2 = sig["p1"], sig["p2"]
    dp1, dp2 = np.gradient(p1, dt), np.gradient(p2, dt)
    V1, V2 = kn.volumes(y)
    ps = kn.pP + kn.pT
    x = sig["x0"]  # opening without null bias
    ok = ((p1 > kn.p_min + 2e5) & (p1 < kn.pP - 2e5) & (p2 > kn.p_min + 2e5)
          & (p2 < kn.pP - 2e5) & (np.abs(x) < 0.95))
    ok[:200] = ok[-200:] = False
    ql = kn.C_leak * (p1 - p2)
    nb = 0.0
    for _ in range(3):  # the branch of eq. (10) follows the opening's sign
        c1, c2 = _chi(p1, p2, kn.pP, kn.pT, x - nb)
        X = np.vstack([np.column_stack([V1 * dp1, -c1 * x, c1, -(ps - 2 * p1)]),
                       np.column_stack([V2 * dp2, c2 * x, -c2, (2 * p2 - ps)])])
        rhs = np.concatenate([-A1 * v - ql, A2 * v + ql])
        m = np.concatenate([ok, ok])
        th = np.linalg.lstsq(X[m], rhs[m], rcond=None)[0]
        nb = th[2] / th[1] if th[1] > 0 else 0.0
    inv_beta, rt, _, k = th
    n = kn.n_valves
    # the valve gain per flow direction (opening > 0: chamber 1 fed, extending), a check of
    # the symmetric valve the plant assumes
    pos = np.concatenate([x - nb >= 0, x - nb >= 0])
    Xd = np.column_stack([X[:, 0], X[:, 1] * pos, X[:, 1] * ~pos, X[:, 2] * pos,
                          X[:, 2] * ~pos, X[:, 3]])
    thd = np.linalg.lstsq(Xd[m], rhs[m], rcond=None)[0]
    return {"R": max(rt / n, 1e-12), "null_bias": float(np.clip(nb, -0.2, 0.2)),
            "K_c0": max(k / n, 0.0), "beta": 1.0 / inv_beta if inv_beta > 0 else kn.beta,
            "R_extend": thd[1] / n, "R_retract": thd[2] / n}


def _friction(d, dt, kn, sig, names):
    """Friction from the quasi-static force balance (module docstring): estimates of the
    fitted ``names`` among F_C, F_S, b, their covariance, and the velocity dither RMS."""
    from scipy.optimize import minimize_scalar
    from scipy.special import erf

    fc = 20.0  # [Hz] the force balance low-passed: what is left of a is quasi-static
    p1, p2 = _lowpass(d["p1"], dt, fc), _lowpass(d["p2"], dt, fc)
    v, a = _lowpass(sig["v"], dt, fc), _lowpass(sig["a"], dt, fc)
    rhs = kn.A1 * p1 - kn.A2 * p2 + kn.M * kn.g_y - kn.M * a
    m = (np.abs(a) < 1.0) & (np.abs(sig["y"]) < 0.5 * kn.l - 1e-3)
    m[:300] = m[-300:] = False
    E = np.exp(-np.abs(v) / kn.v_s)

    def solve(log_sigma):
        sg = math.exp(log_sigma)
        T = erf(v / (math.sqrt(2.0) * math.hypot(sg, kn.v_tanh)))
        cols = {"F_C": T - E * T, "F_S": E * T, "b": v}
        r = rhs.copy()
        for k in ("F_C", "F_S", "b"):
            if k not in names:
                r -= getattr(kn, k) * cols[k]
        X = np.column_stack([cols[k] for k in names])[m]
        c = np.linalg.lstsq(X, r[m], rcond=None)[0]
        e = r[m] - X @ c
        return c, e, X

    opt = minimize_scalar(lambda ls: float(np.sum(solve(ls)[1] ** 2)),
                          bounds=(math.log(1e-5), math.log(0.05)), method="bounded",
                          options={"xatol": 1e-3})
    c, e, X = solve(opt.x)
    rho = float(np.sum(e[1:] * e[:-1]) / max(np.sum(e * e), 1e-300))
    rho = min(max(rho, 0.0), 0.999)
    s2 = float(e @ e) / max(e.size - len(names), 1)
    cov = np.linalg.pinv(X.T @ X) * s2 * (1 + rho) / (1 - rho)
    return {k: float(max(c[i], 0.0)) for i, k in enumerate(names)}, cov, math.exp(opt.x)


@dataclass
class FitResult:
    """What :func:`fit` found.

    Attributes
    ----------
    params : BenchParams
        The fitted bench (the known fields, the fitted ones, defaults elsewhere).
    estimates : dict
        Fitted name -> value (SI, units in ``UNITS``).
    intervals : dict
        Fitted name -> (low, high), the 95 % interval.
    start : dict
        Fitted name -> the equation-error value that started the refinement.
    residuals : dict
        ``"y"`` [m], ``"p1"``, ``"p2"`` [Pa]: measured less re-simulated, training windows,
        shape (n_windows, window).
    validation : dict
        Held-out windows: ``y_rms`` [m], ``p1_rms``, ``p2_rms`` [Pa], the noise levels
        ``y_noise_rms`` [m], ``p_noise_rms`` [Pa] estimated from the log, and
        ``score = y_rms / y_noise_rms``, and ``velocity_dither_rms`` [m/s] (the friction
        fit's unseen velocity dither).
    held_out : dict
        ``t`` [s] and ``meas``, ``sim`` (``y``, ``p1``, ``p2``) of the held-out windows.
    nfev : int
        Model evaluations of the output-error stage.
    directional : dict
        Equation-error valve gain per flow direction, ``R_extend`` and ``R_retract``
        [m^3 s^-1 Pa^-1/2] (opening > 0 and < 0): the plant has one R; a large difference
        says the valve is not symmetric (the report prints both).
    """

    params: BenchParams
    estimates: dict
    intervals: dict
    start: dict
    residuals: dict
    validation: dict
    held_out: dict
    nfev: int
    directional: dict
    UNITS = _UNITS

    def bench_toml(self):
        """The fitted bench as a ``[plant]`` table (what ``ehservo run --params`` reads)."""
        lines = ["# fitted by ehservo identify (SI units)", "[plant]"]
        for f in fields(BenchParams):
            v = getattr(self.params, f.name)
            lines.append(f"{f.name} = {int(v) if f.name == 'n_valves' else repr(float(v))}")
        return "\n".join(lines) + "\n"

    def report(self):
        """A Markdown report: the estimates, intervals, starts, validation."""
        rows = ["| parameter | estimate | 95 % interval | equation-error start | unit |",
                "|---|---|---|---|---|"]
        for k, v in self.estimates.items():
            lo, hi = self.intervals[k]
            rows.append(f"| {k} | {v:.6g} | [{lo:.6g}, {hi:.6g}] | {self.start[k]:.6g} | "
                        f"{_UNITS[k]} |")
        va = self.validation
        return "\n".join([
            "# Identification report", "",
            "Equation-error start, then output-error refinement over re-simulated windows "
            "(ehservo.identify.fit).", "", *rows, "",
            "## Held-out validation", "",
            f"- position RMS error {va['y_rms'] * 1e6:.3g} um against a sensor noise RMS of "
            f"{va['y_noise_rms'] * 1e6:.3g} um: score {va['score']:.3g}",
            f"- pressure RMS errors {va['p1_rms'] / 1e5:.4g} bar, {va['p2_rms'] / 1e5:.4g} bar "
            f"(noise {va['p_noise_rms'] / 1e5:.3g} bar)",
            f"- {self.nfev} model evaluations", "",
            "## Valve gain per flow direction (equation error)", "",
            f"- extending (opening > 0): R = {self.directional['R_extend']:.6g}, retracting: "
            f"R = {self.directional['R_retract']:.6g} m^3 s^-1 Pa^-1/2 (ratio "
            f"{self.directional['R_extend'] / self.directional['R_retract']:.4g}); the "
            "model has one R (a symmetric valve): a ratio far from 1 says it is not", "",
            "Figure: fit.png (measured against re-simulated position and pressures on "
            "held-out windows).", ""])

    def plot(self, path):
        """Measured against re-simulated position and pressures on a few held-out windows."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        h = self.held_out
        fig, ax = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
        for j in np.linspace(0, h["t"].shape[0] - 1, min(6, h["t"].shape[0])).astype(int):
            for i, (k, s) in enumerate((("y", 1e3), ("p1", 1e-5), ("p2", 1e-5))):
                ax[i].plot(h["t"][j], h["meas"][k][j] * s, "k.", ms=1)
                ax[i].plot(h["t"][j], h["sim"][k][j] * s, "r-", lw=1)
        for i, lab in enumerate(("y [mm]", "p1 [bar]", "p2 [bar]")):
            ax[i].set_ylabel(lab)
        ax[-1].set_xlabel("t [s] (held-out windows; black measured, red re-simulated)")
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)

    def write(self, out_dir):
        """bench.toml, report.md and fit.png into ``out_dir``, replaced together (atomic)."""
        from ..io.atomic import atomic_output_dir

        with atomic_output_dir(out_dir, members=("bench.toml", "report.md", "fit.png"),
                               what="out_dir") as tmp:
            (tmp / "bench.toml").write_text(self.bench_toml())
            (tmp / "report.md").write_text(self.report())
            self.plot(tmp / "fit.png")


def fit(log, known=None, fit=FITTABLE, *, window=0.1, burn_in=0.02, max_nfev=40, n_sub=4):
    """Estimate a bench's parameters from a log (module docstring for the method).

    Parameters
    ----------
    log : mapping or object
        Columns ``t`` [s] (evenly spaced), ``u`` [fraction of rated input], ``y`` [m],
        ``p1``, ``p2`` [Pa, absolute], by key (dict, DataFrame, npz) or attribute.
    known : BenchParams | dict | None
        What is known of the bench (areas ``S`` and ``area_ratio``, stroke, mass, supply
        and tank pressures, dead volume, valves, spool data, ``hysteresis``...); fields not
        given take ``BenchParams()``'s values. The fitted fields' values here are ignored.
    fit : tuple of str
        Fields to estimate, among :data:`FITTABLE`.
    window : float
        Length of the re-simulated windows [s].
    burn_in : float
        Start of each window left out of the residuals [s] (the transient of its
        estimated initial state).
    max_nfev : int
        Most model evaluations of the refinement.
    n_sub : int
        Minimum RK4 sub-steps per tick of the re-simulation.

    Returns
    -------
    FitResult
    """
    from scipy.optimize import least_squares

    d, dt = _columns(log)
    kn = _known(known)
    _check_against(d, kn)
    fit = tuple(dict.fromkeys(fit))  # a name given twice is one parameter, not two
    bad = [f for f in fit if f not in FITTABLE]
    if bad or not fit:
        raise ValueError(f"fit must name some of {list(FITTABLE)}, got {list(fit)}")
    if not (isinstance(window, (int, float)) and 10 * dt <= window <= 10.0):
        raise ValueError(f"window must be in [10 dt, 10 s], got {window!r}")
    # ---- signals: smoothed state, spool command through the known play --------------------
    ys, v, a = _kalman_zero_phase(d["y"], dt, 2)
    sig = {"y": ys, "v": v, "a": a, "p1": _lowpass(d["p1"], dt, 150.0),
           "p2": _lowpass(d["p2"], dt, 150.0)}
    w = SpoolPlay(kn).run(d["u"])
    sp0 = np.empty((w.size, 2))
    spool_run(w, dt, replace(kn, null_bias=0.0).to_array(), sp0)
    sig["x0"] = sp0[:, 0]
    noise = {"y": float(np.sqrt(np.mean((d["y"] - ys) ** 2))),
             "p": float(np.sqrt(0.5 * np.mean((d["p1"] - sig["p1"]) ** 2
                                              + (d["p2"] - sig["p2"]) ** 2)))}
    hyd = tuple(k for k in fit if k not in ("F_C", "F_S", "b"))
    fric = tuple(k for k in fit if k in ("F_C", "F_S", "b"))
    f_est, f_cov, dither = _friction(d, dt, kn, sig, fric) if fric else ({}, None, 0.0)
    kn = replace(kn, **f_est)  # friction settled before the hydraulic refinement
    start = _equation_error(d, dt, kn, sig)
    # the bulk modulus and the centre leakage rest on the pressure rates, whose noise
    # biases their equation-error values (errors in variables): they start from `known`
    # unless that is far from them (a factor of 3)
    for k in ("beta", "K_c0"):
        ref = getattr(kn, k)
        if ref > 0 and not (ref / 3 <= start[k] <= 3 * ref):
            start[k] = ref
    directional = {k: float(start[k]) for k in ("R_extend", "R_retract")}
    start = {k: start[k] for k in hyd}
    if not hyd:
        raise ValueError("fit needs at least one of R, null_bias, K_c0, beta (the friction "
                         "alone has no output-error stage)")
    # ---- windows ---------------------------------------------------------------------------
    W = int(round(window / dt))
    B = int(round(burn_in / dt))
    if not 0 <= B < W:
        raise ValueError(f"burn_in must be in [0, window), got {burn_in!r}")
    starts = np.arange(1, d["t"].size - W - 1, W)
    held = np.arange(starts.size) % 4 == 3
    idx = starts[:, None] + 1 + np.arange(W)[None, :]
    meas = {k: d[k][idx] for k in ("y", "p1", "p2")}
    sy, spr = max(noise["y"], 1e-7), max(noise["p"], 10.0)

    def params_of(z):
        return replace(kn, **{k: float(z[i] * _SCALES[k]) for i, k in enumerate(hyd)})

    def simulate(p, sel):
        arr = p.to_array()
        sp = np.empty((w.size, 2))
        spool_run(w, dt, arr, sp)
        st = starts[sel]
        x0 = np.column_stack([ys[st], v[st], sig["p1"][st], sig["p2"][st], sp[st, 0],
                              sp[st, 1]])
        out = np.empty((st.size, W, 3))
        windows_run(st, W, x0, w, dt, n_sub, arr, out)
        return out

    train = ~held

    def resid(z):
        try:
            p = params_of(z)
        except ValueError:
            return np.full(3 * train.sum() * (W - B), 1e3)
        out = simulate(p, train)[:, B:]
        r = np.concatenate([((meas["y"][train][:, B:] - out[..., 0]) / sy).ravel(),
                            ((meas["p1"][train][:, B:] - out[..., 1]) / spr).ravel(),
                            ((meas["p2"][train][:, B:] - out[..., 2]) / spr).ravel()])
        return np.where(np.isfinite(r), r, 1e3)

    z0 = np.array([start[k] / _SCALES[k] for k in hyd])
    lo = np.array([-0.25 / _SCALES[k] if k == "null_bias" else 0.0 for k in hyd])
    hi = np.array([0.25 / _SCALES[k] if k == "null_bias" else np.inf for k in hyd])
    lo[[i for i, k in enumerate(hyd) if k in ("R", "beta")]] = 1e-3
    z0 = np.clip(z0, lo + 1e-9, np.where(np.isfinite(hi), hi - 1e-9, np.inf))
    if "beta" in hyd:  # the bulk modulus' cost has local minima (the hydraulic mode's
        # phase): start it from the best of a scan over a factor of 2 either way
        ib = hyd.index("beta")
        scan = z0[ib] * np.geomspace(0.5, 2.0, 11)

        def cost_beta(zb):
            zz = z0.copy()
            zz[ib] = zb
            r_ = resid(zz)
            return float(r_ @ r_)

        z0[ib] = scan[int(np.argmin([cost_beta(zb) for zb in scan]))]
    res = least_squares(resid, z0, bounds=(lo, hi), method="trf", x_scale="jac",
                        max_nfev=max_nfev, diff_step=1e-3)
    z = res.x
    J, r = res.jac, res.fun
    # cluster-robust (sandwich) covariance, one cluster per window: the residuals of a
    # window are correlated (its initial state's error runs through all of them)
    nw = int(train.sum())
    Jc = J.reshape(3, nw, W - B, -1)
    rc = r.reshape(3, nw, W - B)
    g = np.einsum("cwkn,cwk->wn", Jc, rc)
    bread = np.linalg.pinv(J.T @ J)
    cov = bread @ (g.T @ g) @ bread * nw / max(nw - z.size, 1)
    sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
    est = {k: float(z[i] * _SCALES[k]) for i, k in enumerate(hyd)}
    iv = {k: (est[k] - 1.96 * sd[i] * _SCALES[k], est[k] + 1.96 * sd[i] * _SCALES[k])
          for i, k in enumerate(hyd)}
    fsd = np.sqrt(np.maximum(np.diag(f_cov), 0.0)) if fric else []
    for i, k in enumerate(fric):
        est[k] = f_est[k]
        iv[k] = (f_est[k] - 1.96 * fsd[i], f_est[k] + 1.96 * fsd[i])
        start[k] = f_est[k]
    est = {k: est[k] for k in fit}
    pfit = params_of(z)
    out_tr = simulate(pfit, train)
    out_ho = simulate(pfit, held)
    residuals = {k: meas[k][train] - out_tr[..., i] for i, k in enumerate(("y", "p1", "p2"))}
    ho = {k: meas[k][held] - out_ho[..., i] for i, k in enumerate(("y", "p1", "p2"))}
    rms = {k: float(np.sqrt(np.nanmean(v_ ** 2))) for k, v_ in ho.items()}
    validation = {"y_rms": rms["y"], "p1_rms": rms["p1"], "p2_rms": rms["p2"],
                  "y_noise_rms": noise["y"], "p_noise_rms": noise["p"],
                  "score": rms["y"] / max(noise["y"], 1e-300)}
    held_out = {"t": d["t"][idx[held]],
                "meas": {k: meas[k][held] for k in meas},
                "sim": {k: out_ho[..., i] for i, k in enumerate(("y", "p1", "p2"))}}
    if not math.isfinite(validation["score"]):
        raise ValueError("the re-simulation of the fitted bench did not stay finite")
    validation["velocity_dither_rms"] = dither
    return FitResult(pfit, est, iv, start, residuals, validation, held_out, int(res.nfev),
                     directional)

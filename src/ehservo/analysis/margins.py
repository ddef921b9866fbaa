r"""Stability margins of the sampled closed loop, broken at the valve input.

The loop of :func:`ehservo.simulate` linearised at rest at ``y0`` (the same linearisation as
:func:`~ehservo.analysis.error_sensitivity`: the bench's states ``[y, v, a, xs, vs]`` with the
1 kHz spool, the law differentiated numerically in its inputs, exact states), sampled with a
zero-order hold at the loop's period ``dt``, with ``delay`` whole samples of computation delay
between the law's output and the valve. Broken at the valve input, the loop transfer function
(negative-feedback convention, closed loop ``1 / (1 + L)``) is::

    L(z) = -K (zI - Phi)^-1 Gamma z^-delay

with K the law's slopes ``du/dx`` and (Phi, Gamma) the ZOH bench. From its frequency response
on the unit circle ``z = exp(j 2 pi f dt)``, 0 < f < 1 / (2 dt):

- gain margin [dB]: ``-20 log10 |L|`` at the phase crossover (L real and negative) whose gain
  change brings a closed-loop pole to the unit circle first (the smallest factor > 1 for a
  stable loop; for an unstable loop the crossing nearest |L| = 1, usually negative in dB
  but not always: eq. (16) with the fastest order-5 filter of the ``auto`` bank inside gives
  +1.77 dB, the edge of a narrow stable window around 1.23 times its gain, so read the
  stability from ``pole_radius``);
- phase margin [deg]: ``180 + arg L`` at the gain crossover |L| = 1 (smallest magnitude);
- modulus margin: ``min |1 + L|`` (the distance from the Nyquist curve to -1; >= 0.5 keeps the
  sensitivity peak below 6 dB);
- the largest closed-loop pole radius ``max |eig(Phi_cl)|`` (< 1: stable).

Model errors: the law is built on ``model_params`` (the controller's design model; default
``design_params(plant_params)``), the loop on ``plant_params``: a model valve gain
``R_m = 0.8 R`` makes a law that divides by g3 put out ``R / R_m`` times the input it should,
which scales L by 1.25. The adaptive law is linearised with its estimates frozen at their
initial values (the adaptation is orders of magnitude slower than this loop); integral
action is left out (it only adds a slow pole near z = 1).

With ``differentiator=`` a linear estimator (central, Kalman, one filter of the ``auto``
bank) sits inside the loop: (Phi, Gamma) then also carry its states, fed the measured
position, and K reads its estimates instead of the true v and a (the same blocks as
``error_sensitivity(differentiator=...)``, :mod:`ehservo.analysis._estimators`).
"""

from __future__ import annotations

import math

import numpy as np

from ..plant import BenchParams
from .sensitivity import _plant_yva_spool, law_gains, state_feedback

__all__ = ["margins", "margins_table"]

#: keys of the dict :func:`margins` returns, with units
MARGIN_KEYS = {"gain_margin_db": "dB", "phase_margin_deg": "deg", "gain_margin_hz": "Hz",
               "phase_margin_hz": "Hz", "modulus_margin": "-", "pole_radius": "-"}


def _loop(controller, y0, plant, model, delay, dt, options, dry_friction, differentiator=None):
    """(A_o, B_o, C_o) of the discrete loop transfer function L (module docstring), with the
    estimator's states after the bench's when ``differentiator`` is not None."""
    import control

    from ..simulation import controllers as _ctrl

    law = _ctrl.make(controller, plant, model, options).law
    g = law_gains(law, y0, None, plant)
    A, B, _ = _plant_yva_spool(plant, float(y0), dry_friction)
    n = A.shape[0]
    K = state_feedback(g, plant, n, dry_friction)  # the single rod's pressures included
    d = control.c2d(control.ss(A, B, np.eye(n), np.zeros((n, 1))), dt, method="zoh")
    Phi, Gam = np.asarray(d.A), np.asarray(d.B)[:, 0]
    if differentiator is not None:
        from ._estimators import open_loop_with_estimator

        Phi, Gam, U, _, _ = open_loop_with_estimator(Phi, Gam[:, None], K, g, differentiator,
                                                     dt)
        K = U  # u = K s: the same convention as the bench-only K
        n = Phi.shape[0]
    m = n + delay
    Ao = np.zeros((m, m))
    Bo = np.zeros(m)
    Ao[:n, :n] = Phi
    if delay == 0:
        Bo[:n] = Gam
    else:
        Ao[:n, m - 1] = Gam  # the oldest command drives the bench
        Bo[n] = 1.0
        for i in range(1, delay):
            Ao[n + i, n + i - 1] = 1.0
    Co = np.zeros(m)
    Co[:n] = -K
    return Ao, Bo, Co


def _freq(Ao, Bo, Co, w):
    """L(exp(j w)) for w [rad/sample], shape (len(w),)."""
    m = Ao.shape[0]
    z = np.exp(1j * np.asarray(w))
    M = z[:, None, None] * np.eye(m)[None] - Ao[None]
    x = np.linalg.solve(M, np.broadcast_to(Bo, (len(z), m))[..., None])[..., 0]
    return x @ Co


def _refine(f, a, b):
    """Root of the real function f on [a, b] (sign change), Brent's method."""
    from scipy.optimize import brentq

    fa, fb = f(a), f(b)
    if fa == 0.0:
        return a
    if fb == 0.0 or (fa < 0) == (fb < 0):
        return b
    return brentq(f, a, b, xtol=1e-15, rtol=4 * np.finfo(float).eps)


def margins(controller, y0, *, plant_params=None, model_params=None, delay=0, dt=1e-3,
            controller_options=None, dry_friction=False, n_freq=20000, differentiator=None):
    """Gain, phase and modulus margins of the sampled loop at rest at ``y0`` (module docstring).

    Parameters
    ----------
    controller : str or object
        A registered controller name or object (as for :func:`ehservo.simulate`).
    y0 : float
        Position of rest from mid-stroke [m].
    plant_params : BenchParams or None
        The bench (default: the paper's).
    model_params : BenchParams or None
        The controller's design model (default: ``design_params(plant_params)``).
    delay : int
        Computation delay [samples], >= 0 (``simulate(delay=True)`` is 1).
    dt : float
        Loop period [s], > 0.
    controller_options : dict or None
        Options of the controller's builder.
    dry_friction : bool
        Include the presliding slope of the dry friction in the bench's damping (default
        False: the piston moving faster than v_tanh).
    n_freq : int
        Points of the frequency grid (log-spaced up to the Nyquist frequency).
    differentiator : str, Differentiator or None
        None (default): the law reads the true v and a. Otherwise a linear estimator put
        inside the loop (fed the measured position, its estimates read by the law), as
        :func:`~ehservo.analysis.error_sensitivity` takes it: ``"central"``, a
        ``CentralDifference`` of order 2, a ``KalmanDifferentiator`` / ``Kalman`` object, or
        one filter of the ``auto`` bank (``AutoKalman(dt).bank_filter(i)``); its period must
        be ``dt``. The margins then say whether (and by how much) that estimator
        destabilises the law.

    Returns
    -------
    dict
        ``gain_margin_db`` [dB], ``phase_margin_deg`` [deg], ``gain_margin_hz`` and
        ``phase_margin_hz`` (their frequencies [Hz]; NaN where there is no crossover),
        ``modulus_margin`` [-], ``pole_radius`` [-] (largest closed-loop pole modulus).
    """
    plant = BenchParams() if plant_params is None else plant_params
    if not isinstance(plant, BenchParams):
        raise TypeError("plant_params must be a BenchParams or None")
    if model_params is not None and not isinstance(model_params, BenchParams):
        raise TypeError("model_params must be a BenchParams or None")
    if isinstance(delay, bool) or not isinstance(delay, (int, np.integer)) or delay < 0:
        raise ValueError(f"delay must be an integer number of samples >= 0, got {delay!r}")
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive period [s], got {dt!r}")
    Ao, Bo, Co = _loop(controller, y0, plant, model_params, int(delay), float(dt),
                       controller_options, dry_friction, differentiator)
    radius = float(np.max(np.abs(np.linalg.eigvals(Ao - np.outer(Bo, Co)))))
    w = np.pi * np.logspace(-5, 0, n_freq)[:-1]  # rad/sample, below Nyquist
    L = _freq(Ao, Bo, Co, w)

    def at(x):
        return complex(_freq(Ao, Bo, Co, np.array([x]))[0])

    to_hz = 1.0 / (2.0 * np.pi * dt)
    # phase crossovers: Im L changes sign with Re L < 0
    cand = []
    for i in np.flatnonzero(np.sign(L.imag[:-1]) != np.sign(L.imag[1:])):
        if L.real[i] < 0 or L.real[i + 1] < 0:
            x = _refine(lambda q: at(q).imag, w[i], w[i + 1])
            lv = at(x)
            if lv.real < 0:
                cand.append((1.0 / abs(lv), x))
    if cand:
        if radius < 1.0:
            up = [c for c in cand if c[0] > 1.0]
            k, wk = min(up) if up else min(cand, key=lambda c: abs(math.log(c[0])))
        else:
            k, wk = min(cand, key=lambda c: abs(math.log(c[0])))
        gm, f_gm = 20.0 * math.log10(k), wk * to_hz
    else:
        gm, f_gm = math.inf, math.nan
    # gain crossovers |L| = 1
    mag = np.abs(L) - 1.0
    pms = []
    for i in np.flatnonzero(np.sign(mag[:-1]) != np.sign(mag[1:])):
        x = _refine(lambda q: abs(at(q)) - 1.0, w[i], w[i + 1])
        ph = math.degrees(np.angle(at(x)))
        pms.append((((ph + 180.0) + 180.0) % 360.0 - 180.0, x))
    if pms:
        pm, wp = min(pms, key=lambda c: abs(c[0]))
        f_pm = wp * to_hz
    else:
        pm, f_pm = math.inf, math.nan
    return {"gain_margin_db": gm, "phase_margin_deg": pm, "gain_margin_hz": f_gm,
            "phase_margin_hz": f_pm, "modulus_margin": float(np.min(np.abs(1.0 + L))),
            "pole_radius": radius}


def margins_table(controller, positions=(-0.15, -0.1, 0.0, 0.1, 0.15), errors=None, *,
                  plant_params=None, delays=(0, 1), dt=1e-3, controller_options=None):
    """:func:`margins` over a grid of positions, model errors and delays, as a DataFrame.

    Parameters
    ----------
    controller : str or object
        As for :func:`margins`.
    positions : sequence of float
        Positions of rest y0 [m].
    errors : dict or None
        Name -> dict of design-model field ratios (model value over the bench's), e.g.
        ``{"R_m = 0.8 R": {"R": 0.8}}``; None: the nominal model and each of R, beta at
        0.8 and 1.2.
    plant_params : BenchParams or None
        The bench.
    delays : sequence of int
        Computation delays [samples].
    dt : float
        Loop period [s].
    controller_options : dict or None
        Options of the controller's builder.

    Returns
    -------
    pandas.DataFrame
        One row per (error, y0, delay): columns ``error``, ``y0_m``, ``delay`` and the keys of
        :func:`margins`.
    """
    import pandas as pd

    from ..control import design_params

    plant = BenchParams() if plant_params is None else plant_params
    if errors is None:
        errors = {"nominal": {}}
        for f in ("R", "beta"):
            for r in (0.8, 1.2):
                errors[f"{f}_m = {r} {f}"] = {f: r}
    rows = []
    base = design_params(plant)
    for name, ratios in errors.items():
        model = base.replace(**{k: getattr(base, k) * v for k, v in ratios.items()})
        for y0 in positions:
            for d in delays:
                m = margins(controller, float(y0), plant_params=plant, model_params=model,
                            delay=d, dt=dt, controller_options=controller_options)
                rows.append({"error": name, "y0_m": float(y0), "delay": int(d), **m})
    return pd.DataFrame(rows)

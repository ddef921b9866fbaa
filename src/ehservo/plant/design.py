"""Design model of the controllers, eqs. (10), (12)-(14), (19)-(20), and its linearisation.

The controller's model has the state ``X = [y, v, a]`` (m, m/s, m/s^2) and
``a' = f3(X) + g3(X) u`` (eq. (12)); chamber pressures (and pP, pT) enter as measured
inputs. It is built from a parameter array that may differ from the simulated bench's
(``BenchParams(...).to_array()``), so tests can give the controller wrong parameters.
The design model uses the exact root of eq. (10), neglects the spool dynamics (as the paper
does), the end stops, and gravity (constant, it drops out of a').
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .hydraulics import chamber_volumes, friction_dry_slope
from .model import as_param_array, rest_state
from .params import (
    I_AR,
    I_B,
    I_BETA,
    I_CLEAK,
    I_KC0,
    I_M,
    I_NV,
    I_PP,
    I_PT,
    I_R,
    I_S,
    BenchParams,
)

__all__ = ["chi", "f3", "g3", "LinearModel", "linearize"]


@njit(cache=True, error_model="numpy")
def _sroot(d):
    return math.copysign(math.sqrt(abs(d)), d)


@njit(cache=True, error_model="numpy")
def chi_nb(p1, p2, pP, pT, u):
    """chi_1, chi_2 of eq. (10) [Pa^1/2]; ``gamma(u) = (1 + sign(u)) / 2`` with sign(0) = +1.

    Returns ``(chi_1, chi_2)`` such that ``Q1 = R chi_1 u`` (into chamber 1) and
    ``Q2 = R chi_2 u`` (out of chamber 2), eq. (9).
    """
    if u >= 0.0:
        return _sroot(pP - p1), _sroot(p2 - pT)
    return _sroot(p1 - pT), _sroot(pP - p2)


@njit(cache=True, error_model="numpy")
def f3_nb(y, v, a, p1, p2, p):
    """Drift term f3(X) [m/s^3] of eqs. (13)/(19), with friction opposing motion.

    ``f3 = -(b + h'(v)) a / M - S^2 beta / M (1/V1 + 1/V2) v
    - S beta C_leak / M (1/V1 + 1/V2) (p1 - p2)``: the friction derivative is
    ``hdot = h'(v) a`` (docs/paper-corrected.md); the last term (internal leakage) is not in
    the paper and vanishes for ``C_leak = 0``. With valve-centre leakage (``K_c0``, not in the
    paper) it adds ``S beta / M n K_c0 [(pP + pT - 2 p1) / V1 - (pP + pT - 2 p2) / V2]`` with
    the model's pP, pT (:func:`ehservo.plant.hydraulics.valve_centre_leakage`). Inputs:
    position y [m], velocity v [m/s], acceleration a [m/s^2], measured chamber pressures p1,
    p2 [Pa], parameter array p.

    Single rod (``area_ratio`` alpha, ``A2 = alpha S``; docs/single-rod.md, after Yao et al.
    2000): ``1/V2`` becomes ``alpha^2/V2`` in the stiffness, ``alpha/V2`` in the leakage
    terms: ``f3 = -(b + h') a / M - S^2 beta / M (1/V1 + alpha^2/V2) v - S beta C_leak / M
    (1/V1 + alpha/V2) (p1 - p2) + S beta / M n K_c0 [(pP + pT - 2 p1)/V1 - alpha (pP + pT -
    2 p2)/V2]`` (alpha = 1: the numbers above, bit for bit).
    """
    M = p[I_M]
    S = p[I_S]
    beta = p[I_BETA]
    ar = p[I_AR]
    v1, v2 = chamber_volumes(y, p)
    sig = 1.0 / v1 + ar * ar / v2
    sig1 = 1.0 / v1 + ar / v2
    hdot = friction_dry_slope(v, p) * a
    f = (-p[I_B] * a - hdot - S * S * beta * sig * v
         - S * beta * p[I_CLEAK] * sig1 * (p1 - p2)) / M
    if p[I_KC0] != 0.0:
        k = p[I_NV] * p[I_KC0]
        sp = p[I_PP] + p[I_PT]
        f += S * beta / M * k * ((sp - 2.0 * p1) / v1 - ar * (sp - 2.0 * p2) / v2)
    return f


@njit(cache=True, error_model="numpy")
def g3_nb(y, p1, p2, pP, pT, u, p):
    """Input gain g3(X) [m/s^3 per unit u] of eqs. (14)/(20): S beta / M (R chi_1/V1 + R chi_2/V2).

    ``R = n_valves * R_valve`` (the two valves in parallel); ``u`` only selects the branch of
    eq. (10) through sign(u). Inputs in m and Pa; parameter array p. Single rod
    (``area_ratio`` alpha): ``S beta / M R (chi_1/V1 + alpha chi_2/V2)`` (docs/single-rod.md).
    """
    v1, v2 = chamber_volumes(y, p)
    c1, c2 = chi_nb(p1, p2, pP, pT, u)
    rt = p[I_NV] * p[I_R]
    return p[I_S] * p[I_BETA] / p[I_M] * rt * (c1 / v1 + p[I_AR] * c2 / v2)


@njit(cache=True, error_model="numpy")
def _f3_loop(y, v, a, p1, p2, p, out):
    for i in range(out.shape[0]):
        out[i] = f3_nb(y[i], v[i], a[i], p1[i], p2[i], p)


@njit(cache=True, error_model="numpy")
def _g3_loop(y, p1, p2, pP, pT, u, p, out):
    for i in range(out.shape[0]):
        out[i] = g3_nb(y[i], p1[i], p2[i], pP[i], pT[i], u[i], p)


def _ret(out, shape):
    out = out.reshape(shape)
    return float(out) if out.ndim == 0 else out


def _split_X(X):
    X = np.asarray(X, dtype=np.float64)
    if X.shape[-1:] != (3,):
        raise ValueError(f"X must have last axis 3 ([y, v, a]), got shape {X.shape}")
    return X[..., 0], X[..., 1], X[..., 2]


def f3(X, p1, p2, params=None):
    """Python wrapper of :func:`f3_nb`, broadcasting.

    Parameters
    ----------
    X : array_like
        Shape (..., 3): ``[y, v, a]`` [m, m/s, m/s^2].
    p1 : array_like
        Measured chamber-1 pressure [Pa], broadcast against ``X[..., 0]``.
    p2 : array_like
        Measured chamber-2 pressure [Pa], broadcast against ``X[..., 0]``.
    params : BenchParams, dict, numpy.ndarray or None
        The controller's (possibly wrong) model; an array in ``BenchParams.to_array()``
        layout; None: the paper bench.

    Returns
    -------
    float or numpy.ndarray
        f3 [m/s^3], of shape ``X.shape[:-1]``.
    """
    y, v, a = _split_X(X)
    b = np.broadcast_arrays(y, v, a, np.asarray(p1, float), np.asarray(p2, float))
    shape = b[0].shape
    flat = [np.ascontiguousarray(z, dtype=np.float64).ravel() for z in b]
    out = np.empty(flat[0].shape[0])
    _f3_loop(*flat, as_param_array(params), out)
    return _ret(out, shape)


def g3(X, p1, p2, pP, pT, u=1.0, params=None):
    """Python wrapper of :func:`g3_nb`, broadcasting; ``X`` as in :func:`f3` (only y is used).

    ``pP``, ``pT`` are the measured supply and tank pressures [Pa]; ``u`` selects the branch
    of eq. (10) by its sign (default: u >= 0). Returns g3 [m/s^3 per unit u].
    """
    y = _split_X(X)[0]
    b = np.broadcast_arrays(y, *(np.asarray(z, float) for z in (p1, p2, pP, pT, u)))
    shape = b[0].shape
    flat = [np.ascontiguousarray(z, dtype=np.float64).ravel() for z in b]
    out = np.empty(flat[0].shape[0])
    _g3_loop(*flat, as_param_array(params), out)
    return _ret(out, shape)


def chi(p1, p2, pP, pT, u=1.0):
    """chi_1, chi_2 of eq. (10) [Pa^1/2] for scalar inputs (Python wrapper of :func:`chi_nb`)."""
    return chi_nb(float(p1), float(p2), float(pP), float(pT), float(u))


@dataclass(frozen=True)
class LinearModel:
    """Linear model ``x' = A x + B u``, ``y = C x + D u`` about an operating point.

    Attributes
    ----------
    A : numpy.ndarray
        Shape (n, n), state matrix of the deviation variables (SI units).
    B : numpy.ndarray
        Shape (n, 1), input matrix (per unit of the normalised input u).
    C : numpy.ndarray
        Shape (1, n), output matrix (output: position deviation [m]).
    D : numpy.ndarray
        Shape (1, 1), feedthrough (zero).
    state_names : tuple of str
        The state layout.
    x_op : numpy.ndarray
        Shape (6,), operating point as a full plant state ``[y, v, p1, p2, xs, vs]`` (SI).
    u_op : float
        Input holding the operating point [-] (0 without leakage and null bias).
    a1 : float
        Coefficient of y'' in the design model ``y''' = -a1 y'' - a2 y' + b0 u`` [1/s].
    a2 : float
        Coefficient of y' in the design model [1/s^2].
    b0 : float
        Input gain of the design model [m/s^3 per unit u].
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    state_names: tuple
    x_op: np.ndarray
    u_op: float
    a1: float
    a2: float
    b0: float

    def to_statespace(self):
        """The model as a ``control.StateSpace`` (needs python-control, imported lazily)."""
        try:
            import control
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ImportError("to_statespace() needs python-control: pip install control") from exc
        return control.ss(self.A, self.B, self.C, self.D, states=list(self.state_names),
                          inputs=["u"], outputs=["y"])


def linearize(params=None, *, y0=0.0, form="yva", include_valve=False, dry_friction=False,
              u_sign=1.0):
    """Linearise the actuator at ``(y0, v = 0, balanced pressures)``.

    Operating point: ``S (p1 - p2) = -M g_y`` (pressures hold gravity; a single rod:
    ``S (p1 - area_ratio p2) = -M g_y``, docs/single-rod.md),
    ``p1 + p2 = pP + pT`` (symmetric zero-lap valve at null), spool opening ``xs_op`` feeding
    the leakage, ``xs_op = (C_leak + n K_c0) (p1 - p2) / (R_tot chi_1)`` (exact on both
    chambers: chi_1 = chi_2 at balanced pressures), input ``u_op = xs_op + null_bias``. The
    play of ``hysteresis`` has no linearisation (u_op is then the middle of its band).

    Parameters
    ----------
    params : BenchParams, dict, numpy.ndarray or None
        The model to linearise (None: the paper bench).
    y0 : float
        Operating point, position from mid-stroke [m].
    form : {"yva", "pressure"}
        ``"yva"``: states [y, v, a], ``A = [[0,1,0],[0,0,1],[0,-a2,-a1]]``, ``B = [0,0,b0]``
        (linearised eq. (12)-(14); exact for the y-response when C_leak = K_c0 = 0; with
        leakage exact at mid-stroke, where the common-mode pressure decouples, and there
        the leakage enters as ``C_leak + n K_c0`` plus the flow gain's pressure slope at
        the opening ``xs_op``; a single rod's leakage terms are projected on the load force,
        docs/single-rod.md).
        ``"pressure"``: states [y, v, p1, p2] (plus [xs, vs] if ``include_valve``).
    include_valve : bool
        Append the linear spool model (``form="pressure"`` only).
    dry_friction : bool
        Include the slope h'(0) = F_S / v_tanh of the smoothed dry friction in the damping.
        Default False: that slope only describes the presliding regime below v_tanh and would
        dominate a1; in motion the dry friction is a near-constant force.
    u_sign : float
        Branch of eq. (10) used for the flow gain, +1 or -1 (sign(0) = +1 by eq. (4)), when
        the opening at rest is 0; with leakage the opening's own sign decides.

    Returns
    -------
    LinearModel
    """
    p = params if isinstance(params, BenchParams) else BenchParams.from_array(
        as_param_array(params))
    arr = p.to_array()
    M, S, beta = p.M, p.S, p.beta
    ar = p.area_ratio
    A2 = p.A2
    if ar == 1.0:
        dp = -M * p.g_y / S
        pm = 0.5 * (p.pP + p.pT)
        p1, p2 = pm + 0.5 * dp, pm - 0.5 * dp
    else:  # single rod: S (p1 - ar p2) = -M g_y, p1 + p2 = pP + pT (rest_state)
        _, _, p1, p2, _, _ = rest_state(p, float(y0))
        dp = p1 - p2
    V1, V2 = chamber_volumes(float(y0), arr)
    rt = p.R_total
    sgn = 1.0 if u_sign >= 0 else -1.0
    kl = p.n_valves * p.K_c0  # valve-centre leakage, per land [m^3 s^-1 Pa^-1]
    # spool opening at rest: Q1 = Q2 = (C_leak + n K_c0) (p1 - p2) (both chambers agree), on
    # the branch of eq. (10) of its own sign (p1 < p2 for a single rod: a negative opening);
    # at a non-zero opening the flows are smooth in xs, so that branch also gives the slopes
    leak = (p.C_leak + kl) * dp
    if leak != 0.0:
        sgn = 1.0 if leak > 0.0 else -1.0
    c1, c2 = chi_nb(p1, p2, p.pP, p.pT, sgn)
    xs_op = leak / (rt * c1) if c1 != 0.0 else 0.0
    u_op = xs_op + p.null_bias
    kq1, kq2 = rt * c1, rt * c2
    # dQ1/dp1 and dQ2/dp2 at xs_op (zero without leakage), plus the lands' leakage 2 n K_c0
    kp1 = -rt * xs_op / (2.0 * math.sqrt(abs(p.pP - p1) if sgn > 0 else abs(p1 - p.pT)))
    kp1 = kp1 if sgn > 0 else -kp1
    kp2 = rt * xs_op / (2.0 * math.sqrt(abs(p2 - p.pT) if sgn > 0 else abs(p.pP - p2)))
    kp2 = kp2 if sgn > 0 else -kp2
    if kl != 0.0:
        kp1 -= 2.0 * kl
        kp2 += 2.0 * kl
    c = p.b + (float(friction_dry_slope(0.0, arr)) if dry_friction else 0.0)
    if ar == 1.0:
        # load-flow leakage seen by p1 - p2 at V1 = V2 (exact at mid-stroke): the seal's
        # C_leak plus the valve's pressure slopes, n K_c0 from the lands and the flow gain's
        cl = p.C_leak + 0.25 * (kp2 - kp1)
        sig = 1.0 / V1 + 1.0 / V2
        a1 = c / M + beta * cl * sig
        a2 = S * S * beta * sig / M + beta * cl * sig * c / M
        b0 = S * beta / M * (kq1 / V1 + kq2 / V2)
    else:
        # single rod (docs/single-rod.md): the pressure terms of A1 p1' - A2 p2' projected on
        # the load force F = A1 p1 - A2 p2 = M a + c v (the mean of their slopes along p1 / A1
        # and -p2 / A2; exact without leakage, and the equal-area formulas above at ar = 1)
        lam1 = beta * (kp1 / V1 - p.C_leak * (1.0 / V1 + ar / V2))
        lam2 = beta * (-kp2 / V2 - p.C_leak * (1.0 / (ar * V1) + 1.0 / V2))
        lam = 0.5 * (lam1 + lam2)
        a1 = c / M - lam
        a2 = beta / M * (S * S / V1 + A2 * A2 / V2) - lam * c / M
        b0 = beta / M * (S * kq1 / V1 + A2 * kq2 / V2)
    x_op = np.array([y0, 0.0, p1, p2, xs_op, 0.0])
    if form == "yva":
        A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, -a2, -a1]])
        B = np.array([[0.0], [0.0], [b0]])
        names = ("y", "v", "a")
    elif form == "pressure":
        A = np.array([
            [0.0, 1.0, 0.0, 0.0],
            [0.0, -c / M, S / M, -A2 / M],
            [0.0, -beta * S / V1, beta / V1 * (kp1 - p.C_leak), beta * p.C_leak / V1],
            [0.0, beta * A2 / V2, beta * p.C_leak / V2, -beta / V2 * (kp2 + p.C_leak)],
        ])
        B = np.array([[0.0], [0.0], [beta * kq1 / V1], [-beta * kq2 / V2]])
        names = ("y", "v", "p1", "p2")
        if include_valve:
            w, z = p.omega_v, p.zeta_v
            A = np.block([[A, np.hstack([B, np.zeros((4, 1))])],
                          [np.zeros((2, 4)), np.array([[0.0, 1.0], [-w * w, -2 * z * w]])]])
            B = np.array([[0.0], [0.0], [0.0], [0.0], [0.0], [w * w]])
            names = names + ("xs", "vs")
    else:
        raise ValueError(f"form must be 'yva' or 'pressure', got {form!r}")
    if include_valve and form != "pressure":
        raise ValueError("include_valve=True needs form='pressure'")
    C = np.zeros((1, A.shape[0]))
    C[0, 0] = 1.0
    return LinearModel(A, B, C, np.zeros((1, 1)), names, x_op, float(u_op), float(a1),
                       float(a2), float(b0))

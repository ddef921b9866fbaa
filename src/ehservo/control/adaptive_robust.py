r"""Adaptive robust control (ARC) built on desired compensation (Yao, Bu, Reedy and Chiu,
IEEE/ASME Trans. Mechatronics 5(1), 2000; the desired-compensation ARC of Yao 1997).

Uncertain model (docs/adaptive-robust.md derives every line)::

    y''' = f3 + g3 (theta_1 u + theta_2)

with g3, f3 the design model's (eqs. (13)/(14), model valve gain R_m), ``theta_1 = R / R_m``
(the bench's valve gain over the model's: ``"R_scale"`` [-]) and ``theta_2`` a lumped offset at
the valve input (null bias, leakage at rest, unmodelled force), in rated-input units scaled by
theta_1 (``"u_offset" = theta_2 / theta_1``, fraction of rated input).

Law (the desired-compensation error variables e1, e2, e3 and its ``W = comp + a_d' - k1 e1 -
k2 e2 - k3 e3``, :mod:`ehservo.control.desired_compensation`)::

    u = (W / g - theta_2^ + u_s) / theta_1^,     u_s = -k_r e3,   k_r = g_nom h^2 / (4 eps_r)
    h = (theta_1,max - theta_1,min) + (theta_2,max - theta_2,min)  (|phi^T theta~| <= h, |u| <= 1)

and the adaptation (discontinuous projection: the estimate is held at a bound it reaches
while the update points outwards; per sample this is a clip into the bounds)::

    theta^' = Proj(Gamma tau),   tau = g phi_d e3 / (gamma1 gamma2),
    phi_d = [u_d, 1],   u_d = ((-f3(y, v_d, a_d, p1, p2) + a_d') / g - theta_2^) / theta_1^

``phi_d`` is the regressor at the desired trajectory (desired compensation applied to the
adaptation: no velocity or acceleration estimate in it, so the differentiator's noise does
not correlate with e3 through it and cannot drift theta_1 at rest). With
``V_a = V_DC + theta~^T Gamma^-1 theta~ / 2`` (theta~ = theta^ - theta) the projection makes
the adaptation's term of V_a' <= 0 and the robust term bounds the parameter error's
(:func:`arc_vdot_terms`, tested in tests/control/test_adaptive_robust.py; the derivation:
docs/adaptive-robust.md, "Error system and Lyapunov function"). That is the law
with ``tuning="e3", f_tau=None``. By default (``tuning="e1"``) the adaptation integrates the
position part of e3, ``c1 (c1 + c2) e1`` (e3 once e1 is steady), smoothed at ``f_tau``: e3
carries the differentiator's lag, in phase with the regressor on a sine, which biases the
valve-gain estimate (docs/adaptive-robust.md gives the numbers).

Gains: the desired-compensation defaults (c1 = 50, c2 = c3 = 100, gamma1 = c1^2); the
bounds and rates are options of :class:`AdaptiveRobust`. gamma_R = 5000 brings R_scale within
1 % of a 20 % model error by t = 5 s on the paper's sine; gamma_d = 300 removes the typical
bench's 0.72 % null bias within the quintic's 1 s hold; eps_r = 5e9 adds about 54 1/s to
c3 with the default bounds. These defaults do NOT keep a modulus margin of 0.5 with a
one-sample delay (desired compensation does not either); ``c2 = c3 = 10, eps_r = 1e11``
does, at the price of more hunting at hold (docs/adaptive-robust.md, "Margins").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from numba import njit

from ehservo.plant import BenchParams, f3_nb, g3_nb
from ehservo.plant.hydraulics import chamber_volumes
from ehservo.plant.params import I_AR, I_BETA, I_M, I_NV, I_R, I_S

from ..checks import check_fields
from ..fields import document_fields, quantity
from .backstepping import _init_model
from .desired_compensation import (
    DC_GAIN_FIELDS,
    desired_compensation_gains,
    hydraulic_stiffness_nb,
)
from .registry import register_controller

__all__ = ["ARC_ESTIMATES", "ARC_GAINS_LAYOUT", "AdaptiveRobust"]

#: Layout of the ``gains`` array: c1, c2, c3 [1/s], gamma1 [1/s^2], eps_g [-],
#: gamma_R, gamma_d [adaptation rates, see AdaptiveRobust], R_min, R_max [-],
#: d_min, d_max [-] (bounds of theta_1 and theta_2), k_r [s^2/m] (robust gain),
#: lp [-] (smoothing factor of the tuning error, 1 - exp(-2 pi f_tau dt); 1: none),
#: tune (0: position part of e3, 1: e3).
ARC_GAINS_LAYOUT = ("c1", "c2", "c3", "gamma1", "eps_g", "gamma_R", "gamma_d", "R_min",
                    "R_max", "d_min", "d_max", "k_r", "lp", "tune")
G = IntEnum("G", ARC_GAINS_LAYOUT, start=0)
#: the recorded estimates, in the order of SimulationResult.estimates, with their units
ARC_ESTIMATES = (("R_scale", "-"), ("u_offset", "-"))


@njit(cache=True, error_model="numpy")
def _g_nom(y, pP, pT, pm):
    """g3 [m/s^3] at balanced pressures ``p1 = p2 = (pP + pT) / 2`` (the floor's reference,
    as desired compensation); single rod (``area_ratio`` alpha): ``S beta / M R
    sqrt((pP - pT) / 2) (1/V1 + alpha/V2)``, g3 of eq. (14) there (docs/single-rod.md)."""
    v1, v2 = chamber_volumes(y, pm)
    return (pm[I_S] * pm[I_BETA] / pm[I_M] * pm[I_NV] * pm[I_R]
            * math.sqrt(max(0.5 * (pP - pT), 0.0)) * (1.0 / v1 + pm[I_AR] / v2))


@njit(cache=True, error_model="numpy")
def adaptive_robust_u(yd, vd, ad, jd, y, v, a, p1, p2, pP, pT, gains, pm, state, dt):
    """Adaptive robust law (module docstring); returns u in [-1, 1] and advances the estimates.

    Parameters
    ----------
    yd : float
        Reference position [m].
    vd : float
        Reference velocity [m/s].
    ad : float
        Reference acceleration [m/s^2].
    jd : float
        Reference jerk [m/s^3].
    y : float
        Measured position [m].
    v : float
        Velocity estimate [m/s].
    a : float
        Acceleration estimate [m/s^2].
    p1 : float
        Measured chamber-1 pressure [Pa].
    p2 : float
        Measured chamber-2 pressure [Pa].
    pP : float
        Measured supply pressure [Pa].
    pT : float
        Measured tank pressure [Pa].
    gains : numpy.ndarray, shape (12,)
        :data:`ARC_GAINS_LAYOUT`.
    pm : numpy.ndarray
        The design-model parameter array.
    state : numpy.ndarray, shape (3,)
        ``[theta_1^, theta_2^, e3_f]`` [-, -, m/s^2], updated in place (the estimates for the
        next tick and the smoothed e3 of the adaptation).
    dt : float
        Control period [s] (the adaptation's Euler step).

    Returns
    -------
    float
        Valve input u in [-1, 1] (0 if the law gives no finite number).
    """
    c1 = gains[G.c1]
    c2 = gains[G.c2]
    c3 = gains[G.c3]
    gamma1 = gains[G.gamma1]
    eps_g = gains[G.eps_g]
    th1 = state[0]
    th2 = state[1]
    e1 = y - yd
    alpha_1 = vd - c1 * e1
    e2 = v - alpha_1
    alpha_2 = ad + (c1 * c1 - gamma1) * e1 - (c1 + c2) * e2
    e3 = a - alpha_2
    k1, k2, k3 = desired_compensation_gains(c1, c2, c3, gamma1)
    gamma2 = hydraulic_stiffness_nb(y, pm)
    ff = -f3_nb(y, vd, ad, p1, p2, pm) + jd
    w = ff - gamma2 * c1 * e1 - k1 * e1 - k2 * e2 - k3 * e3
    g_nom = _g_nom(y, pP, pT, pm)
    floor = eps_g * g_nom
    us = -gains[G.k_r] * e3
    # branch of eq. (10): the candidate whose sign agrees with the branch it was computed on
    g_p = max(g3_nb(y, p1, p2, pP, pT, 1.0, pm), floor)
    u = (w / g_p - th2 + us) / th1
    g = g_p
    if not u >= 0.0:
        g_m = max(g3_nb(y, p1, p2, pP, pT, -1.0, pm), floor)
        u = (w / g_m - th2 + us) / th1
        g = g_m
        if not u < 0.0:  # between the branches: neither candidate is consistent
            u = 0.0
    if not math.isfinite(u):
        return 0.0
    u = min(max(u, -1.0), 1.0)
    # adaptation with the regressor at the desired trajectory, then the projection
    u_d = (ff / g - th2) / th1
    # the tuning error: e3 itself, or its position part c1 (c1 + c2) e1 (e3 at equilibrium,
    # no estimate in it)
    e_t = e3 if gains[G.tune] > 0.5 else c1 * (c1 + c2) * e1
    e3f = state[2] + gains[G.lp] * (e_t - state[2])
    if math.isfinite(e3f):
        state[2] = e3f
    s = g * state[2] / (gamma1 * gamma2) * dt
    n1 = th1 + gains[G.gamma_R] * u_d * s
    n2 = th2 + gains[G.gamma_d] * s
    if math.isfinite(n1) and math.isfinite(n2):
        state[0] = min(max(n1, gains[G.R_min]), gains[G.R_max])
        state[1] = min(max(n2, gains[G.d_min]), gains[G.d_max])
    return u


def arc_vdot_terms(e1, e2, e3, delta, gamma2_dot, theta_err, theta_dot, tau, u, u_d, g,
                   c1, c2, c3, gamma1, gamma2, k_r, Gamma):
    """The terms of V_a' (docs/adaptive-robust.md) at one state, for the identity test.

    Parameters
    ----------
    e1, e2, e3 : float
        Error variables [m, m/s, m/s^2].
    delta : float
        Uncompensated damping and friction Delta [m/s^3].
    gamma2_dot : float
        d a2(y)/dt [1/s^3].
    theta_err : numpy.ndarray, shape (2,)
        theta^ - theta [-].
    theta_dot : numpy.ndarray, shape (2,)
        The adaptation's theta^' [1/s] (after the projection).
    tau : numpy.ndarray, shape (2,)
        The tuning function ``g phi_d e3 / (gamma1 gamma2)`` [1/s per Gamma].
    u, u_d : float
        The law's input and the regressor input at the desired trajectory [-].
    g : float
        Input gain of the model [m/s^3].
    c1, c2, c3, gamma1, gamma2, k_r : float
        Gains and the hydraulic stiffness [1/s, 1/s, 1/s, 1/s^2, 1/s^2, s^2/m].
    Gamma : numpy.ndarray, shape (2,)
        Adaptation rates.

    Returns
    -------
    float
        V_a' [m^2/s].
    """
    g12 = gamma1 * gamma2
    us = -k_r * e3
    return (-c1 * e1 * e1 - c2 * e2 * e2 / gamma1
            - (c3 + gamma2_dot / (2.0 * gamma2)) * e3 * e3 / g12 - e3 * delta / g12
            + e3 * g * (us - theta_err[0] * (u - u_d)) / g12
            + float(np.dot(theta_err, theta_dot / Gamma - tau)))


@document_fields
@dataclass(frozen=True)
class AdaptiveRobust:
    """Adaptive robust control on desired compensation (module docstring).

    Each field declares its unit, range and meaning once (:func:`ehservo.fields.quantity`).

    Notes
    -----
    ``f_tau``: the acceleration estimate's noise in e3 (2.9 m/s^2 RMS with the ARD) makes
    theta_1^ wander at a useful adaptation rate; smoothing it at 20 Hz, 40 times the sine's
    frequency, keeps the band where the estimates move. The Lyapunov identity of the module
    docstring is exact only with ``f_tau=None``.

    ``tuning``: ``"e3"`` is the Lyapunov design's error; ``"e1"`` (default) its position part
    ``c1 (c1 + c2) e1``, the value e3 takes once e1 is steady. e3 carries the
    differentiator's lag (a_hat - a is in phase with the jerk on the sine, so with the
    regressor's stiffness term), which biases R_scale (1.006 on the ideal bench) and doubles
    the ideal bench's sine error with the ARD (9.7 um against 4.6 um with exact states); the
    position part has no estimate in it (docs/adaptive-robust.md).
    """

    c1: float = quantity(**DC_GAIN_FIELDS["c1"])
    c2: float = quantity(**DC_GAIN_FIELDS["c2"])
    c3: float = quantity(**DC_GAIN_FIELDS["c3"])
    gamma1: float | None = quantity(**DC_GAIN_FIELDS["gamma1"])
    eps_g: float = quantity(**DC_GAIN_FIELDS["eps_g"])
    gamma_R: float = quantity(5000.0, unit="1/s per unit of tau", doc="adaptation rate of "
                              "R_scale (0: fixed)", bounds=(0, None))
    gamma_d: float = quantity(300.0, unit="1/s per unit of tau", doc="adaptation rate of the "
                              "offset theta_2", bounds=(0, None))
    R_bounds: tuple = quantity((0.7, 1.3), unit="-", doc="(min, max) of R_scale, "
                               "0 < min <= 1 <= max")
    d_bounds: tuple = quantity((-0.03, 0.03), unit="-", doc="(min, max) of theta_2, fraction "
                               "of rated input, -0.25 <= min <= 0 <= max <= 0.25")
    eps_r: float = quantity(5.0e9, unit="m^2/s^5", doc="robust term's bound eps: k_r = g_nom "
                            "h^2 / (4 eps_r), g_nom the model's g3 at mid-stroke and balanced "
                            "pressures", bounds=(0, None), strict="low")
    R_scale0: float = quantity(1.0, unit="-", doc="initial R_scale estimate, inside R_bounds")
    u_offset0: float = quantity(0.0, unit="-", doc="initial valve-input offset estimate, "
                                "fraction of rated input, inside d_bounds")
    f_tau: float | None = quantity(20.0, unit="Hz", doc="corner frequency of the first-order "
                                   "smoothing of e3 in the adaptation (not in the feedback); "
                                   "None: none", bounds=(0, None), strict="low", optional=True)
    tuning: str = quantity("e1", unit=None, doc="the error the adaptation integrates (Notes)",
                           choices=("e1", "e3"))
    dt: float = quantity(1e-3, unit="s", doc="control period (the smoothing factor; simulate "
                         "gives its own dt)", bounds=(0, None), strict="low")
    model: BenchParams | None = quantity(None, unit=None, doc="the controller's design "
                                         "model; None gives design_params() of the paper bench",
                                        optional=True, repr=False)

    #: the recorded estimates (name, unit), in SimulationResult.estimates
    ESTIMATES = ARC_ESTIMATES

    def __post_init__(self):
        if self.gamma1 is None:
            check_fields(self, names=("c1",))
            object.__setattr__(self, "gamma1", float(self.c1) ** 2)
        check_fields(self)
        for name, lo_ok, hi_ok in (("R_bounds", lambda x: 0 < x <= 1, lambda x: x >= 1),
                                   ("d_bounds", lambda x: -0.25 <= x <= 0,
                                    lambda x: 0 <= x <= 0.25)):
            b = getattr(self, name)
            try:
                lo, hi = (float(x) for x in b)
            except (TypeError, ValueError):
                raise ValueError(f"AdaptiveRobust.{name} must be (min, max), got {b!r}") from None
            if not (lo_ok(lo) and hi_ok(hi) and hi > lo):
                raise ValueError(f"AdaptiveRobust.{name} = {b!r} out of range (R_bounds: "
                                 "0 < min <= 1 <= max; d_bounds: -0.25 <= min <= 0 <= max "
                                 "<= 0.25)")
            object.__setattr__(self, name, (lo, hi))
        if not self.R_bounds[0] <= self.R_scale0 <= self.R_bounds[1]:
            raise ValueError(f"AdaptiveRobust.R_scale0 = {self.R_scale0!r} is outside "
                             f"R_bounds {self.R_bounds}")
        if not self.d_bounds[0] <= self.u_offset0 <= self.d_bounds[1]:
            raise ValueError(f"AdaptiveRobust.u_offset0 = {self.u_offset0!r} is outside "
                             f"d_bounds {self.d_bounds}")
        _init_model(self)

    @property
    def h(self):
        """Bound h of |phi^T theta~| for |u| <= 1 [-] (module docstring)."""
        return (self.R_bounds[1] - self.R_bounds[0]) + (self.d_bounds[1] - self.d_bounds[0])

    @property
    def k_r(self):
        """Robust gain ``g_nom h^2 / (4 eps_r)`` [s^2/m] (u per m/s^2 of e3)."""
        m = self.model
        g_nom = float(_g_nom(0.0, m.pP, m.pT, self.model_array()))
        return g_nom * self.h ** 2 / (4.0 * self.eps_r)

    def gains_array(self):
        """float64 array of :data:`ARC_GAINS_LAYOUT`."""
        return np.array([self.c1, self.c2, self.c3, self.gamma1, self.eps_g, self.gamma_R,
                         self.gamma_d, *self.R_bounds, *self.d_bounds, self.k_r, self.lp,
                         float(self.tuning == "e3")],
                        dtype=np.float64)

    @property
    def lp(self):
        """Smoothing factor of e3 in the adaptation, ``1 - exp(-2 pi f_tau dt)`` [-] (1: no
        smoothing)."""
        if self.f_tau is None:
            return 1.0
        return -math.expm1(-2.0 * math.pi * self.f_tau * self.dt)

    def model_array(self):
        """The design-model parameter array (``self.model.to_array()``)."""
        return self.model.to_array()

    def initial_state(self):
        """``[theta_1^, theta_2^, e3_f]`` at the start [-, -, m/s^2] (R_scale0,
        u_offset0 * R_scale0, 0)."""
        return np.array([self.R_scale0, self.u_offset0 * self.R_scale0, 0.0],
                        dtype=np.float64)

    @staticmethod
    def estimates_from_state(states):
        """The named estimates from the recorded states, shape (N, 2): ``{"R_scale": theta_1,
        "u_offset": theta_2 / theta_1}`` [-, fraction of rated input]."""
        s = np.asarray(states, dtype=float)
        return {"R_scale": s[:, 0].copy(), "u_offset": s[:, 1] / s[:, 0]}

    def __call__(self, ref4, y, p1, p2, pP, pT, v_hat, a_hat, state=None):
        """u in [-1, 1] for one tick; ``state`` (from :meth:`initial_state`) is advanced in
        place (a fresh one is used if None)."""
        yd, vd, ad, jd = (float(r) for r in ref4)
        st = self.initial_state() if state is None else state
        return float(adaptive_robust_u(yd, vd, ad, jd, float(y), float(v_hat), float(a_hat),
                                       float(p1), float(p2), float(pP), float(pT),
                                       self.gains_array(), self.model_array(), st,
                                       float(self.dt)))


register_controller("adaptive_robust", AdaptiveRobust, loop_kind=adaptive_robust_u,
                    summary="adaptive robust control on desired compensation: on-line R_scale "
                            "and valve-input offset with projection, robust term from the "
                            "bounds",
                    c_emitter="ehservo.export._law_arc:adaptive_robust_module")

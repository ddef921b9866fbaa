r"""Desired-compensation backstepping: eq. (16)'s structure without the positive velocity
feedback that makes it wander behind a differentiator.

Eq. (16) cancels the design model's ``f3`` at the ESTIMATED velocity, so it feeds
``(a2 - q1) / g3`` of the velocity estimate back positively (``a2(y)``, the hydraulic
stiffness omega_h^2 [1/s^2], far above the error polynomial's ``q1``). Desired compensation
(Yao, Bu, Reedy and Chiu, IEEE/ASME Trans. Mechatronics, 2000) evaluates the model terms
that need noisy states where the states should be. The law (c's [1/s], gamma1 [1/s^2])::

    e1 = y - y_d,   alpha_1 = v_d - c1 e1,   e2 = v - alpha_1,
    alpha_2 = a_d + (c1^2 - gamma1) e1 - (c1 + c2) e2,   e3 = a - alpha_2
    g3 u = a2(y) alpha_1 + a1(v_d) a_d + f_leak + a_d' - k1 e1 - k2 e2 - k3 e3
    k1 = c1^3 - 2 c1 gamma1 - c2 gamma1,  k2 = gamma1 - c1^2 - c1 c2 - c2^2,  k3 = c1 + c2 + c3

It uses the estimates only through e2 and e3, with small gains. Its error system is
``e1' = -c1 e1 + e2``, ``e2' = -gamma1 e1 - c2 e2 + e3``, ``e3' = -gamma2 e2 - c3 e3 -
Delta`` (``gamma2 = a2(y)``), with the Lyapunov function
``V = e1^2 / 2 + e2^2 / (2 gamma1) + e3^2 / (2 gamma1 gamma2)`` (tested against the
closed-loop rhs in ``tests/control/test_desired_compensation.py``). Defaults c1 = 50,
gamma1 = c1^2, c2 = c3 = 100: the largest round value keeping every pole of the sampled loop
inside ``|z| <= 0.98`` (checked in ``tests/analysis``).

The derivation, the error polynomial, V', the noise gain and the choice of the gains, with
the numbers: docs/derivations.md, "Desired compensation".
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
from .registry import register_controller

__all__ = [
    "DC_GAINS_LAYOUT",
    "DesiredCompensation",
    "desired_compensation_gains",
]

#: Layout of the ``gains`` array: c1, c2, c3 [1/s], gamma1 [1/s^2], eps_g [-] (g3 floor).
DC_GAINS_LAYOUT = ("c1", "c2", "c3", "gamma1", "eps_g")
#: index of each gain in the array (``gains[G.c1]``), generated from DC_GAINS_LAYOUT
G = IntEnum("G", DC_GAINS_LAYOUT, start=0)


@njit(cache=True, error_model="numpy")
def hydraulic_stiffness_nb(y, pm):
    """``a2(y) = S^2 beta / M (1/V1 + 1/V2)`` [1/s^2] (omega_h^2) of the model ``pm`` at y [m].

    Single rod (``area_ratio`` alpha): ``S^2 beta / M (1/V1 + alpha^2/V2)`` (docs/single-rod.md).
    """
    v1, v2 = chamber_volumes(y, pm)
    ar = pm[I_AR]
    return pm[I_S] * pm[I_S] * pm[I_BETA] / pm[I_M] * (1.0 / v1 + ar * ar / v2)


@njit(cache=True, error_model="numpy")
def desired_compensation_gains(c1, c2, c3, gamma1):
    """k1 [1/s^3], k2 [1/s^2], k3 [1/s] of the law (module docstring); c's in 1/s, gamma1 in
    1/s^2. ``gamma1 = 1`` gives eq. (17) (corrected) less the ``+1`` of gamma2."""
    return (c1**3 - 2.0 * c1 * gamma1 - c2 * gamma1, gamma1 - c1 * c1 - c1 * c2 - c2 * c2,
            c1 + c2 + c3)


@njit(cache=True, error_model="numpy")
def desired_compensation_u(yd, vd, ad, jd, y, v, a, p1, p2, pP, pT, gains, pm):
    """Desired-compensation backstepping law (module docstring, eq. (DC)); u in [-1, 1].

    Parameters
    ----------
    yd : float
        Reference position y_d [m].
    vd : float
        Reference velocity v_d [m/s].
    ad : float
        Reference acceleration a_d [m/s^2].
    jd : float
        Reference jerk a_d' [m/s^3].
    y : float
        Measured position [m].
    v : float
        Velocity ESTIMATE [m/s].
    a : float
        Acceleration ESTIMATE [m/s^2].
    p1 : float
        Measured chamber-1 pressure, absolute [Pa].
    p2 : float
        Measured chamber-2 pressure, absolute [Pa].
    pP : float
        Measured supply pressure, absolute [Pa].
    pT : float
        Measured tank pressure, absolute [Pa].
    gains : numpy.ndarray
        float64 ``[c1, c2, c3, gamma1, eps_g]`` (:data:`DC_GAINS_LAYOUT`, indices :data:`G`)
        [1/s, 1/s, 1/s, 1/s^2, -].
    pm : numpy.ndarray
        float64, the controller's design-model parameters (``BenchParams.to_array()``).

    Returns
    -------
    float
        Valve input u in [-1, 1] (normalised).
    """
    c1 = gains[G.c1]
    c2 = gains[G.c2]
    c3 = gains[G.c3]
    gamma1 = gains[G.gamma1]
    eps_g = gains[G.eps_g]
    e1 = y - yd
    alpha_1 = vd - c1 * e1
    e2 = v - alpha_1
    alpha_2 = ad + (c1 * c1 - gamma1) * e1 - (c1 + c2) * e2
    e3 = a - alpha_2
    k1, k2, k3 = desired_compensation_gains(c1, c2, c3, gamma1)
    # desired compensation: -f3 with the stiffness at alpha_1 = v_d - c1 e1 and the damping
    # and friction at (v_d, a_d): a2 alpha_1 + a1(v_d) a_d + f_leak (no v_hat, no a_hat)
    comp = -f3_nb(y, vd, ad, p1, p2, pm) - hydraulic_stiffness_nb(y, pm) * c1 * e1
    w = comp + jd - k1 * e1 - k2 * e2 - k3 * e3
    branch = 1.0 if w >= 0.0 else -1.0  # sign(u) = sign(w): g3 > 0 on each branch
    g3 = g3_nb(y, p1, p2, pP, pT, branch, pm)
    v1, v2 = chamber_volumes(y, pm)
    g3_nom = (pm[I_S] * pm[I_BETA] / pm[I_M] * pm[I_NV] * pm[I_R]
              * math.sqrt(max(0.5 * (pP - pT), 0.0)) * (1.0 / v1 + pm[I_AR] / v2))
    u = w / max(g3, eps_g * g3_nom)
    if not math.isfinite(u):
        return 0.0
    return min(max(u, -1.0), 1.0)


#: the :func:`~ehservo.fields.quantity` declarations (default, unit, meaning, range) of the
#: gains that DesiredCompensation and AdaptiveRobust (which extends it) share, declared once
DC_GAIN_FIELDS = {
    "c1": dict(default=50.0, unit="1/s", doc="error-system gain of e1", bounds=(0, None),
               strict="low"),
    "c2": dict(default=100.0, unit="1/s", doc="error-system gain of e2", bounds=(0, None),
               strict="low"),
    "c3": dict(default=100.0, unit="1/s", doc="error-system gain of e3", bounds=(0, None),
               strict="low"),
    "gamma1": dict(default=None, unit="1/s^2", doc="coupling e1 -> e2'; None gives c1**2",
                   bounds=(0, None), strict="low", optional=True),
    "eps_g": dict(default=0.05, unit="-", doc="floor of g3 as a fraction of its "
                  "balanced-pressure value", bounds=(0, 1), strict="low"),
}


@document_fields
@dataclass(frozen=True)
class DesiredCompensation:
    """Desired-compensation backstepping controller (module docstring).

    Each field declares its unit, range and meaning once (:func:`ehservo.fields.quantity`);
    ``c1`` = 50 follows the rule of docs/derivations.md ("The gains"); ``k_i`` = 0 (default)
    means no integral action (:mod:`ehservo.control.integral`).
    """

    c1: float = quantity(**DC_GAIN_FIELDS["c1"])
    c2: float = quantity(**DC_GAIN_FIELDS["c2"])
    c3: float = quantity(**DC_GAIN_FIELDS["c3"])
    gamma1: float | None = quantity(**DC_GAIN_FIELDS["gamma1"])
    eps_g: float = quantity(**DC_GAIN_FIELDS["eps_g"])
    model: BenchParams | None = quantity(None, unit=None, doc="the controller's design "
                                         "model; None gives design_params() of the paper bench",
                                        optional=True, repr=False)
    k_i: float = quantity(0.0, unit="1/(m s)", doc="integral gain at the valve input (0: no "
                          "integral action)", bounds=(0, None))
    u_i_max: float = quantity(0.05, unit="-", doc="clamp of the integral, fraction of rated "
                              "input", bounds=(0, 1), strict="low")

    def __post_init__(self):
        if self.gamma1 is None:
            check_fields(self, names=("c1",))
            object.__setattr__(self, "gamma1", float(self.c1) ** 2)
        check_fields(self)
        _init_model(self)

    def __repr__(self):
        extra = f", k_i={self.k_i!r}, u_i_max={self.u_i_max!r}" if self.k_i else ""
        return (f"DesiredCompensation(c1={self.c1!r}, c2={self.c2!r}, c3={self.c3!r}, "
                f"gamma1={self.gamma1!r}, eps_g={self.eps_g!r}{extra})")

    @property
    def k(self):
        """(k1, k2, k3) [1/s^3, 1/s^2, 1/s] of the law (k2 without gamma2)."""
        return tuple(float(x) for x in desired_compensation_gains(self.c1, self.c2, self.c3,
                                                                  self.gamma1))

    def char_poly(self, y=0.0):
        """``[1, q2, q1, q0]`` of the nominal error system at position y [m] (gamma2 = a2(y))."""
        c1, c2, c3, g1 = self.c1, self.c2, self.c3, self.gamma1
        g2 = float(hydraulic_stiffness_nb(float(y), self.model_array()))
        return np.array([1.0, c1 + c2 + c3, c1 * c2 + c1 * c3 + c2 * c3 + g1 + g2,
                         c1 * c2 * c3 + c1 * g2 + c3 * g1])

    def gains_array(self):
        """``[c1, c2, c3, gamma1, eps_g]`` as float64 (:data:`DC_GAINS_LAYOUT`)."""
        return np.array([self.c1, self.c2, self.c3, self.gamma1, self.eps_g], dtype=np.float64)

    def model_array(self):
        """The design-model parameter array ``pm`` (``self.model.to_array()``)."""
        return self.model.to_array()

    def __call__(self, ref4, y, p1, p2, pP, pT, v_hat, a_hat):
        """u in [-1, 1] from ``ref4 = (y_d, v_d, a_d, a_d')`` [m, m/s, m/s^2, m/s^3],
        measured y [m] and pressures [Pa], and the estimates v_hat [m/s], a_hat [m/s^2]."""
        yd, vd, ad, jd = (float(r) for r in ref4)
        return float(desired_compensation_u(yd, vd, ad, jd, float(y), float(v_hat),
                                            float(a_hat), float(p1), float(p2), float(pP),
                                            float(pT), self.gains_array(), self.model_array()))


register_controller("desired_compensation", DesiredCompensation,
                    loop_kind=desired_compensation_u,
                    summary="backstepping with desired compensation: the model's stiffness at "
                            "alpha_1 = v_d - c1 e1, damping along the reference (no positive "
                            "feedback of the velocity estimate)",
                    c_emitter="ehservo.export._law:desired_compensation_module")

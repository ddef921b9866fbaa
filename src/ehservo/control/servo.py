r"""The textbook servo: a proportional position loop plus velocity and acceleration
feedforward from the reference, with the position sensor only (no differentiator in the
feedback, no pressure sensors). A fair baseline for the model-based laws.

Law (u normalised, saturated to [-1, 1])::

    u = u_e + n / K_vu   (n >= 0),   u = u_e + n / K_vu_ret   (n < 0),
    n = K (y_d - y) + v_d + T_ff a_d

with y, y_d [m], v_d [m/s], a_d [m/s^2] (one K_vu for a double rod: K_vu_ret = K_vu).

Defaults (from the linearised design model at y0, :func:`ehservo.plant.linearize`):
``K_vu = b0 / a2`` [m/s per unit u], the valve's no-load velocity gain (0.50 m/s on the paper
bench; for a single rod, ``area_ratio`` != 1, ``K_vu, K_vu_ret =
BenchParams.velocity_capacity()`` of the model instead, docs/single-rod.md);
``T_ff = a1 / a2 + 2 zeta_v / omega_v`` [s], the first-order lag of valve and spool that the
feedforward inverts; ``K = a1 / 2`` [1/s] of the design model, the gain that keeps a modulus
margin of 0.5 at the hydraulic resonance (25.4 1/s on the paper bench); give ``K`` to
override. Where these come from: docs/derivations.md, "The textbook servo".
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from numba import njit

from ehservo.plant import BenchParams, linearize

from ..checks import check_fields
from ..fields import document_fields, quantity
from .backstepping import _init_model
from .registry import register_controller

__all__ = ["SERVO_GAINS_LAYOUT", "Servo"]

#: Layout of the servo ``gains`` array: K [1/s], K_vu [m/s], T_ff [s], u_e [-], K_vu_ret
#: [m/s] (the velocity gain for a negative command, retracting).
SERVO_GAINS_LAYOUT = ("K", "K_vu", "T_ff", "u_e", "K_vu_ret")
#: index of each gain in the array (``gains[G.K]``)
G = IntEnum("G", SERVO_GAINS_LAYOUT, start=0)


@njit(cache=True, error_model="numpy")
def servo_u(yd, vd, ad, jd, y, gains):
    """Proportional position loop with velocity and acceleration feedforward; u in [-1, 1].

    Parameters
    ----------
    yd : float
        Reference position y_d [m].
    vd : float
        Reference velocity v_d [m/s].
    ad : float
        Reference acceleration a_d [m/s^2].
    jd : float
        Reference jerk [m/s^3] (unused; the common signature).
    y : float
        Measured position [m].
    gains : numpy.ndarray, shape (5,)
        ``[K, K_vu, T_ff, u_e, K_vu_ret]`` (:data:`SERVO_GAINS_LAYOUT`) [1/s, m/s, s, -, m/s].

    Returns
    -------
    float
        Valve input u in [-1, 1] (0 if not finite).
    """
    n = gains[G.K] * (yd - y) + vd + gains[G.T_ff] * ad
    u = gains[G.u_e] + n / (gains[G.K_vu] if n >= 0.0 else gains[G.K_vu_ret])
    if not math.isfinite(u):
        return 0.0
    return min(max(u, -1.0), 1.0)


@document_fields
@dataclass(frozen=True)
class Servo:
    """Proportional position loop plus velocity and acceleration feedforward (module
    docstring); position sensor only.

    Each field declares its unit, range and meaning once (:func:`ehservo.fields.quantity`);
    a gain left None is computed from the design model at ``y0``.
    """

    K: float | None = quantity(None, unit="1/s", doc="position-loop gain; None: a1 / 2 of the "
                               "design model (the rule)", bounds=(0, None), strict="low",
                               optional=True)
    K_vu: float | None = quantity(None, unit="m/s", doc="velocity gain of the valve per unit "
                                  "u, extending (n >= 0); None: b0 / a2 of the model, or its "
                                  "velocity_capacity()[0] for a single rod", bounds=(0, None),
                                  strict="low", optional=True)
    T_ff: float | None = quantity(None, unit="s", doc="acceleration-feedforward time; None: "
                                  "a1 / a2 + 2 zeta_v / omega_v", bounds=(0, None),
                                  optional=True)
    u_e: float | None = quantity(None, unit="-", doc="input at rest; None: the model's u_op",
                                 bounds=(-1, 1), optional=True)
    y0: float = quantity(0.0, unit="m", doc="linearisation point of the defaults")
    K_vu_ret: float | None = quantity(None, unit="m/s", doc="velocity gain retracting (n < 0) "
                                      "per unit u; None: K_vu for a double rod or when K_vu "
                                      "is given, the model's velocity_capacity()[1] for a "
                                      "single rod", bounds=(0, None), strict="low",
                                      optional=True)
    model: BenchParams | None = quantity(None, unit=None, doc="the design model; None gives "
                                         "design_params() of the paper bench", optional=True,
                                         repr=False)

    def __post_init__(self):
        _init_model(self)
        check_fields(self)  # the values given (None: computed below)
        lm = linearize(self.model, y0=float(self.y0))
        mp = self.model
        defaults = {"K": 0.5 * lm.a1, "K_vu": lm.b0 / lm.a2,
                    "T_ff": lm.a1 / lm.a2 + 2.0 * mp.zeta_v / mp.omega_v, "u_e": lm.u_op}
        if mp.area_ratio != 1.0:  # single rod: the steady speed per unit u, each way
            defaults["K_vu"], k_ret = mp.velocity_capacity()
        user_kvu = self.K_vu is not None
        for name, value in defaults.items():
            if getattr(self, name) is None:
                object.__setattr__(self, name, float(value))
        if self.K_vu_ret is None:
            single = mp.area_ratio != 1.0 and not user_kvu
            object.__setattr__(self, "K_vu_ret", float(k_ret) if single else self.K_vu)
        check_fields(self)  # the computed ones

    def gains_array(self):
        """``[K, K_vu, T_ff, u_e, K_vu_ret]`` as float64 (:data:`SERVO_GAINS_LAYOUT`)."""
        return np.array([self.K, self.K_vu, self.T_ff, self.u_e, self.K_vu_ret],
                        dtype=np.float64)

    def model_array(self):
        """The design-model parameter array (``self.model.to_array()``)."""
        return self.model.to_array()

    def __call__(self, ref4, y, p1, p2, pP, pT, v_hat, a_hat):
        """u in [-1, 1] from ``ref4 = (y_d, v_d, a_d, a_d')`` and the measured y [m]; the
        pressures and estimates are accepted for the common signature and ignored."""
        yd, vd, ad, jd = (float(r) for r in ref4)
        return float(servo_u(yd, vd, ad, jd, float(y), self.gains_array()))


register_controller("servo", Servo, loop_kind=servo_u,
                    summary="proportional position loop (K = a1 / 2) plus velocity and "
                            "acceleration feedforward; position sensor only",
                    c_emitter="ehservo.export._law:servo_module")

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
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np
from numba import njit

from ehservo.plant import BenchParams, linearize

from .backstepping import design_params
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


def _positive(name, value, strict=True):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ValueError(f"Servo.{name} must be a real number, got {value!r}")
    if not math.isfinite(value) or (value <= 0 if strict else value < 0):
        raise ValueError(f"Servo.{name} must be finite and {'>' if strict else '>='} 0, "
                         f"got {value!r}")


@dataclass(frozen=True)
class Servo:
    """Proportional position loop plus velocity and acceleration feedforward (module
    docstring); position sensor only.

    Parameters
    ----------
    K : float or None
        Position-loop gain [1/s], > 0; None: ``a1 / 2`` of the design model (the rule).
    K_vu : float or None
        Velocity gain of the valve [m/s per unit u], > 0 (extending, for n >= 0); None:
        ``b0 / a2`` of the model, or its ``velocity_capacity()[0]`` for a single rod.
    T_ff : float or None
        Acceleration-feedforward time [s], >= 0; None: ``a1 / a2 + 2 zeta_v / omega_v``.
    u_e : float or None
        Input at rest [-], |u_e| <= 1; None: the model's ``u_op``.
    y0 : float
        Linearisation point [m] of the defaults.
    K_vu_ret : float or None
        Velocity gain retracting (n < 0) [m/s per unit u], > 0; None: ``K_vu`` for a double
        rod or when ``K_vu`` is given, the model's ``velocity_capacity()[1]`` for a single rod.
    model : BenchParams or None
        The design model; None gives :func:`ehservo.control.design_params`.
    """

    K: float | None = None
    K_vu: float | None = None
    T_ff: float | None = None
    u_e: float | None = None
    y0: float = 0.0
    K_vu_ret: float | None = None
    model: BenchParams | None = field(default=None, repr=False)

    def __post_init__(self):
        if self.model is None:
            object.__setattr__(self, "model", design_params())
        elif not isinstance(self.model, BenchParams):
            raise ValueError(f"Servo.model must be a BenchParams or None, got {self.model!r}")
        _positive("|y0|", abs(self.y0) if isinstance(self.y0, (int, float)) else self.y0,
                  strict=False)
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
        _positive("K", self.K)
        _positive("K_vu", self.K_vu)
        _positive("K_vu_ret", self.K_vu_ret)
        _positive("T_ff", self.T_ff, strict=False)
        if not (isinstance(self.u_e, (int, float)) and abs(self.u_e) <= 1):
            raise ValueError(f"Servo.u_e must be in [-1, 1], got {self.u_e!r}")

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
                            "acceleration feedforward; position sensor only")

r"""Linear state-feedback position controller, paper eq. (22) with the sign fixed.

Law (``mode = 0``, the paper's form; eq. (22) prints ``+K_y (y - y_d)``, a sign typo for a
negative-feedback law, docs/paper-corrected.md)::

    u = u_e - K_y (y - y_d) - K_v v - K_a a

and (``mode = 1``) full error feedback plus model feedforward::

    u = u_e - K_y (y - y_d) - K_v (v - v_d) - K_a (a - a_d) + (a_d' + a1 a_d + a2 v_d) / b0

both saturated to [-1, 1]; y [m], v [m/s], a [m/s^2], u normalised.

Gains (pole placement on the linearised model ``y''' = -a1 y'' - a2 y' + b0 u``, states
[y, v, a], :func:`ehservo.plant.linearize`): with ``u = -K_y y - K_v v - K_a a`` the closed loop
is ``y''' + (a1 + b0 K_a) y'' + (a2 + b0 K_v) y' + b0 K_y y = 0``. Matching a chosen monic
polynomial ``s^3 + q2 s^2 + q1 s + q0`` (the Brunovsky form) gives::

    K_y = q0 / b0 [1/m],  K_v = (q1 - a2) / b0 [s/m],  K_a = (q2 - a1) / b0 [s^2/m]

In mode 1 the tracking error ``e = y - y_d`` obeys the same polynomial exactly on the model.

Default poles: ``(s + w_c)(s^2 + 2 zeta w_h s + w_h^2)`` with ``w_h = sqrt(a2)`` the model's
hydraulic frequency at y0 (about 1770 rad/s = 281 Hz at mid-stroke, damping ~0.014 open loop),
``w_c = 50 rad/s`` and ``zeta = 0.2``. Keeping the hydraulic pole pair at its natural
frequency keeps K_v small (no stiffness cancellation, which a 1 kHz ZOH loop cannot do:
w_h T ~ 1.8 rad); acceleration feedback raises its damping. Checked on the linearised plant
with the 1 kHz spool, sampled at 1 kHz: the hydraulic pair goes from |z| = 0.975 to 0.943,
the slow pole is at z = exp(-w_c T); zeta >~ 0.5 destabilises the sampled loop.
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
from .backstepping import design_params
from .registry import register_controller

__all__ = [
    "LIN_GAINS_LAYOUT",
    "MODE_PAPER",
    "MODE_TRACKING",
    "LinearStateFeedback",
    "default_poles",
]

#: Layout of the linear ``gains`` array: u_e [-], K_y [1/m], K_v [s/m], K_a [s^2/m],
#: mode (0 paper / 1 tracking), a1 [1/s], a2 [1/s^2], b0 [m/s^3] (feedforward, mode 1).
LIN_GAINS_LAYOUT = ("u_e", "K_y", "K_v", "K_a", "mode", "a1", "a2", "b0")
#: index of each gain in the array (``gains[G.K_y]``), generated from LIN_GAINS_LAYOUT
G = IntEnum("G", LIN_GAINS_LAYOUT, start=0)
MODE_PAPER = 0
MODE_TRACKING = 1
_MODES = {"paper": MODE_PAPER, "tracking": MODE_TRACKING}


@njit(cache=True, error_model="numpy")
def linear_u(yd, vd, ad, jd, y, v, a, gains):
    """Linear state feedback, eq. (22) with the sign fixed; returns u in [-1, 1].

    Parameters
    ----------
    yd : float
        Desired position y_d [m].
    vd : float
        Desired velocity v_d [m/s].
    ad : float
        Desired acceleration a_d [m/s^2].
    jd : float
        Desired jerk a_d' [m/s^3].
    y : float
        Measured position [m].
    v : float
        Velocity ESTIMATE [m/s] (never the plant's true velocity in the closed loop).
    a : float
        Acceleration ESTIMATE [m/s^2].
    gains : numpy.ndarray, shape (8,)
        ``[u_e, K_y, K_v, K_a, mode, a1, a2, b0]`` (:data:`LIN_GAINS_LAYOUT`, indices
        :data:`G`).

    Returns
    -------
    float
        The valve input u in [-1, 1] (0 if the law gives a non-finite value).
    """
    u_e = gains[G.u_e]
    K_y = gains[G.K_y]
    K_v = gains[G.K_v]
    K_a = gains[G.K_a]
    if gains[G.mode] < 0.5:
        u = u_e - K_y * (y - yd) - K_v * v - K_a * a
    else:
        u = (u_e - K_y * (y - yd) - K_v * (v - vd) - K_a * (a - ad)
             + (jd + gains[G.a1] * ad + gains[G.a2] * vd) / gains[G.b0])
    if not math.isfinite(u):
        return 0.0
    return min(max(u, -1.0), 1.0)


def default_poles(lm, w_c=50.0, zeta=0.2):
    """Default closed-loop poles [rad/s]: ``-w_c`` and ``w_h (-zeta +- j sqrt(1 - zeta^2))``
    with ``w_h = sqrt(lm.a2)`` the hydraulic natural frequency of the linear model ``lm``."""
    w_h = math.sqrt(lm.a2)
    wd = w_h * math.sqrt(1.0 - zeta * zeta)
    return np.array([-w_c, -zeta * w_h + 1j * wd, -zeta * w_h - 1j * wd])


@document_fields
@dataclass(frozen=True)
class LinearStateFeedback:
    """Linear state feedback of eq. (22) (sign fixed); build it with :meth:`design`.

    Each field declares its unit, range and meaning once (:func:`ehservo.fields.quantity`);
    ``k_i`` = 0 (default) means no integral action (:mod:`ehservo.control.integral`).
    """

    K_y: float = quantity(unit="1/m", doc="position gain", bounds=(0, None), strict="low")
    K_v: float = quantity(unit="s/m", doc="velocity gain")
    K_a: float = quantity(unit="s^2/m", doc="acceleration gain")
    u_e: float = quantity(0.0, unit="-", doc="equilibrium input", bounds=(-1, 1))
    mode: str = quantity("paper", unit=None, doc="'paper' (eq. (22)) or 'tracking' (error "
                         "feedback + feedforward)", choices=tuple(_MODES))
    a1: float = quantity(0.0, unit="1/s", doc="the model's Brunovsky coefficient of y'', used "
                         "by the feedforward")
    a2: float = quantity(0.0, unit="1/s^2", doc="the model's Brunovsky coefficient of y', "
                         "used by the feedforward")
    b0: float = quantity(1.0, unit="m/s^3", doc="the model's input gain per unit u, used by "
                         "the feedforward", bounds=(0, None), strict="low")
    k_i: float = quantity(0.0, unit="1/(m s)", doc="integral gain at the valve input (0: no "
                          "integral action)", bounds=(0, None))
    u_i_max: float = quantity(0.05, unit="-", doc="clamp of the integral, fraction of rated "
                              "input", bounds=(0, 1), strict="low")

    def __post_init__(self):
        check_fields(self)

    @classmethod
    def design(cls, model_params=None, y0=0.0, poles=None, char_poly=None, mode="paper",
               u_e=None, k_i=0.0, u_i_max=0.05):
        """Place the poles of the linearised model (states [y, v, a]) at ``y0`` [m].

        Parameters
        ----------
        model_params : BenchParams or None
            The controller's model (default ``design_params()``: paper bench, smoothed
            friction).
        y0 : float
            Operating point, position from mid-stroke [m].
        poles : array_like or None
            3 closed-loop poles [rad/s] (complex ones in conjugate pairs).
        char_poly : array_like or None
            ``[1, q2, q1, q0]`` [-, 1/s, 1/s^2, 1/s^3], alternative to ``poles``. Neither
            given: :func:`default_poles`.
        mode : str
            ``"paper"`` or ``"tracking"`` (see the module docstring).
        u_e : float or None
            Equilibrium input [-] (None: the model's ``u_op``, 0 without leakage).
        k_i : float
            Integral gain [1/(m s)], >= 0 (0: none; :mod:`ehservo.control.integral`).
        u_i_max : float
            Clamp of the integral [fraction of rated input], in (0, 1].

        Returns
        -------
        LinearStateFeedback
        """
        mp = design_params() if model_params is None else model_params
        if not isinstance(mp, BenchParams):
            raise ValueError(f"model_params must be a BenchParams or None, got {mp!r}")
        lm = linearize(mp, y0=float(y0), form="yva")
        if poles is not None and char_poly is not None:
            raise ValueError("give poles or char_poly, not both")
        if char_poly is None:
            pl = default_poles(lm) if poles is None else np.asarray(poles, dtype=complex)
            if pl.shape != (3,) or not np.all(np.isfinite(pl)):
                raise ValueError(f"poles must be 3 finite values, got {poles!r}")
            if np.any(pl.real >= 0):
                raise ValueError(f"poles must have negative real parts, got {poles!r}")
            q = np.poly(pl)
            if np.max(np.abs(q.imag)) > 1e-9 * np.max(np.abs(q)):
                raise ValueError(f"complex poles must come in conjugate pairs, got {poles!r}")
            q = q.real
        else:
            q = np.asarray(char_poly, dtype=float)
            if q.shape != (4,) or q[0] != 1.0 or not np.all(np.isfinite(q)):
                raise ValueError(f"char_poly must be [1, q2, q1, q0] (finite), got {char_poly!r}")
            if np.any(np.roots(q).real >= 0):
                raise ValueError(f"char_poly must be Hurwitz, got {char_poly!r}")
        q2, q1, q0 = q[1], q[2], q[3]
        return cls(K_y=float(q0 / lm.b0), K_v=float((q1 - lm.a2) / lm.b0),
                   K_a=float((q2 - lm.a1) / lm.b0),
                   u_e=lm.u_op if u_e is None else float(u_e), mode=mode,
                   a1=lm.a1, a2=lm.a2, b0=lm.b0, k_i=k_i, u_i_max=u_i_max)

    def __repr__(self):
        extra = f", k_i={self.k_i:.4g}, u_i_max={self.u_i_max:.4g}" if self.k_i else ""
        return (f"LinearStateFeedback(K_y={self.K_y:.4g}, K_v={self.K_v:.4g}, "
                f"K_a={self.K_a:.4g}, u_e={self.u_e:.4g}, mode={self.mode!r}{extra})")

    @property
    def K(self):
        """Feedback row ``[K_y, K_v, K_a]`` for ``u = -K x`` on the states [y, v, a]."""
        return np.array([self.K_y, self.K_v, self.K_a])

    def gains_array(self):
        """``[u_e, K_y, K_v, K_a, mode, a1, a2, b0]`` float64 (:data:`LIN_GAINS_LAYOUT`)."""
        values = {n: getattr(self, n) for n in LIN_GAINS_LAYOUT}
        values["mode"] = float(_MODES[self.mode])
        return np.array([values[n] for n in LIN_GAINS_LAYOUT], dtype=np.float64)

    @property
    def gains(self):
        """Alias of :meth:`gains_array`."""
        return self.gains_array()

    def __call__(self, ref4, y, p1, p2, pP, pT, v_hat, a_hat):
        """u in [-1, 1] from ``ref4 = (y_d, v_d, a_d, a_d')``, y [m], v_hat [m/s], a_hat
        [m/s^2]; the pressures [Pa] are accepted for a common signature and ignored."""
        yd, vd, ad, jd = (float(r) for r in ref4)
        return float(linear_u(yd, vd, ad, jd, float(y), float(v_hat), float(a_hat),
                              self.gains_array()))


register_controller("linear", LinearStateFeedback, builder=LinearStateFeedback.design,
                    loop_kind=linear_u,
                    summary="linear state feedback, eq. (22) with the sign fixed",
                    c_emitter="ehservo.export._law:linear_module")

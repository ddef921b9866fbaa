r"""Desired-compensation backstepping: eq. (16)'s structure without the positive velocity
feedback that makes it wander behind a differentiator.

Why (the error system of eq. (16), linearised at rest): the design model is
``y''' = f3 + g3 u`` with ``f3 = -a2(y) v - a1(v) a - f_leak`` [m/s^3], where
``a2(y) = S^2 beta / M (1/V1 + 1/V2)`` [1/s^2] is the hydraulic stiffness (omega_h^2,
3.1e6 at mid-stroke, 3.4e6 at 50 mm), ``a1(v) = (b + h'(v)) / M`` [1/s] the damping and
``f_leak = S beta C_leak / M (1/V1 + 1/V2) (p1 - p2)``. Eq. (16) cancels ``f3`` at the
ESTIMATED velocity ``v_hat = v + n_v``. Its error obeys ``e1''' + q2 e1'' + q1 e1' + q0 e1 =
(a2 - q1) n_v + (a1 - q2) n_a`` with ``q1 = c1 c2 + c1 c3 + c2 c3 + 2``: the closed loop is
only as stiff as q1 (5.6e5 with (50, 700, 700)), far below a2, so the law feeds back
``(a2 - q1) / g3`` of the velocity ESTIMATE positively, and the position error per unit of
velocity-estimate error is ``(a2 - q1) / q0`` at DC (0.11 m per m/s). No choice of (c1, c2, c3)
with a usable sampled loop reaches ``q1 = a2`` (it needs ``c1 + c2 + c3 >= sqrt(3 a2)``, an
inner gain ~ 3000 1/s at a 1 kHz ZOH): the cure is structural.

The law (desired compensation: the model terms that need noisy states are evaluated where
the states should be; Yao, Bu, Reedy and Chiu, IEEE/ASME Trans. Mechatronics, 2000).
Backstepping with weighted couplings, the hydraulic spring itself being the coupling from e3
back to e2::

    e1 = y - y_d,          alpha_1 = v_d - c1 e1,          e2 = v - alpha_1
    e1' = -c1 e1 + e2
    impose e2' = -gamma1 e1 - c2 e2 + e3:
      alpha_2 = a_d + (c1^2 - gamma1) e1 - (c1 + c2) e2,   e3 = a - alpha_2
    e3' = a' - a_d' + (c1^3 - c1 gamma1 - gamma1 (c1 + c2)) e1
              - (c1^2 - gamma1 + c2 (c1 + c2)) e2 + (c1 + c2) e3
    with a' = f3 + g3 u and the law

      g3 u = a2(y) alpha_1 + a1(v_d) a_d + f_leak + a_d' - k1 e1 - k2 e2 - k3 e3      (DC)
      k1 = c1^3 - 2 c1 gamma1 - c2 gamma1,  k2 = gamma1 - c1^2 - c1 c2 - c2^2,  k3 = c1 + c2 + c3

    the error system is
      e3' = -gamma2 e2 - c3 e3 - Delta,   gamma2 = a2(y),
      Delta = a1(v) a - a1(v_d) a_d   (damping and friction, the part not compensated)

(with ``gamma1 = gamma2 = 1`` and f3 compensated at the estimates this is eq. (16) with (17)
corrected). The stiffness is compensated at the virtual velocity ``alpha_1 = v_d - c1 e1``
(reference and measured position only): ``-a2 v + a2 alpha_1 = -a2 e2`` is the skew
coupling; the damping and friction are compensated along the reference. The law uses the
estimates only through e2 and e3, with small gains, and never cancels a physical stiffness
or damping with them.

Error polynomial (exact states, viscous damping only, ``Delta = (b / M) (a - a_d)``, small
against the c's; with Delta = 0): ``s^3 + q2 s^2 + q1 s + q0``::

    q2 = c1 + c2 + c3
    q1 = c1 c2 + c1 c3 + c2 c3 + gamma1 + gamma2
    q0 = c1 c2 c3 + c1 gamma2 + c3 gamma1

Lyapunov function ``V = e1^2 / 2 + e2^2 / (2 gamma1) + e3^2 / (2 gamma1 gamma2)`` (eq. (21)
weighted so that the couplings are skew): the cross terms cancel and, exactly,

    V' = -c1 e1^2 - c2 e2^2 / gamma1 - (c3 + gamma2' / (2 gamma2)) e3^2 / (gamma1 gamma2)
         - e3 Delta / (gamma1 gamma2),

tested against the closed-loop rhs in ``tests/control/test_desired_compensation.py``.
``gamma2' / gamma2 = (d ln a2 / dy) v`` with ``|d ln a2 / dy| = 2 S^2 |y| / (V0^2 - S^2 y^2)``
(3 1/m at 50 mm: under 1 1/s at the bench's 0.5 m/s). With viscous friction and
``gamma1 = c1^2``, ``Delta = (b / M) (e3 - (c1 + c2) e2)``: the e3 part adds damping and
Young's inequality bounds the cross term by ``c2 e2^2 / (2 gamma1)`` plus
``(b/M)^2 (c1 + c2)^2 / (2 c2 gamma2) e3^2 / (gamma1 gamma2)`` (0.1 1/s here), so V' is
negative definite and the nominal error system is exponentially stable. Dry friction adds a
bounded disturbance (``|h'| <= F_S / v_tanh``), as in eq. (16).

Noise: linearised at rest, the law's net gain on the velocity estimate is
``-(gamma1 + c1 c2 + c1 c3 + c2 c3) / g3`` (negative: damping, not a cancellation), so the
position error per unit velocity-estimate error at DC is ``-(q1 - a2) / q0`` (about
``-1.3e-4 m per m/s`` with the defaults at 50 mm, against 0.114 for eq. (16) with
(50, 700, 700)); :func:`ehservo.analysis.error_sensitivity` gives the numbers.

Gains (the rule; c's in 1/s, gamma1 in 1/s^2): for c2, c3 << omega_h the polynomial is close
to ``(s + c1)(s^2 + (c2 + c3) s + a2)``: c1 is the position bandwidth; c2 + c3 is the damping
the law tries to add to the hydraulic mode, which a 1 kHz zero-order hold with the 1 kHz
spool cannot deliver (omega_h T ~ 1.8-2.3 rad: the sampled loop's hydraulic pair gets LESS
damped as c2 = c3 grow; with c2 = c3 = 300 the friction-free sampled linearisation is
unstable with exact states, |z| = 1.007, while the continuous model says zeta ~ 0.15). The
criterion uses the loop without the dry friction's presliding slope, i.e. the piston moving
faster than v_tanh (1 mm/s): that slope damps the mode strongly at rest (|z| 0.94 for any
c2 = c3 up to 600) and is what lets (50, 300, 300) run without a visible limit cycle on the
ideal simulated bench (exact states, sine: u varies 1.3 1/s against 0.97), but a real
bench's presliding friction is not a damper to design on. Hence:

- c1 = 50: the bandwidth of the two other laws (linear: slowest pole 50 rad/s; eq. (16):
  c1 = 50), so the three are compared at equal bandwidth. c1 trades two errors: below c1
  the loop follows the measured position (e / n_y = -1 at DC), so the position noise passes
  up to about c1 (final-hold peak-to-peak with the ARD: 6 um at c1 = 50, 8 um at 100 (seed
  0), 8.5-11 um over seeds 0-4 at 125, both with c2 = c3 = 50; 10 um asked), while a
  valve-gain error of the model leaves about (dR / R) v_d / c1 (sine, R 20 % low: 0.63 mm
  max at 50, 0.32 mm at 100, 0.26 mm at 125). 50 keeps the noise criterion with margin; a
  bench whose valve gain is poorly known may prefer c1 = 100 (sampled margin 0.977 with
  c2 = c3 = 50);
- gamma1 = c1^2: no position term in alpha_2 (``alpha_2 = a_d - (c1 + c2) e2``);
- c2 = c3 = 100: the largest round value for which the sampled loop (1 kHz ZOH, spool,
  exact states, :func:`ehservo.analysis.error_sensitivity`) keeps every pole inside
  ``|z| <= 0.98`` (decay >= 20 1/s; the open-loop hydraulic pair has 0.975) at
  y in {-0.1, 0, 0.1} m for the nominal model and each 20 % error of beta or R (worst 0.979;
  150 gives 0.985). Checked in ``tests/analysis``. Between 25 and 100 the simulated
  results barely move (sine 4.5 um, hold 6 um, R 20 % low 0.63 mm); c2 and c3 are the decay
  rates of e2 and e3 in V', so the largest value inside the margin is taken, and its DC
  velocity-noise gain (-1.3e-4 m per m/s) stays 3 orders below eq. (16)'s.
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


@document_fields
@dataclass(frozen=True)
class DesiredCompensation:
    """Desired-compensation backstepping controller (module docstring).

    Each field declares its unit, range and meaning once (:func:`ehservo.fields.quantity`);
    ``c1`` = 50 follows the rule of the module docstring; ``k_i`` = 0 (default) means no
    integral action (:mod:`ehservo.control.integral`).
    """

    c1: float = quantity(50.0, unit="1/s", doc="error-system gain of e1", bounds=(0, None),
                         strict="low")
    c2: float = quantity(100.0, unit="1/s", doc="error-system gain of e2", bounds=(0, None),
                         strict="low")
    c3: float = quantity(100.0, unit="1/s", doc="error-system gain of e3", bounds=(0, None),
                         strict="low")
    gamma1: float | None = quantity(None, unit="1/s^2", doc="coupling e1 -> e2'; None gives "
                                    "c1**2", bounds=(0, None), strict="low", optional=True)
    eps_g: float = quantity(0.05, unit="-", doc="floor of g3 as a fraction of its "
                            "balanced-pressure value", bounds=(0, 1), strict="low")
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

r"""Backstepping position controller, paper eqs. (16)-(21), with the gains derived correctly.

Design model (eqs. (12)-(14), (19)-(20)): ``y' = v``, ``v' = a``, ``a' = f3(X) + g3(X) u``
with ``X = [y, v, a]`` [m, m/s, m/s^2]; f3 [m/s^3] and g3 [m/s^3 per unit u] are
:func:`ehservo.plant.f3_nb` / :func:`ehservo.plant.g3_nb` evaluated with the CONTROLLER's
parameter array ``pm`` (which may differ from the simulated bench) and the measured
pressures p1, p2, pP, pT [Pa].

Law (eq. (16), with eq. (17)'s gains corrected: docs/paper-corrected.md)::

    e1 = y - y_d,   alpha_1 = v_d - c1 e1,   e2 = v - alpha_1,
    alpha_2 = a_d + (c1^2 - 1) e1 - (c1 + c2) e2,   e3 = a - alpha_2
    g3 u = -f3 + a_d' - k1 e1 - k2 e2 - k3 e3
    k1 = c1^3 - 2 c1 - c2,  k2 = 2 - c1^2 - c1 c2 - c2^2,  k3 = c1 + c2 + c3

so that ``V = (e1^2 + e2^2 + e3^2) / 2`` (eq. (21)) has ``V' = -c1 e1^2 - c2 e2^2 - c3 e3^2``.
The derivation and the error dynamics: docs/derivations.md, "Backstepping, eq. (16)"
(checked numerically in ``tests/control/test_backstepping.py``).

Branch of eq. (10): g3 depends on sign(u) through chi_1, chi_2. Inside the physical domain
(11) g3 > 0 on both branches, so sign(u) = sign(w) with ``w = -f3 + a_d' - k.e``; g3 is
evaluated on that branch (sign(0) = +1).

Singularity and saturation: eq. (16) is singular when chi_1 = chi_2 = 0 (p1 = pP, p2 = pT for
u > 0, or p1 = pT, p2 = pP for u < 0), and g3 < 0 outside the domain (pressure noise). We use
``g3_eff = max(g3, eps_g g3_nom)`` (g3 is positive on the selected branch, so the floor keeps
its sign), with ``g3_nom(y) = S beta R / M sqrt((pP - pT)/2) (1/V1 + 1/V2)`` the value at
balanced pressures, then ``u = clip(w / g3_eff, -1, 1)``. A non-finite result gives u = 0
(valve closed).

Design-model friction: f3 contains ``hdot = h'(v) a``. The bench's smoothed dry friction has
``v_tanh = 1 mm/s``, so ``h'(0) = F_S / v_tanh ~ 6e4 N s/m``: fed with a noisy velocity
estimate that term chatters near velocity reversals. :func:`design_params` therefore gives
the controller's model ``v_tanh = 0.02 m/s`` (``h'(0) = 3e3 N s/m``) by default.

Default gains (c1, c2, c3) = (50, 700, 700) [1/s]: the best compromise found in closed-loop
simulations of the paper's trajectories, bounded by the 1 kHz zero-order hold (c2 = c3 up to
about 700 with exact states) and by the law's positive feedback of the velocity estimate,
``(a2 - q1) / g3`` with ``q1 = c1 c2 + c1 c3 + c2 c3 + 2``, which makes the loop wander at
hold behind a differentiator (:mod:`ehservo.control.desired_compensation` is the structural
cure). Why, with the numbers: docs/derivations.md, "Why the default gains are (50, 700,
700)".
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from enum import IntEnum

import numpy as np
from numba import njit

from ehservo.plant import BenchParams, f3_nb, g3_nb
from ehservo.plant.hydraulics import chamber_volumes
from ehservo.plant.params import I_AR, I_BETA, I_M, I_NV, I_R, I_S

from ..checks import check_fields
from ..fields import document_fields, quantity
from .registry import register_controller

__all__ = [
    "BS_GAINS_LAYOUT",
    "DESIGN_V_TANH",
    "Backstepping",
    "backstepping_gains",
    "design_params",
]

#: Layout of the backstepping ``gains`` array: [c1, c2, c3] [1/s], eps_g [-] (g3 floor fraction).
BS_GAINS_LAYOUT = ("c1", "c2", "c3", "eps_g")
#: index of each gain in the array (``gains[G.c1]``), generated from BS_GAINS_LAYOUT
G = IntEnum("G", BS_GAINS_LAYOUT, start=0)
#: tanh smoothing velocity of the controller's design-model dry friction [m/s].
DESIGN_V_TANH = 0.02


def design_params(plant_params=None, v_tanh=DESIGN_V_TANH):
    """Design-model parameters the controllers use by default (SI units).

    A copy of ``plant_params`` (default: the paper bench) with the dry-friction smoothing
    velocity raised to ``max(v_tanh, plant_params.v_tanh)`` [m/s]: ``h'(0)`` drops from
    ``F_S / 1e-3 = 6e4`` to ``F_S / 0.02 = 3e3 N s/m``, so ``hdot = h'(v) a`` in f3 (eq. (19))
    does not amplify velocity-estimate noise near reversals. The valve's null bias and
    hysteresis are set to 0: a controller cannot know them (a datasheet gives only bounds and
    the bias drifts with temperature and supply); its leakage (``K_c0``, ``C_leak``) is kept.
    Returns a :class:`BenchParams`.
    """
    p = BenchParams() if plant_params is None else plant_params
    if not isinstance(p, BenchParams):
        raise ValueError(f"plant_params must be a BenchParams or None, got {type(p).__name__}")
    return replace(p, v_tanh=max(float(v_tanh), p.v_tanh), null_bias=0.0, hysteresis=0.0)


@njit(cache=True, error_model="numpy")
def backstepping_gains(c1, c2, c3):
    """k1, k2, k3 of eq. (17), corrected (the print swaps k1 and k2: docs/paper-corrected.md).

    ``k1 = c1^3 - 2 c1 - c2`` [1/s^3], ``k2 = 2 - c1^2 - c1 c2 - c2^2`` [1/s^2],
    ``k3 = c1 + c2 + c3`` [1/s]; c1, c2, c3 in [1/s].
    """
    return c1**3 - 2.0 * c1 - c2, 2.0 - c1 * c1 - c1 * c2 - c2 * c2, c1 + c2 + c3


@njit(cache=True, error_model="numpy")
def backstepping_u(yd, vd, ad, jd, y, v, a, p1, p2, pP, pT, gains, pm):
    """Backstepping law, eq. (16) with (17) corrected; returns u in [-1, 1].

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
    p1 : float
        Measured chamber-1 pressure, absolute [Pa].
    p2 : float
        Measured chamber-2 pressure, absolute [Pa].
    pP : float
        Measured supply pressure, absolute [Pa].
    pT : float
        Measured tank pressure, absolute [Pa].
    gains : numpy.ndarray, shape (4,)
        ``[c1, c2, c3, eps_g]`` (:data:`BS_GAINS_LAYOUT`, indices :data:`G`).
    pm : numpy.ndarray, shape (N_PARAMS,)
        The controller's design-model parameters (``BenchParams.to_array()``).

    Returns
    -------
    float
        The valve input u in [-1, 1] (0 if the law gives a non-finite value).
    """
    c1 = gains[G.c1]
    c2 = gains[G.c2]
    c3 = gains[G.c3]
    eps_g = gains[G.eps_g]
    e1 = y - yd
    alpha_1 = vd - c1 * e1
    e2 = v - alpha_1
    alpha_2 = ad + (c1 * c1 - 1.0) * e1 - (c1 + c2) * e2
    e3 = a - alpha_2
    k1, k2, k3 = backstepping_gains(c1, c2, c3)
    w = -f3_nb(y, v, a, p1, p2, pm) + jd - k1 * e1 - k2 * e2 - k3 * e3
    branch = 1.0 if w >= 0.0 else -1.0  # sign(u) = sign(w): g3 > 0 on each branch
    g3 = g3_nb(y, p1, p2, pP, pT, branch, pm)
    v1, v2 = chamber_volumes(y, pm)
    g3_nom = (pm[I_S] * pm[I_BETA] / pm[I_M] * pm[I_NV] * pm[I_R]
              * math.sqrt(max(0.5 * (pP - pT), 0.0)) * (1.0 / v1 + pm[I_AR] / v2))
    g3_eff = max(g3, eps_g * g3_nom)
    u = w / g3_eff
    if not math.isfinite(u):
        return 0.0
    return min(max(u, -1.0), 1.0)


def _init_model(law) -> None:
    """Set ``law.model`` to :func:`design_params` when None; refuse anything but a
    :class:`BenchParams` (the message names the law's class)."""
    if law.model is None:
        object.__setattr__(law, "model", design_params())
    elif not isinstance(law.model, BenchParams):
        raise ValueError(
            f"{type(law).__name__}.model must be a BenchParams or None, got {law.model!r}")


@document_fields
@dataclass(frozen=True)
class Backstepping:
    """Backstepping controller, eqs. (16)-(21).

    Each field declares its unit, range and meaning once (:func:`ehservo.fields.quantity`);
    the default gains are chosen for the 1 kHz sampled loop (module docstring).
    """

    c1: float = quantity(50.0, unit="1/s", doc="gain of e1 in the error system (18)",
                         bounds=(0, None), strict="low")
    c2: float = quantity(700.0, unit="1/s", doc="gain of e2 in (18)", bounds=(0, None),
                         strict="low")
    c3: float = quantity(700.0, unit="1/s", doc="gain of e3 in (18)", bounds=(0, None),
                         strict="low")
    eps_g: float = quantity(0.05, unit="-", doc="floor of g3 as a fraction of its "
                            "balanced-pressure value", bounds=(0, 1), strict="low")
    model: BenchParams | None = quantity(None, unit=None, doc="the controller's design "
                                         "model; None gives design_params(BenchParams()) "
                                         "(smoothed friction)", optional=True, repr=False)

    def __post_init__(self):
        check_fields(self)
        _init_model(self)

    @property
    def k(self):
        """(k1, k2, k3) of eq. (17), corrected [1/s^3, 1/s^2, 1/s]."""
        return tuple(float(x) for x in backstepping_gains(self.c1, self.c2, self.c3))

    def gains_array(self):
        """``[c1, c2, c3, eps_g]`` as float64 (layout :data:`BS_GAINS_LAYOUT`)."""
        return np.array([getattr(self, n) for n in BS_GAINS_LAYOUT], dtype=np.float64)

    def model_array(self):
        """The design-model parameter array ``pm`` (``self.model.to_array()``)."""
        return self.model.to_array()

    def __call__(self, ref4, y, p1, p2, pP, pT, v_hat, a_hat):
        """u in [-1, 1] from ``ref4 = (y_d, v_d, a_d, a_d')`` [m, m/s, m/s^2, m/s^3],
        measured y [m] and pressures [Pa], and the estimates v_hat [m/s], a_hat [m/s^2]."""
        yd, vd, ad, jd = (float(r) for r in ref4)
        return float(backstepping_u(yd, vd, ad, jd, float(y), float(v_hat), float(a_hat),
                                    float(p1), float(p2), float(pP), float(pT),
                                    self.gains_array(), self.model_array()))


register_controller("backstepping", Backstepping, loop_kind=backstepping_u,
                    summary="backstepping, eq. (16) with the gains (17) corrected",
                    c_emitter="ehservo.export._law:backstepping_module")

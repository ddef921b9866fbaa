"""Bench parameters of the electrohydraulic actuator (paper section 3, Table 1), SI units.

The numba kernels take the parameters as a float64 array, ``BenchParams.to_array()``, whose
layout is given by the index constants below (``I_M``, ``I_S``, ...) and ``PARAM_NAMES``.

Position convention: ``y`` is measured from mid-stroke (``y = 0`` in eq. (15)), positive up;
the stroke is ``|y| <= l / 2``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace

import numpy as np

from ..checks import check_fields
from ..fields import document_fields, quantity

__all__ = [
    "PARAM_INDEX",
    "PARAM_NAMES",
    "N_PARAMS",
    "BenchParams",
    "as_param_array",
    "centre_leakage_coefficient",
    "dead_volume_for_frequency",
    "index_name",
    "natural_frequency",
]

#: Piston 50 mm, rod 30 mm (paper, Table 1): annular area [m^2].
S_PAPER = math.pi / 4.0 * (0.05**2 - 0.03**2)
#: Moving mass [kg] (paper, Table 1).
M_PAPER = 5.9
#: Stroke [m]: our choice, the LVDT range of 330 mm (section 5); the 50 mm move is then
#: 15 % of the stroke, which is what the printed "0.15 %" must mean.
L_DEFAULT = 0.33
#: Flow coefficient per valve [m^3 s^-1 Pa^-1/2]: MOOG rating 19 l/min at 70 bar total drop,
#: i.e. 35 bar per metering land: R = 3.167e-4 / sqrt(35e5) = 1.693e-7 (docs/paper-corrected.md).
R_VALVE = 19e-3 / 60.0 / math.sqrt(35e5)
#: Effective bulk modulus [Pa]: typical 0.7e9-1.4e9. With y = 30 mm from mid-stroke the
#: 285 Hz figure needs beta > 1.2e9 (beta = 1.2e9 gives V_D ~ 0), so the top of the range.
BETA_DEFAULT = 1.4e9
#: The paper's "dynamics of the actuator around 30 mm" [Hz] and the position [m] we take it
#: at (from mid-stroke, eq. (15) coordinates).
F_HYD_PAPER = 285.0
Y_HYD_PAPER = 0.03


def dead_volume_for_frequency(f_hz, y, *, beta, S, M, l, area_ratio=1.0):
    """Dead volume V_D [m^3] per chamber giving the hydraulic natural frequency ``f_hz`` at ``y``.

    Solves ``(2 pi f)^2 = beta S^2 / M (1/V1(y) + 1/V2(y))`` with eq. (15),
    ``V1,2 = V0 +- S y``, ``V0 = V_D + S l / 2``: with ``Sig = (2 pi f)^2 M / (beta S^2)``,
    ``V0 = (1 + sqrt(1 + Sig^2 (S y)^2)) / Sig``.

    Parameters
    ----------
    f_hz : float
        Natural frequency [Hz].
    y : float
        Position from mid-stroke [m].
    beta : float
        Bulk modulus [Pa].
    S : float
        Piston area [m^2].
    M : float
        Moving mass [kg].
    l : float
        Stroke [m].
    area_ratio : float
        ``A2 / A1`` [-] (single rod, docs/single-rod.md): then ``(2 pi f)^2 = beta / M
        (A1^2 / V1 + A2^2 / V2)`` is solved for ``V_D`` by bisection (``scipy.optimize.
        brentq``); 1 (default) gives the closed form above.

    Raises
    ------
    ValueError
        If no positive dead volume achieves ``f_hz`` (beta too low or stroke too long).
    """
    if area_ratio != 1.0:
        return _dead_volume_unequal(f_hz, y, beta=beta, S=S, M=M, l=l, alpha=area_ratio)
    sig = (2.0 * math.pi * f_hz) ** 2 * M / (beta * S * S)
    sy = S * y
    v0 = (1.0 + math.sqrt(1.0 + sig * sig * sy * sy)) / sig
    v_d = v0 - S * l / 2.0
    if v_d <= 0.0:
        raise ValueError(
            f"no positive dead volume gives {f_hz} Hz at y={y} m with beta={beta} Pa "
            f"(V0 would be {v0:.4g} m^3 < S l / 2 = {S * l / 2:.4g} m^3); raise beta"
        )
    return v_d


def _dead_volume_unequal(f_hz, y, *, beta, S, M, l, alpha):
    from scipy.optimize import brentq

    a2 = alpha * S
    w2 = (2.0 * math.pi * f_hz) ** 2

    def gap(v_d):
        v1 = v_d + S * (0.5 * l + y)
        v2 = v_d + a2 * (0.5 * l - y)
        return beta / M * (S * S / v1 + a2 * a2 / v2) - w2

    lo = 1e-12
    if gap(lo) <= 0.0:
        raise ValueError(
            f"no positive dead volume gives {f_hz} Hz at y={y} m with beta={beta} Pa and "
            f"area_ratio={alpha} (the frequency at V_D -> 0 is lower); raise beta")
    hi = 1.0
    while gap(hi) > 0.0:
        hi *= 10.0
    return brentq(gap, lo, hi, xtol=1e-18, rtol=1e-14)


def centre_leakage_coefficient(Q_c, p_s):
    """Valve-centre leakage coefficient K_c0 [m^3 s^-1 Pa^-1] from a datasheet leakage flow.

    Merritt (Hydraulic Control Systems, 1967, ch. 5): ``K_c0 = Q_c / (2 p_s)``, the null
    flow-pressure coefficient of a valve whose null leakage ``Q_c`` [m^3/s] (supply to return,
    control ports blocked) is measured at supply pressure ``p_s`` [Pa] and passes the lands
    as orifice (turbulent) flow. A purely laminar radial-clearance leakage gives twice this
    (``Q_c / p_s``); the datasheet figure also includes the pilot stage's flow, which never
    reaches the ports, so ``Q_c / (2 p_s)`` is the conservative choice.
    """
    for name, val in (("Q_c", Q_c), ("p_s", p_s)):
        if not (isinstance(val, (int, float, np.floating, np.integer)) and math.isfinite(val)):
            raise ValueError(f"{name} must be a finite number, got {val!r}")
    if Q_c < 0:
        raise ValueError(f"Q_c must be >= 0 [m^3/s], got {Q_c!r}")
    if p_s <= 0:
        raise ValueError(f"p_s must be > 0 [Pa], got {p_s!r}")
    return Q_c / (2.0 * p_s)


#: Typical bench (:meth:`BenchParams.typical_bench`), from the data of MOOG two-stage flow
#: servovalves of the paper's size (760 / G761 series, 19 l/min at 70 bar; series-30 class
#: datasheets give the same kind of figures). Null shift: < 2 % of rated input for a 55 K
#: (100 F) oil-temperature change and < 2 % for a supply change of 80-110 %; we take a valve
#: nulled at commissioning and a 20 K warm-up since: 2 % * 20 / 55.6 = 0.72 %.
TYPICAL_NULL_BIAS = 0.02 * 20.0 / 55.6
#: Threshold < 0.5 % (hysteresis < 3 % is the width of the major loop traced at rated
#: input; near null, where the static error is set, the small-signal width is the threshold):
#: full width of the play on the input [fraction of rated input].
TYPICAL_HYSTERESIS = 0.005
#: Null leakage of the spool lands [m^3/s] at the datasheet supply pressure [Pa]: the
#: class's datasheets give a total internal leakage of order 1 l/min at 210 bar, about half
#: of it pilot flow; we take 0.5 l/min for the lands (an order-of-magnitude figure: check the
#: valve's own data sheet; its static effect is below 1 um, see ehservo.experiments.imperfections).
TYPICAL_Q_C = 0.5e-3 / 60.0
TYPICAL_P_S = 210e5


#: Dead volume per chamber [m^3], computed (not guessed) so that the default bench has
#: 285 Hz at y = 30 mm: 3.23e-5 m^3 = 32 cm^3 (valve ports, block passages, piping).
V_D_DEFAULT = dead_volume_for_frequency(
    F_HYD_PAPER, Y_HYD_PAPER, beta=BETA_DEFAULT, S=S_PAPER, M=M_PAPER, l=L_DEFAULT
)


@document_fields
@dataclass(frozen=True)
class BenchParams:
    """Physical and numerical parameters of the bench (SI units; absolute pressures).

    Each field declares its unit, range and source once (:func:`ehservo.fields.quantity`);
    ``__post_init__`` checks them (:func:`ehservo.checks.check_fields`): bad values raise
    ``ValueError`` naming the field. Use ``dataclasses.replace(p, beta=1.2e9)`` or
    ``BenchParams(beta=1.2e9)`` to override, and :meth:`with_natural_frequency` to
    recompute ``V_D`` for another beta.
    """

    M: float = quantity(M_PAPER, unit="kg", doc="moving mass; paper Table 1",
                        bounds=(0, None), strict="low")
    S: float = quantity(S_PAPER, unit="m^2", doc="annular piston area; paper Table 1, "
                        "pi/4 (0.05^2 - 0.03^2)", bounds=(0, None), strict="low")
    l: float = quantity(L_DEFAULT, unit="m", doc="stroke; choice = LVDT range 330 mm "
                        "(paper sec. 5)", bounds=(0, None), strict="low")
    beta: float = quantity(BETA_DEFAULT, unit="Pa", doc="effective bulk modulus; typical "
                           "value, range 0.7e9-1.4e9", bounds=(0, None), strict="low")
    V_D: float = quantity(V_D_DEFAULT, unit="m^3", doc="dead volume per chamber; computed: "
                          "285 Hz at y = 30 mm", bounds=(0, None), strict="low")
    R: float = quantity(R_VALVE, unit="m^3 s^-1 Pa^-1/2", doc="flow coefficient per valve; "
                        "datasheet: 19 l/min @ 35 bar/land", bounds=(0, None), strict="low")
    n_valves: int = quantity(2, unit="-", doc="identical valves in parallel, same input; "
                             "paper sec. 3", bounds=(0, None), strict="low", integer=True)
    pP: float = quantity(71e5, unit="Pa", doc="supply pressure, absolute; typical (70 bar "
                         "gauge), range 70-210 bar", bounds=(0, None), strict="low")
    pT: float = quantity(1e5, unit="Pa", doc="tank pressure, absolute; typical value, about "
                         "1 bar", bounds=(0, None), strict="low")
    p_min: float = quantity(0.1e5, unit="Pa", doc="cavitation floor, absolute; typical value, "
                            "range 0.01-0.3 bar", bounds=(0, None))
    p_reg: float = quantity(1e5, unit="Pa", doc="sqrt regularisation (laminar transition); "
                            "numerical, range 0.3-3 bar", bounds=(0, None), strict="low")
    C_leak: float = quantity(0.0, unit="m^3 s^-1 Pa^-1", doc="leakage 1 -> 2; optional, "
                             "typical 0-1e-12", bounds=(0, None))
    F_C: float = quantity(40.0, unit="N", doc="Coulomb friction; typical, range 20-200 N "
                          "(paper: 'low')", bounds=(0, None))
    F_S: float = quantity(60.0, unit="N", doc="static (breakaway) friction; typical value, "
                          "range F_C..2 F_C", bounds=(0, None))
    v_s: float = quantity(0.01, unit="m/s", doc="Stribeck velocity; typical value, range "
                          "0.005-0.05", bounds=(0, None), strict="low")
    v_tanh: float = quantity(1e-3, unit="m/s", doc="tanh smoothing velocity of sign(v); "
                             "numerical, range 1e-4..5e-3", bounds=(0, None), strict="low")
    b: float = quantity(300.0, unit="N s/m", doc="viscous friction; typical value, range "
                        "100-2000", bounds=(0, None))
    g_y: float = quantity(-9.81, unit="m/s^2", doc="gravity along +y; paper eq. (7) -M g: "
                          "vertical bench, y up")
    omega_v: float = quantity(2 * math.pi * 1000.0, unit="rad/s", doc="spool natural "
                              "frequency; paper: 1 kHz at 5 %", bounds=(0, None),
                              strict="low")
    zeta_v: float = quantity(0.7, unit="-", doc="spool damping ratio; typical value, range "
                             "0.5-0.9", bounds=(0, None), strict="low")
    rate_v: float = quantity(2000.0, unit="1/s", doc="spool rate limit, full openings per s; "
                             "typical, ~300 Hz at 100 %", bounds=(0, None), strict="low")
    k_stop: float = quantity(1e7, unit="N/m", doc="end-stop stiffness beyond |y| = l/2; "
                             "numerical choice", bounds=(0, None))
    c_stop: float = quantity(1e4, unit="N s/m", doc="end-stop damping; numerical choice "
                             "(~0.65 of critical)", bounds=(0, None))
    # ---- bench imperfections; 0 = the ideal valve ---------------------------------------
    null_bias: float = quantity(0.0, unit="-", doc="valve null bias, fraction of rated input "
                                "(larger is a faulty valve); MOOG G761: null shift < 2 %",
                                bounds=(-0.25, 0.25))
    hysteresis: float = quantity(0.0, unit="-", doc="input play, full width, fraction of rated "
                                 "input; G761: threshold < 0.5 %, hyst. < 3 %",
                                 bounds=(0, 0.5))
    K_c0: float = quantity(0.0, unit="m^3 s^-1 Pa^-1", doc="valve-centre leakage per valve; "
                           "Merritt K_c0 = Q_c / (2 p_s)", bounds=(0, None))
    # ---- single-rod cylinders; 1 = the paper's double rod --------------------------------
    area_ratio: float = quantity(1.0, unit="-", doc="chamber 2's annular area over chamber "
                                 "1's, A2 / A1 (A1 = S; 0.6 for a 63/40 mm single rod)",
                                 bounds=(0, 10), strict="low")

    def __post_init__(self):
        check_fields(self)
        if not self.p_min < self.pT:
            raise ValueError(f"BenchParams.p_min must be < pT, got {self.p_min!r} >= {self.pT!r}")
        if not self.pT < self.pP:
            raise ValueError(f"BenchParams.pP must be > pT, got {self.pP!r} <= {self.pT!r}")

    # ---- presets ------------------------------------------------------------------------
    @classmethod
    def ideal(cls, **overrides):
        """The ideal bench: no null bias, no hysteresis, no valve-centre leakage.

        Equal to ``BenchParams()`` (the default); its closed-loop runs are pinned by
        stored digests (``tests/plant/test_bench_imperfections.py``).
        """
        return cls(null_bias=0.0, hysteresis=0.0, K_c0=0.0, **overrides)

    @classmethod
    def typical_bench(cls, **overrides):
        """A real bench's valves, from datasheet figures (module constants ``TYPICAL_*``).

        ``null_bias`` = 0.72 % (datasheet null shift scaled to a 20 K warm-up since the
        valve was nulled), ``hysteresis`` = 0.5 % (the threshold), ``K_c0`` from a land
        leakage of 0.5 l/min at 210 bar (Merritt's ``Q_c / (2 p_s)``). Everything else as
        the default bench; ``overrides`` change any field.
        """
        kw = {"null_bias": TYPICAL_NULL_BIAS, "hysteresis": TYPICAL_HYSTERESIS,
              "K_c0": centre_leakage_coefficient(TYPICAL_Q_C, TYPICAL_P_S)}
        kw.update(overrides)
        return cls(**kw)

    # ---- derived quantities -------------------------------------------------------------
    @property
    def V0(self):
        """Chamber-1 volume at mid-stroke [m^3], eq. (15): ``V0 = V_D + S l / 2``."""
        return self.V_D + self.S * self.l / 2.0

    @property
    def A1(self):
        """Piston area of chamber 1 [m^2] (the one that grows with y): ``S``."""
        return self.S

    @property
    def A2(self):
        """Piston area of chamber 2 [m^2]: ``area_ratio * S`` (``S`` for the double rod)."""
        return self.S * self.area_ratio

    @property
    def R_total(self):
        """Flow coefficient of the valves together [m^3 s^-1 Pa^-1/2]: the paper's R of eq. (9)."""
        return self.n_valves * self.R

    def volumes(self, y):
        """Chamber volumes ``(V1, V2)`` [m^3] at position ``y`` [m], eq. (15) with unequal
        areas: ``V1 = V_D + A1 (l/2 + y)``, ``V2 = V_D + A2 (l/2 - y)`` (docs/single-rod.md)."""
        y = np.asarray(y)
        if self.area_ratio == 1.0:
            return self.V0 + self.S * y, self.V0 - self.S * y
        a2 = self.A2
        return self.V0 + self.S * y, (self.V_D + 0.5 * a2 * self.l) - a2 * y

    def velocity_capacity(self):
        """Steady piston speeds [m/s] at full opening, ``(v_extend, v_retract)`` (> 0 each).

        The valve's no-load flow against the load of gravity only (friction neglected): at
        ``u = +1``, ``A1 v = R_tot sqrt(pP - p1)``, ``A2 v = R_tot sqrt(p2 - pT)`` and
        ``A1 p1 - A2 p2 = -M g_y`` give ``v^2 = R_tot^2 (A1 pP - A2 pT + M g_y) / (A1^3 +
        A2^3)``; at ``u = -1``, ``v^2 = R_tot^2 (A2 pP - A1 pT - M g_y) / (A1^3 + A2^3)``
        (eqs. (9)-(10) with the exact root; ``R_tot sqrt((pP - pT) / 2) / S`` for the double
        rod without load). A reference faster than these cannot be followed at all; a
        closed loop needs a margin below them. A direction the load stalls gives 0.
        """
        a1, a2 = self.A1, self.A2
        den = a1 ** 3 + a2 ** 3
        w = self.M * self.g_y
        ext = max(a1 * self.pP - a2 * self.pT + w, 0.0) / den
        ret = max(a2 * self.pP - a1 * self.pT - w, 0.0) / den
        return self.R_total * math.sqrt(ext), self.R_total * math.sqrt(ret)

    def to_array(self):
        """Parameters as a float64 array of shape ``(N_PARAMS,)``, layout ``PARAM_NAMES``."""
        return np.array([float(getattr(self, n)) for n in PARAM_NAMES], dtype=np.float64)

    @classmethod
    def from_array(cls, arr):
        """Inverse of :meth:`to_array`."""
        arr = np.asarray(arr, dtype=np.float64)
        if arr.shape != (N_PARAMS,):
            raise ValueError(f"parameter array must have shape ({N_PARAMS},), got {arr.shape}")
        kw = {n: float(x) for n, x in zip(PARAM_NAMES, arr, strict=True)}
        kw["n_valves"] = int(round(kw["n_valves"]))
        return cls(**kw)

    def as_dict(self):
        """Fields as a plain dict (SI units)."""
        return asdict(self)

    def replace(self, **changes):
        """Copy with some fields changed (validated)."""
        return replace(self, **changes)

    @classmethod
    def with_natural_frequency(cls, f_hz=F_HYD_PAPER, y=Y_HYD_PAPER, **overrides):
        """Parameters with ``V_D`` recomputed so that ``natural_frequency(p, y) == f_hz``.

        Parameters
        ----------
        f_hz : float
            Target natural frequency [Hz] (paper: 285 Hz).
        y : float
            Position from mid-stroke [m] (paper: 30 mm).
        **overrides
            Other fields of :class:`BenchParams` (``V_D`` may not be given).
        """
        if "V_D" in overrides:
            raise ValueError("BenchParams.V_D is computed by with_natural_frequency; omit it")
        base = cls(**overrides)
        v_d = dead_volume_for_frequency(f_hz, y, beta=base.beta, S=base.S, M=base.M, l=base.l,
                                        area_ratio=base.area_ratio)
        return replace(base, V_D=v_d)


#: Layout of ``BenchParams.to_array()``: ``arr[i]`` is the field ``PARAM_NAMES[i]``.
PARAM_NAMES = tuple(f.name for f in fields(BenchParams))
N_PARAMS = len(PARAM_NAMES)

#: kernel index names that are not the rule's ``"I_" + name.upper()`` without underscores
#: (short where the kernels' formulas use them often)
_INDEX_ALIASES = {"n_valves": "I_NV", "omega_v": "I_WV", "zeta_v": "I_ZV", "rate_v": "I_RV",
                  "null_bias": "I_NULLB", "hysteresis": "I_HYST", "area_ratio": "I_AR"}


def index_name(name: str) -> str:
    """The module constant holding the position of field ``name`` in :data:`PARAM_NAMES`.

    ``"beta"`` -> ``"I_BETA"``, ``"V_D"`` -> ``"I_VD"``, ``"n_valves"`` -> ``"I_NV"``.
    """
    return _INDEX_ALIASES.get(name, "I_" + name.upper().replace("_", ""))


#: field name -> its index in ``to_array()``; the constants ``I_M``, ``I_S``, ``I_BETA``, ...
#: below are generated from it (module-level ints, which numba compiles as constants)
PARAM_INDEX = {n: i for i, n in enumerate(PARAM_NAMES)}
globals().update({index_name(n): i for n, i in PARAM_INDEX.items()})


def as_param_array(params):
    """Return the float64 parameter array for ``params`` (shape ``(N_PARAMS,)``).

    ``params`` may be None (paper bench), a :class:`BenchParams`, a dict of field overrides
    (python-control passes dicts), or an array already laid out as ``BenchParams.to_array()``.
    """
    if params is None:
        return BenchParams().to_array()
    if isinstance(params, BenchParams):
        return params.to_array()
    if isinstance(params, dict):
        return BenchParams(**params).to_array()
    arr = np.ascontiguousarray(params, dtype=np.float64)
    if arr.shape != (N_PARAMS,):
        raise ValueError(f"parameter array must have shape ({N_PARAMS},), got {arr.shape}")
    return arr


def natural_frequency(params=None, y=Y_HYD_PAPER):
    """Hydraulic natural frequency [Hz] at position ``y`` [m] (from mid-stroke).

    ``f = sqrt(beta S^2 / M (1/V1(y) + 1/V2(y))) / (2 pi)`` with eq. (15); the third row of
    eq. (13) (spring term) over ``M``; a single rod (``area_ratio`` alpha) has
    ``beta S^2 / M (1/V1 + alpha^2/V2)`` (docs/single-rod.md). Accepts scalar or array ``y``
    (same shape out).

    Examples
    --------
    >>> round(natural_frequency(BenchParams(), y=0.03), 1)   # the paper's 285 Hz at 30 mm
    285.0
    """
    p = BenchParams() if params is None else params
    v1, v2 = p.volumes(y)
    ar = p.area_ratio
    w2 = p.beta * p.S**2 / p.M * (1.0 / v1 + (1.0 / v2 if ar == 1.0 else ar * ar / v2))
    f = np.sqrt(w2) / (2.0 * math.pi)
    return float(f) if np.ndim(f) == 0 else f

"""Sensors of the bench (paper section 5): LVDT position and four pressure transducers.

Each reading = true value + noise, clipped to the sensor range, then quantised by the
16-bit ADC of the dSPACE 1104 over that range. Noise is either bounded (``"uniform"``, the
default: each reading is off by at most ``accuracy * full_scale``, the interpretation of
the accuracy class the differentiators' bounded-noise assumption eq. (1) needs) or
``"gaussian"`` (standard deviation = the same bound / 3). Seeded numpy Generator: the same
seed gives the same readings.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from numba import njit

from ..checks import check_fields
from ..fields import document_fields, quantity
from .params import BenchParams

__all__ = ["SENSOR_CHANNELS", "SN", "SensorParams", "Sensors", "adc_quantise",
           "adc_quantise_array"]

#: the five sensors, in the column order of :meth:`Sensors.noise_block` and the row order of
#: :meth:`Sensors.adc_array`: position y [m], pressures p1, p2, pP, pT [Pa]
SENSOR_CHANNELS = ("y", "p1", "p2", "pP", "pT")
#: index of each sensor channel (``adc[SN.p1, 0]``), generated from SENSOR_CHANNELS
SN = IntEnum("SN", SENSOR_CHANNELS, start=0)


@njit(cache=True, inline="always", error_model="numpy")
def adc_quantise(x, lo, hi, bits):
    """One ADC reading: the only quantiser of the package (sensors, closed loop, test signals).

    ``lo + min(floor((clip(x, lo, hi) - lo) / lsb + 0.5), 2**bits - 1) * lsb`` with
    ``lsb = (hi - lo) / 2**bits``: rounding to the nearest code, ties upwards.

    Parameters
    ----------
    x : float
        The value to read (unit of the range, e.g. m or Pa).
    lo : float
        Bottom of the range (same unit).
    hi : float
        Top of the range (same unit), > ``lo``.
    bits : float
        Resolution [bit].

    Returns
    -------
    float
        The quantised reading (same unit).
    """
    return adc_quantise_levels(x, lo, hi, 2.0**bits)


@njit(cache=True, error_model="numpy")
def adc_quantise_levels(x, lo, hi, levels):
    """:func:`adc_quantise` with ``levels = 2.0**bits`` given (a loop computes it once).

    Parameters
    ----------
    x : float
        The value to read (unit of the range).
    lo : float
        Bottom of the range (same unit).
    hi : float
        Top of the range (same unit), > ``lo``.
    levels : float
        Number of ADC codes, ``2.0**bits`` [-].

    Returns
    -------
    float
        The quantised reading (same unit), identical to ``adc_quantise(x, lo, hi, bits)``.
    """
    lsb = (hi - lo) / levels
    if x < lo:
        x = lo
    elif x > hi:
        x = hi
    code = np.floor((x - lo) / lsb + 0.5)
    top = levels - 1.0
    if code > top:
        code = top
    return lo + code * lsb


@njit(cache=True, error_model="numpy")
def _adc_quantise_into(x, lo, hi, bits, out):
    for i in range(x.shape[0]):
        out[i] = adc_quantise(x[i], lo, hi, bits)


def adc_quantise_array(x, lo, hi, bits):
    """:func:`adc_quantise` element-wise.

    Parameters
    ----------
    x : array_like
        Values to read (unit of the range).
    lo : float
        Bottom of the range.
    hi : float
        Top of the range, > ``lo``.
    bits : int
        Resolution [bit].

    Returns
    -------
    numpy.ndarray
        The readings, shape of ``x``.
    """
    arr = np.asarray(x, dtype=np.float64)
    flat = np.ascontiguousarray(arr.reshape(-1))
    out = np.empty_like(flat)
    _adc_quantise_into(flat, float(lo), float(hi), float(bits), out)
    return out.reshape(arr.shape)


@document_fields
@dataclass(frozen=True)
class SensorParams:
    """Sensor ranges and accuracies (SI units; pressures absolute).

    Each field declares its unit, range and source once (:func:`ehservo.fields.quantity`);
    bad values raise ``ValueError`` naming the field.
    """

    y_range: float = quantity(0.33, unit="m", doc="LVDT measuring range, centred on "
                              "mid-stroke; paper sec. 5", bounds=(0, None), strict="low")
    y_noise: float = quantity(10e-6, unit="m", doc="LVDT noise bound; typical value (~2 LSB, "
                              "as in the differentiator acceptance tests), range 1e-6..5e-5",
                              bounds=(0, None))
    adc_bits: int = quantity(16, unit="bit", doc="ADC resolution (<= 52: float64 "
                             "resolution); dSPACE DS1104 datasheet (LSB 5.0 um on 330 mm)",
                             bounds=(1, 52), integer=True)
    p_fs: float = quantity(100e5, unit="Pa", doc="chamber sensors full scale; choice: "
                           "0-100 bar for pP = 71 bar abs", bounds=(0, None), strict="low")
    p_acc: float = quantity(0.001, unit="-", doc="chamber accuracy, fraction of full scale; "
                            "paper sec. 5 (0.1 %)", bounds=(0, None))
    pP_fs: float = quantity(100e5, unit="Pa", doc="supply sensor full scale; choice, "
                            "0-100 bar", bounds=(0, None), strict="low")
    pP_acc: float = quantity(0.0015, unit="-", doc="supply accuracy, fraction of full scale; "
                             "paper sec. 5 (0.15 %)", bounds=(0, None))
    pT_fs: float = quantity(10e5, unit="Pa", doc="tank sensor full scale; choice, 0-10 bar",
                            bounds=(0, None), strict="low")
    pT_acc: float = quantity(0.0025, unit="-", doc="tank accuracy, fraction of full scale; "
                             "paper sec. 5 (0.25 %)", bounds=(0, None))
    noise: str = quantity("uniform", unit=None, doc="noise model: 'uniform' (bounded) or "
                          "'gaussian' (sigma = bound / 3)", choices=("uniform", "gaussian"))

    def __post_init__(self):
        check_fields(self)

    @property
    def y_lsb(self):
        """LVDT quantisation step [m]: ``y_range / 2**adc_bits`` (5.04 um by default)."""
        return self.y_range / 2**self.adc_bits


class Sensors:
    """Seeded sensor models: ``Sensors(params, seed).read(y, p1, p2)``.

    Parameters
    ----------
    params : BenchParams or None
        The bench (true supply and tank pressures pP, pT [Pa]); None: the paper bench.
    seed : int, numpy.random.Generator or None
        Random source; an int repeats runs exactly.
    sensor_params : SensorParams or None
        Sensor accuracies and ranges (None: the defaults above).
    """

    def __init__(self, params=None, seed=0, sensor_params=None):
        self.params = BenchParams() if params is None else params
        self.sp = SensorParams() if sensor_params is None else sensor_params
        self.rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)

    def _noise(self, bound, shape):
        if bound == 0.0:
            return np.zeros(shape)
        if self.sp.noise == "uniform":
            return self.rng.uniform(-bound, bound, shape)
        return self.rng.normal(0.0, bound / 3.0, shape)

    def _adc(self, x, lo, hi):
        return adc_quantise_array(x, lo, hi, self.sp.adc_bits)

    def read_all(self, y, p1, p2, pP=None, pT=None):
        """Vectorised readings.

        Parameters
        ----------
        y : array_like
            True position from mid-stroke [m], shape (N,) or scalar.
        p1 : array_like
            True chamber-1 pressure [Pa] (broadcast with y).
        p2 : array_like
            True chamber-2 pressure [Pa] (broadcast with y).
        pP : array_like or None
            True supply pressure [Pa] (default: the bench's).
        pT : array_like or None
            True tank pressure [Pa] (default: the bench's).

        Returns
        -------
        tuple of numpy.ndarray
            ``(y_meas [m], p1_meas, p2_meas, pP_meas, pT_meas [Pa])``, arrays of the
            broadcast shape. Reading order of the random draws: y, p1, p2, pP, pT for the
            whole block.
        """
        sp = self.sp
        pP = self.params.pP if pP is None else pP
        pT = self.params.pT if pT is None else pT
        y, p1, p2, pP, pT = np.broadcast_arrays(*(np.asarray(z, dtype=np.float64)
                                                  for z in (y, p1, p2, pP, pT)))
        sh = y.shape
        half = 0.5 * sp.y_range
        ym = self._adc(y + self._noise(sp.y_noise, sh), -half, half)
        p1m = self._adc(p1 + self._noise(sp.p_acc * sp.p_fs, sh), 0.0, sp.p_fs)
        p2m = self._adc(p2 + self._noise(sp.p_acc * sp.p_fs, sh), 0.0, sp.p_fs)
        pPm = self._adc(pP + self._noise(sp.pP_acc * sp.pP_fs, sh), 0.0, sp.pP_fs)
        pTm = self._adc(pT + self._noise(sp.pT_acc * sp.pT_fs, sh), 0.0, sp.pT_fs)
        return ym, p1m, p2m, pPm, pTm

    def noise_block(self, n):
        """Noise of ``n`` consecutive readings of the five sensors, (n, 5) [m, Pa x 4].

        Columns y, p1, p2, pP, pT; drawn like :meth:`read_all` (one block per sensor), so a
        closed loop can add them to the true values it only knows tick by tick.
        """
        sp = self.sp
        return np.column_stack([
            self._noise(sp.y_noise, n), self._noise(sp.p_acc * sp.p_fs, n),
            self._noise(sp.p_acc * sp.p_fs, n), self._noise(sp.pP_acc * sp.pP_fs, n),
            self._noise(sp.pT_acc * sp.pT_fs, n),
        ])

    def adc_array(self):
        """ADC ranges for numba callers: (5, 2) [[lo, hi], ...] of y [m], p1, p2, pP, pT [Pa].

        A reading is :func:`adc_quantise` ``(x, lo, hi, adc_bits)`` (``adc_bits`` of
        :class:`SensorParams`).
        """
        sp = self.sp
        half = 0.5 * sp.y_range
        return np.array([[-half, half], [0.0, sp.p_fs], [0.0, sp.p_fs], [0.0, sp.pP_fs],
                         [0.0, sp.pT_fs]])

    def read(self, y, p1, p2, pP=None, pT=None):
        """One sample: like :meth:`read_all` for scalars, returns a tuple of 5 floats [m, Pa]."""
        return tuple(float(z) for z in self.read_all(y, p1, p2, pP, pT))

"""Analytic test signals, a bench-like position sensor, and error measures.

Used by the tests, the benchmarks and the examples; also handy for users comparing methods
on signals with known derivatives.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ..plant.sensors import SensorParams

__all__ = [
    "TestSignal",
    "sine",
    "quintic_move",
    "polynomial",
    "exp_sine",
    "measure",
    "rms_errors",
    "oracle_levant",
    "oracle_kalman",
    "noise_variance",
    "BENCH_NOISE",
    "BENCH_LSB",
]

#: bound of the uniform LVDT noise of the acceptance tests [m] (+-10 um; SensorParams.y_noise)
BENCH_NOISE = SensorParams().y_noise
#: ADC quantisation step [m] of the bench's LVDT: 16 bit over 330 mm is 5.0 um
BENCH_LSB = SensorParams().y_lsb


@dataclass(frozen=True)
class TestSignal:
    """A sampled signal with its exact derivatives.

    Attributes
    ----------
    t : (N,) sample times [s].
    y, v, a : (N,) the signal (unit U) and its first two derivatives (U/s, U/s^2).
    jerk_max : float, max |f'''| over the signal [U/s^3] (Levant's L for order 2).
    name : str
    """

    __test__ = False  # not a pytest test class

    t: np.ndarray
    y: np.ndarray
    v: np.ndarray
    a: np.ndarray
    jerk_max: float
    name: str = ""

    @property
    def truth(self) -> np.ndarray:
        """(N, 3) array [y, v, a]."""
        return np.stack([self.y, self.v, self.a], axis=1)


def _time(duration: float, dt: float) -> np.ndarray:
    return np.arange(int(round(duration / dt))) * dt


def sine(amplitude: float, frequency: float, duration: float = 6.0, dt: float = 1e-3,
         phase: float = 0.0) -> TestSignal:
    """``amplitude * sin(2 pi frequency t + phase)``; amplitude in U, frequency in Hz."""
    t = _time(duration, dt)
    w = 2 * np.pi * frequency
    ph = w * t + phase
    return TestSignal(t, amplitude * np.sin(ph), amplitude * w * np.cos(ph),
                      -amplitude * w**2 * np.sin(ph), abs(amplitude) * w**3,
                      f"sine {amplitude:g} U at {frequency:g} Hz")


def quintic_move(distance: float = 0.05, move_time: float = 1.0, hold: float = 1.0,
                 duration: float = 3.0, dt: float = 1e-3) -> TestSignal:
    """Rest-to-rest quintic of ``distance`` U in ``move_time`` s after a ``hold`` s rest."""
    t = _time(duration, dt)
    tau = np.clip((t - hold) / move_time, 0.0, 1.0)
    D, T = distance, move_time
    y = D * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)
    v = D / T * (30 * tau**2 - 60 * tau**3 + 30 * tau**4)
    a = D / T**2 * (60 * tau - 180 * tau**2 + 120 * tau**3)
    return TestSignal(t, y, v, a, 60 * abs(D) / T**3,
                      f"quintic {distance:g} U in {move_time:g} s")


def polynomial(coeffs, duration: float = 2.0, dt: float = 1e-3) -> TestSignal:
    """Polynomial ``sum c_i t^i`` (``coeffs`` in increasing powers)."""
    t = _time(duration, dt)
    p = np.polynomial.Polynomial(coeffs)
    j = np.abs(p.deriv(3)(t)).max() if len(coeffs) > 3 else 0.0
    return TestSignal(t, p(t), p.deriv(1)(t), p.deriv(2)(t), float(j), f"polynomial {coeffs}")


def exp_sine(amplitude: float = 0.05, frequency: float = 0.7, decay: float = 0.2,
             duration: float = 6.0, dt: float = 1e-3) -> TestSignal:
    """``amplitude exp(-decay t) sin(2 pi frequency t)`` (decay in 1/s)."""
    t = _time(duration, dt)
    w, d = 2 * np.pi * frequency, decay
    e, s, c = np.exp(-d * t), np.sin(w * t), np.cos(w * t)
    y = amplitude * e * s
    v = amplitude * e * (-d * s + w * c)
    a = amplitude * e * ((d * d - w * w) * s - 2 * d * w * c)
    j = amplitude * e * ((3 * d * w * w - d**3) * s + (3 * d * d * w - w**3) * c)
    return TestSignal(t, y, v, a, float(np.abs(j).max()), "exp-sine")


def measure(y, rng: np.random.Generator, noise: float = BENCH_NOISE,
            lsb: float = BENCH_LSB) -> np.ndarray:
    """Bench-like position measurement: uniform noise in [-noise, noise], then rounding to
    the ADC step ``lsb`` (0 = no quantisation). Same unit as ``y``.

    The grid is the bench ADC's (codes at integer multiples of ``lsb``); the rounding is
    ``numpy.round(x / lsb) * lsb``, not :func:`ehservo.plant.sensors.adc_quantise`: the two
    differ in the last bit (``lo + code * lsb``), and the ARD's one-hour gain test is
    sensitive to that (see the README's architecture notes).
    """
    x = np.asarray(y, dtype=float) + rng.uniform(-noise, noise, np.shape(y))
    return np.round(x / lsb) * lsb if lsb > 0 else x


def rms_errors(z, sig: TestSignal, t0: float = 1.0) -> np.ndarray:
    """RMS error of each column of ``z`` against [y, v, a] for ``t >= t0`` [U, U/s, U/s^2]."""
    m = sig.t >= t0
    k = min(z.shape[1], 3)
    return np.sqrt(np.mean((z[m, :k] - sig.truth[m, :k]) ** 2, axis=0))


#: default oracle grid: L from 1/20 to 50 times the true max |f'''| (31 log-spaced values)
_ORACLE_FACTORS = np.geomspace(0.05, 50.0, 31)


def oracle_levant(x, sig: TestSignal, dt: float, t0: float = 1.0,
                  factors=None):
    """Best fixed-gain second-order Levant errors over L = factor * max|f'''|.

    Returns ``(best_velocity_rms, best_acceleration_rms, L_for_velocity, L_for_acceleration)``,
    each metric minimised separately (an oracle: it uses the true derivatives).
    """
    from .levant import Levant

    if factors is None:
        factors = _ORACLE_FACTORS
    best = [np.inf, np.inf, 0.0, 0.0]
    for f in factors:
        L = f * sig.jerk_max
        e = rms_errors(Levant(dt, order=2, L=L).run(x), sig, t0)
        for j in (0, 1):
            if e[j + 1] < best[j]:
                best[j] = e[j + 1]
                best[j + 2] = L
    return tuple(best)


def noise_variance(noise: float = BENCH_NOISE, lsb: float = BENCH_LSB) -> float:
    """Variance of the :func:`measure` error [U^2]: uniform noise (2 noise)^2 / 12 plus the
    rounding error lsb^2 / 12 (independent when the noise spans several steps)."""
    return (2.0 * noise) ** 2 / 12.0 + lsb**2 / 12.0


#: default q grid of the oracle Kalman: half-decade steps of q dt^(2n-1) / r [dimensionless]
_ORACLE_RHO = 10.0 ** np.arange(-34.0, -1.0, 0.5)


@functools.lru_cache(maxsize=512)
def _oracle_filter(dt, n, q, r):
    """One filter of the oracle's grid, built once (its gain tables cost a Riccati solve and
    up to 2e5 rows of diffuse gains; ``run`` does not change the object, so it is shared)."""
    from .kalman import KalmanDifferentiator

    return KalmanDifferentiator(dt, n, q=q, r=r)


def oracle_kalman(x, sig: TestSignal, dt: float, r: float, t0: float = 1.0, orders=(4, 5),
                  rhos=None, t_end: float | None = None):
    """Best :class:`~ehservo.differentiators.kalman.KalmanDifferentiator` errors over model
    orders ``orders`` and q on a half-decade grid, r fixed (an oracle: uses the truth).

    The grid is in rho = q dt^(2n-1) / r (half-decade steps from 1e-34 to 1e-1.5), so that
    q = rho r / dt^(2n-1) [U^2/s^(2n-1)]. Velocity and acceleration are minimised separately
    over ``t0 <= t < t_end``.

    Returns ``(best_velocity_rms, best_acceleration_rms, (order, q) for velocity,
    (order, q) for acceleration)``.
    """
    if rhos is None:
        rhos = _ORACLE_RHO
    m = sig.t >= t0
    if t_end is not None:
        m &= sig.t < t_end
    best = [np.inf, np.inf, None, None]
    for n in orders:
        for rho in rhos:
            q = rho * r / dt ** (2 * n - 1)
            z = _oracle_filter(float(dt), n, float(q), float(r)).run(x)
            for j in (0, 1):
                e = float(np.sqrt(np.mean((z[m, j + 1] - sig.truth[m, j + 1]) ** 2)))
                if e < best[j]:
                    best[j] = e
                    best[j + 2] = (n, q)
    return tuple(best)

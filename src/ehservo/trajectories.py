"""Reference trajectories for position tracking (paper section 5), SI units.

Every trajectory has ``evaluate(t) -> (y, v, a, jerk)`` [m, m/s, m/s^2, m/s^3] (arrays of
the shape of ``t``; floats for a scalar ``t``), ``t_end`` [s] (natural end of the reference)
and ``sample(dt)``. The plant has relative degree 3, so the controller needs y_d, v_d, a_d
and the jerk a_d'.

- :class:`Sine`: the paper's trajectory 1 (0.5 Hz). The printed 330 mm amplitude cannot fit
  the 330 mm stroke; :data:`PAPER_SINE_AMPLITUDE` = 0.05 m is our choice (peak velocity
  0.16 m/s; +-50 mm keeps the 1 kHz backstepping loop inside |y| < 0.08 m, where it is
  stable, see :mod:`ehservo.control.backstepping`). The paper reproduction and the CLI use
  it. A sine that starts at t = 0 with phase 0
  has a velocity step from rest: start the plant moving or use ``phase=-pi/2``, ``offset``.
- :class:`Quintic`: the paper's trajectory 2, rest-to-rest 5th-order polynomial. It is only
  C2 at its ends (the jerk jumps from 0 to 60 D/T^3). ``v_max = 1.875 D / T``: 50 mm with
  0.0938 m/s means T = 1.0 s.
- :class:`Septic`: 7th-order rest-to-rest polynomial, C3 (jerk continuous, zero at the ends),
  ``v_max = 2.1875 D / T``; the paper's numbers imply the quintic, not this one.
- :class:`HoldMoveHold`: hold, rest-to-rest move, hold (for static-error measurement).
- :class:`Tabulated`: a recorded or planned profile (samples t, y; a quintic spline gives
  v, a and the jerk), checked against the stroke and the valve's capacity.
"""

from __future__ import annotations

import math

import numpy as np

from .checks import check_finite, check_positive

__all__ = [
    "PAPER_SINE_AMPLITUDE",
    "PAPER_SINE_FREQUENCY",
    "PAPER_QUINTIC_DISTANCE",
    "PAPER_QUINTIC_DURATION",
    "Sine",
    "Quintic",
    "Septic",
    "HoldMoveHold",
    "Tabulated",
]

#: [m] our choice (the printed 330 mm does not fit the stroke; see the module docstring)
PAPER_SINE_AMPLITUDE = 0.05
PAPER_SINE_FREQUENCY = 0.5  # [Hz] paper sec. 5
PAPER_QUINTIC_DISTANCE = 0.05  # [m] paper sec. 5
PAPER_QUINTIC_DURATION = 1.0  # [s] from v_max = 0.0938 m/s = 1.875 D / T


def _out(*arrs):
    if np.ndim(arrs[0]) == 0:
        return tuple(float(a) for a in arrs)
    return arrs


def _repr(obj, *names):
    args = ", ".join(f"{n}={getattr(obj, n):g}" if isinstance(getattr(obj, n), float)
                     else f"{n}={getattr(obj, n)!r}" for n in names)
    return f"{type(obj).__name__}({args})"


class _Trajectory:
    t_end: float

    def evaluate(self, t):  # pragma: no cover - abstract
        raise NotImplementedError

    def __call__(self, t):
        return self.evaluate(t)

    def sample(self, dt, t_end=None):
        """Sample at ``t_k = k dt`` up to ``t_end`` (default ``self.t_end``), inclusive.

        Returns ``(t, Y)``: ``t`` (N,) [s], ``Y`` (N, 4) [m, m/s, m/s^2, m/s^3].
        """
        t_end = self.t_end if t_end is None else t_end
        t = np.arange(int(math.floor(t_end / dt + 1e-9)) + 1) * dt
        return t, np.column_stack(self.evaluate(t))


class Sine(_Trajectory):
    """``y = offset + amplitude sin(2 pi frequency t + phase)``.

    Parameters
    ----------
    amplitude : float
        Amplitude [m], > 0 (our paper-like choice: ``PAPER_SINE_AMPLITUDE``).
    frequency : float
        Frequency [Hz], > 0 (paper: 0.5).
    offset : float
        Centre of the motion, from mid-stroke [m].
    phase : float
        Phase at t = 0 [rad].
    duration : float or None
        Natural length ``t_end`` [s] (default 5 periods, 10 s at 0.5 Hz).
    """

    def __init__(self, amplitude, frequency, offset=0.0, phase=0.0, duration=None):
        check_positive("Sine.amplitude", amplitude)
        check_positive("Sine.frequency", frequency)
        self.amplitude = float(amplitude)
        self.frequency = float(frequency)
        self.offset = float(offset)
        self.phase = float(phase)
        self.duration = 5.0 / self.frequency if duration is None else float(duration)
        self.t_end = self.duration

    def __repr__(self):
        return _repr(self, "amplitude", "frequency", "offset", "phase", "duration")

    def evaluate(self, t):
        """(y [m], v [m/s], a [m/s^2], jerk [m/s^3]) at ``t`` [s]."""
        t = np.asarray(t, dtype=np.float64)
        w = 2.0 * math.pi * self.frequency
        th = w * t + self.phase
        s, c = np.sin(th), np.cos(th)
        A = self.amplitude
        return _out(self.offset + A * s, A * w * c, -A * w * w * s, -A * w**3 * c)


# normalised rest-to-rest profiles s(tau), tau in [0, 1]: coefficients of tau^k, k = 0..7
_QUINTIC = np.array([0, 0, 0, 10, -15, 6, 0, 0], dtype=np.float64)
_SEPTIC = np.array([0, 0, 0, 0, 35, -84, 70, -20], dtype=np.float64)


class Quintic(_Trajectory):
    """Rest-to-rest polynomial move from ``start`` to ``start + distance`` over ``[t0, t0 + T]``.

    ``y = start + D s(tau)``, ``tau = (t - t0) / T`` clipped to [0, 1];
    ``s = 10 tau^3 - 15 tau^4 + 6 tau^5`` (quintic, C2: v, a continuous, jerk jumps by
    60 D / T^3 at the ends; ``v_max = 1.875 D / T``) or, with ``smooth=True``,
    ``s = 35 tau^4 - 84 tau^5 + 70 tau^6 - 20 tau^7`` (septic, C3; ``v_max = 2.1875 D / T``).
    Holds ``start`` before ``t0`` and ``start + D`` after.

    Parameters
    ----------
    distance : float
        Distance D of the move [m] (may be negative, not zero).
    duration : float
        Duration T of the move [s], > 0.
    start : float
        Start position [m].
    t0 : float
        Start time of the move [s].
    smooth : bool
        Use the septic (C3) polynomial instead of the quintic.
    """

    def __init__(self, distance, duration, start=0.0, t0=0.0, smooth=False):
        if check_finite(f"{type(self).__name__}.distance", distance) == 0:
            raise ValueError(f"{type(self).__name__}.distance must be != 0, got {distance!r}")
        check_positive(f"{type(self).__name__}.duration", duration)
        self.distance = float(distance)
        self.duration = float(duration)
        self.start = float(start)
        self.t0 = float(t0)
        self.smooth = bool(smooth)
        self._c = _SEPTIC if self.smooth else _QUINTIC
        self.t_end = self.t0 + self.duration

    def __repr__(self):
        return _repr(self, "distance", "duration", "start", "t0", "smooth")

    @property
    def v_max(self):
        """Peak velocity [m/s]: 1.875 D / T (quintic) or 2.1875 D / T (septic)."""
        return (2.1875 if self.smooth else 1.875) * abs(self.distance) / self.duration

    def evaluate(self, t):
        """(y [m], v [m/s], a [m/s^2], jerk [m/s^3]) at ``t`` [s]; constant outside the move."""
        t = np.asarray(t, dtype=np.float64)
        T = self.duration
        tau = np.clip((t - self.t0) / T, 0.0, 1.0)
        inside = (t > self.t0) & (t < self.t_end)
        c = self._c
        out = []
        for d in range(4):
            # d-th derivative of sum c_k tau^k (Horner), times D / T^d
            k = np.arange(d, 8)
            coef = c[d:] * np.array([math.perm(int(kk), d) for kk in k])
            val = np.zeros_like(tau)
            for cc in coef[::-1]:  # in place: the same operations, no temporaries
                val *= tau
                val += cc
            val *= self.distance / T**d
            if d > 0:
                val = np.where(inside, val, 0.0)
            out.append(val)
        out[0] = self.start + out[0]
        return _out(*out)


class Septic(Quintic):
    """C3 rest-to-rest 7th-order move: :class:`Quintic` with ``smooth=True``."""

    def __init__(self, distance, duration, start=0.0, t0=0.0):
        super().__init__(distance, duration, start=start, t0=t0, smooth=True)

    def __repr__(self):
        return _repr(self, "distance", "duration", "start", "t0")


class HoldMoveHold(_Trajectory):
    """Hold ``start`` for ``hold_before``, move by ``distance`` in ``duration``, then hold.

    Parameters
    ----------
    distance : float
        Distance of the move [m] (may be negative, not zero).
    duration : float
        Length of the move [s], > 0.
    hold_before : float
        Hold at ``start`` before the move [s], >= 0.
    hold_after : float
        Hold at ``start + distance`` after the move [s], >= 0.
    start : float
        Start position [m].
    smooth : bool
        Septic (C3) instead of quintic move.

    Attributes
    ----------
    t_end : float
        Total length ``hold_before + duration + hold_after`` [s].
    t_move_end : float
        End of the move [s].
    """

    def __init__(self, distance, duration, hold_before=0.5, hold_after=1.0, start=0.0,
                 smooth=False):
        for name, val in (("hold_before", hold_before), ("hold_after", hold_after)):
            check_positive(f"HoldMoveHold.{name}", val, allow_zero=True)
        self.move = Quintic(distance, duration, start=start, t0=hold_before, smooth=smooth)
        self.distance = self.move.distance
        self.duration = self.move.duration
        self.hold_before = float(hold_before)
        self.hold_after = float(hold_after)
        self.start = self.move.start
        self.t_move_end = self.move.t_end
        self.t_end = self.t_move_end + self.hold_after

    def __repr__(self):
        return _repr(self, "distance", "duration", "hold_before", "hold_after", "start",
                     "smooth")

    @property
    def smooth(self):
        """True if the move is the septic (C3) profile."""
        return self.move.smooth

    def evaluate(self, t):
        """(y [m], v [m/s], a [m/s^2], jerk [m/s^3]) at ``t`` [s]."""
        return self.move.evaluate(t)

    def moving(self, t):
        """True where the reference moves (``hold_before < t < t_move_end``); shape of ``t``."""
        t = np.asarray(t, dtype=np.float64)
        return (t > self.hold_before) & (t < self.t_move_end)

    def hold_mask(self, t, settle=0.0):
        """True in the final hold, ``t_move_end + settle <= t <= t_end`` (static error window).

        ``settle`` [s] skips the closed loop's settling after the move.
        """
        t = np.asarray(t, dtype=np.float64)
        return (t >= self.t_move_end + settle) & (t <= self.t_end)


class Tabulated(_Trajectory):
    """A recorded or planned reference: samples ``(t, y)`` made smooth by a quintic spline.

    The spline is a quintic B-spline (degree 5, so y, v, a and the jerk the laws need are
    continuous, the jerk with a continuous slope): with ``smoothing = 0`` (default, for a
    planned profile) the interpolating spline of the samples
    (``scipy.interpolate.make_interp_spline(t, y, k=5)``, not-a-knot ends); with
    ``smoothing > 0`` [m] (for a measured, noisy record) the quintic smoothing spline of
    FITPACK (``scipy.interpolate.UnivariateSpline(t, y, k=5, s=N smoothing^2)``), whose
    RMS deviation from the samples is ``smoothing``: give the record's noise RMS. Before
    ``t[0]`` and after ``t[-1]`` the reference holds its end value at rest (a record that
    does not start and end at rest then jumps in v, a and the jerk there).

    Parameters
    ----------
    t : array_like
        Shape (N,), N >= 6, strictly increasing sample times [s].
    y : array_like
        Shape (N,), positions from mid-stroke [m].
    smoothing : float
        RMS deviation allowed from the samples [m], >= 0 (0: interpolate).
    params : BenchParams or None
        The bench whose stroke and valve capacity the reference is checked against (None:
        the paper's bench, ``BenchParams()``).
    margin : float
        Distance kept from each end of the stroke [m], >= 0: ``|y| <= l / 2 - margin``.
    velocity_fraction : float
        Largest fraction of :meth:`ehservo.plant.BenchParams.velocity_capacity` (each
        direction) the reference's velocity may reach, in (0, 1].
    check : bool
        Check the stroke and the valve capacity (default True).

    Raises
    ------
    ValueError
        Naming the argument: shapes, non-finite values, non-increasing ``t``, a reference
        that leaves the stroke or is faster than the valve allows.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0.0, 2.0, 2001)
    >>> ref = Tabulated(t, 0.02 * np.sin(np.pi * t))
    >>> round(ref.evaluate(0.25)[1], 6)         # v = 0.02 pi cos(pi / 4)
    0.044429
    """

    def __init__(self, t, y, *, smoothing=0.0, params=None, margin=0.005,
                 velocity_fraction=0.9, check=True):
        arrays = {}
        for name, val in (("t", t), ("y", y)):
            try:
                arrays[name] = np.asarray(val, dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise TypeError(f"Tabulated.{name} must be an array of numbers, got "
                                f"{type(val).__name__} ({exc})") from None
        t, y = arrays["t"], arrays["y"]
        for name, arr in (("t", t), ("y", y)):
            if arr.ndim != 1:
                raise ValueError(f"Tabulated.{name} must be 1-D, got shape {arr.shape}")
            bad = np.flatnonzero(~np.isfinite(arr))
            if bad.size:
                raise ValueError(f"Tabulated.{name} has non-finite values (first at index "
                                 f"{bad[0]}: {arr[bad[0]]!r})")
        if t.shape != y.shape:
            raise ValueError(f"Tabulated.t and y must have the same length, got {t.size} "
                             f"and {y.size}")
        if t.size < 6:
            raise ValueError(f"Tabulated.t needs at least 6 samples (quintic spline), got "
                             f"{t.size}")
        step = np.diff(t)
        if np.any(step <= 0):
            k = int(np.flatnonzero(step <= 0)[0]) + 1
            raise ValueError(f"Tabulated.t must be strictly increasing; t[{k}] = {t[k]!r} "
                             f"<= t[{k - 1}] = {t[k - 1]!r}")
        for name, val in (("smoothing", smoothing), ("margin", margin)):
            check_positive(f"Tabulated.{name}", val, allow_zero=True)
        if not (isinstance(velocity_fraction, (int, float, np.floating))
                and 0.0 < velocity_fraction <= 1.0):
            raise ValueError(f"Tabulated.velocity_fraction must be in (0, 1], got "
                             f"{velocity_fraction!r}")
        from scipy.interpolate import UnivariateSpline, make_interp_spline

        self.smoothing = float(smoothing)
        if self.smoothing == 0.0:
            spl = make_interp_spline(t, y, k=5)
            self._d = [spl] + [spl.derivative(n) for n in (1, 2, 3)]
        else:
            spl = UnivariateSpline(t, y, k=5, s=t.size * self.smoothing ** 2)
            self._d = [spl] + [spl.derivative(n) for n in (1, 2, 3)]
        self.t0 = float(t[0])
        self.t_end = float(t[-1])
        self.n_samples = int(t.size)
        self._ends = (float(self._d[0](self.t0)), float(self._d[0](self.t_end)))
        if check:
            self._check(t, params, float(margin), float(velocity_fraction))

    def _check(self, t, params, margin, fraction):
        from .plant import BenchParams

        p = BenchParams() if params is None else params
        if not isinstance(p, BenchParams):
            raise ValueError(f"Tabulated.params must be a BenchParams or None, got "
                             f"{type(p).__name__}")
        # the samples and the midpoints between them (where a spline overshoots)
        tt = np.sort(np.concatenate([t, 0.5 * (t[1:] + t[:-1])]))
        y, v = self._d[0](tt), self._d[1](tt)
        lim = 0.5 * p.l - margin
        k = int(np.argmax(np.abs(y)))
        if abs(y[k]) > lim:
            raise ValueError(f"Tabulated.y leaves the stroke: {y[k]:.6g} m at t = {tt[k]:.6g} s"
                             f" is beyond |y| <= l/2 - margin = {lim:.6g} m (params.l = "
                             f"{p.l:g} m, margin = {margin:g} m)")
        v_ext, v_ret = p.velocity_capacity()
        for sign, cap, word in ((1.0, v_ext, "extending"), (-1.0, v_ret, "retracting")):
            k = int(np.argmax(sign * v))
            if sign * v[k] > fraction * cap:
                raise ValueError(
                    f"Tabulated.y is too fast {word}: |v| = {abs(v[k]):.4g} m/s at t = "
                    f"{tt[k]:.6g} s exceeds velocity_fraction = {fraction:g} of the valve's "
                    f"capacity {cap:.4g} m/s (BenchParams.velocity_capacity)")

    @classmethod
    def from_file(cls, path, column="y", time_column="t", **kwargs):
        """Read the samples from a CSV, tab-separated or Parquet file (:mod:`ehservo.io`).

        Parameters
        ----------
        path : str or Path
            The file (header line with the column names; times evenly spaced, see
            :func:`ehservo.io.load_signal`).
        column : str
            Position column [m].
        time_column : str
            Time column [s].
        **kwargs
            Options of :class:`Tabulated` (``smoothing``, ``params``, ``margin``,
            ``velocity_fraction``, ``check``).

        Raises
        ------
        SignalFileError
            For the file (naming it, the column and the row).
        ValueError
            For the reference (see :class:`Tabulated`).
        """
        from .io import load_signal

        sig = load_signal(path, column, time_column, min_samples=6)
        return cls(sig.t, sig.x, **kwargs)

    def __repr__(self):
        return (f"Tabulated(n_samples={self.n_samples}, t0={self.t0:g}, t_end={self.t_end:g}, "
                f"smoothing={self.smoothing:g})")

    def evaluate(self, t):
        """(y [m], v [m/s], a [m/s^2], jerk [m/s^3]) at ``t`` [s]; the end values held at
        rest outside ``[t[0], t[-1]]``."""
        t = np.asarray(t, dtype=np.float64)
        tc = np.clip(t, self.t0, self.t_end)
        out = [np.asarray(d(tc), dtype=np.float64).reshape(t.shape) for d in self._d]
        outside = (t < self.t0) | (t > self.t_end)
        if np.any(outside):
            out[0] = np.where(t < self.t0, self._ends[0],
                              np.where(t > self.t_end, self._ends[1], out[0]))
            for k in (1, 2, 3):
                out[k] = np.where(outside, 0.0, out[k])
        return _out(*out)

"""An identification experiment: a reference that makes the bench's parameters identifiable.

:func:`experiment` returns an :class:`ExperimentPlan`, a :class:`~ehservo.trajectories.
Tabulated` reference (what :func:`ehservo.simulate` and a real bench's loop follow; ``ehservo
excite --out plan.csv`` writes its samples, columns ``t`` [s] and ``y`` [m]) with the list of
its segments and what each is for:

- ``settle``: a hold at mid-stroke while the loop and the differentiator start;
- ``ramps``: rest-to-rest septic moves (C3: jerk continuous) up and down at several peak
  speeds, from a slow one (5 mm/s: the Stribeck and Coulomb friction, both directions) to
  a fast one (a third of the valve's capacity: the viscous friction, and the flow gain R
  against the chamber volumes);
- ``holds``: holds at several positions across the stroke (the null bias and the centre
  leakage: the input that holds still, at chamber volumes that differ);
- ``chirp``: an exponential chirp about mid-stroke up to ``f_fraction`` of the hydraulic
  natural frequency (the bulk modulus, through the pressure dynamics, and the valve gain),
  its amplitude set by a velocity amplitude and capped in position, tapered in and out;
- ``end``: a final hold.

Every sample stays within ``l / 2 - margin`` of mid-stroke and below ``velocity_fraction``
of :meth:`ehservo.plant.BenchParams.velocity_capacity` (checked by ``Tabulated``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..plant import BenchParams, natural_frequency
from ..trajectories import Septic, Tabulated

__all__ = ["ExperimentPlan", "Segment", "experiment"]


@dataclass(frozen=True)
class Segment:
    """One part of the plan: ``name``, ``t0``/``t1`` [s] and ``purpose`` (what it identifies)."""

    name: str
    t0: float
    t1: float
    purpose: str


class ExperimentPlan(Tabulated):
    """The plan's reference (a :class:`~ehservo.trajectories.Tabulated`) and its segments.

    Attributes
    ----------
    t : numpy.ndarray
        Sample times [s], shape (N,).
    y : numpy.ndarray
        Reference positions [m], shape (N,).
    segments : tuple of Segment
        The segments in time order.
    """

    def __init__(self, t, y, segments, params):
        super().__init__(t, y, params=params)
        self.t = np.asarray(t, dtype=np.float64)
        self.y = np.asarray(y, dtype=np.float64)
        self.segments = tuple(segments)

    def describe(self):
        """One line per segment: ``name  t0-t1 s  purpose``."""
        return "\n".join(f"{s.name:8s} {s.t0:7.2f}-{s.t1:7.2f} s  {s.purpose}"
                         for s in self.segments)

    def to_columns(self):
        """``{"t": t [s], "y": y [m]}`` (what ``ehservo excite`` writes)."""
        return {"t": self.t, "y": self.y}


def _check(name, val, lo, hi=math.inf, lo_open=True):
    ok = (isinstance(val, (int, float, np.floating, np.integer)) and not isinstance(val, bool)
          and math.isfinite(val) and (val > lo if lo_open else val >= lo) and val <= hi)
    if not ok:
        rng = f"{'(' if lo_open else '['}{lo:g}, {hi:g}]"
        raise ValueError(f"experiment: {name} must be a finite number in {rng}, got {val!r}")


def experiment(params=None, *, dt=1e-3, margin=0.02, position_fraction=0.5,
               slow_speed=0.005, speed_fraction=0.3, n_speeds=4, n_holds=5, hold_time=1.0,
               f_fraction=0.3, f_start=0.5, chirp_time=12.0, chirp_velocity=0.03,
               chirp_amplitude=0.005, velocity_fraction=0.9):
    """The identification experiment for the bench ``params`` (defaults: the paper's bench).

    Parameters
    ----------
    params : BenchParams or None
        The bench as far as it is known (stroke, areas, valve capacity, a guess of the bulk
        modulus for the hydraulic frequency); None: ``BenchParams()``.
    dt : float
        Sampling period of the plan [s] (the loop's, 1 ms).
    margin : float
        Distance kept from each end of the stroke [m].
    position_fraction : float
        The ramps and holds span ``+- position_fraction (l / 2 - margin)``, in (0, 1].
    slow_speed : float
        Peak speed of the slowest ramp [m/s] (friction at low speed).
    speed_fraction : float
        Peak speed of the fastest ramp as a fraction of the valve capacity, in (0, 1).
    n_speeds : int
        Number of ramp speeds, geometrically spaced, >= 2.
    n_holds : int
        Number of hold positions, >= 2.
    hold_time : float
        Length of each hold [s].
    f_fraction : float
        Highest chirp frequency as a fraction of the hydraulic natural frequency at
        mid-stroke, in (0, 0.5].
    f_start : float
        Lowest chirp frequency [Hz].
    chirp_time : float
        Length of the chirp [s].
    chirp_velocity : float
        Velocity amplitude of the chirp [m/s].
    chirp_amplitude : float
        Largest position amplitude of the chirp [m].
    velocity_fraction : float
        Checked bound on the plan's speed, fraction of the valve capacity (see Tabulated).

    Returns
    -------
    ExperimentPlan
    """
    p = BenchParams() if params is None else params
    if not isinstance(p, BenchParams):
        raise ValueError(f"experiment: params must be a BenchParams or None, got "
                         f"{type(p).__name__}")
    _check("dt", dt, 0.0, 0.1)
    _check("margin", margin, 0.0, 0.5 * p.l, lo_open=False)
    _check("position_fraction", position_fraction, 0.0, 1.0)
    _check("slow_speed", slow_speed, 0.0)
    _check("speed_fraction", speed_fraction, 0.0, 0.99)
    _check("hold_time", hold_time, 0.0, 600.0)
    _check("f_fraction", f_fraction, 0.0, 0.5)
    _check("f_start", f_start, 0.0)
    _check("chirp_time", chirp_time, 0.0, 3600.0)
    _check("chirp_velocity", chirp_velocity, 0.0)
    _check("chirp_amplitude", chirp_amplitude, 0.0)
    for name, val in (("n_speeds", n_speeds), ("n_holds", n_holds)):
        if isinstance(val, bool) or not isinstance(val, (int, np.integer)) or not 2 <= val <= 50:
            raise ValueError(f"experiment: {name} must be an integer in [2, 50], got {val!r}")
    reach = position_fraction * (0.5 * p.l - margin)
    cap = min(p.velocity_capacity())
    v_fast = speed_fraction * cap
    if slow_speed >= v_fast:
        raise ValueError(f"experiment: slow_speed {slow_speed:g} m/s must be below the fastest "
                         f"ramp, speed_fraction x capacity = {v_fast:.4g} m/s")
    f_hyd = natural_frequency(p, 0.0)
    f_end = f_fraction * f_hyd
    if f_start >= f_end:
        raise ValueError(f"experiment: f_start {f_start:g} Hz must be below f_fraction x "
                         f"{f_hyd:.4g} Hz = {f_end:.4g} Hz")
    if chirp_amplitude > reach:
        raise ValueError(f"experiment: chirp_amplitude {chirp_amplitude:g} m exceeds the "
                         f"reach {reach:.4g} m")

    pieces, segments = [], []
    clock = [0.0]

    def hold(y, T):
        n = int(round(T / dt))
        pieces.append(np.full(n, y))
        clock[0] += n * dt

    def move(y0, y1, T):
        n = int(round(T / dt))
        tr = Septic(y1 - y0, n * dt, start=y0)
        pieces.append(tr.evaluate(np.arange(n) * dt)[0])
        clock[0] += n * dt

    def seg(name, t0, purpose):
        segments.append(Segment(name, t0, clock[0], purpose))

    hold(0.0, 1.0)
    seg("settle", 0.0, "hold at mid-stroke: the loop and the differentiator start")
    t0 = clock[0]
    speeds = np.geomspace(slow_speed, v_fast, n_speeds)
    y = 0.0
    for i, v in enumerate(speeds):  # each move about 2 s (septic: v_max = 2.1875 D / T)
        d = min(reach, max(0.004, v * 1.0)) * (1.0 if i % 2 == 0 else -1.0)
        for target in (d, 0.0):  # out and back: both directions at this speed
            move(y, target, max(2.1875 * abs(d) / v, 0.2))
            y = target
            hold(y, 0.3)
    vs = ", ".join(f"{v:.3g}" for v in speeds)
    seg("ramps", t0, f"septic moves out and back at peak speeds {vs} m/s: Stribeck, Coulomb "
        "and viscous friction in both directions, valve gain")
    t0 = clock[0]
    for target in np.linspace(-reach, reach, n_holds):
        move(y, target, max(0.5, 2.1875 * abs(target - y) / (0.5 * v_fast)))
        y = target
        hold(y, hold_time)
    move(y, 0.0, max(0.5, 2.1875 * abs(y) / (0.5 * v_fast)))
    y = 0.0
    seg("holds", t0, f"holds of {hold_time:g} s at {n_holds} positions in +-{reach:.3g} m: "
        "null bias and centre leakage (the input that holds still)")
    t0 = clock[0]
    n = int(round(chirp_time / dt))
    tc = np.arange(n) * dt
    k = math.log(f_end / f_start) / chirp_time
    f = f_start * np.exp(k * tc)
    phase = 2.0 * math.pi * f_start * np.expm1(k * tc) / k
    amp = np.minimum(chirp_velocity / (2.0 * math.pi * f), chirp_amplitude)
    taper = np.ones(n)
    nt = min(n // 4, int(round(0.5 / dt)))
    w = 0.5 - 0.5 * np.cos(np.pi * np.arange(nt) / nt)
    taper[:nt], taper[n - nt:] = w ** 4, w[::-1] ** 4  # C3 at both ends
    pieces.append(amp * taper * np.sin(phase))
    clock[0] += n * dt
    seg("chirp", t0, f"exponential chirp {f_start:g}-{f_end:.3g} Hz ({f_fraction:g} of the "
        f"{f_hyd:.0f} Hz hydraulic frequency), velocity amplitude {chirp_velocity:g} m/s, "
        f"at most {chirp_amplitude:g} m: bulk modulus and valve gain")
    t0 = clock[0]
    hold(0.0, 1.0)
    seg("end", t0, "final hold")
    yy = np.concatenate(pieces)
    tt = np.arange(yy.size) * dt
    return ExperimentPlan(tt, yy, segments, p)

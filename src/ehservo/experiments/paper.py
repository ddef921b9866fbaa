"""The experiments of the paper's section 5, in simulation.

Six closed-loop runs of the paper (IDs of ``metrics.json``)::

    sine-linear-ard          sine-linear-central
    sine-backstepping-ard    sine-backstepping-central
    quintic-linear-ard       quintic-backstepping-ard

and two with the desired-compensation backstepping law (not in the paper, issue 10)::

    sine-desired-compensation-ard    quintic-desired-compensation-ard

Trajectory 1, the sine: 0.5 Hz (paper). The printed amplitude, 330 mm, cannot fit the 330 mm
stroke (docs/paper-corrected.md); we use 50 mm around mid-stroke (the default backstepping
gains keep the sampled loop stable only within |y| < 0.08 m), started at rest at its low point
(y_d = -A cos(2 pi f t)) so that the loop does not start with a velocity step.
Trajectory 2, the fifth-order polynomial: 50 mm in 1.0 s (v_max = 1.875 D / T = 0.0938 m/s,
the paper's figure), after a 1 s hold, followed by a hold in which the static error is
measured.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

from ..simulation import simulate
from ..trajectories import (
    PAPER_QUINTIC_DISTANCE,
    PAPER_QUINTIC_DURATION,
    PAPER_SINE_AMPLITUDE,
    PAPER_SINE_FREQUENCY,
    HoldMoveHold,
    Sine,
)

__all__ = ["EXPERIMENTS", "PAPER_RESULTS", "Experiment", "paper_trajectories", "run_experiment",
           "trajectory_config"]

#: numbers the paper reports (section 5), SI units
PAPER_RESULTS = {
    "sine-linear-ard": {"mean_abs_error_m": 0.85e-3},
    "sine-backstepping-ard": {"mean_abs_error_m": 0.39e-3},
    "quintic-linear-ard": {"static_error_m": 80e-6, "max_abs_error_m": 0.94e-3},
    "quintic-backstepping-ard": {"static_error_m": 40e-6, "max_abs_error_m": 0.38e-3},
}

# the paper's trajectories: one source, ehservo.trajectories (amplitude: our choice, see there)
SINE_AMPLITUDE = PAPER_SINE_AMPLITUDE  # [m]
SINE_FREQUENCY = PAPER_SINE_FREQUENCY  # [Hz] paper
QUINTIC_DISTANCE = PAPER_QUINTIC_DISTANCE  # [m] paper
QUINTIC_DURATION = PAPER_QUINTIC_DURATION  # [s] from the paper's v_max = 0.0938 m/s = 1.875 D / T
QUINTIC_HOLD_BEFORE = 1.0  # [s] our choice
QUINTIC_HOLD_AFTER = 2.0  # [s] our choice (static error window)


@dataclass(frozen=True)
class Experiment:
    """One closed-loop run: trajectory name, controller, differentiator."""

    id: str
    trajectory: str  # "sine" | "quintic"
    controller: str  # "linear" | "backstepping" | "desired_compensation"
    differentiator: str  # "ard" | "central"


EXPERIMENTS = tuple(
    Experiment(f"{tr}-{c.replace('_', '-')}-{d}", tr, c, d)
    for tr, c, d in (
        ("sine", "linear", "ard"), ("sine", "linear", "central"),
        ("sine", "backstepping", "ard"), ("sine", "backstepping", "central"),
        ("quintic", "linear", "ard"), ("quintic", "backstepping", "ard"),
        ("sine", "desired_compensation", "ard"), ("quintic", "desired_compensation", "ard"),
    )
)


def paper_trajectories(quick: bool = False) -> dict:
    """The two trajectories and their durations [s]; ``quick`` shortens the sine run.

    A new dict each call, of the same two trajectory objects per ``quick`` (which
    :class:`~ehservo.experiments._runs.RunCache` recognises)."""
    return dict(_paper_trajectories(bool(quick)))


@functools.cache
def _paper_trajectories(quick: bool) -> dict:
    sine = Sine(SINE_AMPLITUDE, SINE_FREQUENCY, phase=-math.pi / 2,
                duration=(3.0 if quick else 10.0))
    quintic = HoldMoveHold(QUINTIC_DISTANCE, QUINTIC_DURATION, hold_before=QUINTIC_HOLD_BEFORE,
                           hold_after=(1.0 if quick else QUINTIC_HOLD_AFTER))
    return {"sine": sine, "quintic": quintic}


def trajectory_config(quick: bool = False) -> dict:
    """The trajectories as plain data, for metrics.json and report.md (SI units)."""
    tr = paper_trajectories(quick)
    return {
        "sine": {"amplitude_m": SINE_AMPLITUDE, "frequency_Hz": SINE_FREQUENCY,
                 "form": "y_d = -A cos(2 pi f t) (starts at rest at -A)",
                 "duration_s": tr["sine"].t_end,
                 "note": "paper prints 330 mm, which cannot fit the 330 mm stroke"},
        "quintic": {"distance_m": QUINTIC_DISTANCE, "move_time_s": QUINTIC_DURATION,
                    "hold_before_s": QUINTIC_HOLD_BEFORE,
                    "hold_after_s": tr["quintic"].hold_after,
                    "peak_velocity_m_s": 1.875 * QUINTIC_DISTANCE / QUINTIC_DURATION},
    }


def run_experiment(exp: Experiment, *, seed: int = 0, quick: bool = False, sim=simulate,
                   **overrides):
    """Simulate one experiment; returns its :class:`~ehservo.simulation.SimulationResult`.

    ``overrides`` go to :func:`ehservo.simulation.simulate` (e.g. ``plant_params``);
    ``sim`` is the function called in its place (``ehservo paper``: a
    :class:`~ehservo.experiments._runs.RunCache`).
    """
    traj = paper_trajectories(quick)[exp.trajectory]
    return sim(traj, controller=exp.controller, differentiator=exp.differentiator,
                    seed=seed, **overrides)

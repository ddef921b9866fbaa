"""The paper's experiments (section 5) in simulation, and the reproduction command."""

from .paper import EXPERIMENTS, PAPER_RESULTS, Experiment, paper_trajectories, run_experiment
from .reproduce import reproduce

__all__ = ["EXPERIMENTS", "PAPER_RESULTS", "Experiment", "paper_trajectories", "reproduce",
           "run_experiment"]

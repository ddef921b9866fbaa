"""Closed-loop simulation of the bench: trajectory -> controller (fed by sensors and a
differentiator) -> valve input -> plant -> sensors, sampled at 1 kHz."""

from .api import simulate
from .health import HEALTH_METRIC_NAMES, HealthWarning
from .metrics import METRIC_NAMES, compute_metrics
from .result import SimulationResult

__all__ = ["HEALTH_METRIC_NAMES", "METRIC_NAMES", "HealthWarning", "SimulationResult",
           "compute_metrics", "simulate"]

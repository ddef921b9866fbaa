"""Identification of a bench from its logs.

- :func:`experiment`: a reference that makes the bench's parameters identifiable
  (:class:`ExperimentPlan`, written by ``ehservo excite``).
- :func:`fit`: the bench's parameters from a log of ``t, u, y, p1, p2``
  (``ehservo identify``).
"""

from .experiment import ExperimentPlan, Segment, experiment
from .fit import FITTABLE, LOG_COLUMNS, FitResult, fit

__all__ = ["FITTABLE", "LOG_COLUMNS", "ExperimentPlan", "FitResult", "Segment", "experiment",
           "fit"]

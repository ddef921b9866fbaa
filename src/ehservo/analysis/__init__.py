"""Linear analysis of the closed loop: how estimation errors become position error, and the
sampled loop's stability margins."""

from .margins import margins, margins_table
from .sensitivity import (
    SENSITIVITY_INPUTS,
    error_sensitivity,
    estimate_errors,
    law_gains,
    loop_safe_members,
    predict_error,
)

__all__ = ["SENSITIVITY_INPUTS", "error_sensitivity", "estimate_errors", "law_gains",
           "loop_safe_members", "margins", "margins_table", "predict_error"]

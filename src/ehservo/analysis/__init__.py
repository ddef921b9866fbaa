"""Linear analysis of the closed loop: how estimation errors become position error."""

from .sensitivity import (
    SENSITIVITY_INPUTS,
    error_sensitivity,
    estimate_errors,
    law_gains,
    loop_safe_members,
    predict_error,
)

__all__ = ["SENSITIVITY_INPUTS", "error_sensitivity", "estimate_errors", "law_gains",
           "loop_safe_members", "predict_error"]

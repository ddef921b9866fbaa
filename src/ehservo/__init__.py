"""ehservo: position control of electrohydraulic servo-actuators with the fewest sensors."""

# before any kernel is loaded: drop numba's cached kernels if a source changed since they were
# compiled (numba alone misses a change in a callee's file; ehservo._numba_cache)
from ._numba_cache import ensure_fresh as _ensure_fresh

_ensure_fresh()

from .differentiators import (  # noqa: E402
    ARD,
    CentralDifference,
    Differentiator,
    Levant,
    SuperTwisting,
    compare,
    differentiate,
)
from .simulation import SimulationResult, simulate  # noqa: E402

__version__ = "0.1.0"

__all__ = [
    "ARD",
    "CentralDifference",
    "Differentiator",
    "Levant",
    "SimulationResult",
    "SuperTwisting",
    "__version__",
    "compare",
    "differentiate",
    "simulate",
]

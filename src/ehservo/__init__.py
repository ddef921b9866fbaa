"""ehservo: position control of electrohydraulic servo-actuators with the fewest sensors."""

from .differentiators import CentralDifference, Differentiator, differentiate

__version__ = "0.1.0"

__all__ = ["CentralDifference", "Differentiator", "__version__", "differentiate"]

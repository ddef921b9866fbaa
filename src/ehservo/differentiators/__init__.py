"""Differentiators: causal estimators of a signal's derivatives from its noisy samples.

Every class has the same interface (:class:`~ehservo.differentiators._base.Differentiator`):
``step(x_k)`` for a real-time loop, ``run(x, state=None, return_state=False)`` over arrays,
``reset()``; column j of every result is the j-th derivative estimate.
"""

from ._base import Differentiator
from .api import METHODS, differentiate, make_differentiator
from .central import CentralDifference

__all__ = [
    "METHODS",
    "CentralDifference",
    "Differentiator",
    "differentiate",
    "make_differentiator",
]

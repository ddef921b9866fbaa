"""Differentiators: causal estimators of a signal's derivatives from its noisy samples.

Every class has the same interface (:class:`~ehservo.differentiators.Differentiator`):
``step(x_k)`` for a real-time loop, ``run(x, state=None, return_state=False)`` over arrays,
``reset()``; column j of every result is the j-th derivative estimate. The methods are
registered in :mod:`ehservo.differentiators.registry` (:func:`method_names`,
:func:`get_method`, :func:`register_method`); :func:`build_differentiator` turns a name (or
an object) into a differentiator, for every consumer:

- :class:`ARD`: the paper's adaptive robust differentiator (f, f', f''), needs no L.
- :class:`Levant`: Levant's fixed-gain arbitrary-order differentiator, needs L.
- :class:`SuperTwisting`: first-order super-twisting differentiator, needs L.
- :class:`KalmanDifferentiator` (``method="kalman"``, :class:`Kalman`): linear Kalman filter
  on an integrated-Wiener model, needs q and r.
- :class:`AutoKalman` (``method="auto"``): a self-tuning bank of Kalman filters, needs nothing.
- :class:`CentralDifference`: the classic scheme of eq. (23), cascaded for order 2.

:func:`compare` runs several methods on one signal and judges them without ground truth
(:mod:`ehservo.differentiators.judges`).
"""
from ._base import Differentiator, DifferentiatorState, DivergedError
from .api import build_differentiator, differentiate, make_differentiator, method_of
from .ard import ARD, ARDParams
from .auto import AutoKalman, AutoKalmanParams
from .central import CentralDifference
from .comparison import Comparison, MethodRun, SkippedMethod, compare
from .kalman import Kalman, KalmanDifferentiator
from .levant import LEVANT_GAINS, Levant
from .registry import MethodInfo, get_method, method_names, register_method, unregister_method
from .super_twisting import SuperTwisting

__all__ = [
    "ARD",
    "ARDParams",
    "AutoKalman",
    "AutoKalmanParams",
    "CentralDifference",
    "Comparison",
    "Differentiator",
    "DifferentiatorState",
    "DivergedError",
    "Kalman",
    "KalmanDifferentiator",
    "LEVANT_GAINS",
    "Levant",
    "MethodInfo",
    "MethodRun",
    "SkippedMethod",
    "SuperTwisting",
    "build_differentiator",
    "compare",
    "differentiate",
    "get_method",
    "make_differentiator",
    "method_names",
    "method_of",
    "register_method",
    "unregister_method",
]

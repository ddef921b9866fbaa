"""The classic finite-difference scheme of the paper, eq. (23), cascaded for order 2."""

from __future__ import annotations

import numpy as np

from ._base import Differentiator
from ._central_kernels import STATE_SIZE, central_run, central_step
from .registry import register_method

__all__ = ["CentralDifference"]


@register_method("central", aliases=("classic",), max_order=2, loop_kind=central_step,
                 summary="the classic scheme of eq. (23), cascaded for order 2",
                 c_emitter="ehservo.export._diff:central_module")
class CentralDifference(Differentiator):
    """Classic finite difference of the paper, eq. (23): ``(x[k] - x[k-2]) / (2 Te)``.

    Velocity is eq. (23) once; acceleration (``order=2``) is eq. (23) applied to the
    velocity estimate (the paper's cascaded classic scheme). Each is a central difference
    about ``t[k-1]``: used as an estimate at ``t[k]`` it lags by one sample (``Te``) per
    stage, so its error is O(Te) for a smooth signal without noise, and it amplifies noise of
    amplitude eps by about ``eps / Te`` (velocity) and ``eps / Te^2`` (acceleration).

    Parameters
    ----------
    dt : float
        Sampling period Te [s].
    order : {1, 2}
        Highest derivative estimated.

    Examples
    --------
    >>> d = CentralDifference(dt=1e-3, order=2)
    >>> z = d.run([0.0, 1e-3, 4e-3, 9e-3, 16e-3])   # x = 1000 t^2 (t in s)
    >>> z.shape
    (5, 3)
    >>> z[-1].round(9).tolist()   # f(t4) [m]; f' = 6 m/s is f'(t3): one-sample lag; f'' [m/s^2]
    [0.016, 6.0, 2000.0]
    """

    _state_size = STATE_SIZE
    _step_kernel = staticmethod(central_step)
    _run_kernel = staticmethod(central_run)

    def __init__(self, dt: float, order: int = 2):
        if order not in (1, 2):
            raise ValueError(f"CentralDifference order must be 1 or 2, got {order!r}")
        self.order = int(order)
        super().__init__(dt)
        self._params = np.array([self.dt, float(self.order)])

"""Super-twisting first-order differentiator (Levant 1998): Levant's recursion for n = 1."""

from __future__ import annotations

import numpy as np

from ._base import Differentiator, check_positive
from ._levant_kernels import levant_run, levant_step
from .registry import register_method

__all__ = ["SuperTwisting"]


@register_method("super_twisting", max_order=1, needs_L=True,
                 summary="first-order super-twisting differentiator, needs L",
                 c_emitter="ehservo.export._diff:super_twisting_module")
class SuperTwisting(Differentiator):
    """First-order robust exact differentiator by the super-twisting algorithm.

    ``z0' = -lambda_ L^(1/2) |z0 - f|^(1/2) sign(z0 - f) + z1``,
    ``z1' = -alpha L sign(z0 - f)``, exact for ``|f''| <= L``.

    Parameters
    ----------
    dt : float
        Sampling period [s].
    L : float
        Bound on |f''| [U/s^2], > 0.
    lambda_, alpha : float
        Gains (Levant's standard 1.5 and 1.1).

    Notes
    -----
    Same discretisation and kernels as :class:`~ehservo.differentiators.Levant` with order 1;
    result columns: f, f'.
    """

    order = 1
    _state_size = 3
    _step_kernel = staticmethod(levant_step)
    _run_kernel = staticmethod(levant_run)

    def __init__(self, dt: float, L: float | None = None, lambda_: float = 1.5,
                 alpha: float = 1.1):
        if L is None:
            raise ValueError(
                "SuperTwisting needs L, a bound on |f''| (signal units / s^2); "
                "use method='ard' if it is unknown"
            )
        self.L = check_positive("L", L)
        self.lambda_ = check_positive("lambda_", lambda_)
        self.alpha = check_positive("alpha", alpha)
        super().__init__(dt)
        self._params = np.array(
            [self.dt, 1.0, self.lambda_ * self.L**0.5, self.alpha * self.L]
        )

    def __repr__(self) -> str:
        return f"SuperTwisting(dt={self.dt!r}, L={self.L!r})"

"""Levant's arbitrary-order robust exact differentiator with fixed gains.

Continuous form (Levant 2003, recursive), order n, Lipschitz constant L of f^(n):

    z_i' = v_i,  v_i = -lambda_(n-i) L^(1/(n-i+1)) |z_i - v_(i-1)|^((n-i)/(n-i+1)) sign(.) + z_(i+1)

with v_(-1) = f and z_(n+1) = 0. Every sliding variable z_i - v_(i-1) has the sign of
e = z_0 - f, so the corrections can be computed from e alone (see :func:`levant_corrections`).

Discretisation (used by this module and by the ARD): a predictor-corrector form of the
homogeneous discretisation of Livne & Levant (2014). Between samples the estimates are
propagated by the exact Taylor polynomial of the chain z_i' = z_(i+1) (which keeps the
accuracy asymptotics and is exact for polynomials of degree <= n), then corrected with the
new sample x_k through e = z_0^- - x_k:

    z_i^- = sum_(j >= i) dt^(j-i) / (j-i)! z_j,     z_i = z_i^- - dt c_i(e).

The outputs at t_k are time-aligned estimates of f^(i)(t_k) that use x_k (no half-sample
lead or lag), and no sub-steps are needed, so one sample costs a few tens of ns. The
prediction is exact for polynomials of degree <= n; the sign-driven correction leaves the usual
discrete sliding-mode error mu_i L dt^(n+1-i) on f^(i) (tested), which is below the
noise-induced error mu_i L^(i/(n+1)) eps^((n+1-i)/(n+1)) whenever eps > L dt^(n+1).
"""

from __future__ import annotations

import numpy as np

from ._base import Differentiator, check_positive
from ._levant_kernels import levant_run, levant_step
from .registry import register_method

__all__ = ["LEVANT_GAINS", "Levant", "levant_effective_gains"]

#: Levant's standard recursive gains lambda_0, lambda_1, ... (lambda_0 in the last equation).
#: For order n the k-th equation (k = 0 first) uses lambda_(n-k) L^(1/(n-k+1)).
LEVANT_GAINS = (1.1, 1.5, 2.0, 3.0, 5.0, 8.0)


def levant_effective_gains(L: float, order: int, gains) -> np.ndarray:
    """k_i = lambda_(n-i) L^(1/(n-i+1)) for i = 0..n (equation i of the recursion)."""
    n = order
    return np.array([gains[n - i] * L ** (1.0 / (n - i + 1)) for i in range(n + 1)])


@register_method("levant", needs_L=True, loop_kind=levant_step,
                 summary="Levant's fixed-gain arbitrary-order differentiator, needs L",
                 c_emitter="ehservo.export._diff:levant_module")
class Levant(Differentiator):
    """Levant's fixed-gain robust exact differentiator of order n (Levant 2003).

    Exact (after a finite-time transient) for signals whose n-th derivative is L-Lipschitz
    (``|f^(n+1)| <= L``); with noise of amplitude eps the errors scale as
    ``|z_i - f^(i)| ~ mu_i L^(i/(n+1)) eps^((n+1-i)/(n+1))``. It needs L: too small and it
    loses track, too large and it amplifies noise. Use :class:`~ehservo.differentiators.ARD`
    when L is unknown.

    Parameters
    ----------
    dt : float
        Sampling period [s].
    order : int
        n, the highest derivative estimated (1 to 5 with the standard gains; any n >= 1 with
        ``gains`` of length n + 1).
    L : float
        Lipschitz constant of f^(n), i.e. a bound on |f^(n+1)| [U/s^(n+1)], > 0.
    gains : sequence of float, optional
        lambda_0..lambda_n (lambda_0 in the last equation). Default :data:`LEVANT_GAINS`.

    Notes
    -----
    Discretised in predictor-corrector form (module docstring); state layout
    ``[flag, z_0, ..., z_n]``.
    """

    _step_kernel = staticmethod(levant_step)
    _run_kernel = staticmethod(levant_run)

    def __init__(self, dt: float, order: int = 2, L: float | None = None, gains=None):
        if isinstance(order, bool) or not isinstance(order, int | np.integer) or order < 1:
            raise ValueError(f"Levant order must be an integer >= 1, got {order!r}")
        if L is None:
            raise ValueError(
                "Levant needs L, the Lipschitz constant of the order-th derivative "
                "(a bound on |f^(order+1)|, in signal units / s^(order+1)); "
                "use method='ard' if it is unknown"
            )
        self.L = check_positive("L", L)
        if gains is None:
            if order >= len(LEVANT_GAINS):
                raise ValueError(
                    f"standard Levant gains cover orders 1..{len(LEVANT_GAINS) - 1}; "
                    f"give gains=(lambda_0, ..., lambda_{order}) for order {order}"
                )
            gains = LEVANT_GAINS[: order + 1]
        gains = tuple(float(g) for g in gains)
        if len(gains) != order + 1:
            raise ValueError(f"gains must have order + 1 = {order + 1} entries, got {len(gains)}")
        for i, g in enumerate(gains):
            check_positive(f"gains[{i}]", g)
        self.order = int(order)
        self.gains = gains
        self._state_size = self.order + 2
        super().__init__(dt)
        self._params = np.concatenate(
            [[self.dt, float(self.order)], levant_effective_gains(self.L, self.order, gains)]
        )

    def __repr__(self) -> str:
        return f"Levant(dt={self.dt!r}, order={self.order}, L={self.L!r})"

"""Linear Kalman differentiator on an integrated-Wiener (polynomial) signal model.

Model, ``order`` = n states ``s = [f, f', ..., f^(n-1)]``: the n-th derivative is white noise of
power spectral density ``q``, measurements ``x_k = f(t_k) + v_k`` with ``var(v_k) = r``.
Exact discretisation over one period dt:

    F_ij = dt^(j-i) / (j-i)!                             (j >= i, else 0)
    Q_ij = q dt^(2n-1-i-j) / ((2n-1-i-j) (n-1-i)! (n-1-j)!)

The filter is written in "per-sample" coordinates u_j = dt^j f^(j), in which F has the entries
1/(j-i)! and the noise enters only through the dimensionless ratio rho = q dt^(2n-1) / r; its
gains therefore depend on rho only (scaling the signal by c, with q and r scaled by c^2, scales
every estimate by c).

Start: the first sample sets the prior mean [x_0, 0, ...] with a diffuse covariance
kappa r I (kappa = 1e10, in per-sample coordinates); the covariance recursion (Joseph form) does
not depend on the data, so its gains K_0, K_1, ... are computed once at construction until they
agree with the steady-state gain of the discrete algebraic Riccati equation (scipy) to 1e-9
(relative); from then on the steady-state gain is used: one sample is a prediction by F and
a correction by a constant gain (the "steady-state Kalman filter").
"""

from __future__ import annotations

import math

import numpy as np

from ._base import Differentiator, check_positive
from ._kalman_kernels import KF_HEAD, kalman_run, kalman_step, riccati_gains
from .registry import register_method

__all__ = ["Kalman", "KalmanDifferentiator", "wiener_model", "steady_state", "diffuse_gains"]

#: diffuse prior variance, in units of r (per-sample coordinates)
_KAPPA = 1e10
#: the diffuse gain table ends when every gain is within this relative distance of K_ss
_GAIN_TOL = 1e-9


def wiener_model(n: int, rho: float):
    """F, Q / r of the n-state integrated-Wiener model in per-sample coordinates.

    Parameters
    ----------
    n : int
        Number of states (the model's white noise drives f^(n)).
    rho : float
        q dt^(2n-1) / r, dimensionless.
    """
    F = np.zeros((n, n))
    Q = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            if j >= i:
                F[i, j] = 1.0 / math.factorial(j - i)
            p = 2 * n - 1 - i - j
            Q[i, j] = rho / (p * math.factorial(n - 1 - i) * math.factorial(n - 1 - j))
    return F, Q


def steady_state(n: int, rho: float):
    """Steady-state gain and innovation variance of the filter (per-sample coordinates, r = 1).

    Parameters
    ----------
    n : int
        Number of states.
    rho : float
        q dt^(2n-1) / r, dimensionless.

    Returns
    -------
    K : (n,) gain in per-sample coordinates (multiply entry j by dt^-j for SI).
    s : float, innovation variance / r (H P^- H' + 1 with P^- the prior covariance / r).
    """
    F, Q = wiener_model(n, rho)
    H = np.zeros((1, n))
    H[0, 0] = 1.0
    from scipy.linalg import solve_discrete_are  # here: importing scipy.linalg costs 0.2 s

    P = solve_discrete_are(F.T, H.T, Q, np.ones((1, 1)))
    P = 0.5 * (P + P.T)
    s = P[0, 0] + 1.0
    return P[:, 0] / s, s


def diffuse_gains(n: int, rho: float, k_ss: np.ndarray, max_rows: int = 200_000):
    """Gains K_0, K_1, ... of the diffuse start until they reach ``k_ss`` (per-sample units).

    Parameters
    ----------
    n : int
        Number of states.
    rho : float
        q dt^(2n-1) / r, dimensionless (0: the growing-memory least-squares gains).
    k_ss : numpy.ndarray, shape (n,)
        Steady-state gain the table ends at (within 1e-9 relative).
    max_rows : int
        Longest table [samples].

    Returns
    -------
    numpy.ndarray, shape (nd, n)
        The gains in per-sample coordinates.
    """
    F, Q = wiener_model(n, rho)
    out = np.empty((max_rows, n))
    rows = riccati_gains(F, Q, _KAPPA * np.eye(n), np.asarray(k_ss, float), _GAIN_TOL,
                         max_rows, out)
    return out[:rows].copy()


@register_method("kalman", loop_kind=kalman_step, options=("q", "r", "model_order"),
                 summary="Kalman filter on an integrated-Wiener model (needs q, r)",
                 c_emitter="ehservo.export._kalman_c:kalman_module")
class Kalman(Differentiator):
    """Kalman differentiator addressed the registry's way: by the highest derivative wanted.

    ``differentiate(x, dt, method="kalman", order=2, q=..., r=..., model_order=4)`` builds this
    class; :class:`KalmanDifferentiator` is the same filter addressed by its number of states.

    Parameters
    ----------
    dt : float
        Sampling period [s].
    order : int
        Highest derivative returned (result columns ``order + 1``), at most
        ``model_order - 1``.
    q : float
        Power spectral density of the white noise on f^(n), n = ``model_order``, in
        U^2 / s^(2n-1) for a signal in unit U (e.g. m^2/s^7 for n = 4, position in m).
    r : float
        Variance of the measurement noise [U^2].
    model_order : int, optional
        Number of model states n, 2 to 6 (default: 4, or order + 1 if larger).
    """

    #: the attributes, after ``dt`` and ``order``, that set the exported C code (its banner
    #: lists them, :func:`ehservo.export.generate_c`)
    EXPORT_FIELDS = ("n_states", "q", "r", "rho", "n_diffuse")

    def __init__(self, dt: float, order: int = 2, *, q: float, r: float,
                 model_order: int | None = None):
        if isinstance(order, bool) or not isinstance(order, int | np.integer) or order < 1:
            raise ValueError(f"order must be an integer >= 1, got {order!r}")
        n = max(4, int(order) + 1) if model_order is None else model_order
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or not 2 <= n <= 6:
            raise ValueError(f"order (number of Kalman states) must be an integer in 2..6, "
                             f"got {n!r}")
        if order > n - 1:
            raise ValueError(f"method 'kalman' with {n} states estimates derivatives up to "
                             f"order {n - 1}, got order={order}")
        self.n_states = int(n)
        self.order = int(order)
        self._state_size = KF_HEAD + self.n_states
        super().__init__(dt)
        self.q = check_positive("q", q)
        self.r = check_positive("r", r)
        dt = self.dt
        rho = self.q * dt ** (2 * n - 1) / self.r
        if not (math.isfinite(rho) and 1e-40 < rho < 1e8):
            raise ValueError(f"q * dt^(2n-1) / r = {rho:g} is outside 1e-40..1e8: q = {q!r} "
                             f"U^2/s^{2 * n - 1} and r = {r!r} U^2 do not describe a usable "
                             "filter at this dt")
        self.rho = rho
        k_ss, self.innovation_ratio = steady_state(n, rho)
        table = diffuse_gains(n, rho, k_ss)
        to_si = dt ** -np.arange(n, dtype=float)
        F, _ = wiener_model(n, rho)
        F_si = np.triu(F * (dt ** (np.arange(n)[None, :] - np.arange(n)[:, None]).astype(float)))
        self.steady_gain = k_ss * to_si
        self._params = np.concatenate([
            [float(n), float(table.shape[0]), float(self.order + 1)], F_si.ravel(),
            self.steady_gain, (table * to_si).ravel(),
        ])
        self.n_diffuse = table.shape[0]

    _step_kernel = staticmethod(kalman_step)
    _run_kernel = staticmethod(kalman_run)

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(dt={self.dt!r}, states={self.n_states}, "
                f"q={self.q!r}, r={self.r!r})")


class KalmanDifferentiator(Kalman):
    """Causal Kalman differentiator: f, f', ..., f^(order-1) on an integrated-Wiener model.

    Parameters
    ----------
    dt : float
        Sampling period [s].
    order : int
        Number of model states n (2 to 6): position and its first n-1 derivatives are
        estimated, white noise drives f^(n). 4 ("constant jerk") and 5 ("constant snap") suit
        smooth servo trajectories.
    q : float
        Power spectral density of the white noise on f^(n), in U^2 / s^(2n-1) for a signal in
        unit U (e.g. m^2/s^7 for order 4 and a position in m). Larger q: faster, noisier.
    r : float
        Variance of the measurement noise, in U^2 (e.g. (20e-6)^2 / 12 m^2 for noise uniform in
        +-10 um).
    derivatives : int, optional
        Highest derivative returned (default ``order - 1``: every state).

    Notes
    -----
    Results have ``derivatives + 1`` columns (f^(j) in U/s^j); the base-class attribute
    ``order`` (highest derivative returned) is therefore ``derivatives``; the model order is
    ``n_states``.
    """

    def __init__(self, dt: float, order: int = 4, *, q: float, r: float,
                 derivatives: int | None = None):
        if isinstance(order, bool) or not isinstance(order, int | np.integer) or not (
                2 <= order <= 6):
            raise ValueError(f"order (number of Kalman states) must be an integer in 2..6, "
                             f"got {order!r}")
        super().__init__(dt, order - 1 if derivatives is None else derivatives, q=q, r=r,
                         model_order=order)

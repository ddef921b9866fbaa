"""Linear estimators as discrete state-space blocks, and the sampled loop closed through one.

An estimator fed the measured position ``y_k`` at tick k is written
``w_(k+1) = Ad w_k + Bd y_k``, ``[v_hat_k, a_hat_k] = Cz w_k + Dz y_k`` (its estimates at
tick k use the sample of tick k, as in :func:`ehservo.simulate`, where the law reads them
in the same tick).
"""

from __future__ import annotations

import numpy as np

__all__ = ["closed_loop_with_estimator", "kalman_blocks", "linear_estimator",
           "open_loop_with_estimator"]


def linear_estimator(differentiator, dt):
    """(Ad, Bd, Cz, Dz) of a linear differentiator (module docstring); SI units.

    Parameters
    ----------
    differentiator : str or Differentiator
        ``"central"``, a ``CentralDifference`` of order 2, or a ``Kalman`` /
        ``KalmanDifferentiator`` (steady-state gain) estimating at least f''.
    dt : float
        The loop's period [s]; the object's must equal it.

    Returns
    -------
    tuple of numpy.ndarray
        Ad (nd, nd), Bd (nd,), Cz (2, nd), Dz (2,).
    """
    from ..differentiators import CentralDifference, Kalman

    d = differentiator
    if isinstance(d, str):
        if d != "central":
            raise ValueError(f"differentiator {d!r}: by name only 'central' (eq. (23)) is "
                             "linear without options; pass a KalmanDifferentiator or "
                             "AutoKalman(dt).bank_filter(i) object for a Kalman filter")
        d = CentralDifference(dt, order=2)
    if not hasattr(d, "dt"):
        raise TypeError(f"differentiator must be 'central' or a linear Differentiator, got "
                        f"{type(d).__name__} {d!r}")
    if d.dt != dt:
        raise ValueError(f"differentiator dt = {d.dt} s differs from the loop's dt = {dt} s")
    if isinstance(d, CentralDifference):
        if d.order != 2:
            raise ValueError(f"{d!r} estimates no acceleration; the laws need order 2")
        h = 1.0 / (2.0 * dt)
        # w = [x_(k-1), x_(k-2), v_(k-1), v_(k-2)]; v_k = (y_k - x_(k-2)) h,
        # a_k = (v_k - v_(k-2)) h (eq. (23))
        cv, dv = np.array([0.0, -h, 0.0, 0.0]), h
        ca, da = h * cv - np.array([0.0, 0.0, 0.0, h]), h * dv
        Ad = np.array([[0.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], cv,
                       [0.0, 0.0, 1.0, 0.0]])
        Bd = np.array([1.0, 0.0, dv, 0.0])
        return Ad, Bd, np.vstack([cv, ca]), np.array([dv, da])
    if isinstance(d, Kalman):
        if d.n_states < 3:
            raise ValueError(f"{d!r} estimates no acceleration (needs >= 3 states)")
        return kalman_blocks(np.asarray(d.steady_gain, dtype=float), dt)
    raise TypeError(f"differentiator {d!r} is not one of the linear estimators (central, "
                    "kalman, a filter of the auto bank); the ARD, Levant and the auto bank "
                    "as a whole are nonlinear")


def kalman_blocks(K, dt):
    """(Ad, Bd, Cz, Dz) of the steady-state Kalman differentiator of gain K [SI] (n states,
    the integrated-Wiener model's F at period dt [s])."""
    import math

    n = K.shape[0]
    F = np.array([[dt ** (j - i) / math.factorial(j - i) if j >= i else 0.0
                   for j in range(n)] for i in range(n)])
    H = np.zeros((1, n))
    H[0, 0] = 1.0
    # w_k = s_(k-1); s_k = (I - K H) F w_k + K y_k; outputs rows 1, 2 of s_k
    Ad = (np.eye(n) - np.outer(K, H)) @ F
    return Ad, K.copy(), Ad[1:3].copy(), K[1:3].copy()


def closed_loop_with_estimator(Phi, Gam, Kx, g, differentiator, dt):
    """Sampled loop of :func:`~ehservo.analysis.error_sensitivity` with the estimator inside.

    Parameters
    ----------
    Phi, Gam : numpy.ndarray
        ZOH plant (5, 5) and (5, 1), states [y, v, a, xs, vs].
    Kx : numpy.ndarray
        (5,) the law's state feedback with the true v and a (law slopes plus the pressure
        terms).
    g : dict
        The law's slopes (:func:`~ehservo.analysis.law_gains`).
    differentiator : str or Differentiator
        See :func:`linear_estimator`.
    dt : float
        Period [s].

    Returns
    -------
    tuple
        (A, B, C, nd): closed-loop matrices over [plant states, estimator states], inputs
        (n_v, n_a, n_y), output e; nd the number of estimator states.
    """
    Ao, Go, U, Un, nd = open_loop_with_estimator(Phi, Gam, Kx, g, differentiator, dt)
    n = Phi.shape[0]
    A = Ao + np.outer(Go, U)
    B = np.zeros((n + nd, 3))
    B[:n] = np.outer(Gam[:, 0], Un)
    B[n:, 2] = Ao[n:, 0]  # the estimator's Bd (it reads y, the plant's first state)
    Cc = np.zeros((1, n + nd))
    Cc[0, 0] = 1.0
    return A, B, Cc, nd


def open_loop_with_estimator(Phi, Gam, Kx, g, differentiator, dt):
    """The loop of :func:`closed_loop_with_estimator` broken at the valve input.

    Same parameters. Returns ``(Ao, Go, U, Un, nd)``: the open loop over [plant states,
    estimator states] ``s_(k+1) = Ao s_k + Go u_k`` (the estimator fed the measured y), the
    law's output ``u_k = U s_k + Un [n_v, n_a, n_y]`` and nd the number of estimator states;
    the closed loop is ``Ao + Go U``.
    """
    Ad, Bd, Cz, Dz = (differentiator if isinstance(differentiator, tuple)
                      else linear_estimator(differentiator, dt))
    n, nd = Phi.shape[0], Ad.shape[0]
    C = np.zeros(n)
    C[0] = 1.0
    gv, ga, gy = g["v"], g["a"], g["y"]
    # the law's pressure terms (true v, a through the force balance) stay on the plant
    # states; its y, v, a slopes now act on y + n_y and the estimates
    Kp = np.array(Kx, dtype=float)
    Kp[0] -= gy
    Kp[1] -= gv
    Kp[2] -= ga
    dy = gy + gv * Dz[0] + ga * Dz[1]         # u per unit of the measured position
    U = np.concatenate([Kp + dy * C, gv * Cz[0] + ga * Cz[1]])
    Un = np.array([gv, ga, dy])
    Ao = np.zeros((n + nd, n + nd))
    Ao[:n, :n] = Phi
    Ao[n:, :n] = np.outer(Bd, C)
    Ao[n:, n:] = Ad
    Go = np.zeros(n + nd)
    Go[:n] = Gam[:, 0]
    return Ao, Go, U, Un, nd

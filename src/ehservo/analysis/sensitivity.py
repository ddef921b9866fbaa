r"""Sensitivity of the position error to the estimation errors, about rest.

The closed loop of :func:`ehservo.simulate` is linearised at rest at ``y0``: the bench
(states ``[y, v, a, xs, vs]``: eqs. (12)-(14) linearised by :func:`ehservo.plant.linearize`,
``form="yva"``, and the valve spool) and the control law, whatever it is, differentiated numerically
in its inputs (measured position and pressures, velocity and acceleration estimates) at the
operating point. The estimates are written as the true value plus an error::

    v_hat = v + n_v [m/s],   a_hat = a + n_a [m/s^2],   y_meas = y + n_y [m]

and :func:`error_sensitivity` returns the python-control system from ``(n_v, n_a, n_y)`` to
the position error ``e = y - y_d`` [m]. By superposition the error of the linearised loop is
exactly ``e = G_v n_v + G_a n_a + G_y n_y`` whatever the differentiator: feed it the errors
logged in a simulation (:func:`estimate_errors`, :func:`predict_error`) to see which one
sets the error.

Sampled, not continuous (the default ``dt = 1e-3``): the loop holds u over each 1 ms tick
(ZOH) and the hydraulic mode (285 Hz) is near the Nyquist frequency, where a continuous
model misplaces the poles of the inner loop (eq. (16) with (50, 700, 700) is unstable at
|y| = 0.1 m in the sampled model, stable in the continuous one; the backstepping module
reports the same limit, |y| < 0.08 m, from simulation); the logged errors are 1 kHz
sequences, which the sampled model takes as they are. The DC gains of the two agree
exactly (the ZOH equilibrium solves ``A x + B u = 0``). What the prediction test tells
(final hold of ``HoldMoveHold(0.05, 1.0, hold_before=1.0, hold_after=2.0)``, ARD, seeds
0-4, RMS error over t >= 2.5 s): eq. (16) simulated 73-90 um, sampled prediction 6-8 % low,
continuous 11-13 % low; the desired-compensation law simulated 0.9-1.05 um, sampled
prediction within 1 % with ``dry_friction=True`` (its velocities stay inside the 1 mm/s
presliding range of the bench's friction, whose slope then damps the mode) and 18-21 % high
without it. Eq. (16)'s 0.1 mm wander moves at several mm/s, outside that range: use the
default ``dry_friction=False`` there. ``dt=None`` gives the continuous system.
"""

from __future__ import annotations

import math

import numpy as np

from ..plant import BenchParams, friction_dry_slope, linearize, rest_state

__all__ = ["SENSITIVITY_INPUTS", "error_sensitivity", "estimate_errors", "law_gains",
           "loop_safe_members", "predict_error"]

#: input names of the sensitivity system: the noise on v_hat [m/s], a_hat [m/s^2], y [m]
SENSITIVITY_INPUTS = ("n_v", "n_a", "n_y")
_STEPS = {"y": 1e-7, "v": 1e-6, "a": 1e-4, "p1": 10.0, "p2": 10.0}


def _control():
    try:
        import control
    except ImportError as exc:  # pragma: no cover - core dependency
        raise ImportError("ehservo.analysis needs python-control: pip install control") from exc
    return control


def law_gains(controller, y0, controller_options=None, params=None):
    """Slopes of the control law at rest at ``y0`` [m] (the law linearised numerically).

    Parameters
    ----------
    controller : str or object
        A controller name or object (as for :func:`ehservo.simulate`).
    y0 : float
        Position of rest from mid-stroke [m].
    controller_options : dict or None
        Passed to the controller's constructor.
    params : BenchParams or None
        The bench (default: the paper's); the controller's model is derived from it as in
        :func:`ehservo.simulate`.

    Returns
    -------
    dict
        ``y`` [1/m], ``v`` [s/m], ``a`` [s^2/m], ``p1``, ``p2`` [1/Pa] (du/dx at the
        operating point, on the branch u > 0 of eq. (10)), ``u0`` [-] and ``law`` (the
        object).
    """
    from ..simulation import controllers as _ctrl

    plant = BenchParams() if params is None else params
    if not isinstance(plant, BenchParams):
        raise ValueError(f"params must be a BenchParams or None, got {type(plant).__name__}")
    if not (isinstance(y0, (int, float, np.floating)) and math.isfinite(y0)
            and abs(y0) < 0.5 * plant.l):
        raise ValueError(f"y0 must be a position inside the stroke (|y0| < {0.5 * plant.l} m),"
                         f" got {y0!r}")
    law = _ctrl.make(controller, plant, None, controller_options).law
    x0 = rest_state(plant, float(y0))
    ref = (float(y0), 0.0, 0.0, 0.0)
    op = {"y": float(y0), "v": 0.0, "a": 0.0, "p1": float(x0[2]), "p2": float(x0[3])}

    def u_at(d):
        return law(ref, d["y"], d["p1"], d["p2"], plant.pP, plant.pT, d["v"], d["a"])

    u0 = u_at(op)
    out = {"u0": u0, "law": law}
    for k, h in _STEPS.items():
        up = u_at({**op, k: op[k] + h}) - u0
        um = u_at({**op, k: op[k] - h}) - u0
        # one-sided on the side where u rises (branch u > 0 of eq. (10), as the plant's model)
        out[k] = up / h if up >= 0.0 else -um / h
    return out


def error_sensitivity(controller, y0, controller_options=None, params=None, *, dt=1e-3,
                      dry_friction=False, differentiator=None):
    """Linear system from the estimation errors to the position error, at rest at ``y0``.

    Parameters
    ----------
    controller : str or object
        ``"backstepping"``, ``"desired_compensation"``, ``"linear"`` or a controller object
        of :mod:`ehservo.control`.
    y0 : float
        Position of rest from mid-stroke [m].
    controller_options : dict or None
        Passed to the controller's constructor.
    params : BenchParams or None
        The bench (default: the paper's); the controller's model is
        ``design_params(params)`` unless the controller object carries its own.
    dt : float or None
        Control period [s]: the loop sampled with a zero-order hold (default, 1 kHz, as
        simulated), or None for the continuous-time loop.
    dry_friction : bool
        Include the presliding slope of the bench's dry friction in its damping (default
        False, as :func:`ehservo.plant.linearize`).
    differentiator : str, Differentiator or None
        None (default): the law is fed the true v and a plus the errors ``n_v``, ``n_a``.
        Otherwise a linear estimator put inside the sampled loop, fed ``y + n_y``:
        ``"central"`` (eq. (23)), a :class:`~ehservo.differentiators.CentralDifference` or
        :class:`~ehservo.differentiators.KalmanDifferentiator` / ``Kalman`` object (its
        steady-state gain), or one filter of the ``auto`` bank
        (:meth:`ehservo.differentiators.AutoKalman.bank_filter`); its period must be ``dt``.
        ``n_v`` and ``n_a`` are then errors added to its outputs. The closed-loop poles
        then say whether that estimator destabilises the law.

    Returns
    -------
    control.StateSpace
        Inputs ``n_v`` (velocity-estimate error [m/s]), ``n_a`` (acceleration-estimate error
        [m/s^2]), ``n_y`` (position-measurement noise [m]); output ``e`` (position error
        y - y_d [m]); states ``y, v, a, xs, vs`` (deviations [m, m/s, m/s^2, -, 1/s]), then
        the estimator's states (``d0, d1, ...``) if one is inside. Discrete with ``dt``
        unless ``dt`` is None.
    """
    plant = BenchParams() if params is None else params
    g, A, B, names_x, Kx, Kn = _open_loop(controller, y0, controller_options, plant,
                                          dry_friction)
    n = A.shape[0]
    C = np.zeros((1, n))
    C[0, 0] = 1.0
    names = dict(inputs=list(SENSITIVITY_INPUTS), outputs=["e"], states=list(names_x))
    if differentiator is not None and dt is None:
        raise ValueError("differentiator= needs the sampled loop (dt > 0): the estimators are "
                         "discrete-time")
    control = _control()
    if dt is None:
        return control.ss(A + B @ Kx[None, :], B @ Kn, C, np.zeros((1, 3)), **names)
    Phi, Gam = _zoh(A, B, dt)
    if differentiator is not None:
        from ._estimators import closed_loop_with_estimator

        Acl, Bcl, Ccl, nd = closed_loop_with_estimator(Phi, Gam, Kx, g, differentiator, dt)
        names["states"] = list(names_x) + [f"d{i}" for i in range(nd)]
        return control.ss(Acl, Bcl, Ccl, np.zeros((1, 3)), dt, **names)
    return control.ss(Phi + Gam @ Kx[None, :], Gam @ Kn, C, np.zeros((1, 3)), dt, **names)


def _zoh(A, B, dt):
    """Zero-order-hold discretisation (Phi, Gam) over dt [s]: the exponential of the block
    matrix [[A, B], [0, 0]] dt, as scipy.signal.cont2discrete (python-control's c2d) does,
    without importing python-control (slow to import; simulate calls this for ``auto``)."""
    import scipy.linalg

    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be a positive period [s] or None, got {dt!r}")
    n, m = A.shape[0], B.shape[1]
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    E = scipy.linalg.expm(M * dt)
    return E[:n, :n], E[:n, n:]


def loop_safe_members(controller, auto, y0s, controller_options=None, params=None):
    """The filters of an ``auto`` bank with which the sampled loop is stable at every y0.

    Each filter alone is put inside the loop linearised at rest (:func:`error_sensitivity`
    with ``differentiator=auto.bank_filter(i)``); it is kept if every closed-loop pole lies
    strictly inside the unit circle at each position of ``y0s`` (the loop's poles include
    the filter's own: a slow filter's are close to 1 whatever the law, so no margin is
    asked).

    Parameters
    ----------
    controller : str or object
        As for :func:`error_sensitivity`.
    auto : AutoKalman
        The bank (its ``dt`` is the loop's period).
    y0s : sequence of float
        Positions of rest [m] (e.g. the reference's extremes and middle).
    controller_options : dict or None
        Passed to the controller's constructor.
    params : BenchParams or None
        The bench.

    Returns
    -------
    tuple
        (members, radii): the kept indices (the numbering of ``auto.bank_filter``) and the
        largest pole modulus of every filter (max over ``y0s``), shape (bank_size,).
    """
    from ._estimators import closed_loop_with_estimator, kalman_blocks

    plant = BenchParams() if params is None else params
    radii = np.zeros(auto.bank_size)
    blocks = [kalman_blocks(auto.bank_gain(i)[1], auto.dt) for i in range(auto.bank_size)]
    for y0 in y0s:
        g, A, B, _, Kx, _ = _open_loop(controller, y0, controller_options, plant, False)
        Phi, Gam = _zoh(A, B, auto.dt)
        for i, blk in enumerate(blocks):
            Acl = closed_loop_with_estimator(Phi, Gam, Kx, g, blk, auto.dt)[0]
            radii[i] = max(radii[i], float(np.max(np.abs(np.linalg.eigvals(Acl)))))
    return tuple(int(i) for i in np.flatnonzero(radii < 1.0)), radii


def _open_loop(controller, y0, controller_options, plant, dry_friction):
    """Law slopes, linear bench (A, B, state names) and the law's feedbacks Kx (true
    states) and Kn (errors) at rest at y0."""
    g = law_gains(controller, y0, controller_options, plant)
    A, B, names_x = _plant_yva_spool(plant, float(y0), dry_friction)
    Kx = state_feedback(g, plant, A.shape[0], dry_friction)
    Kn = np.array([[g["v"], g["a"], g["y"]]])
    return g, A, B, names_x, Kx, Kn


def state_feedback(g, plant, n, dry_friction):
    """The law's feedback on the linear bench's state (y, v, a, spool...), shape (n,).

    The law reads y, v, a and the pressures; at rest p1 + p2 is constant and
    S (p1 - alpha p2) = M a + c v (force balance; alpha = area_ratio, 1 for the double rod),
    so dp1 = -dp2 = (M a + c v) / ((1 + alpha) S).
    """
    c = plant.b + (float(friction_dry_slope(0.0, plant.to_array())) if dry_friction else 0.0)
    k_pl = (g["p1"] - g["p2"]) / (1.0 + plant.area_ratio)
    Kx = np.zeros(n)
    Kx[0] = g["y"]
    Kx[1] = g["v"] + k_pl * c / plant.S
    Kx[2] = g["a"] + k_pl * plant.M / plant.S
    return Kx


def _plant_yva_spool(plant, y0, dry_friction):
    """Linearised bench at rest at y0 (SI): ``y''' = -a1 a - a2 v + b0 xs`` (eqs. (12)-(14)
    linearised; exact for the position when C_leak = 0, the mean-pressure mode being then
    an uncontrollable integrator left out) and the spool ``xs'' = w^2 (u - xs) - 2 zeta w
    xs'``. States [y, v, a, xs, vs]; returns (A, B, names)."""
    lm = linearize(plant, y0=y0, form="yva", dry_friction=dry_friction)
    w, z = plant.omega_v, plant.zeta_v
    A = np.array([[0.0, 1.0, 0.0, 0.0, 0.0],
                  [0.0, 0.0, 1.0, 0.0, 0.0],
                  [0.0, -lm.a2, -lm.a1, lm.b0, 0.0],
                  [0.0, 0.0, 0.0, 0.0, 1.0],
                  [0.0, 0.0, 0.0, -w * w, -2.0 * z * w]])
    B = np.array([[0.0], [0.0], [0.0], [0.0], [w * w]])
    return A, B, ("y", "v", "a", "xs", "vs")


def estimate_errors(result):
    """``(N, 3)`` array ``[v_hat - v, a_hat - a, y_meas - y]`` [m/s, m/s^2, m] of a
    :class:`~ehservo.simulation.SimulationResult`: the inputs of :func:`error_sensitivity`."""
    return np.column_stack([result.v_hat - result.v, result.a_hat - result.a,
                            result.y_meas - result.y])


def predict_error(sys, result, inputs=SENSITIVITY_INPUTS, t_from=None):
    """Position error [m] the linear system ``sys`` predicts from the logged estimate errors.

    Parameters
    ----------
    sys : control.StateSpace
        Output of :func:`error_sensitivity` (sampled at the result's period, or continuous).
    result : SimulationResult
        A run that rests (or holds) near the linearisation point.
    inputs : tuple of str
        Names of the inputs to feed (the others are set to zero), e.g. ``("n_v",)``.
    t_from : float or None
        Start feeding at this time [s] (the linear state starts at zero there); None: from
        the start.

    Returns
    -------
    t : numpy.ndarray
        Times [s] over ``t >= t_from``.
    e : numpy.ndarray
        Predicted position error [m] at those times.
    """
    control = _control()
    unknown = set(inputs) - set(SENSITIVITY_INPUTS)
    if unknown:
        raise ValueError(f"inputs must be among {SENSITIVITY_INPUTS}, got {sorted(unknown)}")
    t = result.t
    w = np.ones(t.size, bool) if t_from is None else t >= t_from
    U = estimate_errors(result)[w].T.copy()
    for i, name in enumerate(SENSITIVITY_INPUTS):
        if name not in inputs:
            U[i] = 0.0
    tt = t[w] - t[w][0]
    if sys.isdtime(strict=True) and not math.isclose(sys.dt, float(t[1] - t[0]), rel_tol=1e-9):
        raise ValueError(f"sys is sampled at {sys.dt} s but the result at {t[1] - t[0]} s")
    resp = control.forced_response(sys, T=tt, U=U)
    return t[w], np.asarray(resp.outputs).ravel()

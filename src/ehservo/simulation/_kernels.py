"""The sampled-data closed loop, compiled: sensors -> differentiator -> controller -> ZOH -> plant.

At each tick t_k = k dt (1 kHz on the bench):

1. the sensors read the plant state (true value + seeded noise, clipped to the range,
   quantised by the 16-bit ADC);
2. the differentiator steps on the measured position (estimates y_hat, v_hat, a_hat);
3. the controller computes u_k from the reference sample, the measured position and
   pressures and the estimates -- never from the plant's true velocity or acceleration;
4. u_k (or u_(k-1) with the one-sample computation delay) passes the valve's play
   (``hysteresis``; identity for the ideal valve, :func:`ehservo.plant.spool_play`) and is
   held while the plant is integrated to t_(k+1) (RK4 sub-steps,
   :func:`ehservo.plant.advance`; the loop hands the derivatives it
   evaluated for the true acceleration to :func:`ehservo.plant.integrate.advance_from` as the
   first RK4 stage, with the sub-step bound's parameter-only terms computed once,
   :func:`~ehservo.plant.integrate.advance_from_constants`).
"""

from __future__ import annotations

import inspect
import linecache
from enum import IntEnum

import numpy as np
from numba import njit

from ..control.integral import integral_u
from ..control.registry import CONTROLLER_ORDER, ControllerInfo, controller_names, get_controller
from ..differentiators.registry import METHOD_ORDER, get_method, method_names
from ..plant.hydraulics import spool_play
from ..plant.integrate import advance_from_constants, substep_constants
from ..plant.model import X, rhs_scalar
from ..plant.params import I_PP, I_PT
from ..plant.sensors import SN
from ..plant.sensors import adc_quantise_levels as _adc_levels
from .result import REC_COLUMNS as _RECORDED

__all__ = ["DIFF_EXACT", "LOOP_CTRL_KERNELS", "LOOP_DIFF_KERNELS", "REC_COLUMNS", "closed_loop",
           "control_u", "diff_step", "loop_code"]

#: columns of the record array written by :func:`closed_loop`: the series of
#: :class:`~ehservo.simulation.SimulationResult` declared ``recorded`` (their one declaration,
#: with the units)
REC_COLUMNS = _RECORDED
#: index of each record column (``rec[k, R.y_hat]``), generated from REC_COLUMNS
R = IntEnum("R", REC_COLUMNS, start=0)


def _kernel_table(order, lookup) -> tuple:
    """The compiled kernels of the built-in entries, in the registry's explicit order (a
    kernel shared by two entries once)."""
    kernels = (lookup(name).loop_kind for name in order)
    return tuple(dict.fromkeys(k for k in kernels if k is not None))


#: the differentiator step kernels :func:`diff_step` dispatches to, index = branch number:
#: the built-in methods' ``MethodInfo.loop_kind`` in the registry's order (``METHOD_ORDER``),
#: the one table of the compiled boundary's name -> integer codes (:func:`loop_code`)
LOOP_DIFF_KERNELS = _kernel_table(METHOD_ORDER, get_method)
#: code of the "exact" oracle (the plant's true y, v, a; a study tool, not a registered method)
DIFF_EXACT = -1
#: the control-law kernels :func:`control_u` dispatches to (index = branch number): the
#: built-in controllers' ``ControllerInfo.loop_kind`` in ``CONTROLLER_ORDER``
LOOP_CTRL_KERNELS = _kernel_table(CONTROLLER_ORDER, get_controller)


def loop_code(info) -> int:
    """Branch number of a registry entry (method or controller) in its compiled dispatcher:
    the index of its ``loop_kind`` in :data:`LOOP_DIFF_KERNELS` or :data:`LOOP_CTRL_KERNELS`.

    Parameters
    ----------
    info : MethodInfo or ControllerInfo
        The registry entry.

    Returns
    -------
    int
        The branch number.

    Raises
    ------
    ValueError
        If the entry has no compiled kernel, or its kernel has no branch in the dispatcher
        (a kernel first registered at run time: the dispatcher is compiled from the
        built-in entries), naming it.
    """
    if isinstance(info, ControllerInfo):
        table, what, kernel, where = LOOP_CTRL_KERNELS, "controller", "law kernel", "control_u"
    else:
        table, what, kernel, where = LOOP_DIFF_KERNELS, "differentiator", "step kernel", \
            "diff_step"
    if info.loop_kind is None:  # the message (which lists the registry) only when raised
        if isinstance(info, ControllerInfo):
            raise ValueError(f"controller {info.name!r} has no compiled law kernel for the "
                             f"closed loop; choose from {controller_names(loop=True)}")
        raise ValueError(f"differentiator {info.name!r} has no compiled closed-loop kernel; "
                         f"choose from {method_names(loop=True)} or 'exact'")
    for i, k in enumerate(table):
        if k is info.loop_kind:
            return i
    raise ValueError(f"{what} {info.name!r}: its {kernel} is not wired into the compiled "
                     f"dispatcher (ehservo.simulation._kernels.{where}, made from the "
                     "built-in entries of the registry's explicit order)")


#: the generated source of each dispatcher, by name (also in ``linecache`` for tracebacks)
DISPATCH_SOURCES: dict[str, str] = {}


def _dispatcher(name: str, params: tuple, kernels: tuple, doc: str, *, returns: bool,
                otherwise=None):
    """Compile ``name(kind, *params)``: branch ``kind == i`` calls ``kernels[i]`` with the
    arguments its Python signature names (each must be one of ``params``), and returns its
    value if ``returns``. ``otherwise``: the body of the final ``else`` (statements on
    ``params``); None: the last kernel is the ``else``. The source is generated from the
    table once, here (:data:`DISPATCH_SOURCES`)."""
    calls = []
    for k in kernels:
        args = list(inspect.signature(k.py_func).parameters)
        unknown = [a for a in args if a not in params]
        if unknown:
            raise TypeError(f"kernel {k.py_func.__qualname__} takes {unknown}, which "
                            f"{name} does not have (its arguments: {params})")
        calls.append(f"{'return ' if returns else ''}_k{len(calls)}({', '.join(args)})")
    if otherwise is None:
        *calls, otherwise = calls
    lines = [f"def {name}(kind, {', '.join(params)}):"]
    for i, call in enumerate(calls):
        lines += [f"    {'if' if i == 0 else 'elif'} kind == {i}:", f"        {call}"]
    lines += ["    else:", f"        {otherwise}"]
    src = "\n".join(lines) + "\n"
    filename = f"<ehservo.simulation._kernels.{name}>"
    DISPATCH_SOURCES[name] = src
    linecache.cache[filename] = (len(src), None, src.splitlines(True), filename)
    env = {f"_k{i}": k for i, k in enumerate(kernels)}
    exec(compile(src, filename, "exec"), env)  # noqa: S102 - source made above from the table
    fn = env[name]
    fn.__doc__ = doc
    fn.__module__ = __name__
    return njit(inline="always", error_model="numpy")(fn)


#: ``diff_step(kind, state, xk, params, out, y_true, v_true, a_true)``
diff_step = _dispatcher(
    "diff_step", ("state", "xk", "params", "out", "y_true", "v_true", "a_true"),
    LOOP_DIFF_KERNELS,
    """One differentiator sample in the loop: branch ``kind`` of :data:`LOOP_DIFF_KERNELS`.

    Parameters
    ----------
    kind : int
        Index into :data:`LOOP_DIFF_KERNELS`, or :data:`DIFF_EXACT`.
    state : numpy.ndarray, shape (S,)
        The differentiator's state, updated in place.
    xk : float
        Measured position [m].
    params : numpy.ndarray
        The differentiator's parameter array.
    out : numpy.ndarray, shape (3,)
        Receives the estimates y_hat [m], v_hat [m/s], a_hat [m/s^2].
    y_true : float
        True position [m] (used by the oracle only).
    v_true : float
        True velocity [m/s] (oracle only).
    a_true : float
        True acceleration [m/s^2] (oracle only).
    """, returns=False,
    # "exact" (DIFF_EXACT): the plant's true state (a study oracle, not a sensor)
    otherwise="out[0] = y_true; out[1] = v_true; out[2] = a_true")

#: ``control_u(kind, yd, vd, ad, jd, y, v, a, p1, p2, pP, pT, gains, pm, state, dt)``
control_u = _dispatcher(
    "control_u", ("yd", "vd", "ad", "jd", "y", "v", "a", "p1", "p2", "pP", "pT", "gains", "pm",
                  "state", "dt"),
    LOOP_CTRL_KERNELS,
    """The control law in the loop: branch ``kind`` of :data:`LOOP_CTRL_KERNELS` (each law
    gets the arguments its kernel's signature names).

    Parameters
    ----------
    kind : int
        Index into :data:`LOOP_CTRL_KERNELS`.
    yd, vd, ad, jd : float
        Desired position [m], velocity [m/s], acceleration [m/s^2], jerk [m/s^3].
    y : float
        Measured position [m].
    v : float
        Estimated velocity [m/s].
    a : float
        Estimated acceleration [m/s^2].
    p1, p2 : float
        Measured chamber pressures [Pa].
    pP, pT : float
        Measured supply and tank pressures [Pa].
    gains : numpy.ndarray
        The law's gain array.
    pm : numpy.ndarray
        The design-model parameter array.
    state : numpy.ndarray
        The law's state (the adaptive law's estimates), updated in place.
    dt : float
        Control period [s].

    Returns
    -------
    float
        u in [-1, 1].
    """, returns=True)


@njit(cache=True, error_model="numpy", nogil=True)
def closed_loop(ref, x0, p, n_sub, dt, pm, ctrl_kind, ctrl_gains, diff_kind, diff_params,
                diff_state, noise, adc, adc_bits, delay, rec, ctrl_state, integ, est):
    """Run the closed loop over ``ref.shape[0]`` ticks.

    Parameters
    ----------
    ref : numpy.ndarray, shape (N, 4)
        Reference samples at t_k: y_d [m], v_d [m/s], a_d [m/s^2], jerk_d [m/s^3].
    x0 : numpy.ndarray, shape (6,)
        Initial plant state [y (m), v (m/s), p1 (Pa), p2 (Pa), xs (m), vs (m/s)]; copied.
    p : numpy.ndarray, shape (N_PARAMS,)
        Plant parameter array (``BenchParams.to_array()``).
    n_sub : int
        RK4 sub-steps per tick.
    dt : float
        Control period [s].
    pm : numpy.ndarray, shape (N_PARAMS,)
        Design-model parameter array the controller uses (may differ from ``p``).
    ctrl_kind : int
        Index into :data:`LOOP_CTRL_KERNELS`.
    ctrl_gains : numpy.ndarray
        Controller gain array (layout of :mod:`ehservo.control`).
    diff_kind : int
        Index into :data:`LOOP_DIFF_KERNELS`, or :data:`DIFF_EXACT`: the plant's true y, v, a
        (an oracle for studies and tests that separates estimation from control; no real loop
        has it).
    diff_params : numpy.ndarray
        The differentiator's parameter array.
    diff_state : numpy.ndarray
        The differentiator's (fresh) state array, updated in place.
    noise : numpy.ndarray, shape (N, 5)
        Sensor noise [m, Pa, Pa, Pa, Pa] for y, p1, p2, pP, pT.
    adc : numpy.ndarray, shape (5, 2)
        ADC ranges [lo, hi] of the five sensors (``Sensors.adc_array()``).
    adc_bits : float
        ADC resolution [bit].
    delay : bool
        Apply u_(k-1) instead of u_k during tick k (one-sample computation delay).
    rec : numpy.ndarray, shape (N, 12)
        Output, columns :data:`REC_COLUMNS` (true state at t_k, measurements, estimates, and
        the input u_k applied on [t_k, t_(k+1))).
    ctrl_state : numpy.ndarray
        The law's state (the adaptive law's estimates; the integral u_I in ``[0]`` for a law
        with integral action), updated in place.
    integ : numpy.ndarray, shape (2,)
        Integral action ``[k_i, u_i_max]`` (:mod:`ehservo.control.integral`); ``k_i = 0``:
        none (the law's output is used unchanged).
    est : numpy.ndarray, shape (N, n_est)
        Output: ``ctrl_state[:n_est]`` at each tick, before the tick's update (n_est = 0 for
        a law that adapts nothing).

    Returns
    -------
    int
        Number of ticks completed (N unless the plant state became non-finite).
    """
    x = x0.copy()
    z = np.empty(3)
    u_prev = 0.0
    w_play = 0.0  # output of the valve's play (hysteresis), centred at the start
    n = ref.shape[0]
    pP_true = p[I_PP]
    pT_true = p[I_PT]
    levels = 2.0**adc_bits  # ADC codes (once, not per reading)
    n_est = est.shape[1]
    sub_c = substep_constants(dt, p)  # the sub-step bound's parameter-only terms, once
    for k in range(n):
        y, v, p1, p2 = x[X.y], x[X.v], x[X.p1], x[X.p2]
        # the true acceleration a = dv/dt (rhs_scalar returns dx/dt in STATE_NAMES order);
        # these derivatives do not depend on u and are the first RK4 stage of the tick
        f_y, a, f_p1, f_p2, f_xs, _dvs = rhs_scalar(x[X.y], x[X.v], x[X.p1], x[X.p2], x[X.xs],
                                                    x[X.vs], u_prev, p)
        # 1. sensors
        ym = _adc_levels(y + noise[k, SN.y], adc[SN.y, 0], adc[SN.y, 1], levels)
        p1m = _adc_levels(p1 + noise[k, SN.p1], adc[SN.p1, 0], adc[SN.p1, 1], levels)
        p2m = _adc_levels(p2 + noise[k, SN.p2], adc[SN.p2, 0], adc[SN.p2, 1], levels)
        pPm = _adc_levels(pP_true + noise[k, SN.pP], adc[SN.pP, 0], adc[SN.pP, 1], levels)
        pTm = _adc_levels(pT_true + noise[k, SN.pT], adc[SN.pT, 0], adc[SN.pT, 1], levels)
        # 2. differentiator on the measured position
        diff_step(diff_kind, diff_state, ym, diff_params, z, y, v, a)
        # 3. controller: measured position and pressures, estimated v and a only
        for j in range(n_est):
            est[k, j] = ctrl_state[j]
        uk = control_u(ctrl_kind, ref[k, 0], ref[k, 1], ref[k, 2], ref[k, 3], ym, z[1], z[2],
                       p1m, p2m, pPm, pTm, ctrl_gains, pm, ctrl_state, dt)
        if integ[0] != 0.0:
            uk = integral_u(uk, ym - ref[k, 0], ctrl_state, integ, dt)
        u_apply = u_prev if delay else uk
        rec[k, R.y] = y
        rec[k, R.v] = v
        rec[k, R.a] = a
        rec[k, R.p1] = p1
        rec[k, R.p2] = p2
        rec[k, R.y_meas] = ym
        rec[k, R.p1_meas] = p1m
        rec[k, R.p2_meas] = p2m
        rec[k, R.y_hat] = z[0]
        rec[k, R.v_hat] = z[1]
        rec[k, R.a_hat] = z[2]
        rec[k, R.u] = u_apply
        # 4. zero-order hold over the tick
        w_play = spool_play(u_apply, w_play, p)  # identity for the ideal valve
        advance_from_constants(x, w_play, dt, n_sub, p, sub_c, f_y, a, f_p1, f_p2, f_xs)
        u_prev = uk
        if not (np.isfinite(x[X.y]) and np.isfinite(x[X.v]) and np.isfinite(x[X.p1])
                and np.isfinite(x[X.p2])):
            return k + 1
    return n

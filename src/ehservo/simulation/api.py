"""``simulate()``: one closed-loop run of the bench, from a trajectory to a result object."""

from __future__ import annotations

import contextlib
import contextvars
import math
import threading

import numpy as np

from ..checks import (
    MAX_DURATION_S,
    MAX_RK4_STEPS,
    MAX_SUBSTEPS,
    check_dt,
    check_finite,
    check_integer,
    check_state_vector,
)
from ..plant import N_STATES, BenchParams, SensorParams, Sensors, rest_state
from ..plant.integrate import DEFAULT_SUBSTEPS
from . import controllers as _ctrl
from ._kernels import DIFF_EXACT, REC_COLUMNS
from ._kernels import closed_loop as _closed_loop_kernel
from .faults import estimator_fault
from .health import health_metrics
from .metrics import compute_metrics
from .result import SimulationResult

__all__ = ["shared_inputs", "simulate"]

def _is_auto(d) -> bool:
    from ..differentiators import AutoKalman

    return isinstance(d, AutoKalman)


def _interruptible(kernel, *args):
    """``kernel(*args)`` (a ``nogil`` compiled loop) such that Ctrl-C stops the wait at once.

    Called from the main thread, the kernel runs in a worker thread while the main thread
    waits in short joins, where Python handles SIGINT: the KeyboardInterrupt is raised at
    once, and the abandoned kernel finishes its (bounded, ``MAX_RK4_STEPS``) work in the
    background with its result dropped (a process that exits on Ctrl-C, like the CLI, ends
    it). From any other thread (sweep workers) the kernel is called directly.
    """
    if threading.current_thread() is not threading.main_thread():
        return kernel(*args)
    box = {}

    def work():
        try:
            box["out"] = kernel(*args)
        except BaseException as exc:  # re-raised in the caller's thread
            box["exc"] = exc

    th = threading.Thread(target=work, name="ehservo-simulate", daemon=True)
    th.start()
    while th.is_alive():
        th.join(0.05)
    if "exc" in box:
        raise box["exc"]
    return box["out"]


#: plant sub-steps (ticks x n_sub) above which simulate() runs the kernel in a worker thread
#: so that Ctrl-C interrupts it at once; a shorter run (about 0.3 s of compiled loop, up to
#: 5x that where the stability bound raises the sub-steps, e.g. held at an end stop) is
#: called directly, which saves the thread's start (about 1 ms, a tenth of a 10 s run)
INTERRUPTIBLE_ABOVE = 2_000_000


def closed_loop(*args):
    """The compiled closed loop (``_kernels.closed_loop``), interruptible by Ctrl-C."""
    return _interruptible(_closed_loop_kernel, *args)


def _check_reference(trajectory, ref, plant, dt):
    """Refuse a sine the sampled loop cannot represent, at or above the Nyquist frequency of
    the loop (0.5 / dt). A reference that leaves the stroke or outruns the valve is a study
    the library allows: it is reported by a :class:`~ehservo.simulation.health.HealthWarning`
    and counted in the metrics (``ehservo run`` refuses it)."""
    freq = getattr(trajectory, "frequency", None)
    if isinstance(freq, int | float) and freq >= 0.5 / dt:
        raise ValueError(f"trajectory frequency {freq:g} Hz is not below the Nyquist frequency "
                         f"{0.5 / dt:g} Hz of the loop (dt = {dt:g} s)")


#: the memo of :func:`shared_inputs` in this thread's context (None outside one)
_SHARED = contextvars.ContextVar("ehservo_simulate_shared", default=None)


@contextlib.contextmanager
def shared_inputs():
    """Within the block, :func:`simulate` calls of this thread share the inputs that do not
    depend on the run's draws: the reference samples of one trajectory object (the same
    object, the same ``duration`` and ``dt``; evaluated once, about 0.15 ms of a 4 s run)
    and the static-error mask, and the differentiator built from the same method name,
    options and ``dt`` (read by the loop, never changed by it). Results are the same to the
    last bit as without the block. A sweep's task runs its batch of runs in one
    (:func:`ehservo.sweep.run_batch`). The arrays a result holds may then be shared
    with the other results of the block: do not write into them.
    """
    token = _SHARED.set({})
    try:
        yield
    finally:
        _SHARED.reset(token)


def _memo_key(*parts):
    """A key of the :func:`shared_inputs` memo, or None when a part is not hashable."""
    try:
        hash(parts)
    except TypeError:
        return None
    return parts


_DEFAULTS: dict = {}


def _default_plant() -> BenchParams:
    """The paper's bench, ``BenchParams()``, made (and validated) once: it is frozen."""
    p = _DEFAULTS.get("plant")
    if p is None:
        p = _DEFAULTS["plant"] = BenchParams()
    return p


def _default_sensors() -> SensorParams:
    """The paper's sensors, ``SensorParams()``, made once (frozen)."""
    sp = _DEFAULTS.get("sensors")
    if sp is None:
        sp = _DEFAULTS["sensors"] = SensorParams()
    return sp


def _reference(parts, n):
    """The reference samples ``trajectory.evaluate(t)`` as a float64 (n, 4) array, column-major
    (each series contiguous, as the result and the metrics read it) when the trajectory
    returns four arrays of shape (n,); anything else as ``numpy.column_stack`` makes it, also
    column-major (one compiled specialisation of the loop; the caller checks the shape)."""
    if (isinstance(parts, tuple | list) and len(parts) == 4
            and all(isinstance(q, np.ndarray) and q.shape == (n,) for q in parts)):
        out = np.empty((4, n))
        for i, q in enumerate(parts):
            out[i] = q  # the same conversion to float64 as numpy.asarray(q, float64)
        return out.T
    return np.asfortranarray(np.column_stack(parts), dtype=np.float64)


def simulate(trajectory, controller="backstepping", differentiator="ard", *, duration=None,
             seed=0, plant_params=None, model_params=None, dt=1e-3, n_sub=DEFAULT_SUBSTEPS,
             delay=False, sensor_params=None, controller_options=None,
             differentiator_options=None, metrics_from=1.0, static_settle=0.2, x0=None):
    """Simulate the sampled-data closed loop of the bench.

    Data flow per tick: trajectory -> controller (fed by the sensors and the differentiator)
    -> valve input (zero-order hold) -> plant -> sensors.

    Parameters
    ----------
    trajectory : object
        Has ``evaluate(t) -> (y_d, v_d, a_d, jerk_d)`` [m, m/s, m/s^2, m/s^3] for t of shape
        (N,) [s], and ``t_end`` [s] (:mod:`ehservo.trajectories`); optionally
        ``hold_mask(t, settle=...)`` for the static error.
    controller : str or object
        A registered controller by name, any of
        ``ehservo.control.controller_names(loop=True)`` (the paper's ``"backstepping"``,
        eq. (16), and ``"linear"``, eq. (22), and the laws added beyond the paper; each
        class's docstring gives its equations), or an instance of a registered class.
    differentiator : str or Differentiator
        A registered method with a compiled loop kernel, any of
        ``ehservo.differentiators.method_names(loop=True)`` (those that need ``L``, such as
        ``"levant"``, take it in ``differentiator_options={"L": ...}``), an order-2
        differentiator object with this ``dt``, or ``"exact"``: the plant's true y, v, a fed
        to the controller (an oracle for studies and plumbing tests, not a differentiator).
        ``"auto"`` by name keeps only the filters of its bank with which the linearised
        loop is stable (:mod:`ehservo.simulation.loop_safe`; ``config["auto_bank"]`` says
        how many); an ``AutoKalman`` object is used as given.
    duration : float, optional
        Simulated time [s], > 0 and at most ``ehservo.checks.MAX_DURATION_S`` (3600 s);
        default ``trajectory.t_end``.
    seed : int or numpy.random.Generator
        Sensor noise seed, >= 0 (runs repeat exactly).
    plant_params : BenchParams, optional
        The simulated bench (default: the paper's bench).
    model_params : BenchParams, optional
        The model the controller is designed on (default: derived from the plant's, see
        :func:`ehservo.control.design_params`); give a different set to study model
        mismatch.
    dt : float
        Control period [s], > 0 (1 kHz on the bench).
    n_sub : int
        Minimum RK4 sub-steps of the plant per tick (default 4; each tick raises it where the
        plant is stiff, :func:`ehservo.plant.integrate.tick_substeps`), an integer from 1 to
        ``ehservo.checks.MAX_SUBSTEPS`` (1000); ticks times ``n_sub`` at most
        ``ehservo.checks.MAX_RK4_STEPS`` (1e8, about a minute of compiled loop). Ctrl-C
        interrupts a call from the main thread at once (KeyboardInterrupt) when the run is
        longer than ``INTERRUPTIBLE_ABOVE`` plant sub-steps (2e6, about 0.3 s of compiled
        loop); a shorter one ends first.
    delay : bool
        One-sample computation delay (u_k applied from t_(k+1)).
    sensor_params : SensorParams, optional
        The sensors (default: the paper's).
    controller_options : dict, optional
        Keyword options of the controller's registered builder (e.g. gains ``c1`` [1/s]).
    differentiator_options : dict, optional
        Keyword options of the differentiator's class (e.g. ``L`` [m/s^3]).
    metrics_from : float
        Start of the metrics window [s], finite, >= 0 and < ``duration`` (skips the
        start-up transient).
    static_settle : float
        Settling time after the end of a motion before the static error window starts [s],
        finite, >= 0 (trajectories with ``hold_mask``).
    x0 : array_like, shape (6,), optional
        Initial plant state [y (m), v (m/s), p1 (Pa), p2 (Pa), xs (-), vs (1/s)], finite;
        default at rest at ``y_d(0)`` with gravity held.

    Returns
    -------
    SimulationResult
        The time series at the ticks, the metrics and the run's configuration. An estimate
        beyond twice the bench's physical velocity or acceleration bound
        (:mod:`ehservo.simulation.faults`) sets ``metrics["estimator_fault"]``, its time
        ``metrics["estimator_fault_at_s"]`` and the reason ``estimator_fault`` (a sentence);
        ``metrics["max_abs_error_whole_m"]`` covers every tick, not only the window.

    Raises
    ------
    TypeError
        For an argument of the wrong type (e.g. ``n_sub=2.7``), naming it.
    ValueError
        For an out-of-range value (e.g. ``n_sub=0``, ``metrics_from=nan``), naming it.
    """
    if not callable(getattr(trajectory, "evaluate", None)):
        raise TypeError("trajectory must have evaluate(t) -> (y, v, a, jerk) (e.g. "
                        "ehservo.trajectories.Sine), got "
                        f"{type(trajectory).__name__} {trajectory!r}")
    dt = check_dt(dt)
    n_sub = check_integer("n_sub", n_sub, minimum=1, maximum=MAX_SUBSTEPS)
    if not isinstance(delay, bool | np.bool_):
        raise TypeError(f"delay must be a bool, got {type(delay).__name__} {delay!r}")
    if not isinstance(seed, np.random.Generator):
        check_integer("seed", seed, minimum=0)
    check_finite("metrics_from", metrics_from, minimum=0.0)
    static_settle = check_finite("static_settle", static_settle, minimum=0.0)
    plant = _default_plant() if plant_params is None else plant_params
    if not isinstance(plant, BenchParams):
        raise TypeError("plant_params must be a BenchParams")
    if sensor_params is not None and not isinstance(sensor_params, SensorParams):
        raise TypeError("sensor_params must be a SensorParams")
    ctrl = _ctrl.make(controller, plant, model_params, controller_options, dt=dt)
    if getattr(ctrl.law, "dt", dt) != dt:
        raise ValueError(f"controller dt = {ctrl.law.dt} s differs from the loop's dt = {dt} s")
    memo = _SHARED.get()
    dkey = (None if memo is None or not isinstance(differentiator, str) else _memo_key(
        "diff", differentiator, dt, tuple(sorted((differentiator_options or {}).items()))))
    if dkey is not None and dkey in memo:
        diff, dkind = memo[dkey]
    else:
        diff, dkind = _ctrl.loop_differentiator(differentiator, dt, differentiator_options)
        if dkey is not None:
            memo[dkey] = diff, dkind
    if duration is None:
        if not hasattr(trajectory, "t_end"):
            raise TypeError(f"trajectory {trajectory!r} has no t_end: give duration")
        duration = float(trajectory.t_end)
    if (isinstance(duration, bool) or not isinstance(duration, int | float | np.number)
            or not (math.isfinite(duration) and duration > 0)):
        raise ValueError(f"duration must be a positive number of seconds, got {duration!r}")
    if duration > MAX_DURATION_S:
        raise ValueError(f"duration {duration:g} s is longer than {MAX_DURATION_S:g} s, the "
                         "longest run simulated in one call")
    if duration <= metrics_from:
        raise ValueError(f"duration ({duration} s) must exceed metrics_from ({metrics_from} s), "
                         "the start of the metrics window")
    n = int(round(duration / dt)) + 1
    if n * n_sub > MAX_RK4_STEPS:
        raise ValueError(f"duration {duration:g} s at dt = {dt:g} s with n_sub = {n_sub} is "
                         f"{n * n_sub:.3g} plant sub-steps, more than the {MAX_RK4_STEPS:.0e} "
                         "of one call (about a minute of compiled loop, which runs to its end "
                         "even after Ctrl-C); lower n_sub or split the run")
    # the trajectory object is kept in the memo with its samples: its id is not reused
    rkey = None if memo is None else ("ref", id(trajectory), n, dt, static_settle)
    shared = None if rkey is None else memo.get(rkey)
    if shared is not None and shared[0] is trajectory:
        t, ref, hold = shared[1:]
    else:
        t = np.arange(n) * dt
        ref = _reference(trajectory.evaluate(t), n)
        if ref.shape != (n, 4) or not np.all(np.isfinite(ref)):
            raise ValueError("trajectory.evaluate(t) must return 4 finite arrays (y, v, a, "
                             "jerk)")
        hold = (trajectory.hold_mask(t, settle=static_settle)
                if hasattr(trajectory, "hold_mask") else None)
        if rkey is not None:
            memo[rkey] = trajectory, t, ref, hold
    _check_reference(trajectory, ref, plant, dt)
    auto_note = None
    if isinstance(differentiator, str) and _is_auto(diff):
        from .loop_safe import loop_safe_auto

        diff, auto_note = loop_safe_auto(diff, ctrl.law, plant, ref[:, 0])
    x_init = (rest_state(plant, float(ref[0, 0])) if x0 is None
              else check_state_vector("x0", x0, N_STATES))
    sensors = Sensors(plant, seed, sensor_params or _default_sensors())
    noise = np.ascontiguousarray(sensors.noise_block(n))
    adc = sensors.adc_array()
    # the kernel writes every row of the ticks it completes; the rest is set to NaN after it.
    # Column-major (n, 12): each recorded series is a contiguous column, which the metrics,
    # the checks and the result's arrays read without a copy or a strided pass
    rec = np.empty((len(REC_COLUMNS), n)).T
    est = np.empty((n, len(ctrl.estimate_names())))
    run = closed_loop if n * n_sub > INTERRUPTIBLE_ABOVE else _closed_loop_kernel
    completed = run(ref, x_init, plant.to_array(), n_sub, dt, ctrl.model_array(),
                            ctrl.code, ctrl.gains_array(), dkind, diff.kernel_params(),
                            np.asarray(diff.initial_state()), noise, adc,
                            float(sensors.sp.adc_bits), bool(delay), rec,
                            ctrl.initial_state(), ctrl.integral_array(), est)
    rec[completed:] = np.nan
    est[completed:] = np.nan
    cols = {name: rec[:, i] for i, name in enumerate(REC_COLUMNS)}
    metrics = compute_metrics(t, cols["y"], ref[:, 0], cols["u"], cols["v"], cols["a"],
                              cols["v_hat"], cols["a_hat"], stroke=plant.l, t_from=metrics_from,
                              hold_mask=hold, completed=completed)
    fault, fault_reason = estimator_fault(t, cols["v_hat"], cols["a_hat"], plant,
                                          completed=completed)
    metrics.update(fault)  # the keys in METRIC_NAMES' order: the faults, then the health counts
    metrics.update(health_metrics(t, ref, cols, noise, adc, plant, completed))
    config = {
        "controller": ctrl.describe(), "controller_repr": repr(ctrl.law),
        "differentiator": "exact (oracle)" if dkind == DIFF_EXACT else repr(diff), "dt_s": dt,
        "duration_s": duration, "seed": seed, "n_sub": n_sub, "delay": bool(delay),
        "metrics_from_s": metrics_from, "trajectory": repr(trajectory),
    }
    if auto_note is not None:
        config["auto_bank"] = auto_note
    return SimulationResult(t=t, y_ref=ref[:, 0], v_ref=ref[:, 1], a_ref=ref[:, 2],
                            jerk_ref=ref[:, 3], metrics=metrics, config=config,
                            estimates=ctrl.estimates(est),
                            estimate_units=dict(ctrl.estimate_names()),
                            estimator_fault=fault_reason, **cols)

"""The arguments of :func:`ehservo.sweep.run_sweep` (and of ``tune``), checked before anything
is run, made or deleted: :class:`SpecError` or TypeError naming the argument."""

from __future__ import annotations

import math

from ._base import SpecError, _check_batch, _is_int

__all__ = ["NO_WORKER_TIMEOUT_S", "check_run_args", "check_scheduler", "check_timeout"]

#: seconds [s] without any Dask worker (all died, none restarted) before a sweep gives up
#: (the default of ``run_sweep(no_worker_timeout=)`` and ``ehservo sweep --no-worker-timeout``)
NO_WORKER_TIMEOUT_S = 60.0


def check_scheduler(scheduler):
    """TypeError unless ``scheduler`` is None, an address string or a Dask client; a string
    must be an address Dask can parse (SpecError naming it).

    Parameters
    ----------
    scheduler : str, distributed.Client or None
        ``run_sweep``'s ``scheduler``.
    """
    if scheduler is None:
        return
    if isinstance(scheduler, str):
        if not scheduler.strip():
            raise SpecError("scheduler: an empty address; give tcp://host:port")
        return
    if not (callable(getattr(scheduler, "submit", None))
            and callable(getattr(scheduler, "scheduler_info", None))):
        raise TypeError(f"scheduler must be None, an address 'tcp://host:port' or a "
                        f"distributed.Client, got {type(scheduler).__name__} {scheduler!r}")


def check_timeout(value):
    """``no_worker_timeout``: None (the default) or seconds > 0 (SpecError otherwise).

    Parameters
    ----------
    value : float or None
        Seconds [s].
    """
    if value is None:
        return NO_WORKER_TIMEOUT_S
    if isinstance(value, bool) or not isinstance(value, int | float) or not (
            math.isfinite(value) and value > 0):
        raise SpecError(f"no_worker_timeout must be a finite number of seconds > 0, got "
                        f"{value!r}")
    return float(value)


def check_run_args(spec, *, workers, batch, no_worker_timeout, scheduler):
    """``run_sweep``'s arguments: ``(batch, timeout)`` with the defaults filled in (the
    spec's ``[sweep] batch``, :data:`NO_WORKER_TIMEOUT_S`); SpecError or TypeError naming
    the argument.

    Parameters
    ----------
    spec : SweepSpec
        The validated spec.
    workers : int or None
        Threads or worker processes, >= 1.
    batch : int or None
        Runs per task, >= 1.
    no_worker_timeout : float or None
        Seconds [s] > 0.
    scheduler : str, distributed.Client or None
        Where the runs go.
    """
    if workers is not None and not _is_int(workers, 1):
        raise SpecError(f"workers must be an integer >= 1, got {workers!r}")
    batch = _check_batch(batch, "batch")
    batch = batch if batch is not None else spec.batch
    timeout = check_timeout(no_worker_timeout)
    check_scheduler(scheduler)
    return batch, timeout

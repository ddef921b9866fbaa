"""The cluster: the runs split into tasks, submitted to threads of this process or to a Dask
cluster (a LocalCluster this sweep starts, or one given by address or as a client), and
their rows collected as they finish, with a watchdog for a cluster left without workers.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import time

from ._base import SpecError
from .arguments import NO_WORKER_TIMEOUT_S
from .schema import _frame
from .storage import _write_part, load_results
from .worker import _lost_rows, run_batch

__all__ = ["CONNECT_TIMEOUT_S", "LOCAL_MIN_BATCH", "MAX_BATCH", "MIN_BATCH", "NO_WORKER_TIMEOUT_S",
           "NoWorkerError", "connect", "watched"]

#: most runs per task of the automatic batching (~0.25 s of work at 5 ms per run)
MAX_BATCH = 50
#: fewest runs per task of the automatic batching, but for the last one (amortises the
#: ~2 ms of scheduler and client work per task)
MIN_BATCH = 4
#: the same for the local pools (:mod:`ehservo.sweep._local`), whose task costs about 0.2 ms
#: of the client's time: the last tasks are single runs, so the workers end within one run
LOCAL_MIN_BATCH = 1
#: seconds [s] :func:`connect` tries to reach a scheduler given by address before it gives
#: up (Dask retries a refused connection until then); the tests lower it for addresses
#: that nothing listens on
CONNECT_TIMEOUT_S = 10.0


def _batches(indices, batch, n_workers, min_batch=MIN_BATCH):
    """Split ``indices`` (run indices, list) into the runs of each Dask task, in order.

    ``batch`` fixes the task size. ``None`` is guided self-scheduling: each task takes
    1/(4 n_workers) of the runs still unassigned, between ``min_batch`` (:data:`MIN_BATCH`
    for Dask, :data:`LOCAL_MIN_BATCH` for a local pool) and :data:`MAX_BATCH`. Dask starts
    tasks in submission order, so the large tasks come first (few, to amortise the per-task
    overhead) and the small ones last, which keeps the workers finishing together instead
    of one idling through the other's last large batch.
    """
    if batch is not None:
        return [indices[i:i + batch] for i in range(0, len(indices), batch)]
    parts = []
    i = 0
    share = 4 * max(n_workers, 1)
    while i < len(indices):
        size = min(MAX_BATCH, max(min_batch, math.ceil((len(indices) - i) / share)))
        parts.append(indices[i:i + size])
        i += size
    return parts


_TRIM = "MALLOC_TRIM_THRESHOLD_"
_DASK_TRIM = "65536"  # the value of Dask's distributed.yaml (nanny pre-spawn-environ)


@contextlib.contextmanager
def _local_cluster_settings():
    """Dask settings while a sweep starts its own LocalCluster (a cluster given by address
    or as a Client keeps its own).

    * Workers that ignore SIGINT (preload :mod:`ehservo.sweep._sigint`): a Ctrl-C to the
      terminal's process group stops the sweep in this process (exit 130) without a
      KeyboardInterrupt traceback from every worker.
    * No statistical profiler in the workers: it samples the task thread's stack every
      10 ms for the dashboard, and this cluster has no dashboard.
    * Workers without Dask's ``MALLOC_TRIM_THRESHOLD_=65536`` (its nanny sets it so that
      long-lived workers hand memory back to the OS; it also fixes glibc's mmap threshold,
      so each run's arrays are mapped and page-faulted afresh: about 4 % more CPU per run,
      CHANGELOG.md). A sweep's worker holds a few MB. Dask's nanny writes the variable into
      this process's environment when it spawns a worker, so a value equal to Dask's own is
      also left out of the environment the workers are spawned with (and put back after);
      any other value, in the environment or in the Dask config, is the user's and is kept.
      A worker that its nanny restarts later (after a crash) gets Dask's value again. The
      environment is changed for the time the cluster starts: do not start processes from
      other threads meanwhile.
    """
    import dask

    env = dict(dask.config.get("distributed.nanny.pre-spawn-environ", default={}) or {})
    if str(env.get(_TRIM)) == _DASK_TRIM:  # Dask's default; a user's own value is kept
        del env[_TRIM]
    inherited = os.environ.get(_TRIM)
    drop = _TRIM not in env and inherited == _DASK_TRIM
    if drop:
        del os.environ[_TRIM]
    try:
        preload = list(dask.config.get("distributed.worker.preload", default=[]) or [])
        with dask.config.set({"distributed.worker.profile.enabled": False,
                              "distributed.nanny.pre-spawn-environ": env,
                              "distributed.worker.preload": preload + [
                                  "ehservo.sweep._sigint"]}):
            yield
    finally:
        if drop:
            os.environ[_TRIM] = inherited


def connect(scheduler=None, workers=None):
    """A Dask client for a sweep, and the cluster it started (if any).

    Parameters
    ----------
    scheduler : str, distributed.Client or None
        ``"tcp://host:port"`` of a running scheduler (connection timeout
        :data:`CONNECT_TIMEOUT_S`, 10 s), a client
        (returned as is), ``"processes"``: start a LocalCluster of worker processes, or
        None: the local pool (:func:`ehservo.sweep._local.local_client`: this process and
        processes forked from it, or threads).
    workers : int or None
        Local workers (this process included), or worker processes of the new LocalCluster
        (one thread each, no dashboard); default the CPU count.

    Returns
    -------
    tuple
        ``(client, cluster)``; ``cluster`` is the new LocalCluster or thread pool (the
        caller closes it and the client) or None when ``scheduler`` was given.

    Raises
    ------
    SpecError
        Naming the scheduler when it cannot be reached.
    """
    from ._local import PROCESSES, local_client

    if scheduler is None:  # the local pool (forked processes or threads)
        client = local_client(workers)
        return client, client
    from distributed import Client, LocalCluster

    if scheduler == PROCESSES:
        n = workers or os.cpu_count() or 1
        with _local_cluster_settings():
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=40)
        return Client(cluster), cluster
    if isinstance(scheduler, str):
        try:
            return Client(scheduler, timeout=CONNECT_TIMEOUT_S), None
        except (OSError, TimeoutError, ValueError) as exc:
            # Dask's message names the timeout ("Timed out trying to connect ... after 10 s")
            raise SpecError(f"scheduler {scheduler!r}: cannot connect ({exc})") from None
    return scheduler, None


#: seconds [s] between two looks at a Dask cluster's workers while no batch comes in
_POLL_S = 2.0


class NoWorkerError(SpecError):
    """The Dask cluster had no worker for ``no_worker_timeout`` seconds: the sweep ended.
    The runs finished before are saved (``saved`` of ``total``, in ``out``); a resume
    (the same call or command, with workers) computes the rest."""

    def __init__(self, message, timeout, saved=None, total=0, out=None):
        super().__init__(message)
        self.timeout, self.saved, self.total, self.out = timeout, saved, total, out


def _is_all_exit(record):
    """False for asyncio's "Task exception was never retrieved" of Dask's gather sentinel
    ``distributed.client.AllExit`` (a gather given up on, by the watchdog, leaves such a task
    behind, and closing the client ends it with AllExit), True for every other record."""
    exc = record.exc_info[1] if record.exc_info else None
    return not (type(exc).__name__ == "AllExit"
                and type(exc).__module__ == "distributed.client")


def _quiet_gather_leftovers():
    """Drop those records from the ``asyncio`` logger (once per process): no traceback on
    stderr for an internal Dask sentinel; every other asyncio record is kept."""
    log = logging.getLogger("asyncio")
    if _is_all_exit not in log.filters:
        log.addFilter(_is_all_exit)


def _no_worker(spec, runs_dir, timeout):
    head = f"no Dask worker for {timeout:g} s (all died and none was restarted)"
    if runs_dir is None:
        return NoWorkerError(f"{head}; nothing is saved (no out folder)", timeout, 0,
                             spec.n_runs)
    out = runs_dir.parent
    try:
        n = len(load_results(out, spec)) if runs_dir.is_dir() else 0
    except (SpecError, OSError):  # counted for the message only
        n = None
    what = "the finished runs" if n is None else f"the {n} finished runs of {spec.n_runs}"
    return NoWorkerError(f"{head}; {what} are saved in "
                         f"{runs_dir}: start workers and resume with the same command (or "
                         f"run_sweep with out={str(out)!r})", timeout, n, spec.n_runs, out)


def watched(client, futures, timeout, on_timeout):
    """Each finished Dask future of ``futures`` as ``(future, rows, exc)``, in the order
    they finish, with a watchdog for a cluster left without workers.

    Parameters
    ----------
    client : distributed.Client
        The client the futures belong to.
    futures : iterable of distributed.Future
        The tasks (each returns a list of rows).
    timeout : float
        Seconds [s] with no worker at all (and nothing gathered) before giving up.
    on_timeout : callable
        ``on_timeout()`` returns the exception raised then.

    Yields
    ------
    tuple
        ``(future, rows, None)``, or ``(future, None, exc)`` for a task lost with its
        worker (``KilledWorker``, lost data).

    Notes
    -----
    With no worker at all nothing ever finishes: neither a pending task nor the gathering
    of a finished one whose worker died after the task ended (Dask runs it again, and with
    no worker left it never does). So a gather waits :data:`_POLL_S` at most, and the
    workers are looked at between two gathers.
    """
    from distributed import wait

    _quiet_gather_leftovers()
    pending = set(futures)
    idle_since = None
    while pending:
        try:
            finished = wait(pending, timeout=_POLL_S, return_when="FIRST_COMPLETED").done
        except TimeoutError:
            finished = set()
        got = False
        for fut in finished:
            try:
                rows, exc = fut.result(timeout=_POLL_S), None
            except TimeoutError:
                break  # its worker died: look at the workers before the next gather
            except Exception as e:  # noqa: BLE001 - KilledWorker, lost data: the caller's
                rows, exc = None, e
            pending.discard(fut)
            got = True
            yield fut, rows, exc
        if got or client.nthreads():
            idle_since = None
        elif idle_since is None:
            idle_since = time.monotonic()
        elif time.monotonic() - idle_since > timeout:
            raise on_timeout()


def _compute(spec, todo, runs_dir, scheduler, workers, batch, progress, done, timeout):
    from ._local import ThreadClient, as_completed_for

    client, cluster = connect(scheduler, workers)
    own_client = scheduler is None or isinstance(scheduler, str)  # threads or "processes"
    # every new row, made one frame at the end: a frame per batch cost the client process
    # 4 ms of the cores the workers use
    rows_all = []

    def collect(chunk, rows, exc=None):
        """Write and keep a task's rows (``exc``: the task was lost, its runs become
        rows that are not saved)."""
        nonlocal done
        saved = exc is None
        if exc is not None:
            rows = _lost_rows(spec, chunk, exc)
        if runs_dir is not None and saved:
            _write_part(rows, spec, runs_dir)
        rows_all.extend(rows)
        done += len(rows)
        if progress:
            progress(done, spec.n_runs)

    try:
        n_workers = max(len(client.scheduler_info().get("workers", {})), 1)
        chunks = _batches(todo, batch, n_workers, min_batch=(
            LOCAL_MIN_BATCH if isinstance(client, ThreadClient) else MIN_BATCH))
        # the parsed spec travels with each task (pickled for Dask: no task parses or
        # validates it)
        futures = {client.submit(run_batch, spec, c, pure=False): c for c in chunks}
        if isinstance(client, ThreadClient):  # threads of this process: no worker can die
            for fut in as_completed_for(client)(list(futures)):
                try:
                    rows, exc = fut.result(), None
                except TimeoutError:
                    raise
                except Exception as e:  # noqa: BLE001 - as a Dask task's
                    rows, exc = None, e
                collect(futures[fut], rows, exc)
            return _one_frame(rows_all, spec)
        for fut, rows, exc in watched(client, futures, timeout,
                                      lambda: _no_worker(spec, runs_dir, timeout)):
            collect(futures[fut], rows, exc)
    finally:
        if own_client:
            client.close()
        if cluster is not None and cluster is not client:
            cluster.close()
    return _one_frame(rows_all, spec)


def _one_frame(rows, spec):
    """``[frame]`` of ``rows`` sorted by run (``[]`` without rows): what ``_compute``
    returns."""
    return [_frame(sorted(rows, key=lambda r: r["run"]), spec)] if rows else []

"""The local engine: runs on this machine's cores without a Dask cluster.

Two pools, the same task code (:func:`ehservo.sweep.engine.run_batch`) and so the same rows
to the last bit:

* :class:`ForkClient` (the default where the ``fork`` start method exists, Linux): this
  process and ``workers - 1`` worker processes forked from it when the first batch is
  submitted (:mod:`ehservo.sweep._fork`). A fork copies the warm process (numba's kernels
  already loaded, the modules imported), so a worker starts in milliseconds, with none of a
  Dask LocalCluster's start-up (spawning interpreters that import numba and load the kernels
  before any run), and nothing of ``__main__`` is imported again: a script without an
  ``if __name__ == "__main__":`` guard, ``python -`` reading stdin and a notebook work. Each
  worker process has its own interpreter lock, so the Python part of a run (building its
  settings, the metrics: about a fifth of a 4 s run) runs in parallel too.
* :class:`ThreadClient`: a pool of threads of this process. The closed loop's compiled
  kernel releases the GIL (``nogil=True``), so the kernels of two runs overlap; the Python
  part of each run holds the GIL and does not. Used where ``fork`` is missing (Windows,
  and macOS, whose default is ``spawn`` because frameworks there are not fork-safe), for
  one worker, or with ``EHSERVO_LOCAL_POOL=threads``.

Both are the part of ``distributed.Client`` the sweep engine and the tuner use
(``submit``, ``scheduler_info``, ``close``). :func:`run_rows` runs a whole spec and returns
plain rows (no pandas), for the paper's band in a core install.
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
import sys

__all__ = ["PROCESSES", "ForkClient", "ThreadClient", "as_completed_for", "local_client",
           "run_rows", "start_rows"]

#: ``scheduler=`` value of a new Dask LocalCluster of worker processes (None: local pool)
PROCESSES = "processes"
#: environment variable choosing the local pool: ``fork`` (default where available) or
#: ``threads``
POOL_ENV = "EHSERVO_LOCAL_POOL"


class ThreadClient:
    """A pool of ``workers`` threads with the methods of ``distributed.Client`` that a sweep
    uses.

    Parameters
    ----------
    workers : int or None
        Threads, >= 1 (default: the CPU count).
    """

    def __init__(self, workers=None):
        self.n_workers = int(workers or os.cpu_count() or 1)
        self._pool = self._make_pool()

    def _make_pool(self):
        return concurrent.futures.ThreadPoolExecutor(
            max_workers=self.n_workers, thread_name_prefix="ehservo-sweep")

    def submit(self, fn, *args, pure=False, **kwargs):  # noqa: ARG002 - Client's signature
        """Run ``fn(*args, **kwargs)`` in the pool; returns a ``concurrent.futures.Future``."""
        return self._pool.submit(fn, *args, **kwargs)

    def scheduler_info(self) -> dict:
        """``{"workers": {...}}`` with one entry per worker (as Dask's, for the batching)."""
        return {"workers": {f"worker-{i}": {} for i in range(self.n_workers)}}

    def close(self):
        """Cancel the runs not started and wait for the running ones (idempotent)."""
        self._pool.shutdown(wait=True, cancel_futures=True)

    def __repr__(self):
        return f"{type(self).__name__}(workers={self.n_workers})"


_warm = False


def _warm_kernels():
    """Load the closed loop's compiled kernel in this process (once) before it forks, so
    that no worker loads it again: a 10 ms run of the default law and differentiator."""
    global _warm
    if _warm:
        return
    from ..simulation import simulate
    from ..trajectories import Sine

    simulate(Sine(1e-3, 1.0), duration=0.01, metrics_from=0.0)
    _warm = True


class ForkClient(ThreadClient):
    """This process and ``workers - 1`` worker processes forked from it
    (:class:`ehservo.sweep._fork.ForkPool`), with the methods of ``distributed.Client``
    that a sweep uses. The workers are forked at the first ``submit``, after this process
    has loaded the compiled kernel, and the first task goes to a worker process; this
    process runs tasks in one thread of its own.

    A worker process that dies (killed, out of memory) fails the tasks it held (the one
    running and the one waiting in its pipe) with ``BrokenProcessPool``: the engine makes
    their runs error rows (not saved; a resume runs them again). The other workers go on.

    Parameters
    ----------
    workers : int or None
        Workers, this process included, >= 1 (default: the CPU count).
    """

    def _make_pool(self):
        from ._fork import ForkPool

        return ForkPool(self.n_workers)

    def submit(self, fn, *args, pure=False, **kwargs):  # noqa: ARG002 - Client's signature
        """Run ``fn(*args, **kwargs)`` in a worker (its arguments and result pickled when it
        goes through a worker process's pipe); returns a ``concurrent.futures.Future``."""
        _warm_kernels()
        return self._pool.submit(fn, *args, **kwargs)

    def close(self):
        """Cancel the runs not started, end the worker processes and wait for the run of
        this process (idempotent). A run still going in a worker process (a sweep
        interrupted) is abandoned: its future fails."""
        self._pool.close()


def fork_available() -> bool:
    """True where worker processes can be forked: the ``fork`` start method exists and is
    the platform's usual one (Linux and the other POSIX systems but macOS)."""
    return "fork" in multiprocessing.get_all_start_methods() and sys.platform != "darwin"


def local_client(workers=None):
    """The local pool for ``workers`` (default: the CPU count): a :class:`ForkClient` where
    :func:`fork_available` and more than one worker, else a :class:`ThreadClient`;
    ``EHSERVO_LOCAL_POOL=threads`` (or ``fork``) in the environment chooses.

    Raises
    ------
    ValueError
        For another value of ``EHSERVO_LOCAL_POOL``, naming it.
    """
    n = int(workers or os.cpu_count() or 1)
    choice = os.environ.get(POOL_ENV, "").strip().lower()
    if choice not in ("", "fork", "threads"):
        raise ValueError(f"{POOL_ENV}={os.environ[POOL_ENV]!r}: give 'fork' or 'threads'")
    if choice == "threads" or (choice == "" and (n == 1 or not fork_available())):
        return ThreadClient(n)
    if not fork_available():
        raise ValueError(f"{POOL_ENV}=fork: this platform ({sys.platform}) cannot fork the "
                         "workers; give 'threads'")
    return ForkClient(n)


def as_completed_for(client):
    """The ``as_completed`` that fits ``client``'s futures (local pool or Dask)."""
    if isinstance(client, ThreadClient):
        return concurrent.futures.as_completed
    from distributed import as_completed

    return as_completed


def start_rows(spec, client):
    """Submit every run of ``spec`` to ``client`` (a local pool, :func:`local_client`) at
    once; returns a callable that waits for them and returns :func:`run_rows`' rows.

    The pool's worker processes are forked here, by the thread that calls this: call it
    before starting other threads (``ehservo paper`` starts its band first).
    """
    from .cluster import LOCAL_MIN_BATCH, _batches
    from .spec import load_spec
    from .worker import run_batch

    spec = load_spec(spec)
    chunks = _batches(list(range(spec.n_runs)), spec.batch, client.n_workers,
                      min_batch=LOCAL_MIN_BATCH)
    # the parsed spec travels with each task (pickled to a worker process): no task parses
    # or validates it again
    futures = [client.submit(run_batch, spec, c) for c in chunks]

    def rows():
        return sorted((row for f in futures for row in f.result()), key=lambda r: r["run"])

    return rows


def run_rows(spec, workers=None) -> list:
    """Every run of ``spec`` in the local pool (:func:`local_client`); its rows (dicts)
    sorted by run, without pandas.

    Parameters
    ----------
    spec : str, pathlib.Path, dict, or SweepSpec
        As :func:`ehservo.sweep.run_sweep` takes it.
    workers : int or None
        Workers (default: the CPU count).

    Returns
    -------
    list of dict
        One row per run: the columns of :func:`ehservo.sweep.run_sweep`'s frame.
    """
    client = local_client(workers)
    try:
        return start_rows(spec, client)()
    finally:
        client.close()

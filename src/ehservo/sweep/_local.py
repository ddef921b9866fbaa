"""The local sweep engine: runs in a pool of threads of this process, no worker processes.

The closed loop's compiled kernel releases the GIL (``nogil=True``), so runs in threads use
the cores in parallel, with none of a Dask LocalCluster's start-up (spawning workers that
import numba and load the kernels before any run). It also works where spawning processes
does not: a script without an ``if __name__ == "__main__":`` guard, ``python -`` reading
stdin, a notebook.

:class:`ThreadClient` is the part of ``distributed.Client`` the sweep engine and the tuner
use (``submit``, ``scheduler_info``, ``close``), so they run the same task code
(:func:`ehservo.sweep.engine.run_batch`) whatever the engine: the rows are the same to the
last bit. :func:`run_rows` runs a whole spec and returns plain rows (no pandas), for the
paper's band in a core install.
"""

from __future__ import annotations

import concurrent.futures
import json
import os

__all__ = ["PROCESSES", "ThreadClient", "as_completed_for", "run_rows"]

#: ``scheduler=`` value of a new Dask LocalCluster of worker processes (None: threads)
PROCESSES = "processes"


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
        self._pool = concurrent.futures.ThreadPoolExecutor(
            max_workers=self.n_workers, thread_name_prefix="ehservo-sweep")

    def submit(self, fn, *args, pure=False, **kwargs):  # noqa: ARG002 - Client's signature
        """Run ``fn(*args, **kwargs)`` in a thread; returns a ``concurrent.futures.Future``."""
        return self._pool.submit(fn, *args, **kwargs)

    def scheduler_info(self) -> dict:
        """``{"workers": {...}}`` with one entry per thread (as Dask's, for the batching)."""
        return {"workers": {f"thread-{i}": {} for i in range(self.n_workers)}}

    def close(self):
        """Cancel the runs not started and wait for the running ones (idempotent)."""
        self._pool.shutdown(wait=True, cancel_futures=True)

    def __repr__(self):
        return f"ThreadClient(workers={self.n_workers})"


def as_completed_for(client):
    """The ``as_completed`` that fits ``client``'s futures (threads or Dask)."""
    if isinstance(client, ThreadClient):
        return concurrent.futures.as_completed
    from distributed import as_completed

    return as_completed


def run_rows(spec, workers=None) -> list:
    """Every run of ``spec`` in threads; its rows (dicts) sorted by run, without pandas.

    Parameters
    ----------
    spec : str, pathlib.Path, dict, or SweepSpec
        As :func:`ehservo.sweep.run_sweep` takes it.
    workers : int or None
        Threads (default: the CPU count).

    Returns
    -------
    list of dict
        One row per run: the columns of :func:`ehservo.sweep.run_sweep`'s frame.
    """
    from .engine import _batches, run_batch
    from .spec import load_spec

    spec = load_spec(spec)
    client = ThreadClient(workers)
    try:
        doc = json.loads(spec.canonical())
        chunks = _batches(list(range(spec.n_runs)), spec.batch, client.n_workers)
        futures = [client.submit(run_batch, doc, c) for c in chunks]
        rows = [row for f in futures for row in f.result()]
    finally:
        client.close()
    return sorted(rows, key=lambda r: r["run"])

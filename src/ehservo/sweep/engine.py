"""The sweep engine: :func:`run_sweep`, a spec's runs batched into tasks, one Parquet file per
finished batch.

``run_sweep(spec, out=DIR)`` runs in a local pool (:mod:`ehservo.sweep._local`),
or starts a :class:`distributed.LocalCluster` of worker processes (``scheduler="processes"``)
or connects to ``scheduler="tcp://host:port"``; it submits the runs that ``DIR/runs/`` does not
hold yet in batches, and writes each finished batch as ``DIR/runs/part-FIRST-LAST.parquet``.
Everything that can be refused (spec, workers, batch, the scheduler's type and address) is
checked before anything is deleted.

The parts, one module each: the value forms (:mod:`~ehservo.sweep.forms`), the spec and
its rules (:mod:`~ehservo.sweep.spec`, :mod:`~ehservo.sweep.validate`), the arguments
(:mod:`~ehservo.sweep.arguments`), the columns and their units
(:mod:`~ehservo.sweep.schema`), storage and resume (:mod:`~ehservo.sweep.storage`), the
worker (:mod:`~ehservo.sweep.worker`) and the cluster (:mod:`~ehservo.sweep.cluster`). Their
names are importable from here as before.
"""

from __future__ import annotations

from ._local import PROCESSES as _PROCESSES
from .arguments import NO_WORKER_TIMEOUT_S, check_run_args, check_scheduler  # noqa: F401
from .arguments import check_timeout as _check_timeout  # noqa: F401
from .cluster import (  # noqa: F401
    _POLL_S,
    MAX_BATCH,
    MIN_BATCH,
    NoWorkerError,
    _batches,
    _compute,
    _is_all_exit,
    _local_cluster_settings,
    _no_worker,
    _quiet_gather_leftovers,
    connect,
)
from .schema import _frame, _kind, column_units, part_schema  # noqa: F401
from .spec import SpecError, SweepSpec, load_spec  # noqa: F401
from .storage import (  # noqa: F401
    _MAX_SPEC_JSON,
    RUN_LAYOUT,
    SweepExistsError,
    SweepPartError,
    _check_part,
    _folder_lock,
    _part_spec,
    _prepare_dir,
    _read_regular,
    _read_spec_json,
    _remove_inside,
    _same_spec,
    _write_part,
    _write_text,
    check_out_dir,
    load_results,
    read_units,
)
from .worker import (  # noqa: F401
    BOOL_METRICS,
    ROW_STATUS,
    _lost_rows,
    _metric_names,
    run_batch,
    run_one,
    serial_rate,
)

__all__ = ["NoWorkerError", "SweepExistsError", "SweepPartError", "ROW_STATUS", "check_out_dir",
           "load_results", "run_batch", "run_sweep"]


def run_sweep(spec, out=None, scheduler=None, workers=None, *, force=False, batch=None,
              progress=None, no_worker_timeout=None):
    """Run a Monte Carlo sweep through Dask and return one row per run.

    Parameters
    ----------
    spec : str, pathlib.Path, dict, or SweepSpec
        A path to a TOML spec, a dict of the same structure, or a validated spec
        (:mod:`ehservo.sweep.spec`). Checked before any run.
    out : str, pathlib.Path or None
        Results folder: ``out/runs/part-FIRST-LAST.parquet`` (one file per finished batch)
        and ``out/spec.json``. Runs already in ``out/runs`` are not computed again
        (resume). None: nothing is written.
    scheduler : str, distributed.Client or None
        ``"tcp://host:port"`` of a running Dask scheduler, a connected client (left open),
        ``"processes"``: a new Dask LocalCluster of ``workers`` processes, or None (the
        default): the local pool of ``workers``, this process and processes forked from it,
        or threads (:mod:`ehservo.sweep._local`; no start-up; works without a main guard and from
        stdin). The rows are the same whatever the engine.
    workers : int or None
        Local workers, or worker processes of the LocalCluster, >= 1 (default: the CPU count);
        ignored with a running scheduler.
    force : bool
        Delete the results of a different spec found in ``out`` and start again (without
        it, :class:`SweepExistsError`).
    batch : int or None
        Runs per Dask task, >= 1 (default: ``[sweep] batch`` of the spec, else automatic:
        large tasks first, small ones last).
    progress : callable or None
        ``progress(done, total)`` [runs], called once at the start (``done``: the runs
        already in ``out``) and after each finished batch.
    no_worker_timeout : float or None
        Seconds [s] a Dask cluster may have no worker at all (all died, none restarted)
        before the sweep gives up with :class:`NoWorkerError`, > 0 (default
        :data:`NO_WORKER_TIMEOUT_S`, 60 s). Threads of this process cannot lose a worker.

    Returns
    -------
    pandas.DataFrame
        Sorted by ``run``: ``run, combo, draw, seed``, the axis and drawn values
        (``controller``, ``plant.beta``, ...), every metric of :func:`ehservo.simulate`
        (SI units), ``status`` (``"ok"``, ``"diverged"``, ``"error"``) and ``error`` (the
        exception's text; empty when the run finished). ``attrs["units"]``: column -> SI
        unit, as in the part files' schema (:func:`ehservo.sweep.schema.column_units`).

    Raises
    ------
    SpecError
        For a bad spec (the key named) or ``workers``, before any run; or a scheduler that
        cannot be reached.
    NoWorkerError
        (a SpecError) When the cluster had no worker for ``no_worker_timeout``: the runs
        finished before are saved in ``out``; the same call resumes.
    SweepExistsError
        When ``out`` holds the results of a different spec and ``force`` is false.
    OutputPathError
        When ``out`` exists and is not a folder, or is a dangling symlink.
    """
    spec = load_spec(spec)
    batch, timeout = check_run_args(spec, workers=workers, batch=batch,
                                    no_worker_timeout=no_worker_timeout, scheduler=scheduler)
    if out is not None:
        out = check_out_dir(out)
    # a scheduler given by address is reached before anything in out is made, deleted or
    # written ("processes" starts its own LocalCluster when the runs start)
    client = (connect(scheduler, workers)[0]
              if isinstance(scheduler, str) and scheduler != _PROCESSES else None)
    try:
        if out is None:
            return _run(spec, None, client or scheduler, workers, batch, progress, force,
                        timeout)
        with _folder_lock(out):
            return _run(spec, out, client or scheduler, workers, batch, progress, force,
                        timeout)
    finally:
        if client is not None:
            client.close()


def _run(spec, out, scheduler, workers, batch, progress, force, timeout):
    done_df = None
    runs_dir = None
    if out is not None:
        runs_dir = _prepare_dir(spec, out, force)
        done_df = load_results(out, spec)
        have = set(done_df["run"].tolist()) if len(done_df) else set()
        todo = [i for i in range(spec.n_runs) if i not in have]
    else:
        todo = list(range(spec.n_runs))
    frames = [done_df] if done_df is not None and len(done_df) else []
    done = spec.n_runs - len(todo)
    if progress:
        progress(done, spec.n_runs)
    if todo:
        frames += _compute(spec, todo, runs_dir, scheduler, workers, batch, progress, done,
                           timeout)
    import pandas as pd

    df = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
    df = df.sort_values("run").reset_index(drop=True)
    df.attrs["units"] = column_units(spec)  # as the part files' schema (figures' labels)
    return df

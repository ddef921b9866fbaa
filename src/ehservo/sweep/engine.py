"""The sweep engine: runs batched into tasks, one Parquet file per finished batch.

``run_sweep(spec, out=DIR)`` runs in threads of this process (:mod:`ehservo.sweep._local`),
or starts a :class:`distributed.LocalCluster` of worker processes (``scheduler="processes"``)
or connects to ``scheduler="tcp://host:port"``; it submits the runs that ``DIR/runs/`` does not
hold yet in batches, and writes each finished batch as ``DIR/runs/part-FIRST-LAST.parquet``
(temp file, then rename: an interrupted sweep leaves only complete files). The spec and the
package version are in every file's metadata and in ``DIR/spec.json``; a different spec on
the same DIR is refused unless ``force=True`` (which deletes the old results).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import time
import traceback
from pathlib import Path

from ..io.atomic import OutputPathError, atomic_file, write_text_atomic
from .spec import SpecError, SweepSpec, _check_batch, load_spec

__all__ = ["SweepExistsError", "ROW_STATUS", "check_out_dir", "load_results", "run_batch",
           "run_sweep"]

ROW_STATUS = ("ok", "diverged", "error")
_META_SPEC = b"ehservo.spec"
_META_VERSION = b"ehservo.version"


class SweepExistsError(SpecError):
    """DIR holds results of a different spec (use force=True / --force to replace them)."""


def _metric_names():
    from ..simulation import METRIC_NAMES

    return METRIC_NAMES


def run_one(spec: SweepSpec, index: int) -> dict:
    """Simulate run ``index`` of ``spec``; returns its row (never raises for a bad run).

    Parameters
    ----------
    spec : SweepSpec
        The validated spec.
    index : int
        Global run index, ``0 <= index < spec.n_runs``.

    Returns
    -------
    dict
        The run's row: indices, seed, settings, metrics [SI], ``status`` and ``error``.
    """
    from ..simulation import simulate

    r = spec.run(index)
    row = {"run": r.run, "combo": r.combo, "draw": r.draw, "seed": r.seed}
    row.update(r.settings)
    metrics = {m: math.nan for m in _metric_names()}
    metrics["diverged"] = False
    status, err = "ok", ""
    try:
        res = simulate(**spec.simulate_kwargs(r))
        for k, v in res.metrics.items():
            metrics[k] = math.nan if v is None else v
        if res.metrics["diverged"] or res.metrics.get("estimator_fault"):
            status = "diverged"  # an estimator fault counts as one (ehservo run: exit 3)
    except Exception as exc:  # a run that raises is a row, not a crash of the sweep
        status = "error"
        err = f"{type(exc).__name__}: {exc}"
        if not str(exc):
            err += " " + traceback.format_exc(limit=2)
    row.update(metrics)
    row["diverged"] = bool(metrics["diverged"])
    row["status"] = status
    row["error"] = err
    return row


def run_batch(doc: dict, indices: list) -> list:
    """Dask task: the rows of runs ``indices`` of the spec ``doc``.

    Parameters
    ----------
    doc : dict
        The spec as a plain dict (``json.loads(spec.canonical())``), what travels to the
        workers.
    indices : list of int
        Global run indices to simulate, each in ``0 .. n_runs - 1``.

    Returns
    -------
    list of dict
        One row per index, in the order given (the columns of :func:`run_sweep`'s frame).
    """
    spec = SweepSpec(doc)
    return [run_one(spec, int(i)) for i in indices]


def _frame(rows, spec: SweepSpec):
    """The rows of one batch as a DataFrame (metrics float64 [SI], ``error`` str).

    Built column by column with the dtypes set at construction: the client process runs
    this once per finished batch while the workers compute, so its cost (0.5 ms for 50
    rows, against 2 ms for frame-then-astype) is taken from the cores the workers use.
    """
    import numpy as np
    import pandas as pd

    floats = set(_metric_names()) - {"diverged"}
    # the union of the rows' keys, in order: a law's options are columns of its rows only
    # (a linear row has no controller.c1); missing values are None, NaN in float columns
    keys = dict.fromkeys(k for r in rows for k in r)
    cols = {}
    for k in keys:
        vals = [r.get(k) for r in rows]
        if k in floats:
            cols[k] = np.array(vals, dtype=np.float64)
        elif k == "error":
            cols[k] = [str(v) for v in vals]
        else:
            cols[k] = vals
    df = pd.DataFrame(cols)
    if not df["run"].is_monotonic_increasing:
        df = df.sort_values("run").reset_index(drop=True)
    return df


def _write_part(df, spec: SweepSpec, folder: Path) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq

    from .. import __version__

    table = pa.Table.from_pandas(df, preserve_index=False)
    meta = dict(table.schema.metadata or {})
    meta[_META_SPEC] = spec.canonical().encode()
    meta[_META_VERSION] = __version__.encode()
    table = table.replace_schema_metadata(meta)
    name = f"part-{int(df['run'].min()):07d}-{int(df['run'].max()):07d}.parquet"
    path = folder / name
    with atomic_file(path, force=True, what="sweep batch") as tmp:
        pq.write_table(table, tmp)
    return path


def _write_text(path: Path, text: str):
    write_text_atomic(path, text, force=True, what="sweep spec")


def load_results(out) -> object:
    """All finished runs of a sweep folder as one DataFrame.

    Parameters
    ----------
    out : str or pathlib.Path
        The sweep's results folder (the ``out`` of :func:`run_sweep`, ``--out`` of
        ``ehservo sweep``); its ``runs/part-*.parquet`` files are read.

    Returns
    -------
    pandas.DataFrame
        The rows of every complete part file, sorted by ``run`` (columns as
        :func:`run_sweep` returns); empty when there is none.
    """
    import pandas as pd
    import pyarrow.parquet as pq

    files = sorted(Path(out, "runs").glob("part-*.parquet"))
    if not files:
        return pd.DataFrame()
    frames = [pq.read_table(f).to_pandas() for f in files]
    df = pd.concat(frames, ignore_index=True)
    return df.sort_values("run").drop_duplicates("run").reset_index(drop=True)


#: numbering of runs in a results folder (spec.json "layout"): 2 since a [controller.NAME]
#: grid varies only NAME's combinations (SweepSpec._expand); 1 (absent) before
RUN_LAYOUT = 2


def _same_spec(stored, spec: SweepSpec) -> bool:
    """Whether ``stored`` (the spec saved in spec.json, a dict) is ``spec``, both read with
    today's defaults (a spec saved before a default was written in still matches)."""
    if not isinstance(stored, dict):
        return False
    try:
        return SweepSpec(stored).canonical() == spec.canonical()
    except SpecError:
        return False


def check_out_dir(out) -> Path:
    """Check that ``out`` can be a results folder (of a sweep or a tuning) and return it.

    A sweep writes into the folder (it is not replaced), so the current folder is allowed,
    unlike :func:`ehservo.io.atomic.check_output_dir`.

    Parameters
    ----------
    out : str or Path
        The folder; missing is fine (it is created).

    Returns
    -------
    Path
        ``out`` as a Path.

    Raises
    ------
    OutputPathError
        ``out`` exists and is not a folder (a file, a FIFO, ...), or is a dangling symlink.
    """
    out = Path(out)
    if out.is_symlink() and not out.exists():
        raise OutputPathError(f"{out}: dangling symlink; not following it")
    if out.exists() and not out.is_dir():
        raise OutputPathError(f"{out}: exists and is not a folder")
    return out


def _prepare_dir(spec: SweepSpec, out: Path, force: bool):
    runs_dir = out / "runs"
    spec_file = out / "spec.json"
    check_out_dir(out)
    if spec_file.exists():
        try:
            stored = json.loads(spec_file.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            stored, why = {}, f"unreadable ({exc})"
        else:
            why = "a different spec"
        if not _same_spec(stored.get("spec") if isinstance(stored, dict) else None, spec):
            if not force:
                raise SweepExistsError(
                    f"{out} holds the results of {why} ({spec_file}); use another "
                    "folder, or --force (force=True) to delete them and start again")
            shutil.rmtree(runs_dir, ignore_errors=True)
        elif stored.get("layout", 1) != RUN_LAYOUT and spec.pruned:
            if not force:
                raise SweepExistsError(
                    f"{out} was written by an older ehservo, which numbered the runs of a "
                    "[controller.NAME] or [differentiator.NAME] grid differently (it repeated "
                    "the other names' runs once per grid value); use --force (force=True) to "
                    "delete them and start again")
            shutil.rmtree(runs_dir, ignore_errors=True)
    elif runs_dir.exists() and any(runs_dir.glob("part-*.parquet")):
        if not force:
            raise SweepExistsError(f"{out}/runs holds results without a spec.json; use "
                                   "--force (force=True) to delete them")
        shutil.rmtree(runs_dir, ignore_errors=True)
    runs_dir.mkdir(parents=True, exist_ok=True)
    from .. import __version__

    _write_text(spec_file, json.dumps({"spec": json.loads(spec.canonical()),
                                       "layout": RUN_LAYOUT, "ehservo_version": __version__},
                                      indent=2) + "\n")
    for stale in runs_dir.glob(".part-*.tmp*"):  # left by a killed (not interrupted) run
        stale.unlink()
    return runs_dir


#: most runs per task of the automatic batching (~0.25 s of work at 5 ms per run)
MAX_BATCH = 50
#: fewest runs per task of the automatic batching, but for the last one (amortises the
#: ~2 ms of scheduler and client work per task)
MIN_BATCH = 4


def _batches(indices, batch, n_workers):
    """Split ``indices`` (run indices, list) into the runs of each Dask task, in order.

    ``batch`` fixes the task size. ``None`` is guided self-scheduling: each task takes
    1/(4 n_workers) of the runs still unassigned, between :data:`MIN_BATCH` and
    :data:`MAX_BATCH`. Dask starts tasks in submission order, so the large tasks come first
    (few, to amortise the per-task overhead) and the small ones last, which keeps the workers
    finishing together instead of one idling through the other's last large batch.
    """
    if batch is not None:
        return [indices[i:i + batch] for i in range(0, len(indices), batch)]
    parts = []
    i = 0
    share = 4 * max(n_workers, 1)
    while i < len(indices):
        size = min(MAX_BATCH, max(MIN_BATCH, math.ceil((len(indices) - i) / share)))
        parts.append(indices[i:i + size])
        i += size
    return parts


def run_sweep(spec, out=None, scheduler=None, workers=None, *, force=False, batch=None,
              progress=None):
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
        default): ``workers`` threads of this process (no start-up; works without a main
        guard and from stdin). The rows are the same whatever the engine.
    workers : int or None
        Threads, or worker processes of the LocalCluster, >= 1 (default: the CPU count);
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

    Returns
    -------
    pandas.DataFrame
        Sorted by ``run``: ``run, combo, draw, seed``, the axis and drawn values
        (``controller``, ``plant.beta``, ...), every metric of :func:`ehservo.simulate`
        (SI units), ``status`` (``"ok"``, ``"diverged"``, ``"error"``) and ``error`` (the
        exception's text; empty when the run finished).

    Raises
    ------
    SpecError
        For a bad spec (the key named) or ``workers``, before any run; or a scheduler that
        cannot be reached.
    SweepExistsError
        When ``out`` holds the results of a different spec and ``force`` is false.
    OutputPathError
        When ``out`` exists and is not a folder, or is a dangling symlink.
    """
    spec = load_spec(spec)
    if workers is not None and not (isinstance(workers, int) and workers >= 1):
        raise SpecError(f"workers must be an integer >= 1, got {workers!r}")
    batch = _check_batch(batch, "batch")
    batch = batch if batch is not None else spec.batch
    out = Path(out) if out is not None else None
    all_idx = list(range(spec.n_runs))
    done_df = None
    runs_dir = None
    if out is not None:
        runs_dir = _prepare_dir(spec, out, force)
        done_df = load_results(out)
        have = set(done_df["run"].tolist()) if len(done_df) else set()
        todo = [i for i in all_idx if i not in have]
    else:
        todo = all_idx
    frames = [done_df] if done_df is not None and len(done_df) else []
    done = spec.n_runs - len(todo)
    if progress:
        progress(done, spec.n_runs)
    if todo:
        frames += _compute(spec, todo, runs_dir, scheduler, workers, batch, progress, done)
    import pandas as pd

    df = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
    return df.sort_values("run").reset_index(drop=True)


_TRIM = "MALLOC_TRIM_THRESHOLD_"
_DASK_TRIM = "65536"  # the value of Dask's distributed.yaml (nanny pre-spawn-environ)


@contextlib.contextmanager
def _local_cluster_settings():
    """Dask settings while a sweep starts its own LocalCluster (a cluster given by address
    or as a Client keeps its own).

    * No statistical profiler in the workers: it samples the task thread's stack every
      10 ms for the dashboard, and this cluster has no dashboard.
    * Workers without Dask's ``MALLOC_TRIM_THRESHOLD_=65536`` (its nanny sets it so that
      long-lived workers hand memory back to the OS; it also fixes glibc's mmap threshold,
      so each run's arrays are mapped and page-faulted afresh). Measured in alternation,
      3 clusters each, 1000 runs: 5.07 against 5.25 s of worker CPU, 2.75 against 2.85 s
      of wall time. A sweep's worker holds a few MB. Dask's nanny writes the variable into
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
        with dask.config.set({"distributed.worker.profile.enabled": False,
                              "distributed.nanny.pre-spawn-environ": env}):
            yield
    finally:
        if drop:
            os.environ[_TRIM] = inherited


def connect(scheduler=None, workers=None):
    """A Dask client for a sweep, and the cluster it started (if any).

    Parameters
    ----------
    scheduler : str, distributed.Client or None
        ``"tcp://host:port"`` of a running scheduler (10 s connection timeout), a client
        (returned as is), ``"processes"``: start a LocalCluster of worker processes, or
        None: threads of this process (:class:`ehservo.sweep._local.ThreadClient`).
    workers : int or None
        Threads, or worker processes of the new LocalCluster (one thread each, no
        dashboard); default the CPU count.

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
    from ._local import PROCESSES, ThreadClient

    if scheduler is None:  # threads of this process
        client = ThreadClient(workers)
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
            return Client(scheduler, timeout="10s"), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise SpecError(f"scheduler {scheduler!r}: cannot connect ({exc})") from None
    return scheduler, None


def _compute(spec, todo, runs_dir, scheduler, workers, batch, progress, done):
    from ._local import as_completed_for

    client, cluster = connect(scheduler, workers)
    as_completed = as_completed_for(client)
    own_client = not (scheduler is not None and not isinstance(scheduler, str))
    frames = []
    try:
        n_workers = max(len(client.scheduler_info().get("workers", {})), 1)
        doc = json.loads(spec.canonical())
        chunks = _batches(todo, batch, n_workers)
        futures = [client.submit(run_batch, doc, c, pure=False) for c in chunks]
        for fut in as_completed(futures):
            rows = fut.result()
            df = _frame(rows, spec)
            if runs_dir is not None:
                _write_part(df, spec, runs_dir)
            frames.append(df)
            done += len(rows)
            if progress:
                progress(done, spec.n_runs)
    finally:
        if own_client:
            client.close()
        if cluster is not None:
            cluster.close()
    return frames


def serial_rate(spec, n: int | None = None) -> float:
    """Runs per second of ``spec``'s first ``n`` runs in this process (no Dask).

    Parameters
    ----------
    spec : str, pathlib.Path, dict, or SweepSpec
        The spec, as :func:`run_sweep` takes it.
    n : int or None
        Runs to time (default: all of them).

    Returns
    -------
    float
        Runs per second [1/s] of wall-clock time.
    """
    spec = load_spec(spec)
    idx = range(spec.n_runs if n is None else min(n, spec.n_runs))
    t0 = time.perf_counter()
    for i in idx:
        run_one(spec, i)
    return len(idx) / (time.perf_counter() - t0)


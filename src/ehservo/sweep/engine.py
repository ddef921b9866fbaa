"""The sweep engine: runs batched into tasks, one Parquet file per finished batch.

``run_sweep(spec, out=DIR)`` runs in a local pool (:mod:`ehservo.sweep._local`),
or starts a :class:`distributed.LocalCluster` of worker processes (``scheduler="processes"``)
or connects to ``scheduler="tcp://host:port"``; it submits the runs that ``DIR/runs/`` does not
hold yet in batches, and writes each finished batch as ``DIR/runs/part-FIRST-LAST.parquet``
(temp file, then rename: an interrupted sweep leaves only complete files). The spec and the
package version are in every file's metadata and in ``DIR/spec.json``; a different spec on
the same DIR is refused unless ``force=True`` (which deletes the old results).

Integrity: one sweep at a time writes into DIR (an exclusive ``fcntl`` lock on
``DIR/.lock``, held for the whole sweep); every part file read is checked against the spec
stored with it, and a part of another spec (or an unreadable one) is refused, or deleted
with ``force``; deletion removes only what is inside DIR (a ``runs`` symlink is removed, not
followed) and checks that it is gone. Everything that can be refused (spec, workers, batch,
the scheduler's type and address) is checked before anything is deleted.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import logging
import math
import os
import shutil
import stat
import time
import traceback
from pathlib import Path

from ..io.atomic import OutputPathError, atomic_file, write_text_atomic
from ._local import PROCESSES as _PROCESSES
from .spec import SpecError, SweepSpec, _check_batch, load_spec

__all__ = ["NoWorkerError", "SweepExistsError", "SweepPartError", "ROW_STATUS", "check_out_dir",
           "load_results", "run_batch", "run_sweep"]

ROW_STATUS = ("ok", "diverged", "error")
#: the metrics that are flags: bool columns (False in an error row), every other one float64
BOOL_METRICS = ("diverged", "estimator_fault")
_META_SPEC = b"ehservo.spec"
_META_VERSION = b"ehservo.version"


class SweepExistsError(SpecError):
    """DIR holds results of a different spec (use force=True / --force to replace them), or
    another sweep is writing into it."""


class SweepPartError(SweepExistsError):
    """A part file of DIR/runs is unreadable or was written by another spec (named)."""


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
    metrics.update(dict.fromkeys(BOOL_METRICS, False))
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
    row.update({m: bool(metrics[m]) for m in BOOL_METRICS})
    row["status"] = status
    row["error"] = err
    return row


def run_batch(doc, indices: list) -> list:
    """Dask task: the rows of runs ``indices`` of the spec ``doc``.

    Parameters
    ----------
    doc : SweepSpec or dict
        The validated spec (what :func:`run_sweep` sends, pickled with each task: it is not
        parsed or validated again), or the spec as a plain dict
        (``json.loads(spec.canonical())``), validated here.
    indices : list of int
        Global run indices to simulate, each in ``0 .. n_runs - 1``.

    Returns
    -------
    list of dict
        One row per index, in the order given (the columns of :func:`run_sweep`'s frame).
    """
    spec = doc if isinstance(doc, SweepSpec) else SweepSpec(doc)
    return [run_one(spec, int(i)) for i in indices]


def _frame(rows, spec: SweepSpec):
    """The rows of one batch as a DataFrame (metrics float64 [SI], ``error`` str).

    Built column by column with the dtypes set at construction: the client process runs
    this once per finished batch while the workers compute, so its cost (0.5 ms for 50
    rows, against 2 ms for frame-then-astype) is taken from the cores the workers use.
    """
    import numpy as np
    import pandas as pd

    floats = set(_metric_names()) - set(BOOL_METRICS)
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


def _kind(values):
    """Arrow type of a settings column from the values the spec can give it."""
    import pyarrow as pa

    vals = [v for v in values if v is not None]
    if not vals:
        return pa.null()
    if all(isinstance(v, bool) for v in vals):
        return pa.bool_()
    if all(isinstance(v, int) and not isinstance(v, bool) for v in vals):
        return pa.int64()
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
        return pa.float64()
    return pa.string()


def part_schema(spec: SweepSpec):
    """The Arrow schema of every part file of ``spec`` (the same columns and types in each,
    whichever combinations a part holds), without the metadata."""
    import pyarrow as pa

    from .spec import _AXIS_KEYS

    def cands(v):
        if not isinstance(v, dict):
            return [v]
        form, arg = next(iter(v.items()))
        return [0.5] if form in ("uniform", "relative", "normal") else list(arg)

    cols = [(k, pa.int64()) for k in ("run", "combo", "draw", "seed")]
    for k in _AXIS_KEYS:
        cols.append((k, _kind([c[k] for c in spec.combos])))
    for t in ("trajectory", "plant", "model", "sensors"):
        for k, v in sorted(spec.tables[t].items()):
            cols.append((f"{t}.{k}", _kind(cands(v))))
    for t in ("controller", "differentiator"):
        names = {c[t] for c in spec.combos}
        found = {}
        for name in sorted(names):
            for k, v in spec._options_for(t, name).items():
                found.setdefault(k, []).extend(cands(v))
        for k in sorted(found):  # None in the rows of a name without the key
            cols.append((f"{t}.{k}", _kind(found[k])))
    for m in _metric_names():
        cols.append((m, pa.bool_() if m in BOOL_METRICS else pa.float64()))
    cols += [("status", pa.string()), ("error", pa.string())]
    return pa.schema(cols)


def _write_part(df, spec: SweepSpec, folder: Path) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq

    from .. import __version__

    schema = getattr(spec, "_part_schema", None)
    if schema is None:
        schema = spec._part_schema = part_schema(spec)
    for name in schema.names:
        if name not in df.columns:
            df[name] = None
    table = pa.Table.from_pandas(df[schema.names], schema=schema, preserve_index=False)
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


def load_results(out, spec=None) -> object:
    """All finished runs of a sweep folder as one DataFrame.

    Parameters
    ----------
    out : str or pathlib.Path
        The sweep's results folder (the ``out`` of :func:`run_sweep`, ``--out`` of
        ``ehservo sweep``); its ``runs/part-*.parquet`` files are read.
    spec : SweepSpec or None
        The spec every part file must hold in its metadata (default: the one of
        ``out/spec.json``).

    Returns
    -------
    pandas.DataFrame
        The rows of every complete part file, sorted by ``run`` (columns as
        :func:`run_sweep` returns); empty when there is none.

    Raises
    ------
    SweepPartError
        Naming a part file that is unreadable or holds another spec than ``spec`` (or
        ``out/spec.json``), or when ``out/spec.json`` is missing or unreadable.
    """
    import pandas as pd
    import pyarrow.parquet as pq

    out = Path(out)
    files = sorted(Path(out, "runs").glob("part-*.parquet"))
    if not files:
        return pd.DataFrame()
    stored = _read_spec_json(out)[0] if spec is None else json.loads(spec.canonical())
    frames = []
    for f in files:
        _check_part(f, stored)
        try:
            frames.append(pq.read_table(f).to_pandas())
        except (OSError, ValueError) as exc:  # pyarrow's ArrowInvalid is a ValueError
            raise SweepPartError(f"{f}: unreadable part file ({exc})") from None
    df = pd.concat(frames, ignore_index=True)
    return df.sort_values("run").drop_duplicates("run").reset_index(drop=True)


#: numbering of runs in a results folder (spec.json "layout"): 2 since a [controller.NAME]
#: grid varies only NAME's combinations (SweepSpec._expand), 3 since repeated axis values
#: are merged (SweepSpec._merge_repeats); 1 (absent) before
RUN_LAYOUT = 3
#: largest spec.json read [bytes]
_MAX_SPEC_JSON = 16 * 1024 * 1024


def _read_regular(path: Path, limit: int) -> bytes:
    """The bytes of the regular file ``path`` (not a FIFO, device or symlink: OSError
    without blocking), at most ``limit`` (else OSError)."""
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOFOLLOW)
    with os.fdopen(fd, "rb") as fh:
        if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):
            raise OSError(errno.EINVAL, "not a regular file")
        data = fh.read(limit + 1)
    if len(data) > limit:
        raise OSError(errno.EFBIG, f"larger than {limit} bytes")
    return data


def _read_spec_json(out: Path):
    """(stored spec dict, layout) of ``out/spec.json``; SweepPartError when it is missing,
    not a regular file or not the JSON a sweep writes."""
    f = out / "spec.json"
    try:
        doc = json.loads(_read_regular(f, _MAX_SPEC_JSON))
    except FileNotFoundError:
        raise SweepPartError(f"{f}: missing; the part files cannot be checked") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise SweepPartError(f"{f}: unreadable ({exc})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("spec"), dict):
        raise SweepPartError(f"{f}: not a sweep's spec.json (no 'spec' table)")
    return doc["spec"], doc.get("layout", 1)


def _part_spec(f: Path):
    """The canonical spec stored in part file ``f``'s metadata (a dict); SweepPartError for
    a part that is not a readable Parquet file of a sweep."""
    import pyarrow.parquet as pq

    try:
        if not stat.S_ISREG(os.lstat(f).st_mode):
            raise OSError(errno.EINVAL, "not a regular file")
        meta = pq.read_schema(f).metadata or {}
        return json.loads(meta[_META_SPEC])
    except KeyError:
        raise SweepPartError(f"{f}: a Parquet file without the sweep's spec in its metadata; "
                             "not a part of this sweep") from None
    except (OSError, ValueError) as exc:  # ArrowInvalid is a ValueError
        raise SweepPartError(f"{f}: unreadable part file ({exc})") from None


def _check_part(f: Path, stored: dict):
    """SweepPartError unless part ``f`` holds the spec ``stored`` (both read with today's
    defaults)."""
    held = _part_spec(f)
    if held == stored:
        return
    try:
        same = SweepSpec(held).canonical() == SweepSpec(stored).canonical()
    except SpecError:
        same = False
    if not same:
        raise SweepPartError(f"{f}: written by another spec than the folder's spec.json (two "
                             "sweeps wrote into one folder?); move it away, or use --force "
                             "(force=True) to delete the part files and start again")


def _remove_inside(out: Path, path: Path):
    """Delete ``path`` (a file, folder or symlink inside ``out``) without following a
    symlink, and check that it is gone (OutputPathError naming it otherwise)."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return
    if Path(os.path.abspath(path)).parent != Path(os.path.abspath(out)) and \
            Path(os.path.abspath(path)).parent.parent != Path(os.path.abspath(out)):
        raise OutputPathError(f"{path}: outside {out}; not deleted")
    try:
        if stat.S_ISDIR(st.st_mode):  # a real folder (lstat): rmtree does not follow links
            shutil.rmtree(path)
        else:  # a file, FIFO or symlink: the entry itself, never its target
            os.unlink(path)
    except OSError as exc:
        raise OutputPathError(f"{path}: cannot delete it ({exc.strerror or exc}); nothing "
                              "was run") from None
    if os.path.lexists(path):
        raise OutputPathError(f"{path}: still there after deleting it; nothing was run")


@contextlib.contextmanager
def _folder_lock(out: Path):
    """Hold an exclusive lock on ``out/.lock`` (SweepExistsError when another sweep or tuning
    holds it); released when the process ends, whatever the way."""
    out.mkdir(parents=True, exist_ok=True)
    lock = out / ".lock"
    try:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK, 0o644)
    except OSError as exc:
        raise OutputPathError(f"{lock}: cannot open the folder's lock ({exc.strerror or exc})"
                              ) from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise OutputPathError(f"{lock}: not a regular file")
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise SweepExistsError(f"{out}: another ehservo sweep is writing into this folder "
                                   "(it holds .lock); wait for it or use another folder"
                                   ) from None
        yield
    finally:
        os.close(fd)


def _same_spec(stored, spec: SweepSpec) -> bool:
    """Whether ``stored`` (the spec saved in spec.json, a dict) is ``spec``, both read with
    today's defaults (a spec saved before a default was written in still matches)."""
    if not isinstance(stored, dict):
        return False
    sw = stored.get("sweep")
    if isinstance(sw, dict) and "metrics_from" not in sw and spec.metrics_from != 1.0:
        return False  # written when the window always started at 1 s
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
    """Check ``out`` against ``spec`` (the caller holds the folder's lock), delete what
    ``force`` allows, write spec.json; returns ``out/runs``. Raises before deleting anything
    when the folder cannot be used."""
    runs_dir = out / "runs"
    spec_file = out / "spec.json"
    check_out_dir(out)
    wipe, why = False, ""
    if os.path.lexists(spec_file):
        try:
            stored, layout = _read_spec_json(out)
        except SweepPartError as exc:
            wipe, why = True, f"an unreadable spec.json ({exc})"
        else:
            if not _same_spec(stored, spec):
                wipe, why = True, "a different spec"
            elif layout < (3 if spec.merged else 2 if spec.pruned else 1):
                wipe, why = True, ("an older ehservo, which numbered the runs of this spec "
                                   "differently")
    elif os.path.lexists(runs_dir) and (runs_dir.is_symlink() or any(
            runs_dir.glob("part-*.parquet"))):
        wipe, why = True, "results without a spec.json"
    if not wipe and runs_dir.is_symlink():
        wipe, why = True, f"a {runs_dir} that is a symlink (not followed)"
    if not wipe and runs_dir.is_dir():
        for f in sorted(runs_dir.glob("part-*.parquet")):
            try:
                _check_part(f, json.loads(spec.canonical()))
            except SweepPartError as exc:
                if not force:
                    raise
                _remove_inside(out, f)
                del exc
    if wipe:
        if not force:
            raise SweepExistsError(
                f"{out} holds {why}; use another folder, or --force (force=True) to delete "
                "them and start again")
        _remove_inside(out, runs_dir)
        if os.path.lexists(spec_file) and not stat.S_ISREG(os.lstat(spec_file).st_mode):
            _remove_inside(out, spec_file)  # a FIFO or symlink: removed, not written through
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
        default): the local pool of ``workers`` processes forked from this one, or threads
        (:mod:`ehservo.sweep._local`; no start-up; works without a main guard and from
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
        exception's text; empty when the run finished).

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
    if workers is not None and not (isinstance(workers, int) and not isinstance(workers, bool)
                                    and workers >= 1):
        raise SpecError(f"workers must be an integer >= 1, got {workers!r}")
    batch = _check_batch(batch, "batch")
    batch = batch if batch is not None else spec.batch
    timeout = _check_timeout(no_worker_timeout)
    check_scheduler(scheduler)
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


def check_scheduler(scheduler):
    """TypeError unless ``scheduler`` is None, an address string or a Dask client; a string
    must be an address Dask can parse (SpecError naming it)."""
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


def _check_timeout(value):
    """``no_worker_timeout``: None (the default) or seconds > 0 (SpecError otherwise)."""
    if value is None:
        return NO_WORKER_TIMEOUT_S
    if isinstance(value, bool) or not isinstance(value, int | float) or not (
            math.isfinite(value) and value > 0):
        raise SpecError(f"no_worker_timeout must be a finite number of seconds > 0, got "
                        f"{value!r}")
    return float(value)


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
    return df.sort_values("run").reset_index(drop=True)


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
        ``"tcp://host:port"`` of a running scheduler (10 s connection timeout), a client
        (returned as is), ``"processes"``: start a LocalCluster of worker processes, or
        None: the local pool (:func:`ehservo.sweep._local.local_client`).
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
            return Client(scheduler, timeout="10s"), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise SpecError(f"scheduler {scheduler!r}: cannot connect ({exc})") from None
    return scheduler, None


#: seconds [s] without any Dask worker (all died, none restarted) before a sweep gives up
#: (the default of ``run_sweep(no_worker_timeout=)`` and ``ehservo sweep --no-worker-timeout``)
NO_WORKER_TIMEOUT_S = 60.0
#: seconds [s] between two looks at a Dask cluster's workers while no batch comes in
_POLL_S = 2.0


class NoWorkerError(SpecError):
    """The Dask cluster had no worker for ``no_worker_timeout`` seconds: the sweep ended.
    The runs finished before are saved (``saved`` of ``total``, in ``out``); a resume
    (the same call or command, with workers) computes the rest."""

    def __init__(self, message, timeout, saved=None, total=0, out=None):
        super().__init__(message)
        self.timeout, self.saved, self.total, self.out = timeout, saved, total, out


def _lost_rows(spec, chunk, exc):
    """Error rows for the runs of a task whose worker died (not saved: a resume retries)."""
    rows = []
    for i in chunk:
        r = spec.run(int(i))
        row = {"run": r.run, "combo": r.combo, "draw": r.draw, "seed": r.seed, **r.settings}
        row.update({m: math.nan for m in _metric_names()})
        row.update(dict.fromkeys(BOOL_METRICS, False))
        row.update(status="error",
                   error=f"{type(exc).__name__}: the Dask worker running this run died "
                         f"({exc}); not saved, a resume runs it again")
        rows.append(row)
    return rows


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


def _compute(spec, todo, runs_dir, scheduler, workers, batch, progress, done, timeout):
    from ._local import ThreadClient, as_completed_for

    client, cluster = connect(scheduler, workers)
    own_client = scheduler is None or isinstance(scheduler, str)  # threads or "processes"
    frames = []

    def collect(fut, chunk, timeout=None):
        """Write and keep ``fut``'s rows; False when they did not come within ``timeout``
        (Dask: the worker that held them died after the task finished, so the task runs
        again, and with no worker left it never does)."""
        nonlocal done
        saved = True
        try:
            rows = fut.result(timeout=timeout)
        except TimeoutError:
            if timeout is None:
                raise
            return False
        except Exception as exc:  # KilledWorker, lost data: the runs become rows
            rows, saved = _lost_rows(spec, chunk, exc), False
        df = _frame(rows, spec)
        if runs_dir is not None and saved:
            _write_part(df, spec, runs_dir)
        frames.append(df)
        done += len(rows)
        if progress:
            progress(done, spec.n_runs)
        return True

    try:
        n_workers = max(len(client.scheduler_info().get("workers", {})), 1)
        chunks = _batches(todo, batch, n_workers)
        # the parsed spec travels with each task (pickled for Dask: no task parses or
        # validates it)
        futures = {client.submit(run_batch, spec, c, pure=False): c for c in chunks}
        if isinstance(client, ThreadClient):  # the local pool (a dead forked worker fails
            # its batches with BrokenProcessPool: their runs become error rows, not saved)
            for fut in as_completed_for(client)(list(futures)):
                collect(fut, futures[fut])
            return frames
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
                if not collect(fut, futures[fut], _POLL_S):
                    break  # its worker died: look at the workers before the next gather
                pending.discard(fut)
                got = True
            # a watchdog: with no worker at all, nothing ever finishes (neither a pending
            # task nor the gathering of a finished one whose worker died)
            if got or client.nthreads():
                idle_since = None
            elif idle_since is None:
                idle_since = time.monotonic()
            elif time.monotonic() - idle_since > timeout:
                raise _no_worker(spec, runs_dir, timeout)
    finally:
        if own_client:
            client.close()
        if cluster is not None and cluster is not client:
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


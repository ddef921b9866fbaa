"""Robust gain tuning: controller gains that minimise a cost over the sweep's uncertainty.

The spec is a sweep spec (one controller) plus a ``[tune]`` table::

    [tune]
    trials = 40            # optimiser budget (trials)
    runs = 20              # uncertainty draws per trial (the same draws for every trial)
    c1 = [10, 400]         # gains to search, with their bounds (log scale when lo > 0)
    c2 = [100, 2000]
    tv_weight = 1e-4       # [m s] penalty per 1/s of input total variation (default 1e-4)
    parallel = 4           # trials evaluated at once (default 4; not the worker count, so
                           # the search is the same whatever the cluster)

Cost of a trial [m]: the 95th percentile over the draws of the maximum tracking error, plus
``tv_weight`` times the 95th percentile of ``u_total_variation_per_s``; a trial with any
diverged or failed run is ruled out (cost reported as inf; the optimiser is told 1 m plus
the fraction of bad runs, worse than any finite cost).

The first trial is the controller's default gains (the spec's [controller] constants, the
law's own values for the searched gains); ``tuned.toml`` is written only when a trial beats
it (else :class:`NoImprovement`). Ctrl-C (KeyboardInterrupt) writes the trials finished so
far, and the best of them when it beats the defaults, then raises :class:`TuneInterrupted`.
On a Dask cluster, a cluster left without any worker for ``no_worker_timeout`` seconds, or a
trial's task lost with its worker, does the same and raises :class:`TuneClusterLost`.

Optimiser: Optuna's TPE sampler (seeded with the spec's seed). Why Optuna rather than
scipy.optimize: the cost is a black box over a small box of gains with cliffs (divergence)
and a budget of a few dozen trials; TPE is global, takes bounds and log scales natively,
spends exactly ``trials`` evaluations, and its ask/tell interface lets several trials run
on the Dask cluster at once. scipy's differential evolution needs ``popsize x dims``
evaluations per generation (too many for 40), and Nelder-Mead / Powell are local and stall
on the flat-then-infinite cost of divergence.
"""

from __future__ import annotations

import json
import math
import os
import warnings
from pathlib import Path

import numpy as np

from ..io import SignalFileError, read_toml
from .arguments import check_scheduler, check_timeout
from .cluster import NoWorkerError, _batches, watched
from .spec import SpecError
from .storage import _folder_lock, check_out_dir
from .tune_outputs import TRIAL_UNITS, trial_units, write_outputs
from .tune_spec import TuneSpec
from .worker import run_batch

__all__ = ["TRIAL_UNITS", "NoImprovement", "TuneClusterLost", "TuneInterrupted", "TuneSpec",
           "robust_cost", "trial_units", "tune", "write_outputs"]


class NoImprovement(RuntimeError):
    """No trial beat the controller's default gains: ``tuned.toml`` is not written (the
    trials are, in ``trials.csv``). ``result`` holds the tuning's result dict."""

    def __init__(self, msg, result):
        super().__init__(msg)
        self.result = result


class TuneInterrupted(KeyboardInterrupt):
    """Ctrl-C during the trials; what was finished is written. ``result`` holds the result
    dict of the finished trials (None when none finished), ``paths`` the files written."""

    def __init__(self, msg, result, paths):
        super().__init__(msg)
        self.result = result
        self.paths = paths


class TuneClusterLost(NoWorkerError):
    """The Dask cluster lost a trial's runs: it had no worker for ``timeout`` seconds (all
    died, none restarted), or a task was lost with its worker (``KilledWorker``). The trials
    finished before are written, as on Ctrl-C.

    Attributes
    ----------
    reason : str
        What happened, e.g. ``"no Dask worker for 60 s (all died and none was restarted)"``.
    scheduler : str
        The scheduler's address.
    result : dict or None
        The result dict of the finished trials (None when none finished).
    paths : list of pathlib.Path
        The files written.
    saved : int
        Trials finished.
    total : int
        The optimiser's budget (trials).
    """

    def __init__(self, reason, scheduler, timeout, result, paths, total, out):
        n = 0 if result is None else len(result["trials"])
        if out is None:
            kept = "nothing is written (no out folder)"
        elif paths:
            kept = f"written: {', '.join(str(q) for q in paths)}"
        else:
            kept = f"nothing is written in {out} (no trial finished)"
        super().__init__(f"scheduler {scheduler}: {reason}; {n} of {total} trials finished, "
                         f"{kept}; start workers and run the tuning again (it starts over)",
                         timeout, n, total, out)
        self.reason, self.scheduler, self.result, self.paths = reason, scheduler, result, paths


class _Lost(Exception):
    """Internal: the cluster lost the runs of the trials being evaluated (``reason``)."""

    def __init__(self, reason):
        super().__init__(reason)
        self.reason = reason


def robust_cost(df, tv_weight: float = 1e-4) -> float:
    """Robust cost of one trial's runs.

    Parameters
    ----------
    df : pandas.DataFrame
        The trial's rows (``status``, ``max_abs_error_m`` [m], ``u_total_variation_per_s``
        [1/s]).
    tv_weight : float
        Weight of the input's total variation [m s].

    Returns
    -------
    float
        95th percentile of ``max_abs_error_m`` plus ``tv_weight`` times the 95th percentile
        of ``u_total_variation_per_s`` [m]; inf when a run diverged or failed or there is
        no run.
    """
    if len(df) == 0 or (df["status"] != "ok").any():
        return math.inf
    e95 = float(np.percentile(df["max_abs_error_m"].to_numpy(float), 95))
    tv95 = float(np.percentile(df["u_total_variation_per_s"].to_numpy(float), 95))
    return e95 + tv_weight * tv95


def evaluate(client, specs: list, no_worker_timeout: float | None = None) -> list:
    """Run every spec of ``specs`` on ``client`` at once; one DataFrame per spec.

    Parameters
    ----------
    client : distributed.Client or ThreadClient
        A connected Dask client, or threads of this process.
    specs : list of SweepSpec
        The specs (e.g. one per trial).
    no_worker_timeout : float or None
        Seconds [s] a Dask cluster may have no worker at all before the evaluation gives up
        (default :data:`ehservo.sweep.arguments.NO_WORKER_TIMEOUT_S`).

    Raises
    ------
    NoWorkerError
        When the Dask cluster had no worker for ``no_worker_timeout`` seconds, or a task
        was lost with its worker (``KilledWorker``): the runs cannot be had.
    """
    try:
        return _evaluate(client, specs, check_timeout(no_worker_timeout))
    except _Lost as exc:
        raise NoWorkerError(f"scheduler {_address(client)}: {exc.reason}",
                            check_timeout(no_worker_timeout)) from None


#: Dask's exceptions for a task lost with its worker (any other is the task's own error)
_LOST = {"KilledWorker", "CancelledError", "FutureCancelledError"}


def _address(client) -> str:
    """The scheduler's address of a Dask client (its repr for another client)."""
    return str(getattr(getattr(client, "scheduler", None), "address", None) or client)


def _evaluate(client, specs, timeout):
    """:func:`evaluate`; :class:`_Lost` when the Dask cluster loses the runs."""
    import pandas as pd

    from ._local import ThreadClient

    n_workers = max(len(client.scheduler_info().get("workers", {})), 1)
    futs = []
    for j, s in enumerate(specs):
        doc = json.loads(s.canonical())
        per = max(1, math.ceil(s.n_runs / max(1, 2 * n_workers // max(len(specs), 1))))
        for chunk in _batches(list(range(s.n_runs)), per, n_workers):
            futs.append((j, client.submit(run_batch, doc, chunk, pure=False)))
    rows: list = [[] for _ in specs]
    if isinstance(client, ThreadClient):  # this process, and forked workers that can die
        from concurrent.futures.process import BrokenProcessPool

        for j, f in futs:
            try:
                rows[j] += f.result()
            except BrokenProcessPool as exc:  # a trial's cost without some runs would be wrong
                raise _Lost(f"a worker process died ({exc})") from None
    else:
        spec_of = {f: j for j, f in futs}

        def no_worker():
            return _Lost(f"no Dask worker for {timeout:g} s (all died and none was "
                         "restarted)")

        for f, got, exc in watched(client, spec_of, timeout, no_worker):
            if exc is not None:  # a trial's cost without some of its runs would be wrong
                what = ("was lost with its Dask worker" if type(exc).__name__ in _LOST
                        else "failed on the cluster")
                raise _Lost(f"a task {what} ({type(exc).__name__}: {exc})")
            rows[spec_of[f]] += got
    return [pd.DataFrame(r).sort_values("run").reset_index(drop=True) for r in rows]


def _client(scheduler, workers):
    from .cluster import connect

    return connect(scheduler, workers)


def tune(spec, out=None, scheduler=None, workers=None, *, progress=None,
         no_worker_timeout=None) -> dict:
    """Search the ``[tune]`` gains of ``spec`` for the lowest robust cost.

    Parameters
    ----------
    spec : str, pathlib.Path, dict, or TuneSpec
        A path to a TOML file or a dict: a sweep spec (one controller) plus a ``[tune]``
        table (module docstring of :mod:`ehservo.sweep.tune`).
    out : str, pathlib.Path or None
        Folder for ``tuned.toml``, ``trials.csv`` and ``tune_cost.png`` (created), or None
        (nothing written).
    scheduler : str, distributed.Client or None
        As :func:`ehservo.sweep.run_sweep`: an address, a client, ``"processes"`` for a new
        LocalCluster, or None for the local pool (this process and worker processes forked
        from it, or threads: :mod:`ehservo.sweep._local`).
    workers : int or None
        Local workers (this process included), or worker processes of the new LocalCluster,
        >= 1 (default: the CPU count).
    progress : callable or None
        ``progress(done_trials, total_trials, best_cost)`` (cost [m]), called after each
        group of ``parallel`` trials.
    no_worker_timeout : float or None
        On a Dask cluster: seconds [s] with no worker at all (all died, none restarted)
        before the tuning ends with :class:`TuneClusterLost` (default
        :data:`ehservo.sweep.arguments.NO_WORKER_TIMEOUT_S`, 60 s).

    Returns
    -------
    dict
        ``gains`` (the best, for ``simulate(..., controller_options=...)``), ``cost`` [m],
        ``default_cost`` [m] (the controller's own defaults on the same draws: trial 0),
        ``improved`` (True: the best trial beats the defaults) and ``trials`` (DataFrame:
        ``trial``, the gains, ``cost_m`` [m], ``bad_fraction``, ``defaults``: the default
        gains' trial; ``trials.attrs["units"]``: column -> SI unit, for the columns with a
        known unit, the gains' as their law declares them).

    Raises
    ------
    SpecError
        For a bad spec, naming the key.
    RuntimeError
        When every trial diverged or failed.
    NoImprovement
        (a RuntimeError) When no trial beats the default gains: trials.csv and the figure
        are written, tuned.toml is not.
    TuneInterrupted
        (a KeyboardInterrupt) On Ctrl-C, after writing the finished trials (and tuned.toml
        when the best of them beats the defaults).
    TuneClusterLost
        (a :class:`~ehservo.sweep.cluster.NoWorkerError`, so a SpecError) When the Dask
        cluster had no worker for ``no_worker_timeout`` seconds or lost a task with its
        worker, after writing the finished trials as on Ctrl-C; the message names the
        scheduler.
    TypeError
        For a ``scheduler`` that is not None, an address or a client.
    OutputPathError
        When ``out`` exists and is not a folder, or is a dangling symlink (before any trial).
    OSError
        When no file can be created in ``out`` (checked before any trial).
    """

    from .spec import load_spec  # noqa: F401  (same error types)

    if isinstance(spec, (str, Path)):
        path = Path(spec)
        try:
            doc = read_toml(path)
        except SignalFileError as exc:
            raise SpecError(str(exc)) from None
        ts = TuneSpec(doc, str(path))
    elif isinstance(spec, TuneSpec):
        ts = spec
    else:
        ts = TuneSpec(spec)
    check_scheduler(scheduler)
    timeout = check_timeout(no_worker_timeout)
    if out is None:
        return _tune(ts, None, scheduler, workers, progress, timeout)
    out = check_out_dir(out)  # before the trials, not after them
    with _folder_lock(out):
        _check_writable(out)
        return _tune(ts, out, scheduler, workers, progress, timeout)


def _check_writable(out: Path):
    """OSError (naming the folder) unless a file can be created in ``out``: a read-only
    folder fails here, not after the trials."""
    import tempfile

    with tempfile.NamedTemporaryFile(dir=out, prefix=".tune-probe-") as fh:
        fh.write(b"x")  # a byte: a full disk or a file-size limit fails here too
        fh.flush()
        os.fsync(fh.fileno())


def _result(ts, records, default_cost):
    import pandas as pd

    hist = pd.DataFrame(records)
    if not len(hist):
        return None
    hist.attrs["units"] = trial_units(ts, hist.columns)
    fin = hist[np.isfinite(hist["cost_m"])]
    if not len(fin):
        return {"gains": {}, "cost": math.inf, "default_cost": default_cost, "trials": hist,
                "improved": False}
    best = fin.loc[fin["cost_m"].idxmin()]
    cost = float(best["cost_m"])
    return {"gains": {g: float(best[g]) for g in ts.bounds}, "cost": cost,
            "default_cost": default_cost, "trials": hist,
            "improved": not (math.isfinite(default_cost) and cost >= default_cost)}


def _tune(ts, out, scheduler, workers, progress, timeout):
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sampler = optuna.samplers.TPESampler(seed=ts.base.seed, n_startup_trials=min(
        10, max(1, ts.trials // 3)))
    study = optuna.create_study(direction="minimize", sampler=sampler)
    defaults = ts.default_gains()
    if defaults is not None:  # trial 0: the default gains, on the same draws
        study.enqueue_trial(defaults, skip_if_exists=True)
    client, cluster = _client(scheduler, workers)
    own = isinstance(scheduler, str)
    records = []
    default_cost = math.nan
    interrupted = False
    lost = None
    address = _address(client)
    try:
        if defaults is None:
            default_cost = robust_cost(_evaluate(client, [ts.base], timeout)[0],
                                       ts.tv_weight)
        done = 0
        while done < ts.trials:
            k = min(ts.parallel, ts.trials - done)
            trials = [study.ask() for _ in range(k)]
            with warnings.catch_warnings():  # trial 0's defaults may lie outside the bounds
                warnings.filterwarnings("ignore", message="Fixed parameter")
                gains = [{g: t.suggest_float(g, lo, hi, log=lo > 0)
                          for g, (lo, hi) in ts.bounds.items()} for t in trials]
            dfs = _evaluate(client, [ts.with_gains(g) for g in gains], timeout)
            for t, g, df in zip(trials, gains, dfs, strict=True):
                c = robust_cost(df, ts.tv_weight)
                bad = float((df["status"] != "ok").mean())
                study.tell(t, c if math.isfinite(c) else 1.0 + bad)
                records.append({"trial": t.number, **g, "cost_m": c, "bad_fraction": bad,
                                "defaults": defaults is not None and t.number == 0})
                if defaults is not None and t.number == 0:
                    default_cost = c
            done += k
            if progress:
                best = min((r["cost_m"] for r in records), default=math.inf)
                progress(done, ts.trials, best)
    except KeyboardInterrupt:
        interrupted = True
    except _Lost as exc:
        lost = exc.reason
    finally:
        if cluster is not None or own:
            client.close()
        if cluster is not None:
            cluster.close()
    res = _result(ts, records, default_cost)
    if interrupted:
        paths = write_outputs(ts, res, out) if out is not None and res is not None else []
        n = 0 if res is None else len(res["trials"])
        raise TuneInterrupted(f"interrupted after {n} of {ts.trials} trials", res, paths)
    if lost is not None:
        paths = write_outputs(ts, res, out) if out is not None and res is not None else []
        raise TuneClusterLost(lost, address, timeout, res, paths, ts.trials, out)
    if not math.isfinite(res["cost"]):
        raise RuntimeError("every trial diverged or failed; narrow the [tune] bounds")
    if out is not None:
        write_outputs(ts, res, out)
    if not res["improved"]:
        raise NoImprovement(
            f"no trial beat the controller's default gains (robust cost "
            f"{res['default_cost'] * 1e3:.4f} mm; best other trial "
            f"{_best_other(res) * 1e3:.4f} mm); tuned.toml not written"
            + (f" (trials.csv is, in {out})" if out is not None else ""), res)
    return res


def _best_other(res) -> float:
    h = res["trials"]
    c = h.loc[~h["defaults"].astype(bool), "cost_m"].to_numpy(float)
    c = c[np.isfinite(c)]
    return float(c.min()) if len(c) else math.inf

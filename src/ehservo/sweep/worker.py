"""The worker: one run of a sweep, and a task's batch of runs (what each Dask task or
thread executes). A task receives the validated :class:`~ehservo.sweep.spec.SweepSpec`: it
draws and simulates, it never parses or validates the spec again."""

from __future__ import annotations

import functools
import json
import math
import time
import traceback

from .spec import SweepSpec, load_spec

__all__ = ["BOOL_METRICS", "ROW_STATUS", "run_batch", "run_one", "serial_rate"]

ROW_STATUS = ("ok", "diverged", "error")
#: the metrics that are flags: bool columns (False in an error row), every other one float64
BOOL_METRICS = ("diverged", "estimator_fault")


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
        The validated spec (what :func:`ehservo.sweep.run_sweep` sends, pickled with each
        task: it is not parsed or validated again), or the spec as a plain dict
        (``json.loads(spec.canonical())``), validated here once per process and spec.
    indices : list of int
        Global run indices to simulate, each in ``0 .. n_runs - 1``.

    Returns
    -------
    list of dict
        One row per index, in the order given (the columns of
        :func:`ehservo.sweep.run_sweep`'s frame).
    """
    from ..simulation.api import shared_inputs

    spec = doc if isinstance(doc, SweepSpec) else _validated(doc)
    # the runs of a batch share their reference samples and differentiator (the same to
    # the last bit as one simulate call each): what a loop of simulate calls repeats
    with shared_inputs():
        return [run_one(spec, int(i)) for i in indices]


def _validated(doc: dict) -> SweepSpec:
    """The SweepSpec of a plain-dict spec, validated once per process for the same spec
    (the tasks of one sweep in threads share it), not once per task."""
    try:
        text = json.dumps(doc, sort_keys=True, separators=(",", ":"))
    except (TypeError, ValueError):  # not JSON: validated here, SpecError naming the key
        return SweepSpec(doc)
    return _validated_text(text)


@functools.lru_cache(maxsize=8)
def _validated_text(text: str) -> SweepSpec:
    return SweepSpec(json.loads(text))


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


def serial_rate(spec, n: int | None = None) -> float:
    """Runs per second of ``spec``'s first ``n`` runs in this process (no Dask).

    Parameters
    ----------
    spec : str, pathlib.Path, dict, or SweepSpec
        The spec, as :func:`ehservo.sweep.run_sweep` takes it.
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



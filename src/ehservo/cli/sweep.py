"""``ehservo sweep`` and ``ehservo tune``: Monte Carlo sweeps and robust gain tuning (the
``ehservo[sweep]`` extra: pandas, pyarrow, Dask, Optuna)."""

from __future__ import annotations

import math
from pathlib import Path

import click

from ..io import SignalFileError, read_toml
from ._common import InputError, console, raise_missed_ctrl_c

__all__ = ["sweep", "tune"]

_SCHED_HELP = ("Address of a running Dask scheduler (tcp://host:port), or 'processes' for a "
               "local Dask cluster of worker processes; default: threads of this process.")

#: the modules of the ``sweep`` extra each command needs (import name -> PyPI name)
_NEEDS = {"sweep": {"pandas": "pandas", "pyarrow": "pyarrow", "distributed": "distributed"},
          "tune": {"pandas": "pandas", "pyarrow": "pyarrow", "distributed": "distributed",
                   "optuna": "optuna"}}


def _check_timeout_flag(seconds):
    """``--no-worker-timeout``: click's range lets inf and nan through; refused here, naming
    the flag (the library's own check names its argument)."""
    if seconds is not None and not math.isfinite(seconds):
        raise InputError(f"--no-worker-timeout must be a finite number of seconds > 0, got "
                         f"{seconds}")


def require_sweep_extra(command: str):
    """Exit 2 naming the ``ehservo[sweep]`` extra when a package of it is not installed."""
    import importlib.util

    missing = [pypi for mod, pypi in _NEEDS[command].items()
               if importlib.util.find_spec(mod) is None]
    if missing:
        raise InputError(f"ehservo {command} needs the sweep extra (missing: "
                         f"{', '.join(missing)}); install it with: "
                         'pip install "ehservo[sweep]"')


def _progress(con, total, what="runs"):
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    return Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                    TextColumn(f"{{task.fields[rate]}} {what}/s"), TimeElapsedColumn(),
                    TextColumn("ETA"), TimeRemainingColumn(), console=con)


def _fmt(metric, v):
    """A summary value of ``metric`` [SI] in the unit of its column (mm for metres)."""
    from ..simulation.metrics import METRIC_UNITS
    from ..sweep.summary import axis_label

    if v is None or not math.isfinite(v):
        return "n/a"
    factor = axis_label(metric, METRIC_UNITS.get(metric))[1]
    if factor != 1.0:
        return f"{v * factor:.3f}"
    return f"{v:.3g}"


def print_summary(con, tab):
    """The summary table: median [p5, p95] of each metric per combination (mm for
    lengths)."""
    from rich.markup import escape
    from rich.table import Table

    from ..simulation.metrics import METRIC_UNITS
    from ..sweep.summary import SUMMARY_METRICS, axis_label

    keys = [c for c in tab.columns if c not in ("metric", "unit", "median", "p5", "p95", "ok",
                                                  "diverged", "error")]
    t = Table(title="median [5th, 95th percentile] over the runs that finished; lengths in mm")
    for k in keys:
        t.add_column(k)
    for m in SUMMARY_METRICS:
        t.add_column(escape(axis_label(m, METRIC_UNITS.get(m))[0]))  # "[mm]" is no markup
    t.add_column("ok / diverged / error")
    for _, g in tab.groupby(keys, sort=False, dropna=False):
        first = g.iloc[0]
        cells = [str(first[k]) for k in keys]
        for m in SUMMARY_METRICS:
            r = g[g["metric"] == m].iloc[0]
            cells.append(f"{_fmt(m, r['median'])} [{_fmt(m, r['p5'])}, {_fmt(m, r['p95'])}]")
        cells.append(f"{first['ok']} / {first['diverged']} / {first['error']}")
        t.add_row(*cells)
    con.print(t)


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.argument("spec_path", metavar="SPEC.toml", type=click.Path(path_type=Path))
@click.option("--out", "out_dir", type=click.Path(path_type=Path), required=True,
              help="Results folder: runs/*.parquet (one file per finished batch), "
                   "spec.json, summary.csv, figures/. Rerun to resume.")
@click.option("--scheduler", default=None, help=_SCHED_HELP)
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="Local workers: this process and worker processes forked from it (or "
                   "threads), or worker processes with --scheduler processes (default: the "
                   "CPU count).")
@click.option("--force", is_flag=True,
              help="Replace the results of a different spec found in --out.")
@click.option("--no-worker-timeout", type=click.FloatRange(min=0, min_open=True), default=None,
              metavar="SECONDS",
              help="With --scheduler: end the sweep (exit 2, the finished runs saved) when "
                   "the cluster has had no worker for this long (default: 60).")
def sweep(spec_path, out_dir, scheduler, workers, force, no_worker_timeout):
    """Run a Monte Carlo sweep of the closed loop described by SPEC.toml.

    One row per run (its index, seed, drawn values, every metric of simulate(), status
    ok / diverged / error and the error text) in a Parquet dataset under --out; then a
    summary table (median, 5th and 95th percentile per combination) and figures.
    """
    require_sweep_extra("sweep")
    _check_timeout_flag(no_worker_timeout)
    from ..io.atomic import OutputPathError
    from ..sweep import SpecError, SweepExistsError, load_results, load_spec, run_sweep
    from ..sweep.engine import NoWorkerError
    from ..sweep.summary import write_summary

    try:
        spec = load_spec(spec_path)
    except SpecError as exc:
        raise InputError(str(exc)) from None
    con = console()
    if spec.window_warning:
        con.print(f"warning: {spec.window_warning}", soft_wrap=True)
    state = {"t0": None, "n0": 0}
    try:
        with _progress(con, spec.n_runs) as prog:
            task = prog.add_task("sweep", total=spec.n_runs, rate="-")

            def cb(done, total):
                import time

                raise_missed_ctrl_c()
                now = time.perf_counter()
                if state["t0"] is None:
                    state["t0"], state["n0"] = now, done
                dt = now - state["t0"]
                rate = (done - state["n0"]) / dt if dt > 0 else 0.0
                prog.update(task, completed=done, rate=f"{rate:.1f}" if dt > 0 else "-")

            df = run_sweep(spec, out=out_dir, scheduler=scheduler, workers=workers,
                           force=force, progress=cb, no_worker_timeout=no_worker_timeout)
    except NoWorkerError as exc:
        saved = "the finished runs" if exc.saved is None else f"{exc.saved} of {exc.total} runs"
        raise InputError(f"--scheduler {scheduler}: no Dask worker for {exc.timeout:g} s (all "
                         f"died and none was restarted); {saved} are saved in {out_dir}/runs "
                         f"(complete files only). Start workers and resume with the same "
                         f"command: ehservo sweep {spec_path} --out {out_dir} --scheduler "
                         f"{scheduler}") from None
    except (SweepExistsError, OutputPathError) as exc:
        raise InputError(f"--out: {exc}") from None
    except SpecError as exc:
        raise InputError(str(exc)) from None
    except OSError as exc:
        raise InputError(f"--out {out_dir}: cannot write there ({exc.strerror or exc})"
                         ) from None
    except KeyboardInterrupt:
        try:
            n = len(load_results(out_dir, spec)) if (out_dir / "runs").is_dir() else 0
        except (SpecError, OSError):
            n = 0
        con.print(f"interrupted: {n} of {spec.n_runs} runs are saved in {out_dir}/runs "
                  f"(complete files only). Resume with the same command: ehservo sweep "
                  f"{spec_path} --out {out_dir}", soft_wrap=True)
        raise SystemExit(130) from None
    try:
        tab, figs = write_summary(df, out_dir)
    except OSError as exc:
        raise InputError(f"--out {out_dir}: the {len(df)} runs are saved in {out_dir}/runs, but "
                         f"the summary and figures cannot be written ({exc.strerror or exc})"
                         ) from None
    print_summary(con, tab)
    lost = int(df["error"].str.contains("not saved, a resume runs it again").sum())
    if lost:
        con.print(f"{lost} runs were lost with a Dask worker that died (status error, not "
                  "saved): rerun the same command to compute them", soft_wrap=True)
    counts = df["status"].value_counts().to_dict()
    con.print(f"{len(df)} runs: " + ", ".join(f"{k} {v}" for k, v in counts.items())
              + f"; wrote {out_dir}/runs/, {out_dir}/summary.csv and {len(figs)} figures in "
              f"{out_dir}/figures")


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.argument("spec_path", metavar="SPEC.toml", type=click.Path(path_type=Path))
@click.option("--out", "out_dir", type=click.Path(path_type=Path), required=True,
              help="Output folder: tuned.toml ([controller] table), trials.csv, "
                   "trials_units.csv, tune_cost.png.")
@click.option("--scheduler", default=None, help=_SCHED_HELP)
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="Local workers: this process and worker processes forked from it (or "
                   "threads), or worker processes with --scheduler processes (default: the "
                   "CPU count).")
@click.option("--no-worker-timeout", type=click.FloatRange(min=0, min_open=True), default=None,
              metavar="SECONDS",
              help="With --scheduler: end the tuning (exit 2, the finished trials written) "
                   "when the cluster has had no worker for this long (default: 60).")
def tune(spec_path, out_dir, scheduler, workers, no_worker_timeout):
    """Tune controller gains for a robust cost over the uncertainty of SPEC.toml.

    SPEC.toml is a sweep spec (one controller) plus a [tune] table: trials, runs, and the
    gains with their bounds, e.g. c1 = [10, 400]. Cost: 95th percentile of the maximum
    tracking error plus tv_weight times the 95th percentile of the input's total
    variation; a trial with any diverged run is ruled out. Optimiser: Optuna (TPE).
    """
    require_sweep_extra("tune")
    _check_timeout_flag(no_worker_timeout)
    from ..io.atomic import OutputPathError
    from ..sweep import SpecError
    from ..sweep.engine import check_out_dir
    from ..sweep.tune import NoImprovement, TuneClusterLost, TuneInterrupted, TuneSpec
    from ..sweep.tune import tune as run_tune

    try:
        check_out_dir(out_dir)
    except OutputPathError as exc:
        raise InputError(f"--out: {exc}") from None
    try:
        ts = TuneSpec(read_toml(spec_path), str(spec_path))
    except SignalFileError as exc:
        raise InputError(str(exc)) from None
    except SpecError as exc:
        raise InputError(str(exc)) from None
    con = console()
    with _progress(con, ts.trials, "trials") as prog:
        task = prog.add_task("tune", total=ts.trials, rate="-")
        import time

        t0 = time.perf_counter()

        def cb(done, total, best):
            raise_missed_ctrl_c()
            prog.update(task, completed=done, rate=f"{done / (time.perf_counter() - t0):.2f}",
                        description=f"tune (best {best * 1e3:.4f} mm)")

        try:
            res = run_tune(ts, out=out_dir, scheduler=scheduler, workers=workers, progress=cb,
                           no_worker_timeout=no_worker_timeout)
        except TuneInterrupted as exc:
            prog.stop()
            wrote = ", ".join(str(p) for p in exc.paths) or "nothing (no trial finished)"
            con.print(f"interrupted: {exc}; wrote {wrote}", soft_wrap=True)
            raise SystemExit(130) from None
        except TuneClusterLost as exc:
            wrote = ", ".join(str(q) for q in exc.paths) or "nothing (no trial finished)"
            if scheduler is None:  # the local pool: a forked worker process died
                raise InputError(f"the local pool: {exc.reason}; {exc.saved} of {exc.total} "
                                 f"trials finished; wrote {wrote}. Run the same command again "
                                 f"(the tuning starts over): ehservo tune {spec_path} --out "
                                 f"{out_dir}") from None
            raise InputError(f"--scheduler {scheduler}: {exc.reason} (scheduler "
                             f"{exc.scheduler}); {exc.saved} of {exc.total} trials finished; "
                             f"wrote {wrote}. Start workers and run the same command again "
                             f"(the tuning starts over): ehservo tune {spec_path} --out "
                             f"{out_dir} --scheduler {scheduler}") from None
        except NoImprovement as exc:
            prog.stop()
            con.print(f"error: {exc}", soft_wrap=True)
            raise SystemExit(1) from None
        except OSError as exc:
            raise InputError(f"--out {out_dir}: cannot write there ({exc.strerror or exc})"
                             ) from None
        except OutputPathError as exc:
            raise InputError(f"--out: {exc}") from None
        except (RuntimeError, SpecError) as exc:
            raise InputError(str(exc)) from None
    con.print("best gains: " + ", ".join(f"{k} = {v:.4g}" for k, v in res["gains"].items())
              + f"; robust cost {res['cost'] * 1e3:.4f} mm (the defaults: "
              f"{res['default_cost'] * 1e3:.4f} mm)")
    con.print(f"wrote {out_dir / 'tuned.toml'}, {out_dir / 'trials.csv'}, "
              f"{out_dir / 'trials_units.csv'}, {out_dir / 'tune_cost.png'}")

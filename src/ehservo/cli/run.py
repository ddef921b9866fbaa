"""``ehservo run``: one closed-loop experiment with options."""

from __future__ import annotations

import math
from dataclasses import fields, replace
from pathlib import Path

import click

from ..checks import MAX_DURATION_S  # longest --duration accepted [s]: simulate()'s bound
from ..control import controller_names, get_controller
from ..differentiators import get_method, method_names
from ..io import SignalFileError, read_toml
from ..io.atomic import OutputPathError, atomic_output_dir, check_output_dir
from ..io.writers import dumps_strict
from ..trajectories import (
    PAPER_QUINTIC_DISTANCE,
    PAPER_QUINTIC_DURATION,
    PAPER_SINE_AMPLITUDE,
    PAPER_SINE_FREQUENCY,
)
from ._common import EXIT_DIVERGED, InputError, RegistryChoice, console, differentiator_options

__all__ = ["MAX_DURATION_S", "RUN_OUTPUTS", "run"]

_TABLES = ("plant", "model", "sensors", "ard", "controller")
#: the files of one run's output folder (replaced together)
RUN_OUTPUTS = ("metrics.json", "timeseries.csv", "run.png")
#: start of the metrics window [s] (simulate()'s metrics_from)
METRICS_FROM_S = 1.0
#: what --L bounds (the messages of differentiator_options)
_L_BOUND = "|y'''|, m/s^3"


def _load_overrides(path: Path | None) -> dict:
    if path is None:
        return {}
    try:
        doc = read_toml(path)
    except SignalFileError as exc:
        raise InputError(f"--params {exc}") from None
    unknown = set(doc) - set(_TABLES)
    if unknown:
        raise InputError(f"--params {path}: unknown table(s) {sorted(unknown)}; "
                         f"allowed: {list(_TABLES)}")
    for name, table in doc.items():
        if not isinstance(table, dict):
            raise InputError(f"--params {path}: {name} must be a table ([{name}] with "
                             f"key = value lines), got {type(table).__name__} {table!r}")
    return doc


def _apply(cls_obj, table: dict, where: str):
    names = {f.name for f in fields(cls_obj)}
    bad = set(table) - names
    if bad:
        import difflib

        hints = [f"{b!r} (did you mean {difflib.get_close_matches(b, names, 1)[0]!r}?)"
                 if difflib.get_close_matches(b, names, 1) else repr(b) for b in sorted(bad)]
        raise InputError(f"{where}: unknown parameter(s) {', '.join(hints)}")
    try:
        return replace(cls_obj, **table)
    except (ValueError, TypeError, OverflowError) as exc:
        raise InputError(f"{where}: {exc}") from None


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--trajectory", type=click.Choice(["sine", "quintic"]), default="sine",
              show_default=True, help="Reference: sine, or hold / quintic move / hold.")
@click.option("--amplitude", type=float, default=PAPER_SINE_AMPLITUDE * 1e3, show_default=True,
              help="Sine amplitude [mm] (started at rest at its low point).")
@click.option("--frequency", type=float, default=PAPER_SINE_FREQUENCY, show_default=True,
              help="Sine frequency [Hz].")
@click.option("--distance", type=float, default=PAPER_QUINTIC_DISTANCE * 1e3,
              show_default=True,
              help="Quintic move distance [mm].")
@click.option("--move-time", type=float, default=PAPER_QUINTIC_DURATION, show_default=True,
              help="Quintic move duration [s] (peak velocity 1.875 distance / move-time).")
@click.option("--controller", type=RegistryChoice(lambda: controller_names(loop=True),
                                                  get_controller),
              default="backstepping", show_default=True,
              help="Control law (ehservo.control.controller_names()): backstepping eq. (16), "
                   "linear state feedback eq. (22), desired_compensation (backstepping "
                   "without positive feedback of the velocity estimate).")
@click.option("--differentiator", type=RegistryChoice(lambda: method_names(loop=True),
                                                      get_method),
              default="ard", show_default=True,
              help="Velocity/acceleration estimator fed to the controller (the methods of "
                   "ehservo.differentiators.method_names() with a closed-loop kernel).")
@click.option("--L", "lipschitz", type=float, default=None,
              help="Levant's L, a bound on |y'''| [m/s^3] (needed with --differentiator "
                   "levant).")
@click.option("--duration", type=float, default=None,
              help="Simulated time [s] (default: 10 s sine, whole quintic trajectory).")
@click.option("--noise", type=float, default=None,
              help="LVDT noise bound [um] (default 10 um, uniform).")
@click.option("--params", "params_path", type=click.Path(path_type=Path), default=None,
              help="TOML file of overrides, tables [plant], [model] (the controller's "
                   "model), [sensors], [ard], [controller]; SI units, field names of "
                   "BenchParams, SensorParams, ARDParams and the controller classes.")
@click.option("--delay", is_flag=True, help="One-sample computation delay.")
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True,
              help="Sensor-noise seed.")
@click.option("--reference", "reference", type=click.Path(path_type=Path), default=None,
              help="A recorded or planned reference instead of --trajectory: a CSV, TSV or "
                   "Parquet file of time [s] and position [m] (e.g. from ehservo excite), "
                   "made smooth by a quintic spline (ehservo.trajectories.Tabulated) and "
                   "checked against the stroke and the valve capacity.")
@click.option("--column", "ref_column", default="y", show_default=True,
              help="Position column [m] of --reference.")
@click.option("--time-column", "ref_time_column", default="t", show_default=True,
              help="Time column [s] of --reference (evenly spaced).")
@click.option("--out", "out_dir", type=click.Path(path_type=Path),
              default=Path("results/run"), show_default=True,
              help="Output folder: metrics.json, timeseries.csv, run.png.")
@click.pass_context
def run(ctx, trajectory, amplitude, frequency, distance, move_time, controller, differentiator,
        lipschitz, duration, noise, params_path, delay, seed, reference, ref_column,
        ref_time_column, out_dir):
    """Simulate one closed-loop experiment and write its metrics, time series and figure.

    The three files are written to a temporary folder beside --out and moved into place
    together when complete: a failed or interrupted run leaves the previous complete
    output (or nothing). metrics.json is strict JSON (null for a measure that does not
    exist, never NaN or Infinity).

    \b
    Exit status:
      0  the run completed and stayed within the stroke
      2  bad input (option, --params file or key, unwritable --out); nothing written
      3  the loop DIVERGED (non-finite values, error beyond the stroke or an end stop
         hit): the outputs are written, diverged_at_s says when, and the error
         measures cover only the ticks before it; or an ESTIMATOR FAULT (an estimate
         beyond twice the velocity or acceleration the bench can physically reach):
         estimator_fault_at_s says when, metrics.json's estimator_fault why
    """
    from ..control import design_params
    from ..differentiators import ARDParams
    from ..plant import BenchParams, SensorParams
    from ..simulation import simulate
    from ..trajectories import HoldMoveHold, Sine

    for name, val in (("--amplitude", amplitude), ("--frequency", frequency),
                      ("--distance", distance), ("--move-time", move_time)):
        if not (math.isfinite(val) and val > 0):
            raise InputError(f"{name} must be a finite number > 0, got {val}")
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise InputError(f"--duration must be > 0 s, got {duration}")
    if noise is not None and not (math.isfinite(noise) and noise >= 0):
        raise InputError(f"--noise must be >= 0 um, got {noise}")
    if duration is not None and duration <= METRICS_FROM_S:
        raise InputError(f"--duration must exceed {METRICS_FROM_S:g} s (the metrics window "
                         f"starts after the {METRICS_FROM_S:g} s start-up), got {duration:g}")
    if duration is not None and duration > MAX_DURATION_S:
        raise InputError(f"--duration {duration:g} s is longer than the {MAX_DURATION_S:g} s "
                         "this command simulates (memory: one row of ~20 numbers per 1 ms tick)")
    if lipschitz is not None:  # refused before anything is read for a method without L
        differentiator_options(differentiator, lipschitz, flag="--differentiator",
                               bound=_L_BOUND, loop=True)
    try:
        check_output_dir(out_dir, what="--out")
    except OutputPathError as exc:
        raise InputError(str(exc)) from None
    ov = _load_overrides(params_path)
    where = f"--params {params_path}"
    plant = _apply(BenchParams(), ov.get("plant", {}), f"{where} [plant]")
    # the controller's model: the design model of the plant (smoothed friction), overridden
    model = (_apply(design_params(plant), ov["model"], f"{where} [model]")
             if "model" in ov else None)
    sp = _apply(SensorParams(), ov.get("sensors", {}), f"{where} [sensors]")
    if noise is not None:
        sp = _apply(sp, {"y_noise": noise * 1e-6}, "--noise")
    d_opts = {}
    if "ard" in ov:  # validated whatever the differentiator, used only by the ARD
        ard = _apply(ARDParams(), ov["ard"], f"{where} [ard]")
        if differentiator == "ard":
            d_opts = {f.name: getattr(ard, f.name) for f in fields(ARDParams)}
        elif ov["ard"]:
            click.echo(f"note: {where} [ard] is not used by --differentiator {differentiator}",
                       err=True)
    d_opts = differentiator_options(differentiator, lipschitz, d_opts, flag="--differentiator",
                                    bound=_L_BOUND, loop=True)
    half = 0.5 * plant.l
    if trajectory == "sine" and amplitude * 1e-3 >= half:
        raise InputError(f"--amplitude {amplitude} mm does not fit the stroke "
                         f"(+-{half * 1e3:.0f} mm)")
    if trajectory == "quintic" and distance * 1e-3 >= half:
        raise InputError(f"--distance {distance} mm does not fit the stroke from mid-stroke "
                         f"({half * 1e3:.0f} mm)")
    if frequency >= 0.5 / 1e-3:
        raise InputError(f"--frequency {frequency} Hz is not below the 500 Hz Nyquist "
                         "frequency of the 1 kHz loop")
    if reference is not None:
        from ..trajectories import Tabulated

        src = click.core.ParameterSource
        for opt in ("trajectory", "amplitude", "frequency", "distance", "move_time"):
            if ctx.get_parameter_source(opt) not in (src.DEFAULT, None):
                raise InputError(f"--{opt.replace('_', '-')} does not apply with --reference "
                                 "(the file is the reference)")
        try:
            traj = Tabulated.from_file(reference, ref_column, ref_time_column, params=plant)
        except SignalFileError as exc:
            raise InputError(f"--reference {exc}") from None
        except ValueError as exc:
            raise InputError(f"--reference {reference}: {exc}") from None
        if duration is None and traj.t_end <= METRICS_FROM_S:
            raise InputError(f"--reference {reference} ends at {traj.t_end:g} s, not after the "
                             f"{METRICS_FROM_S:g} s start-up the metrics skip; give --duration")
        trajectory = f"reference {reference.name}"
    elif trajectory == "sine":
        traj = Sine(amplitude * 1e-3, frequency, phase=-math.pi / 2,
                    duration=duration or 10.0)
    else:
        traj = HoldMoveHold(distance * 1e-3, move_time, hold_before=1.0, hold_after=2.0)
    if duration is None and traj.t_end > MAX_DURATION_S:
        if reference is not None:
            raise InputError(f"--reference {reference} lasts {traj.t_end:g} s, longer than "
                             f"the {MAX_DURATION_S:g} s this command simulates; give --duration")
        raise InputError(f"--move-time {move_time:g} s makes the run longer than the "
                         f"{MAX_DURATION_S:g} s this command simulates; give --duration")
    try:
        res = simulate(traj, controller=controller, differentiator=differentiator,
                       duration=duration, seed=seed, plant_params=plant, model_params=model,
                       sensor_params=sp, delay=delay, differentiator_options=d_opts,
                       controller_options=ov.get("controller"), metrics_from=METRICS_FROM_S)
    except (ValueError, TypeError, OverflowError) as exc:
        raise InputError(str(exc)) from None
    except MemoryError:
        raise InputError("not enough memory for this run; shorten --duration") from None
    try:
        with atomic_output_dir(out_dir, members=RUN_OUTPUTS, what="--out") as tmp:
            (tmp / "metrics.json").write_text(dumps_strict(
                {"metrics": res.metrics, "config": res.config,
                 "estimator_fault": res.estimator_fault}, indent=2) + "\n")
            _write_csv(tmp / "timeseries.csv", res)
            res.plot(tmp / "run.png", title=f"{trajectory}, {controller}, {differentiator}")
    except OSError as exc:
        raise InputError(f"--out {out_dir}: cannot write there ({exc.strerror or exc}); "
                         f"{_left_as_it_was(out_dir)}") from None
    except KeyboardInterrupt:
        click.echo(f"interrupted; {_left_as_it_was(out_dir)}", err=True)
        raise SystemExit(130) from None
    con = console()
    for k, v in res.metrics.items():
        con.print(f"  {k:26s} {v}")
    con.print(f"wrote {out_dir / 'metrics.json'}, {out_dir / 'timeseries.csv'}, "
              f"{out_dir / 'run.png'}")
    if res.metrics["diverged"]:
        click.echo(f"DIVERGED at t = {res.metrics['diverged_at_s']:.4g} s: the loop left the "
                   "stroke, hit an end stop or produced non-finite values; error measures "
                   "cover only the ticks before (None if none in the window); exit status "
                   f"{EXIT_DIVERGED}", err=True)
        raise SystemExit(EXIT_DIVERGED)
    _exit_on_estimator_fault(res)


def _exit_on_estimator_fault(res) -> None:
    """Exit with the diverged status if an estimate left the bench's physical range (the
    loop may have stayed within the stroke: the estimator, not the loop, failed)."""
    if res.metrics.get("estimator_fault"):
        click.echo(f"ESTIMATOR FAULT: {res.estimator_fault}; the outputs are written; exit "
                   f"status {EXIT_DIVERGED}", err=True)
        raise SystemExit(EXIT_DIVERGED)


def _left_as_it_was(out_dir: Path) -> str:
    if (out_dir / "metrics.json").exists():
        return f"{out_dir} still holds the previous complete run (nothing of this run written)"
    return f"nothing was written to {out_dir}"


def _write_csv(path: Path, res) -> None:
    import numpy as np

    d = res.to_dict()
    units = dict(res.UNITS)
    for k, v in res.estimates.items():  # the law's on-line estimates (adaptive_robust)
        d[k] = v
        units[k] = res.estimate_units.get(k, "-")
    header = ",".join(f"{k} [{units[k]}]" for k in d)
    np.savetxt(path, np.column_stack(list(d.values())), delimiter=",", header=header,
               comments="", fmt="%.9g")

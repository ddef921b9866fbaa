"""``ehservo excite``: write the identification experiment's reference (columns t [s], y [m])."""

from __future__ import annotations

import math
from pathlib import Path

import click

from ..io import SignalFileError, write_columns
from ._common import InputError, console

__all__ = ["excite"]


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--out", "out_path", type=click.Path(path_type=Path), required=True,
              help="Plan file (CSV; .tsv tab-separated, .parquet Parquet): columns t [s], "
                   "y [m]. Follow it with `ehservo run --reference FILE` or a real bench's "
                   "loop, log t, u, y, p1, p2, then `ehservo identify`.")
@click.option("--params", "params_path", type=click.Path(path_type=Path), default=None,
              help="TOML file with a [plant] table (BenchParams fields, SI): the bench as far "
                   "as it is known (stroke, areas, valve, a guess of the bulk modulus).")
@click.option("--f-fraction", type=float, default=0.3, show_default=True,
              help="Highest chirp frequency, fraction of the hydraulic natural frequency.")
@click.option("--margin", type=float, default=20.0, show_default=True,
              help="Distance kept from each end of the stroke [mm].")
@click.option("--force", is_flag=True, help="Overwrite an existing --out file.")
def excite(out_path, params_path, f_fraction, margin, force):
    """Write an identification experiment: slow and fast ramps both ways, holds at several
    positions, a chirp up to --f-fraction of the hydraulic frequency (what each segment is
    for is printed). Exit status 2 on bad input, with nothing written."""
    from ..identify import experiment
    from ..plant import BenchParams
    from .run import _apply, _load_overrides

    ov = _load_overrides(params_path)
    extra = set(ov) - {"plant"}
    if extra:
        raise InputError(f"--params {params_path}: excite reads only [plant], got "
                         f"{sorted(extra)}")
    plant = _apply(BenchParams(), ov.get("plant", {}), f"--params {params_path} [plant]")
    half_mm = 0.5e3 * plant.l
    if not (math.isfinite(margin) and 0.0 <= margin <= half_mm):  # in the flag's unit, mm
        raise InputError(f"--margin must be a finite distance in [0, {half_mm:g}] mm (half "
                         f"the stroke l = {plant.l:g} m), got {margin:g} mm")
    try:
        plan = experiment(plant, f_fraction=f_fraction, margin=margin * 1e-3)
    except ValueError as exc:
        msg = str(exc).replace("f_fraction", "--f-fraction")
        if "chirp_amplitude" in msg:  # no flag of its own: the margin left too little stroke
            msg += f" (--margin {margin:g} mm leaves too little of the stroke: lower it)"
        elif "slow_speed" in msg or "f_start" in msg:  # options without a flag
            name = "slow_speed" if "slow_speed" in msg else "f_start"
            msg += (f" ({name} has no flag: the bench of --params is outside the plan's "
                    f"defaults; call ehservo.identify.experiment(params, {name}=...) from "
                    "Python)")
        raise InputError(msg) from None
    try:
        write_columns(out_path, plan.to_columns(), force=force, what="--out")
    except SignalFileError as exc:
        raise InputError(str(exc)) from None
    con = console()
    con.print(plan.describe())
    con.print(f"wrote {out_path} ({plan.t.size} samples, {plan.t_end:.1f} s)")

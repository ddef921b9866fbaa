"""``ehservo identify``: a bench's parameters from a log (ehservo.identify.fit)."""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

import click

from ..io import SignalFileError, read_toml
from ..io.atomic import OutputPathError, check_output_dir
from ._common import InputError, console

__all__ = ["identify"]


def _read_known(path: Path) -> dict:
    from ..plant import BenchParams

    try:
        doc = read_toml(path)
    except SignalFileError as exc:
        raise InputError(f"--known {exc}") from None
    if isinstance(doc.get("plant"), dict):
        extra = sorted(set(doc) - {"plant"})
        if extra:  # else 'plant' itself was reported as an unknown key
            raise InputError(f"--known {path}: unknown key(s) {extra} beside the [plant] "
                             "table (only [plant] is read: BenchParams fields)")
        doc = doc["plant"]
    names = {f.name for f in fields(BenchParams)}
    bad = sorted(set(doc) - names)
    if bad:
        raise InputError(f"--known {path}: unknown key(s) {bad} (BenchParams fields, at the "
                         "top level or in a [plant] table)")
    try:
        BenchParams(**doc)
    except (ValueError, TypeError) as exc:
        raise InputError(f"--known {path}: {exc}") from None
    return doc


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.argument("log", type=click.Path(path_type=Path))
@click.option("--known", "known_path", type=click.Path(path_type=Path), required=True,
              help="TOML of what is known of the bench (BenchParams fields, SI: S, "
                   "area_ratio, l, M, pP, pT, V_D, n_valves, hysteresis...), top level or "
                   "[plant].")
@click.option("--out", "out_dir", type=click.Path(path_type=Path), required=True,
              help="Output folder: bench.toml ([plant], for ehservo run --params), report.md, "
                   "fit.png; replaced together.")
@click.option("--t", "c_t", default="t", show_default=True, help="Time column [s].")
@click.option("--u", "c_u", default="u", show_default=True,
              help="Valve input column [fraction of rated input].")
@click.option("--y", "c_y", default="y", show_default=True, help="Position column [m].")
@click.option("--p1", "c_p1", default="p1", show_default=True,
              help="Chamber-1 pressure column [Pa, absolute].")
@click.option("--p2", "c_p2", default="p2", show_default=True,
              help="Chamber-2 pressure column [Pa, absolute].")
@click.option("--fit", "fit_names", default=None,
              help="Comma-separated parameters to estimate (default: R, null_bias, K_c0, "
                   "beta, F_C, F_S, b).")
def identify(log, known_path, out_dir, c_t, c_u, c_y, c_p1, c_p2, fit_names):
    """Identify a bench from LOG (CSV, TSV or Parquet with t, u, y, p1, p2 columns):
    equation-error start, output-error refinement; 95 % intervals and a held-out
    validation score in report.md. Exit status 2 on bad input, with nothing written."""
    from ..identify import FITTABLE, fit
    from ..io import load_signal

    known = _read_known(known_path)
    names = FITTABLE if fit_names is None else tuple(n.strip() for n in fit_names.split(","))
    bad = [n for n in names if n not in FITTABLE]
    if bad:
        raise InputError(f"--fit: unknown parameter(s) {bad}; choose among {list(FITTABLE)}")
    try:
        check_output_dir(out_dir, what="--out")
    except OutputPathError as exc:
        raise InputError(str(exc)) from None
    cols = {}
    flags = {"t": "--t", "u": "--u", "y": "--y", "p1": "--p1", "p2": "--p2"}
    for key, col in (("u", c_u), ("y", c_y), ("p1", c_p1), ("p2", c_p2)):
        try:
            sig = load_signal(log, col, c_t, min_samples=2000)
        except SignalFileError as exc:
            raise InputError(f"LOG {exc}") from None
        cols["t"], cols[key] = sig.t, sig.x
    try:
        res = fit(cols, known, fit=names)
    except ValueError as exc:
        msg = str(exc)
        if msg.startswith("fit "):  # the --fit list, not the log
            raise InputError(f"--fit: {msg}") from None
        for key, flag in flags.items():
            col = {"t": c_t, "u": c_u, "y": c_y, "p1": c_p1, "p2": c_p2}[key]
            msg = msg.replace(f"column {key!r}", f"column {col!r} ({flag})")
        raise InputError(f"LOG {log}: {msg}") from None
    try:
        res.write(out_dir)
    except (OSError, OutputPathError) as exc:
        raise InputError(f"--out {out_dir}: cannot write there ({exc})") from None
    con = console()
    for k, v in res.estimates.items():
        lo, hi = res.intervals[k]
        con.print(f"  {k:10s} {v:.6g}  95 % [{lo:.6g}, {hi:.6g}] {res.UNITS[k]}")
    con.print(f"  held-out position score {res.validation['score']:.3g} (RMS error / noise)")
    con.print(f"wrote {out_dir / 'bench.toml'}, {out_dir / 'report.md'}, {out_dir / 'fit.png'}")

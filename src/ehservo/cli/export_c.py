"""``ehservo export-c``: write a differentiator or a control law as dependency-free C99."""

from __future__ import annotations

import shlex
from pathlib import Path

import click

from ..export import EXPORT_CONTROLLERS, EXPORT_METHODS, LAW_INPUTS, export_c
from ..io.atomic import OutputPathError
from ._common import DT_RANGE, InputError, console, differentiator_options
from .diff import _parse_opts

#: what --L bounds (the messages of differentiator_options)
_L_BOUND = "|f^(order+1)| of the signal (use --method ard if it is unknown)"

__all__ = ["export_c_command"]


def _lists(opts: dict) -> dict:
    """``-O gains=1.1,1.5,2`` -> a tuple of floats (other values unchanged)."""
    out = {}
    for k, v in opts.items():
        if isinstance(v, str) and "," in v:
            try:
                v = tuple(float(x) for x in v.split(","))
            except ValueError:
                raise InputError(f"-O {k}={v}: expected numbers separated by commas") from None
        out[k] = v
    return out


@click.command("export-c", context_settings={"help_option_names": ["-h", "--help"]})
@click.option("-m", "--method", type=click.Choice(list(EXPORT_METHODS), case_sensitive=False),
              help="Differentiator to export (the registered methods that have a C template).")
@click.option("-c", "--controller", type=click.Choice(list(EXPORT_CONTROLLERS),
                                                        case_sensitive=False),
              help="Control law to export (the registered controllers that have a C "
                   "template).")
@click.option("--dt", type=click.FloatRange(min=0.0, min_open=True), default=None,
              metavar="SECONDS",
              help="Sampling period of the differentiator [s]; default 1e-3 (the paper's "
                   "1 kHz).")
@click.option("--order", type=click.IntRange(min=1), default=None,
              help="Highest derivative (levant, central, kalman); default: the method's own "
                   "(2; 1 for super_twisting).")
@click.option("--L", "lipschitz", type=click.FloatRange(min=0.0, min_open=True),
              metavar="U_PER_S^(ORDER+1)",
              help="Lipschitz constant for levant / super_twisting: bound on |f^(order+1)| "
                   "(m/s^3 for a position in m, order 2). Required by those methods.")
@click.option("-O", "--option", "options", multiple=True, metavar="KEY=VALUE",
              help="Option, repeatable, as in `ehservo diff`: a field of the method (e.g. "
                   "-O tau_m=0.05 for the ARD, -O gains=1.1,1.5,2 for levant, -O q=100 -O "
                   "r=3.3e-11 -O model_order=5 for kalman) or of the "
                   "controller (-O c1=40, -O mode=tracking) or of its design model's "
                   "BenchParams (-O beta=1.2e9), SI units.")
@click.option("--float", "single", is_flag=True,
              help="Single precision (float) instead of double.")
@click.option("-o", "--out", type=click.Path(path_type=Path), required=True, metavar="DIR",
              help="Folder to write (created; its parent must exist).")
@click.option("-f", "--force", is_flag=True,
              help="Replace generated files already in DIR (other files are left alone).")
def export_c_command(method, controller, dt, order, lipschitz, options, single, out, force):
    """Write a differentiator or a control law as dependency-free C99 for a real controller.

    DIR receives ehservo_<name>.h and .c (C99, no dynamic memory, no globals; the
    parameters baked into an initialiser), main.c (a stdin -> stdout filter: one sample per
    line in, the estimates per line out, %.17g; for a law one line of the 11 inputs in, u
    out) and a Makefile (`make -C DIR`).

    Examples:

        ehservo export-c --method ard --dt 1e-3 --out ard_c

        ehservo export-c --controller backstepping -O c1=50 --out bs_c
    """
    con = console()
    if (method is None) == (controller is None):
        raise InputError("give exactly one of --method NAME and --controller NAME")
    opts = _lists(_parse_opts(options))
    if controller is not None and (lipschitz is not None or order is not None
                                   or dt is not None):
        raise InputError("--dt, --L and --order are options of a differentiator (--method), "
                         "not of --controller (a law is a static function of its inputs)")
    if dt is None:
        dt = 1e-3
    if not DT_RANGE[0] <= dt <= DT_RANGE[1]:
        raise InputError(f"--dt {dt:g} s is outside {DT_RANGE[0]:g} .. {DT_RANGE[1]:g} s")
    if method is not None:
        differentiator_options(method, lipschitz, opts, flag="--method", bound=_L_BOUND)
    parts = ["ehservo", "export-c"]
    parts += ["--method", method, "--dt", repr(dt)] if method else ["--controller", controller]
    if order is not None:
        parts += ["--order", str(order)]
    if lipschitz is not None:
        parts += ["--L", repr(lipschitz)]
    for item in options:
        parts += ["-O", item]
    if single:
        parts.append("--float")
    parts += ["--out", str(out)]

    try:
        res = export_c(out, method=method.lower() if method else None,
                       controller=controller.lower() if controller else None, dt=dt,
                       order=order, L=lipschitz, options=opts,
                       precision="float" if single else "double", force=force,
                       command=shlex.join(parts))
    except OutputPathError as exc:  # a ValueError: before the option errors
        raise InputError(str(exc).replace("out ", "--out ", 1)) from None
    except (ValueError, TypeError, NotImplementedError) as exc:
        flag = "--method" if method else "--controller"
        raise InputError(f"{flag} {method or controller}: {exc}") from None
    except (FileExistsError, FileNotFoundError) as exc:
        raise InputError(f"--out {out}: {exc}") from None
    except OSError as exc:
        raise InputError(f"--out {out}: cannot write: {exc}") from None
    for p in res.files:
        con.print(f"wrote {p}")
    if res.kind == "differentiator":
        io = f"one sample per line in, {res.n_out} estimates per line out"
    else:
        io = f"one line of {' '.join(LAW_INPUTS)} in, u out"
    # shell-quoted: the hint is meant to be pasted into a shell (a newline or a glob in
    # --out must not run or expand there)
    con.print(f"build: make -C {shlex.quote(str(out))}   then: "
              f"{shlex.quote(str(Path(out) / res.filter_name))} < in.txt > out.txt ({io})")

"""``ehservo export-fmu``: a differentiator, a law or the bench plant as an FMI co-simulation
unit (FMI 3.0, or 2.0 with ``--fmi-version 2``)."""

from __future__ import annotations

import math
import shlex
from pathlib import Path

import click

from ..export import EXPORT_CONTROLLERS, EXPORT_METHODS
from ..io.atomic import OutputPathError
from ._common import DT_RANGE, InputError, console, differentiator_options
from .diff import _parse_opts
from .export_c import _lists

#: what --L bounds (the messages of differentiator_options)
_L_BOUND = "|f^(order+1)| of the signal (use --method ard if it is unknown)"

__all__ = ["export_fmu_command"]


@click.command("export-fmu", context_settings={"help_option_names": ["-h", "--help"]})
@click.option("-m", "--method", type=click.Choice(list(EXPORT_METHODS), case_sensitive=False),
              help="Differentiator: alone (input y; outputs y_hat, v_hat, a_hat) or, with "
                   "--controller, inside the law.")
@click.option("-c", "--controller", type=click.Choice(list(EXPORT_CONTROLLERS),
                                                        case_sensitive=False),
              help="Control law (inputs y_d, v_d, a_d, j_d, y, p1, p2, pP, pT, plus v_hat, "
                   "a_hat without --method; output u).")
@click.option("--plant", is_flag=True,
              help="The bench plant (input u; outputs y, v, a, p1, p2), RK4 as simulate.")
@click.option("--dt", type=float, default=None, metavar="SECONDS",
              help="Sampling period of the differentiator [s]; default 1e-3.")
@click.option("--order", type=click.IntRange(min=1), default=None,
              help="Highest derivative of the differentiator (default 2, or its own).")
@click.option("--L", "lipschitz", type=click.FloatRange(min=0.0, min_open=True),
              metavar="M_PER_S^(ORDER+1)", help="Lipschitz constant for levant / "
              "super_twisting.")
@click.option("-O", "--option", "options", multiple=True, metavar="KEY=VALUE",
              help="Option of the controller (with --controller) or of the method / plant "
                   "(BenchParams fields with --plant), SI units, repeatable.")
@click.option("-M", "--method-option", "method_options", multiple=True, metavar="KEY=VALUE",
              help="Option of the differentiator inside a --controller FMU, repeatable.")
@click.option("--fmi-version", type=click.Choice(["2", "3"]), default="3", show_default=True,
              help="FMI version of the FMU.")
@click.option("--y0", type=float, default=0.0, metavar="METRES",
              help="The plant's initial position [m] (at rest); an FMU parameter.")
@click.option("-o", "--out", type=click.Path(path_type=Path), required=True, metavar="DIR",
              help="Folder to write <name>.fmu into (created; its parent must exist).")
@click.option("-f", "--force", is_flag=True, help="Replace an existing <name>.fmu.")
def export_fmu_command(method, controller, plant, dt, order, lipschitz, options,
                       method_options, fmi_version, y0, out, force):
    """Write a co-simulation FMU: its C sources and a binary for this platform built now.

    Examples:

        ehservo export-fmu --method ard --out fmus

        ehservo export-fmu --controller backstepping --method ard --out fmus

        ehservo export-fmu --plant --fmi-version 2 --out fmus
    """
    import importlib.util

    from ..export.fmu import export_fmu
    from ..plant import BenchParams

    con = console()
    if importlib.util.find_spec("fmpy") is None:  # the fmu extra, as sweep names its own
        raise InputError('ehservo export-fmu needs the fmu extra (missing: fmpy, whose FMI '
                         'headers the FMU is built against); install it with: '
                         'pip install "ehservo[fmu]"')
    if plant and (method or controller):
        raise InputError("--plant is an FMU of its own: give it without --method and "
                         "--controller")
    if not (plant or method or controller):
        raise InputError("give --method NAME, --controller NAME (optionally with --method) "
                         "or --plant")
    if dt is not None and method is None:
        raise InputError("--dt is the differentiator's sampling period: it needs --method")
    for flag, val in (("--order", order), ("--L", lipschitz)):
        if val is not None and method is None:  # else silently left out of the FMU
            raise InputError(f"{flag} is an option of the differentiator: it needs --method")
    if dt is None:
        dt = 1e-3
    if not (math.isfinite(dt) and DT_RANGE[0] <= dt <= DT_RANGE[1]):
        raise InputError(f"--dt {dt:g} s is outside {DT_RANGE[0]:g} .. {DT_RANGE[1]:g} s")
    if not math.isfinite(y0):
        raise InputError(f"--y0 {y0!r}: not a finite position")
    opts = _lists(_parse_opts(options))
    mopts = _lists(_parse_opts(method_options))
    if method_options and controller is None:
        raise InputError("--method-option is for the differentiator inside a --controller "
                         "FMU; use -O for a --method FMU")
    if method_options and method is None:
        raise InputError("--method-option sets the differentiator inside the law: it needs "
                         "--method (without it the law takes v_hat, a_hat as inputs)")
    if method is not None:
        differentiator_options(method, lipschitz, mopts if controller else opts, flag="--method",
                       bound=_L_BOUND)
    parts = ["ehservo", "export-fmu"]
    if plant:
        parts.append("--plant")
    if controller:
        parts += ["--controller", controller]
    if method:
        parts += ["--method", method, "--dt", repr(dt)]
    for flag, val in (("--order", order), ("--L", lipschitz)):
        if val is not None:
            parts += [flag, repr(val)]
    parts += [x for item in options for x in ("-O", item)]
    parts += [x for item in method_options for x in ("-M", item)]
    parts += ["--fmi-version", fmi_version, "--out", str(out)]
    bench = None
    if plant:
        try:
            bench = BenchParams(**opts) if opts else BenchParams()
        except (TypeError, ValueError) as exc:
            raise InputError(f"--plant -O: {exc}") from None
        opts = {}
    try:
        res = export_fmu(out, method=method.lower() if method else None,
                         controller=controller.lower() if controller else None,
                         plant=bench, dt=dt, order=order, L=lipschitz, options=opts or None,
                         method_options=mopts or None, fmi_version=int(fmi_version), y0=y0,
                         force=force, command=shlex.join(parts))
    except OutputPathError as exc:
        raise InputError(str(exc).replace("out ", "--out ", 1)) from None
    except (ValueError, TypeError, NotImplementedError) as exc:
        flag = "--plant" if plant else (f"--controller {controller}" if controller
                                        else f"--method {method}")
        raise InputError(f"{flag}: {exc}") from None
    except FileExistsError as exc:
        raise InputError(f"--out {out}: {exc}") from None
    except RuntimeError as exc:  # no compiler, no FMPy headers
        raise click.ClickException(str(exc)) from None
    except OSError as exc:
        raise InputError(f"--out {out}: cannot write: {exc}") from None
    con.print(f"wrote {res.path} (FMI {res.fmi_version}.0 co-simulation, {res.kind}; "
              f"{len(res.variables)} variables)")

"""``ehservo diff``: differentiate a recorded signal from a file, optionally comparing methods."""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path

import click
import numpy as np

from ..differentiators import Comparison, get_method, method_names
from ..differentiators import compare as compare_methods
from ..differentiators.comparison import MethodUnavailable, run_method
from ..differentiators.judges import DEFAULT_REF_WINDOW, L_SAFETY
from ..io import SignalFileError, atomic_file, check_output_path, load_signal, write_columns
from . import _diff_long as _long
from ._common import DT_RANGE, InputError, RegistryChoice, console, label
from ._diff_long import compare_long
from ._report import print_comparison

__all__ = ["diff"]

DEFAULT_METHOD = "ard"
_NAMES = ("position", "velocity", "acceleration")


#: -O keys that have their own option (passing them through -O would clash or be overridden)
_RESERVED_OPTS = {"dt": "--dt", "order": "--order", "L": "--L", "x": "INPUT"}
#: highest --order accepted: the output has order + 1 columns per method and --compare tries
#: every lower order of a method that refuses it (an order of 1e8 would hang or exhaust memory);
#: derivatives beyond the 10th of sampled data are rounding noise in float64
MAX_ORDER = 10
#: library argument names -> the flags that set them (messages name the flag)
_ARG_FLAGS = (
    ("missing='fill'", "--fill"),
    ("missing='drop'", "--drop"),
    ("force=True", "--force"),
    ("give L", "give --L"),
    ("(rtol)", "(--dt-tol)"),
)
_ARG_STARTS = {"dt ": "--dt ", "time_scale ": "--time-scale ", "rtol ": "--dt-tol ",
               "sep ": "--sep ", "time_column ": "--time-column ", "column ": "--column "}


def _flags(msg: str) -> str:
    """A library message (naming arguments) reworded with the CLI flags."""
    for arg, flag in _ARG_FLAGS:
        msg = msg.replace(arg, flag)
    for arg, flag in _ARG_STARTS.items():
        if msg.startswith(arg):
            msg = flag + msg[len(arg):]
        msg = msg.replace(": " + arg, ": " + flag)
    return msg


def _parse_opts(items) -> dict:
    """``("k=1.5", "flag=true")`` -> ``{"k": 1.5, "flag": True}`` (numbers, booleans, else text)."""
    out = {}
    for item in items:
        key, sep, val = item.partition("=")
        if not sep or not key.strip():
            raise InputError(f"--option expects KEY=VALUE, got {item!r}")
        key, val = key.strip(), val.strip()
        if key in _RESERVED_OPTS:
            raise InputError(f"--option {item!r}: set {key} with {_RESERVED_OPTS[key]}, not -O")
        if key in out:
            raise InputError(f"--option {key} given twice")
        low = val.lower()
        if low in ("true", "false"):
            out[key.strip()] = low == "true"
            continue
        try:
            out[key.strip()] = int(val)
        except ValueError:
            try:
                num = float(val)
            except ValueError:
                out[key.strip()] = val
            else:
                if not math.isfinite(num):
                    raise InputError(f"--option {item!r}: the value must be a finite number")
                out[key.strip()] = num
    return out


#: input files at least this large [bytes] get :func:`_return_freed_memory`
_LARGE_INPUT = 32 << 20
#: glibc mallopt parameter number of M_MMAP_THRESHOLD, and the threshold set [bytes]
_M_MMAP_THRESHOLD, _MMAP_THRESHOLD = -3, 4 << 20


def _return_freed_memory() -> None:
    """glibc only: serve every allocation of 4 MB or more by its own mmap, so that freeing it
    returns it to the system at once. By default glibc raises that threshold after the first
    large free (up to 32 MB), after which the 4-32 MB temporaries of a long signal (the
    summary window, the writer's blocks in each thread's arena) stay in the heap and add
    about 70 MB to the peak RSS of a 1e7-row file. Elsewhere (musl, macOS) nothing changes."""
    import ctypes
    import platform

    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        return
    try:
        ctypes.CDLL(None).mallopt(_M_MMAP_THRESHOLD, _MMAP_THRESHOLD)
    except (OSError, AttributeError):  # pragma: no cover - a libc without mallopt
        pass


def _derivative_name(j: int) -> str:
    return _NAMES[j] if j < len(_NAMES) else f"derivative {j}"


@click.command(context_settings={"help_option_names": ["-h", "--help"]})
@click.argument("input_path", metavar="INPUT", type=click.Path(path_type=Path))
@click.option(
    "-c",
    "--column",
    required=True,
    metavar="NAME",
    help="Column holding the position signal (any unit U; --unit labels it).",
)
@click.option(
    "-t",
    "--time-column",
    metavar="NAME",
    help="Column holding the sample times, in seconds (times --time-scale). Must be "
    "strictly increasing and evenly spaced (see --dt-tol). Exclusive with --dt.",
)
@click.option(
    "--dt",
    type=click.FloatRange(min=0.0, min_open=True),
    metavar="SECONDS",
    help="Sampling period [s] when the file has no usable time column "
    "(row k is at k*dt). Exclusive with --time-column.",
)
@click.option(
    "--time-scale",
    type=click.FloatRange(min=0.0, min_open=True),
    default=1.0,
    show_default=True,
    metavar="S_PER_UNIT",
    help="Seconds per unit of the time column (e.g. 1e-3 for milliseconds).",
)
@click.option(
    "--dt-tol",
    type=click.FloatRange(min=0.0, min_open=True),
    default=1e-3,
    show_default=True,
    metavar="REL",
    help="Largest tolerated deviation of any time step from the median step, "
    "relative to it; unevenly sampled data beyond it are refused.",
)
@click.option(
    "-m",
    "--method",
    type=RegistryChoice(method_names, get_method),
    default=DEFAULT_METHOD,
    show_default=True,
    help="Differentiation method (ehservo.differentiators.method_names()).",
)
@click.option(
    "--order",
    type=click.IntRange(min=1, max=MAX_ORDER),
    default=2,
    show_default=True,
    help="Highest derivative estimated (2: velocity [U/s] and acceleration [U/s^2]); "
    f"at most {MAX_ORDER}.",
)
@click.option(
    "--L",
    "lipschitz",
    type=click.FloatRange(min=0.0, min_open=True),
    metavar="U_PER_S^(ORDER+1)",
    help="Lipschitz constant for levant / super_twisting: bound on |f^(order+1)| in "
    "U/s^(order+1) (U/s^3 for order 2). Default: estimated as "
    f"{L_SAFETY:g} x max |f^(order+1)| of the Savitzky-Golay reference.",
)
@click.option(
    "-O",
    "--option",
    "options",
    multiple=True,
    metavar="KEY=VALUE",
    help="Extra option passed to the method's class (repeatable), e.g. -O k=2.",
)
@click.option(
    "--compare",
    is_flag=True,
    help="Run every method and print a table of noise, lag against a zero-phase "
    "Savitzky-Golay reference, and integration residual; --out/--plot then "
    "hold all methods.",
)
@click.option(
    "--ref-window",
    type=click.IntRange(min=5),
    default=DEFAULT_REF_WINDOW,
    show_default=True,
    metavar="SAMPLES",
    help="Window of the Savitzky-Golay reference (odd number of samples).",
)
@click.option(
    "-o",
    "--out",
    type=click.Path(path_type=Path),
    metavar="OUT.csv",
    help="Write time [s], the input column and the estimates (.csv comma, "
    ".tsv/.txt tab, .parquet with pyarrow; '-' = CSV on stdout).",
)
@click.option(
    "-p",
    "--plot",
    type=click.Path(path_type=Path),
    metavar="OUT.png",
    help="Save a figure of the signal and estimates (.png, .pdf, .svg, ...).",
)
@click.option("-f", "--force", is_flag=True, help="Overwrite existing --out / --plot files.")
@click.option(
    "-u",
    "--unit",
    metavar="UNIT",
    help="Unit of the column, used only for labels: --unit mm gives headers "
    "'velocity [mm/s]', 'acceleration [mm/s^2]'. Computation is unit-free.",
)
@click.option(
    "--sep",
    metavar="CHAR",
    help="Delimiter of text input: one character or tab, comma, semicolon, pipe, "
    "whitespace. Default: sniffed.",
)
@click.option(
    "--fill",
    is_flag=True,
    help="Fill empty/NaN cells by linear interpolation in time between the nearest "
    "valid samples (the first/last valid value is held at the ends).",
)
@click.option(
    "--drop",
    is_flag=True,
    help="Leave out rows with empty/NaN cells (refused if that leaves a gap in "
    "evenly sampled data).",
)
def diff(
    input_path,
    column,
    time_column,
    dt,
    time_scale,
    dt_tol,
    method,
    order,
    lipschitz,
    options,
    compare,
    ref_window,
    out,
    plot,
    force,
    unit,
    sep,
    fill,
    drop,
):
    """Estimate velocity and acceleration of a recorded signal.

    INPUT is a CSV, tab-separated text or Parquet file with a header line. Only the columns
    named by --column and --time-column are checked; other columns may hold anything.
    Row numbers in messages are 1-based data rows (header excluded), with the file line in
    parentheses. Bad input gives a message and exit status 2; no file is ever overwritten
    without --force.

    Example (the shared actuator logs; the sampling period is not documented, 1 ms assumed):

        ehservo diff log.txt --column Angle --dt 1e-3 --unit counts --compare --plot cmp.png
    """
    con = console()
    if (time_column is None) == (dt is None):
        raise InputError("give exactly one of --time-column NAME and --dt SECONDS")
    ctx = click.get_current_context()
    if dt is not None:
        for name, flag in (("time_scale", "--time-scale"), ("dt_tol", "--dt-tol")):
            if ctx.get_parameter_source(name) == click.core.ParameterSource.COMMANDLINE:
                raise InputError(f"{flag} applies to a --time-column; with --dt it would be "
                                 "ignored")
    if out is not None and str(out) == "":
        raise InputError("--out: empty path; give a file name (or '-' for stdout)")
    if plot is not None and str(plot) == "":
        raise InputError("--plot: empty path; give a file name")
    if fill and drop:
        raise InputError("--fill and --drop exclude each other; choose one")
    if ref_window % 2 == 0:
        raise InputError(f"--ref-window must be odd, got {ref_window}")
    opts = _parse_opts(options)
    to_stdout = out is not None and str(out) == "-"
    try:
        targets = [
            (p, w)
            for p, w in ((None if to_stdout else out, "--out"), (plot, "--plot"))
            if p is not None
        ]
        for p, w in targets:
            check_output_path(p, force=force, what=w)
            if input_path.exists() and p.resolve() == input_path.resolve():
                raise InputError(f"{w} path {p} is the input file; refusing to overwrite it")
        if len(targets) == 2 and targets[0][0].resolve() == targets[1][0].resolve():
            raise InputError("--out and --plot name the same file")
        if plot is not None:
            from ._plot import check_plot_suffix

            if msg := check_plot_suffix(plot):
                raise InputError(msg)
        if input_path.is_file() and input_path.stat().st_size >= _LARGE_INPUT:
            _return_freed_memory()
        sig = load_signal(
            input_path,
            column,
            time_column,
            dt,
            sep=sep,
            missing="fill" if fill else "drop" if drop else "error",
            time_scale=time_scale,
            rtol=dt_tol,
        )
    except SignalFileError as exc:
        raise InputError(_flags(str(exc))) from None
    except ValueError as exc:  # argument checks of load_signal
        raise InputError(f"{input_path}: {_flags(str(exc))}") from None
    except MemoryError:
        raise InputError(f"{input_path}: not enough memory to read it "
                         f"({input_path.stat().st_size / 2**20:.0f} MB)") from None
    lo, hi = DT_RANGE
    if not lo <= sig.dt <= hi:
        src = "--dt" if dt is not None else f"--time-column {time_column!r} x --time-scale"
        raise InputError(f"{sig.path}: sampling period {sig.dt:.3g} s (from {src}) is outside "
                         f"{lo:g} .. {hi:g} s, the range the analysis handles in float64")
    try:
        _analyse_and_write(con, sig, column, time_column, order, method, lipschitz, opts,
                           compare, ref_window, out, plot, force, unit, to_stdout)
    except (ArithmeticError, FloatingPointError) as exc:  # backstop: never a traceback
        raise InputError(f"{sig.path}: the numbers left the float64 range ({exc}); rescale "
                         "the signal or the time base") from None
    except MemoryError:
        raise InputError(f"{sig.path}: not enough memory for {sig.x.size} samples") from None


def _analyse_and_write(con, sig, column, time_column, order, method, lipschitz, opts, compare,
                       ref_window, out, plot, force, unit, to_stdout):
    n = sig.x.size
    if compare and n < ref_window:
        raise InputError(
            f"{sig.path}: --compare needs at least {ref_window} samples (--ref-window) for the "
            f"offline reference; column {column!r} has {n}"
        )
    window_note = None
    if n > _long.SUMMARY_MAX:  # the estimates of every sample; the summary on a bounded window
        try:
            result, done, ref, window_note = compare_long(
                sig, order, method, lipschitz, opts, compare, ref_window, unit)
        except (MethodUnavailable, ValueError) as exc:
            raise InputError(f"{sig.path}: {_flags(str(exc))}") from None
    elif n >= ref_window:
        try:
            result = compare_methods(sig.x, sig.dt, None if compare else [method], order=order,
                                     L=lipschitz, options=opts, ref_window=ref_window,
                                     allow_lower_order=compare, unit=unit, t=sig.t)
        except ValueError as exc:
            raise InputError(f"{sig.path}: {_flags(str(exc))}") from None
    else:  # too short for the reference: the estimates only, no judges

        def l_estimate(o: int) -> float:
            raise ValueError(
                f"too few samples ({n} < --ref-window {ref_window}) to estimate L; give --L"
            )

        try:
            run1 = run_method(method, sig.x, sig.dt, order, L=lipschitz, L_estimate=l_estimate,
                              opts=opts)
        except MethodUnavailable as exc:
            raise InputError(f"{sig.path}: {_flags(str(exc))}") from None
        result = Comparison(x=sig.x, dt=sig.dt, runs=(run1,), ref_window=ref_window,
                            unit=unit, t=sig.t)
    if window_note is None:
        done = result.runs
        ref = result.reference

    cols = {"time [s]": sig.t, label(column, unit): sig.x}
    if sig.filled_rows:
        filled = np.zeros(n)
        filled[np.isin(sig.rows, sig.filled_rows)] = 1.0
        cols["filled"] = filled
    for r in done:
        prefix = f"{r.name} " if compare else ""
        for j in range(r.z.shape[1]):
            cols[label(prefix + _derivative_name(j), unit, j)] = r.z[:, j]
    if compare:
        for j in range(1, min(order, 2) + 1):
            cols[label("reference " + _derivative_name(j), unit, j)] = ref[:, j]

    info = sys.stderr if to_stdout else None
    head = (
        f"{sig.path}: column {column!r}, {n} samples, dt = {sig.dt:.6g} s "
        f"({'from ' + repr(time_column) if time_column else 'given'}), "
        f"duration {sig.t[-1] - sig.t[0]:.6g} s"
    )
    notes = [head]
    if sig.filled_rows:
        notes.append(f"filled {len(sig.filled_rows)} row(s) by linear interpolation in time")
    if sig.dropped_rows:
        notes.append(f"dropped {len(sig.dropped_rows)} row(s) with empty/NaN cells")
    if window_note:
        notes.append(window_note)
    try:
        if out is not None:
            if to_stdout:
                from ..io.writers import write_delimited

                try:
                    sys.stdout.flush()
                    write_delimited(sys.stdout.buffer, list(cols),
                                    [np.asarray(v, dtype=float) for v in cols.values()])
                    sys.stdout.buffer.flush()
                except BrokenPipeError:
                    # the reader stopped early (e.g. `| head`): what it read is what it wanted
                    os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
                    raise SystemExit(0) from None
                except OSError as exc:  # no file here: nothing was "kept intact"
                    raise InputError(f"cannot write --out - (stdout): {exc}") from None
            else:
                write_columns(out, cols, force=force, what="--out")
                notes.append(f"wrote {out}")
        if plot is not None:
            title = f"{sig.path.name}: {column}" + (" - method comparison" if compare else "")
            with atomic_file(plot, force=force, what="--plot") as tmp:
                result.plot(tmp, title=title)
            notes.append(f"wrote {plot}")
    except SignalFileError as exc:
        raise InputError(_flags(str(exc))) from None
    except OSError as exc:
        raise InputError(f"cannot write output: {exc}; no output file was changed (outputs "
                         "are written to a temporary file and renamed when complete)") from None

    if info is not None:
        for line in notes:
            print(line, file=info)
        return
    print_comparison(
        con, result, "Method comparison (no ground truth)" if compare else "Estimate summary"
    )
    for line in notes:
        con.print(line)

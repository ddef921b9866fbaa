"""Read one sampled signal (and its time base) from a data file, with strict checks."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..checks import check_dt, check_positive
from ._table import ConsecutiveLines, parse_numeric, read_columns, where
from .errors import SignalFileError

__all__ = ["MISSING_POLICIES", "Signal", "load_signal", "read_signal"]

#: what to do with empty / NaN cells in the columns read
MISSING_POLICIES = ("error", "fill", "drop")
_MAX_LISTED = 10


@dataclass(frozen=True)
class Signal:
    """A signal read from a file, sampled at a constant period.

    Attributes
    ----------
    t : numpy.ndarray, shape (N,)
        Sample times [s] (from the time column times ``time_scale``, or ``row * dt`` with the
        first data row at 0 s).
    x : numpy.ndarray, shape (N,)
        Samples of the column, in the file's unit.
    dt : float
        Sampling period [s]: ``dt`` as given, or the mean step of the time column.
    rows : numpy.ndarray of int or ConsecutiveLines, shape (N,)
        1-based data-row number of each sample in the file: an array when rows were
        dropped, else ``ConsecutiveLines(1, N)`` (``rows[k] == k + 1``; indexable like an
        array, ``numpy.asarray(rows)`` gives the int array), so that a long signal costs
        no N-element index array.
    path : Path
        The file read.
    column : str
        Name of the signal's column.
    time_column : str or None
        Name of the time column (None: times from ``dt``).
    columns : tuple of str
        All column names of the file.
    filled_rows : tuple of int
        1-based data rows whose missing cells were interpolated.
    dropped_rows : tuple of int
        1-based data rows that were left out.
    """

    t: np.ndarray
    x: np.ndarray
    dt: float
    rows: np.ndarray
    path: Path
    column: str
    time_column: str | None
    columns: tuple[str, ...]
    filled_rows: tuple[int, ...] = ()
    dropped_rows: tuple[int, ...] = ()


def _list_rows(idx, lines) -> str:
    """``'row 3 (line 4), rows 7-9 (lines 8-10)'`` for 0-based data-row indices ``idx``."""
    idx = [int(i) for i in idx]
    runs: list[tuple[int, int]] = []
    for i in idx:
        if runs and i == runs[-1][1] + 1:
            runs[-1] = (runs[-1][0], i)
        else:
            runs.append((i, i))
    parts = []
    for a, b in runs[:_MAX_LISTED]:
        if a == b:
            parts.append(where(a, lines))
        elif lines is None:
            parts.append(f"rows {a + 1}-{b + 1}")
        else:
            parts.append(f"rows {a + 1}-{b + 1} (lines {int(lines[a])}-{int(lines[b])})")
    if len(runs) > _MAX_LISTED:
        parts.append(f"... ({len(idx)} rows in all)")
    return ", ".join(parts)


def _fill_time(t: np.ndarray, miss: np.ndarray) -> np.ndarray:
    """Linear interpolation of missing times in the row index; linear extrapolation at the ends
    with the median step."""
    k = np.arange(t.size, dtype=float)
    ok = ~miss
    out = t.copy()
    out[miss] = np.interp(k[miss], k[ok], t[ok])
    step = float(np.median(np.diff(t[ok]) / np.diff(k[ok])))
    first, last = np.flatnonzero(ok)[[0, -1]]
    out[:first] = t[first] - step * (first - k[:first])
    out[last + 1 :] = t[last] + step * (k[last + 1 :] - last)
    return out


class _Rows:
    """Data-row index of sample k (0-based): ``k`` itself, or ``kept[k]`` after dropping
    rows (no index array is built for the common case of nothing dropped)."""

    def __init__(self, kept=None):
        self.kept = kept

    def __getitem__(self, k):
        return int(k) if self.kept is None else int(self.kept[k])


def _check_time(path, name, t, rows_idx, lines, rtol, dropped) -> float:
    """Strictly increasing and evenly spaced (within ``rtol`` of the median step); return the
    mean step [s]. Works in place on one array of steps (memory: large files)."""
    steps = np.diff(t)
    bad = np.flatnonzero(~(steps > 0.0))
    if bad.size:
        k = bad[0] + 1
        raise SignalFileError(
            f"{path}: time column {name!r} is not strictly increasing: "
            f"{where(rows_idx[k], lines)} has {t[k]:.9g} s after {t[k - 1]:.9g} s at "
            f"{where(rows_idx[k - 1], lines)} ({bad.size} such step(s))"
        )
    # the median in place (np.median would copy), then the steps again, then |step - h|
    m = steps.size
    kth = [m // 2] if m % 2 else [m // 2 - 1, m // 2]
    steps.partition(kth)
    h = float(np.mean(steps[kth]))
    dev = np.subtract(t[1:], t[:-1], out=steps)
    dev -= h
    np.abs(dev, out=dev)
    del steps
    k = int(np.argmax(dev))
    if dev[k] > rtol * h:
        n_off = int(np.count_nonzero(dev > rtol * h))
        step_k = t[k + 1] - t[k]
        hint = (
            " (rows were dropped for missing values: use fill instead of drop to keep the "
            "sampling even)"
            if dropped
            else ""
        )
        raise SignalFileError(
            f"{path}: time column {name!r} is unevenly sampled: the step into "
            f"{where(rows_idx[k + 1], lines)} is {step_k:.6g} s against a median step of "
            f"{h:.6g} s (deviation {dev[k]:.3g} s = {dev[k] / h:.2%}, tolerance "
            f"{rtol:.3g} of the median; {n_off} step(s) outside it){hint}. The differentiators "
            "need a constant sampling period: resample the data first, or loosen the tolerance "
            "(rtol) if the jitter is harmless"
        )
    return float((t[-1] - t[0]) / (t.size - 1))


def load_signal(
    path,
    column: str,
    time_column: str | None = None,
    dt: float | None = None,
    *,
    sep: str | None = None,
    missing: str = "error",
    time_scale: float = 1.0,
    rtol: float = 1e-3,
    min_samples: int = 2,
) -> Signal:
    """Read ``column`` (and its time base) from a CSV, tab-separated or Parquet file.

    Exactly one of ``time_column`` and ``dt`` must be given. Only the requested columns are
    checked; the others may hold anything.

    Parameters
    ----------
    path : str or Path
        The data file: delimited text with a header line (delimiter sniffed unless ``sep``),
        or Parquet (needs pyarrow).
    column : str
        Name of the signal column (any unit U; SI recommended, e.g. m or rad).
    time_column : str, optional
        Name of the time column; its values times ``time_scale`` are seconds. It must be
        strictly increasing and evenly spaced to within ``rtol`` of its median step (the
        differentiators assume a constant period; uneven data is refused, never treated
        as uniform).
    dt : float, optional
        Sampling period [s] if the file has no usable time column: row ``k`` (0-based)
        is at ``k * dt``.
    sep : str, optional
        Delimiter for text files: one character, or ``"tab"``, ``"comma"``, ``"semicolon"``,
        ``"pipe"``, ``"whitespace"``. Default: sniffed from the first lines.
    missing : {"error", "fill", "drop"}
        Empty or NaN cells in the columns read: ``"error"`` refuses them (naming the rows);
        ``"fill"`` interpolates linearly in time between the nearest valid samples (holding
        the first/last valid value at the ends; missing times are interpolated linearly in
        the row index); ``"drop"`` leaves those rows out (refused when that opens a gap in an
        evenly sampled record, i.e. anywhere but at its ends).
    time_scale : float
        Seconds per unit of the time column (e.g. 1e-3 for milliseconds). Default 1.
    rtol : float
        Tolerated deviation of any time step from the median step, relative. Default 1e-3.
    min_samples : int
        Fewest samples accepted (at least 2). Default 2.

    Returns
    -------
    Signal

    Raises
    ------
    SignalFileError
        With a message naming the file, column and 1-based data row (and file line) for:
        a missing file, a directory, an empty file or one without data rows, a missing or
        misspelt column (the columns present are listed, the closest suggested), a
        non-numeric or infinite value, empty/NaN cells (under ``missing="error"``), a time
        column that is not strictly increasing or not evenly sampled, too few samples.
    ValueError
        On inconsistent arguments (both or neither of ``time_column``/``dt``, bad ``dt``).
    TypeError
        If ``column``, ``time_column`` or ``sep`` is not a str (naming it).
    """
    for arg, val in (("column", column), ("time_column", time_column), ("sep", sep)):
        if not (isinstance(val, str) or (val is None and arg != "column")):
            what = "a delimiter" if arg == "sep" else "a column name"
            raise TypeError(f"{arg} must be a str ({what}), got {type(val).__name__} {val!r}")
    if (time_column is None) == (dt is None):
        raise ValueError("give exactly one of time_column (a column name) and dt (seconds)")
    if missing not in MISSING_POLICIES:
        raise ValueError(f"missing must be one of {MISSING_POLICIES}, got {missing!r}")
    if dt is not None:
        dt = check_dt(dt)
    time_scale = check_positive("time_scale", time_scale)
    rtol = check_positive("rtol", rtol)
    min_samples = max(2, int(min_samples))
    if time_column is not None and time_column == column:
        raise ValueError(f"the time column and the signal column are the same ({column!r})")

    names = [column] if time_column is None else [time_column, column]
    raw = read_columns(path, names, sep=sep)
    path, lines = raw.path, raw.lines
    x, x_miss = parse_numeric(raw, column)
    if time_column is not None:
        t_file, t_miss = parse_numeric(raw, time_column)
    else:
        t_file, t_miss = None, np.zeros(x.size, dtype=bool)
    any_miss = x_miss | t_miss
    rows_idx = _Rows()
    filled: tuple[int, ...] = ()
    dropped: tuple[int, ...] = ()

    if any_miss.any():
        bad = np.flatnonzero(any_miss)
        which = " and ".join(
            repr(n) for n, m in ((time_column, t_miss), (column, x_miss)) if n and m.any()
        )
        if missing == "error":
            raise SignalFileError(
                f"{path}: column {which} has {bad.size} empty or NaN cell(s) at "
                f"{_list_rows(bad, lines)}. Fill them (missing='fill': linear "
                "interpolation in time between the nearest valid samples) or leave those rows "
                "out (missing='drop')"
            )
        if (~any_miss).sum() < 2:
            raise SignalFileError(
                f"{path}: column {which} has fewer than 2 valid values; nothing to fill from"
            )
        if missing == "fill":
            if t_file is not None and t_miss.any():
                t_file = _fill_time(t_file, t_miss)
            filled = tuple(int(i) + 1 for i in bad)
        else:
            keep = ~any_miss
            kept = np.flatnonzero(keep)
            interior = bad[(bad > kept[0]) & (bad < kept[-1])]
            if time_column is None and interior.size:
                raise SignalFileError(
                    f"{path}: dropping the rows with empty or NaN cells in {which} would leave "
                    f"gaps in a record sampled every dt = {dt:g} s (interior rows "
                    f"{_list_rows(interior, lines)}); use missing='fill' instead"
                )
            dropped = tuple(int(i) + 1 for i in bad)
            x, rows_idx = x[keep], _Rows(kept)
            t_file = t_file[keep] if t_file is not None else None
            x_miss = x_miss[keep]

    n = x.size
    if n < min_samples:
        raise SignalFileError(
            f"{path}: column {column!r} has {n} usable sample(s); at least {min_samples} are needed"
        )
    if t_file is not None:
        t = t_file  # our own array: scaled in place (no second N-sample copy)
        del t_file
        if time_scale != 1.0:
            t *= time_scale
        dt_est = _check_time(path, time_column, t, rows_idx, lines, rtol, bool(dropped))
    else:
        t = (np.arange(n, dtype=float) if rows_idx.kept is None else rows_idx.kept) * dt
        dt_est = dt
    if filled and x_miss.any():
        ok = ~x_miss
        x = x.copy()
        x[x_miss] = np.interp(t[x_miss], t[ok], x[ok])
    del x_miss, t_miss, any_miss  # before the row numbers are built (peak memory)
    if not math.isfinite(dt_est) or dt_est <= 0:  # pragma: no cover - guarded by the checks
        raise SignalFileError(f"{path}: could not establish a sampling period")
    return Signal(
        t=t,
        x=x,
        dt=dt_est,
        rows=(ConsecutiveLines(1, n) if rows_idx.kept is None else rows_idx.kept + 1),
        path=path,
        column=column,
        time_column=time_column,
        columns=raw.columns,
        filled_rows=filled,
        dropped_rows=dropped,
    )


def read_signal(
    path, column: str, time_column: str | None = None, dt: float | None = None, **kwargs
) -> tuple[np.ndarray, np.ndarray]:
    """Read a sampled signal from a file; see :func:`load_signal` for the checks.

    Parameters
    ----------
    path : str or Path
        CSV, tab-separated text or Parquet file with a header.
    column : str
        Signal column (unit U).
    time_column : str, optional
        Time column [s, or units of ``time_scale`` s]; exclusive with ``dt``.
    dt : float, optional
        Sampling period [s] when there is no time column.
    **kwargs
        ``sep``, ``missing``, ``time_scale``, ``rtol``, ``min_samples`` of :func:`load_signal`.

    Returns
    -------
    t : numpy.ndarray, shape (N,)
        Sample times [s], evenly spaced.
    x : numpy.ndarray, shape (N,)
        Samples [U]; pass them with ``dt = t[1] - t[0]`` to :func:`ehservo.differentiate`.

    Raises
    ------
    SignalFileError
        See :func:`load_signal`.

    Examples
    --------
    >>> from ehservo import differentiate
    >>> t, x = read_signal("log.txt", "Angle", dt=1e-3)            # doctest: +SKIP
    >>> z = differentiate(x, 1e-3, method="central")               # doctest: +SKIP
    """
    sig = load_signal(path, column, time_column, dt, **kwargs)
    return sig.t, sig.x

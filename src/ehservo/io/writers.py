"""Write result columns to CSV / tab-separated text / Parquet without ever clobbering by
accident: existing files are refused unless ``force``, and the file appears atomically."""

from __future__ import annotations

import collections
import concurrent.futures
import csv
import io
import json
import math
import os
from pathlib import Path

import numpy as np

from .atomic import atomic_file, check_output_file
from .errors import SignalFileError

__all__ = ["check_output_path", "dumps_strict", "write_columns"]

_TAB_SUFFIXES = (".tsv", ".tab", ".txt")
_PARQUET_SUFFIXES = (".parquet", ".pq")


def check_output_path(path, *, force: bool = False, what: str = "output") -> Path:
    """Check that ``path`` can be written as a new file (or replace a regular file with
    ``force``); see :func:`ehservo.io.atomic.check_output_file`.

    Parameters
    ----------
    path : str or Path
        File to be written (a symlink is followed to the regular file it names).
    force : bool
        Allow replacing an existing *regular* file (never a directory, FIFO, device, socket).
    what : str
        Word used in messages (e.g. ``"plot"``).

    Returns
    -------
    Path
        The file that will be replaced (the symlink's target for a symlink).

    Raises
    ------
    OutputPathError
        (a :class:`SignalFileError`) If ``path`` is not a regular file, exists and ``force``
        is False, is a dangling symlink, or its directory does not exist.
    """
    return check_output_file(path, force=force, what=what)


def write_columns(path, columns: dict, *, force: bool = False, what: str = "output") -> Path:
    """Write equal-length 1-D arrays as named columns.

    The format follows the suffix: ``.tsv``/``.tab``/``.txt`` tab-separated, ``.parquet``/``.pq``
    Parquet (needs pyarrow), anything else comma-separated (:func:`write_delimited`: 12
    significant digits, in blocks, with pyarrow's CSV writer when it is installed). The data
    go to a temporary file in the same directory which then replaces ``path`` in one step
    (:func:`ehservo.io.atomic.atomic_file`), so an error never leaves a half-written or
    clobbered file; only a regular file is ever replaced (a symlink is followed to one), a
    new file gets the umask's mode, a replaced one keeps its mode.

    Parameters
    ----------
    path : str or Path
        Output file.
    columns : dict
        Header text -> array of shape (N,) (units belong in the header, e.g.
        ``"velocity [m/s]"``).
    force : bool
        Overwrite an existing regular file.
    what : str
        Name of the output in messages (e.g. ``"--out"``).

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    SignalFileError
        See :func:`check_output_path`; also on unequal column lengths or Parquet without
        pyarrow.
    """
    check_output_path(path, force=force, what=what)
    path = Path(path)
    names = list(columns)
    # a strided column (a view of one column of an (N, k) array) is written as it is: no copy
    data = [np.asarray(columns[k], dtype=float) for k in names]
    data = [d if d.ndim == 1 else d.reshape(-1) for d in data]
    if len({d.size for d in data}) > 1:
        raise SignalFileError(f"{path}: columns to write have different lengths")
    suffix = path.suffix.lower()
    if suffix in _PARQUET_SUFFIXES:
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            raise SignalFileError(f"{path}: writing Parquet needs the package pyarrow "
                                  '(pip install "ehservo[parquet]")') from None
    with atomic_file(path, force=force, what=what) as tmp:
        if suffix in _PARQUET_SUFFIXES:
            pq.write_table(pa.table(dict(zip(names, data, strict=True))), tmp)
        else:
            delim = "\t" if suffix in _TAB_SUFFIXES else ","
            with open(tmp, "wb") as fh:
                write_delimited(fh, names, data, delim)
    return path


#: rows formatted per block by :func:`write_delimited` (bounds its memory: a few MB per column)
WRITE_BLOCK = 1 << 16
#: significant digits of the numbers written
DIGITS = 12


#: 10**|k| for k = -22 .. 22 (index k + 22): the powers of ten that are exact doubles
_EXACT = np.array([float(10**abs(k)) for k in range(-22, 23)])


def round_significant(v: np.ndarray, digits: int = DIGITS) -> np.ndarray:
    """``v`` rounded to ``digits`` significant decimal digits, so that the shortest repr of each
    value has at most ``digits`` digits (what ``"%.12g"`` prints, to the last digit but for
    ties of the binary value).

    The scaled value ``rint(v * 10**k)`` is an exact integer and ``10**|k|`` an exact double
    (``|k| <= 22``), so the one division (or multiplication) is correctly rounded: the nearest
    double to the decimal. Values outside that range of exponents (``|v| < 1e-11`` or
    ``>= 1e34``) go through ``"%.12g"`` itself (slower, but the written numbers do not depend
    on which writer formats them); zeros and non-finite values are left as they are.

    Parameters
    ----------
    v : numpy.ndarray, shape (N,)
        float64 values (any unit).
    digits : int
        Significant digits, 1..15.

    Returns
    -------
    numpy.ndarray, shape (N,)
        A new float64 array.
    """
    v = np.asarray(v, dtype=np.float64)
    # in place on a few arrays (this runs on every value written: fewer passes, less memory)
    k = np.abs(v)
    ok = np.isfinite(k)
    ok &= k > 0
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        np.log10(k, out=k)  # -inf, nan or inf where not ok: masked out below
        np.floor(k, out=k)
        np.subtract(digits - 1, k, out=k)  # decimals kept: v * 10**k has `digits` digits
        ok &= (k >= -22) & (k <= 22)
        np.clip(k, -22, 22, out=k)
        k[~ok] = 0  # (nan would not index)
        pos = k >= 0
        idx = k.astype(np.intp)
        idx += 22
        s = _EXACT[idx]  # 10**|k|, exact
        del idx
        if pos.all():
            out = np.multiply(v, s)
            np.rint(out, out=out)
            out /= s
        else:
            out = np.where(pos, np.rint(v * s) / s, np.rint(v / s) * s)
    np.copyto(out, v, where=~ok)
    # beyond the exact table (|v| < 1e-11 or >= 1e34 at 12 digits): printf's rounding, so a
    # value is written the same with or without pyarrow
    rest = np.flatnonzero(np.isfinite(v) & (v != 0) & ~ok)
    if rest.size:
        out[rest] = np.char.mod(f"%.{digits}g", v[rest]).astype(np.float64)
    return out


def _write_all(fh, data) -> None:
    """``fh.write(data)`` to the last byte: a buffered file returns a short count without an
    error when the system refuses the rest of a large write (a full disk, a file-size limit,
    a closed pipe's partial write), so the rest is written again until it raises."""
    view = memoryview(data).cast("B")
    while view.nbytes:
        n = fh.write(view)
        if n is None or n <= 0:
            raise OSError(f"short write: {view.nbytes} byte(s) not written")
        view = view[n:]


def write_delimited(fh, names, data, delim: str = ",") -> None:
    """Write a header line and the columns ``data`` as delimited text to a binary file.

    Numbers have :data:`DIGITS` significant digits (:func:`round_significant`, then the
    shortest text that reads back to that double; NaN is written ``nan``). Blocks of
    :data:`WRITE_BLOCK` rows are formatted by pyarrow's CSV writer (C++, blocks in a few
    threads, written in order) when pyarrow is installed (the ``parquet`` extra), else by
    :func:`numpy.savetxt` (``%.12g``): the memory beyond the columns is a few blocks,
    whatever the length.

    Parameters
    ----------
    fh : binary file
        Open for writing (a file, or ``sys.stdout.buffer``).
    names : list of str
        Header texts, one per column.
    data : list of numpy.ndarray
        float64 columns of one length N.
    delim : str
        One-character delimiter.
    """
    header = io.StringIO()
    csv.writer(header, delimiter=delim, lineterminator="\n").writerow(names)
    _write_all(fh, header.getvalue().encode("utf-8"))
    n = data[0].size if data else 0
    if not n:
        return
    try:
        import pyarrow as pa
        import pyarrow.csv as pacsv
    except ImportError:
        pa = None
    if pa is None:
        text = io.TextIOWrapper(fh, encoding="utf-8", newline="", write_through=True)
        for i in range(0, n, WRITE_BLOCK):
            block = np.column_stack([d[i:i + WRITE_BLOCK] for d in data])
            np.savetxt(text, block, fmt=f"%.{DIGITS}g", delimiter=delim)
        text.detach()  # leave ``fh`` open for the caller
        return
    cols = [f"c{j}" for j in range(len(data))]
    opts = pacsv.WriteOptions(include_header=False, delimiter=delim, quoting_style="none")
    schema = pa.schema([(c, pa.float64()) for c in cols])

    def column(v):  # a float64 Arrow array over v's memory (pa.array would import pandas)
        v = np.ascontiguousarray(v, dtype=np.float64)
        return pa.Array.from_buffers(pa.float64(), v.size, [None, pa.py_buffer(v)])

    mem = pa.system_memory_pool()  # malloc: freed blocks go back (mimalloc keeps them)

    def block(i):  # one block's text (numpy and pyarrow release the GIL: blocks in parallel)
        buf = pa.BufferOutputStream(memory_pool=mem)
        pacsv.write_csv(pa.table([column(round_significant(d[i:i + WRITE_BLOCK]))
                                  for d in data], schema=schema), buf, write_options=opts,
                        memory_pool=mem)
        return buf.getvalue()

    workers = min(os.cpu_count() or 1, 4)
    with concurrent.futures.ThreadPoolExecutor(workers) as pool:
        pending = collections.deque()
        for i in range(0, n, WRITE_BLOCK):
            pending.append(pool.submit(block, i))
            if len(pending) >= 2 * workers:  # in order, at most 2 blocks per thread in memory
                _write_all(fh, pending.popleft().result())
        while pending:
            _write_all(fh, pending.popleft().result())


def _json_clean(obj):
    """Recursively: non-finite floats -> None, numpy scalars/arrays -> Python, tuples -> lists,
    Paths and other objects -> str."""
    if isinstance(obj, dict):
        return {str(k): _json_clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _json_clean(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if obj is None or isinstance(obj, str):
        return obj
    return str(obj)


def dumps_strict(obj, **kwargs) -> str:
    """JSON text of ``obj`` that any strict parser accepts: NaN and +-inf become ``null``
    (never ``NaN``/``Infinity``), numpy values become plain numbers, other objects their
    ``str``; ``json.dumps(..., allow_nan=False)`` guarantees it.

    Parameters
    ----------
    obj : object
        Nested dicts / lists / numbers / strings.
    **kwargs
        Passed to :func:`json.dumps` (e.g. ``indent=2``).

    Returns
    -------
    str
    """
    return json.dumps(_json_clean(obj), allow_nan=False, **kwargs)

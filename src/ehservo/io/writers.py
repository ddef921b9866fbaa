"""Write result columns to CSV / tab-separated text / Parquet without ever clobbering by
accident: existing files are refused unless ``force``, and the file appears atomically."""

from __future__ import annotations

import csv
import os
import tempfile
from pathlib import Path

import numpy as np

from .errors import SignalFileError

__all__ = ["check_output_path", "write_columns"]

_TAB_SUFFIXES = (".tsv", ".tab", ".txt")
_PARQUET_SUFFIXES = (".parquet", ".pq")


def check_output_path(path, *, force: bool = False, what: str = "output") -> Path:
    """Check that ``path`` can be written as a new file (or overwritten with ``force``).

    Parameters
    ----------
    path : str or Path
        File to be written.
    force : bool
        Allow replacing an existing *file* (never a directory).
    what : str
        Word used in messages (e.g. ``"plot"``).

    Returns
    -------
    Path

    Raises
    ------
    SignalFileError
        If ``path`` is a directory, exists and ``force`` is False, or its directory does
        not exist.
    """
    path = Path(path)
    if path.is_dir():
        raise SignalFileError(f"{what} path {path} is a directory; give a file name")
    if path.exists() and not force:
        raise SignalFileError(
            f"{what} file {path} already exists; not overwriting it (use --force / force=True)"
        )
    parent = path.parent
    if not parent.is_dir():
        kind = "is not a directory" if parent.exists() else "does not exist"
        raise SignalFileError(f"{what} path {path}: directory {parent} {kind}")
    return path


def write_columns(path, columns: dict, *, force: bool = False) -> Path:
    """Write equal-length 1-D arrays as named columns.

    The format follows the suffix: ``.tsv``/``.tab``/``.txt`` tab-separated, ``.parquet``/``.pq``
    Parquet (needs pyarrow), anything else comma-separated. Numbers are written with 12
    significant digits. The data go to a temporary file in the same directory which then
    replaces ``path`` in one step, so an error never leaves a half-written or clobbered file.

    Parameters
    ----------
    path : str or Path
        Output file.
    columns : dict
        Header text -> array of shape (N,) (units belong in the header, e.g.
        ``"velocity [m/s]"``).
    force : bool
        Overwrite an existing file.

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
    path = check_output_path(path, force=force)
    names = list(columns)
    data = [np.asarray(columns[k], dtype=float).ravel() for k in names]
    if len({d.size for d in data}) > 1:
        raise SignalFileError(f"{path}: columns to write have different lengths")
    suffix = path.suffix.lower()
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        if suffix in _PARQUET_SUFFIXES:
            os.close(fd)
            try:
                import pyarrow as pa
                import pyarrow.parquet as pq
            except ImportError:
                raise SignalFileError(
                    f"{path}: writing Parquet needs the optional package pyarrow "
                    "(pip install 'ehservo[parquet]')"
                ) from None
            pq.write_table(pa.table(dict(zip(names, data, strict=True))), tmp)
        else:
            delim = "\t" if suffix in _TAB_SUFFIXES else ","
            with os.fdopen(fd, "w", newline="", encoding="utf-8") as fh:
                csv.writer(fh, delimiter=delim, lineterminator="\n").writerow(names)
                if data and data[0].size:
                    np.savetxt(fh, np.column_stack(data), fmt="%.12g", delimiter=delim)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path

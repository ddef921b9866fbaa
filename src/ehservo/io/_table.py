"""Low-level reading of delimited text and Parquet files: header plus the raw cells of a few
columns, with the data-row and file-line number of every row.

Only the columns asked for are extracted; the others may hold anything (text, empty cells,
ragged rows). Turning cells into numbers is done by :func:`parse_numeric`.
"""

from __future__ import annotations

import contextlib
import csv
import difflib
import math
import re
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ._fast import copy_float64, read_numeric_fast
from .errors import SignalFileError

__all__ = [
    "ConsecutiveLines",
    "RawColumns",
    "parse_numeric",
    "read_columns",
    "resolve_sep",
    "where",
    "excerpt",
    "MAX_LINE_CHARS",
]

#: cell texts read as "missing" (compared case-insensitively, after stripping blanks)
MISSING_TOKENS = frozenset({"", "nan", "na", "n/a", "null", "none"})

#: ``--sep`` names -> delimiter; "whitespace" means runs of blanks/tabs (str.split())
SEP_NAMES = {
    "tab": "\t",
    "\\t": "\t",
    "comma": ",",
    "semicolon": ";",
    "pipe": "|",
    "space": "whitespace",
    "whitespace": "whitespace",
}
#: a number as the strict reader accepts it: ASCII decimal, optional sign and exponent (and
#: inf/infinity, refused later with its own message). Written so that matching is linear in
#: the cell's length (no two adjacent digit runs that could split a run of digits: the older
#: ``\d+\.?\d*`` took quadratic time to refuse 10 000 digits followed by a letter)
_NUMBER = re.compile(r"[+-]?(?:(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?|inf|infinity)",
                     re.ASCII | re.IGNORECASE)
#: longest line of a text file [bytes in the first lines, characters in the strict reader],
#: hence of any cell: a longer one (a file without newlines, binary data) is refused before
#: it is split. (A long cell that is a valid number is read as the fast path reads it:
#: matching and float() are linear in its length, 10 million digits take 0.02 s.)
MAX_LINE_CHARS = 16 << 20
#: characters of a cell or column name quoted in an error message
_EXCERPT = 40
_SNIFF_CANDIDATES = ("\t", ",", ";", "|")
_SNIFF_LINES = 50
_PARQUET_MAGIC = b"PAR1"
_PARQUET_SUFFIXES = (".parquet", ".pq")


@dataclass(frozen=True)
class RawColumns:
    """Cells of the requested columns of one file.

    Attributes
    ----------
    path : Path
        The file read.
    columns : tuple of str
        All column names of the header, in file order.
    cells : dict
        Requested column name -> its cells, one per data row: a list of ``str`` (text files
        read line by line; a row too short to reach the column gives ``""``), a list of
        Python scalars (``None`` for null; Parquet text columns), or a float64
        ``numpy.ndarray`` with NaN for missing cells when the column was parsed in bulk
        (pyarrow: large text files, numeric Parquet columns).
    lines : numpy.ndarray, ConsecutiveLines or None
        1-based file line of each data row (text files; indexable like an array), or None
        (Parquet).
    fmt : str
        ``"text"`` or ``"parquet"``.
    sep : str or None
        Delimiter used for text (``"whitespace"`` for runs of blanks), None for Parquet.
    """

    path: Path
    columns: tuple[str, ...]
    cells: dict
    lines: np.ndarray | None
    fmt: str
    sep: str | None

    @property
    def n_rows(self) -> int:
        """Number of data rows."""
        return len(next(iter(self.cells.values()))) if self.cells else 0


class ConsecutiveLines:
    """File line of each data row when they follow one another from line ``first`` (1-based):
    ``lines[i] == first + i``, without an array of N numbers (also the data-row numbers of
    :attr:`ehservo.io.Signal.rows` when no row was dropped). Indexable like the int array
    (an int, a slice, an index or boolean array); ``numpy.asarray`` gives that array."""

    def __init__(self, first: int, n: int):
        self.first, self.n = int(first), int(n)

    def __len__(self) -> int:
        return self.n

    @property
    def shape(self) -> tuple[int]:
        """``(n,)``, like the array."""
        return (self.n,)

    def __repr__(self) -> str:
        return f"ConsecutiveLines(first={self.first}, n={self.n})"

    def __getitem__(self, i):
        if isinstance(i, slice):
            return np.arange(self.n)[i] + self.first
        if isinstance(i, (np.ndarray, list, tuple)):
            return np.arange(self.first, self.first + self.n)[i]
        i = int(i)
        if not -self.n <= i < self.n:
            raise IndexError(i)
        return self.first + (i % self.n)

    def __array__(self, dtype=None, copy=None):
        return np.arange(self.first, self.first + self.n, dtype=dtype)


@contextlib.contextmanager
def _no_field_limit():
    """Lift the csv module's 131072-character field limit (other columns may hold anything)."""
    old = csv.field_size_limit()
    csv.field_size_limit(min(sys.maxsize, 2**31 - 1))
    try:
        yield
    finally:
        csv.field_size_limit(old)


def excerpt(value) -> str:
    """``repr`` of a cell or name for a message, cut to :data:`_EXCERPT` characters (with the
    full length) so that a huge cell never floods the terminal."""
    if isinstance(value, str) and len(value) > _EXCERPT:
        return f"{value[:_EXCERPT]!r}... ({len(value)} characters)"
    return repr(value)


def where(i: int, lines: np.ndarray | None) -> str:
    """Describe 0-based data-row index ``i`` as ``'row i+1 (line L)'`` (or ``'row i+1'``)."""
    if lines is None:
        return f"row {i + 1}"
    return f"row {i + 1} (line {int(lines[i])})"


def resolve_sep(sep: str | None) -> str | None:
    """Turn a ``--sep`` value (a single character or a name, see :data:`SEP_NAMES`) into the
    delimiter; None means "sniff it"."""
    if sep is None:
        return None
    key = sep.lower() if len(sep) > 1 else sep
    if key in SEP_NAMES:
        return SEP_NAMES[key]
    if len(sep) == 1:
        return sep
    raise SignalFileError(f"sep must be one character or one of {sorted(SEP_NAMES)}, got {sep!r}")


def _check_input_path(path: Path) -> None:
    if not path.exists():
        raise SignalFileError(f"{path}: file not found")
    if path.is_dir():
        raise SignalFileError(f"{path}: is a directory, expected a data file")
    if not path.is_file():
        raise SignalFileError(f"{path}: not a regular file (a FIFO, device or socket is not "
                              "read: it could block or never end)")
    if path.stat().st_size == 0:
        raise SignalFileError(f"{path}: file is empty (0 bytes)")


def _column_error(path: Path, name: str, columns) -> SignalFileError:
    shown = ", ".join(excerpt(c) for c in columns[:40])
    if len(columns) > 40:
        shown += f", ... ({len(columns)} in all)"
    lower = {c.lower(): c for c in columns}
    close = [lower[name.lower()]] if name.lower() in lower else []
    close = close or difflib.get_close_matches(name, list(columns), n=1, cutoff=0.6)
    hint = f" Did you mean {excerpt(close[0])}?" if close else ""
    return SignalFileError(f"{path}: no column {excerpt(name)}.{hint} Columns in the file: "
                           f"{shown}")


def _indices(path: Path, header, names) -> dict[str, int]:
    out = {}
    for name in names:
        hits = [i for i, c in enumerate(header) if c == name]
        if not hits:
            raise _column_error(path, name, tuple(header))
        if len(hits) > 1:
            cols = ", ".join(str(i + 1) for i in hits)
            raise SignalFileError(
                f"{path}: column name {name!r} appears {len(hits)} times (columns {cols}); "
                "rename the duplicates"
            )
        out[name] = hits[0]
    return out


def _sniff(path: Path, lines: list[str]) -> str:
    """Pick the delimiter that splits the header into > 1 fields and gives the same number of
    fields on most of the first lines; fall back to whitespace, then to a single column."""
    sample = [ln for ln in lines[:_SNIFF_LINES] if ln.strip()]
    best, best_score = None, -1
    for cand in _SNIFF_CANDIDATES:
        try:
            with _no_field_limit():
                rows = list(csv.reader(sample, delimiter=cand))
        except csv.Error:
            continue
        n_head = len(rows[0])
        if n_head < 2:
            continue
        score = sum(len(r) == n_head for r in rows)
        if score > best_score:
            best, best_score = cand, score
    if best is not None:
        return best
    if len(sample[0].split()) > 1:
        return "whitespace"
    return ","  # one column


def _check_line(path: Path, raw, lnum: int) -> None:
    """Refuse a line (bytes or str) with a NUL character or longer than MAX_LINE_CHARS."""
    nul = "\0" if isinstance(raw, str) else b"\0"
    if nul in raw:
        raise SignalFileError(f"{path}: line {lnum} holds a NUL byte (binary data?); expected "
                              "CSV, tab-separated text or Parquet")
    if len(raw) > MAX_LINE_CHARS:
        raise SignalFileError(f"{path}: line {lnum} is longer than {MAX_LINE_CHARS} characters "
                              "(binary data, or a file without line breaks?); expected CSV, "
                              "tab-separated text or Parquet")


def _head(path: Path):
    """The first :data:`_SNIFF_LINES` lines as text, with the byte offset after each; None if
    they are not plain UTF-8 lines ending in newline (the strict reader then decides)."""
    out = []
    with path.open("rb") as fh:
        for k in range(_SNIFF_LINES):
            raw = fh.readline(MAX_LINE_CHARS + 1)
            if not raw:
                break
            try:
                text = raw.decode("utf-8-sig" if k == 0 else "utf-8")
            except UnicodeDecodeError:
                return None
            _check_line(path, raw, k + 1)
            if len(text.splitlines()) > 1:  # \r, \x0c, U+2028 ... split lines elsewhere
                return None
            out.append((text.rstrip("\r\n"), fh.tell()))
    return out


def _read_text(path: Path, names, sep: str | None) -> RawColumns:
    """Bulk-parse with pyarrow when that is sure to give the strict reader's result
    (:mod:`ehservo.io._fast`), else read line by line."""
    head = _head(path)
    if head and any(ln.strip() for ln, _ in head):
        lines = [ln for ln, _ in head]
        delim = sep if sep is not None else _sniff(path, lines)
        if delim != "whitespace":
            for k, (ln, end) in enumerate(head):
                if not ln.strip():
                    continue
                with _no_field_limit():
                    header = [c.strip() for c in next(csv.reader([ln], delimiter=delim))]
                idx = _indices(path, header, names)
                got = read_numeric_fast(path, k + 1, end, len(header), delim, idx)
                if got is not None:
                    values, first = got
                    return RawColumns(path, tuple(header), values,
                                      ConsecutiveLines(first, len(values[names[0]])), "text",
                                      delim)
                break
    return _read_text_strict(path, names, sep)


def _read_text_strict(path: Path, names, sep: str | None) -> RawColumns:
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise SignalFileError(
            f"{path}: not a UTF-8 text file (undecodable byte at offset {exc.start}); "
            "expected CSV, tab-separated text or Parquet"
        ) from None
    if "\0" in text:
        _check_line(path, "\0", text.count("\n", 0, text.index("\0")) + 1)
    lines = text.splitlines()
    del text
    for k, ln in enumerate(lines):
        if len(ln) > MAX_LINE_CHARS:
            _check_line(path, ln, k + 1)
    if not any(ln.strip() for ln in lines):
        raise SignalFileError(f"{path}: file is empty (only blank lines)")
    delim = sep if sep is not None else _sniff(path, lines)
    if delim == "whitespace":
        records = ((n + 1, ln.split()) for n, ln in enumerate(lines))
    else:
        reader = csv.reader(lines, delimiter=delim)
        records = ((reader.line_num, row) for row in reader)
    header = None
    cols: dict[str, list] = {}
    idx: dict[str, int] = {}
    line_no: list[int] = []
    try:
        with _no_field_limit():
            for lnum, row in records:
                if not row or (len(row) == 1 and not row[0].strip()):
                    continue  # blank line
                if header is None:
                    header = [c.strip() for c in row]
                    idx = _indices(path, header, names)
                    cols = {name: [] for name in names}
                    continue
                for name, j in idx.items():
                    cols[name].append(row[j] if j < len(row) else "")
                line_no.append(lnum)
    except csv.Error as exc:
        raise SignalFileError(f"{path}: malformed delimited text: {exc}") from None
    if not line_no:
        raise SignalFileError(f"{path}: no data rows after the header line")
    return RawColumns(path, tuple(header), cols, np.asarray(line_no), "text", delim)


def _read_parquet(path: Path, names) -> RawColumns:
    try:
        import pyarrow.parquet as pq
    except ImportError:  # pragma: no cover - pyarrow is a core dependency
        raise SignalFileError(f"{path}: reading Parquet needs pyarrow (pip install pyarrow)"
                              ) from None
    try:
        header = tuple(pq.read_schema(path).names)
    except Exception as exc:  # pyarrow raises ArrowInvalid, OSError, ...
        raise SignalFileError(f"{path}: cannot read as Parquet: {exc}") from None
    _indices(path, header, names)
    import pyarrow as pa

    cells = {}
    for name in dict.fromkeys(names):  # one column at a time: its Arrow table is freed next
        try:
            col = pq.read_table(path, columns=[name]).column(name)
        except (pa.ArrowException, OSError) as exc:
            raise SignalFileError(f"{path}: cannot read as Parquet: {exc}") from None
        if len(col) == 0:
            raise SignalFileError(f"{path}: no data rows")
        typ = col.type
        if pa.types.is_boolean(typ):
            raise SignalFileError(
                f"{path}: column {name!r} holds booleans (Parquet type {typ}), not numbers")
        if pa.types.is_floating(typ) or pa.types.is_integer(typ) or pa.types.is_decimal(typ):
            # chunk by chunk into one float64 array (NaN for nulls), no pandas, no 2nd copy
            arr = np.empty(len(col))
            pos = 0
            for chunk in col.chunks:
                m = len(chunk)
                copy_float64(chunk.cast(pa.float64()), arr[pos:pos + m])
                pos += m
            del col
            bad = np.flatnonzero(np.isinf(arr))
            if bad.size:
                more = f" ({bad.size} such cells in the column)" if bad.size > 1 else ""
                raise SignalFileError(f"{path}: column {name!r}, row {bad[0] + 1}: "
                                      f"{arr[bad[0]]!r} is not a finite number{more}")
            cells[name] = arr
        else:
            cells[name] = col.to_pylist()
    return RawColumns(path, header, cells, None, "parquet", None)


def read_columns(path, names, sep: str | None = None) -> RawColumns:
    """Read the header and the raw cells of the columns ``names`` from a data file.

    Parameters
    ----------
    path : str or Path
        CSV / tab-separated / whitespace-separated text with a header line, or Parquet
        (recognised by its magic bytes or a ``.parquet``/``.pq`` suffix; needs pyarrow).
    names : sequence of str
        Column names wanted (exact match after stripping blanks from the header).
    sep : str, optional
        Delimiter (a character, or a name of :data:`SEP_NAMES`); default: sniffed.

    Returns
    -------
    RawColumns

    Raises
    ------
    SignalFileError
        Missing path, directory, empty file, undecodable text, no data rows, missing or
        duplicated column, Parquet without pyarrow.
    """
    path = Path(path)
    _check_input_path(path)
    delim = resolve_sep(sep)
    with path.open("rb") as fh:
        magic = fh.read(4)
    if magic == _PARQUET_MAGIC or path.suffix.lower() in _PARQUET_SUFFIXES:
        return _read_parquet(path, names)
    return _read_text(path, names, delim)


def parse_numeric(raw: RawColumns, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Convert the cells of column ``name`` to float64.

    Returns
    -------
    values : numpy.ndarray, shape (N,)
        The numbers, NaN where a cell is missing.
    missing : numpy.ndarray of bool, shape (N,)
        True for empty cells and cells reading NaN/NA/null (see :data:`MISSING_TOKENS`).

    Raises
    ------
    SignalFileError
        On a cell that is not a number, or is +-inf; the message names the first such row,
        the column, the value and how many such cells there are.
    """
    cells = raw.cells[name]
    if isinstance(cells, np.ndarray):  # parsed in bulk: NaN marks the missing cells
        return cells, np.isnan(cells)
    n = len(cells)
    values = np.empty(n)
    missing = np.zeros(n, dtype=bool)
    bad: list[int] = []
    for i, c in enumerate(cells):
        if c is None or (isinstance(c, str) and c.strip().lower() in MISSING_TOKENS):
            missing[i] = True
            values[i] = math.nan
            continue
        if isinstance(c, str):
            text = c.strip()
            if not _NUMBER.fullmatch(text):  # float() would take "1_000" and non-ASCII digits
                bad.append(i)
                continue
        elif isinstance(c, (bool, np.bool_)) or not isinstance(c, (int, float, np.number)):
            bad.append(i)
            continue
        else:
            text = c
        v = float(text)
        if math.isnan(v):
            missing[i] = True
        elif math.isinf(v):
            bad.append(i)
        values[i] = v
    if bad:
        i = bad[0]
        more = f" ({len(bad)} such cells in the column)" if len(bad) > 1 else ""
        raise SignalFileError(
            f"{raw.path}: column {excerpt(name)}, {where(i, raw.lines)}: {excerpt(cells[i])} "
            f"is not a finite number{more}"
        )
    return values, missing

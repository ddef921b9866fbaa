"""Fast path for large delimited text files: pyarrow's multi-threaded CSV parser reads only the
requested columns straight into float64 arrays.

It is used only when its result is certain to equal the strict line-by-line reader's
(:mod:`ehservo.io._table`): valid UTF-8, a one-character delimiter, no blank line inside the
data (so data row ``i`` is file line ``header_line + 1 + i``), every row with the header's
number of fields, every requested cell a plain decimal number or a missing token. In
every other case (and on any pyarrow error) :func:`read_numeric_fast` returns None and the
caller runs the strict reader, which words the error with the row and line. Memory: the
file is scanned in 1 MB chunks; the peak is about the size of the columns read (8 bytes per
cell) plus pyarrow's parse blocks.
"""

from __future__ import annotations

import codecs
from pathlib import Path

import numpy as np

__all__ = ["copy_float64", "read_numeric_fast"]

_CHUNK = 1 << 20
#: parse in pyarrow's thread pool
_THREADS = True
#: bytes per parse block
_BLOCK = 64 << 10  # small blocks: fewer bytes in flight (peak RSS), same speed
#: cell texts pyarrow reads as null (the strict reader's MISSING_TOKENS, in the usual casings;
#: any other casing makes pyarrow fail and the strict reader take over)
_NULLS = ["", "nan", "NaN", "NAN", "na", "NA", "n/a", "N/A", "null", "NULL", "Null", "none",
          "None", "NONE"]
_WS = b" \t\r\n\f\v"


def _count_lines_utf8(path: Path, start: int) -> int | None:
    """Number of lines after offset ``start`` (an upper bound on the data rows), or None if
    those bytes are not valid UTF-8; one pass in chunks."""
    dec = codecs.getincrementaldecoder("utf-8")()
    n = 1
    try:
        with path.open("rb") as fh:
            fh.seek(start)
            while chunk := fh.read(_CHUNK):
                if b"\0" in chunk:  # binary data: the strict reader refuses it by line
                    return None
                n += chunk.count(b"\n")
                if not (chunk.isascii() and dec.getstate()[0] == b""):
                    dec.decode(chunk)
            dec.decode(b"", final=True)
    except UnicodeDecodeError:
        return None
    return n


def _scan(path: Path, start: int) -> int | None:
    """Scan the bytes after offset ``start`` (just after the header line) in chunks.

    Returns the number of empty lines at the end of the file when the text is valid UTF-8
    and has no empty line before its last data row, else None. (A whitespace-only line makes
    pyarrow fail -- wrong field count or not a number -- so the strict reader decides.)
    """
    dec = codecs.getincrementaldecoder("utf-8")()
    prev_nl = start - 1  # the header line's newline (absolute offset)
    prev_byte = 10
    offset = start
    last_data = -1  # absolute offset of the last non-blank byte so far
    first_empty = None  # absolute offset of the newline ending the first empty line
    tail = b""  # whitespace after the last non-blank byte so far
    with path.open("rb") as fh:
        fh.seek(start)
        while chunk := fh.read(_CHUNK):
            if not (chunk.isascii() and dec.getstate()[0] == b""):
                try:
                    dec.decode(chunk)
                except UnicodeDecodeError:
                    return None
            a = np.frombuffer(chunk, dtype=np.uint8)
            nl = np.flatnonzero(a == 10) + offset
            if nl.size:
                pos = np.concatenate(([prev_nl], nl))
                gap = np.diff(pos)
                before = pos[1:] - 1 - offset  # index of the byte before each newline
                byte = np.where(before >= 0, a[np.maximum(before, 0)], prev_byte)
                empty = (gap == 1) | ((gap == 2) & (byte == 13))
                if empty.any() and first_empty is None:
                    first_empty = int(pos[1:][np.argmax(empty)])
                prev_nl = int(nl[-1])
            body = chunk.rstrip(_WS)
            if body:
                last_data = offset + len(body) - 1
                tail = chunk[len(body):]
            else:
                tail += chunk
            if first_empty is not None and first_empty < last_data:
                return None  # an empty line followed by more data
            if len(tail) > _CHUNK:
                return None
            prev_byte = chunk[-1]
            offset += len(chunk)
    try:
        dec.decode(b"", final=True)
    except UnicodeDecodeError:
        return None
    if tail.strip(b"\n\r"):  # whitespace-only trailing lines: the strict reader decides
        return None
    return max(0, tail.count(b"\n") - 1)


def copy_float64(col, dest: np.ndarray) -> int:
    """Copy a pyarrow float64 array into ``dest`` (NaN for nulls); return its null count.

    Reads the Arrow buffers directly (``to_numpy`` would import pandas: about 45 MB and half
    a second more for every large file)."""
    m = len(col)
    if m == 0:
        return 0
    validity, data = col.buffers()[:2]
    dest[:] = np.frombuffer(data, dtype=np.float64, count=m, offset=col.offset * 8)
    nulls = col.null_count
    if nulls:
        bits = np.unpackbits(np.frombuffer(validity, dtype=np.uint8), bitorder="little")
        dest[~bits[col.offset:col.offset + m].astype(bool)] = np.nan
    return nulls


def read_numeric_fast(path: Path, header_line: int, header_end: int, n_fields: int,
                      delim: str, idx: dict[str, int]):
    """Read the columns ``idx`` (name -> 0-based field index) as float64 with pyarrow.

    Parameters
    ----------
    path : Path
        The text file.
    header_line : int
        1-based file line of the header.
    header_end : int
        Byte offset just after the header line's newline.
    n_fields : int
        Number of fields of the header line.
    delim : str
        One-character delimiter.
    idx : dict
        Column name -> field index.

    Returns
    -------
    (dict, int) or None
        ``{name: float64 array with NaN for missing cells}`` and the 1-based file line of
        the first data row (row i is on line first + i); None when the strict reader must
        decide (see the module docstring).
    """
    if len(delim) != 1 or delim in "\r\n\"":
        return None
    try:
        import pyarrow as pa
        import pyarrow.csv as pacsv
    except ImportError:  # pragma: no cover - pyarrow is a core dependency
        return None
    n_upper = _count_lines_utf8(path, header_end)
    if n_upper is None:
        return None
    names = [f"c{i}" for i in range(n_fields)]
    wanted = sorted(set(idx.values()))
    arrays = {j: np.empty(n_upper) for j in wanted}
    pos = nulls = 0
    try:
        reader = pacsv.open_csv(
            path,
            read_options=pacsv.ReadOptions(skip_rows=header_line, column_names=names,
                                           use_threads=_THREADS, block_size=_BLOCK),
            parse_options=pacsv.ParseOptions(delimiter=delim, ignore_empty_lines=False,
                                             newlines_in_values=False),
            convert_options=pacsv.ConvertOptions(
                include_columns=[names[j] for j in wanted],
                column_types={names[j]: pa.float64() for j in wanted},
                null_values=_NULLS, strings_can_be_null=True, quoted_strings_can_be_null=True),
            memory_pool=pa.system_memory_pool(),  # returns freed blocks to the OS
        )
        # batch by batch into arrays sized from the line count: the peak is the columns
        # read plus one batch, never an Arrow copy of the whole file
        for batch in reader:
            m = batch.num_rows
            if pos + m > n_upper:
                return None
            for j in wanted:
                col = batch.column(batch.schema.get_field_index(names[j]))
                nulls += copy_float64(col, arrays[j][pos:pos + m])
            pos += m
    except MemoryError:  # pyarrow's ArrowMemoryError too: never retry line by line
        raise
    except (pa.ArrowException, OSError, ValueError, KeyError, StopIteration):
        return None
    # An empty line would give a row of nulls: only a result with nulls needs the scan for
    # empty lines.
    trailing = _scan(path, header_end) if nulls else 0
    if trailing is None:
        return None
    n = pos - trailing
    if n <= 0:
        return None
    values = {}
    for name, j in idx.items():
        arr = arrays[j]
        if trailing and not np.all(np.isnan(arr[n:pos])):
            return None
        arr = arr[:n]
        if np.isinf(arr).any():  # the strict reader names the row of the infinite value
            return None
        values[name] = arr
    return values, header_line + 1

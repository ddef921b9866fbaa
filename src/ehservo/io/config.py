"""Reading TOML configuration files (parameter overrides, sweep and tuning specs), strictly.

Parsing is bounded before :mod:`tomllib` sees the text: a file over :data:`MAX_TOML_BYTES`
is refused unread, and so is one whose brackets and braces nest deeper than
:data:`MAX_TOML_DEPTH` or with a dotted key of more than :data:`MAX_TOML_KEY_PARTS` parts
(tomllib recurses once per nesting level, and keeps every prefix of a dotted key: a
50 000-part key takes gigabytes). The checks are one regular-expression pass over the text
(strings and comments blanked first), linear in its length.
"""

from __future__ import annotations

import os
import re
import stat
import tomllib
from pathlib import Path

from .errors import SignalFileError

__all__ = ["MAX_TOML_BYTES", "MAX_TOML_DEPTH", "MAX_TOML_KEY_PARTS", "parse_toml", "read_toml"]

#: largest TOML file read [bytes] (a sweep spec or an override file is a few kB)
MAX_TOML_BYTES = 256 * 1024
#: deepest nesting of arrays and inline tables (a table header [a] counts one level)
MAX_TOML_DEPTH = 16
#: most parts of one dotted key (a.b.c has 3)
MAX_TOML_KEY_PARTS = 8

# strings (multi-line first) and comments, in the order TOML reads them: a '#' inside a
# string is consumed with the string, a quote inside a comment with the comment
_STRINGS = re.compile(r'"""(?:[^"\\]|\\.|"(?!""))*+"""|\'\'\'(?:[^\']|\'(?!\'\'))*+\'\'\''
                      r'|"(?:[^"\\\n]|\\.)*+"|\'[^\'\n]*+\'|#[^\n]*+', re.DOTALL)
_BRACKETS = re.compile(r"[\[\]{}]")
_PART = r"(?:[A-Za-z0-9_-]++|\x00)"
_DOTTED = re.compile(rf"(?<![A-Za-z0-9_-]){_PART}(?:[ \t]*+\.[ \t]*+{_PART}){{"
                     f"{MAX_TOML_KEY_PARTS},}}")


def _check_shape(text: str, where: str):
    """Refuse (SignalFileError) nesting deeper than MAX_TOML_DEPTH or a dotted key longer
    than MAX_TOML_KEY_PARTS; linear in ``len(text)``."""
    bare = _STRINGS.sub(lambda m: "" if m.group().startswith("#") else "\x00", text)
    depth = 0
    for m in _BRACKETS.finditer(bare):
        if m.group() in "[{":
            depth += 1
            if depth > MAX_TOML_DEPTH:
                line = bare.count("\n", 0, m.start()) + 1
                raise SignalFileError(f"{where}: arrays or inline tables nested deeper than "
                                      f"{MAX_TOML_DEPTH} levels (line {line}); not parsed")
        else:
            depth = max(depth - 1, 0)
    m = _DOTTED.search(bare)
    if m:
        line = bare.count("\n", 0, m.start()) + 1
        raise SignalFileError(f"{where}: a dotted key of more than {MAX_TOML_KEY_PARTS} parts "
                              f"(line {line}); not parsed")


def parse_toml(text: str, where: str = "TOML") -> dict:
    """Parse TOML text with the limits of :func:`read_toml` (a leading UTF-8 BOM is skipped).

    Parameters
    ----------
    text : str
        The document.
    where : str
        Its name in error messages (a path).

    Returns
    -------
    dict
        The document.

    Raises
    ------
    SignalFileError
        Naming ``where``: too large, nested too deep, a dotted key too long, or not valid TOML.
    """
    if len(text) > MAX_TOML_BYTES:
        raise SignalFileError(f"{where}: larger than {MAX_TOML_BYTES} characters; not parsed")
    text = text.removeprefix("\ufeff")
    _check_shape(text, where)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SignalFileError(f"{where}: not valid TOML: {exc}") from None
    except RecursionError:  # not reached within the limits above; kept as a last guard
        raise SignalFileError(f"{where}: nested too deeply; not parsed") from None


def read_toml(path) -> dict:
    """Parse the TOML file at ``path`` into a dict.

    Parameters
    ----------
    path : str or Path
        A regular file holding TOML (UTF-8, a leading byte-order mark allowed), at most
        :data:`MAX_TOML_BYTES` bytes, nested at most :data:`MAX_TOML_DEPTH` levels.

    Returns
    -------
    dict
        The document.

    Raises
    ------
    SignalFileError
        (a ValueError) naming the file: missing, not a regular file (a FIFO, device or folder is
        refused without reading it, so nothing blocks), too large or nested too deep (refused
        before parsing), or not valid TOML.
    """
    path = Path(path)
    if not path.exists():
        raise SignalFileError(f"{path}: file not found")
    if not path.is_file():
        raise SignalFileError(f"{path}: not a regular file (a FIFO, device or folder is not read)")
    try:
        # O_NONBLOCK: a FIFO swapped in after the check above does not block the open
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
        with os.fdopen(fd, "rb") as fh:
            if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):
                raise SignalFileError(f"{path}: not a regular file (a FIFO, device or folder "
                                      "is not read)")
            data = fh.read(MAX_TOML_BYTES + 1)
    except OSError as exc:
        raise SignalFileError(f"{path}: cannot read ({exc.strerror or exc})") from None
    if len(data) > MAX_TOML_BYTES:
        raise SignalFileError(f"{path}: larger than {MAX_TOML_BYTES} bytes; not parsed (a spec "
                              "or override file is a few kB)")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SignalFileError(f"{path}: not valid TOML: not UTF-8 ({exc})") from None
    return parse_toml(text, str(path))

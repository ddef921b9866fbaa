"""Exception raised for unusable signal files (bad path, format, column, value or time base)."""

from __future__ import annotations

__all__ = ["SignalFileError"]


class SignalFileError(ValueError):
    """A signal file cannot be read as asked, or an output file cannot be written.

    The message names the file, and where it applies the column and the row. Row numbers are
    1-based *data* rows (the first row after the header is row 1; blank lines are not counted);
    for text files the 1-based file line is given in parentheses, e.g. ``row 4 (line 5)``.
    The ``ehservo`` command line turns this exception into an error message and exit status 2.
    """

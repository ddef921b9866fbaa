"""What every module of the sweep package shares: the spec's error type and small checks of
plain TOML values."""

from __future__ import annotations

import difflib

__all__ = ["SpecError"]


class SpecError(ValueError):
    """A spec that cannot run; the message names the key (``[plant] beta: ...``)."""


def _hint(key, names):
    m = difflib.get_close_matches(key, list(names), 1)
    return f" (did you mean {m[0]!r}?)" if m else ""


def _is_num(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _is_int(v, minimum):
    """Whether ``v`` is an integer (not a bool) >= ``minimum``."""
    return isinstance(v, int) and not isinstance(v, bool) and v >= minimum


def _check_batch(batch, where):
    """``batch`` (runs per Dask task: None or an integer >= 1), else SpecError at ``where``."""
    if batch is not None and not _is_int(batch, 1):
        raise SpecError(f"{where}: runs per task, an integer >= 1, got {batch!r}")
    return batch

"""Constant tables of the generated C: ``static const`` arrays at file scope.

On a microcontroller ``const`` data stays in flash (``.rodata``): the precomputed gain
tables of ``kalman`` and ``auto`` are read by the step function where they are, so the
state struct (RAM) holds only what changes. They are not globals in the sense of mutable
shared state: nothing writes them, and a program may run any number of states at once.
"""

from __future__ import annotations

from ._common import literal

__all__ = ["const_array", "table_layout"]

#: numbers per line of a table
_PER_LINE = 4


def const_array(real: str, name: str, values, precision: str, comment: str) -> str:
    """``static const <real> name[n] = { ... };`` with its comment, the values as the
    shortest round-trip literals (``f`` suffix in float: rounded once, from decimal).

    Parameters
    ----------
    real : str
        The generated real type (``ehservo_<name>_real``).
    name : str
        C identifier of the table.
    values : sequence of float
        The entries (finite; :func:`ehservo.export._common.literal` refuses the others).
    precision : {"double", "float"}
        The literal suffix.
    comment : str
        What the table holds and its unit.
    """
    lits = [literal(x, precision) for x in values]
    if not lits:
        raise ValueError(f"table {name}: C99 has no zero-length arrays")
    rows = [", ".join(lits[i:i + _PER_LINE]) for i in range(0, len(lits), _PER_LINE)]
    body = ",\n    ".join(rows)
    return f"/* {comment} */\nstatic const {real} {name}[{len(lits)}] = {{\n    {body}\n}};\n"


def table_layout(tables) -> list[tuple[str, str]]:
    """``[(name, "real[n]")]`` of ``(name, values, comment)`` tables (the export's
    ``layout["tables"]``)."""
    return [(name, f"real[{len(values)}]") for name, values, _ in tables]

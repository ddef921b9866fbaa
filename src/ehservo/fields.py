"""One declaration per settings field: its unit, bounds and a one-line description.

A settings dataclass declares each field with :func:`quantity`; the validation, the docs
site, the C export's comments and the Parquet schema of a sweep read the same metadata
through :func:`field_info` (or :func:`field_unit`), so a unit is written once.

Example
-------
>>> from dataclasses import dataclass
>>> @dataclass(frozen=True)
... class P:
...     beta: float = quantity(1.4e9, unit="Pa", doc="effective bulk modulus")
>>> field_unit(P, "beta")
'Pa'
"""

from __future__ import annotations

import dataclasses
from dataclasses import MISSING, dataclass

__all__ = ["FieldInfo", "field_info", "field_unit", "quantity"]


@dataclass(frozen=True)
class FieldInfo:
    """What a settings field declares about itself.

    Attributes
    ----------
    name : str
        The field's name.
    unit : str or None
        SI unit as written in docs and schemas (``"Pa"``, ``"m^3/s"``, ``"-"`` for a ratio),
        None when the field is not a physical quantity (a name, a flag).
    doc : str or None
        One-line description.
    bounds : tuple or None
        ``(low, high)`` accepted values (either may be None for no bound).
    """

    name: str
    unit: str | None = None
    doc: str | None = None
    bounds: tuple | None = None


def quantity(default=MISSING, *, unit: str | None, doc: str, bounds: tuple | None = None,
             default_factory=MISSING, **field_kwargs):
    """A :func:`dataclasses.field` carrying its unit, description and bounds.

    Parameters
    ----------
    default : object, optional
        The field's default value.
    unit : str or None
        SI unit (``"Pa"``, ``"m"``, ``"-"``), None for a non-physical field.
    doc : str
        One-line description.
    bounds : tuple or None, optional
        ``(low, high)``; None for either end means unbounded.
    default_factory : callable, optional
        As in :func:`dataclasses.field`.
    **field_kwargs
        Passed on to :func:`dataclasses.field` (``repr``, ``compare``, ...).

    Returns
    -------
    dataclasses.Field
    """
    metadata = dict(field_kwargs.pop("metadata", {}) or {})
    metadata.update(unit=unit, doc=doc, bounds=bounds)
    return dataclasses.field(default=default, default_factory=default_factory,
                             metadata=metadata, **field_kwargs)


def field_info(cls, name: str) -> FieldInfo | None:
    """The declared metadata of field ``name`` of dataclass ``cls`` (or an instance).

    Parameters
    ----------
    cls : type or object
        A dataclass or an instance of one.
    name : str
        Field name.

    Returns
    -------
    FieldInfo or None
        None when ``cls`` has no such field; a :class:`FieldInfo` whose entries are None
        when the field declares nothing.
    """
    for f in dataclasses.fields(cls):
        if f.name == name:
            md = f.metadata
            return FieldInfo(name=name, unit=md.get("unit"), doc=md.get("doc"),
                             bounds=md.get("bounds"))
    return None


def field_unit(cls, name: str) -> str | None:
    """The unit declared by field ``name`` of ``cls``, or None (no such field or no unit).

    Parameters
    ----------
    cls : type or object
        A dataclass or an instance of one.
    name : str
        Field name.

    Returns
    -------
    str or None
    """
    info = field_info(cls, name)
    return None if info is None else info.unit

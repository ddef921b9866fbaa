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

__all__ = ["FieldInfo", "bounds_text", "describe", "document_fields", "field_info",
           "field_unit", "quantity", "settings_fields"]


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
        ``(low, high)`` accepted values (either may be None for no bound), inclusive unless
        ``strict`` says otherwise.
    strict : {None, "low", "high", "both"}
        Which ends of ``bounds`` are excluded (``"low"`` with ``(0, None)``: ``> 0``).
    integer : bool
        The value must be a whole number (``2`` or ``2.0``).
    choices : tuple or None
        The accepted values of a non-numeric field (``("uniform", "gaussian")``).
    optional : bool
        None is accepted (it means "computed from the other fields").
    """

    name: str
    unit: str | None = None
    doc: str | None = None
    bounds: tuple | None = None
    strict: str | None = None
    integer: bool = False
    choices: tuple | None = None
    optional: bool = False


def quantity(default=MISSING, *, unit: str | None, doc: str, bounds: tuple | None = None,
             strict: str | None = None, integer: bool = False, choices: tuple | None = None,
             optional: bool = False, default_factory=MISSING, **field_kwargs):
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
        ``(low, high)``, inclusive; None for either end means unbounded.
    strict : {None, "low", "high", "both"}, optional
        Ends of ``bounds`` that are excluded.
    integer : bool, optional
        The value must be a whole number.
    choices : tuple or None, optional
        Accepted values of a non-numeric field.
    optional : bool, optional
        None is accepted.
    default_factory : callable, optional
        As in :func:`dataclasses.field`.
    **field_kwargs
        Passed on to :func:`dataclasses.field` (``repr``, ``compare``, ...).

    Returns
    -------
    dataclasses.Field
    """
    metadata = dict(field_kwargs.pop("metadata", {}) or {})
    if strict not in (None, "low", "high", "both"):
        raise ValueError(f"strict must be None, 'low', 'high' or 'both', got {strict!r}")
    metadata.update(unit=unit, doc=doc, bounds=bounds, strict=strict, integer=integer,
                    choices=choices, optional=optional)
    return dataclasses.field(default=default, default_factory=default_factory,
                             metadata=metadata, **field_kwargs)


def _info(f: dataclasses.Field) -> FieldInfo:
    md = f.metadata
    return FieldInfo(name=f.name, unit=md.get("unit"), doc=md.get("doc"),
                     bounds=md.get("bounds"), strict=md.get("strict"),
                     integer=bool(md.get("integer", False)), choices=md.get("choices"),
                     optional=bool(md.get("optional", False)))


#: class -> its declared fields (the metadata of a class never changes once it is made)
_DECLARED: dict = {}


def _declared(cls) -> dict:
    cls = cls if isinstance(cls, type) else type(cls)
    try:
        return _DECLARED[cls]
    except KeyError:
        pass
    out = {f.name: _info(f) for f in dataclasses.fields(cls)}
    _DECLARED[cls] = out
    return out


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
    return _declared(cls).get(name)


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


_SETTINGS: dict = {}


def settings_fields(cls) -> tuple[FieldInfo, ...]:
    """The :class:`FieldInfo` of every field of ``cls`` declared with :func:`quantity`.

    Parameters
    ----------
    cls : type or object
        A dataclass or an instance of one.

    Returns
    -------
    tuple of FieldInfo
        In field order.
    """
    key = cls if isinstance(cls, type) else type(cls)
    try:
        return _SETTINGS[key]
    except KeyError:
        pass
    out = tuple(i for i in _declared(key).values() if i.doc is not None)
    _SETTINGS[key] = out
    return out


def _num(x) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


def bounds_text(info: FieldInfo) -> str:
    """The accepted range of a field in words: ``"> 0"``, ``"in (0, 1]"``, ``"<= 52"``, ``""``.

    Parameters
    ----------
    info : FieldInfo
        The field.

    Returns
    -------
    str
        Empty when the field has no bounds.
    """
    if info.bounds is None:
        return ""
    lo, hi = info.bounds
    s = info.strict or ""
    lo_open, hi_open = s in ("low", "both"), s in ("high", "both")
    if lo is not None and hi is not None:
        return (f"in {'(' if lo_open else '['}{_num(lo)}, {_num(hi)}"
                f"{')' if hi_open else ']'}")
    if lo is not None:
        return f"{'>' if lo_open else '>='} {_num(lo)}"
    if hi is not None:
        return f"{'<' if hi_open else '<='} {_num(hi)}"
    return ""


def describe(info: FieldInfo, *, bounds: bool = True) -> str:
    """One line for docs and generated comments: ``"effective bulk modulus [Pa], > 0"``.

    The unit and range follow the description's first clause; what comes after its first
    ``"; "`` (the value's source) stays at the end:
    ``"moving mass [kg], > 0; paper Table 1"``.

    Parameters
    ----------
    info : FieldInfo
        The field.
    bounds : bool
        Append the accepted range (:func:`bounds_text`) and the choices.

    Returns
    -------
    str
    """
    head, sep, source = (info.doc or "").partition("; ")
    text = head
    if info.unit is not None:
        text += f" [{info.unit}]"
    if bounds:
        rng = bounds_text(info)
        if info.integer:
            rng = f"integer {rng}".strip()
        if rng:
            text += f", {rng}"
        if info.choices:
            text += ", one of " + ", ".join(repr(c) for c in info.choices)
    return text + sep + source


def document_fields(cls):
    """Class decorator: append an ``Attributes`` section built from the declarations to
    ``cls.__doc__`` (what ``help()`` shows; the docs site reads the same metadata).

    Parameters
    ----------
    cls : type
        A dataclass whose fields are declared with :func:`quantity` (apply above
        ``@dataclass``).

    Returns
    -------
    type
        ``cls``.
    """
    import inspect

    lines = ["Attributes", "----------"]
    types = {f.name: f.type if isinstance(f.type, str) else getattr(f.type, "__name__", "")
             for f in dataclasses.fields(cls)}
    for info in settings_fields(cls):
        lines += [f"{info.name} : {types[info.name]}", f"    {describe(info)}"]
    doc = inspect.cleandoc(cls.__doc__ or "")
    cls.__doc__ = doc + "\n\n" + "\n".join(lines) + "\n"
    return cls

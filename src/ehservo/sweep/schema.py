"""The columns of a sweep's rows: their Arrow types and SI units (the Parquet schema of
every part file), and the rows of a batch as a DataFrame.

Units: each column that is a quantity carries its SI unit in the schema's field metadata,
``pyarrow.parquet.read_schema(f).field("plant.beta").metadata[b"unit"] == b"Pa"``, read
from one declaration per column: the settings dataclasses' fields
(:func:`ehservo.fields.field_unit` of BenchParams, SensorParams, a law's class, the settings
dataclass a differentiator takes), the [trajectory] options
(:data:`ehservo.sweep.validate.TRAJ_UNITS`) and the metrics
(:data:`ehservo.simulation.metrics.METRIC_UNITS`). Names, indices and flags carry none; a
field that declares no unit gets none (never a guess).
"""

from __future__ import annotations

import dataclasses
import typing

from .spec import SweepSpec
from .worker import BOOL_METRICS, _metric_names

__all__ = ["UNIT_KEY", "column_units", "part_schema", "schema_units"]

#: key of a column's SI unit in its Arrow field metadata
UNIT_KEY = b"unit"


def _settings_class_unit(cls, name):
    """The unit of option ``name`` of a law or method class: its dataclass field's, or the
    field of a settings dataclass its constructor takes (``ARD(dt, params: ARDParams,
    **overrides)``); None when none declares one."""
    from ..fields import field_unit

    if dataclasses.is_dataclass(cls):
        if any(f.name == name for f in dataclasses.fields(cls)):
            return field_unit(cls, name)
    try:
        hints = typing.get_type_hints(cls.__init__)
    except Exception:  # noqa: BLE001 - an unresolvable annotation: no unit, not an error
        return None
    for hint in hints.values():
        for c in (typing.get_args(hint) or (hint,)):
            if dataclasses.is_dataclass(c) and isinstance(c, type) and any(
                    f.name == name for f in dataclasses.fields(c)):
                return field_unit(c, name)
    return None


def column_units(spec: SweepSpec) -> dict:
    """SI unit of each column of ``spec``'s rows that declares one.

    Parameters
    ----------
    spec : SweepSpec
        The validated spec.

    Returns
    -------
    dict
        Column name -> unit (``"plant.beta"`` -> ``"Pa"``, ``"max_abs_error_m"`` -> ``"m"``);
        columns without a declared unit are absent.
    """
    from ..control.registry import get_controller
    from ..differentiators.registry import get_method
    from ..fields import field_unit
    from ..plant import BenchParams, SensorParams
    from ..simulation.metrics import METRIC_UNITS
    from .validate import TRAJ_UNITS

    units = {"duration": TRAJ_UNITS["duration"]}
    for k, _ in spec.param_forms("trajectory"):
        units[f"trajectory.{k}"] = TRAJ_UNITS.get(k)
    for t, cls in (("plant", BenchParams), ("model", BenchParams), ("sensors", SensorParams)):
        for k, _ in spec.param_forms(t):
            units[f"{t}.{k}"] = field_unit(cls, k)
    for t, get in (("controller", get_controller), ("differentiator", get_method)):
        for name in sorted({c[t] for c in spec.combos}):
            cls = None if name == "exact" else getattr(get(name), "cls", None)
            for k, _ in spec.option_forms(t, name):
                u = _settings_class_unit(cls, k) if cls is not None else None
                if u and units.setdefault(f"{t}.{k}", u) != u:
                    units[f"{t}.{k}"] = None  # two laws, two units: none is the column's
    units.update(METRIC_UNITS)
    return {k: u for k, u in units.items() if u}


def schema_units(schema) -> dict:
    """Column name -> SI unit of an Arrow schema (a part file's, :func:`part_schema`).

    Parameters
    ----------
    schema : pyarrow.Schema
        E.g. ``pyarrow.parquet.read_schema(part_file)``.

    Returns
    -------
    dict
        The columns whose field metadata carries a unit.
    """
    return {f.name: f.metadata[UNIT_KEY].decode() for f in schema
            if f.metadata and UNIT_KEY in f.metadata}


def _frame(rows, spec: SweepSpec):
    """``rows`` (dicts, as :func:`ehservo.sweep.worker.run_one` returns them, in run order)
    as a DataFrame (metrics float64 [SI], ``error`` str).

    Built column by column with the dtypes set at construction (0.5 ms for 50 rows, against
    2 ms for frame-then-astype); a sweep makes one at its end
    (:func:`ehservo.sweep.cluster._one_frame`), not one per batch.
    """
    import numpy as np
    import pandas as pd

    floats = set(_metric_names()) - set(BOOL_METRICS)
    # the union of the rows' keys, in order: a law's options are columns of its rows only
    # (a linear row has no controller.c1); missing values are None, NaN in float columns
    keys = dict.fromkeys(k for r in rows for k in r)
    cols = {}
    for k in keys:
        vals = [r.get(k) for r in rows]
        if k in floats:
            cols[k] = np.array(vals, dtype=np.float64)
        elif k == "error":
            cols[k] = [str(v) for v in vals]
        else:
            cols[k] = vals
    return pd.DataFrame(cols)


def _kind(values):
    """Arrow type of a settings column from the values the spec can give it."""
    import pyarrow as pa

    vals = [v for v in values if v is not None]
    if not vals:
        return pa.null()
    if all(isinstance(v, bool) for v in vals):
        return pa.bool_()
    if all(isinstance(v, int) and not isinstance(v, bool) for v in vals):
        return pa.int64()
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
        return pa.float64()
    return pa.string()


def part_schema(spec: SweepSpec):
    """The Arrow schema of every part file of ``spec`` (the same columns and types in each,
    whichever combinations a part holds), each quantity's field with its SI unit in its
    metadata (:func:`column_units`); without the file's metadata (the spec)."""
    import pyarrow as pa

    from .validate import _AXIS_KEYS

    cols = [(k, pa.int64()) for k in ("run", "combo", "draw", "seed")]
    for k in _AXIS_KEYS:
        cols.append((k, _kind([c[k] for c in spec.combos])))
    for t in ("trajectory", "plant", "model", "sensors"):
        for k, form in spec.param_forms(t):
            cols.append((f"{t}.{k}", _kind(form.type_samples())))
    for t in ("controller", "differentiator"):
        found = {}
        for name in sorted({c[t] for c in spec.combos}):
            for k, form in spec.option_forms(t, name):
                found.setdefault(k, []).extend(form.type_samples())
        for k in sorted(found):  # None in the rows of a name without the key
            cols.append((f"{t}.{k}", _kind(found[k])))
    for m in _metric_names():
        cols.append((m, pa.bool_() if m in BOOL_METRICS else pa.float64()))
    cols += [("status", pa.string()), ("error", pa.string())]
    units = column_units(spec)
    return pa.schema([pa.field(k, typ, metadata={UNIT_KEY: units[k].encode()} if k in units
                               else None) for k, typ in cols])

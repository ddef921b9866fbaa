"""The rules of a sweep spec, checked once, on the client, before any run:
:class:`~ehservo.sweep.spec.SweepSpec` calls these functions while it is built, and the tasks
receive the validated spec (no task parses or validates it again). Every failure is a
:class:`SpecError` naming the table and key. The arguments of
:func:`ehservo.sweep.run_sweep` are checked by :mod:`ehservo.sweep.arguments`."""

from __future__ import annotations

import json
import math
from dataclasses import fields, replace

from ._base import SpecError, _hint, _is_num
from .forms import form_of, is_options_table, parse_form

__all__ = ["MAX_COMBINATIONS", "MAX_DURATION_S", "MAX_RUNS", "METRICS_FROM_S", "TRAJ_UNITS",
           "validate_axes", "validate_params"]

#: most combinations of a spec (the product of its axes, counted before expanding them)
MAX_COMBINATIONS = 10_000
#: most runs of a spec (combinations x [sweep] runs): ~1.4 h of CPU at 5 ms per run
MAX_RUNS = 1_000_000
#: longest simulated run [s] (as ``ehservo run``)
MAX_DURATION_S = 3600.0
#: default start of the metrics window [s] (simulate()'s)
METRICS_FROM_S = 1.0
#: control period of a sweep's runs [s] (simulate()'s default); a sine's frequency must stay
#: below its Nyquist frequency
_DT = 1e-3

_SWEEP_KEYS = {"runs", "seed", "trajectory", "controller", "differentiator", "duration",
               "batch", "delay", "metrics_from"}
_AXIS_KEYS = ("trajectory", "controller", "differentiator", "duration", "delay")
_TABLES = ("sweep", "trajectory", "plant", "model", "sensors", "controller", "differentiator")
#: options of each trajectory, their defaults
_TRAJ_OPTS = {"quintic": {"distance": 0.05, "move_time": 1.0, "hold_before": 1.0,
                          "hold_after": 2.0},
              "sine": {"amplitude": 0.05, "frequency": 0.5}}
#: SI unit of each [trajectory] option (and of the [sweep] duration)
TRAJ_UNITS = {"distance": "m", "move_time": "s", "hold_before": "s", "hold_after": "s",
              "amplitude": "m", "frequency": "Hz", "duration": "s"}


# ---- names and repeated values --------------------------------------------------------------
def _same_key(v):
    """Key under which two axis values are the same value (2 == 2.0, but True is not 1)."""
    if isinstance(v, bool):
        return ("bool", v)
    if _is_num(v):
        return ("num", float(v))
    return ("json", json.dumps(v, sort_keys=True))


def _unique(vals):
    """``vals`` without repeated values (first kept, order kept)."""
    seen, out = set(), []
    for v in vals:
        k = _same_key(v)
        if k not in seen:
            seen.add(k)
            out.append(v)
    return out


def canonical_name(spec, table, name):
    """The registry's name of a controller / differentiator (``"Backstepping"`` ->
    ``"backstepping"``), else SpecError.

    Parameters
    ----------
    spec : SweepSpec
        The spec being built (its ``source``, ``tables``, ``runs`` read).
    table : str
        ``"controller"`` or ``"differentiator"``.
    name : str
        The name as written in the spec.
    """
    from ..control.registry import controller_names, get_controller
    from ..differentiators.registry import get_method, method_names

    if not isinstance(name, str):
        raise SpecError(f"{spec.source}: [sweep] {table}: names are strings, got {name!r}")
    known = (controller_names(loop=True) if table == "controller"
             else method_names(loop=True) + ["exact"])
    if table == "differentiator" and name.strip().lower() == "exact":
        return "exact"  # simulate()'s true derivatives: no registered method
    try:  # the registry's own spellings and aliases, resolved once here
        info = (get_controller if table == "controller" else get_method)(name)
    except ValueError as exc:
        raise SpecError(f"{spec.source}: [sweep] {table} = {name!r}: {exc}") from None
    if info.name not in known:
        raise SpecError(f"{spec.source}: [sweep] {table} = {name!r}: no compiled "
                        f"closed-loop kernel; choose from {known}")
    return info.name


def _grid_lists(spec):
    """Every ``{ grid = [...] }`` dict of the tables (flat and [table.NAME])."""
    for t, tab in spec.tables.items():
        for v in tab.values():
            if isinstance(v, dict) and isinstance(v.get("grid"), list) and len(v) == 1:
                yield v
            elif isinstance(v, dict) and t in ("controller", "differentiator"):
                for vv in v.values():
                    if (isinstance(vv, dict) and isinstance(vv.get("grid"), list)
                            and len(vv) == 1):
                        yield vv


def n_values(spec, sw):
    """Number of values of the list-valued [sweep] keys and of the grids.

    Parameters
    ----------
    spec : SweepSpec
        The spec being built (its ``source``, ``tables``, ``runs`` read).
    sw : dict
        Its ``[sweep]`` table.
    """
    n = sum(len(v) for k in _AXIS_KEYS if isinstance(v := sw.get(k), list))
    return n + sum(len(g["grid"]) for g in _grid_lists(spec))


def merge_repeats(spec, sw):
    """Canonical names, and each axis's repeated values merged (in place).

    Parameters
    ----------
    spec : SweepSpec
        The spec being built (its ``source``, ``tables``, ``runs`` read).
    sw : dict
        Its ``[sweep]`` table.
    """
    for t in ("controller", "differentiator"):
        v = sw[t]
        if isinstance(v, list) and not v:
            continue  # refused by validate_axes
        names = [canonical_name(spec, t, n) for n in (v if isinstance(v, list) else [v])]
        sw[t] = _unique(names) if isinstance(v, list) else names[0]
        tab = spec.tables[t]
        for k in list(tab):  # [controller.Backstepping] -> [controller.backstepping]
            if not is_options_table(tab[k]) or k in names:
                continue
            try:
                canon = canonical_name(spec, t, k)
            except SpecError:
                continue
            if canon in names:
                if canon in tab:
                    raise SpecError(f"{spec.source}: [{t}.{k}] and [{t}.{canon}] name the "
                                    "same method; give its options in one table")
                tab[canon] = tab.pop(k)
    for k in _AXIS_KEYS:
        if isinstance(sw.get(k), list):
            sw[k] = _unique(sw[k])
    for g in _grid_lists(spec):
        g["grid"] = _unique(g["grid"])


# ---- size --------------------------------------------------------------------------------
def check_count(spec, sw):
    """Refuse (SpecError with the count and the cap) more than MAX_COMBINATIONS
    combinations or MAX_RUNS runs, counted from the axes' lengths (exactly the number
    the spec's expansion builds).

    Parameters
    ----------
    spec : SweepSpec
        The spec being built (its ``source``, ``tables``, ``runs`` read).
    sw : dict
        Its ``[sweep]`` table.
    """
    def n(v):
        return max(len(v), 1) if isinstance(v, list) else 1

    count = 1
    for k in ("trajectory", "duration", "delay"):
        count *= n(sw.get(k))
    for t in ("trajectory", "plant", "model", "sensors"):
        for v in spec.tables[t].values():
            if isinstance(v, dict) and "grid" in v:
                count *= n(v["grid"])
    for t in ("controller", "differentiator"):
        tab = spec.tables[t]
        per_name = 0
        for name in (sw[t] if isinstance(sw[t], list) else [sw[t]]):
            m = 1
            sub = tab.get(name)
            if is_options_table(sub):
                for vv in sub.values():
                    if isinstance(vv, dict) and "grid" in vv:
                        m *= n(vv["grid"])
            per_name += m
        count *= max(per_name, 1)
        for v in tab.values():
            if isinstance(v, dict) and "grid" in v:
                count *= n(v["grid"])
    if count > MAX_COMBINATIONS:
        raise SpecError(f"{spec.source}: {count} combinations (the product of the list "
                        f"and grid axes), more than the cap of {MAX_COMBINATIONS}; "
                        "sweep fewer values, or draw them ({ uniform = [lo, hi] })")
    if count * spec.runs > MAX_RUNS:
        raise SpecError(f"{spec.source}: {count} combinations x {spec.runs} runs = "
                        f"{count * spec.runs} runs, more than the cap of {MAX_RUNS} runs")


# ---- the axes and the trajectory -----------------------------------------------------------
def axis_values(spec, sw, key):
    """The values of a [sweep] key (a list, or one value); SpecError for an empty list.

    Parameters
    ----------
    spec : SweepSpec
        The spec being built (its ``source``, ``tables``, ``runs`` read).
    sw : dict
        Its ``[sweep]`` table.
    key : str
        The key (``"controller"``, ``"duration"``, ...).
    """
    v = sw.get(key)
    vals = v if isinstance(v, list) else [v]
    if not vals:
        raise SpecError(f"{spec.source}: [sweep] {key}: empty list")
    return vals


def validate_axes(spec, sw):
    """The [sweep] axes and the [trajectory] table; sets ``spec.metrics_from`` [s] and
    ``spec.window_warning``.

    Parameters
    ----------
    spec : SweepSpec
        The spec being built (its ``source``, ``tables``, ``runs`` read).
    sw : dict
        Its ``[sweep]`` table.
    """
    src = spec.source
    for tr in axis_values(spec, sw, "trajectory"):
        if tr not in _TRAJ_OPTS:
            raise SpecError(f"{src}: [sweep] trajectory: {tr!r} is not one of "
                            f"{sorted(_TRAJ_OPTS)}")
    for d in axis_values(spec, sw, "duration"):
        if d is not None and not (_is_num(d) and math.isfinite(d) and 0 < d
                                  <= MAX_DURATION_S):
            raise SpecError(f"{src}: [sweep] duration: seconds, > 0 and at most "
                            f"{MAX_DURATION_S:g}, got {d!r}")
    for d in axis_values(spec, sw, "delay"):
        if not isinstance(d, bool):
            raise SpecError(f"{src}: [sweep] delay: true or false, got {d!r}")
    topt = spec.tables["trajectory"]
    trajs = axis_values(spec, sw, "trajectory")
    allowed = set().union(*(_TRAJ_OPTS[t] for t in trajs)) | {"duration"}
    for k, v in topt.items():
        if k not in allowed:
            raise SpecError(f"{src}: [trajectory] {k}: unknown option{_hint(k, allowed)}; "
                            f"allowed for {trajs}: {sorted(allowed)}")
        if not (_is_num(v) and math.isfinite(v) and v >= 0):
            raise SpecError(f"{src}: [trajectory] {k}: a constant number >= 0 (SI), "
                            f"got {v!r}")
    if "sine" in trajs and not topt.get("frequency", 0.5) < 0.5 / _DT:
        raise SpecError(f"{src}: [trajectory] frequency: below the Nyquist frequency "
                        f"{0.5 / _DT:g} Hz of the {_DT * 1e3:g} ms control period, got "
                        f"{topt['frequency']!r}")
    if "duration" in topt and not 0 < topt["duration"] <= MAX_DURATION_S:
        raise SpecError(f"{src}: [trajectory] duration: seconds, > 0 and at most "
                        f"{MAX_DURATION_S:g}, got {topt['duration']!r}")
    for tr in trajs:
        try:
            spec.trajectory(tr, None)
        except ValueError as exc:
            raise SpecError(f"{src}: [trajectory]: {exc}") from None
    # the metrics window: by default 1 s, or from the start of a quintic move that
    # starts earlier, so that max_abs_error_m covers the motion
    start = topt.get("hold_before", _TRAJ_OPTS["quintic"]["hold_before"])
    if sw.get("metrics_from") is None:
        sw["metrics_from"] = (min(METRICS_FROM_S, start) if "quintic" in trajs
                              else METRICS_FROM_S)
    spec.metrics_from = float(sw["metrics_from"])
    spec.window_warning = ""
    if "quintic" in trajs and spec.metrics_from > start:
        spec.window_warning = (
            f"{src}: [sweep] metrics_from = {spec.metrics_from:g} s starts after the move "
            f"(at hold_before = {start:g} s): the metrics miss part of the motion")
    for tr in trajs:
        for d in axis_values(spec, sw, "duration"):
            length = d if d is not None else spec.trajectory(tr, None).t_end
            if length > MAX_DURATION_S:
                raise SpecError(f"{src}: [trajectory]: the {tr} trajectory lasts "
                                f"{length:g} s, more than the {MAX_DURATION_S:g} s cap; "
                                "give [sweep] duration")
            if length <= spec.metrics_from:
                raise SpecError(f"{src}: [sweep] duration: runs of {length:g} s ({tr}) end "
                                f"before the metrics window starts (metrics_from = "
                                f"{spec.metrics_from:g} s); make them longer or lower "
                                "metrics_from")
    from ..plant import BenchParams

    half = 0.5 * BenchParams().l
    if "quintic" in trajs and abs(topt.get("distance", 0.05)) >= half:
        raise SpecError(f"{src}: [trajectory] distance: must fit the stroke from "
                        f"mid-stroke (< {half} m)")
    if "sine" in trajs and abs(topt.get("amplitude", 0.05)) >= half:
        raise SpecError(f"{src}: [trajectory] amplitude: must fit the stroke (< {half} m)")


# ---- the parameter tables ------------------------------------------------------------------
def _check_pairs(where, base, table):
    """Every pair of fields of ``table`` at every pair of their candidate values, together:
    the cross-field checks of the dataclass (BenchParams: p_min < pT < pP) see the values
    that runs would combine, before any run (issue 24: a traceback, or an error row per run)."""
    cands = {}
    for k, v in table.items():  # numbers: their extremes (the cross-field checks are orders)
        c = form_of(v).candidates(getattr(base, k))
        cands[k] = sorted({min(c), max(c)}) if all(_is_num(x) for x in c) else c[:20]
    keys = list(cands)
    for i, k1 in enumerate(keys):
        for k2 in keys[i + 1:]:
            for c1 in cands[k1]:
                for c2 in cands[k2]:
                    try:
                        replace(base, **{k1: c1, k2: c2})
                    except (ValueError, TypeError) as exc:
                        raise SpecError(f"{where} {k1} = {c1!r} with {k2} = {c2!r}: {exc}"
                                        ) from None


def _dataclass_check(spec, table, cls, base):
    where = f"{spec.source}: [{table}]"
    names = [f.name for f in fields(cls)]
    for k, v in spec.tables[table].items():
        if k not in names:
            raise SpecError(f"{where} {k}: unknown parameter{_hint(k, names)} of "
                            f"{cls.__name__}")
        form = parse_form(f"{where} {k}", v)
        default = getattr(base, k)
        if form.continuous and not _is_num(default):
            raise SpecError(f"{where} {k}: {form.key} needs a numeric parameter")
        if form.continuous and isinstance(default, int):
            raise SpecError(f"{where} {k}: an integer parameter cannot be drawn from "
                            f"{form.key} (it gives fractions); use {{ choice = [...] }} "
                            "or { grid = [...] }")
        for c in form.candidates(default):
            try:
                replace(base, **{k: c})
            except (ValueError, TypeError) as exc:
                raise SpecError(f"{where} {k} = {c!r}: {exc}") from None
    _check_pairs(where, base, spec.tables[table])


def validate_params(spec) -> dict:
    """The [plant], [sensors], [model] fields against their dataclasses, and the controller
    / differentiator options against the laws' and methods' own constructors.

    Parameters
    ----------
    spec : SweepSpec
        The spec being built (its ``source``, ``tables``, ``runs`` read).

    Returns
    -------
    dict
        Table -> the instance whose fields the table's values replace in a run (the
        defaults; [model]: the design model of the nominal plant), None for [trajectory].
    """
    from ..control import design_params
    from ..plant import BenchParams, SensorParams

    bases = {"plant": BenchParams(), "sensors": SensorParams(), "trajectory": None}
    _dataclass_check(spec, "plant", BenchParams, bases["plant"])
    _dataclass_check(spec, "sensors", SensorParams, bases["sensors"])
    bases["model"] = design_params(spec.nominal_plant())
    _dataclass_check(spec, "model", BenchParams, bases["model"])
    named = [(t, axis_values(spec, spec.doc["sweep"], t)) for t in ("controller",
                                                                      "differentiator")]
    for table, names in named:
        for k, v in spec.tables[table].items():
            if is_options_table(v) and k in names:
                items = [(f"[{table}.{k}] {kk}", vv) for kk, vv in v.items()]
            else:
                items = [(f"[{table}] {k}", v)]
            for where, vv in items:
                if parse_form(f"{spec.source}: {where}", vv).key == "relative":
                    raise SpecError(f"{spec.source}: {where}: 'relative' scales a default "
                                    f"value, and {table} options have none here; give "
                                    "the range itself, e.g. { uniform = [lo, hi] }")
        for name in names:
            if not isinstance(name, str):
                raise SpecError(f"{spec.source}: [sweep] {table}: names are strings, "
                                f"got {name!r}")
            _check_names(spec, table, name)
    return bases


def _check_names(spec, table, name):
    """Build the controller / differentiator with each candidate option value (the
    errors of simulate()'s own constructors, with the key named)."""
    from ..plant import BenchParams
    from ..simulation import controllers

    opts = spec._options_for(table, name)
    bases = {k: form_of(v).candidates(None) for k, v in opts.items()}
    probe = {k: c[0] for k, c in bases.items()}
    keys = list(bases) or [None]
    for k in keys:
        for c in (bases[k] if k else [None]):
            o = dict(probe)
            if k:
                o[k] = c
            try:
                if table == "controller":  # the builders simulate() uses for the loop
                    controllers.make(name, BenchParams(), None, o, dt=_DT)
                else:
                    controllers.loop_differentiator(name, _DT, o)
            except (ValueError, TypeError) as exc:
                what = f"[{table}] {k} = {c!r}" if k else f"[sweep] {table} = {name!r}"
                raise SpecError(f"{spec.source}: {what}: {exc}") from None

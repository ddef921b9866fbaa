"""Sweep specification: parse and validate the TOML (or dict) spec, expand it into runs.

A spec (see :func:`load_spec`)::

    [sweep]
    runs = 200                 # Monte Carlo draws per combination of the list-valued keys
    seed = 1
    trajectory = "quintic"     # "quintic" (paper's move with holds) or "sine"
    controller = ["backstepping", "linear"]   # a name or a list (a list = one more axis)
    differentiator = "ard"
    duration = 4.0             # s (default: the trajectory's length), at most 3600 s
    metrics_from = 1.0         # s, start of the metrics window (default: 1 s, or the start
                               # of a quintic move when it starts earlier)
    delay = false              # one-sample computation delay (true/false, or a list)
    batch = 20                 # runs per Dask task (default: automatic)
    [trajectory]               # constants: quintic distance, move_time, hold_before,
                               # hold_after [m, s]; sine amplitude [m], frequency [Hz]
    [plant]                    # BenchParams fields of the simulated bench
    beta = { relative = [-0.2, 0.2] }
    [model]                    # the controller's design model (default: nominal)
    [sensors]                  # SensorParams fields
    [controller]               # options of every listed law; [controller.NAME] for one law
    [differentiator]           # options; [differentiator.NAME] for one method

Value forms: a constant, ``{ uniform = [lo, hi] }``, ``{ relative = [lo, hi] }`` (the
default times ``1 + U(lo, hi)``), ``{ normal = [mean, sd] }``, ``{ choice = [...] }`` (drawn
per run) and ``{ grid = [...] }`` (one more axis: grids and list-valued ``[sweep]`` keys
multiply into the combinations).

Seeds: draw ``r`` (``0 <= r < runs``) takes ``SeedSequence(seed).spawn(runs)[r]``; every
combination sees the same ``runs`` draws (paired comparisons: two controllers meet the same
benches and noise), so a run's values depend only on (spec, combination, draw), never on
the number of workers or the order in which runs finish.

Bounds: at most :data:`MAX_COMBINATIONS` combinations and :data:`MAX_RUNS` runs, counted
from the lengths of the axes before any combination is built. Values repeated in an axis
(``duration = [2, 2.0]``, ``"Backstepping"`` beside ``"backstepping"``) are one value.
"""

from __future__ import annotations

import copy
import difflib
import json
import math
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np

from ..io import SignalFileError, read_toml

__all__ = ["FORMS", "MAX_COMBINATIONS", "MAX_DURATION_S", "MAX_RUNS", "Run", "SpecError",
           "SweepSpec", "load_spec"]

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

#: value forms of the parameter tables
FORMS = ("uniform", "relative", "normal", "choice", "grid")
_SWEEP_KEYS = {"runs", "seed", "trajectory", "controller", "differentiator", "duration",
               "batch", "delay", "metrics_from"}
_AXIS_KEYS = ("trajectory", "controller", "differentiator", "duration", "delay")
_TABLES = ("sweep", "trajectory", "plant", "model", "sensors", "controller", "differentiator")
_TRAJ_OPTS = {"quintic": {"distance": 0.05, "move_time": 1.0, "hold_before": 1.0,
                          "hold_after": 2.0},
              "sine": {"amplitude": 0.05, "frequency": 0.5}}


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


def _check_form(where, val):
    """Validate one value: a constant or a one-key dict of :data:`FORMS`; returns it."""
    if not isinstance(val, dict):
        if isinstance(val, list):
            raise SpecError(f"{where}: a list is not a value; write {{ choice = [...] }} or "
                            f"{{ grid = [...] }}")
        if _is_num(val) and not math.isfinite(val):
            raise SpecError(f"{where}: must be finite, got {val!r}")
        return val
    if len(val) != 1 or next(iter(val)) not in FORMS:
        raise SpecError(f"{where}: unknown form {sorted(val)}; use one of {list(FORMS)} "
                        f"(e.g. {{ uniform = [lo, hi] }})")
    form, arg = next(iter(val.items()))
    if not isinstance(arg, list) or not arg:
        raise SpecError(f"{where}: {form} needs a non-empty list, got {arg!r}")
    if form in ("uniform", "relative", "normal"):
        if len(arg) != 2 or not all(_is_num(a) and math.isfinite(a) for a in arg):
            raise SpecError(f"{where}: {form} needs two finite numbers, got {arg!r}")
        if form in ("uniform", "relative") and arg[0] > arg[1]:
            raise SpecError(f"{where}: {form} = [lo, hi] needs lo <= hi, got {arg!r}")
        if form == "normal" and arg[1] < 0:
            raise SpecError(f"{where}: normal = [mean, sd] needs sd >= 0, got {arg!r}")
        if form == "relative" and arg[0] <= -1:
            raise SpecError(f"{where}: relative = [lo, hi] needs lo > -1 (the factor 1 + lo "
                            f"must stay positive), got {arg!r}")
    return val


def _candidates(val, default):
    """Values a form can take, for validation: constants, bounds, every listed value."""
    if not isinstance(val, dict):
        return [val]
    form, arg = next(iter(val.items()))
    if form == "uniform":
        return list(arg)
    if form == "relative":
        return [default * (1 + a) for a in arg]
    if form == "normal":
        return [arg[0]]
    return list(arg)


def _check_pairs(where, base, table):
    """Every pair of fields of ``table`` at every pair of their candidate values, together:
    the cross-field checks of the dataclass (BenchParams: p_min < pT < pP) see the values
    that runs would combine, before any run (issue 24: a traceback, or an error row per run)."""
    cands = {}
    for k, v in table.items():  # numbers: their extremes (the cross-field checks are orders)
        c = _candidates(v, getattr(base, k))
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


@dataclass(frozen=True)
class Run:
    """One run of a sweep: its index, combination, draw and noise seed, and its settings."""

    run: int  # global run index: combination * runs + draw
    combo: int  # combination index
    draw: int  # Monte Carlo draw index (same draws in every combination)
    seed: int  # sensor-noise seed of simulate() (from the draw's SeedSequence)
    settings: dict  # axis values and drawn values, column name -> value


class SweepSpec:
    """A validated sweep specification (usually from :func:`load_spec`); :class:`SpecError`
    names the table and key at fault (``spec.toml: [plant] beta: ...``).

    Parameters
    ----------
    doc : dict
        The spec's tables (the TOML structure of the module docstring); copied.
    source : str
        Name of the spec in error messages (the file's path).

    Attributes
    ----------
    doc : dict
        The spec as given, ``[sweep]`` trajectory, controller, differentiator, delay filled in.
    runs : int
        Monte Carlo draws per combination.
    seed : int
        Root of the draws' ``numpy.random.SeedSequence``.
    batch : int or None
        Runs per Dask task (``[sweep] batch``), None for automatic batching.
    combos : list of dict
        Per combination: axis name (``controller``, ``plant.beta`` of a grid) -> value.
    """

    def __init__(self, doc: dict, source: str = "spec"):
        self.source = source
        doc = copy.deepcopy(doc)
        if not isinstance(doc, dict):
            raise SpecError(f"{source}: a spec is a table (dict), got {type(doc).__name__}")
        bad = set(doc) - set(_TABLES)
        if bad:
            b = sorted(bad)[0]
            raise SpecError(f"{source}: unknown table [{b}]{_hint(b, _TABLES)}; allowed: "
                            f"{list(_TABLES)}")
        sw = doc.get("sweep")
        if not isinstance(sw, dict):
            raise SpecError(f"{source}: missing [sweep] table (runs, seed, trajectory, ...)")
        for k in sw:
            if k not in _SWEEP_KEYS:
                raise SpecError(f"{source}: [sweep] {k}: unknown key{_hint(k, _SWEEP_KEYS)}; "
                                f"allowed: {sorted(_SWEEP_KEYS)}")
        self.runs = sw.get("runs", 100)
        if not _is_int(self.runs, 1):
            raise SpecError(f"{source}: [sweep] runs: must be an integer >= 1, got {self.runs!r}")
        self.seed = sw.get("seed", 0)
        if not _is_int(self.seed, 0):
            raise SpecError(f"{source}: [sweep] seed: must be an integer >= 0, got {self.seed!r}")
        self.batch = _check_batch(sw.get("batch"), f"{source}: [sweep] batch")
        if self.runs > MAX_RUNS:
            raise SpecError(f"{source}: [sweep] runs: {self.runs} runs per combination, more "
                            f"than the cap of {MAX_RUNS} runs of a sweep")
        mf = sw.get("metrics_from")
        if mf is not None and not (_is_num(mf) and math.isfinite(mf) and mf >= 0):
            raise SpecError(f"{source}: [sweep] metrics_from: seconds >= 0 (the start of the "
                            f"metrics window), got {mf!r}")
        # defaults written in, so that a spec that spells one out is the same spec
        sw["runs"], sw["seed"] = self.runs, self.seed
        sw.setdefault("duration", None)
        sw.setdefault("trajectory", "quintic")
        sw.setdefault("controller", "backstepping")
        sw.setdefault("differentiator", "ard")
        sw.setdefault("delay", False)
        self.doc = doc
        self.tables = {t: doc.get(t, {}) for t in _TABLES[1:]}
        for t, tab in self.tables.items():
            if not isinstance(tab, dict):
                raise SpecError(f"{source}: [{t}] must be a table, got {tab!r}")
        n_before = self._n_values(sw)
        self._merge_repeats(sw)
        #: True when repeated axis values were merged (2 and 2.0, two spellings of a name)
        self.merged = self._n_values(sw) < n_before
        self._check_count(sw)  # before anything is built, from the axes' lengths
        self._validate_axes(sw)
        self._validate_params()
        self.combos = self._expand()

    def __getstate__(self):  # what travels to the workers: no cached Arrow schema
        state = dict(self.__dict__)
        state.pop("_part_schema", None)
        return state

    # ---- size ----------------------------------------------------------------------------
    def _canonical_name(self, table, name):
        """The registry's name of a controller / differentiator (``"Backstepping"`` ->
        ``"backstepping"``), else SpecError."""
        from ..control.registry import controller_names, get_controller
        from ..differentiators.registry import get_method, method_names

        if not isinstance(name, str):
            raise SpecError(f"{self.source}: [sweep] {table}: names are strings, got {name!r}")
        known = (controller_names(loop=True) if table == "controller"
                 else method_names(loop=True) + ["exact"])
        key = name.strip().lower().replace("-", "_")
        if key in known:
            return key
        try:  # aliases ("classic") resolve through the registry
            info = (get_controller if table == "controller" else get_method)(name)
        except ValueError as exc:
            raise SpecError(f"{self.source}: [sweep] {table} = {name!r}: {exc}") from None
        if info.name not in known:
            raise SpecError(f"{self.source}: [sweep] {table} = {name!r}: no compiled "
                            f"closed-loop kernel; choose from {known}")
        return info.name

    def _grid_lists(self):
        """Every ``{ grid = [...] }`` dict of the tables (flat and [table.NAME])."""
        for t, tab in self.tables.items():
            for v in tab.values():
                if isinstance(v, dict) and isinstance(v.get("grid"), list) and len(v) == 1:
                    yield v
                elif isinstance(v, dict) and t in ("controller", "differentiator"):
                    for vv in v.values():
                        if (isinstance(vv, dict) and isinstance(vv.get("grid"), list)
                                and len(vv) == 1):
                            yield vv

    def _n_values(self, sw):
        n = sum(len(v) for k in _AXIS_KEYS if isinstance(v := sw.get(k), list))
        return n + sum(len(g["grid"]) for g in self._grid_lists())

    def _merge_repeats(self, sw):
        """Canonical names, and each axis's repeated values merged (in place)."""
        for t in ("controller", "differentiator"):
            v = sw[t]
            if isinstance(v, list) and not v:
                continue  # refused by _validate_axes
            names = [self._canonical_name(t, n) for n in (v if isinstance(v, list) else [v])]
            sw[t] = _unique(names) if isinstance(v, list) else names[0]
            tab = self.tables[t]
            for k in list(tab):  # [controller.Backstepping] -> [controller.backstepping]
                sub = tab[k]
                if not (isinstance(sub, dict) and not set(sub) & set(FORMS)) or k in names:
                    continue
                try:
                    canon = self._canonical_name(t, k)
                except SpecError:
                    continue
                if canon in names:
                    if canon in tab:
                        raise SpecError(f"{self.source}: [{t}.{k}] and [{t}.{canon}] name the "
                                        "same method; give its options in one table")
                    tab[canon] = tab.pop(k)
        for k in _AXIS_KEYS:
            if isinstance(sw.get(k), list):
                sw[k] = _unique(sw[k])
        for g in self._grid_lists():
            g["grid"] = _unique(g["grid"])

    def _check_count(self, sw):
        """Refuse (SpecError with the count and the cap) more than MAX_COMBINATIONS
        combinations or MAX_RUNS runs, counted from the axes' lengths (exactly the number
        :meth:`_expand` builds)."""
        def n(v):
            return max(len(v), 1) if isinstance(v, list) else 1

        count = 1
        for k in ("trajectory", "duration", "delay"):
            count *= n(sw.get(k))
        for t in ("trajectory", "plant", "model", "sensors"):
            for v in self.tables[t].values():
                if isinstance(v, dict) and "grid" in v:
                    count *= n(v["grid"])
        for t in ("controller", "differentiator"):
            tab = self.tables[t]
            per_name = 0
            for name in (sw[t] if isinstance(sw[t], list) else [sw[t]]):
                m = 1
                sub = tab.get(name)
                if isinstance(sub, dict) and not set(sub) & set(FORMS):
                    for vv in sub.values():
                        if isinstance(vv, dict) and "grid" in vv:
                            m *= n(vv["grid"])
                per_name += m
            count *= max(per_name, 1)
            for v in tab.values():
                if isinstance(v, dict) and "grid" in v:
                    count *= n(v["grid"])
        if count > MAX_COMBINATIONS:
            raise SpecError(f"{self.source}: {count} combinations (the product of the list "
                            f"and grid axes), more than the cap of {MAX_COMBINATIONS}; "
                            "sweep fewer values, or draw them ({ uniform = [lo, hi] })")
        if count * self.runs > MAX_RUNS:
            raise SpecError(f"{self.source}: {count} combinations x {self.runs} runs = "
                            f"{count * self.runs} runs, more than the cap of {MAX_RUNS} runs")

    # ---- validation ----------------------------------------------------------------------
    def _axis_values(self, sw, key):
        v = sw.get(key)
        vals = v if isinstance(v, list) else [v]
        if not vals:
            raise SpecError(f"{self.source}: [sweep] {key}: empty list")
        return vals

    def _validate_axes(self, sw):
        src = self.source
        for tr in self._axis_values(sw, "trajectory"):
            if tr not in _TRAJ_OPTS:
                raise SpecError(f"{src}: [sweep] trajectory: {tr!r} is not one of "
                                f"{sorted(_TRAJ_OPTS)}")
        for d in self._axis_values(sw, "duration"):
            if d is not None and not (_is_num(d) and math.isfinite(d) and 0 < d
                                      <= MAX_DURATION_S):
                raise SpecError(f"{src}: [sweep] duration: seconds, > 0 and at most "
                                f"{MAX_DURATION_S:g}, got {d!r}")
        for d in self._axis_values(sw, "delay"):
            if not isinstance(d, bool):
                raise SpecError(f"{src}: [sweep] delay: true or false, got {d!r}")
        topt = self.tables["trajectory"]
        trajs = self._axis_values(sw, "trajectory")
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
                self.trajectory(tr, None)
            except ValueError as exc:
                raise SpecError(f"{src}: [trajectory]: {exc}") from None
        # the metrics window: by default 1 s, or from the start of a quintic move that
        # starts earlier, so that max_abs_error_m covers the motion
        start = topt.get("hold_before", _TRAJ_OPTS["quintic"]["hold_before"])
        if sw.get("metrics_from") is None:
            sw["metrics_from"] = (min(METRICS_FROM_S, start) if "quintic" in trajs
                                  else METRICS_FROM_S)
        self.metrics_from = float(sw["metrics_from"])
        #: a warning when the metrics window starts after the motion does (else "")
        self.window_warning = ""
        if "quintic" in trajs and self.metrics_from > start:
            self.window_warning = (
                f"{src}: [sweep] metrics_from = {self.metrics_from:g} s starts after the move "
                f"(at hold_before = {start:g} s): the metrics miss part of the motion")
        for tr in trajs:
            for d in self._axis_values(sw, "duration"):
                length = d if d is not None else self.trajectory(tr, None).t_end
                if length > MAX_DURATION_S:
                    raise SpecError(f"{src}: [trajectory]: the {tr} trajectory lasts "
                                    f"{length:g} s, more than the {MAX_DURATION_S:g} s cap; "
                                    "give [sweep] duration")
                if length <= self.metrics_from:
                    raise SpecError(f"{src}: [sweep] duration: runs of {length:g} s ({tr}) end "
                                    f"before the metrics window starts (metrics_from = "
                                    f"{self.metrics_from:g} s); make them longer or lower "
                                    "metrics_from")
        from ..plant import BenchParams

        half = 0.5 * BenchParams().l
        if "quintic" in trajs and abs(topt.get("distance", 0.05)) >= half:
            raise SpecError(f"{src}: [trajectory] distance: must fit the stroke from "
                            f"mid-stroke (< {half} m)")
        if "sine" in trajs and abs(topt.get("amplitude", 0.05)) >= half:
            raise SpecError(f"{src}: [trajectory] amplitude: must fit the stroke (< {half} m)")

    def _dataclass_check(self, table, cls, base, extra_ok=()):
        where = f"{self.source}: [{table}]"
        names = [f.name for f in fields(cls)]
        for k, v in self.tables[table].items():
            if k not in names:
                raise SpecError(f"{where} {k}: unknown parameter{_hint(k, names)} of "
                                f"{cls.__name__}")
            _check_form(f"{where} {k}", v)
            default = getattr(base, k)
            if isinstance(v, dict) and next(iter(v)) in ("uniform", "relative", "normal") \
                    and not _is_num(default):
                raise SpecError(f"{where} {k}: {next(iter(v))} needs a numeric parameter")
            if isinstance(v, dict) and next(iter(v)) in ("uniform", "relative", "normal") \
                    and isinstance(default, int):
                raise SpecError(f"{where} {k}: an integer parameter cannot be drawn from "
                                f"{next(iter(v))} (it gives fractions); use {{ choice = [...] }} "
                                "or { grid = [...] }")
            for c in _candidates(v, default):
                try:
                    replace(base, **{k: c})
                except (ValueError, TypeError) as exc:
                    raise SpecError(f"{where} {k} = {c!r}: {exc}") from None
        _check_pairs(where, base, self.tables[table])

    def _validate_params(self):
        from ..control import design_params
        from ..plant import BenchParams, SensorParams

        self._dataclass_check("plant", BenchParams, BenchParams())
        self._dataclass_check("sensors", SensorParams, SensorParams())
        self._dataclass_check("model", BenchParams, design_params(self.nominal_plant()))
        for table, names in (("controller", self._axis_values(self.doc["sweep"], "controller")),
                             ("differentiator",
                              self._axis_values(self.doc["sweep"], "differentiator"))):
            tab = self.tables[table]
            for k, v in tab.items():
                if isinstance(v, dict) and k in names and not set(v) & set(FORMS):
                    items = [(f"[{table}.{k}] {kk}", vv) for kk, vv in v.items()]
                else:
                    items = [(f"[{table}] {k}", v)]
                for where, vv in items:
                    _check_form(f"{self.source}: {where}", vv)
                    if isinstance(vv, dict) and "relative" in vv:
                        raise SpecError(f"{self.source}: {where}: 'relative' scales a default "
                                        f"value, and {table} options have none here; give "
                                        "the range itself, e.g. { uniform = [lo, hi] }")
            for name in names:
                if not isinstance(name, str):
                    raise SpecError(f"{self.source}: [sweep] {table}: names are strings, "
                                    f"got {name!r}")
                self._check_names(table, name)

    def _options_for(self, table, name):
        """(key -> form) of one controller / differentiator: flat keys plus [table.name]."""
        tab = self.tables[table]
        out = {k: v for k, v in tab.items()
               if not (isinstance(v, dict) and not set(v) & set(FORMS))}
        sub = tab.get(name)
        if isinstance(sub, dict) and not set(sub) & set(FORMS):
            out.update(sub)
        return out

    def _check_names(self, table, name):
        """Build the controller / differentiator with each candidate option value (the
        errors of simulate()'s own constructors, with the key named)."""
        from ..plant import BenchParams
        from ..simulation import api, controllers

        opts = self._options_for(table, name)
        bases = {k: _candidates(v, None) for k, v in opts.items()}
        probe = {k: c[0] for k, c in bases.items()}
        keys = list(bases) or [None]
        for k in keys:
            for c in (bases[k] if k else [None]):
                o = dict(probe)
                if k:
                    o[k] = c
                try:
                    if table == "controller":
                        controllers.make(name, BenchParams(), None, o)
                    else:
                        api._make_differentiator(name, 1e-3, o)
                except (ValueError, TypeError) as exc:
                    what = f"[{table}] {k} = {c!r}" if k else f"[sweep] {table} = {name!r}"
                    raise SpecError(f"{self.source}: {what}: {exc}") from None

    # ---- expansion -----------------------------------------------------------------------
    def _grid_keys(self):
        out = []
        for t in ("trajectory", "plant", "model", "sensors"):
            for k, v in self.tables[t].items():
                if isinstance(v, dict) and "grid" in v:
                    out.append((f"{t}.{k}", v["grid"]))
        for t in ("controller", "differentiator"):
            for k, v in self.tables[t].items():
                if isinstance(v, dict) and "grid" in v:
                    out.append((f"{t}.{k}", v["grid"]))
                elif isinstance(v, dict):
                    for kk, vv in v.items():
                        if isinstance(vv, dict) and "grid" in vv:
                            out.append((f"{t}.{k}.{kk}", vv["grid"]))
        return out

    def _expand(self):
        """The combinations: the product of the axes, where a grid of ``[controller.NAME]``
        (or ``[differentiator.NAME]``) varies only the combinations that use NAME (the others
        get None for it once, not repeated per grid value). Built axis by axis without the
        full product (its order: the last axis varies fastest)."""
        sw = self.doc["sweep"]
        axes = [(k, self._axis_values(sw, k)) for k in _AXIS_KEYS] + self._grid_keys()
        combos, n_product = [], 1
        for _, v in axes:
            n_product *= len(v)

        def grow(i, c):
            if i == len(axes):
                combos.append(dict(c))
                return
            k, vals = axes[i]
            table, _, rest = k.partition(".")
            if table in ("controller", "differentiator") and "." in rest \
                    and rest.split(".", 1)[0] != c[table]:
                vals = [None]
            for v in vals:
                c[k] = v
                grow(i + 1, c)
            del c[k]

        grow(0, {})
        #: True when named grids made the product repeat combinations (see _expand)
        self.pruned = len(combos) < n_product
        return combos

    @property
    def n_runs(self) -> int:
        """Number of runs: combinations x draws."""
        return len(self.combos) * self.runs

    @property
    def axis_names(self) -> list:
        """Columns that vary between combinations (list-valued [sweep] keys and grids)."""
        return [k for k in self.combos[0] if len({json.dumps(c[k]) for c in self.combos}) > 1]

    def canonical(self) -> str:
        """The spec as canonical JSON (compared on resume): defaults written in, keys
        sorted, without ``[sweep] batch`` (task sizes do not change the results)."""
        doc = copy.deepcopy(self.doc)
        doc["sweep"].pop("batch", None)
        return json.dumps(doc, sort_keys=True, separators=(",", ":"))

    def nominal_plant(self):
        """BenchParams with the constants of [plant] (what the controller is designed on)."""
        from ..plant import BenchParams

        const = {k: v for k, v in self.tables["plant"].items() if not isinstance(v, dict)}
        return BenchParams(**const)

    def trajectory(self, name, duration):
        """The reference trajectory (HoldMoveHold or Sine, ``[trajectory]`` constants).

        Parameters
        ----------
        name : str
            ``"quintic"`` (hold, quintic move, hold) or ``"sine"``.
        duration : float or None
            Length of a sine [s] (default ``[trajectory] duration``, else 10 s).
        """
        from ..trajectories import HoldMoveHold, Sine

        o = dict(_TRAJ_OPTS[name])
        o.update({k: v for k, v in self.tables["trajectory"].items() if k in o})
        if name == "quintic":
            return HoldMoveHold(o["distance"], o["move_time"], hold_before=o["hold_before"],
                                hold_after=o["hold_after"])
        return Sine(o["amplitude"], o["frequency"], phase=-math.pi / 2,
                    duration=duration or self.tables["trajectory"].get("duration", 10.0))

    def run(self, index: int) -> Run:
        """The :class:`Run` (seed, axis values and draws [SI]) of one run index.

        Parameters
        ----------
        index : int
            ``0 <= index < n_runs`` (combination x runs + draw); else IndexError.
        """
        if not 0 <= index < self.n_runs:
            raise IndexError(f"run index {index} outside 0..{self.n_runs - 1}")
        combo, draw = divmod(index, self.runs)
        # == SeedSequence(seed).spawn(runs)[draw], without spawning the others
        ss = np.random.SeedSequence(self.seed, spawn_key=(draw,))
        rng = np.random.default_rng(ss)
        noise_seed = int(rng.integers(0, 2**63 - 1))
        c = self.combos[combo]
        settings = {k: c[k] for k in _AXIS_KEYS}
        from ..control import design_params
        from ..plant import BenchParams, SensorParams

        nominal = self.nominal_plant()
        bases = {"plant": BenchParams(), "model": design_params(nominal),
                 "sensors": SensorParams(), "trajectory": None}
        # one fixed order of draws: tables, then keys sorted (the order written in the
        # file does not change the draws; the spec travels to the workers as sorted JSON)
        for t in ("trajectory", "plant", "model", "sensors"):
            for k, v in sorted(self.tables[t].items()):
                settings[f"{t}.{k}"] = _draw(v, getattr(bases[t], k, None), rng,
                                             c.get(f"{t}.{k}"))
        for t in ("controller", "differentiator"):
            name = c[t]
            for k, v in sorted(self._options_for(t, name).items()):
                grid_key = (f"{t}.{k}" if f"{t}.{k}" in c else f"{t}.{name}.{k}")
                settings[f"{t}.{k}"] = _draw(v, None, rng, c.get(grid_key))
        return Run(index, combo, draw, noise_seed, settings)

    def simulate_kwargs(self, r: Run) -> dict:
        """Keyword arguments of :func:`ehservo.simulate` for one run.

        Parameters
        ----------
        r : Run
            A run of this spec (from :meth:`run`).
        """
        from ..control import design_params
        from ..plant import BenchParams, SensorParams

        s = r.settings
        pick = {t: {k.split(".", 1)[1]: v for k, v in s.items() if k.startswith(t + ".")}
                for t in ("plant", "model", "sensors", "controller", "differentiator")}
        plant = BenchParams(**pick["plant"])
        model = replace(design_params(self.nominal_plant()), **pick["model"])
        traj = self.trajectory(s["trajectory"], s["duration"])
        return {"trajectory": traj, "controller": s["controller"],
                "differentiator": s["differentiator"], "duration": s["duration"],
                "seed": r.seed, "plant_params": plant, "model_params": model,
                "sensor_params": replace(SensorParams(), **pick["sensors"]),
                "controller_options": pick["controller"] or None,
                "differentiator_options": pick["differentiator"] or None,
                "delay": bool(s["delay"]), "metrics_from": self.metrics_from}


def _draw(val, default, rng, grid_value):
    if not isinstance(val, dict):
        return val
    form, arg = next(iter(val.items()))
    if form == "grid":
        return grid_value
    if form == "uniform":
        return float(rng.uniform(arg[0], arg[1]))
    if form == "relative":
        return float(default * (1.0 + rng.uniform(arg[0], arg[1])))
    if form == "normal":
        return float(rng.normal(arg[0], arg[1]))
    k = int(rng.integers(len(arg)))  # choice
    v = arg[k]
    return float(v) if _is_num(v) and not isinstance(v, int) else v


def load_spec(spec) -> SweepSpec:
    """Read and validate a sweep spec.

    Parameters
    ----------
    spec : str, pathlib.Path, dict, or SweepSpec
        A path to a TOML file, a dict of the same structure, or a SweepSpec (returned).

    Returns
    -------
    SweepSpec
        The validated spec; :class:`SpecError` names the file or the key at fault.
    """
    if isinstance(spec, SweepSpec):
        return spec
    if isinstance(spec, (str, Path)):
        path = Path(spec)
        try:
            doc = read_toml(path)
        except SignalFileError as exc:
            raise SpecError(str(exc)) from None
        return SweepSpec(doc, source=str(path))
    if isinstance(spec, dict):
        return SweepSpec(spec)
    raise SpecError(f"spec must be a path, a dict or a SweepSpec, got {type(spec).__name__}")

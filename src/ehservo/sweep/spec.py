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

The value forms are the classes of :mod:`ehservo.sweep.forms`; the rules checked while a
spec is built (once, on the client) are in :mod:`ehservo.sweep.validate`.
"""

from __future__ import annotations

import copy
import json
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..io import SignalFileError, read_toml
from . import validate as _v
from ._base import SpecError, _check_batch, _hint, _is_int, _is_num
from .forms import FORMS, Constant, form_of, is_options_table
from .validate import (
    _AXIS_KEYS,
    _SWEEP_KEYS,
    _TABLES,
    _TRAJ_OPTS,
    MAX_COMBINATIONS,
    MAX_DURATION_S,
    MAX_RUNS,
    METRICS_FROM_S,
)

__all__ = ["FORMS", "MAX_COMBINATIONS", "MAX_DURATION_S", "MAX_RUNS", "METRICS_FROM_S", "Run",
           "SpecError", "SweepSpec", "load_spec"]

_PARAM_TABLES = ("trajectory", "plant", "model", "sensors")
_OPTION_TABLES = ("controller", "differentiator")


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
    metrics_from : float
        Start of the metrics window [s].
    window_warning : str
        A warning when the metrics window starts after the motion does, else ``""``.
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
        n_before = _v.n_values(self, sw)
        _v.merge_repeats(self, sw)
        #: True when repeated axis values were merged (2 and 2.0, two spellings of a name)
        self.merged = _v.n_values(self, sw) < n_before
        _v.check_count(self, sw)  # before anything is built, from the axes' lengths
        self.metrics_from, self.window_warning = METRICS_FROM_S, ""
        _v.validate_axes(self, sw)  # sets metrics_from, window_warning
        #: table -> the instance a run's values replace fields of (validated once, here)
        self._bases = _v.validate_params(self)
        self.combos = self._expand()
        # each run's draws in one fixed order: tables, then keys sorted (the order written
        # in the file does not change the draws); a law's or method's options per name
        self._draws = {t: [(k, form_of(v)) for k, v in sorted(self.tables[t].items())]
                       for t in _PARAM_TABLES}
        self._option_forms = {
            (t, name): [(k, form_of(v)) for k, v in sorted(self._options_for(t, name).items())]
            for t in _OPTION_TABLES for name in {c[t] for c in self.combos}}

    def __getstate__(self):  # what travels to the workers: no cached schema or trajectory
        state = dict(self.__dict__)
        state.pop("_part_schema", None)
        state.pop("_trajectories", None)
        return state

    def _axis_values(self, sw, key):
        return _v.axis_values(self, sw, key)

    def _options_for(self, table, name):
        """(key -> value as written) of one controller / differentiator: flat keys plus
        [table.name]."""
        tab = self.tables[table]
        out = {k: v for k, v in tab.items() if not is_options_table(v)}
        sub = tab.get(name)
        if is_options_table(sub):
            out.update(sub)
        return out

    def option_forms(self, table, name) -> list:
        """``[(key, Form)]`` of one controller's / differentiator's options, keys sorted.

        Parameters
        ----------
        table : str
            ``"controller"`` or ``"differentiator"``.
        name : str
            A (canonical) name of the spec's combinations, e.g. ``"backstepping"``.
        """
        return self._option_forms[(table, name)]

    def param_forms(self, table) -> list:
        """``[(key, Form)]`` of ``[trajectory]``, ``[plant]``, ``[model]`` or ``[sensors]``,
        keys sorted (the order of the draws).

        Parameters
        ----------
        table : str
            The table's name.
        """
        return self._draws[table]

    # ---- expansion -----------------------------------------------------------------------
    def _grid_keys(self):
        out = []
        for t in _PARAM_TABLES:
            for k, v in self.tables[t].items():
                if form_of(v).axis:
                    out.append((f"{t}.{k}", v["grid"]))
        for t in _OPTION_TABLES:
            for k, v in self.tables[t].items():
                if is_options_table(v):
                    for kk, vv in v.items():
                        if form_of(vv).axis:
                            out.append((f"{t}.{k}.{kk}", vv["grid"]))
                elif form_of(v).axis:
                    out.append((f"{t}.{k}", v["grid"]))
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
            if table in _OPTION_TABLES and "." in rest and rest.split(".", 1)[0] != c[table]:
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

        const = {k: v for k, v in self.tables["plant"].items()
                 if isinstance(form_of(v), Constant)}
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
        # one object per (name, duration) in this process: the runs of a batch then share
        # its reference samples (ehservo.simulation.api.shared_inputs)
        cache = self.__dict__.setdefault("_trajectories", {})
        key = (name, duration)
        if key not in cache:
            cache[key] = self._make_trajectory(name, duration)
        return cache[key]

    def _make_trajectory(self, name, duration):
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
        for t in _PARAM_TABLES:
            base = self._bases[t]
            for k, form in self._draws[t]:
                settings[f"{t}.{k}"] = form.draw(rng, getattr(base, k, None),
                                                 c.get(f"{t}.{k}"))
        for t in _OPTION_TABLES:
            name = c[t]
            for k, form in self._option_forms[(t, name)]:
                grid_key = (f"{t}.{k}" if f"{t}.{k}" in c else f"{t}.{name}.{k}")
                settings[f"{t}.{k}"] = form.draw(rng, None, c.get(grid_key))
        return Run(index, combo, draw, noise_seed, settings)

    def simulate_kwargs(self, r: Run) -> dict:
        """Keyword arguments of :func:`ehservo.simulate` for one run.

        Parameters
        ----------
        r : Run
            A run of this spec (from :meth:`run`).
        """
        from ..plant import BenchParams

        s = r.settings
        pick = {t: {k.split(".", 1)[1]: v for k, v in s.items() if k.startswith(t + ".")}
                for t in ("plant", "model", "sensors", "controller", "differentiator")}
        plant = BenchParams(**pick["plant"])
        model = replace(self._bases["model"], **pick["model"])
        traj = self.trajectory(s["trajectory"], s["duration"])
        return {"trajectory": traj, "controller": s["controller"],
                "differentiator": s["differentiator"], "duration": s["duration"],
                "seed": r.seed, "plant_params": plant, "model_params": model,
                "sensor_params": replace(self._bases["sensors"], **pick["sensors"]),
                "controller_options": pick["controller"] or None,
                "differentiator_options": pick["differentiator"] or None,
                "delay": bool(s["delay"]), "metrics_from": self.metrics_from}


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

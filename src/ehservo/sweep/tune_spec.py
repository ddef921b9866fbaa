"""The spec of a tuning: a sweep spec (one controller) plus a ``[tune]`` table, validated once
(:class:`TuneSpec`; the table's keys in :mod:`ehservo.sweep.tune`'s docstring)."""

from __future__ import annotations

import copy
import math

from .spec import SpecError, SweepSpec

__all__ = ["TuneSpec"]

_TUNE_KEYS = {"trials", "runs", "tv_weight", "parallel"}


class TuneSpec:
    """A sweep spec with a ``[tune]`` table, validated (:class:`SpecError` names the key).

    Parameters
    ----------
    doc : dict
        The spec's tables: a sweep spec with one controller plus ``[tune]``; copied.
    source : str
        Name of the spec in error messages (the file's path).

    Attributes
    ----------
    trials : int
        Optimiser budget (trials).
    runs : int
        Uncertainty draws per trial (the same draws for every trial).
    tv_weight : float
        Weight of the input's total variation in the cost [m s].
    parallel : int
        Trials evaluated at once.
    bounds : dict
        Gain name -> ``(lo, hi)`` search bounds (log scale when lo > 0).
    base : SweepSpec
        The sweep spec without ``[tune]``, ``[sweep] runs`` set to ``runs``.
    """

    def __init__(self, doc: dict, source: str = "spec"):
        doc = copy.deepcopy(doc)
        if not isinstance(doc, dict) or not isinstance(doc.get("tune"), dict):
            raise SpecError(f"{source}: missing [tune] table (trials, runs, gain bounds)")
        t = doc.pop("tune")
        self.source = source
        self.trials = t.pop("trials", 40)
        self.runs = t.pop("runs", 20)
        self.tv_weight = t.pop("tv_weight", 1e-4)
        self.parallel = t.pop("parallel", 4)
        for k, v, lo in (("trials", self.trials, 1), ("runs", self.runs, 1),
                         ("parallel", self.parallel, 1)):
            if not (isinstance(v, int) and not isinstance(v, bool) and v >= lo):
                raise SpecError(f"{source}: [tune] {k}: an integer >= {lo}, got {v!r}")
        if not (isinstance(self.tv_weight, (int, float)) and not isinstance(self.tv_weight, bool)
                and math.isfinite(self.tv_weight) and self.tv_weight >= 0):
            raise SpecError(f"{source}: [tune] tv_weight: a number >= 0 [m s], "
                            f"got {self.tv_weight!r}")
        if not t:
            raise SpecError(f"{source}: [tune]: no gain to search; add e.g. c1 = [10, 400]")
        self.bounds = {}
        for k, b in t.items():
            if not (isinstance(b, list) and len(b) == 2
                    and all(isinstance(x, (int, float)) and math.isfinite(x) for x in b)
                    and b[0] < b[1]):
                raise SpecError(f"{source}: [tune] {k}: bounds [lo, hi] with lo < hi, "
                                f"got {b!r}")
            self.bounds[k] = (float(b[0]), float(b[1]))
        sw = doc.setdefault("sweep", {})
        if isinstance(sw.get("controller"), list):
            raise SpecError(f"{source}: [sweep] controller: tune one controller at a time")
        sw["runs"] = self.runs
        ctrl = doc.setdefault("controller", {})
        for k in self.bounds:
            if k in ctrl:
                raise SpecError(f"{source}: [tune] {k}: also set in [controller]; "
                                "give it in one place")
        self.doc = doc
        # validates the sweep part (the controller's name and its [controller.NAME] table
        # resolved by the registry), and then the gains at both bounds
        self.base = SweepSpec(doc, source)
        name = self.base.combos[0]["controller"]
        sub = self.base.tables["controller"].get(name)
        for k in self.bounds:
            if isinstance(sub, dict) and k in sub:
                raise SpecError(f"{source}: [tune] {k}: also set in [controller.{name}] (it "
                                f"would fix {k} in every trial); give it in one place")
        for k, (lo, hi) in self.bounds.items():
            for v in (lo, hi):
                self.with_gains({k: v})

    def with_gains(self, gains: dict, seed: int | None = None) -> SweepSpec:
        """The sweep spec with ``gains`` as constants of ``[controller]``.

        Parameters
        ----------
        gains : dict
            Gain name -> value (e.g. ``c1`` [1/s]).
        seed : int or None
            Another ``[sweep] seed`` (other draws), or None to keep the spec's.
        """
        doc = copy.deepcopy(self.doc)
        doc["controller"].update({k: float(v) for k, v in gains.items()})
        if seed is not None:
            doc["sweep"]["seed"] = int(seed)
        spec = SweepSpec(doc, self.source)
        ran = spec._options_for("controller", spec.combos[0]["controller"])
        for k, v in gains.items():  # the runs use these very values
            if ran.get(k) != float(v):
                raise SpecError(f"{self.source}: [tune] {k}: the runs would use "
                                f"{ran.get(k)!r}, not the trial's {float(v)!r}")
        return spec

    def fixed_options(self) -> dict:
        """The controller options the spec fixes (constants of [controller] and
        [controller.NAME]), name -> value: what ``tuned.toml`` carries beside the gains."""
        name = self.base.combos[0]["controller"]
        return {k: v for k, v in self.base._options_for("controller", name).items()
                if not isinstance(v, dict)}

    def option_units(self) -> dict:
        """The SI unit of each searched gain and fixed option, name -> unit, as the law's
        dataclass declares it (:func:`ehservo.fields.field_unit`); an option whose field
        declares no unit is left out."""
        import dataclasses

        from ..control import get_controller
        from ..fields import field_unit

        cls = get_controller(self.base.combos[0]["controller"]).cls
        if not dataclasses.is_dataclass(cls):
            return {}
        units = {k: field_unit(cls, k) for k in [*self.bounds, *self.fixed_options()]}
        return {k: u for k, u in units.items() if u is not None}

    def default_gains(self) -> dict | None:
        """The searched gains' values in the controller the spec builds without them (the
        law's defaults, given the fixed options), or None when they cannot be read."""
        from ..simulation import controllers
        from .validate import _DT

        name = self.base.combos[0]["controller"]
        opts = self.base._options_for("controller", name)
        if any(isinstance(v, dict) for v in opts.values()):
            return None  # drawn options: no single default controller
        try:
            law = controllers.make(name, self.base.nominal_plant(), None, opts, dt=_DT).law
        except (ValueError, TypeError):
            return None
        vals = {k: getattr(law, k, None) for k in self.bounds}
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                   and math.isfinite(v) for v in vals.values()):
            return None
        return {k: float(v) for k, v in vals.items()}

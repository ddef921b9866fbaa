"""The closed loop's controller and differentiator, from a name or an object: the builders
:func:`ehservo.control.build_controller` and
:func:`ehservo.differentiators.build_differentiator`, plus what the compiled loop needs (the
branch numbers of :func:`ehservo.simulation._kernels.loop_code`)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, is_dataclass

import numpy as np

from ..control import build_controller, controller_of, design_params, get_controller
from ..control.registry import ControllerInfo
from ..differentiators import Differentiator, build_differentiator, get_method, method_of
from ..plant import BenchParams
from ..registry import OptionError
from ._kernels import DIFF_EXACT, loop_code

__all__ = ["LoopController", "loop_code", "loop_differentiator", "make"]

_L_HINT = "differentiator_options={'L': ...}, a bound on |y'''| [m/s^3]"


@dataclass(frozen=True)
class LoopController:
    """What the compiled loop needs: the registry entry, the law object, the model.

    Attributes
    ----------
    info : ControllerInfo
        The controller's registry entry.
    law : object
        The :mod:`ehservo.control` object (a frozen dataclass with ``gains_array()``).
    model : BenchParams
        The controller's design model.
    """

    info: ControllerInfo
    law: object
    model: BenchParams

    @property
    def kind(self) -> str:
        """The controller's registry name."""
        return self.info.name

    @property
    def code(self) -> int:
        """Branch number of the law in the compiled dispatcher (``LOOP_CTRL_KERNELS``)."""
        return loop_code(self.info)

    def gains_array(self) -> np.ndarray:
        """The law's gain array, float64, C-contiguous."""
        return np.ascontiguousarray(self.law.gains_array(), dtype=np.float64)

    def model_array(self) -> np.ndarray:
        """The design model's parameter array, float64, C-contiguous."""
        return np.ascontiguousarray(self.model.to_array(), dtype=np.float64)

    def initial_state(self) -> np.ndarray:
        """The law's state at the start (its ``initial_state()``; else ``[0.0]``, the
        integral u_I), float64."""
        f = getattr(self.law, "initial_state", None)
        st = np.zeros(1) if f is None else np.asarray(f(), dtype=np.float64)
        return np.ascontiguousarray(st if st.size else np.zeros(1), dtype=np.float64)

    def integral_array(self) -> np.ndarray:
        """``[k_i, u_i_max]`` of the law's integral action (``[0, 0]`` without one)."""
        k_i = float(getattr(self.law, "k_i", 0.0))
        return np.array([k_i, float(getattr(self.law, "u_i_max", 0.0)) if k_i else 0.0])

    def estimate_names(self) -> tuple:
        """(name, unit) of the estimates the law records (empty if it adapts nothing)."""
        return tuple(getattr(self.law, "ESTIMATES", ()))

    def estimates(self, states: np.ndarray) -> dict:
        """The named estimates from the recorded states, shape (N, n_est)."""
        if not self.estimate_names():
            return {}
        return self.law.estimates_from_state(states)

    def describe(self) -> dict:
        """The law's name and its scalar settings (for the run's configuration)."""
        d = {"law": self.kind}
        try:
            d.update({k: v for k, v in _asdict(self.law).items() if not hasattr(v, "shape")
                      and not isinstance(v, BenchParams)})
        except TypeError:  # pragma: no cover - not a dataclass
            d["repr"] = repr(self.law)
        if not d.get("k_i", 1.0):  # integral action off: not part of the description
            d.pop("k_i", None)
            d.pop("u_i_max", None)
        return d


_PLAIN = (bool, int, float, str, type(None))
#: the last design models, by the identity of the plant object (which the entry keeps alive,
#: so the id is not reused): simulate() with the same BenchParams object designs it once
_DESIGNS: dict[int, tuple] = {}


def _design_params(plant: BenchParams) -> BenchParams:
    """:func:`ehservo.control.design_params` of ``plant``, once per plant object (both are
    frozen; about 70 us of validation saved per run on the same bench)."""
    hit = _DESIGNS.get(id(plant))
    if hit is not None and hit[0] is plant:
        return hit[1]
    model = design_params(plant)
    if len(_DESIGNS) >= 16:
        _DESIGNS.clear()
    _DESIGNS[id(plant)] = (plant, model)
    return model


def _asdict(obj) -> dict:
    """``dataclasses.asdict(obj)`` without its deep copies where they change nothing: a field
    holding an immutable scalar (bool, int, float, str, None) or a dataclass of such is read
    as it is (asdict would copy it to an equal value); any other field falls back to asdict.
    The same dict, in a tenth of the time (simulate describes its law at every call)."""
    if not is_dataclass(obj) or isinstance(obj, type):
        return asdict(obj)  # raises TypeError as asdict does
    out = {}
    for f in fields(obj):
        v = getattr(obj, f.name)
        if type(v) in _PLAIN:
            out[f.name] = v
        elif is_dataclass(v) and not isinstance(v, type):
            out[f.name] = _asdict(v)
        else:
            return asdict(obj)
    return out


def make(controller, plant: BenchParams, model_params, options, *,
         dt: float | None = None) -> LoopController:
    """The loop's controller (what :func:`ehservo.simulate` builds).

    Parameters
    ----------
    controller : str or object
        A registered name (:func:`ehservo.control.controller_names`) or an instance of a
        registered class.
    plant : BenchParams
        The simulated bench.
    model_params : BenchParams or None
        The controller's design model; default :func:`ehservo.control.design_params` of the
        plant.
    options : dict or None
        Keyword options of the registered builder (gains, mode, ...).
    dt : float, optional
        The loop's control period [s]: the default ``dt`` option of a law given by name that
        takes one (an explicit ``options["dt"]`` wins).

    Returns
    -------
    LoopController
        The law, its registry entry and its model.
    """
    model = _design_params(plant) if model_params is None else model_params
    if not isinstance(model, BenchParams):
        raise TypeError("model_params must be a BenchParams")
    opts = dict(options or {})
    if isinstance(controller, str):
        info = get_controller(controller)
        loop_code(info)  # refused before it is designed
        if dt is not None and "dt" in info.options:
            opts.setdefault("dt", dt)
        return LoopController(info, build_controller(info.name, model=model, **opts), model)
    own = getattr(controller, "model", None)
    if isinstance(own, BenchParams):
        if model_params is not None:
            raise ValueError(f"give the model either as {type(controller).__name__}"
                             "(model=...) or as model_params, not both")
        model = own
    law = build_controller(controller, **opts)
    info = controller_of(law)
    loop_code(info)
    return LoopController(info, law, model)


def loop_differentiator(spec, dt: float, options) -> tuple:
    """The loop's differentiator and its branch number.

    Parameters
    ----------
    spec : str or Differentiator
        A registered method with a compiled loop kernel by name, ``"exact"`` (the plant's
        true y, v, a: an oracle), or an order-2 differentiator object with this ``dt``.
    dt : float
        Control period [s].
    options : dict or None
        Keyword options of a method given by name (``differentiator_options``).

    Returns
    -------
    tuple
        The Differentiator (for ``"exact"`` a central difference whose state is unused) and
        its branch number (:func:`~ehservo.simulation._kernels.loop_code`, or ``DIFF_EXACT``).

    Raises
    ------
    TypeError
        For a ``spec`` that is neither a name nor a Differentiator.
    ValueError
        For an unknown method, one without a compiled kernel, a missing or bad option, or an
        object of another ``dt`` or order, naming it.
    """
    opts = dict(options or {})
    if isinstance(spec, str) and spec == "exact":
        return build_differentiator("central", dt=dt, order=2), DIFF_EXACT  # state unused
    if isinstance(spec, str):
        info = get_method(spec)
        loop_code(info)  # refused before it is built
        if info.needs_L and "L" not in opts:
            raise ValueError(f"differentiator {info.name!r} needs {_L_HINT}")
        try:
            d = build_differentiator(info.name, dt=dt, order=2, **opts)
        except OptionError as exc:
            raise ValueError(f"differentiator {exc}; give them in differentiator_options") \
                from None
    elif not isinstance(spec, Differentiator):
        raise TypeError("differentiator must be a method name, 'exact' or a Differentiator, "
                        f"got {type(spec).__name__} {spec!r}")
    else:
        if spec.order < 2:
            raise ValueError(f"{spec!r} estimates no acceleration; the controllers need "
                             "order 2")
        if spec.order != 2:
            raise ValueError(f"{spec!r}: the differentiator in the loop must have order 2")
        if spec.dt != dt:
            raise ValueError(f"differentiator dt = {spec.dt} s differs from the loop's "
                             f"dt = {dt} s")
        d = build_differentiator(spec, dt=dt, order=2, **opts)
        info = method_of(d)
        if info is None:
            raise ValueError(f"{type(d).__name__} is not a registered differentiation method "
                             "and has no compiled closed-loop kernel")
    return d, loop_code(info)

"""Build the closed loop's controller from a name or an :mod:`ehservo.control` object, through
the controller registry (:mod:`ehservo.control.registry`)."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..control import controller_names, design_params, get_controller
from ..control.registry import ControllerInfo, controllers
from ..plant import BenchParams
from ._kernels import LOOP_CTRL_KERNELS

__all__ = ["LoopController", "make"]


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
            d.update({k: v for k, v in asdict(self.law).items() if not hasattr(v, "shape")
                      and not isinstance(v, BenchParams)})
        except TypeError:  # pragma: no cover - not a dataclass
            d["repr"] = repr(self.law)
        if not d.get("k_i", 1.0):  # integral action off: not part of the description
            d.pop("k_i", None)
            d.pop("u_i_max", None)
        return d


def loop_code(info: ControllerInfo) -> int:
    """Branch number of a registered controller in the compiled dispatcher.

    Parameters
    ----------
    info : ControllerInfo
        The registry entry.

    Returns
    -------
    int
        Index of ``info.loop_kind`` in ``LOOP_CTRL_KERNELS``.

    Raises
    ------
    ValueError
        If the controller has no compiled law kernel, or its kernel has no branch in the
        dispatcher.
    """
    if info.loop_kind is None:
        raise ValueError(f"controller {info.name!r} has no compiled law kernel for the closed "
                         f"loop; choose from {controller_names(loop=True)}")
    for i, k in enumerate(LOOP_CTRL_KERNELS):
        if k is info.loop_kind:
            return i
    raise ValueError(f"controller {info.name!r}: its law kernel is not wired into the "
                     "compiled dispatcher (ehservo.simulation._kernels.control_u)")


def make(controller, plant: BenchParams, model_params, options) -> LoopController:
    """The loop's controller.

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

    Returns
    -------
    LoopController
        The law, its registry entry and its model.
    """
    model = design_params(plant) if model_params is None else model_params
    if not isinstance(model, BenchParams):
        raise TypeError("model_params must be a BenchParams")
    opts = dict(options or {})
    if isinstance(controller, str):
        info = get_controller(controller)
        loop_code(info)
        law = info.build(model, **opts)
    else:
        info = next((c for c in controllers() if isinstance(controller, c.cls)), None)
        if info is None:
            raise ValueError(f"unknown controller {controller!r}: use one of "
                             f"{controller_names()} or an instance of a registered class")
        loop_code(info)
        law = controller
        own = getattr(controller, "model", None)
        if isinstance(own, BenchParams):
            if model_params is not None:
                raise ValueError(f"give the model either as {type(controller).__name__}"
                                 "(model=...) or as model_params, not both")
            model = own
    return LoopController(info, law, model)

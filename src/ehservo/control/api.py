"""The one builder from a controller's name (or an object) to a control law,
:func:`build_controller`, that every consumer calls (simulate, the sweeps, the C and FMU
export, the CLI); it reads the registry (:mod:`ehservo.control.registry`)."""

from __future__ import annotations

from ..plant import BenchParams
from ..registry import OptionError
from .backstepping import design_params
from .registry import CONTROLLERS, ControllerInfo

__all__ = ["build_controller", "controller_of"]


def controller_of(law) -> ControllerInfo | None:
    """The registry entry of a control-law object (its exact class first, then a base class,
    in registry order), or None for a class that is not registered.

    Parameters
    ----------
    law : object
        The law.

    Returns
    -------
    ControllerInfo or None
        The entry.
    """
    return CONTROLLERS.find(law)


def build_controller(spec, *, model=None, **options):
    """The control law ``spec``: a controller's name resolved once and designed on ``model``,
    or an object of a registered class checked and returned.

    Parameters
    ----------
    spec : str or object
        A registered name or alias (:func:`~ehservo.control.controller_names`; case and
        ``-``/``_`` do not matter), or an instance of a registered class (used as it is).
    model : BenchParams, optional
        The design model of a law built by name (default :func:`design_params`: the paper
        bench with smoothed friction). Not with an object that carries its own ``model``.
    **options
        The builder's keyword options (:attr:`ControllerInfo.options`: gains such as ``c1``
        [1/s], ``mode``, ...); none with an object.

    Returns
    -------
    object
        A new law (for a name) or ``spec`` itself.

    Raises
    ------
    TypeError
        If ``model`` is not a BenchParams.
    ValueError
        For an unknown name (with the closest name and the choices) or an object of an
        unregistered class, a bad option value, options given with an object, or a model
        given twice; :class:`ehservo.registry.OptionError` (a ValueError) for an unknown
        option.
    """
    if model is not None and not isinstance(model, BenchParams):
        raise TypeError(f"model must be a BenchParams, got {type(model).__name__}")
    if not isinstance(spec, str):
        if CONTROLLERS.find(spec) is None:
            raise ValueError(f"unknown controller {spec!r}: use one of "
                             f"{CONTROLLERS.names()} or an instance of a registered class")
        if options:
            raise ValueError(f"give the options either in the {type(spec).__name__} object or "
                             f"as options, not both (got {', '.join(sorted(options))})")
        if model is not None and isinstance(getattr(spec, "model", None), BenchParams):
            raise ValueError(f"give the model either as {type(spec).__name__}(model=...) or "
                             "as the model argument, not both")
        return spec
    info = CONTROLLERS.get(spec)
    bad = set(options) - set(info.options)
    if bad:
        raise OptionError(f"unknown {info.name} option(s) {sorted(bad)}; valid: "
                         f"{sorted(info.options)}")
    return info.build(design_params() if model is None else model, **options)

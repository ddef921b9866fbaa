"""The one registry of position controllers.

The table is :data:`CONTROLLERS`, an instance of the generic :class:`ehservo.registry.Registry`;
its order is :data:`CONTROLLER_ORDER`, then the controllers registered at run time.
:func:`ehservo.simulation.simulate`, the ``--controller`` choices of ``ehservo run``, the C
export and the documentation read it.

Adding a controller
-------------------
1. Write its law as a numba kernel. A law that uses the measured pressures and the design
   model takes the signature of :func:`~ehservo.control.backstepping_u`::

       u = law(yd, vd, ad, jd, y, v, a, p1, p2, pP, pT, gains, pm)

   (reference [m, m/s, m/s^2, m/s^3], measured position [m], estimated velocity [m/s] and
   acceleration [m/s^2], measured pressures [Pa], the gain array, the design-model
   parameter array); it returns u in [-1, 1].
2. Write a frozen dataclass with ``gains_array()`` (float64, the kernel's layout), and a
   way to build it from the design model: ``Cls(model=model, **options)`` by default, or a
   ``build(model, **options)`` callable given at registration.
3. Register it::

       register_controller("desired_compensation", DesiredCompensation,
                           loop_kind=desired_compensation_u, summary="...")

   (or ``@register_controller("desired_compensation", loop_kind=...)`` on the class).
4. For the closed loop: the compiled dispatcher ``ehservo.simulation._kernels.control_u``
   and its table ``LOOP_CTRL_KERNELS`` are generated from the built-in entries in
   :data:`CONTROLLER_ORDER` (add the name there; each law gets the arguments its kernel's
   signature names; the branch number is the kernel's index, ``_kernels.loop_code``). A
   controller whose kernel is not in that table is refused by ``simulate()`` with a message
   naming it.
5. For the C export: ``c_emitter``, its C template ``emitter(law, precision, meta) ->
   CModule`` or its place ``"module:function"`` (:mod:`ehservo.export` takes it from the
   entry).

Building: :func:`~ehservo.control.build_controller` (a name or an object), which every
consumer calls.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass

from ..registry import Entry, Registry, first_doc_line

__all__ = [
    "CONTROLLERS",
    "CONTROLLER_ORDER",
    "ControllerInfo",
    "controller_names",
    "controllers",
    "get_controller",
    "register_controller",
    "unregister_controller",
]

#: the built-in controllers, in the order of the CLI choices and of the compiled loop's
#: kernel table (ehservo.simulation._kernels): the one registration order
CONTROLLER_ORDER = ("backstepping", "desired_compensation", "adaptive_robust", "linear",
                    "servo")


@dataclass(frozen=True)
class ControllerInfo(Entry):
    """What the registry knows about one controller.

    Attributes
    ----------
    name : str
        Canonical name (lower case, ``_`` between words), e.g. ``"backstepping"``.
    cls : type
        The controller class (a frozen dataclass with ``gains_array()``).
    aliases : tuple of str
        Other accepted names.
    loop_kind : callable or None
        The compiled law kernel the closed loop calls, or None.
    options : tuple of str
        Names of the keyword options of :meth:`build` (gains, mode, ...).
    summary : str
        One line for tables, ``--help`` and the documentation.
    c_emitter : str or callable or None
        The C template (:attr:`ehservo.registry.Entry.c_emitter`), or None.
    builder : callable or None
        ``builder(model, **options)`` returning an instance; None means
        ``cls(model=model, **options)``.
    """

    builder: Callable | None = None

    def build(self, model, **options):
        """An instance designed on ``model``.

        Parameters
        ----------
        model : ehservo.plant.BenchParams
            The controller's design model.
        **options
            Keyword options (see :attr:`options`).

        Returns
        -------
        object
            An instance of :attr:`cls`.
        """
        if self.builder is not None:
            return self.builder(model, **options)
        return self.cls(model=model, **options)


#: the registry of controllers (a :class:`ehservo.registry.Registry`)
CONTROLLERS: Registry[ControllerInfo] = Registry("controller", CONTROLLER_ORDER)


def register_controller(name: str, cls: type | None = None, *, aliases=(), loop_kind=None,
                        options=None, summary="", builder=None, c_emitter=None):
    """Register a controller (as a call or as a class decorator).

    Parameters
    ----------
    name : str
        Canonical name; normalised (lower case, ``-`` -> ``_``).
    cls : type, optional
        The controller class. Omit it to use ``register_controller`` as a decorator.
    aliases : sequence of str
        Other accepted names.
    loop_kind : callable or None
        Compiled law kernel for the closed loop (see the module docstring), or None.
    options : sequence of str, optional
        Option names; default: the parameters of ``builder`` (or of ``cls``) besides the
        model.
    summary : str
        One-line description; default: the first line of the class docstring.
    builder : callable, optional
        ``builder(model, **options)``; default ``cls(model=model, **options)``.
    c_emitter : str or callable, optional
        The C template ``emitter(law, precision, meta)`` or its place ``"module:function"``
        (:class:`ehservo.registry.Entry`); None: no C export.

    Returns
    -------
    ControllerInfo or callable
        The registered entry; as a decorator, the class unchanged.

    Raises
    ------
    ValueError
        If the name or an alias is already taken.
    """
    if cls is None:
        def deco(c):
            register_controller(name, c, aliases=aliases, loop_kind=loop_kind,
                                options=options, summary=summary, builder=builder,
                                c_emitter=c_emitter)
            return c
        return deco
    if options is None:
        sig = inspect.signature(builder if builder is not None else cls)
        options = tuple(n for i, n in enumerate(sig.parameters)
                        if n not in ("model", "model_params", "cls", "self")
                        and not (builder is not None and i == 0))
    info = ControllerInfo(name=CONTROLLERS.normalise(name), cls=cls,
                          aliases=tuple(CONTROLLERS.normalise(a) for a in aliases),
                          loop_kind=loop_kind, options=tuple(options),
                          summary=summary or first_doc_line(cls), builder=builder,
                          c_emitter=c_emitter)
    return CONTROLLERS.register(info)


def unregister_controller(name: str) -> ControllerInfo:
    """Remove a controller (and its aliases) from the registry; returns its entry.

    Parameters
    ----------
    name : str
        Canonical name or alias.

    Returns
    -------
    ControllerInfo
        The removed entry.
    """
    return CONTROLLERS.unregister(name)


def get_controller(name) -> ControllerInfo:
    """Look a controller up by name or alias (case-insensitive, ``-`` or ``_``).

    Parameters
    ----------
    name : str
        E.g. ``"backstepping"``, ``"linear"``.

    Returns
    -------
    ControllerInfo
        The registry entry.

    Raises
    ------
    ValueError
        For an unknown name: the message offers the closest name and lists the choices.
    """
    return CONTROLLERS.get(name)


def controller_names(*, loop=False) -> list[str]:
    """Canonical names of the registered controllers, in registry order
    (:data:`CONTROLLER_ORDER`, then those registered at run time).

    Parameters
    ----------
    loop : bool
        If True, only those with a compiled law kernel (``loop_kind``).

    Returns
    -------
    list of str
        The names.
    """
    return CONTROLLERS.names(loop=loop)


def controllers() -> list[ControllerInfo]:
    """All registry entries, in registry order.

    Returns
    -------
    list of ControllerInfo
        The entries.
    """
    return CONTROLLERS.entries()

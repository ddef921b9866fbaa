"""The one registry of differentiation methods.

The table is :data:`METHODS`, an instance of the generic :class:`ehservo.registry.Registry`;
its order is :data:`METHOD_ORDER`, then the methods registered at run time. Every place that
offers a choice of differentiator reads it:
:func:`~ehservo.differentiators.differentiate` and
:func:`~ehservo.differentiators.make_differentiator`, :func:`ehservo.simulation.simulate`
(through :attr:`MethodInfo.loop_kind`), the ``--method`` choices of ``ehservo diff`` and the
``--differentiator`` choices of ``ehservo run``, :func:`ehservo.differentiators.compare`, and
the documentation.

Adding a method
---------------
1. Write its per-sample kernel, a numba function ``step(state, x_k, params, out)`` (the
   state updated in place, the estimates f, f', ... written into ``out``), its batch kernel
   ``run(x, state, params, out)`` and a thin :class:`~ehservo.differentiators.Differentiator`
   subclass on top (see :mod:`ehservo.differentiators._base`).
2. Register the class::

       @register_method("kalman", aliases=("kf",), max_order=2, loop_kind=kalman_step,
                        options=("q", "r"), summary="Kalman filter on a jerk model")
       class Kalman(Differentiator):
           ...

   (or ``register_method("kalman", Kalman, ...)`` as a call).  It then appears in
   :func:`method_names`, ``differentiate(x, dt, method="kalman")``, the CLI choices and the
   comparison.
3. For the closed loop only: ``loop_kind`` is its step kernel. The compiled dispatcher
   ``ehservo.simulation._kernels.diff_step`` and its table ``LOOP_DIFF_KERNELS`` are
   generated from the built-in entries in :data:`METHOD_ORDER` (add the name there; the
   branch number is the kernel's index, ``_kernels.loop_code``). A method registered at run
   time may reuse a built-in kernel; a method whose ``loop_kind`` is None, or whose kernel is
   not in that table, is refused by ``simulate()`` with a message naming it.
4. For the C export: ``c_emitter`` is its C template, ``emitter(d, precision, meta) ->
   CModule`` or its place ``"module:function"`` (:mod:`ehservo.export` takes it from the
   entry).

Building: :func:`~ehservo.differentiators.build_differentiator` (a name or an object), which
every consumer calls. Underneath, ``info.build(dt, order, **options)`` calls
``cls(dt, order=order, **options)`` when the class takes an ``order`` argument, else
``cls(dt, **options)`` after checking ``order <= max_order`` (the result then has
``max_order + 1`` columns).
"""

from __future__ import annotations

import functools
import inspect
from dataclasses import dataclass

import numpy as np

from ..checks import normalise_name
from ..registry import Entry, Registry, first_doc_line

__all__ = [
    "METHODS",
    "METHOD_ORDER",
    "MethodInfo",
    "get_method",
    "method_names",
    "methods",
    "normalise_name",
    "register_method",
    "unregister_method",
]

#: the built-in methods, in the order of the CLI choices, of compare() and of the compiled
#: loop's kernel table (ehservo.simulation._kernels): the one registration order
METHOD_ORDER = ("ard", "central", "levant", "super_twisting", "kalman", "auto")


def _check_order(name: str, order) -> int:
    if isinstance(order, bool) or not isinstance(order, int | np.integer) or order < 1:
        raise ValueError(f"order must be an integer >= 1, got {order!r}")
    return int(order)


@dataclass(frozen=True)
class MethodInfo(Entry):
    """What the registry knows about one differentiation method.

    Attributes
    ----------
    name : str
        Canonical name (lower case, ``_`` between words), e.g. ``"super_twisting"``.
    cls : type
        The :class:`~ehservo.differentiators.Differentiator` subclass.
    aliases : tuple of str
        Other accepted names (normalised like ``name``), e.g. ``("classic",)``.
    max_order : int or None
        Highest derivative the method estimates; None means any order.
    needs_L : bool
        True when the method needs the Lipschitz constant ``L`` (a bound on
        ``|f^(order+1)|``, in U/s^(order+1)).
    loop_kind : callable or None
        The compiled per-sample kernel ``step(state, x_k, params, out)`` the closed loop
        calls, or None when the method has no compiled closed-loop kernel.
    options : tuple of str
        Names of the keyword options the class accepts (besides ``dt`` and ``order``).
    summary : str
        One line for tables, ``--help`` and the documentation.
    c_emitter : str or callable or None
        The C template (:attr:`ehservo.registry.Entry.c_emitter`), or None.
    """

    max_order: int | None = None
    needs_L: bool = False

    @property
    def takes_order(self) -> bool:
        """True when ``cls`` accepts an ``order`` argument."""
        return _takes_order(self.cls)

    def check_order(self, order) -> int:
        """Return ``order`` as int after checking the method can estimate it.

        Parameters
        ----------
        order : int
            Highest derivative wanted, >= 1.

        Returns
        -------
        int
            The order.

        Raises
        ------
        ValueError
            If ``order`` is not an integer >= 1 or exceeds :attr:`max_order`.
        """
        order = _check_order(self.name, order)
        if self.max_order is not None and order > self.max_order:
            raise ValueError(f"method {self.name!r} estimates derivatives up to order "
                             f"{self.max_order}, got order={order}")
        return order

    def build(self, dt, order=2, **options):
        """Construct the method.

        Parameters
        ----------
        dt : float
            Sampling period [s].
        order : int
            Highest derivative wanted; the result has at least ``order + 1`` columns.
        **options
            Keyword options of the class (see :attr:`options`).

        Returns
        -------
        Differentiator
            A fresh instance.
        """
        order = self.check_order(order)
        if self.takes_order:
            return self.cls(dt, order=order, **options)
        return self.cls(dt, **options)


#: the registry of differentiation methods (a :class:`ehservo.registry.Registry`)
@functools.lru_cache(maxsize=256)
def _takes_order(cls) -> bool:
    """Whether ``cls``'s signature has ``order``, once per class (``inspect.signature`` of a
    class costs about 60 us, and ``simulate`` builds its differentiator at every call)."""
    return "order" in inspect.signature(cls).parameters


METHODS: Registry[MethodInfo] = Registry("differentiation method", METHOD_ORDER)


def _options_of(cls) -> tuple:
    params = inspect.signature(cls).parameters
    return tuple(n for n, p in params.items() if n not in ("self", "dt", "order")
                 and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY))


def register_method(name: str, cls: type | None = None, *, aliases=(), max_order=None,
                    needs_L=False, loop_kind=None, options=None, summary="", c_emitter=None):
    """Register a differentiation method (as a call or as a class decorator).

    Parameters
    ----------
    name : str
        Canonical name; normalised (lower case, ``-`` -> ``_``).
    cls : type, optional
        The Differentiator subclass. Omit it to use ``register_method`` as a decorator.
    aliases : sequence of str
        Other accepted names.
    max_order : int or None
        Highest derivative estimated (None: any).
    needs_L : bool
        Whether the Lipschitz constant ``L`` must be given.
    loop_kind : callable or None
        Compiled step kernel for the closed loop (see the module docstring), or None.
    options : sequence of str, optional
        Option names; default: the keyword parameters of ``cls`` besides ``dt`` and
        ``order``.
    summary : str
        One-line description; default: the first line of the class docstring.
    c_emitter : str or callable, optional
        The C template ``emitter(obj, precision, meta)`` or its place ``"module:function"``
        (:class:`ehservo.registry.Entry`); None: no C export.

    Returns
    -------
    MethodInfo or callable
        The registered entry; as a decorator, the class unchanged.

    Raises
    ------
    ValueError
        If the name or an alias is already taken.
    """
    if cls is None:
        def deco(c):
            register_method(name, c, aliases=aliases, max_order=max_order, needs_L=needs_L,
                            loop_kind=loop_kind, options=options, summary=summary,
                            c_emitter=c_emitter)
            return c
        return deco
    key = normalise_name(name)
    if max_order is not None:
        max_order = _check_order(key, max_order)
    info = MethodInfo(name=key, cls=cls, aliases=tuple(normalise_name(a) for a in aliases),
                      max_order=max_order, needs_L=bool(needs_L), loop_kind=loop_kind,
                      options=tuple(_options_of(cls) if options is None else options),
                      summary=summary or first_doc_line(cls), c_emitter=c_emitter)
    return METHODS.register(info)


def unregister_method(name: str) -> MethodInfo:
    """Remove a method (and its aliases) from the registry; returns its entry.

    Parameters
    ----------
    name : str
        Canonical name or alias.

    Returns
    -------
    MethodInfo
        The removed entry.
    """
    return METHODS.unregister(name)


def get_method(name) -> MethodInfo:
    """Look a method up by name or alias (case-insensitive, ``-`` or ``_``).

    Parameters
    ----------
    name : str
        E.g. ``"ard"``, ``"Super-Twisting"``, ``"classic"`` (alias of ``"central"``).

    Returns
    -------
    MethodInfo
        The registry entry.

    Raises
    ------
    ValueError
        For an unknown name: the message offers the closest name and lists the choices.
    """
    return METHODS.get(name)


def method_names(*, loop=False) -> list[str]:
    """Canonical names of the registered methods, in registry order (:data:`METHOD_ORDER`,
    then those registered at run time).

    Parameters
    ----------
    loop : bool
        If True, only the methods with a compiled closed-loop kernel (``loop_kind``).

    Returns
    -------
    list of str
        The names.
    """
    return METHODS.names(loop=loop)


def methods() -> list[MethodInfo]:
    """All registry entries, in registry order.

    Returns
    -------
    list of MethodInfo
        The entries.
    """
    return METHODS.entries()

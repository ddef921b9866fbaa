"""The one registry mechanism: a table of named entries (differentiation methods, controllers).

:class:`Registry` keeps the entries under a canonical name and its aliases (normalised by
:func:`ehservo.checks.normalise_name`: lower case, ``-`` -> ``_``), refuses a name twice, and
answers an unknown name with the closest one and the choices. The order of the names is one
explicit list given when the registry is made (the built-in entries, in the order of the CLI
choices, the comparison and the compiled loop's kernel table); an entry registered at run time
comes after them, in registration order.

:class:`Entry` is what every entry has in common (name, class, aliases, compiled loop kernel,
options, summary, C emitter). The two instances are
``ehservo.differentiators.registry.METHODS`` (entries
:class:`~ehservo.differentiators.registry.MethodInfo`) and
``ehservo.control.registry.CONTROLLERS`` (entries
:class:`~ehservo.control.registry.ControllerInfo`).
"""

from __future__ import annotations

import difflib
import importlib
import inspect
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Generic, TypeVar

from .checks import normalise_name

__all__ = ["Entry", "OptionError", "Registry", "first_doc_line"]


class OptionError(ValueError):
    """An entry was to be built with an option it does not take, or without one it needs
    (raised by the builders, :func:`ehservo.differentiators.build_differentiator` and
    :func:`ehservo.control.build_controller`; the message names the entry and its options)."""


def first_doc_line(obj) -> str:
    """The first line of ``obj``'s docstring ("" without one)."""
    return (inspect.getdoc(obj) or "").split("\n", 1)[0]


@dataclass(frozen=True)
class Entry:
    """What a registry knows about every entry.

    Attributes
    ----------
    name : str
        Canonical name (lower case, ``_`` between words), e.g. ``"super_twisting"``.
    cls : type
        The class of the objects built.
    aliases : tuple of str
        Other accepted names (normalised like ``name``).
    loop_kind : callable or None
        The compiled kernel the closed loop calls (:mod:`ehservo.simulation._kernels`), or
        None.
    options : tuple of str
        Names of the keyword options of :meth:`build`.
    summary : str
        One line for tables, ``--help`` and the documentation.
    c_emitter : str or callable or None
        The C template: ``emitter(obj, precision, meta) -> CModule``
        (:mod:`ehservo.export`), or its place ``"module:function"`` imported on first use
        (the export package is not loaded with the core); None: no C export.
    """

    name: str
    cls: type
    aliases: tuple = ()
    loop_kind: Callable | None = None
    options: tuple = ()
    summary: str = ""
    c_emitter: str | Callable | None = None

    def emitter(self) -> Callable | None:
        """The C emitter (imported if given by its place), or None without one."""
        e = self.c_emitter
        if isinstance(e, str):
            module, _, attr = e.partition(":")
            return getattr(importlib.import_module(module), attr)
        return e


Info = TypeVar("Info", bound=Entry)


class Registry(Generic[Info]):
    """A table of named entries, with aliases, an explicit order and did-you-mean errors.

    Parameters
    ----------
    what : str
        What an entry is, for messages (``"differentiation method"``, ``"controller"``).
    order : iterable of str
        The built-in names, in the order :meth:`names` lists them (normalised); names
        registered at run time follow in registration order.
    """

    def __init__(self, what: str, order: Iterable[str] = ()):
        self.what = what
        self.order = tuple(normalise_name(n, what=what) for n in order)
        if len(set(self.order)) != len(self.order):
            raise ValueError(f"{what} order lists a name twice: {self.order}")
        self._entries: dict[str, Info] = {}
        self._aliases: dict[str, str] = {}

    def normalise(self, name) -> str:
        """Canonical spelling of ``name`` (:func:`ehservo.checks.normalise_name`)."""
        return normalise_name(name, what=self.what)

    def register(self, info: Info) -> Info:
        """Enter ``info`` under ``info.name`` and its ``info.aliases`` (both normalised).

        Raises
        ------
        ValueError
            If the name or an alias is already taken; nothing is entered then.
        """
        keys = [info.name, *info.aliases]
        if keys != [self.normalise(k) for k in keys]:
            raise ValueError(f"{self.what} names must be normalised, got {keys}")
        for k in keys:
            if k in self._entries or k in self._aliases:
                raise ValueError(f"{self.what} name {k!r} is already registered")
        self._entries[info.name] = info
        for a in info.aliases:
            self._aliases[a] = info.name
        return info

    def unregister(self, name) -> Info:
        """Remove an entry (and its aliases), found by name or alias; returns it."""
        info = self.get(name)
        del self._entries[info.name]
        for a in info.aliases:
            self._aliases.pop(a, None)
        return info

    def get(self, name) -> Info:
        """The entry of a name or alias (case-insensitive, ``-`` or ``_``).

        Raises
        ------
        TypeError
            If ``name`` is not a str.
        ValueError
            For an unknown name: the message offers the closest name and lists the choices.
        """
        key = self.normalise(name)
        key = self._aliases.get(key, key)
        if key in self._entries:
            return self._entries[key]
        close = difflib.get_close_matches(key, list(self._entries) + list(self._aliases), n=1)
        hint = f"; did you mean {self._aliases.get(close[0], close[0])!r}?" if close else ""
        raise ValueError(f"unknown {self.what} {name!r}{hint} (choose from {self.names()})")

    def entries(self) -> list[Info]:
        """Every entry: the built-in ones in the explicit order, then the others."""
        rank = {n: i for i, n in enumerate(self.order)}
        later = len(rank)
        return sorted(self._entries.values(), key=lambda e: rank.get(e.name, later))

    def names(self, *, loop: bool = False) -> list[str]:
        """Canonical names in :meth:`entries` order (``loop``: only those with a
        compiled loop kernel)."""
        return [e.name for e in self.entries() if not loop or e.loop_kind is not None]

    def aliases(self) -> dict[str, str]:
        """Alias -> canonical name."""
        return dict(self._aliases)

    def find(self, obj) -> Info | None:
        """The entry of an object: the one whose class is exactly ``type(obj)``, else the
        first (in order) whose class ``obj`` is an instance of; None if none."""
        entries = self.entries()
        for e in entries:
            if type(obj) is e.cls:
                return e
        return next((e for e in entries if isinstance(obj, e.cls)), None)

    def missing(self) -> list[str]:
        """Names of the explicit order that are not registered (empty once the package's
        modules are imported)."""
        return [n for n in self.order if n not in self._entries]

    def snapshot(self) -> tuple:
        """The current table, for :meth:`restore` (tests that register toy entries)."""
        return dict(self._entries), dict(self._aliases)

    def restore(self, state: tuple) -> None:
        """Put back a table taken by :meth:`snapshot`."""
        self._entries, self._aliases = dict(state[0]), dict(state[1])

    def __contains__(self, name) -> bool:
        try:
            key = self.normalise(name)
        except TypeError:
            return False
        return key in self._entries or key in self._aliases

    def __iter__(self):
        return iter(self.entries())

    def __len__(self) -> int:
        return len(self._entries)

    def __repr__(self) -> str:
        return f"Registry({self.what!r}, {self.names()})"

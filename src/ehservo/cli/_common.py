"""Shared helpers of the ``ehservo`` subcommands: bad-input errors (exit status 2), unit labels,
the terminal console."""

from __future__ import annotations

import math
import sys

import click

# sampling periods [s] that diff and export-c accept: the library's one definition, so that
# the CLI and the library refuse the same periods
from ..checks import DT_RANGE

__all__ = ["DT_RANGE", "EXIT_BAD_INPUT", "EXIT_DIVERGED", "InputError", "RegistryChoice", "console",
           "differentiator_options", "label"]

#: exit status for unusable input (same as click's usage errors)
EXIT_BAD_INPUT = 2
#: exit status of ``ehservo run`` when the simulated loop diverged (outputs still written)
EXIT_DIVERGED = 3


class InputError(click.ClickException):
    """Bad input (file, column, value, option): printed as ``Error: ...`` on stderr, exit 2,
    no traceback."""

    exit_code = EXIT_BAD_INPUT


_CTRL_C = {"seen": False}


def _on_sigint(signum, frame):  # noqa: ARG001 - signal handler's signature
    _CTRL_C["seen"] = True
    raise KeyboardInterrupt


def watch_ctrl_c():
    """For one command: a Ctrl-C is also remembered. Python drops a KeyboardInterrupt raised
    while a ``__del__`` runs (a Dask future's) and prints it as "Exception ignored in ...
    Traceback", and the command then went on to its end; :func:`raise_missed_ctrl_c` raises
    it again, and that dropped KeyboardInterrupt is not printed (any other unraisable
    exception is, by the hook that was installed). Only from the main thread, only over
    Python's own handler, not again within a command. Returns the callable that puts back
    Python's handler and the hook (the command's end) unless they were replaced meanwhile."""
    import signal
    import threading

    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler):
        return lambda: None
    _CTRL_C["seen"] = False
    previous_hook = sys.unraisablehook

    def hook(unraisable):
        if not (_CTRL_C["seen"] and isinstance(unraisable.exc_value, KeyboardInterrupt)):
            previous_hook(unraisable)

    signal.signal(signal.SIGINT, _on_sigint)
    sys.unraisablehook = hook

    def restore():
        _CTRL_C["seen"] = False
        if signal.getsignal(signal.SIGINT) is _on_sigint:
            signal.signal(signal.SIGINT, signal.default_int_handler)
        if sys.unraisablehook is hook:
            sys.unraisablehook = previous_hook

    return restore


def raise_missed_ctrl_c():
    """KeyboardInterrupt if a Ctrl-C came since :func:`watch_ctrl_c` (called by the
    commands' progress callbacks: a dropped one takes effect at the next update)."""
    if _CTRL_C["seen"]:
        raise KeyboardInterrupt


def label(name: str, unit: str | None, power: int = 0) -> str:
    """Column header ``name [unit/s^power]``, e.g. ``label("velocity", "mm", 1)`` ->
    ``'velocity [mm/s]'``; no brackets when ``unit`` is None."""
    if not unit:
        return name
    per = "" if power == 0 else ("/s" if power == 1 else f"/s^{power}")
    return f"{name} [{unit}{per}]"


def console():
    """A rich console on the current stdout (wide when not a terminal, so tables do not
    wrap in logs and captured output; markup off, so ``[mm/s]`` prints as written)."""
    from rich.console import Console

    tty = sys.stdout.isatty()
    return Console(file=sys.stdout, width=None if tty else 150, highlight=False, markup=False)


class RegistryChoice(click.Choice):
    """A ``click.Choice`` whose choices are read from a registry at parse time, so that a
    method or controller registered after import is offered too; aliases and any case or
    ``-``/``_`` spelling are accepted and converted to the canonical name.

    Parameters
    ----------
    names : callable
        ``names() -> list of str``, the canonical names (e.g. ``method_names``).
    lookup : callable
        ``lookup(name) -> entry`` with a ``.name``; raises ValueError for an unknown name.
    """

    def __init__(self, names, lookup):
        self._names = names
        self._lookup = lookup
        super().__init__([], case_sensitive=False)

    @property
    def choices(self):
        return tuple(self._names())

    @choices.setter
    def choices(self, value):  # click.Choice.__init__ assigns it; the registry is the source
        pass

    def convert(self, value, param, ctx):
        try:
            name = self._lookup(value).name
        except (TypeError, ValueError) as exc:
            self.fail(str(exc), param, ctx)
        if name not in self.choices:
            self.fail(f"{value!r} is not one of {list(self.choices)}", param, ctx)
        return name


def differentiator_options(method, lipschitz, options=None, *, flag: str, bound: str,
                           loop: bool = False) -> dict:
    """A differentiation method's options from the command line: ``options`` with ``--L``
    as the method's option ``L`` (``--L`` is a spelling of that option, for the methods whose
    class takes one, :attr:`~ehservo.differentiators.MethodInfo.options`).

    Parameters
    ----------
    method : str
        The registered method (name or alias).
    lipschitz : float or None
        The value of ``--L`` [U/s^(order+1)].
    options : dict, optional
        The method's other options (``-O``, ``[ard]``...).
    flag : str
        The flag that names the method (``--method``, ``--differentiator``).
    bound : str
        What L bounds, for the message (e.g. ``"|y'''|, m/s^3"``).
    loop : bool
        The flag offers only the methods with a closed-loop kernel (``ehservo run``): the
        message names only those.

    Returns
    -------
    dict
        The options, with ``L`` when ``--L`` is given.

    Raises
    ------
    InputError
        For ``--L`` with a method that takes no L, a non-finite or non-positive ``--L``, or a
        method that needs L (:attr:`~ehservo.differentiators.MethodInfo.needs_L`) without it.
    """
    from ..differentiators.registry import get_method, methods

    info = get_method(method)
    opts = dict(options or {})
    if lipschitz is not None:
        if "L" not in info.options:
            users = ", ".join(m.name for m in methods() if "L" in m.options
                              and (not loop or m.loop_kind is not None))
            raise InputError(f"--L: L is an option of {flag} {users} only, not of {flag} "
                             f"{method} (it would be ignored)")
        if not (math.isfinite(lipschitz) and lipschitz > 0):
            raise InputError(f"--L must be a finite number > 0 ({bound}), got {lipschitz}")
        opts["L"] = lipschitz
    if info.needs_L and "L" not in opts:
        raise InputError(f"{flag} {method} needs --L, a bound on {bound}")
    return opts

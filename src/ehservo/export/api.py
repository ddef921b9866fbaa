"""``export_c``: write a differentiator or a control law as dependency-free C99.

Generated files (in the folder ``out``): ``ehservo_<name>.h`` and ``ehservo_<name>.c`` (the
algorithm: C99, no dynamic memory, no globals, a params struct with the values baked into
an initialiser, for a differentiator a state struct with ``init`` / ``reset`` / ``step``),
``main.c`` (a stdin -> stdout filter) and a ``Makefile``.
"""

from __future__ import annotations

import difflib
import shlex
from dataclasses import asdict, dataclass, fields, is_dataclass, replace
from pathlib import Path

from ..checks import check_dt
from ..control import build_controller, controller_of, design_params
from ..control.registry import controllers, get_controller
from ..differentiators import (
    Differentiator,
    build_differentiator,
    method_of,
)
from ..differentiators.registry import get_method, methods
from ..plant import BenchParams
from ..registry import OptionError
from ._common import PRECISIONS, CModule, write_module
from ._law import LAW_INPUTS

__all__ = ["EXPORT_METHODS", "EXPORT_CONTROLLERS", "ExportResult", "exportable_methods",
           "exportable_controllers", "generate_c", "export_c", "LAW_INPUTS"]


def exportable_methods() -> list[str]:
    """Registered differentiation methods with a C template (``MethodInfo.c_emitter``), in
    registry order."""
    return [m.name for m in methods() if m.c_emitter is not None]


def exportable_controllers() -> list[str]:
    """Registered controllers with a C template (``ControllerInfo.c_emitter``), in registry
    order."""
    return [c.name for c in controllers() if c.c_emitter is not None]


#: names for ``--method`` / ``--controller`` (registered, with a C template)
EXPORT_METHODS = tuple(exportable_methods())
EXPORT_CONTROLLERS = tuple(exportable_controllers())


@dataclass(frozen=True)
class ExportResult:
    """What :func:`export_c` wrote.

    Attributes
    ----------
    out : Path
        The folder.
    name : str
        The exported algorithm (files ``ehservo_<name>.*``).
    kind : str
        ``"differentiator"`` or ``"controller"``.
    files : tuple of Path
        The files written.
    n_out : int
        Numbers per output line of ``main.c`` (order + 1, or 1 for a law).
    n_in : int
        Numbers per input line of ``main.c``.
    layout : dict
        The C structs' members, ``{"params": [(name, kind)], ...}``, for ctypes views.
    precision : str
        ``"double"`` or ``"float"``.
    """

    out: Path
    name: str
    kind: str
    files: tuple
    n_out: int
    n_in: int
    layout: dict
    precision: str

    @property
    def filter_name(self) -> str:
        """Name of the filter program the Makefile builds."""
        return f"ehservo_{self.name}_filter"


def _info(name, lookup, choices, what):
    """The registry entry of ``name``, refused unless its class has a C template."""
    try:
        info = lookup(name)
    except (ValueError, TypeError):
        key = str(name).lower().replace("-", "_")
        close = difflib.get_close_matches(key, list(choices), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ValueError(f"no C export for {what} {name!r}{hint} (exportable: "
                         f"{', '.join(choices)})") from None
    if info.name not in choices:
        raise ValueError(f"{what} {info.name!r} has no C template yet (exportable: "
                         f"{', '.join(choices)})")
    return info


def _build_differentiator(method, dt, order, L, options):
    """(object, registry entry) of the differentiator to export, through
    :func:`~ehservo.differentiators.build_differentiator`."""
    if isinstance(method, Differentiator):
        info = method_of(method)
        if info is None or info.c_emitter is None:
            raise ValueError(f"no C export for {type(method).__name__} (exportable: "
                             f"{', '.join(exportable_methods())})")
        if options or L is not None:
            raise ValueError("give options either in the differentiator object or as "
                             "L= / options=, not both")
        return build_differentiator(method, order=None), info
    info = _info(method, get_method, exportable_methods(), "method")
    dt = check_dt(dt)
    opts = dict(options or {})
    if L is not None:
        if not info.needs_L:
            raise ValueError(f"L is an option of the methods that need it, not of "
                             f"{info.name!r}")
        opts["L"] = L
    if info.name == "auto" and "members" in opts:
        opts["members"] = _member_indices(opts["members"])
    return build_differentiator(info.name, dt=dt, order=order, **opts), info


def _member_indices(value) -> tuple:
    """``members`` of the auto bank as given to export: an int, a text ``"0,1,19"`` (as
    ``-O members=0,1,19`` leaves a single index or comma list) or a sequence of whole
    numbers (``-O`` turns a comma list into floats) -> a tuple of ints."""
    items = value.split(",") if isinstance(value, str) else (
        [value] if isinstance(value, int | float) else value)
    out = []
    try:
        for v in items:
            f = float(v)
            if isinstance(v, bool) or not (f.is_integer() and 0 <= f < 1e6):
                raise ValueError
            out.append(int(f))
    except (TypeError, ValueError):
        raise ValueError(f"auto option members: expected filter indices (whole numbers "
                         f">= 0, e.g. members=0,1,19), got {value!r}") from None
    return tuple(out)


def _build_law(controller, options):
    """(object, registry entry) of the law to export, through
    :func:`~ehservo.control.build_controller`; ``options`` may hold fields of the design
    model's BenchParams (applied on top of :func:`~ehservo.control.design_params`)."""
    if not isinstance(controller, str):
        info = controller_of(controller)
        if info is None or info.c_emitter is None:
            raise ValueError(f"no C export for {type(controller).__name__} (exportable: "
                             f"{', '.join(exportable_controllers())})")
        if options:
            raise ValueError("give options either in the controller object or as options=, "
                             "not both")
        return build_controller(controller), info
    info = _info(controller, get_controller, exportable_controllers(), "controller")
    opts = dict(options or {})
    model_names = {f.name for f in fields(BenchParams)}
    model_over = {k: opts.pop(k) for k in list(opts) if k in model_names}
    model = design_params()
    if model_over:
        model = replace(model, **model_over)  # validated by BenchParams.__post_init__
    try:
        return build_controller(info.name, model=model, **opts), info
    except OptionError as exc:
        raise OptionError(f"{exc} and the design model's BenchParams fields") from None


def _listed(v):
    return list(v) if isinstance(v, tuple) else v


def _describe(obj) -> dict:
    """Every value that went into the generated code, by name (for the banner).

    A law: its fields, the design model's last. A differentiator: ``dt``, ``order`` (a method
    whose class takes one, :attr:`MethodInfo.takes_order`), the fields of its settings
    dataclass ``params`` if it has one, then the attributes its class lists in
    ``EXPORT_FIELDS`` (default: the registry entry's options, without a ``params``).
    """
    if not isinstance(obj, Differentiator):
        d = {k: v for k, v in asdict(obj).items() if k != "model"}
        model = getattr(obj, "model", None)
        if model is not None:
            d["model"] = asdict(model)
        return d
    info = method_of(obj)
    d = {"dt": obj.dt}
    if info.takes_order:
        d["order"] = obj.order
    params = getattr(obj, "params", None)
    if is_dataclass(params):
        d.update({k: _listed(v) for k, v in asdict(params).items()})
    names = getattr(obj, "EXPORT_FIELDS", () if is_dataclass(params) else info.options)
    d.update({k: _listed(getattr(obj, k)) for k in names})
    return d


def generate_c(*, method=None, controller=None, dt: float = 1e-3, order: int | None = None,
               L: float | None = None, options: dict | None = None,
               precision: str = "double", command: str | None = None) -> CModule:
    """Generate (without writing) the C files of one differentiator or control law.

    Parameters
    ----------
    method : str or Differentiator, optional
        ``"ard"``, ``"levant"``, ``"super_twisting"``, ``"central"``, ``"kalman"`` (options
        ``q``, ``r``, ``model_order``), ``"auto"`` (options: the fields of
        :class:`~ehservo.differentiators.AutoKalmanParams`), or such an object
        (its own ``dt`` and options are used). Exclusive with ``controller``.
    controller : str or controller object, optional
        A law of ``ehservo.export.EXPORT_CONTROLLERS`` by name (``"backstepping"``,
        eq. (16); ``"linear"``, eq. (22); the laws beyond the paper), or an instance of its
        class. Exclusive with ``method``.
    dt : float
        Sampling period [s] of the differentiator (default 1 ms, the paper's 1 kHz).
    order : int, optional
        Highest derivative (Levant, central); default: the method's natural order.
    L : float, optional
        Lipschitz constant for levant and super_twisting [U/s^(order+1)].
    options : dict, optional
        Method options (fields of :class:`~ehservo.differentiators.ARDParams`, Levant's
        ``gains``, ...), or for a controller its fields (``c1``, ``K_y``...; for linear the
        arguments of :meth:`~ehservo.control.LinearStateFeedback.design`) and fields of the
        design model's :class:`~ehservo.plant.BenchParams` (applied on top of
        :func:`~ehservo.control.design_params`).
    precision : {"double", "float"}
        The C type of every real number.
    command : str, optional
        The command line recorded in the files' banner (default: the equivalent
        ``ehservo export-c`` call); any text: control characters are escaped and comment
        delimiters broken (:func:`ehservo.export._common.comment_text`), so it cannot
        reach the code or the Makefile's rules.

    Returns
    -------
    CModule, with ``.files()`` mapping file names to their text.
    """
    if (method is None) == (controller is None):
        raise ValueError("give exactly one of method= and controller=")
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {sorted(PRECISIONS)}, got {precision!r}")
    if command is not None and not isinstance(command, str):
        raise TypeError(f"command must be a str, got {type(command).__name__} {command!r}")
    if method is not None:
        obj, info = _build_differentiator(method, dt, order, L, options)
        label = method if isinstance(method, str) else type(obj).__name__
        flag = f"--method {label}"
    else:
        obj, info = _build_law(controller, options)
        if getattr(obj, "k_i", 0.0):
            raise NotImplementedError(
                f"no C template for {type(obj).__name__} with integral action (k_i = "
                f"{obj.k_i}); export it with k_i = 0")
        label = controller if isinstance(controller, str) else type(obj).__name__
        flag = f"--controller {label}"
    if command is None:
        parts = ["ehservo", "export-c", *flag.split()]
        if method is not None and isinstance(method, str):
            parts += ["--dt", repr(float(dt))]
            if order is not None:
                parts += ["--order", str(order)]
            if L is not None:
                parts += ["--L", repr(float(L))]
        for k, v in (options or {}).items():
            parts += ["-O", f"{k}={v}"]
        if precision == "float":
            parts.append("--float")
        parts += ["--out", "DIR"]
        command = shlex.join(parts)
    meta = {"command": command, "precision": precision, "options": _describe(obj)}
    return info.emitter()(obj, precision, meta)  # the entry's C template


def export_c(out, *, method=None, controller=None, dt: float = 1e-3, order: int | None = None,
             L: float | None = None, options: dict | None = None, precision: str = "double",
             force: bool = False, command: str | None = None) -> ExportResult:
    """Write a differentiator or a control law as C99 into the folder ``out``.

    Parameters
    ----------
    out : str or Path
        Folder to write (created; its parent must exist). An existing folder keeps its
        other files; existing generated files are replaced only with ``force``.
    method : str or Differentiator, optional
        The differentiator, by name or as an object (see :func:`generate_c`). Exclusive with
        ``controller``.
    controller : str or controller object, optional
        The control law, by name or as an object (see :func:`generate_c`).
    dt : float
        Sampling period [s] of the differentiator (default 1 ms, the paper's 1 kHz).
    order : int, optional
        Highest derivative (Levant, central); default: the method's natural order.
    L : float, optional
        Lipschitz constant for levant and super_twisting [U/s^(order+1)].
    options : dict, optional
        Method or law options, as in :func:`generate_c`.
    precision : {"double", "float"}
        The C type of every real number (default ``"double"``).
    command : str, optional
        The command line recorded in the files' banner (escaped; see :func:`generate_c`).
    force : bool
        Replace ``ehservo_<name>.h/.c``, ``main.c`` and ``Makefile`` if they exist.

    Returns
    -------
    ExportResult

    Raises
    ------
    ValueError
        for an unknown method / controller / option or a bad value (the message names it).
    FileExistsError
        if a generated file exists and ``force`` is False (nothing is written).

    Examples
    --------
    >>> export_c("ard_c", method="ard", dt=1e-3)                      # doctest: +SKIP
    >>> export_c("bs_c", controller="backstepping", options={"c1": 40})  # doctest: +SKIP
    """
    mod = generate_c(method=method, controller=controller, dt=dt, order=order, L=L,
                     options=options, precision=precision, command=command)
    paths = write_module(mod.files(), Path(out), force=force)
    return ExportResult(Path(out), mod.name, mod.kind, tuple(paths), mod.n_out, mod.n_in,
                        mod.layout, precision)

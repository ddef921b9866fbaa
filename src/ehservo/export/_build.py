"""Build and load exported C with the system compiler (for tests, benchmarks and users).

:func:`compile_c` runs ``cc`` on an exported folder (the filter program or a shared
library); :class:`CDifferentiator` and :class:`CLaw` call the shared library through
``ctypes`` with the same interface as the Python objects (``step(x)``, ``u(...)``).
"""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np

__all__ = ["STRICT_FLAGS", "CompileError", "find_compiler", "compile_c", "CDifferentiator",
           "CLaw", "struct_type"]

#: the flags the generated code must compile cleanly with, plus no FMA contraction
STRICT_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-ffp-contract=off")


class CompileError(RuntimeError):
    """The C compiler failed; the message holds its command line and output."""


def find_compiler() -> str | None:
    """Path of the system C compiler (``$CC``, ``cc``, ``gcc`` or ``clang``), or None."""
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and (path := shutil.which(name)):
            return path
    return None


def compile_c(folder, name: str, *, opt: str = "-O2", shared: bool = False,
              extra: tuple = (), output: str | None = None) -> Path:
    """Compile ``ehservo_<name>.c`` (with ``main.c`` unless ``shared``) in ``folder``.

    Parameters
    ----------
    folder : str or Path
        An exported folder.
    name : str
        The exported name (``"ard"``, ``"backstepping"``, ...).
    opt : str
        Optimisation flag (``"-O2"``, ``"-O0"``).
    shared : bool
        Build a shared library for ctypes instead of the filter program.
    extra : tuple of str
        More compiler flags (e.g. ``("-fsanitize=address,undefined",)``).
    output : str, optional
        File name of the result inside ``folder`` (default from the other arguments).

    Returns
    -------
    Path
        The executable or library.

    Raises
    ------
    CompileError
        if there is no compiler or it fails (warnings are errors).
    """
    cc = find_compiler()
    if cc is None:
        raise CompileError("no C compiler found (set CC, or install cc / gcc / clang)")
    folder = Path(folder)
    stem = f"ehservo_{name}"
    tag = (opt.lstrip("-") + "".join(f.split("=")[0].lstrip("-")[:4] for f in extra)) or "x"
    if output is None:
        output = f"lib{stem}_{tag}.so" if shared else f"{stem}_filter_{tag}"
    srcs = [f"{stem}.c"] if shared else ["main.c", f"{stem}.c"]
    cmd = [cc, *STRICT_FLAGS, opt, *extra]
    if shared:
        cmd += ["-fPIC", "-shared"]
    cmd += ["-o", output, *srcs, "-lm"]
    proc = subprocess.run(cmd, cwd=folder, capture_output=True, text=True)
    if proc.returncode != 0 or proc.stderr.strip():
        raise CompileError(f"{' '.join(cmd)} (in {folder}) failed:\n{proc.stderr}")
    return folder / output


def _real(precision):
    return ctypes.c_float if precision == "float" else ctypes.c_double


def struct_type(members, precision="double", name="S"):
    """A ctypes Structure with the members of a generated C struct (``layout`` entries:
    ``(name, kind)`` with kind ``"real"``, ``"int"`` or ``"real[n]"``)."""
    real = _real(precision)
    fields = []
    for n, kind in members:
        if kind == "int":
            fields.append((n, ctypes.c_int))
        elif kind.startswith("real["):
            fields.append((n, real * int(kind[5:-1])))
        else:
            fields.append((n, real))
    return type(name, (ctypes.Structure,), {"_fields_": fields})


def _views(buf, layout, precision, kind):
    """ctypes views (params, consts, vars) of a state or params buffer."""
    P = struct_type(layout["params"], precision, "Params")
    if kind == "params":
        if ctypes.sizeof(P) != len(buf):
            raise ValueError(f"layout gives {ctypes.sizeof(P)} bytes, the C params struct "
                             f"has {len(buf)}")
        return P.from_buffer(buf)
    C = struct_type(layout["consts"], precision, "Consts")
    V = struct_type(layout["vars"], precision, "Vars")
    S = type("State", (ctypes.Structure,), {"_fields_": [("p", P), ("c", C), ("v", V)]})
    if ctypes.sizeof(S) != len(buf):
        raise ValueError(f"layout gives {ctypes.sizeof(S)} bytes, the C state has {len(buf)}")
    return S.from_buffer(buf)


class CDifferentiator:
    """An exported differentiator loaded from its shared library (ctypes).

    Parameters
    ----------
    lib : str or Path
        The shared library ``libehservo_<name>*.so`` (:func:`compile_c` with ``shared=True``).
    name : str
        The exported name.
    n_out : int
        Number of estimates (order + 1).
    precision : str
        ``"double"`` or ``"float"`` (as exported).
    layout : dict, optional
        The export's ``layout``: gives :attr:`p` and :attr:`s`, ctypes views of the params
        and state structs by member name.
    """

    def __init__(self, lib, name: str, n_out: int, precision: str = "double", layout=None):
        self.lib = ctypes.CDLL(str(lib))
        self.n_out = int(n_out)
        real = _real(precision)
        st = f"ehservo_{name}"
        f = {k: getattr(self.lib, f"{st}_{k}") for k in
             ("sizeof_state", "sizeof_params", "default_params", "check", "init", "reset",
              "step")}
        for k in ("sizeof_state", "sizeof_params"):
            f[k].restype = ctypes.c_size_t
            f[k].argtypes = []
        f["default_params"].argtypes = [ctypes.c_void_p]
        f["default_params"].restype = None
        f["check"].argtypes = [ctypes.c_void_p]
        f["check"].restype = ctypes.c_char_p
        f["init"].argtypes = [ctypes.c_void_p, ctypes.c_void_p]
        f["init"].restype = ctypes.c_int
        f["reset"].argtypes = [ctypes.c_void_p]
        f["reset"].restype = None
        f["step"].argtypes = [ctypes.c_void_p, real, ctypes.POINTER(real)]
        f["step"].restype = None
        self._f = f
        self.sizeof_state = int(f["sizeof_state"]())
        self.state = ctypes.create_string_buffer(self.sizeof_state)
        self.params = ctypes.create_string_buffer(int(f["sizeof_params"]()))
        f["default_params"](self.params)
        self._out = (real * self.n_out)()
        self.init()
        if layout is not None:
            self.p = _views(self.params, layout, precision, "params")
            self.s = _views(self.state, layout, precision, "state")

    def check(self) -> str | None:
        """The C check() of the current params: None or the message."""
        msg = self._f["check"](self.params)
        return None if msg is None else msg.decode()

    def init(self) -> int:
        """C init() with the current params (0 on success)."""
        return int(self._f["init"](self.state, self.params))

    def reset(self) -> None:
        self._f["reset"](self.state)

    def step(self, x: float) -> np.ndarray:
        """One sample: the estimates as a float64 array of n_out."""
        self._f["step"](self.state, x, self._out)
        return np.array(self._out[:], dtype=np.float64)

    def step_into(self, x: float):
        """One sample; returns the ctypes output array (no copy, for hot loops)."""
        self._f["step"](self.state, x, self._out)
        return self._out


class CLaw:
    """An exported control law loaded from its shared library (ctypes):
    ``u(y_d, v_d, a_d, j_d, y, v_hat, a_hat, p1, p2, pP, pT)``.

    Parameters
    ----------
    lib : str or Path
        The shared library (:func:`compile_c` with ``shared=True``).
    name : str
        The exported name.
    precision : str
        ``"double"`` or ``"float"`` (as exported).
    layout : dict, optional
        The export's ``layout``: gives :attr:`p`, a ctypes view of the params struct.
    """

    def __init__(self, lib, name: str, precision: str = "double", layout=None):
        from ._law import LAW_INPUTS

        self.lib = ctypes.CDLL(str(lib))
        real = _real(precision)
        st = f"ehservo_{name}"
        self._u = getattr(self.lib, f"{st}_u")
        self._u.argtypes = [ctypes.c_void_p] + [real] * len(LAW_INPUTS)
        self._u.restype = real
        size = getattr(self.lib, f"{st}_sizeof_params")
        size.restype = ctypes.c_size_t
        self.params = ctypes.create_string_buffer(int(size()))
        dp = getattr(self.lib, f"{st}_default_params")
        dp.argtypes = [ctypes.c_void_p]
        dp(self.params)
        if layout is not None:
            self.p = _views(self.params, layout, precision, "params")
        self._check = getattr(self.lib, f"{st}_check")
        self._check.argtypes = [ctypes.c_void_p]
        self._check.restype = ctypes.c_char_p

    def check(self) -> str | None:
        msg = self._check(self.params)
        return None if msg is None else msg.decode()

    def u(self, *inputs) -> float:
        return float(self._u(self.params, *inputs))

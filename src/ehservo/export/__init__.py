"""Export the differentiators and control laws as dependency-free C99 for real controllers.

:func:`export_c` writes ``ehservo_<name>.h``, ``ehservo_<name>.c``, a ``main.c``
stdin -> stdout filter and a ``Makefile``; :func:`generate_c` returns the same text without
writing. The C mirrors the numba kernels' arithmetic operation by operation: compiled with
``-ffp-contract=off`` it reproduces the Python numbers (tests/export measure it).
:func:`compile_c`, :class:`CDifferentiator` and :class:`CLaw` build the exported code with
the system compiler and call it from Python through ctypes. :func:`export_fmu` packs a
differentiator, a law or the bench plant as an FMI 3.0 / 2.0 co-simulation unit (sources and
a binary built at export time); :func:`cosimulate` runs a controller FMU against a plant FMU
in FMPy with simulate()'s sensors.
"""

from ._build import CDifferentiator, CLaw, CompileError, compile_c, find_compiler
from .api import (
    EXPORT_CONTROLLERS,
    EXPORT_METHODS,
    LAW_INPUTS,
    ExportResult,
    export_c,
    generate_c,
)
from .cosim import cosimulate
from .fmu import FmuResult, export_fmu

__all__ = [
    "EXPORT_CONTROLLERS",
    "EXPORT_METHODS",
    "LAW_INPUTS",
    "CDifferentiator",
    "CLaw",
    "CompileError",
    "ExportResult",
    "FmuResult",
    "compile_c",
    "cosimulate",
    "export_c",
    "export_fmu",
    "find_compiler",
    "generate_c",
]

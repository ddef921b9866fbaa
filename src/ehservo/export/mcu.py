"""Microcontroller footprint of the exported C: cross-compiled for a Cortex-M4F, measured.

:func:`mcu_footprint` exports one differentiator or law, compiles its ``ehservo_<name>.c``
with ``arm-none-eabi-gcc`` for a Cortex-M4F (:data:`CORTEX_M4F`, ``-Os``,
``-Wdouble-promotion -Werror`` in single precision) and measures

- RAM: ``sizeof`` the state struct (a differentiator: params copy, constants, per-sample
  variables) or, for a law, of its params struct (plus its state struct for a law that has
  one, such as ``adaptive_robust``'s estimates), read from the size of
  a probe array ``char[sizeof(...)]`` in the object (``arm-none-eabi-nm -S``);
- flash: text + data of the object (``arm-none-eabi-size``): code and const tables, without
  the libm functions it calls (listed in ``undefined``);
- stack: the largest frame of the step function (``-fstack-usage``; callees in libm not
  included), and of any function;
- double helpers: the ``__aeabi_d*`` / ``__aeabi_f2d``-style software double routines the
  object calls (none may appear in a ``float`` build).
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

from .api import EXPORT_CONTROLLERS, EXPORT_METHODS, export_c

__all__ = ["CORTEX_M4F", "ARM_CC", "MCU_CASES", "Footprint", "find_arm_toolchain",
           "mcu_footprint", "double_helpers"]

#: target flags: Cortex-M4 with its single-precision FPU, hard-float ABI, size-optimised
CORTEX_M4F = ("-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16", "-Os")
#: the cross compiler (Debian: gcc-arm-none-eabi, libnewlib-arm-none-eabi)
ARM_CC = "arm-none-eabi-gcc"
#: warnings that must not appear (the host's strict flags, plus no float -> double promotion
#: in single precision)
_WARN = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-ffp-contract=off")

#: what an exported method needs to be built at all: L [m/s^3] for levant and super_twisting,
#: q [m^2/s^7] and r [m^2] for kalman
_NEEDS = {"levant": dict(L=10.0), "super_twisting": dict(L=10.0),
          "kalman": dict(options={"q": 100.0, "r": 3.3e-11})}
#: name -> export_c keyword arguments of every exported method and law (the registries'
#: exportable ones, default options)
MCU_CASES = {**{m: dict(method=m, **_NEEDS.get(m, {})) for m in EXPORT_METHODS},
             **{c: dict(controller=c) for c in EXPORT_CONTROLLERS}}


@dataclass(frozen=True)
class Footprint:
    """What one exported algorithm costs on the target.

    Attributes
    ----------
    name : str
        The exported name.
    precision : str
        ``"float"`` or ``"double"``.
    ram : int
        Bytes of the state struct (differentiator), the params struct (law), or both (a
        law with a state, such as adaptive_robust's estimates).
    flash : int
        Bytes of code and const data of the object (text + data).
    stack_step : int
        Stack bytes of the step function (``step`` or ``u``) itself.
    stack_max : int
        Largest stack frame of any function of the object [bytes].
    undefined : tuple of str
        External functions the object calls (libm, memcpy...).
    linked_doubles : tuple of str
        The software double routines in a whole program (a ``main`` that inits and steps
        it) linked with newlib's libm (``--specs=nosys.specs -lm``): what libm pulls in too.
    """

    name: str
    precision: str
    ram: int
    flash: int
    stack_step: int
    stack_max: int
    undefined: tuple
    linked_doubles: tuple

    @property
    def double_helpers(self) -> tuple:
        """The software double-precision routines among :attr:`undefined`."""
        return double_helpers(self.undefined)


def find_arm_toolchain() -> dict | None:
    """Paths of arm-none-eabi gcc, nm and size, or None if one is missing."""
    tools = {k: shutil.which(f"arm-none-eabi-{k}") for k in ("gcc", "nm", "size")}
    return tools if all(tools.values()) else None


_DOUBLE_DOUBLES = ("__aeabi_d", "__aeabi_f2d", "__aeabi_i2d", "__aeabi_ui2d", "__aeabi_l2d",
                   "__aeabi_ul2d", "__adddf3", "__subdf3", "__muldf3", "__divdf3",
                   "__extendsfdf2", "__truncdfsf2")


def double_helpers(symbols) -> tuple:
    """The symbols that are software double routines (``__aeabi_d*``, ``__aeabi_f2d``,
    ``__aeabi_i2d``..., libgcc's ``__*df*``) or double libm functions (``floor``, ``exp``...:
    a name whose float version ``<name>f`` exists among the usual libm ones)."""
    libm = {"sqrt", "cbrt", "pow", "fabs", "exp", "tanh", "copysign", "floor", "ceil", "log",
            "sin", "cos", "atan2", "fmod", "round", "trunc"}
    return tuple(s for s in symbols if s.startswith(_DOUBLE_DOUBLES) or s in libm)


def _run(cmd, cwd):
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    if proc.returncode != 0 or proc.stderr.strip():
        raise RuntimeError(f"{' '.join(map(str, cmd))} (in {cwd}) failed:\n{proc.stderr}")
    return proc.stdout


def mcu_footprint(name: str, precision: str = "float", *, folder=None,
                  extra: tuple = ()) -> Footprint:
    """Export :data:`MCU_CASES` ``[name]``, cross-compile it for a Cortex-M4F and measure it.

    Parameters
    ----------
    name : str
        A key of :data:`MCU_CASES`.
    precision : {"float", "double"}
        The exported real type; ``float`` builds add ``-Wdouble-promotion``.
    folder : str or Path, optional
        Where to export and build (default: a temporary folder, removed).
    extra : tuple of str
        More compiler flags.

    Returns
    -------
    Footprint

    Raises
    ------
    RuntimeError
        if the toolchain is missing or a compilation fails or warns.
    """
    tools = find_arm_toolchain()
    if tools is None:
        raise RuntimeError("arm-none-eabi-gcc, -nm and -size are needed (Debian: apt-get "
                           "install gcc-arm-none-eabi libnewlib-arm-none-eabi)")
    if folder is None:
        with tempfile.TemporaryDirectory() as tmp:
            return mcu_footprint(name, precision, folder=tmp, extra=extra)
    out = Path(folder) / f"{name}_{precision}"
    res = export_c(out, precision=precision, force=True, **MCU_CASES[name])
    st = f"ehservo_{res.name}"
    flags = [*_WARN, *CORTEX_M4F, *extra]
    if precision == "float":
        flags.append("-Wdouble-promotion")
    _run([tools["gcc"], *flags, "-fstack-usage", "-c", "-o", f"{st}.o", f"{st}.c"], out)
    header = (out / f"{st}.h").read_text()
    stateful_law = res.kind != "differentiator" and f"{st}_state;" in header
    what = (f"{st}_state" if res.kind == "differentiator"
            else f"{st}_params) + sizeof({st}_state" if stateful_law else f"{st}_params")
    (out / "probe.c").write_text(f'#include "{st}.h"\nchar ehs_probe[sizeof({what})];\n')
    _run([tools["gcc"], *flags, "-c", "-o", "probe.o", "probe.c"], out)
    probe = _run([tools["nm"], "-S", "probe.o"], out)
    ram = next(int(ln.split()[1], 16) for ln in probe.splitlines()
               if ln.split()[-1] == "ehs_probe")
    size = _run([tools["size"], f"{st}.o"], out).splitlines()[-1].split()
    flash = int(size[0]) + int(size[1])
    stack = {}
    for ln in (out / f"{st}.su").read_text().splitlines():
        where, nbytes = ln.split("\t")[:2]
        stack[where.rsplit(":", 1)[-1]] = int(nbytes)
    step = f"{st}_step" if res.kind == "differentiator" else f"{st}_u"
    nm = _run([tools["nm"], f"{st}.o"], out)
    undefined = tuple(sorted(ln.split()[-1] for ln in nm.splitlines()
                             if ln.split()[0] == "U"))
    main_c = _MAIN["stateful controller" if stateful_law else res.kind]
    (out / "mcu_main.c").write_text(main_c.replace("NAME", st))
    _run([tools["gcc"], *flags, "--specs=nosys.specs", "-o", "mcu_main.elf", "mcu_main.c",
          f"{st}.c", "-lm"], out)
    linked = _run([tools["nm"], "mcu_main.elf"], out)
    linked_doubles = double_helpers(sorted({ln.split()[-1] for ln in linked.splitlines()
                                            if len(ln.split()) >= 2}))
    return Footprint(res.name, precision, ram, flash, stack[step], max(stack.values()),
                     undefined, linked_doubles)


#: a whole program for the link check: volatile inputs, so nothing is folded away
_MAIN = {
    "differentiator": """#include "NAME.h"
int main(void)
{
    NAME_params p;
    NAME_state s;
    NAME_real out[64];
    volatile NAME_real x = 1;
    int i;
    NAME_default_params(&p);
    if (NAME_init(&s, &p) != 0) {
        return 1;
    }
    for (i = 0; i < 100; ++i) {
        NAME_step(&s, x * (NAME_real)i, out);
    }
    return out[0] > 0;
}
""",
    "controller": """#include "NAME.h"
int main(void)
{
    NAME_params p;
    volatile NAME_real x = 1;
    NAME_default_params(&p);
    if (NAME_check(&p) != 0) {
        return 1;
    }
    return NAME_u(&p, x, x, x, x, x, x, x, x, x, x, x) > 0;
}
""",
    "stateful controller": """#include "NAME.h"
int main(void)
{
    NAME_params p;
    NAME_state s;
    volatile NAME_real x = 1;
    int i;
    NAME_real u = 0;
    NAME_default_params(&p);
    if (NAME_check(&p) != 0) {
        return 1;
    }
    NAME_init(&s, &p);
    for (i = 0; i < 100; ++i) {
        u += NAME_u(&p, &s, x, x, x, x, x, x, x, x, x, x, x);
    }
    return u > 0;
}
""",
}

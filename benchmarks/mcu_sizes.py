"""RAM, flash and stack of every exported method and law on a Cortex-M4F, measured.

Usage: python benchmarks/mcu_sizes.py [--precision float|double|both]

Exports each of ``ehservo.export.mcu.MCU_CASES`` (default options, dt = 1 ms),
cross-compiles ``ehservo_<name>.c`` with ``arm-none-eabi-gcc -mcpu=cortex-m4 -mthumb
-mfloat-abi=hard -mfpu=fpv4-sp-d16 -Os`` (plus ``-Wdouble-promotion -Werror`` in float)
and prints a Markdown table (the one in docs/microcontroller.md, which
tests/export/test_cortex_m4.py checks against a fresh measurement):

- RAM: sizeof the state struct (a law: its params struct; it has no state) [bytes];
- flash: text + data of the object, code and const tables, libm excluded [bytes];
- stack: the step()/u() frame and the largest frame of the object (-fstack-usage; the libm
  functions it calls not included) [bytes];
- the software double routines the object calls (none in float).
"""

from __future__ import annotations

import argparse
import subprocess
import sys

from ehservo.export.mcu import ARM_CC, MCU_CASES, mcu_footprint

HEAD = ("| exported | precision | RAM (state) [B] | flash (code + tables) [B] | "
        "stack step / max [B] | double helpers |")


def table(precisions) -> str:
    """The Markdown table of every case in ``precisions``."""
    rows = [HEAD, "|" + "---|" * 6]
    for prec in precisions:
        for name in MCU_CASES:
            f = mcu_footprint(name, prec)
            helpers = len(f.double_helpers)
            rows.append(f"| {name} | {prec} | {f.ram} | {f.flash} | {f.stack_step} / "
                        f"{f.stack_max} | {helpers if helpers else 'none'} |")
    return "\n".join(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--precision", choices=("float", "double", "both"), default="both")
    args = ap.parse_args(argv)
    precs = ("float", "double") if args.precision == "both" else (args.precision,)
    version = subprocess.run([ARM_CC, "--version"], capture_output=True,
                             text=True).stdout.splitlines()[0]
    print(f"{version}, -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -Os\n")
    print(table(precs))
    return 0


if __name__ == "__main__":
    sys.exit(main())

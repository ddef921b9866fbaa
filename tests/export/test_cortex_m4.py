"""Every exported method and law cross-compiled for a Cortex-M4F (arm-none-eabi-gcc, -Os):
no double arithmetic in single precision, and the footprint table of docs/microcontroller.md
still true.

The table is a measurement (benchmarks/mcu_sizes.py, gcc 12.2.1); a later compiler or a
template change moves the numbers a little, so each must stay within 15 % (+ 16 bytes) of a
fresh measurement -- re-run the script and paste its table when one does not.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from ehservo.export.mcu import MCU_CASES, find_arm_toolchain, mcu_footprint

DOCS = Path(__file__).resolve().parents[2] / "docs" / "microcontroller.md"

pytestmark = pytest.mark.skipif(find_arm_toolchain() is None, reason=(
    "no arm-none-eabi-gcc (Debian: apt-get install gcc-arm-none-eabi "
    "libnewlib-arm-none-eabi; .ci/run installs them as root)"))


def doc_table():
    """(name, precision) -> (ram, flash, stack_step, stack_max, helpers) of the docs table."""
    rows = {}
    for line in DOCS.read_text().splitlines():
        m = re.match(r"\| (\w+) \| (float|double) \| (\d+) \| (\d+) \| (\d+) / (\d+) \| "
                     r"(none|\d+) \|$", line)
        if m:
            nums = tuple(int(x) for x in m.groups()[2:6])
            rows[m[1], m[2]] = (*nums, 0 if m[7] == "none" else int(m[7]))
    return rows


def test_the_table_has_every_case():
    assert set(doc_table()) == {(n, p) for n in MCU_CASES for p in ("float", "double")}


@pytest.fixture(scope="module")
def measured(tmp_path_factory):
    folder = tmp_path_factory.mktemp("m4")
    return {(n, p): mcu_footprint(n, p, folder=folder) for p in ("float", "double")
            for n in MCU_CASES}


@pytest.mark.parametrize("name", sorted(MCU_CASES))
def test_float_builds_have_no_double_arithmetic(name, measured):
    """Built with -Wdouble-promotion -Werror (mcu_footprint fails on any warning); neither
    the object nor a whole program linked with newlib's libm calls a double routine."""
    f = measured[name, "float"]
    assert f.double_helpers == (), f.undefined
    assert f.linked_doubles == ()
    # the check sees them where they are: a double build is full of them
    assert measured[name, "double"].double_helpers


@pytest.mark.parametrize("name", sorted(MCU_CASES))
@pytest.mark.parametrize("precision", ["float", "double"])
def test_footprint_matches_the_docs_table(name, precision, measured):
    f = measured[name, precision]
    ram, flash, st_step, st_max, helpers = doc_table()[name, precision]
    for what, got, doc in [("RAM", f.ram, ram), ("flash", f.flash, flash),
                           ("stack of step", f.stack_step, st_step),
                           ("largest stack frame", f.stack_max, st_max)]:
        assert abs(got - doc) <= 0.15 * doc + 16, (
            f"{name} {precision}: {what} {got} B, the docs table says {doc} B (re-run "
            "benchmarks/mcu_sizes.py)")
    assert (helpers == 0) == (f.double_helpers == ())


def test_auto_state_fits_a_small_part(measured):
    """The issue's bound: the float auto state <= 4 KB; the tables are flash, not state."""
    f = measured["auto", "float"]
    assert f.ram <= 4096
    assert f.flash > 50 * f.ram  # the bank (221 KB at 1 ms) is in the object, not the state


def test_ard_no_larger_than_before(measured):
    """The ARD's state as at a1f57c1 (180 B float, 360 B double on the Cortex-M4F)."""
    assert measured["ard", "float"].ram <= 180
    assert measured["ard", "double"].ram <= 360

"""``--float`` exports build with the host compiler under ``-Wdouble-promotion -Werror`` and
call no double-precision libm function (the Cortex-M4F check of test_cortex_m4.py needs the
cross compiler; this one runs wherever cc does)."""

from __future__ import annotations

import shutil
import subprocess

import pytest

from ehservo.export import export_c, find_compiler
from ehservo.export._build import STRICT_FLAGS
from ehservo.export.mcu import MCU_CASES, double_helpers


@pytest.mark.skipif(shutil.which("nm") is None, reason="no nm (binutils) on PATH")
@pytest.mark.parametrize("name", sorted(MCU_CASES))
def test_float_object_has_no_double(name, tmp_path):
    res = export_c(tmp_path / name, precision="float", **MCU_CASES[name])
    src = f"ehservo_{res.name}.c"
    proc = subprocess.run([find_compiler(), *STRICT_FLAGS, "-O2", "-Wdouble-promotion", "-c",
                           "-o", "x.o", src], cwd=res.out, capture_output=True, text=True)
    assert proc.returncode == 0 and not proc.stderr, proc.stderr
    nm = subprocess.run(["nm", "x.o"], cwd=res.out, capture_output=True, text=True,
                        check=True).stdout
    undefined = [ln.split()[-1] for ln in nm.splitlines() if ln.split()[0] == "U"]
    assert double_helpers(undefined) == (), undefined

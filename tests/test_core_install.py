"""The core install (issue 21): importing ehservo and the core commands (diff, run, export-c,
the paper's band) need none of the ``sweep`` extra (Dask, Optuna, pandas) nor pyarrow;
``ehservo sweep`` and ``ehservo tune`` without the extra exit 2 naming it, and so does
``ehservo export-fmu`` without the ``fmu`` extra (FMPy).

Each test runs a fresh interpreter in which the extra's packages are made uninstalled
(``sys.modules[name] = None``: ``import name`` fails and ``importlib.util.find_spec`` says
None, as on a machine without them).
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

SRC = str(Path(__file__).resolve().parents[1] / "src")
EXTRA = ("dask", "distributed", "optuna", "pandas", "pyarrow", "sqlalchemy", "fmpy")

_PRELUDE = f"""
import sys
for name in {EXTRA!r}:
    sys.modules[name] = None
"""


def _python(code, tmp_path, **kw):
    env = {**os.environ, "PYTHONPATH": SRC}
    return subprocess.run([sys.executable, "-c", _PRELUDE + code], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=600, **kw)


def test_importing_ehservo_imports_no_extra(tmp_path):
    code = ("import sys\nimport ehservo, ehservo.cli, ehservo.sweep, ehservo.experiments\n"
            f"print(sorted(m for m in sys.modules if m.split('.')[0] in {EXTRA!r}))")
    env = {**os.environ, "PYTHONPATH": SRC}
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_core_commands_run_without_the_extras(tmp_path):
    code = """
import json, sys
import numpy as np
from ehservo.cli import main

t = np.arange(2000) * 1e-3
with open("sig.csv", "w") as f:
    f.write("time,pos\\n")
    for a, b in zip(t, 0.01 * np.sin(2 * np.pi * t)):
        f.write(f"{float(a)!r},{float(b)!r}\\n")
def cli(*args):
    try:
        main(list(args), standalone_mode=False)
    except SystemExit as exc:
        assert not exc.code, (args, exc.code)
cli("diff", "sig.csv", "-c", "pos", "-t", "time", "-o", "est.csv")
cli("run", "--trajectory", "quintic", "--duration", "1.5", "--out", "run1")
cli("export-c", "--method", "ard", "--out", "ard_c")
from ehservo.experiments.band import run_bands
b = run_bands(quick=True, runs=2, workers=2)
print(json.dumps({"n": [r["n_ok"] + r["n_bad"] for r in b["bands"]]}))
"""
    out = _python(code, tmp_path)
    assert out.returncode == 0, out.stdout + out.stderr
    assert (tmp_path / "est.csv").stat().st_size > 0
    assert (tmp_path / "run1" / "metrics.json").exists()
    assert (tmp_path / "ard_c" / "Makefile").exists()
    assert set(json.loads(out.stdout.strip().splitlines()[-1])["n"]) == {2}


@pytest.mark.parametrize("command", ["sweep", "tune"])
def test_sweep_and_tune_without_the_extra_exit_2_naming_it(tmp_path, command):
    (tmp_path / "s.toml").write_text("[sweep]\nruns = 1\n")
    code = f"""
from ehservo.cli import main
main(["{command}", "s.toml", "--out", "o"])
"""
    out = _python(code, tmp_path)
    assert out.returncode == 2, out.stderr
    assert 'pip install "ehservo[sweep]"' in out.stderr
    assert "Traceback" not in out.stderr
    assert not (tmp_path / "o").exists()


def test_export_fmu_without_the_extra_exits_2_naming_it(tmp_path):
    code = """
from ehservo.cli import main
main(["export-fmu", "--method", "ard", "--out", "fmus"])
"""
    out = _python(code, tmp_path)
    assert out.returncode == 2, out.stderr
    assert 'pip install "ehservo[fmu]"' in out.stderr
    assert "Traceback" not in out.stderr
    assert not (tmp_path / "fmus").exists()

"""The package's numba cache is dropped when any of its sources changes (numba alone keys a
cached function on its own file only, so the closed loop missed an edited law)."""

import subprocess
import sys
from pathlib import Path

from ehservo._numba_cache import STAMP, ensure_fresh, source_fingerprint

ROOT = Path(__file__).resolve().parents[1]


def _tree(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub" / "__pycache__").mkdir(parents=True)
    (pkg / "__pycache__").mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "law.py").write_text("K = 1\n")
    (pkg / "loop.py").write_text("from .sub.law import K\n")
    caches = [pkg / "__pycache__" / "loop.closed_loop-10.py311.nbi",
              pkg / "__pycache__" / "loop.closed_loop-10.py311.1.nbc"]
    other = pkg / "__pycache__" / "loop.cpython-311.pyc"
    for f in [*caches, other]:
        f.write_bytes(b"x")
    return pkg, caches, other


def test_first_run_drops_caches_of_unknown_provenance_then_keeps_them(tmp_path):
    pkg, caches, other = _tree(tmp_path)
    assert ensure_fresh(pkg) is True  # no fingerprint yet: they may be stale
    assert not any(f.exists() for f in caches) and other.exists()
    assert (pkg / STAMP).read_text().strip() == source_fingerprint(pkg)
    for f in caches:
        f.write_bytes(b"x")  # numba compiles and caches again
    assert ensure_fresh(pkg) is False
    assert all(f.exists() for f in caches)


def test_a_change_in_a_callee_file_drops_every_cached_kernel(tmp_path):
    pkg, caches, _ = _tree(tmp_path)
    ensure_fresh(pkg)
    for f in caches:
        f.write_bytes(b"x")
    (pkg / "sub" / "law.py").write_text("K = 2\n")  # loop.py itself is untouched
    assert ensure_fresh(pkg) is True
    assert not any(f.exists() for f in caches)


def test_fingerprint_ignores_pycache_and_sees_renames(tmp_path):
    pkg, _, _ = _tree(tmp_path)
    fp = source_fingerprint(pkg)
    (pkg / "__pycache__" / "junk.py").write_text("x = 1\n")
    assert source_fingerprint(pkg) == fp
    (pkg / "sub" / "law.py").rename(pkg / "sub" / "law2.py")
    assert source_fingerprint(pkg) != fp


def test_importing_ehservo_records_the_fingerprint_of_its_sources():
    code = ("import ehservo, pathlib; from ehservo._numba_cache import STAMP, "
            "source_fingerprint; r = pathlib.Path(ehservo.__file__).parent; "
            "print((r / STAMP).read_text().strip() == source_fingerprint(r))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env={"PYTHONPATH": str(ROOT / "src"), "PATH": ""})
    assert out.stdout.strip() == "True"

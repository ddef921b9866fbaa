"""The public API: the ``__all__`` of every public package and module lists no compiled
kernels, and no package imports another package's private names."""

import ast
import importlib
import pkgutil
from pathlib import Path

import pytest
from numba.core.registry import CPUDispatcher

SRC = Path(__file__).resolve().parents[1] / "src" / "ehservo"
PACKAGES = ["ehservo", "ehservo.differentiators", "ehservo.plant", "ehservo.control",
            "ehservo.simulation", "ehservo.experiments", "ehservo.io", "ehservo.cli"]
#: every public module (no path component starting with "_"), packages included
PUBLIC_MODULES = ["ehservo"] + sorted(
    m.name for m in pkgutil.walk_packages([str(SRC)], "ehservo.")
    if not any(part.startswith("_") for part in m.name.split(".")))


def test_public_modules_found():
    assert set(PACKAGES) <= set(PUBLIC_MODULES)
    assert "ehservo.plant.design" in PUBLIC_MODULES


@pytest.mark.parametrize("name", PUBLIC_MODULES)
def test_all_lists_no_kernels(name):
    """Kernel variants of an API function (``f3_nb`` of ``f3``), per-sample method kernels
    (``ard_step``) and control-law kernels (``backstepping_u``) are not API; compiled
    functions that are the API themselves (``friction_dry``, ``advance``) may be listed."""
    mod = importlib.import_module(name)
    kernels = [n for n in getattr(mod, "__all__", ()) if isinstance(getattr(mod, n), CPUDispatcher)
               and (n.endswith(("_nb", "_step", "_run", "_u")) or "kernel" in n)]
    assert kernels == []


def test_no_package_imports_another_packages_private_names():
    bad = []
    for path in SRC.rglob("*.py"):
        pkg = path.relative_to(SRC).parts[0]
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, ast.ImportFrom) or node.level < 1:
                continue
            parts = (node.module or "").split(".")
            other = node.level >= 2 or path.parent == SRC  # leaves this package
            if not other or (parts and parts[0] == pkg and node.level == 2):
                continue
            if path == SRC / "__init__.py" and len(parts) == 1 \
                    and (SRC / f"{parts[0]}.py").is_file():
                continue  # the package's own root module (ehservo._numba_cache), by itself
            if any(p.startswith("_") for p in parts if p) or any(
                    a.name.startswith("_") and a.name != "__version__" for a in node.names):
                bad.append(f"{path.relative_to(SRC)}: from {'.' * node.level}{node.module} "
                           f"import {', '.join(a.name for a in node.names)}")
    assert bad == []

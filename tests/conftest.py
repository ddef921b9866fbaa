"""Shared fixtures: a sandbox of the method and controller registries (a test may register
toy entries or replace one; everything is restored afterwards). Under pytest-xdist, numba's
kernels are compiled once before the workers start (tests/warm_kernels.py), and each worker
uses one BLAS thread."""

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ehservo.control import registry as creg
from ehservo.differentiators import registry as dreg


@pytest.fixture
def method_registry():
    """The differentiator registry module, its table restored after the test."""
    saved = dreg.METHODS.snapshot()
    yield dreg
    dreg.METHODS.restore(saved)


@pytest.fixture
def controller_registry():
    """The controller registry module, its table restored after the test."""
    saved = creg.CONTROLLERS.snapshot()
    yield creg
    creg.CONTROLLERS.restore(saved)


@pytest.fixture
def replace_method(method_registry):
    """``replace_method(name, cls)``: register ``cls`` under an existing method's name (same
    flags), for the duration of the test."""

    def _replace(name, cls):
        old = method_registry.unregister_method(name)
        return method_registry.register_method(
            old.name, cls, aliases=old.aliases, max_order=old.max_order, needs_L=old.needs_L,
            loop_kind=old.loop_kind, options=old.options, summary=old.summary,
            c_emitter=old.c_emitter)

    return _replace


@pytest.hookimpl(tryfirst=True)
def pytest_sessionstart(session):
    """In the xdist controller, before its workers start (xdist registers its ``dsession``
    plugin exactly when it will start workers, and starts them in that plugin's ``trylast``
    sessionstart): one BLAS thread for the workers and their subprocesses, and numba's cached
    kernels compiled or loaded in two processes at once, so that the workers and the CLI
    subprocesses load them instead of each compiling the closed loop
    (tests/warm_kernels.py). A run without workers is left as it was. What each change
    saved is in CHANGELOG.md ("Speed, fourth pass")."""
    config = session.config
    if not config.pluginmanager.hasplugin("dsession"):
        return
    # one BLAS thread per worker (and per subprocess a test starts): the workers already fill
    # the cores, and OpenBLAS's extra threads only spin between calls
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    script = Path(__file__).with_name("warm_kernels.py")
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    procs = {part: subprocess.Popen([sys.executable, str(script), part], env=env,
                                    stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                    text=True)
             for part in ("loop", "rest")}
    deadline = time.monotonic() + 600.0
    failed = []
    for part, proc in procs.items():
        try:
            _, err = proc.communicate(timeout=max(deadline - time.monotonic(), 0.1))
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
            failed.append(f"{part}: timed out")
            continue
        if proc.returncode != 0:
            last = err.strip().splitlines()[-1:] or ["(no message)"]
            failed.append(f"{part}: exit {proc.returncode}: {last[0]}")
    if failed:  # the kernels then compile in the tests that need them; the tests decide
        reporter = config.pluginmanager.getplugin("terminalreporter")
        line = "tests/warm_kernels.py failed (" + "; ".join(failed) + ")"
        if reporter is not None:
            reporter.write_line(f"warning: {line}", yellow=True)
        else:
            print(f"warning: {line}", file=sys.stderr)

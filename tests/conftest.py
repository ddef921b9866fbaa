"""Shared fixtures: a sandbox of the method and controller registries (a test may register
toy entries or replace one; everything is restored afterwards). Under pytest-xdist, numba's
kernels are compiled once before the workers start (tests/warm_kernels.py), and each worker
uses one BLAS thread."""

import os
import subprocess
import sys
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
    """In the xdist controller, before its workers start (xdist starts them in its own
    ``trylast`` sessionstart): one BLAS thread for the workers and their subprocesses, and
    numba's cached kernels compiled or loaded in two processes at once, so that the workers
    and the CLI subprocesses load them instead of each compiling the closed loop
    (tests/warm_kernels.py). A plain ``pytest`` run is left as it was. Measured on a fresh
    clone's cold cache, this machine: 5 min 15 s -> 4 min 17 s for the suite (the BLAS
    threads' spinning took 90 s of CPU)."""
    config = session.config
    if hasattr(config, "workerinput") or config.getoption("dist", default="no") == "no":
        return
    # one BLAS thread per worker (and per subprocess a test starts): the workers already fill
    # the cores, and OpenBLAS's extra threads only spin between calls
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    script = Path(__file__).with_name("warm_kernels.py")
    env = dict(os.environ, PYTHONWARNINGS="ignore")
    procs = [subprocess.Popen([sys.executable, str(script), part], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
             for part in ("loop", "rest")]
    for proc in procs:
        try:
            proc.wait(timeout=600)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()

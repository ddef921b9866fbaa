"""Compile (or load) numba's cached kernels before the test workers start: ``python
tests/warm_kernels.py loop|rest``.

On a cold cache (a fresh clone) the closed loop's kernel takes about 15 s to compile. Without
this, both pytest-xdist workers and every CLI subprocess a test starts before the cache is
written compile it at the same time (measured: 76 s more CPU for the suite cold than warm).
``tests/conftest.py`` runs the two parts below in parallel, one per core, when the suite runs
under xdist; on a warm cache each part only loads the kernels (about 1 s). Nothing here is
checked: a kernel that fails to compile fails in its own tests.
"""

from __future__ import annotations

import sys

import numpy as np


def loop():
    """The closed loop (every law and differentiator branch is one kernel), and `auto`'s."""
    from ehservo.simulation import simulate
    from ehservo.trajectories import Sine

    simulate(Sine(0.01, 1.0, duration=1.5), "backstepping", "ard")
    simulate(Sine(0.01, 1.0, duration=1.5), "backstepping", "auto")


def rest():
    """The array kernels of every registered differentiator (orders 1 and 2, as far as the
    method goes) and the identification's."""
    from ehservo.differentiators import differentiate
    from ehservo.differentiators.registry import get_method, method_names
    from ehservo.identify._kernels import spool_run, windows_run
    from ehservo.plant import BenchParams

    x = np.sin(np.arange(200) * 1e-3)
    required = {"kalman": {"q": 1.0, "r": 1e-10}}  # options without a default
    for method in method_names():
        info = get_method(method)
        options = {"L": 1.0} if info.needs_L else required.get(method, {})
        for order in range(1, min(info.max_order or 2, 2) + 1):
            differentiate(x, 1e-3, method=method, order=order, **options)
    p = BenchParams.typical_bench().to_array()
    w = np.zeros(40)
    spool_run(w, 1e-3, 4, p, np.empty((40, 2)))
    x0 = np.zeros((2, 6))
    x0[:, 2:4] = 3e6
    windows_run(np.array([0, 20]), 10, x0, w, 1e-3, 4, p, np.empty((2, 10, 3)))


if __name__ == "__main__":
    {"loop": loop, "rest": rest}[sys.argv[1]]()

"""simulate() calls the compiled loop directly for a short run and through the Ctrl-C
interruptible worker thread for a long one, with the same results either way."""

from __future__ import annotations

import numpy as np

from ehservo.simulation import api, simulate
from ehservo.trajectories import HoldMoveHold


def test_threaded_and_direct_loops_give_the_same_run(monkeypatch):
    tr = HoldMoveHold(0.02, 0.2, hold_before=0.05, hold_after=0.1)
    calls = []
    real = api._interruptible

    def counting(kernel, *args):
        calls.append(kernel)
        return real(kernel, *args)

    monkeypatch.setattr(api, "_interruptible", counting)
    direct = simulate(tr, metrics_from=0.0)
    assert calls == []  # 351 ticks x 4 sub-steps: far below INTERRUPTIBLE_ABOVE
    monkeypatch.setattr(api, "INTERRUPTIBLE_ABOVE", 0)
    threaded = simulate(tr, metrics_from=0.0)
    assert len(calls) == 1
    for name in ("y", "v", "p1", "p2", "u", "y_hat", "v_hat", "a_hat"):
        np.testing.assert_array_equal(getattr(threaded, name), getattr(direct, name))
    assert threaded.metrics == direct.metrics

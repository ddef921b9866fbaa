"""``auto`` in the closed loop (issue 20, acceptance): eq. (16) and desired compensation on the
paper's sine and quintic."""

import numpy as np
import pytest

from ehservo.differentiators import AutoKalman
from ehservo.experiments.paper import paper_trajectories
from ehservo.simulation import simulate

TR = paper_trajectories(False)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["sine", "quintic"])
def test_eq16_with_auto_stays_within_1_mm_over_the_whole_run_for_seeds_0_to_49(name):
    """Before the fix: dozens of runs beyond 1 mm (the worst 0.2 m, an end stop); measured
    after it: at most 0.27 mm (sine) and 0.17 mm (quintic), no estimator fault. About 12 s
    per trajectory on a quiet machine (50 runs)."""
    worst = []
    for seed in range(50):
        m = simulate(TR[name], "backstepping", "auto", seed=seed).metrics
        assert not m["estimator_fault"] and not m["diverged"], (seed, m)
        worst.append(m["max_abs_error_whole_m"])
    assert max(worst) <= 1e-3, (int(np.argmax(worst)), max(worst))


def test_eq16_keeps_only_the_loop_safe_filters():
    r = simulate(TR["sine"], "backstepping", "auto", seed=0, duration=1.5)
    assert "9 of 45 filters" in r.config["auto_bank"]
    assert "members=(0, 1, 2, 3, 19, 20, 21, 22, 23)" in r.config["differentiator"]


def test_desired_compensation_with_auto_is_unchanged():
    """Every filter of the bank keeps that loop stable: the whole bank runs, so the result
    is the one of an AutoKalman object (used as given), 4.5 um mean error on the sine."""
    a = simulate(TR["sine"], "desired_compensation", "auto", seed=0)
    b = simulate(TR["sine"], "desired_compensation", AutoKalman(1e-3), seed=0)
    assert "all 45 filters" in a.config["auto_bank"]
    assert a.metrics == b.metrics
    assert 4.3e-6 < a.metrics["mean_abs_error_m"] < 4.8e-6, a.metrics["mean_abs_error_m"]

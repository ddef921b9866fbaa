"""simulate() inside ``shared_inputs()`` (a sweep's batch): the same results to the last bit
as separate calls, whatever trajectory, plant, law and differentiator options each call has."""

import threading

import numpy as np

from ehservo.plant import BenchParams
from ehservo.simulation import simulate
from ehservo.simulation.api import _SHARED, shared_inputs
from ehservo.trajectories import HoldMoveHold, Sine

QUINTIC = HoldMoveHold(0.02, 0.3, hold_before=0.1, hold_after=0.2)
SINE = Sine(0.005, 2.0, duration=0.6)

CALLS = [  # the same trajectory object again, another trajectory, other options and plants
    dict(trajectory=QUINTIC, seed=1, metrics_from=0.05),
    dict(trajectory=QUINTIC, seed=2, metrics_from=0.05,
         plant_params=BenchParams().replace(beta=1.2 * BenchParams().beta)),
    dict(trajectory=SINE, seed=1, metrics_from=0.1, controller="linear"),
    dict(trajectory=QUINTIC, seed=3, metrics_from=0.05, static_settle=0.05),
    dict(trajectory=QUINTIC, seed=1, metrics_from=0.05, differentiator="levant",
         differentiator_options={"L": 50.0}),
    dict(trajectory=QUINTIC, seed=1, metrics_from=0.05, differentiator="levant",
         differentiator_options={"L": 5.0}),
    dict(trajectory=SINE, seed=4, metrics_from=0.1, duration=0.4),
    dict(trajectory=QUINTIC, seed=1, metrics_from=0.05),
]


def _same(a, b):
    assert a.metrics.keys() == b.metrics.keys()
    for k, v in a.metrics.items():
        w = b.metrics[k]
        assert (v == w) or (v != v and w != w), (k, v, w)  # NaN equals NaN here
    for name in ("t", "y", "v", "u", "p1", "p2", "v_hat", "a_hat", "y_ref", "a_ref"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.config == b.config


def test_shared_inputs_give_the_results_of_separate_calls():
    alone = [simulate(**kw) for kw in CALLS]
    with shared_inputs():
        shared = [simulate(**kw) for kw in CALLS]
        memo = _SHARED.get()
    for a, b in zip(alone, shared, strict=True):
        _same(a, b)
    # the memo was used: one reference per (trajectory, length, settle), one ARD/Levant each
    assert shared[0].t is shared[1].t and shared[0].t is not alone[0].t
    assert sum(k[0] == "ref" for k in memo) == 4
    assert sum(k[0] == "diff" for k in memo) == 3
    assert _SHARED.get() is None  # the block's memo is gone after it


def test_the_memo_belongs_to_the_thread_that_opened_the_block():
    seen = []
    with shared_inputs():
        th = threading.Thread(target=lambda: seen.append(_SHARED.get()))
        th.start()
        th.join()
    assert seen == [None]

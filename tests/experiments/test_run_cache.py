"""ehservo paper's shared work: RunCache (a repeated call returns the first call's result,
equal to a fresh simulate() to the last bit; anything it cannot key is simulated again), the
shared paper trajectories, and the GC threshold raised only during the command."""

import numpy as np

from ehservo import simulate
from ehservo.control import Backstepping
from ehservo.experiments._runs import RunCache
from ehservo.experiments.paper import paper_trajectories
from ehservo.plant import BenchParams
from ehservo.trajectories import Sine


def test_repeated_call_is_answered_once_with_simulates_numbers():
    sim = RunCache()
    tr = Sine(0.01, 0.5, duration=1.3)
    a = sim(tr, "linear", "ard", seed=1, plant_params=BenchParams())
    b = sim(tr, "linear", "ard", seed=1, plant_params=BenchParams())  # equal, not the same
    assert b is a and sim.hits == 1
    fresh = simulate(tr, "linear", "ard", seed=1, plant_params=BenchParams())
    np.testing.assert_array_equal(a.y, fresh.y)
    np.testing.assert_array_equal(a.u, fresh.u)


def test_any_other_setting_is_a_new_run():
    sim = RunCache()
    tr = Sine(0.01, 0.5, duration=1.3)
    a = sim(tr, "linear", "ard", seed=1)
    others = [sim(tr, "linear", "ard", seed=2), sim(tr, "backstepping", "ard", seed=1),
              sim(tr, "linear", "exact", seed=1),
              sim(tr, "linear", "ard", seed=1, plant_params=BenchParams.typical_bench()),
              sim(Sine(0.01, 0.5, duration=1.3), "linear", "ard", seed=1),  # another object
              sim(tr, "linear", "ard", seed=1, duration=1.2)]  # an option it does not key
    assert all(o is not a for o in others) and sim.hits == 0
    law = Backstepping()
    assert sim(tr, law, "ard") is not sim(tr, law, "ard")  # objects are not keyed
    assert sim.hits == 0


def test_paper_trajectories_are_shared_objects_in_new_dicts():
    a, b = paper_trajectories(), paper_trajectories()
    assert a is not b and a["sine"] is b["sine"] and a["quintic"] is b["quintic"]
    assert paper_trajectories(quick=True)["sine"] is not a["sine"]


def test_the_command_raises_the_gc_threshold_only_while_it_runs():
    import gc
    import sys

    import ehservo.experiments.reproduce  # noqa: F401 - the module, not the function

    mod = sys.modules["ehservo.experiments.reproduce"]
    before = gc.get_threshold()
    with mod._fewer_collections(gen0=before[0] + 5000):
        assert gc.get_threshold() == (before[0] + 5000, *before[1:])
    assert gc.get_threshold() == before

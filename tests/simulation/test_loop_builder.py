"""The loop's builder (what simulate() and the sweep's validation both call)."""

import pytest

from ehservo.plant import BenchParams
from ehservo.simulation.controllers import make


def test_a_law_by_name_gets_the_loops_dt():
    assert make("adaptive_robust", BenchParams(), None, {}, dt=2e-3).law.dt == 2e-3
    # an explicit option wins over the loop's period
    assert make("adaptive_robust", BenchParams(), None, {"dt": 5e-4}, dt=2e-3).law.dt == 5e-4
    # a law without a dt option is built as without it
    a = make("backstepping", BenchParams(), None, {"c1": 40.0}, dt=2e-3).law
    assert a == make("backstepping", BenchParams(), None, {"c1": 40.0}).law


def test_unknown_names_and_options_are_refused_as_before():
    with pytest.raises(ValueError, match="backstepping"):
        make("backsteping", BenchParams(), None, {}, dt=1e-3)
    with pytest.raises(ValueError, match="no_such"):
        make("adaptive_robust", BenchParams(), None, {"no_such": 1.0}, dt=1e-3)

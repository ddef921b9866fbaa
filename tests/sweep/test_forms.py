"""The value forms of a sweep spec: each class's candidates (what the spec validates) and
draws (what a run takes), and the spec drawing through them."""

import numpy as np
import pytest
from sweep_specs import short_spec

from ehservo.plant import BenchParams
from ehservo.sweep import SpecError, load_spec
from ehservo.sweep.forms import (
    FORMS,
    Choice,
    Constant,
    Grid,
    Normal,
    Relative,
    Uniform,
    form_of,
    parse_form,
)


def _rng(seed=3):
    return np.random.default_rng(seed)


@pytest.mark.parametrize(("val", "cls"), [
    (2.5, Constant), ("fixed", Constant), ({"uniform": [1.0, 2.0]}, Uniform),
    ({"relative": [-0.1, 0.1]}, Relative), ({"normal": [0.0, 1.0]}, Normal),
    ({"choice": [1, 2]}, Choice), ({"grid": [1, 2]}, Grid)])
def test_parse_and_form_of_give_the_class(val, cls):
    assert type(parse_form("k", val)) is cls
    assert type(form_of(val)) is cls
    assert FORMS == ("uniform", "relative", "normal", "choice", "grid")


@pytest.mark.parametrize(("val", "msg"), [
    ([1, 2], "a list is not a value"), (float("nan"), "finite"),
    ({"uniform": [2.0, 1.0]}, "lo <= hi"), ({"normal": [0.0, -1.0]}, "sd >= 0"),
    ({"relative": [-1.0, 0.1]}, "lo > -1"), ({"choice": []}, "non-empty list"),
    ({"uniform": [1.0]}, "two finite numbers"), ({"beta": [1, 2]}, "unknown form"),
    ({"uniform": [0, 1], "grid": [1]}, "unknown form")])
def test_parse_refuses_bad_values_naming_the_key(val, msg):
    with pytest.raises(SpecError, match=rf"\[plant\] beta: .*{msg}"):
        parse_form("[plant] beta", val)


def test_candidates_are_the_bounds_or_the_listed_values():
    assert Constant(4.0).candidates(None) == [4.0]
    assert Uniform([1.0, 3.0]).candidates(None) == [1.0, 3.0]
    assert Relative([-0.5, 0.25]).candidates(8.0) == [4.0, 10.0]
    assert Normal([2.0, 0.5]).candidates(None) == [2.0]  # validated at the mean
    assert Choice([1, 2.5, 3]).candidates(None) == [1, 2.5, 3]
    assert Grid([7, 8]).candidates(None) == [7, 8]


def test_uniform_and_relative_draws_stay_in_their_bounds_and_cover_them():
    u = Uniform([2.0, 5.0])
    x = np.array([u.draw(_rng(i), None, None) for i in range(2000)])
    assert x.min() >= 2.0 and x.max() <= 5.0 and x.min() < 2.1 and x.max() > 4.9
    r = Relative([-0.2, 0.1])
    y = np.array([r.draw(_rng(i), 10.0, None) for i in range(2000)])
    assert y.min() >= 8.0 and y.max() <= 11.0 and y.min() < 8.1 and y.max() > 10.9


def test_normal_draws_have_its_mean_and_sd():
    n = Normal([3.0, 0.5])
    rng = _rng()
    x = np.array([n.draw(rng, None, None) for _ in range(20000)])
    # 5 standard errors: mean's 0.5 / sqrt(n), sd's ~0.5 / sqrt(2 n)
    assert abs(x.mean() - 3.0) < 5 * 0.5 / np.sqrt(x.size)
    assert abs(x.std(ddof=1) - 0.5) < 5 * 0.5 / np.sqrt(2 * x.size)


def test_choice_draws_every_listed_value_and_keeps_its_type():
    c = Choice([1, 2.5, "a"])
    rng = _rng()
    got = [c.draw(rng, None, None) for _ in range(300)]
    assert set(map(repr, got)) == {"1", "2.5", "'a'"}
    assert all(type(v) in (int, float, str) for v in got)
    assert any(type(v) is int for v in got)  # an integer stays an integer


def test_grid_and_constant_do_not_draw():
    rng = _rng()
    state = rng.bit_generator.state
    assert Grid([1, 2]).draw(rng, None, 2) == 2
    assert Constant(5.0).draw(rng, None, None) == 5.0
    assert rng.bit_generator.state == state  # no number consumed: the next draws unchanged


def test_type_samples_give_the_column_type():
    assert Uniform([1, 2]).type_samples() == [0.5]  # a drawn real number
    assert Choice([1, 2]).type_samples() == [1, 2]
    assert Constant(True).type_samples() == [True]


def test_the_spec_draws_through_the_form_classes_in_one_order():
    """A run's values are the forms' draws from the run's generator: first the noise seed,
    then [plant] keys sorted, then [sensors]."""
    s = load_spec(short_spec(sweep={"controller": "linear"}))
    r = s.run(1)
    rng = np.random.default_rng(np.random.SeedSequence(s.seed, spawn_key=(1,)))
    assert int(rng.integers(0, 2**63 - 1)) == r.seed
    base = BenchParams()
    assert r.settings["plant.F_C"] == Uniform([20.0, 80.0]).draw(rng, base.F_C, None)
    assert r.settings["plant.beta"] == Relative([-0.2, 0.2]).draw(rng, base.beta, None)
    assert r.settings["sensors.y_noise"] == Choice([5e-6, 1e-5]).draw(rng, None, None)
    assert [k for k, _ in s.param_forms("plant")] == ["F_C", "beta"]

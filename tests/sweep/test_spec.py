import numpy as np
import pytest
from sweep_specs import short_spec

from ehservo.sweep import SpecError, load_spec


@pytest.mark.parametrize("tables, key", [
    ({"plant": {"betta": 1.0}}, r"\[plant\] betta: unknown parameter \(did you mean 'beta'"),
    ({"plant": {"beta": {"uniform": [-1.0, 1e9]}}}, r"\[plant\] beta = -1.0: .*beta must be > 0"),
    ({"plant": {"beta": {"uniform": [2e9, 1e9]}}}, r"\[plant\] beta: uniform .* lo <= hi"),
    ({"plant": {"beta": {"unform": [1e9, 2e9]}}}, r"\[plant\] beta: unknown form"),
    ({"plant": {"beta": {"relative": [-1.5, 0.2]}}}, r"\[plant\] beta: relative .* lo > -1"),
    ({"plant": {"beta": [1e9, 2e9]}}, r"\[plant\] beta: a list is not a value"),
    ({"sensors": {"noise": {"choice": ["uniform", "pink"]}}}, r"\[sensors\] noise = 'pink'"),
    ({"sensors": {"y_noise": {"normal": [1e-5, -1.0]}}}, r"\[sensors\] y_noise: normal .*sd"),
    ({"sweep": {"runs": 0}}, r"\[sweep\] runs"),
    ({"sweep": {"rnus": 3}}, r"\[sweep\] rnus: unknown key \(did you mean 'runs'"),
    ({"sweep": {"trajectory": "square"}}, r"\[sweep\] trajectory: 'square'"),
    ({"sweep": {"controller": ["backstepping", "pid"]}}, r"\[sweep\] controller = 'pid'"),
    ({"sweep": {"differentiator": "levant"}}, r"\[sweep\] differentiator = 'levant'.*'L'"),
    ({"sweep": {"duration": 0.15}}, r"\[sweep\] duration"),
    ({"controller": {"c1": {"grid": [50.0, -3.0]}}}, r"\[controller\] c1 = -3.0"),
    ({"trajectory": {"distance": 0.5}}, r"\[trajectory\] distance"),
    ({"bench": {"beta": 1.0}}, r"unknown table \[bench\]"),
])
def test_bad_spec_refused_with_the_key_named(tables, key):
    with pytest.raises(SpecError, match=key):
        load_spec(short_spec(**tables))


def test_gains_valid_for_one_law_only_go_in_its_subtable():
    with pytest.raises(SpecError, match=r"\[controller\] c1"):  # linear has no c1
        load_spec(short_spec(controller={"c1": 60.0}))
    s = load_spec(short_spec(controller={"backstepping": {"c1": {"grid": [40.0, 60.0]}}}))
    # the grid varies only backstepping's combinations: linear's is not repeated per value
    # (it was, once: 4 combinations, linear's 3 draws run twice and counted twice)
    assert len(s.combos) == 2 + 1 and s.pruned
    assert [(c["controller"], c["controller.backstepping.c1"]) for c in s.combos] == [
        ("backstepping", 40.0), ("backstepping", 60.0), ("linear", None)]
    kw = [s.simulate_kwargs(s.run(i)) for i in range(s.n_runs)]
    assert [k["controller_options"] for k in kw if k["controller"] == "linear"] == [None] * 3
    assert sorted({k["controller_options"]["c1"] for k in kw
                   if k["controller"] == "backstepping"}) == [40.0, 60.0]


def test_draws_within_forms_paired_across_combinations_and_reproducible():
    s = load_spec(short_spec(sweep={"runs": 50}, plant={"R": {"normal": [1.7e-7, 1e-9]}}))
    runs = [s.run(i) for i in range(s.n_runs)]
    beta = np.array([r.settings["plant.beta"] for r in runs])
    from ehservo.plant import BenchParams

    b0 = BenchParams().beta
    assert np.all((beta >= 0.8 * b0) & (beta <= 1.2 * b0)) and np.ptp(beta) > 0.3 * b0
    fc = np.array([r.settings["plant.F_C"] for r in runs])
    assert fc.min() >= 20 and fc.max() <= 80
    assert {r.settings["sensors.y_noise"] for r in runs} == {5e-6, 1e-5}
    # the same draw in both controllers, different draws differ
    a, b = runs[:50], runs[50:]
    assert [r.settings["plant.beta"] for r in a] == [r.settings["plant.beta"] for r in b]
    assert [r.seed for r in a] == [r.seed for r in b] and len({r.seed for r in a}) == 50
    assert load_spec(short_spec(sweep={"runs": 50})).run(17) == load_spec(
        short_spec(sweep={"runs": 50})).run(17)
    # the draw's generator is SeedSequence(seed).spawn(runs)[draw]
    ss = np.random.SeedSequence(7).spawn(50)[17]
    assert runs[17].seed == int(np.random.default_rng(ss).integers(0, 2**63 - 1))


def test_model_defaults_to_the_nominal_design_model_not_the_drawn_plant():
    from ehservo.control import design_params

    s = load_spec(short_spec())
    kw = s.simulate_kwargs(s.run(0))
    assert kw["model_params"] == design_params()
    assert kw["plant_params"].beta != design_params().beta


def test_key_order_in_the_file_does_not_change_the_draws():
    a = short_spec()
    b = short_spec()
    b["plant"] = dict(reversed(list(b["plant"].items())))
    assert list(a["plant"]) != list(b["plant"])
    assert load_spec(a).run(3) == load_spec(b).run(3)


def test_relative_needs_a_default_so_not_in_controller_or_differentiator_options():
    # was a TypeError traceback at the CLI (None * (1 + lo)); now the key is named
    with pytest.raises(SpecError, match=r"\[controller\.backstepping\] c1: 'relative'"):
        load_spec(short_spec(sweep={"controller": "backstepping"},
                             controller={"backstepping": {"c1": {"relative": [-0.1, 0.1]}}}))
    with pytest.raises(SpecError, match=r"\[differentiator\] gamma: 'relative'"):
        load_spec(short_spec(differentiator={"gamma": {"relative": [-0.1, 0.1]}}))


def test_defaults_spelled_out_and_batch_do_not_change_the_spec():
    base = load_spec(short_spec())
    assert load_spec(short_spec(sweep={"seed": 7, "batch": 5})).canonical() == base.canonical()
    plain = {"sweep": {"runs": 3}}
    spelled = {"sweep": {"runs": 3, "seed": 0, "trajectory": "quintic",
                         "controller": "backstepping", "differentiator": "ard",
                         "delay": False, "duration": None}}
    assert load_spec(plain).canonical() == load_spec(spelled).canonical()
    assert load_spec(plain).canonical() != load_spec({"sweep": {"runs": 4}}).canonical()

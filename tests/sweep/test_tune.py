import copy
import math
import tomllib

import pytest
from click.testing import CliRunner

from ehservo import simulate
from ehservo.cli import main
from ehservo.sweep import SpecError
from ehservo.sweep.tune import NoImprovement, TuneSpec, evaluate, robust_cost, tune

DOC = {"sweep": {"runs": 6, "seed": 11, "trajectory": "quintic", "controller": "backstepping",
                 "differentiator": "ard", "duration": 1.5},
       "trajectory": {"hold_before": 0.2, "move_time": 0.6, "hold_after": 0.7},
       "plant": {"beta": {"relative": [-0.2, 0.2]}, "R": {"relative": [-0.05, 0.05]},
                 "F_C": {"uniform": [20.0, 80.0]}},
       "tune": {"trials": 12, "runs": 6, "c1": [10, 400], "c2": [100, 3000]}}


@pytest.mark.slow
def test_tuned_gains_beat_the_defaults_on_unseen_draws(tmp_path, client):
    res = tune(DOC, out=tmp_path, scheduler=client)
    assert len(res["trials"]) == 12 and math.isfinite(res["cost"])
    # tuned.toml's [controller] table is what simulate() takes
    ctrl = tomllib.loads((tmp_path / "tuned.toml").read_text())["controller"]
    assert ctrl == pytest.approx(res["gains"])
    ts = TuneSpec({**copy.deepcopy(DOC), "tune": {**DOC["tune"], "runs": 16}})
    tuned, default = evaluate(client, [ts.with_gains(ctrl, seed=999),
                                       ts.with_gains({}, seed=999)])  # draws never seen
    train = TuneSpec(DOC).base
    assert set(tuned["seed"]).isdisjoint({train.run(i).seed for i in range(train.n_runs)})
    assert robust_cost(tuned) < robust_cost(default)
    r = simulate(ts.base.trajectory("quintic", 1.5), controller_options=ctrl, duration=1.5)
    assert not r.metrics["diverged"]
    assert (tmp_path / "tune_cost.png").stat().st_size > 1000
    assert (tmp_path / "trials.csv").exists()


@pytest.mark.parametrize("change, key", [
    ({"tune": {"trials": 0, "c1": [1, 2]}}, r"\[tune\] trials"),
    ({"tune": {"c1": [400, 10]}}, r"\[tune\] c1: bounds"),
    ({"tune": {"trials": 3}}, r"\[tune\]: no gain"),
    ({"tune": {"c1": [-5.0, 10.0]}}, r"\[controller\] c1 = -5.0"),
    ({"tune": {"K_x": [1.0, 2.0]}}, r"\[controller\] K_x"),
    ({"sweep": {"controller": ["backstepping", "linear"]}}, r"one controller at a time"),
])
def test_bad_tune_spec_refused(change, key):
    d = copy.deepcopy(DOC)
    for t, v in change.items():
        if t == "tune":
            d["tune"] = {k: v for k, v in {**{"trials": 3}, **v}.items()}
        else:
            d[t].update(v)
    with pytest.raises(SpecError, match=key):
        TuneSpec(d)


def test_tune_command_bad_spec_exit_2(tmp_path):
    spec = tmp_path / "t.toml"
    spec.write_text('[sweep]\nruns = 2\n[tune]\ntrials = 2\nc1 = [10]\n')
    r = CliRunner().invoke(main, ["tune", str(spec), "--out", str(tmp_path / "o")])
    assert r.exit_code == 2 and "[tune] c1: bounds" in r.output and "Traceback" not in r.output


def test_tune_refuses_an_out_that_is_not_a_folder_before_any_trial(tmp_path):
    import os

    from ehservo.io.atomic import OutputPathError

    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    with pytest.raises(OutputPathError, match="not a folder"):
        tune(DOC, out=fifo, scheduler="tcp://127.0.0.1:1")  # no cluster is reached
    spec = tmp_path / "t.toml"
    spec.write_text('[sweep]\nruns = 2\n[tune]\ntrials = 2\nc1 = [10, 400]\n')
    dangling = tmp_path / "dangling"
    dangling.symlink_to(tmp_path / "missing" / "dir")
    r = CliRunner().invoke(main, ["tune", str(spec), "--out", str(dangling)])
    assert r.exit_code == 2 and "--out: " in r.output and "dangling symlink" in r.output
    assert "Traceback" not in r.output and dangling.is_symlink() and fifo.exists()


#: a short tuning in threads of this process: 2 trials of 2 runs of 1.5 s
QUICK = {"sweep": {"runs": 2, "seed": 5, "controller": "backstepping", "duration": 1.5},
         "trajectory": {"hold_before": 0.2, "move_time": 0.6, "hold_after": 0.7},
         "controller": {"backstepping": {"c2": 500.0}},
         "tune": {"trials": 2, "runs": 2, "parallel": 2, "c1": [20.0, 120.0]}}


def _units_written(out):
    import pandas as pd

    tab = pd.read_csv(out / "trials_units.csv", keep_default_na=False)
    return dict(zip(tab["column"], tab["unit"], strict=True))


def test_tune_outputs_carry_the_units_the_law_declares(tmp_path):
    """Whatever the law's dataclass declares (field metadata, ehservo.fields): each gain's
    unit is the field's, written only when declared."""
    import pandas as pd

    from ehservo.control import get_controller
    from ehservo.fields import field_unit

    try:
        res = tune(QUICK, out=tmp_path)
    except NoImprovement as exc:  # tuned.toml is not written, the rest is
        res = exc.result
    cls = get_controller("backstepping").cls
    want = {"trial": "", "c1": field_unit(cls, "c1") or "", "cost_m": "m",
            "bad_fraction": "-", "defaults": ""}
    assert _units_written(tmp_path) == want
    assert list(pd.read_csv(tmp_path / "trials.csv").columns) == list(want)
    assert res["trials"].attrs["units"] == {k: u for k, u in want.items() if u}
    if (tmp_path / "tuned.toml").exists():
        for line in (tmp_path / "tuned.toml").read_text().splitlines():
            for k in ("c1", "c2"):
                if line.startswith(f"{k} = "):
                    u = field_unit(cls, k)
                    assert line.endswith(f"  # [{u}]") if u else "#" not in line, line


def test_tuned_toml_names_a_declared_unit_beside_its_value(tmp_path):
    """The comment and the unit table carry each gain's unit as Backstepping declares it
    (ehservo.fields.field_unit): c1 searched, c2 fixed."""
    from ehservo.control.backstepping import Backstepping
    from ehservo.fields import field_unit

    u1, u2 = field_unit(Backstepping, "c1"), field_unit(Backstepping, "c2")
    assert u1 == u2 == "1/s"
    d = copy.deepcopy(QUICK)
    d["tune"]["c1"] = [40.0, 60.0]  # near the default 50 1/s: a trial beats it or ties
    try:
        res = tune(d, out=tmp_path)
    except NoImprovement as exc:
        res = exc.result
    assert _units_written(tmp_path)["c1"] == u1
    assert res["trials"].attrs["units"] == {"c1": u1, "cost_m": "m", "bad_fraction": "-"}
    from ehservo.sweep.tune import write_outputs

    res = {**res, "improved": True}  # tuned.toml's text, whatever the trials gave
    write_outputs(TuneSpec(d), res, tmp_path / "w")
    text = (tmp_path / "w" / "tuned.toml").read_text()
    c1 = next(line for line in text.splitlines() if line.startswith("c1 = "))
    c2 = next(line for line in text.splitlines() if line.startswith("c2 = "))
    assert c1 == f"c1 = {res['gains']['c1']!r}  # [{u1}]" and c2 == f"c2 = 500.0  # [{u2}]"
    assert tomllib.loads(text)["controller"] == {"c1": res["gains"]["c1"], "c2": 500.0}


@pytest.mark.parametrize("written", ["backstepping", "Backstepping", " BACKSTEPPING "])
def test_a_searched_gain_fixed_in_the_law_table_is_refused_however_the_table_is_spelt(written):
    d = copy.deepcopy(QUICK)
    d["sweep"]["controller"] = "Backstepping"
    d["controller"] = {written: {"c1": 40.0}}
    with pytest.raises(SpecError, match=r"\[tune\] c1: also set in \[controller.backstepping\]"):
        TuneSpec(d)
    d["controller"] = {written: {"c2": 400.0}}  # another option there is kept
    assert TuneSpec(d).fixed_options() == {"c2": 400.0}


def test_default_gains_are_those_of_the_law_simulate_builds():
    """The first trial's gains: the law the loop builder (simulate's) makes from the spec's
    fixed options, at the sweep's control period."""
    from ehservo.simulation.controllers import make

    d = copy.deepcopy(DOC)
    d["controller"] = {"c3": 150.0}
    ts = TuneSpec(d)
    law = make("backstepping", ts.base.nominal_plant(), None, {"c3": 150.0}, dt=1e-3).law
    assert ts.default_gains() == {"c1": law.c1, "c2": law.c2}
    d = copy.deepcopy(DOC)
    d["sweep"]["controller"] = "adaptive_robust"
    d["tune"] = {"trials": 4, "runs": 2, "gamma_R": [100.0, 1e4]}
    law = make("adaptive_robust", TuneSpec(d).base.nominal_plant(), None, {}, dt=1e-3).law
    assert TuneSpec(d).default_gains() == {"gamma_R": law.gamma_R}

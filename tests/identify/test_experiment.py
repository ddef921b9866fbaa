"""ehservo.identify.experiment and ``ehservo excite`` (issue 19)."""

import numpy as np
import pytest
from click.testing import CliRunner

from ehservo.cli import main
from ehservo.identify import experiment
from ehservo.plant import BenchParams, SensorParams, natural_frequency


def test_plan_segments_and_limits():
    p = BenchParams()
    plan = experiment(p)
    names = [s.name for s in plan.segments]
    assert names == ["settle", "ramps", "holds", "chirp", "end"]
    for a, b in zip(plan.segments[:-1], plan.segments[1:], strict=True):
        assert a.t1 == pytest.approx(b.t0)
    assert plan.segments[-1].t1 == pytest.approx(plan.t_end, abs=2e-3)
    assert all(s.purpose for s in plan.segments)
    tt = np.arange(0.0, plan.t_end, 2e-4)
    y, v, a, j = plan.evaluate(tt)
    assert np.abs(y).max() <= 0.5 * p.l - 0.02 + 1e-9
    assert np.abs(v).max() <= 0.9 * min(p.velocity_capacity())
    assert np.all(np.isfinite(j))
    # the chirp reaches f_fraction of the hydraulic frequency: its last zero crossings
    ch = plan.segments[3]
    m = (plan.t > ch.t1 - 0.3) & (plan.t < ch.t1 - 0.05)
    zc = np.flatnonzero(np.diff(np.sign(plan.y[m])) != 0)
    f_est = 0.5 / np.median(np.diff(zc) * 1e-3)
    assert f_est == pytest.approx(0.3 * natural_frequency(p, 0.0), rel=0.15)


@pytest.mark.parametrize("kw, match", [({"f_fraction": 0.9}, "f_fraction"),
                                       ({"n_holds": 1}, "n_holds"),
                                       ({"slow_speed": 1.0}, "slow_speed"),
                                       ({"params": 3}, "params")])
def test_bad_options(kw, match):
    with pytest.raises(ValueError, match=match):
        experiment(**kw)


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["desired_compensation", "linear"])
@pytest.mark.parametrize("ar", [1.0, 0.6])
def test_closed_loop_follows_the_plan_safely(controller, ar):
    """Any law follows it inside the stroke and the valve capacity (the input saturates
    nowhere) on the typical bench with 3x sensor noise."""
    from ehservo.simulation import simulate

    bench = BenchParams.typical_bench(area_ratio=ar)
    plan = experiment(bench)
    r = simulate(plan, controller, "ard", plant_params=bench, seed=1,
                 sensor_params=SensorParams(y_noise=30e-6, p_acc=0.003))
    assert not r.metrics["diverged"]
    assert np.abs(r.y).max() < 0.5 * bench.l - 0.01
    assert np.abs(r.u).max() < 0.9


def test_excite_cli(tmp_path):
    out = tmp_path / "plan.csv"
    r = CliRunner().invoke(main, ["excite", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "chirp" in r.output and "null bias" in r.output
    data = np.genfromtxt(out, delimiter=",", names=True)
    assert data.dtype.names == ("t", "y")
    plan = experiment()
    np.testing.assert_allclose(data["y"], plan.y, atol=1e-12)
    bad = tmp_path / "bad.toml"
    bad.write_text("[plant]\nbeta_x = 1.0\n")
    for args, msg in ((["--f-fraction", "0.9"], "--f-fraction"), (["--params", str(bad)],
                                                                     "beta_x")):
        o = tmp_path / "none.csv"
        r = CliRunner().invoke(main, ["excite", "--out", str(o), *args])
        assert r.exit_code == 2 and msg in r.output, r.output
        assert not o.exists()

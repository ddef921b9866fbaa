"""``ehservo identify`` (issue 19): bad input exits 2 naming the column or key, nothing is
written; a log of the plan on a simulated bench gives a bench.toml that ``ehservo run
--params`` accepts."""

import numpy as np
import pytest
from click.testing import CliRunner

from ehservo.cli import main
from ehservo.io import write_columns

KNOWN = "[plant]\nS = 0.0012566370614359177\nl = 0.33\nM = 5.9\nhysteresis = 0.005\n"


def _log(tmp_path, n=3000, **change):
    t = np.arange(n) * 1e-3
    cols = {"t": t, "u": 0.01 * np.sin(7 * t), "y": 0.01 * np.sin(3 * t),
            "p1": 36e5 + 1e5 * np.sin(5 * t), "p2": 35e5 - 1e5 * np.sin(5 * t)}
    for k, v in change.items():
        if v is None:
            cols.pop(k)
        else:
            cols[k] = v(cols[k])
    path = tmp_path / "log.csv"
    write_columns(path, cols, force=True)
    return path


def _nan(a):
    a = a.copy()
    a[100] = np.nan
    return a


def _back(a):
    a = a.copy()
    a[50] = a[48]
    return a


@pytest.mark.parametrize("change, known, msg", [
    ({"p2": None}, KNOWN, "no column 'p2'"),
    ({"u": lambda a: np.zeros_like(a)}, KNOWN, "'u' (--u) is constant"),
    ({"y": _nan}, KNOWN, "'y'"),
    ({"t": _back}, KNOWN, "'t'"),
    ({}, KNOWN + "beta_x = 1.0\n", "beta_x"),
    ({}, "[plant]\nS = -1.0\n", "BenchParams.S"),
])
def test_bad_input_exits_2_and_writes_nothing(tmp_path, change, known, msg):
    log = _log(tmp_path, **change)
    kp = tmp_path / "known.toml"
    kp.write_text(known)
    out = tmp_path / "out"
    r = CliRunner().invoke(main, ["identify", str(log), "--known", str(kp), "--out", str(out)])
    assert r.exit_code == 2, r.output
    assert msg in r.output, r.output
    assert "Traceback" not in r.output
    assert not out.exists()


def test_column_flags_and_fit_names(tmp_path):
    log = _log(tmp_path)
    kp = tmp_path / "known.toml"
    kp.write_text(KNOWN)
    out = tmp_path / "out"
    r = CliRunner().invoke(main, ["identify", str(log), "--known", str(kp), "--out", str(out),
                                  "--p1", "pa"])
    assert r.exit_code == 2 and "no column 'pa'" in r.output, r.output
    r = CliRunner().invoke(main, ["identify", str(log), "--known", str(kp), "--out", str(out),
                                  "--fit", "R,gamma"])
    assert r.exit_code == 2 and "gamma" in r.output, r.output
    assert not out.exists()


@pytest.mark.slow
def test_identify_a_simulated_bench_end_to_end(tmp_path):
    """The plan (shortened: no slow ramps) run by desired compensation on a bench 20 % off
    the typical one; identify writes a bench.toml that run --params accepts."""
    from ehservo.identify import experiment
    from ehservo.plant import BenchParams
    from ehservo.simulation import simulate

    base = BenchParams.typical_bench()
    true = base.replace(beta=1.2 * base.beta, R=0.9 * base.R, null_bias=1.2 * base.null_bias)
    plan = experiment(base, n_holds=2, chirp_time=6.0, n_speeds=2, slow_speed=0.02)
    res = simulate(plan, "desired_compensation", "ard", plant_params=true, seed=0)
    log = tmp_path / "log.csv"
    write_columns(log, {"t": res.t, "u": res.u, "y": res.y_meas, "p1": res.p1_meas,
                        "p2": res.p2_meas})
    kp = tmp_path / "known.toml"
    kp.write_text(KNOWN)
    out = tmp_path / "id"
    r = CliRunner().invoke(main, ["identify", str(log), "--known", str(kp), "--out", str(out)])
    assert r.exit_code == 0, r.output
    for f in ("bench.toml", "report.md", "fit.png"):
        assert (out / f).exists()
    import tomllib

    fitted = tomllib.loads((out / "bench.toml").read_text())["plant"]
    assert fitted["R"] == pytest.approx(true.R, rel=0.02)
    r = CliRunner().invoke(main, ["run", "--params", str(out / "bench.toml"), "--duration",
                                  "1.5", "--out", str(tmp_path / "run")])
    assert r.exit_code == 0, r.output


def test_a_fitted_bench_that_does_not_stay_finite_exits_2_without_a_warning(tmp_path):
    """M = 1e-300 kg passes BenchParams' checks but no re-simulation stays finite: exit 2
    naming the log, no RuntimeWarning on the way (an empty mean was warned about before the
    refusal), nothing written."""
    import warnings

    log = _log(tmp_path)
    kp = tmp_path / "known.toml"
    kp.write_text(KNOWN.replace("M = 5.9", "M = 1e-300"))
    out = tmp_path / "out"
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        r = CliRunner().invoke(main, ["identify", str(log), "--known", str(kp), "--out",
                                      str(out)])
    assert r.exit_code == 2, r.output
    assert "did not stay finite" in r.output and str(log) in r.output, r.output
    assert "Traceback" not in r.output and not out.exists()

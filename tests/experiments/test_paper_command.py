"""`ehservo paper --quick` and `ehservo run`, from the command line."""

import json
import math
import subprocess
import sys

from click.testing import CliRunner

from ehservo.cli import main
from ehservo.experiments.report import COMPARISONS
from ehservo.simulation import METRIC_NAMES

IDS = ("sine-linear-ard", "sine-linear-central", "sine-backstepping-ard",
       "sine-backstepping-central", "quintic-linear-ard", "quintic-backstepping-ard",
       "sine-desired-compensation-ard", "quintic-desired-compensation-ard")


def test_paper_quick_writes_everything(tmp_path):
    out = tmp_path / "res"
    r = subprocess.run([sys.executable, "-m", "ehservo.cli", "paper", "--quick", "--out",
                        str(out)], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    doc = json.loads((out / "metrics.json").read_text())
    assert set(doc) == {"experiments", "paper", "config", "studies"}
    assert doc["config"]["trajectories"]["sine"]["amplitude_m"] == 0.05
    assert set(doc["experiments"]) == set(IDS)
    for exp_id, m in doc["experiments"].items():
        assert tuple(m) == METRIC_NAMES, exp_id
        for k, v in m.items():
            assert v is None or isinstance(v, bool) or math.isfinite(v), (exp_id, k, v)
    for exp_id in ("quintic-linear-ard", "quintic-backstepping-ard"):
        assert doc["experiments"][exp_id]["static_error_m"] is not None
    for exp_id, metric, value, _ in COMPARISONS:
        assert doc["paper"][exp_id][metric] == value
    report = (out / "report.md").read_text()
    for s in ("0.850 mm", "0.390 mm", "80 um", "40 um", "0.940 mm", "0.380 mm"):
        assert s in report, s
    figs = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert len(figs) >= 16
    assert any(f.startswith("fig02_") for f in figs) and any(f.startswith("fig17_")
                                                            for f in figs)
    assert "sensitivity_bode.png" in figs
    assert "quintic_desired_compensation_ard_error.png" in figs
    sens = doc["studies"]["sensitivity"]["laws"]
    assert set(sens) == {"linear", "backstepping", "desired_compensation"}
    assert "285 Hz content of the acceleration, which the law uses" not in report
    assert "object at 0x" not in report  # trajectories and controllers print readably
    assert "Sine(amplitude=0.05" in report and "DesiredCompensation(c1=50.0" in report
    # the imperfections are modelled now: the report says so instead of listing them as left out
    assert "null offset" not in report and "BenchParams.ideal()" in report
    assert "## Every law, every estimate" in report and "## Fit one, predict two" in report
    assert "sine-adaptive-robust-ard" in doc["studies"]["laws"]["typical"]
    imp = doc["studies"]["imperfections"]
    assert "typical_predicted_desired_compensation_m" in imp
    assert "desired compensation" in imp["text"] and imp["text"] in report


def test_mismatch_limit_cycle_is_named():
    from ehservo.experiments.discussion import _mismatch_chatter

    m = {"sine-backstepping-ard": {"u_total_variation_per_s": 0.7},
         "sine-desired-compensation-ard": {"u_total_variation_per_s": 0.9}}
    mm = {"backstepping, R -20 %": {"u_total_variation_per_s": 44.0},
          "desired_compensation, R -20 %": {"u_total_variation_per_s": 1.1}}
    txt = _mismatch_chatter(mm, m)
    assert "backstepping, R -20 % (44 1/s" in txt and "desired_compensation" not in txt
    assert _mismatch_chatter({"backstepping, R -20 %": {"u_total_variation_per_s": 6.0}},
                             m) == ""


def test_run_writes_outputs_and_reads_toml(tmp_path):
    toml = tmp_path / "p.toml"
    toml.write_text("[plant]\nbeta = 1.2e9\n\n[model]\nbeta = 1.0e9\n")
    out = tmp_path / "run"
    r = CliRunner().invoke(main, ["run", "--trajectory", "quintic", "--controller", "linear",
                                  "--params", str(toml), "--out", str(out), "--noise", "5"])
    assert r.exit_code == 0, r.output
    m = json.loads((out / "metrics.json").read_text())
    assert tuple(m["metrics"]) == METRIC_NAMES
    assert (out / "timeseries.csv").read_text().splitlines()[0].startswith("t [s],y_ref [m]")
    assert (out / "run.png").stat().st_size > 10_000


def test_run_bad_input_exit_2_without_traceback(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[plant]\nbeta = -1\n")
    typo = tmp_path / "typo.toml"
    typo.write_text("[plant]\nbetta = 1e9\n")
    table = tmp_path / "table.toml"
    table.write_text("[plnat]\nbeta = 1e9\n")
    broken = tmp_path / "broken.toml"
    broken.write_text("[plant\n")
    cases = [
        (["run", "--params", str(bad)], "beta must be > 0"),
        (["run", "--params", str(typo)], "did you mean 'beta'"),
        (["run", "--params", str(table)], "unknown table"),
        (["run", "--params", str(broken)], "not valid TOML"),
        (["run", "--params", str(tmp_path / "none.toml")], "file not found"),
        (["run", "--duration", "-1"], "--duration"),
        (["run", "--differentiator", "levant"], "needs --L"),
        (["run", "--amplitude", "0"], "--amplitude"),
        (["run", "--amplitude", "400"], "does not fit the stroke"),
        (["run", "--frequency", "1e6"], "Nyquist"),
        (["run", "--duration", "0.5"], "--duration must exceed 1 s"),
        (["run", "--seed", "-1"], "-1"),
    ]
    for args, msg in cases:
        r = CliRunner().invoke(main, args + ["--out", str(tmp_path / "o")])
        assert r.exit_code == 2, (args, r.output)
        assert msg in r.output, (args, r.output)
        assert "Traceback" not in r.output


def test_unwritable_output_folder_is_a_clear_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    for cmd in (["paper", "--quick", "--out", str(blocker / "sub")],
                ["run", "--out", str(blocker / "sub")]):
        r = CliRunner().invoke(main, cmd)
        assert r.exit_code == 2, r.output
        assert "cannot write there" in r.output and "Traceback" not in r.output


def test_help_names_units():
    for cmd in (["--help"], ["paper", "--help"], ["run", "--help"]):
        r = CliRunner().invoke(main, cmd)
        assert r.exit_code == 0
    r = CliRunner().invoke(main, ["run", "--help"])
    for unit in ("[mm]", "[Hz]", "[s]", "[um]", "[m/s^3]"):
        assert unit in r.output, unit


def test_failure_beside_the_figure_thread_leaves_nothing(tmp_path, monkeypatch):
    """The figures run in a thread beside the side studies; a failure in the studies stops
    that thread (within one figure) before the temporary folder is removed."""
    import threading

    from ehservo.experiments import reproduce

    mod = sys.modules["ehservo.experiments.reproduce"]

    def boom(*a, **k):
        raise RuntimeError("study failed")

    monkeypatch.setattr(mod, "law_study", boom)
    out = tmp_path / "res"
    try:
        reproduce(out, quick=True, band=False)
    except RuntimeError as exc:
        assert "study failed" in str(exc)
    else:
        raise AssertionError("no error")
    assert not any(t.name.startswith("ehservo-figures") and t.is_alive()
                   for t in threading.enumerate())
    assert list(tmp_path.iterdir()) == []

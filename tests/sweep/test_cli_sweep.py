import tomllib

import pandas as pd
import pytest
from click.testing import CliRunner

from ehservo.cli import main

SPEC = """
[sweep]
runs = 2
seed = 3
trajectory = "quintic"
controller = "backstepping"
differentiator = "ard"
duration = 1.5
[trajectory]
hold_before = 0.2
move_time = 0.6
hold_after = 0.7
[plant]
beta = { relative = [-0.2, 0.2] }
[controller]
c1 = { grid = [40.0, 60.0] }
"""


def test_sweep_command_writes_dataset_summary_and_figures(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC)
    out = tmp_path / "out"
    r = CliRunner().invoke(main, ["sweep", str(spec), "--out", str(out), "--workers", "2"])
    assert r.exit_code == 0, r.output
    assert "runs/s" in r.output and "median [5th, 95th percentile]" in r.output
    df = pd.read_parquet(out / "runs")
    assert sorted(df["run"]) == [0, 1, 2, 3] and sorted(set(df["controller.c1"])) == [40, 60]
    summ = pd.read_csv(out / "summary.csv")
    assert set(summ["controller.c1"]) == {40.0, 60.0}
    assert {"median", "p5", "p95"} <= set(summ.columns)
    assert (out / "figures" / "hist_max_abs_error_m.png").stat().st_size > 1000
    assert (out / "figures" / "max_abs_error_vs_plant.beta.png").exists()
    # same spec again: nothing to compute, same rows
    r2 = CliRunner().invoke(main, ["sweep", str(spec), "--out", str(out), "--workers", "1"])
    assert r2.exit_code == 0, r2.output
    pd.testing.assert_frame_equal(pd.read_parquet(out / "runs").sort_values("run")
                                  .reset_index(drop=True),
                                  df.sort_values("run").reset_index(drop=True))
    # a different spec on the same folder
    spec.write_text(SPEC.replace("runs = 2", "runs = 3"))
    r3 = CliRunner().invoke(main, ["sweep", str(spec), "--out", str(out)])
    assert r3.exit_code == 2 and "different spec" in r3.output and "--force" in r3.output


def test_bad_spec_exit_2_names_the_key_and_runs_nothing(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC.replace("beta = { relative", "beta = { relativ"))
    out = tmp_path / "out"
    r = CliRunner().invoke(main, ["sweep", str(spec), "--out", str(out)])
    assert r.exit_code == 2
    assert "[plant] beta: unknown form" in r.output and "Traceback" not in r.output
    assert not out.exists()
    r = CliRunner().invoke(main, ["sweep", str(tmp_path / "none.toml"), "--out", str(out)])
    assert r.exit_code == 2 and "file not found" in r.output
    spec.write_text("[sweep\n")
    r = CliRunner().invoke(main, ["sweep", str(spec), "--out", str(out)])
    assert r.exit_code == 2 and "not valid TOML" in r.output
    tomllib.loads(SPEC)  # the good one parses


def test_unreachable_scheduler_exit_2(tmp_path, monkeypatch):
    from ehservo.sweep import cluster

    # a refused connection is retried until the timeout: 1 s here instead of 10 s
    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT_S", 1.0)
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC)
    r = CliRunner().invoke(main, ["sweep", str(spec), "--out", str(tmp_path / "o"),
                                  "--scheduler", "tcp://127.0.0.1:9"])
    assert r.exit_code == 2 and "cannot connect" in r.output and "Traceback" not in r.output


def test_ctrl_c_leaves_complete_files_and_says_how_to_resume(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    spec = tmp_path / "s.toml"
    # 800 runs of 1.5 s: the sweep cannot end between the first part file and the signal
    spec.write_text(SPEC.replace("runs = 2", "runs = 400\nbatch = 2"))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "ehservo.cli", "sweep", str(spec), "--out", str(out),
           "--workers", "2"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and not list(out.glob("runs/part-*.parquet")):
        time.sleep(0.01)
    proc.send_signal(signal.SIGINT)
    stdout, _ = proc.communicate(timeout=120)
    assert proc.returncode == 130, stdout
    assert "interrupted" in stdout and "Resume with the same command" in stdout
    names = [p.name for p in (out / "runs").iterdir()]
    assert all(n.startswith("part-") and n.endswith(".parquet") for n in names), names
    saved = pd.read_parquet(out / "runs")
    assert 2 <= len(saved) < 800
    r = CliRunner().invoke(main, ["sweep", str(spec), "--out", str(out), "--workers", "2"])
    assert r.exit_code == 0, r.output
    df = pd.read_parquet(out / "runs")
    assert sorted(df["run"]) == list(range(800))


@pytest.mark.parametrize("kind", ["fifo", "file", "dangling"])
def test_out_that_is_not_a_folder_exit_2_names_the_flag_and_is_untouched(tmp_path, kind):
    import os

    spec = tmp_path / "s.toml"
    spec.write_text(SPEC)
    out = tmp_path / "out"
    if kind == "fifo":
        os.mkfifo(out)
    elif kind == "file":
        out.write_text("keep me")
    else:
        out.symlink_to(tmp_path / "missing" / "dir")
    r = CliRunner().invoke(main, ["sweep", str(spec), "--out", str(out)])
    assert r.exit_code == 2 and "Traceback" not in r.output, r.output
    assert "--out: " in r.output
    assert ("dangling symlink" if kind == "dangling" else "not a folder") in r.output
    if kind == "file":
        assert out.read_text() == "keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "s.toml"]


@pytest.mark.parametrize("command", ["sweep", "tune"])
@pytest.mark.parametrize("value", ["inf", "nan"])
def test_a_timeout_that_is_not_finite_exit_2_names_the_flag(tmp_path, command, value):
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC + ("[tune]\ntrials = 2\nruns = 2\nc1 = [20.0, 120.0]\n"
                            if command == "tune" else ""))
    out = tmp_path / "o"
    r = CliRunner().invoke(main, [command, str(spec), "--out", str(out),
                                  "--no-worker-timeout", value])
    assert r.exit_code == 2, r.output
    assert "--no-worker-timeout must be a finite number" in r.output
    assert not out.exists()

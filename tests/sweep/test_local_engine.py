"""The local engine (ehservo.sweep._local, issue 21): forked worker processes or threads,
the same rows to the last bit as Dask's worker processes, and no interpreter start-up, so
scripts without a main guard and stdin work."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from sweep_specs import short_spec

from ehservo.sweep import load_results, run_sweep
from ehservo.sweep._local import (
    POOL_ENV,
    ForkClient,
    ThreadClient,
    fork_available,
    local_client,
    run_rows,
)
from ehservo.sweep.engine import connect

SRC = str(Path(__file__).resolve().parents[2] / "src")


def _bits(df):
    """The frame with every float column as its bit pattern (NaN == NaN, -0.0 != 0.0)."""
    out = df.copy()
    for c in out.columns:
        if out[c].dtype == np.float64:
            out[c] = out[c].to_numpy().view(np.int64)
    return out


def test_fork_threads_and_dask_processes_give_the_same_rows_to_the_last_bit(client,
                                                                           monkeypatch):
    spec = short_spec()
    forked = run_sweep(spec, workers=2)  # the default engine (forked workers on Linux)
    one_worker = run_sweep(spec, workers=1, batch=1)  # one worker: a thread
    monkeypatch.setenv(POOL_ENV, "threads")
    threads = run_sweep(spec, workers=2)
    monkeypatch.delenv(POOL_ENV)
    dask = run_sweep(spec, scheduler=client, batch=2)
    assert len(threads) == 6 and set(threads["status"]) == {"ok"}
    pd.testing.assert_frame_equal(_bits(threads), _bits(dask))
    pd.testing.assert_frame_equal(_bits(threads), _bits(forked))
    pd.testing.assert_frame_equal(_bits(threads), _bits(one_worker))
    rows = pd.DataFrame(run_rows(spec, workers=2))
    pd.testing.assert_frame_equal(_bits(rows[threads.columns]), _bits(threads))


@pytest.mark.parametrize("choice", ["", "fork", "threads"])
def test_default_engine_is_a_local_pool(monkeypatch, choice):
    if choice == "fork" and not fork_available():
        pytest.skip("no fork on this platform")
    monkeypatch.setenv(POOL_ENV, choice)
    client, cluster = connect(None, 2)
    try:
        kind = ThreadClient if choice == "threads" or not fork_available() else ForkClient
        assert type(client) is kind and cluster is client
        assert len(client.scheduler_info()["workers"]) == 2
        fut = client.submit(os.getpid)
        assert (fut.result() != os.getpid()) == (kind is ForkClient)  # a worker process
        assert client.submit(pow, 2, 10).result() == 1024
    finally:
        client.close()
        client.close()  # idempotent (the engine closes the client and the "cluster")


def test_local_pool_choice_is_checked(monkeypatch):
    assert type(local_client(1)) is ThreadClient  # one worker: nothing to fork
    monkeypatch.setenv(POOL_ENV, "spawn")
    with pytest.raises(ValueError, match=POOL_ENV):
        local_client(2)


def test_a_dead_worker_fails_its_batch_without_a_hang():
    """A forked worker that dies: its batch fails with BrokenProcessPool (the engine makes
    its runs error rows, not saved), no hang."""
    if not fork_available():
        pytest.skip("no fork on this platform")
    client = ForkClient(2)
    try:
        fut = client.submit(os._exit, 3)  # the worker dies without an answer
        with pytest.raises(Exception, match="terminated abruptly"):
            fut.result(timeout=60)
    finally:
        client.close()


def _run_unguarded(tmp_path, args, **kw):
    env = {**os.environ, "PYTHONPATH": SRC}
    return subprocess.run([sys.executable, *args], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=600, **kw)


SCRIPT = f"""
import sys
sys.path.insert(0, {str(Path(__file__).parent)!r})
from sweep_specs import short_spec
from ehservo.sweep import load_results, run_sweep
df = run_sweep(short_spec(sweep={{"runs": 1}}), workers=2)
print("rows", len(df), sorted(set(df["status"])))
"""


def test_run_sweep_from_a_script_without_main_guard_and_from_stdin(tmp_path):
    (tmp_path / "unguarded.py").write_text(SCRIPT)
    for args, stdin in ((["unguarded.py"], None), (["-"], SCRIPT)):
        out = _run_unguarded(tmp_path, args, input=stdin)
        assert out.returncode == 0, out.stderr
        assert out.stdout.strip().splitlines()[-1] == "rows 2 ['ok']", out.stdout


#: the test process: a forked worker process inherits this value
_TEST_PID = os.getpid()


def _dies_in_a_worker_process(doc, indices):
    """run_batch, except that a worker process dies on its first batch (as killed or out
    of memory); this process runs its batches."""
    from ehservo.sweep.worker import run_batch

    if os.getpid() != _TEST_PID:
        os._exit(1)
    return run_batch(doc, indices)


def test_a_dead_forked_worker_makes_its_runs_error_rows_and_saves_the_others(tmp_path,
                                                                              monkeypatch):
    if not fork_available():
        pytest.skip("no fork on this platform")
    import ehservo.sweep.cluster as cluster

    # the task run_sweep submits (the forked workers inherit the patch)
    monkeypatch.setattr(cluster, "run_batch", _dies_in_a_worker_process)
    df = run_sweep(short_spec(), out=tmp_path / "sw", workers=2, batch=1)
    assert len(df) == 6
    lost = set(df.loc[df["status"] == "error", "run"])
    # the first batch goes to the worker process, which dies with it and the batch waiting
    # in its pipe; this process runs the others
    assert 0 in lost and len(lost) <= 2, df[["run", "status", "error"]]
    assert all("BrokenProcessPool" in e and "terminated abruptly" in e
               for e in df.loc[df["status"] == "error", "error"])
    assert set(df.loc[df["status"] == "ok", "run"]) == set(range(6)) - lost
    saved = load_results(tmp_path / "sw")  # only the finished runs are saved
    assert set(saved["run"]) == set(range(6)) - lost
    monkeypatch.undo()
    resumed = run_sweep(short_spec(), out=tmp_path / "sw", workers=2)  # a resume runs the rest
    assert len(resumed) == 6 and set(resumed["status"]) == {"ok"}


def test_tune_on_the_local_pool_reports_a_dead_worker_process(tmp_path, monkeypatch):
    if not fork_available():
        pytest.skip("no fork on this platform")
    import importlib

    from click.testing import CliRunner

    from ehservo.cli import main

    tune_mod = importlib.import_module("ehservo.sweep.tune")  # the package's name is the function

    spec = tmp_path / "t.toml"
    spec.write_text('[sweep]\nruns = 2\nseed = 5\ncontroller = "backstepping"\n'
                    'duration = 1.5\n[trajectory]\nhold_before = 0.2\nmove_time = 0.6\n'
                    'hold_after = 0.7\n[tune]\ntrials = 4\nruns = 2\nparallel = 1\n'
                    'c1 = [20.0, 120.0]\n')
    monkeypatch.setattr(tune_mod, "run_batch", _dies_in_a_worker_process)
    out = tmp_path / "o"
    r = CliRunner().invoke(main, ["tune", str(spec), "--out", str(out), "--workers", "2"])
    assert r.exit_code == 2, r.output
    assert "the local pool:" in r.output and "worker process died" in r.output, r.output
    assert "terminated abruptly" in r.output and "--scheduler None" not in r.output
    assert "Traceback" not in r.output

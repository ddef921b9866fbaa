"""The local thread engine (ehservo.sweep._local, issue 21): the same rows to the last bit as
Dask's worker processes, and no process start-up, so scripts without a main guard and stdin
work."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from sweep_specs import short_spec

from ehservo.sweep import run_sweep
from ehservo.sweep._local import ThreadClient, run_rows
from ehservo.sweep.engine import connect

SRC = str(Path(__file__).resolve().parents[2] / "src")


def _bits(df):
    """The frame with every float column as its bit pattern (NaN == NaN, -0.0 != 0.0)."""
    out = df.copy()
    for c in out.columns:
        if out[c].dtype == np.float64:
            out[c] = out[c].to_numpy().view(np.int64)
    return out


def test_threads_and_dask_processes_give_the_same_rows_to_the_last_bit(client):
    spec = short_spec()
    threads = run_sweep(spec, workers=2)
    one_thread = run_sweep(spec, workers=1, batch=1)
    dask = run_sweep(spec, scheduler=client, batch=2)
    assert len(threads) == 6 and set(threads["status"]) == {"ok"}
    pd.testing.assert_frame_equal(_bits(threads), _bits(dask))
    pd.testing.assert_frame_equal(_bits(threads), _bits(one_thread))
    rows = pd.DataFrame(run_rows(spec, workers=2))
    pd.testing.assert_frame_equal(_bits(rows[threads.columns]), _bits(threads))


def test_default_engine_is_threads_and_processes_is_a_local_cluster():
    client, cluster = connect(None, 2)
    try:
        assert isinstance(client, ThreadClient) and cluster is client
        assert len(client.scheduler_info()["workers"]) == 2
        assert client.submit(pow, 2, 10).result() == 1024
    finally:
        client.close()
        client.close()  # idempotent (the engine closes the client and the "cluster")


def _run_unguarded(tmp_path, args, **kw):
    env = {**os.environ, "PYTHONPATH": SRC}
    return subprocess.run([sys.executable, *args], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=600, **kw)


SCRIPT = f"""
import sys
sys.path.insert(0, {str(Path(__file__).parent)!r})
from sweep_specs import short_spec
from ehservo.sweep import run_sweep
df = run_sweep(short_spec(sweep={{"runs": 1}}), workers=2)
print("rows", len(df), sorted(set(df["status"])))
"""


def test_run_sweep_from_a_script_without_main_guard_and_from_stdin(tmp_path):
    (tmp_path / "unguarded.py").write_text(SCRIPT)
    for args, stdin in ((["unguarded.py"], None), (["-"], SCRIPT)):
        out = _run_unguarded(tmp_path, args, input=stdin)
        assert out.returncode == 0, out.stderr
        assert out.stdout.strip().splitlines()[-1] == "rows 2 ['ok']", out.stdout

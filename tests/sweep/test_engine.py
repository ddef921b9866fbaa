import json

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from sweep_specs import short_spec

from ehservo import __version__
from ehservo.sweep import SpecError, SweepExistsError, load_results, load_spec, run_sweep
from ehservo.sweep.engine import MAX_BATCH, MIN_BATCH, _batches, connect


def test_same_frame_with_1_and_2_workers():
    spec = short_spec()
    one = run_sweep(spec, workers=1, batch=2)
    two = run_sweep(spec, workers=2, batch=1)
    assert len(one) == 6 and set(one["status"]) == {"ok"}
    pd.testing.assert_frame_equal(one, two)
    assert {"run", "seed", "plant.beta", "sensors.y_noise", "max_abs_error_m",
            "static_error_m", "u_total_variation_per_s", "status", "error"} <= set(one.columns)
    # the serial simulate() of a row gives the row's metrics
    from ehservo import simulate

    s = load_spec(spec)
    m = simulate(**s.simulate_kwargs(s.run(4))).metrics
    assert one.loc[4, "max_abs_error_m"] == m["max_abs_error_m"]


def test_frame_with_and_without_out_and_from_disk_are_the_same(tmp_path):
    """A law option drawn for one law only (NaN in the other law's rows, and a batch of
    those rows alone): the frame run_sweep returns has the same values and dtypes with and
    without ``out`` and as load_results reads it back (it was an object column with
    ``out``); the part files hold each batch's rows."""
    spec = short_spec(controller={"backstepping": {"c1": {"uniform": [40.0, 120.0]}}})
    with_out = run_sweep(spec, out=tmp_path / "sw", workers=2, batch=3)
    without = run_sweep(spec, workers=2, batch=3)
    back = load_results(tmp_path / "sw")
    assert with_out["controller.c1"].dtype == np.float64
    assert with_out["controller.c1"].isna().tolist() == [False] * 3 + [True] * 3
    pd.testing.assert_frame_equal(with_out, without, check_exact=True)
    pd.testing.assert_frame_equal(with_out, back, check_exact=True)
    parts = sorted(p.name for p in (tmp_path / "sw" / "runs").iterdir())
    assert parts == ["part-0000000-0000002.parquet", "part-0000003-0000005.parquet"]
    linear = pq.read_table(tmp_path / "sw" / "runs" / parts[1])
    assert linear.column("controller.c1").null_count == 3  # NaN stored as null, as before


def test_results_on_disk_resume_and_spec_guard(tmp_path, client):
    out = tmp_path / "sw"
    spec = short_spec()
    df = run_sweep(spec, out=out, scheduler=client, batch=2)
    files = sorted((out / "runs").glob("part-*.parquet"))
    assert len(files) == 3
    meta = pq.read_schema(files[0]).metadata
    stored = json.loads(meta[b"ehservo.spec"])
    assert stored == json.loads(load_spec(spec).canonical())
    assert stored["plant"] == spec["plant"] and stored["sweep"]["runs"] == 3
    assert meta[b"ehservo.version"].decode() == __version__
    pd.testing.assert_frame_equal(load_results(out), df)
    # resume computes only what is missing
    files[1].unlink()
    seen = []
    again = run_sweep(spec, out=out, scheduler=client, batch=2,
                      progress=lambda done, total: seen.append(done))
    assert seen[0] == 4 and seen[-1] == 6  # 4 runs were on disk
    pd.testing.assert_frame_equal(again, df)
    # a different spec on the same folder: refused, unless forced
    other = short_spec(sweep={"runs": 2})
    with pytest.raises(SweepExistsError, match="different spec"):
        run_sweep(other, out=out, scheduler=client)
    forced = run_sweep(other, out=out, scheduler=client, force=True)
    assert len(forced) == 4 and len(load_results(out)) == 4


def test_interrupt_leaves_only_complete_files(tmp_path, client):
    out = tmp_path / "sw"
    spec = short_spec(sweep={"runs": 6})

    def stop(done, total):
        if done >= 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, out=out, scheduler=client, batch=1, progress=stop)
    names = [p.name for p in (out / "runs").iterdir()]
    assert names and all(n.startswith("part-") and n.endswith(".parquet") for n in names)
    partial = load_results(out)
    assert 2 <= len(partial) < 12
    full = run_sweep(spec, out=out, scheduler=client, batch=3)
    assert len(full) == 12 and full["run"].tolist() == list(range(12))


def test_failing_and_diverging_runs_are_rows(client):
    spec = short_spec(sweep={"runs": 8, "controller": "backstepping"},
                      plant={"beta": {"normal": [1.4e9, 1.4e10]}},
                      model={"R": {"grid": [1.7e-7, 0.12 * 1.7e-7]}})
    df = run_sweep(spec, scheduler=client, batch=2)
    assert len(df) == 16
    err = df[df["status"] == "error"]
    assert len(err) and err["error"].str.contains("beta must be > 0").all()
    assert err["max_abs_error_m"].isna().all()
    assert (df["status"] == "diverged").sum() >= 1
    assert (df.loc[df["status"] == "diverged", "model.R"] < 1e-7).all()
    assert (df.loc[df["status"] == "diverged", "diverged"]).all()
    ok = df[df["status"] == "ok"]
    assert np.isfinite(ok["max_abs_error_m"]).all() and (ok["error"] == "").all()


def test_existing_scheduler_by_address(client):
    spec = short_spec(sweep={"runs": 2})
    by_address = run_sweep(spec, scheduler=client.scheduler.address, batch=1)
    pd.testing.assert_frame_equal(by_address, run_sweep(spec, scheduler=client, batch=4))
    assert client.status == "running"  # the caller's cluster is left running


def test_automatic_batches_give_the_same_frame(client):
    # a law's own options are columns of its rows only: batches straddle the two laws
    spec = short_spec(controller={"backstepping": {"c1": {"grid": [40.0, 60.0]}}})
    pd.testing.assert_frame_equal(run_sweep(spec, scheduler=client),
                                  run_sweep(spec, scheduler=client, batch=1))


@pytest.mark.parametrize("n, workers", [(1, 1), (7, 2), (1000, 2), (1000, 8), (5003, 3)])
def test_guided_batches_cover_the_runs_large_first(n, workers):
    idx = list(range(n))
    parts = _batches(idx, None, workers)
    assert [i for p in parts for i in p] == idx  # every run once, in order
    sizes = [len(p) for p in parts]
    assert all(MIN_BATCH <= k <= MAX_BATCH for k in sizes[:-1]) and 1 <= sizes[-1] <= MAX_BATCH
    assert sizes == sorted(sizes, reverse=True)[:len(sizes) - 1] + sizes[-1:]  # large first
    if n >= 1000:  # small tasks at the end: the workers finish together
        assert sizes[0] == min(MAX_BATCH, -(-n // (4 * workers)))
        assert max(sizes[-workers:]) <= MIN_BATCH
    assert _batches(idx, 3, workers) == [idx[i:i + 3] for i in range(0, n, 3)]


def _worker_settings(dask_worker):
    import os

    return (os.environ.get("MALLOC_TRIM_THRESHOLD_"),
            any("profile" in k for k in dask_worker.periodic_callbacks),
            os.environ.get("OMP_NUM_THREADS"))


def test_local_pools_end_on_single_runs():
    from ehservo.sweep.cluster import LOCAL_MIN_BATCH

    sizes = [len(c) for c in _batches(list(range(100)), None, 2, min_batch=LOCAL_MIN_BATCH)]
    assert sum(sizes) == 100 and sizes == sorted(sizes, reverse=True)
    assert LOCAL_MIN_BATCH == 1 and sizes[-2:] == [1, 1] and max(sizes) <= MAX_BATCH


@pytest.mark.parametrize("parent, worker", [("65536", None), ("1000000", "1000000")])
def test_local_cluster_workers_without_trim_and_profiler(monkeypatch, parent, worker):
    # Dask's own trim value (which an earlier nanny leaves in this process's environment)
    # is left out; another value is the user's and is kept
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", parent)
    client, cluster = connect("processes", workers=1)
    try:
        (got,) = client.run(_worker_settings).values()
    finally:
        client.close()
        cluster.close()
    assert got == (worker, False, "1")  # Dask's other settings (here its threads) are kept
    import os

    assert os.environ["MALLOC_TRIM_THRESHOLD_"] == parent  # this process's is put back


def test_resume_reads_the_stored_spec_with_todays_defaults_and_guards_the_numbering(
        tmp_path, client):
    out = tmp_path / "sw"
    spec = short_spec(controller={"backstepping": {"c1": {"grid": [40.0, 60.0]}}})
    df = run_sweep(spec, out=out, scheduler=client)
    assert len(df) == 3 * 3 and (df["controller"] == "linear").sum() == 3  # not repeated
    spec_file = out / "spec.json"
    saved = json.loads(spec_file.read_text())
    assert saved["layout"] == 3
    # a spec.json written before some defaults were spelled out still matches: resumed
    for k in ("trajectory", "differentiator", "delay"):  # the defaults this spec uses
        saved["spec"]["sweep"].pop(k, None)
    spec_file.write_text(json.dumps(saved))
    seen = []
    run_sweep(spec, out=out, scheduler=client, progress=lambda d, t: seen.append(d))
    assert seen == [9]  # everything was on disk
    # ... but results numbered by the older layout (no "layout": the other controllers'
    # runs repeated per grid value) are not mixed with today's numbering
    saved.pop("layout")
    spec_file.write_text(json.dumps(saved))
    with pytest.raises(SweepExistsError, match="older ehservo"):
        run_sweep(spec, out=out, scheduler=client)
    assert len(run_sweep(spec, out=out, scheduler=client, force=True)) == 9
    spec_file.write_text("{not json")
    with pytest.raises(SweepExistsError, match="unreadable"):
        run_sweep(spec, out=out, scheduler=client)


@pytest.mark.parametrize("bad", [0, -1, 2.5, True, "3"])
def test_bad_batch_is_refused_before_any_cluster(bad):
    with pytest.raises(SpecError, match="batch: runs per task"):
        run_sweep(short_spec(), batch=bad)

"""Hostile sweep, tune and spec inputs (issue 24's sweep cases, issue 23 item 5): each case
as written in the issue, with exit 2 / 1 / 130 or a correct result, no traceback, nothing
lost or mixed. Dask clusters are real (two small worker processes, shared by the module)."""

import copy
import json
import os
import resource
import signal
import subprocess
import sys
import time
import tomllib
import tracemalloc
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from ehservo.cli import main
from ehservo.io import SignalFileError, read_toml
from ehservo.io.config import MAX_TOML_BYTES
from ehservo.sweep import SpecError, SweepExistsError, load_results, load_spec, run_sweep
from ehservo.sweep.engine import NoWorkerError, SweepPartError
from ehservo.sweep.spec import MAX_COMBINATIONS, MAX_RUNS
from ehservo.sweep.tune import NoImprovement, TuneClusterLost, TuneInterrupted, TuneSpec, tune

SRC = str(Path(__file__).resolve().parents[1] / "src")

#: 1.5 s quintic (move from 0.2 s to 0.8 s), cheap
SHORT = {"sweep": {"runs": 2, "seed": 5, "controller": "backstepping", "duration": 1.5},
         "trajectory": {"hold_before": 0.2, "move_time": 0.6, "hold_after": 0.7},
         "plant": {"beta": {"relative": [-0.2, 0.2]}}}

SHORT_TOML = """
[sweep]
runs = 2
seed = 5
controller = "backstepping"
duration = 1.5
[trajectory]
hold_before = 0.2
move_time = 0.6
hold_after = 0.7
[plant]
beta = { relative = [-0.2, 0.2] }
"""


def spec_with(**tables):
    d = copy.deepcopy(SHORT)
    for k, v in tables.items():
        d.setdefault(k, {}).update(v)
    return d


@pytest.fixture(scope="module")
def client():
    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=40)
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


@pytest.fixture
def nothing_listens(monkeypatch):
    """An address no scheduler listens on, for in-process calls; connect() gives up on it
    after 1 s instead of its 10 s (Dask retries a refused connection until the timeout)."""
    from ehservo.sweep import cluster

    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT_S", 1.0)
    return "tcp://127.0.0.1:9"


def cli(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def run_cli(args, timeout=240, **kw):
    env = {**os.environ, "PYTHONPATH": SRC}
    return subprocess.run([sys.executable, "-m", "ehservo.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, env=env, **kw)


# ---- 1, 2, 15: one writer per folder, parts checked against the spec, safe deletion -------

def test_1_second_sweep_into_a_folder_being_written_is_refused_and_parts_are_checked(
        tmp_path, client):
    out = tmp_path / "X"
    a, b = spec_with(sweep={"runs": 4}), spec_with(sweep={"runs": 3})
    refused = []

    def second_writer(done, total):
        if done and not refused:  # A is writing into X: B, even with force, must wait
            with pytest.raises(SweepExistsError, match="another ehservo sweep"):
                run_sweep(b, out=out, scheduler=client, force=True)
            refused.append(True)

    df_a = run_sweep(a, out=out, scheduler=client, batch=2, progress=second_writer)
    assert refused and len(df_a) == 4
    assert json.loads((out / "spec.json").read_text())["spec"]["sweep"]["runs"] == 4
    # a part of another spec in X/runs is never mixed in: refused, or deleted with force
    other = tmp_path / "Y"
    run_sweep(b, out=other, scheduler=client, batch=3)
    stray = next((other / "runs").glob("part-*.parquet"))
    os.rename(stray, out / "runs" / "part-0000100-0000102.parquet")
    with pytest.raises(SweepPartError, match="another spec"):
        load_results(out)
    with pytest.raises(SweepPartError, match="part-0000100-0000102.parquet"):
        run_sweep(a, out=out, scheduler=client)
    again = run_sweep(a, out=out, scheduler=client, force=True)
    pd.testing.assert_frame_equal(again, df_a)
    assert len(load_results(out)) == 4


def test_2_runs_symlink_to_another_folder_is_removed_not_followed(tmp_path, client):
    a, b = spec_with(sweep={"runs": 3}), spec_with(sweep={"runs": 2, "seed": 9})
    run_sweep(a, out=tmp_path / "A", scheduler=client)
    out = tmp_path / "X"
    run_sweep(b, out=out, scheduler=client)
    elsewhere = tmp_path / "A" / "runs"
    before = sorted(p.name for p in elsewhere.iterdir())
    import shutil

    shutil.rmtree(out / "runs")
    (out / "runs").symlink_to(elsewhere)
    with pytest.raises(SweepExistsError, match="symlink"):
        run_sweep(b, out=out, scheduler=client)
    df = run_sweep(b, out=out, scheduler=client, force=True)
    assert len(df) == 2 and set(df["seed"]) == {load_spec(b).run(i).seed for i in range(2)}
    assert not (out / "runs").is_symlink() and len(load_results(out)) == 2
    assert sorted(p.name for p in elsewhere.iterdir()) == before  # A untouched


@pytest.mark.parametrize("content", [b"", b"garbage, not parquet"])
def test_15_empty_or_garbage_part_file_exit_2_naming_it(tmp_path, content):
    out = tmp_path / "X"
    (out / "runs").mkdir(parents=True)
    spec = tmp_path / "s.toml"
    spec.write_text(SHORT_TOML)
    spec_doc = json.loads(load_spec(spec).canonical())
    (out / "spec.json").write_text(json.dumps({"spec": spec_doc, "layout": 3}))
    bad = out / "runs" / "part-0000000-0000001.parquet"
    bad.write_bytes(content)
    with pytest.raises(SweepPartError, match="unreadable part file"):
        load_results(out)
    r = cli("sweep", spec, "--out", out, "--workers", "1")
    assert r.exit_code == 2, r.output
    assert "part-0000000-0000001.parquet" in r.output and "unreadable" in r.output
    assert bad.read_bytes() == content  # nothing deleted without --force


# ---- 4: one schema in every part ---------------------------------------------------------

def test_4_every_part_has_the_same_columns_and_types(tmp_path, client):
    out = tmp_path / "X"
    spec = spec_with(sweep={"controller": ["backstepping", "linear"], "batch": 4},
                     controller={"backstepping": {"c1": {"grid": [40.0, 60.0]}}},
                     sensors={"y_noise": {"choice": [0, 1e-5]}})
    df = run_sweep(spec, out=out, scheduler=client)
    assert len(df) == 6
    parts = sorted((out / "runs").glob("part-*.parquet"))
    assert len(parts) == 2  # runs 0-3 (backstepping), 4-5 (linear only)
    schemas = [pq.read_schema(p).remove_metadata() for p in parts]
    assert schemas[0].equals(schemas[1])
    assert str(schemas[0].field("sensors.y_noise").type) == "double"
    whole = pd.read_parquet(out / "runs")
    assert "controller.c1" in whole.columns and len(whole) == 6
    c1 = whole.sort_values("run")["controller.c1"].tolist()
    assert c1[:4] == [40.0, 40.0, 60.0, 60.0] and pd.isna(c1[4]) and pd.isna(c1[5])


# ---- 6, 20: validation before any deletion or connection ---------------------------------

def test_6_bad_scheduler_with_force_deletes_nothing_and_writes_nothing(tmp_path, client,
                                                                      nothing_listens):
    out = tmp_path / "X"
    run_sweep(spec_with(), out=out, scheduler=client)
    parts = sorted(p.name for p in (out / "runs").iterdir())
    spec_json = (out / "spec.json").read_text()
    spec = tmp_path / "s.toml"
    spec.write_text(SHORT_TOML.replace("runs = 2", "runs = 3"))
    r = cli("sweep", spec, "--out", out, "--force", "--scheduler", "foo")
    assert r.exit_code == 2 and "scheduler 'foo'" in r.output and "Traceback" not in r.output
    assert sorted(p.name for p in (out / "runs").iterdir()) == parts
    assert (out / "spec.json").read_text() == spec_json
    fresh = tmp_path / "new"
    r = cli("sweep", spec, "--out", fresh, "--scheduler", nothing_listens)
    assert r.exit_code == 2 and not fresh.exists()  # no spec.json, no folder


@pytest.mark.parametrize("bad", [5, 2.5, object()])
def test_20_run_sweep_scheduler_of_the_wrong_type_is_a_type_error(tmp_path, bad):
    with pytest.raises(TypeError, match="scheduler must be"):
        run_sweep(spec_with(), out=tmp_path / "X", scheduler=bad)
    assert not (tmp_path / "X").exists()


# ---- 9, 10, 11: bounded parsing ----------------------------------------------------------

def least_seconds(fn, *, clock, under, tries=3):
    """Seconds of ``fn()`` on ``clock`` (time.perf_counter, or time.thread_time: this thread's
    CPU, not that of the process's other threads such as OpenBLAS's spinning ones), the
    least of up to ``tries`` calls: a call is repeated only while it took ``under`` s or more.
    On these shared 2-core machines a process on the same core still inflates CPU time (one
    CI run: 1.04 s of process CPU for a parse that takes 0.19 s alone); the least of a few
    calls is the call's own cost, and a parse that is really slow is slow every time."""
    took = float("inf")
    for _ in range(tries):
        t = clock()
        fn()
        took = min(took, clock() - t)
        if took < under:
            break
    return took


def test_9_a_million_combinations_refused_fast_with_the_count_and_the_cap():
    grids = {k: {"grid": [1e9 + i for i in range(100)]} for k in ("beta", "F_C", "R")}
    grids["F_C"] = {"grid": [10.0 + i for i in range(100)]}
    grids["R"] = {"grid": [1e-3 * (1 + i / 1000) for i in range(100)]}
    doc = spec_with(plant=grids)

    def refuse():
        with pytest.raises(SpecError, match=rf"1000000 combinations.*cap of {MAX_COMBINATIONS}"):
            load_spec(doc)

    assert least_seconds(refuse, clock=time.perf_counter, under=1.0) < 1.0
    huge = spec_with(plant={k: {"grid": list(range(1, 1001))} for k in ("beta", "F_C", "R")})
    with pytest.raises(SpecError, match="1000000000 combinations"):
        load_spec(huge)


_COUNT_INIT = """
import ehservo.sweep.spec as m
if not hasattr(m, "_t24_orig"):
    m._t24_orig = m.SweepSpec.__init__
    m._t24_count = [0]
    def init(self, *a, **k):
        m._t24_count[0] += 1
        m._t24_orig(self, *a, **k)
    m.SweepSpec.__init__ = init
m._t24_count[0] = 0
"""
_READ_COUNT = "__import__('ehservo.sweep.spec', fromlist=['m'])._t24_count[0]"
_RESTORE = """
import ehservo.sweep.spec as m
if hasattr(m, "_t24_orig"):
    m.SweepSpec.__init__ = m._t24_orig
    del m._t24_orig
"""


def test_9_the_spec_is_parsed_once_on_the_client_not_in_the_tasks(client):
    from functools import partial

    s = load_spec(spec_with(sweep={"runs": 4}))
    client.run(partial(exec, _COUNT_INIT, {}))
    try:
        df = run_sweep(s, scheduler=client, batch=1)  # 4 tasks
        parsed = client.run(partial(eval, _READ_COUNT))
    finally:
        client.run(partial(exec, _RESTORE, {}))
    assert len(df) == 4 and set(df["status"]) == {"ok"}
    assert sum(parsed.values()) == 0, parsed  # no worker built a SweepSpec


@pytest.mark.parametrize("runs", [10**9, MAX_RUNS + 1])
def test_10_a_billion_runs_refused_with_the_cap(runs, tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(SHORT_TOML.replace("runs = 2", f"runs = {runs}"))
    r = cli("sweep", spec, "--out", tmp_path / "o")
    assert r.exit_code == 2 and f"cap of {MAX_RUNS}" in r.output and "Traceback" not in r.output
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("text", [
    "a = " + "[" * 100_000 + "]" * 100_000,
    "a = " + "{b = " * 60_000 + "1" + "}" * 60_000,
    "a" + ".a" * 50_000 + " = 1",
    "[" + "t." * 40_000 + "t]\nx = 1",
])
def test_11_deep_nesting_and_long_dotted_keys_refused_fast(tmp_path, text):
    f = tmp_path / "s.toml"
    f.write_text(text)

    def refuse():
        with pytest.raises(SignalFileError, match=str(f)):
            read_toml(f)

    took = least_seconds(refuse, clock=time.thread_time, under=1.0)
    tracemalloc.start()
    try:
        refuse()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert took < 1.0 and peak < 200e6
    r = cli("sweep", f, "--out", tmp_path / "o")
    assert r.exit_code == 2 and "Traceback" not in r.output


@pytest.mark.parametrize("shape", ["keys", "floats", "string", "tables", "nested", "dotted"])
def test_11_a_1mb_toml_of_any_shape_parsed_or_refused_in_1s_and_200mb(tmp_path, shape):
    n = 1_000_000
    text = {"keys": "".join(f"k{i} = {i}.5\n" for i in range(n // 12)),
            "floats": "a = [" + ",".join(["1.5"] * (n // 4)) + "]",
            "string": 'a = "' + "x" * (n - 6) + '"',
            "tables": "".join(f"[t{i}]\nx = 1\n" for i in range(n // 14)),
            "nested": "".join(f"k{i} = " + "[" * 15 + "]" * 15 + "\n" for i in range(n // 40)),
            "dotted": "".join(f"k{i}" + ".a" * 7 + " = 1\n" for i in range(n // 40))}[shape]
    f = tmp_path / "big.toml"
    # the 1 MB file, and one at the size limit (this thread's CPU, least of up to 3)
    for size in (n, MAX_TOML_BYTES):
        chunk = text[:size]
        if "\n" in chunk:
            chunk = chunk.rsplit("\n", 1)[0] + "\n"
        f.write_text(chunk)

        def parse():
            try:
                read_toml(f)
            except SignalFileError:
                pass

        took = least_seconds(parse, clock=time.thread_time, under=1.0)
        tracemalloc.start()
        try:
            parse()
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
        assert took < 1.0 and peak < 200e6, (shape, size, took, peak)


def test_11_fifo_as_spec_json_does_not_hang(tmp_path):
    out = tmp_path / "X"
    (out / "runs").mkdir(parents=True)
    os.mkfifo(out / "spec.json")
    spec = tmp_path / "s.toml"
    spec.write_text(SHORT_TOML)
    r = run_cli(["sweep", spec, "--out", out, "--workers", "1"], timeout=120)
    assert r.returncode == 2, r.stdout + r.stderr
    assert "spec.json" in r.stderr and "unreadable" in r.stderr and "Traceback" not in r.stderr


def test_11_fifo_as_spec_json_is_replaced_with_force(tmp_path, client):
    out = tmp_path / "X"
    out.mkdir()
    os.mkfifo(out / "spec.json")
    df = run_sweep(spec_with(), out=out, scheduler=client, force=True)
    assert len(df) == 2 and (out / "spec.json").is_file()
    assert json.loads((out / "spec.json").read_text())["spec"]["sweep"]["runs"] == 2


def test_20_utf8_bom_in_a_spec_is_read(tmp_path):
    f = tmp_path / "s.toml"
    f.write_bytes(b"\xef\xbb\xbf" + SHORT_TOML.encode())
    assert load_spec(f).runs == 2


# ---- 17: specs whose every run would be an error row are refused -------------------------

@pytest.mark.parametrize("tables, key", [
    ({"trajectory": {"hold_before": 0.0, "move_time": 0.1, "hold_after": 0.0},
      "sweep": {"duration": None, "metrics_from": 1.0}}, r"\[sweep\] duration: runs of 0.1 s"),
    ({"sweep": {"trajectory": "sine", "duration": 0.5}}, r"\[sweep\] duration: runs of 0.5 s"),
    ({"sensors": {"adc_bits": {"uniform": [10, 14]}}}, r"\[sensors\] adc_bits: an integer"),
    ({"plant": {"n_valves": {"uniform": [1, 3]}}}, r"\[plant\] n_valves: an integer"),
    ({"sweep": {"duration": 1e300}}, r"\[sweep\] duration: seconds, > 0 and at most 3600"),
    ({"sweep": {"trajectory": "sine", "duration": 2.0}, "trajectory": {"frequency": 1e300}},
     r"\[trajectory\] frequency: below the Nyquist"),
])
def test_17_specs_that_would_only_give_error_rows_are_refused(tables, key):
    d = copy.deepcopy(SHORT)
    for t, v in tables.items():
        d.setdefault(t, {}).update(v)
    if d["sweep"].get("duration", 0) is None:
        del d["sweep"]["duration"]
    if d["sweep"].get("trajectory") == "sine":
        d["trajectory"] = {k: v for k, v in d["trajectory"].items() if k == "frequency"}
    with pytest.raises(SpecError, match=key):
        load_spec(d)


def test_17_a_move_without_holds_runs_with_the_default_window():
    from ehservo.sweep.engine import run_one

    d = copy.deepcopy(SHORT)
    d["trajectory"] = {"hold_before": 0.0, "move_time": 0.1, "hold_after": 0.0}
    del d["sweep"]["duration"]
    s = load_spec(d)
    assert s.metrics_from == 0.0 and run_one(s, 0)["status"] == "ok"


# ---- 20: duplicates merged -----------------------------------------------------------------

def test_20_repeated_values_and_spellings_are_one_combination():
    s = load_spec(spec_with(sweep={"duration": [1.5, 1.5, 1.50],
                                   "controller": ["Backstepping", "backstepping"]}))
    assert len(s.combos) == 1 and s.combos[0]["controller"] == "backstepping"
    s = load_spec(spec_with(controller={"c1": {"grid": [40, 40.0, 60]}}))
    assert [c["controller.c1"] for c in s.combos] == [40, 60]


# ---- issue 23 item 5: the metrics window covers the motion -----------------------------------

def test_23_5_default_window_covers_a_quintic_move_and_a_late_window_warns(tmp_path,
                                                                         nothing_listens):
    from ehservo import simulate
    from ehservo.sweep.engine import run_one

    s = load_spec(spec_with(sweep={"controller": "linear"}))
    assert s.metrics_from == 0.2 and not s.window_warning  # the move starts at 0.2 s
    row = run_one(s, 0)
    kw = s.simulate_kwargs(s.run(0))
    whole = simulate(**kw).metrics["max_abs_error_m"]
    kw["metrics_from"] = 1.0
    hold_only = simulate(**kw).metrics["max_abs_error_m"]
    assert row["max_abs_error_m"] == whole and whole > 10 * hold_only, (whole, hold_only)
    late = load_spec(spec_with(sweep={"metrics_from": 1.0}))
    assert "miss part of the motion" in late.window_warning
    paper = load_spec({"sweep": {"runs": 1}})  # the paper's move starts at 1 s: unchanged
    assert paper.metrics_from == 1.0 and not paper.window_warning
    with pytest.raises(SpecError, match="metrics_from"):
        load_spec(spec_with(sweep={"metrics_from": -1.0}))
    ex = load_spec(Path(__file__).resolve().parents[1] / "examples" / "sweep_quintic.toml")
    assert not ex.window_warning and ex.metrics_from <= 0.2
    f = tmp_path / "late.toml"
    f.write_text(SHORT_TOML.replace("duration = 1.5", "duration = 1.5\nmetrics_from = 1.0"))
    r = cli("sweep", f, "--out", tmp_path / "o", "--scheduler", nothing_listens)
    assert "miss part of the motion" in r.output


# ---- 3, 7, 20 and issue 23 item 5: tuning --------------------------------------------------

TUNE = {**copy.deepcopy(SHORT), "tune": {"trials": 4, "runs": 2, "parallel": 2,
                                         "c1": [20.0, 120.0]}}


def test_3_a_gain_fixed_in_the_law_table_cannot_also_be_searched():
    d = copy.deepcopy(TUNE)
    d["controller"] = {"backstepping": {"c1": 40.0}}
    with pytest.raises(SpecError, match=r"\[tune\] c1: also set in \[controller.backstepping\]"):
        TuneSpec(d)


def test_3_tuned_toml_holds_the_fixed_values_and_the_gains_really_run(tmp_path, client):
    d = copy.deepcopy(TUNE)
    d["controller"] = {"backstepping": {"c2": 500.0}}
    res = tune(d, out=tmp_path, scheduler=client)
    ctrl = tomllib.loads((tmp_path / "tuned.toml").read_text())["controller"]
    assert ctrl["c2"] == 500.0 and ctrl["c1"] == pytest.approx(res["gains"]["c1"])
    h = res["trials"]
    assert h["defaults"].iloc[0] and h["c1"].iloc[0] == 50.0  # trial 0: the law's default c1
    assert len(set(h["cost_m"])) == len(h)  # different gains ran: different costs
    # what a trial records is what its runs used
    spec = TuneSpec(d).with_gains({"c1": float(h["c1"].iloc[1])})
    kw = spec.simulate_kwargs(spec.run(0))
    assert kw["controller_options"] == {"c1": float(h["c1"].iloc[1]), "c2": 500.0}


@pytest.mark.parametrize("tv", [float("inf"), True, float("nan")])
def test_20_tv_weight_inf_or_bool_refused(tv):
    d = copy.deepcopy(TUNE)
    d["tune"]["tv_weight"] = tv
    with pytest.raises(SpecError, match=r"\[tune\] tv_weight"):
        TuneSpec(d)


def test_23_5_tune_never_writes_gains_worse_than_the_defaults(tmp_path, client):
    d = copy.deepcopy(TUNE)
    d["tune"] = {"trials": 3, "runs": 2, "parallel": 3, "c1": [3.0, 4.0]}  # poor gains only
    with pytest.raises(NoImprovement, match="no trial beat the controller's default gains"):
        tune(d, out=tmp_path, scheduler=client)
    assert not (tmp_path / "tuned.toml").exists() and (tmp_path / "trials.csv").exists()
    f = tmp_path / "t.toml"
    f.write_text(SHORT_TOML + "[tune]\ntrials = 2\nruns = 2\nparallel = 2\nc1 = [3.0, 4.0]\n")
    r = cli("tune", f, "--out", tmp_path / "o", "--scheduler", client.scheduler.address)
    assert r.exit_code == 1 and "tuned.toml not written" in r.output
    assert "Traceback" not in r.output and not (tmp_path / "o" / "tuned.toml").exists()


def test_7_ctrl_c_during_tune_writes_the_finished_trials(tmp_path, client):
    calls = []

    def stop(done, total, best):
        calls.append(done)
        if done >= 2:
            raise KeyboardInterrupt

    d = copy.deepcopy(TUNE)
    d["tune"]["trials"] = 8
    with pytest.raises(TuneInterrupted, match="after 2 of 8 trials") as e:
        tune(d, out=tmp_path, scheduler=client, progress=stop)
    trials = pd.read_csv(tmp_path / "trials.csv")
    assert len(trials) == 2 and e.value.result["trials"]["trial"].tolist() == [0, 1]
    assert (tmp_path / "tune_cost.png").exists()


def _computed(client, prefix="run_batch"):
    """Tasks of ``prefix`` computed on the client's scheduler since it started (a count
    that only grows: Dask's TaskPrefix.state_counts)."""
    def count(dask_scheduler):
        tp = dask_scheduler.task_prefixes.get(prefix)
        return 0 if tp is None else tp.state_counts["memory"]
    return client.run_on_scheduler(count)


def test_7_ctrl_c_to_the_tune_command_exit_130(tmp_path, client):
    f = tmp_path / "t.toml"
    f.write_text(SHORT_TOML.replace("runs = 2", "runs = 2\n") +
                 "[tune]\ntrials = 2000\nruns = 2\nparallel = 1\nc1 = [20.0, 120.0]\n")
    out = tmp_path / "o"
    env = {**os.environ, "PYTHONPATH": SRC}
    settle = time.monotonic() + 60  # tasks an earlier test left running count no trial
    while any(client.processing().values()) and time.monotonic() < settle:
        time.sleep(0.05)
    before = _computed(client)
    proc = subprocess.Popen([sys.executable, "-m", "ehservo.cli", "tune", str(f), "--out",
                             str(out), "--scheduler", client.scheduler.address],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    # a trial is 2 tasks (2 runs on 2 workers) and the next trial's are submitted only once
    # its cost is recorded: with 5 tasks computed, at least trial 0 is complete (even after
    # an evaluation of the defaults first), instead of a fixed 25 s sleep for the start-up
    # and a few trials
    deadline = time.monotonic() + 180
    while _computed(client) < before + 5:
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            stdout, stderr = proc.communicate()
            pytest.fail(f"no trial done in 180 s (exit {proc.returncode}): {stdout}{stderr}")
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stdout + stderr
    assert "interrupted" in stdout and "Traceback" not in stdout + stderr
    assert len(pd.read_csv(out / "trials.csv")) >= 1


def _fsize_limit(limit):
    def pre():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return pre


def test_20_tune_out_that_cannot_be_written_fails_before_any_trial(tmp_path):
    f = tmp_path / "t.toml"
    f.write_text(SHORT_TOML + "[tune]\ntrials = 40\nruns = 2\nc1 = [20.0, 120.0]\n")
    out = tmp_path / "o"
    out.mkdir()
    t = time.monotonic()
    # no file can grow in this process (RLIMIT_FSIZE = 0, as a full disk): refused at once,
    # without a cluster (the scheduler address is unreachable and is never tried)
    r = run_cli(["tune", f, "--out", out, "--scheduler", "tcp://127.0.0.1:9"], timeout=60,
                preexec_fn=_fsize_limit(0))
    assert r.returncode == 2 and "--out" in r.stderr and "cannot write there" in r.stderr
    assert "cannot connect" not in r.stderr and time.monotonic() - t < 60
    if os.geteuid() != 0:  # a read-only folder (root writes anyway)
        out.chmod(0o555)
        r = run_cli(["tune", f, "--out", out, "--scheduler", "tcp://127.0.0.1:9"], timeout=60)
        out.chmod(0o755)
        assert r.returncode == 2 and "cannot write there" in r.stderr


# ---- 16: full disk while the figures are written --------------------------------------------

def test_16_disk_full_while_figures_are_written_exit_2_runs_kept(tmp_path, client):
    spec = tmp_path / "s.toml"
    spec.write_text(SHORT_TOML)
    out = tmp_path / "X"
    run_sweep(load_spec(spec), out=out, scheduler=client)  # the runs are on disk
    # spec.json and summary.csv (< 4 kB) fit, no figure does
    r = run_cli(["sweep", spec, "--out", out, "--workers", "1"], preexec_fn=_fsize_limit(8192))
    assert r.returncode == 2, r.stdout + r.stderr
    assert "summary and figures cannot be written" in r.stderr and "Traceback" not in r.stderr
    assert len(load_results(out)) == 2


# ---- 13: dead workers ------------------------------------------------------------------------

def test_13_a_worker_killed_mid_task_gives_error_rows_and_the_sweep_goes_on(tmp_path):
    import dask
    from distributed import Client, LocalCluster

    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=50)
    c = Client(cluster)
    killed = []

    def kill(done, total):
        if done and not killed:  # both workers are busy with their next batch: kill them
            for pid in c.run(os.getpid).values():
                os.kill(pid, signal.SIGKILL)
            killed.append(True)

    try:
        df = run_sweep(spec_with(sweep={"runs": 12, "duration": 8.0}), out=tmp_path / "X",
                       scheduler=c, batch=2, progress=kill)
    finally:
        c.close()
        cluster.close()
    assert killed and sorted(df["run"]) == list(range(12))
    lost = df[df["error"].str.contains("KilledWorker")]
    assert len(lost) >= 1 and set(lost["status"]) == {"error"}
    saved = load_results(tmp_path / "X")
    assert set(saved["status"]) == {"ok"} and set(saved["run"]).isdisjoint(lost["run"])
    assert len(saved) + len(lost) == 12


class _Cluster:
    """A Dask scheduler and ``n`` workers, each its own process (``dask scheduler``, ``dask
    worker --no-nanny``: nothing restarts a killed worker); killed and reaped on exit."""

    def __init__(self, tmp_path, n=2):
        self.env = {**os.environ, "PYTHONPATH": SRC}
        self.file = tmp_path / f"scheduler-{time.monotonic_ns()}.json"
        self.procs = []
        self.workers = []
        self.n = n

    def _start(self, *args):
        p = subprocess.Popen([sys.executable, "-m", "dask", *args], env=self.env,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        self.procs.append(p)
        return p

    def __enter__(self):
        from distributed import Client

        self._start("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                    "--scheduler-file", str(self.file))
        deadline = time.monotonic() + 120
        while not self.file.exists() or not self.file.read_text().strip():
            assert time.monotonic() < deadline, "the scheduler did not start in 120 s"
            time.sleep(0.1)
        self.address = json.loads(self.file.read_text())["address"]
        self.workers = [self._start("worker", self.address, "--no-nanny", "--nthreads", "1",
                                    "--no-dashboard") for _ in range(self.n)]
        with Client(self.address, timeout="60s") as c:
            c.wait_for_workers(self.n, timeout=120)
        return self

    def kill_workers(self):
        for w in self.workers:
            os.kill(w.pid, signal.SIGKILL)

    def __exit__(self, *exc):
        for p in self.procs:
            p.kill()
            p.wait(timeout=60)


def _bounded(fn, timeout):
    """fn() in a thread: its result or exception, or a test failure after ``timeout`` s (a
    hang never blocks the test run)."""
    import threading

    box = {}

    def target():
        try:
            box["value"] = fn()
        except BaseException as exc:  # noqa: BLE001 (re-raised in the test's thread)
            box["error"] = exc

    t = threading.Thread(target=target, daemon=True)
    t.start()
    t.join(timeout)
    if t.is_alive():
        pytest.fail(f"still running after {timeout} s: a hang")
    if "error" in box:
        raise box["error"]
    return box["value"]


#: 40 runs of one task each (0.1 s a run): the workers die with most of them not run
DEAD = spec_with(sweep={"runs": 40, "duration": 60.0, "batch": 1})


@pytest.fixture
def quick_polls(monkeypatch):
    """The watchdog of an in-process sweep or tuning looks at the workers every 0.5 s
    instead of 2 s (sweep.cluster._POLL_S), so a dead cluster is noticed soon after its
    no-worker timeout; the timeout itself, and what happens then, are unchanged."""
    from ehservo.sweep import cluster

    monkeypatch.setattr(cluster, "_POLL_S", 0.5)


def test_13_all_workers_dead_ends_the_sweep_runs_saved_and_a_resume_completes(tmp_path,
                                                                             quick_polls):
    want = run_sweep(DEAD)  # uninterrupted, threads of this process (also warms the JIT cache)
    out = tmp_path / "X"
    with _Cluster(tmp_path) as cl:
        killed = []

        def kill(done, total):
            if done and not killed:
                # the other worker finishes its batch meanwhile: often its rows die with it
                # before they are gathered (the gather that hung for ever)
                time.sleep(0.5)
                cl.kill_workers()
                killed.append(time.monotonic())

        with pytest.raises(NoWorkerError) as err:
            _bounded(lambda: run_sweep(DEAD, out=out, scheduler=cl.address, progress=kill,
                                       no_worker_timeout=2.0), 180)
        after_kill = time.monotonic() - killed[0]
    # about 2 s without a worker + two polls (4 s measured with 2 s polls); the rest is slack
    # for load
    assert after_kill < 60, after_kill
    msg = str(err.value)
    assert isinstance(err.value, SpecError)
    assert "no Dask worker for 2 s" in msg and "resume with the same command" in msg, msg
    saved = load_results(out, load_spec(DEAD))  # every part file readable, of this spec
    assert 1 <= len(saved) < 40 and err.value.saved == len(saved), (len(saved), msg)
    assert f"the {len(saved)} finished runs of 40 are saved in {out / 'runs'}" in msg
    assert set(saved["status"]) == {"ok"} and saved["run"].is_unique
    for part in out.glob("runs/part-*.parquet"):
        assert pq.read_table(part).num_rows >= 1
    pd.testing.assert_frame_equal(saved.reset_index(drop=True),
                                  want[want["run"].isin(saved["run"])].reset_index(drop=True))
    with _Cluster(tmp_path) as fresh:  # a new scheduler and workers: the resume
        got = _bounded(lambda: run_sweep(DEAD, out=out, scheduler=fresh.address), 180)
    pd.testing.assert_frame_equal(got, want)
    pd.testing.assert_frame_equal(load_results(out), want)


@pytest.mark.parametrize("bad", [0, -1.0, float("nan"), float("inf"), True, "5"])
def test_13_no_worker_timeout_must_be_seconds_above_0(tmp_path, bad):
    with pytest.raises(SpecError, match="no_worker_timeout"):
        run_sweep(SHORT, out=tmp_path / "X", no_worker_timeout=bad)
    assert not (tmp_path / "X").exists()


def test_13_cli_no_worker_timeout_0_is_a_usage_error(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(SHORT_TOML)
    r = cli("sweep", spec, "--out", tmp_path / "X", "--no-worker-timeout", "0")
    assert r.exit_code == 2 and "--no-worker-timeout" in r.output, r.output
    assert not (tmp_path / "X").exists()


def test_13_cli_all_workers_dead_exit_2_with_how_to_resume(tmp_path):
    spec = tmp_path / "s.toml"
    # 200 runs of 0.1 s: the workers are killed long before they could finish them
    spec.write_text(SHORT_TOML.replace("runs = 2", "runs = 200\nbatch = 1")
                    .replace("duration = 1.5", "duration = 60.0"))
    run_sweep(spec_with(sweep={"runs": 1, "duration": 60.0}))  # warms the workers' JIT cache
    out = tmp_path / "X"
    with _Cluster(tmp_path) as cl:
        env = {**os.environ, "PYTHONPATH": SRC}
        proc = subprocess.Popen([sys.executable, "-m", "ehservo.cli", "sweep", str(spec),
                                 "--out", str(out), "--scheduler", cl.address,
                                 "--no-worker-timeout", "2"], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, env=env)
        try:
            deadline = time.monotonic() + 120
            while not list(out.glob("runs/part-*.parquet")):
                assert time.monotonic() < deadline and proc.poll() is None, "no run finished"
                time.sleep(0.05)
            cl.kill_workers()
            stdout, stderr = proc.communicate(timeout=120)
        finally:
            proc.kill()
            proc.wait()
    assert proc.returncode == 2, stdout + stderr
    text = " ".join((stdout + stderr).split())  # the console wraps long lines
    assert "Traceback" not in text, stderr[-3000:]
    assert "no Dask worker for 2 s" in text, text
    assert f"are saved in {out}/runs" in text, text
    assert (f"resume with the same command: ehservo sweep {spec} --out {out} --scheduler "
            f"{cl.address}") in text, text
    assert 1 <= len(load_results(out)) < 200


@pytest.mark.parametrize("bad", [0, -1.0, float("nan"), True, "5"])
def test_13_tune_no_worker_timeout_must_be_seconds_above_0(tmp_path, bad):
    with pytest.raises(SpecError, match="no_worker_timeout"):
        tune(TUNE, out=tmp_path / "X", scheduler="tcp://127.0.0.1:9", no_worker_timeout=bad)
    assert not (tmp_path / "X").exists()  # refused before the folder or a cluster
    f = tmp_path / "t.toml"
    f.write_text(SHORT_TOML + "[tune]\ntrials = 2\nruns = 2\nc1 = [20.0, 120.0]\n")
    r = cli("tune", f, "--out", tmp_path / "X", "--no-worker-timeout", "0")
    assert r.exit_code == 2 and "--no-worker-timeout" in r.output, r.output
    assert not (tmp_path / "X").exists()


def test_13_tune_all_workers_dead_ends_naming_the_scheduler_trials_kept(tmp_path, quick_polls):
    run_sweep(SHORT)  # warms the JIT cache the workers load
    d = copy.deepcopy(TUNE)
    d["tune"]["trials"] = 8
    out = tmp_path / "o"
    with _Cluster(tmp_path) as cl:
        killed = []

        def kill(done, total, best):
            if not killed:  # after the first group of 2 trials: the next one never runs
                cl.kill_workers()
                killed.append(time.monotonic())

        with pytest.raises(TuneClusterLost) as err:
            _bounded(lambda: tune(d, out=out, scheduler=cl.address, progress=kill,
                                  no_worker_timeout=2.0), 180)
        after_kill = time.monotonic() - killed[0]
    assert after_kill < 60, after_kill  # about 2 s without a worker + a poll or two
    e = err.value
    assert isinstance(e, NoWorkerError) and isinstance(e, SpecError)
    msg = str(e)
    assert f"scheduler {cl.address}: no Dask worker for 2 s" in msg, msg
    assert "2 of 8 trials finished" in msg and str(out / "trials.csv") in msg, msg
    assert e.saved == 2 and e.total == 8 and e.scheduler == cl.address
    trials = pd.read_csv(out / "trials.csv")
    assert trials["trial"].tolist() == [0, 1] and (out / "tune_cost.png").exists()
    pd.testing.assert_frame_equal(trials[["trial", "c1", "cost_m"]],
                                  e.result["trials"][["trial", "c1", "cost_m"]])
    assert not list(out.glob(".*tmp*")) and not list(out.glob("*.tmp"))


def test_13_tune_task_lost_with_its_worker_ends_naming_the_scheduler(tmp_path):
    """A trial's task lost with its worker (KilledWorker: the scheduler allows no retry) ends
    the tuning: a cost without some of the trial's runs would be wrong."""
    import threading

    import dask
    from distributed import Client, LocalCluster

    run_sweep(SHORT)  # warms the JIT cache the workers load
    d = copy.deepcopy(TUNE)
    d["sweep"]["duration"] = 30.0  # tasks of several runs of 30 s: caught while running
    d["tune"].update(trials=6, runs=8)
    out = tmp_path / "o"
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=50)
    client = Client(cluster)
    try:
        pids = list(client.run(os.getpid).values())
        killed = []

        def kill_while_running():
            deadline = time.monotonic() + 120
            while not any(client.processing().values()) and time.monotonic() < deadline:
                time.sleep(0.01)
            for pid in pids:  # the nannies start new workers: only the tasks are lost
                os.kill(pid, signal.SIGKILL)
            killed.append(True)

        def kill(done, total, best):
            if done == 2:  # after the first group of 2 trials, during the second
                threading.Thread(target=kill_while_running, daemon=True).start()

        with pytest.raises(TuneClusterLost) as err:
            _bounded(lambda: tune(d, out=out, scheduler=client, progress=kill,
                                  no_worker_timeout=30.0), 180)
        address = client.scheduler.address
    finally:
        client.close()
        cluster.close()
    assert killed
    msg = str(err.value)
    assert f"scheduler {address}: a task was lost with its Dask worker (KilledWorker" in msg, msg
    assert "2 of 6 trials finished" in msg, msg
    assert pd.read_csv(out / "trials.csv")["trial"].tolist() == [0, 1]


def test_13_tune_cli_all_workers_dead_exit_2_naming_the_scheduler(tmp_path):
    f = tmp_path / "t.toml"
    f.write_text(SHORT_TOML + "[tune]\ntrials = 2000\nruns = 2\nparallel = 1\n"
                 "c1 = [20.0, 120.0]\n")
    run_sweep(SHORT)  # warms the JIT cache the workers load
    out = tmp_path / "o"
    with _Cluster(tmp_path) as cl:
        from distributed import Client

        def ran(dask_scheduler):
            tp = dask_scheduler.task_prefixes.get("run_batch")
            return tp is not None and tp.max_exec_time >= 0

        env = {**os.environ, "PYTHONPATH": SRC}
        proc = subprocess.Popen([sys.executable, "-m", "ehservo.cli", "tune", str(f), "--out",
                                 str(out), "--scheduler", cl.address, "--no-worker-timeout",
                                 "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True, env=env)
        try:
            with Client(cl.address, timeout="60s") as c:
                deadline = time.monotonic() + 120
                while not c.run_on_scheduler(ran):  # a task of a trial has run
                    assert time.monotonic() < deadline and proc.poll() is None, "no trial ran"
                    time.sleep(0.05)
            cl.kill_workers()
            stdout, stderr = proc.communicate(timeout=120)
        finally:
            proc.kill()
            proc.wait()
    assert proc.returncode == 2, stdout + stderr
    text = " ".join((stdout + stderr).split())  # the console wraps long lines
    assert "Traceback" not in text, stderr[-3000:]
    assert f"--scheduler {cl.address}: no Dask worker for 2 s" in text, text
    assert (f"run the same command again (the tuning starts over): ehservo tune {f} --out "
            f"{out} --scheduler {cl.address}") in text, text
    import re

    n = int(re.search(r"(\d+) of 2000 trials finished", text).group(1))
    if n:  # the trials finished before the workers died are written
        assert len(pd.read_csv(out / "trials.csv")) == n
        assert f"wrote {out / 'trials.csv'}" in text
    else:
        assert "wrote nothing (no trial finished)" in text


# ---- 20: Ctrl-C to the terminal's process group ---------------------------------------------

def test_20_ctrl_c_to_the_process_group_exit_130_without_worker_tracebacks(tmp_path):
    spec = tmp_path / "s.toml"
    # long enough (several seconds on two free cores) that the sweep is still running when the
    # signal arrives after its first part file: 60 runs could finish in the polling gap
    spec.write_text(SHORT_TOML.replace("runs = 2", "runs = 2000\nbatch = 2"))
    out = tmp_path / "X"
    env = {**os.environ, "PYTHONPATH": SRC}
    proc = subprocess.Popen([sys.executable, "-m", "ehservo.cli", "sweep", str(spec), "--out",
                             str(out), "--workers", "2"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, start_new_session=True)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and not list(out.glob("runs/part-*.parquet")):
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGINT)  # as a Ctrl-C in a terminal: every process of the group
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stdout + stderr
    assert "interrupted" in stdout
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr[-3000:]

"""Sweep throughput: N runs of the 4 s quintic through the default Dask LocalCluster vs the
same runs serially in this process.

Usage: python benchmarks/bench_sweep.py [--runs 1000] [--workers N]

The spec: backstepping + ARD on the paper's quintic (1 s hold, 50 mm in 1 s, 2 s hold),
beta +-20 %, R +-5 %, F_C 20-60 N drawn per run. Prints the cluster's start-up and worker
warm-up time (run 0 of the spec in each worker, and in this process before the serial loop:
numba's cache load and imports), the runs/s of both, their ratio (target >= 1.6x on 2 cores),
the number of tasks and the per-task overhead (round trip of empty tasks, and the sweep's
wall time beyond serial work / workers, per task). Also prints ``uptime``: on a shared
machine the ratio is depressed by other load.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import time


def _noop(x):
    return x


def _cpu():
    return time.process_time()


def _warm(doc):
    """One run of the spec (run 0) through the sweep's own task code: loads numba's cache
    and imports what a task needs. Both sides get it before they are timed: each worker
    (client.run) and this process (for the serial loop)."""
    from ehservo.sweep.engine import run_batch

    run_batch(doc, [0])
    return os.getpid()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=None, help="default: the CPU count")
    args = ap.parse_args(argv)
    from ehservo.sweep import load_spec, run_sweep
    from ehservo.sweep.engine import _batches, connect, run_one

    spec = load_spec({"sweep": {"runs": args.runs, "seed": 1, "trajectory": "quintic",
                                "controller": "backstepping", "differentiator": "ard"},
                      "plant": {"beta": {"relative": [-0.2, 0.2]},
                                "R": {"relative": [-0.05, 0.05]},
                                "F_C": {"uniform": [20.0, 60.0]}}})
    print("load before:", subprocess.run(["uptime"], capture_output=True, text=True).stdout
          .strip())
    n_workers = args.workers or os.cpu_count() or 1
    t0 = time.perf_counter()
    client, cluster = connect(None, n_workers)  # the LocalCluster run_sweep starts
    t_start = time.perf_counter() - t0
    t0 = time.perf_counter()
    doc = json.loads(spec.canonical())
    client.run(_warm, doc)
    t_warm = time.perf_counter() - t0
    # per-task overhead: empty tasks, one at a time in flight per worker x 4
    k = 200
    t0 = time.perf_counter()
    client.gather(client.map(_noop, range(k), pure=False))
    t_task = (time.perf_counter() - t0) / k
    n_tasks = len(_batches(list(range(spec.n_runs)), spec.batch, n_workers))
    cpu0 = client.run(_cpu)
    t0 = time.perf_counter()
    df = run_sweep(spec, scheduler=client)
    t_dask = time.perf_counter() - t0
    cpu1 = client.run(_cpu)
    cpu_workers = sum(cpu1[w] - cpu0[w] for w in cpu1)
    client.close()
    cluster.close()
    assert len(df) == spec.n_runs
    # serial, this process (warmed)
    t0 = time.perf_counter()
    _warm(doc)
    t_warm_ser = time.perf_counter() - t0
    t0 = time.perf_counter()
    c0 = time.process_time()
    for i in range(spec.n_runs):
        run_one(spec, i)
    t_ser = time.perf_counter() - t0
    cpu_ser = time.process_time() - c0
    r_dask, r_ser = spec.n_runs / t_dask, spec.n_runs / t_ser
    print(f"LocalCluster of {n_workers} worker processes: start {t_start:.2f} s, warm-up "
          f"(run 0 in each: numba cache load, imports) {t_warm:.2f} s")
    print(f"{spec.n_runs} runs of the 4 s quintic: Dask {t_dask:.2f} s = {r_dask:.1f} runs/s "
          f"({n_tasks} tasks); serial {t_ser:.2f} s = {r_ser:.1f} runs/s")
    print(f"ratio Dask / serial: {r_dask / r_ser:.2f}x (target >= 1.6x on 2 cores)")
    cold = t_start + t_warm + t_dask
    cold_ser = t_warm_ser + t_ser
    print(f"cold, each side with its start-up (paid once per sweep command): Dask "
          f"{cold:.2f} s (cluster start, workers' warm-up, runs), serial {cold_ser:.2f} s "
          f"(warm-up {t_warm_ser:.2f} s, runs) -> {cold_ser / cold:.2f}x")
    extra = (t_dask - t_ser / n_workers) / n_tasks
    print(f"per-task overhead: empty-task round trip {t_task * 1e3:.2f} ms; sweep wall time "
          f"beyond serial work / workers: {extra * 1e3:.1f} ms per task")
    print(f"CPU time per run: serial {cpu_ser / spec.n_runs * 1e3:.2f} ms, in the workers "
          f"{cpu_workers / spec.n_runs * 1e3:.2f} ms (equal = Dask adds no work per run; the "
          f"wall-time ratio is then set by the free cores); CPU-bound estimate of the ratio "
          f"on {n_workers} free cores: "
          f"{n_workers * cpu_ser / max(cpu_workers, 1e-9):.2f}x")
    print(f"status: {df['status'].value_counts().to_dict()}")
    print("load after:", subprocess.run(["uptime"], capture_output=True, text=True).stdout
          .strip())


if __name__ == "__main__":
    main()

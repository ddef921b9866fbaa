"""Sweep throughput: N runs of the 4 s quintic through run_sweep's default engine (this
process and worker processes forked from it, :mod:`ehservo.sweep._fork`), its thread pool
(``EHSERVO_LOCAL_POOL=threads``) and, with ``--dask``, a Dask LocalCluster of worker
processes, against the same runs serially in this process (a plain loop of ``simulate``
calls).

Usage: python benchmarks/bench_sweep.py [--runs 100] [--workers N] [--repeat 3] [--dask]

The spec: backstepping + ARD on the paper's quintic (1 s hold, 50 mm in 1 s, 2 s hold),
beta +-20 %, R +-5 %, F_C 20-60 N drawn per run. Both sides are warmed first (run 0: numba's
cache load and imports). The serial loop, the forked sweep and the threaded sweep alternate
``--repeat`` times; the best of each is kept (the machine may be shared) and the median
printed beside it. Prints the runs/s, the ratios to the serial loop (targets on 2 cores:
>= 1.7x for 100 runs, >= 1.85x for 1000), the CPU time per run of each (workers'
included; equal when the pool adds no work: the wall-time ratio is then set by the free
cores) and ``uptime`` before and after.
With ``--dask`` also: the cluster's start-up and warm-up, its runs/s and per-task overhead.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import time


def _noop(x):
    return x


def _cpu():
    """CPU time [s] of this process and of its finished children (the forked workers)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def _reap(timeout=10.0):
    """Wait until this process's worker processes have exited and are reaped, so that their
    CPU time is in ``os.times()``' children fields (run_sweep does not wait for them)."""
    import multiprocessing

    deadline = time.monotonic() + timeout
    while multiprocessing.active_children() and time.monotonic() < deadline:
        time.sleep(0.001)


def _warm(doc):
    """One run of the spec (run 0) through the sweep's own task code: loads numba's cache
    and imports what a task needs."""
    from ehservo.sweep.engine import run_batch

    run_batch(doc, [0])
    return os.getpid()


def _spec(runs):
    from ehservo.sweep import load_spec

    return load_spec({"sweep": {"runs": runs, "seed": 1, "trajectory": "quintic",
                                "controller": "backstepping", "differentiator": "ard"},
                      "plant": {"beta": {"relative": [-0.2, 0.2]},
                                "R": {"relative": [-0.05, 0.05]},
                                "F_C": {"uniform": [20.0, 60.0]}}})


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--workers", type=int, default=None, help="default: the CPU count")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--dask", action="store_true", help="also a Dask LocalCluster")
    args = ap.parse_args(argv)
    from ehservo.sweep import run_sweep
    from ehservo.sweep._local import POOL_ENV
    from ehservo.sweep.engine import run_one

    spec = _spec(args.runs)
    doc = json.loads(spec.canonical())
    n_workers = args.workers or os.cpu_count() or 1
    print("load before:", subprocess.run(["uptime"], capture_output=True, text=True).stdout
          .strip())
    _warm(doc)
    engines = {"serial": None, "fork": "fork", "threads": "threads"}
    best = dict.fromkeys(engines, float("inf"))
    cpu = dict.fromkeys(engines, 0.0)
    times = {name: [] for name in engines}
    for _ in range(args.repeat):
        for name, pool in engines.items():
            t0, c0 = time.perf_counter(), _cpu()
            if pool is None:
                for i in range(spec.n_runs):
                    run_one(spec, i)
            else:
                os.environ[POOL_ENV] = pool
                df = run_sweep(spec, workers=n_workers)  # the default engine, as a user calls it
                assert len(df) == spec.n_runs
            t = time.perf_counter() - t0
            _reap()  # the pool's workers, told to exit and not waited for by run_sweep
            c = _cpu() - c0
            times[name].append(t)
            if t < best[name]:
                best[name], cpu[name] = t, c
    os.environ.pop(POOL_ENV, None)
    target = 1.85 if spec.n_runs >= 1000 else 1.7
    print(f"{spec.n_runs} runs of the 4 s quintic, best of {args.repeat}, {n_workers} workers:")
    med = {name: statistics.median(ts) for name, ts in times.items()}
    for name in engines:
        print(f"  {name:8s} {best[name]:.3f} s = {spec.n_runs / best[name]:.1f} runs/s, "
              f"{best['serial'] / best[name]:.2f}x serial, CPU {cpu[name] / spec.n_runs * 1e3:.2f}"
              f" ms/run; median {med[name]:.3f} s = {med['serial'] / med[name]:.2f}x")
    print(f"ratio default (fork) / serial: {best['serial'] / best['fork']:.2f}x best, "
          f"{med['serial'] / med['fork']:.2f}x median (target >= {target}x on 2 cores)")
    print(f"status: {df['status'].value_counts().to_dict()}")
    if args.dask:
        _dask(spec, doc, n_workers, best['serial'])
    print("load after:", subprocess.run(["uptime"], capture_output=True, text=True).stdout
          .strip())


def _dask(spec, doc, n_workers, t_ser):
    from ehservo.sweep import run_sweep
    from ehservo.sweep._local import PROCESSES
    from ehservo.sweep.engine import _batches, connect

    t0 = time.perf_counter()
    client, cluster = connect(PROCESSES, n_workers)  # what --scheduler processes starts
    t_start = time.perf_counter() - t0
    t0 = time.perf_counter()
    client.run(_warm, doc)
    t_warm = time.perf_counter() - t0
    k = 200
    t0 = time.perf_counter()
    client.gather(client.map(_noop, range(k), pure=False))
    t_task = (time.perf_counter() - t0) / k
    n_tasks = len(_batches(list(range(spec.n_runs)), spec.batch, n_workers))
    t0 = time.perf_counter()
    df = run_sweep(spec, scheduler=client)
    t_dask = time.perf_counter() - t0
    client.close()
    cluster.close()
    assert len(df) == spec.n_runs
    print(f"Dask LocalCluster of {n_workers} processes: start {t_start:.2f} s, warm-up "
          f"{t_warm:.2f} s, {spec.n_runs} runs {t_dask:.2f} s ({n_tasks} tasks, empty-task "
          f"round trip {t_task * 1e3:.2f} ms): {t_ser / t_dask:.2f}x serial warm, "
          f"{t_ser / (t_start + t_warm + t_dask):.2f}x with its start-up")


if __name__ == "__main__":
    main()

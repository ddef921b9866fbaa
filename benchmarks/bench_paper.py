"""``ehservo paper`` with warm caches: wall and CPU time of the whole command.

Runs ``python -m ehservo.cli paper --out DIR`` (the console script's code) as a child
process ``--repeat`` times after one warm-up run (numba's cache, the imports). Prints each
run's wall time, its CPU time (user + sys of the command and its children: what a shared
machine inflates least) and ``uptime`` before and after; the target (issue 21) is <= 10 s
wall on 2 cores. ``--env NAME=VALUE`` (repeatable) sets a variable in the command's
environment, e.g. ``EHSERVO_LOCAL_POOL=threads``.

    python benchmarks/bench_paper.py [--repeat 3] [--quick] [--compare OTHER_TREE]

``--compare OTHER_TREE`` alternates each run with one of another checkout's sources
(``PYTHONPATH=OTHER_TREE/src``, e.g. a worktree of main) and prints both medians: the
machine's speed drifts by 10-20 % over minutes, so two versions are compared run by run.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time


def _run(out, env, quick):
    cmd = [sys.executable, "-m", "ehservo.cli", "paper", "--out", out] + (
        ["--quick"] if quick else [])
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def _uptime():
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="ehservo paper --quick")
    ap.add_argument("--env", action="append", default=[], metavar="NAME=VALUE")
    ap.add_argument("--compare", metavar="OTHER_TREE", help="alternate with this checkout")
    args = ap.parse_args(argv)
    env = dict(os.environ)
    for item in args.env:
        name, _, value = item.partition("=")
        env[name] = value
    trees = {"this": env}
    if args.compare:
        trees["other"] = {**env, "PYTHONPATH": os.path.join(os.path.abspath(args.compare),
                                                            "src")}
    times = {k: [] for k in trees}
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "paper")
        print("load before:", _uptime())
        for e in trees.values():
            _run(out, e, args.quick)  # warm-up: numba's cache, the imports
        for i in range(args.repeat):
            for name in (list(trees) if i % 2 == 0 else list(trees)[::-1]):
                wall, cpu = _run(out, trees[name], args.quick)
                times[name].append((wall, cpu))
                print(f"run {i + 1} ({name}): {wall:6.2f} s wall, {cpu:6.2f} s CPU "
                      f"({_uptime().split('load average: ')[-1]})")
        print("load after:", _uptime())
    for name, v in times.items():
        print(f"{name}: median {statistics.median(w for w, _ in v):.2f} s wall "
              f"(range {min(w for w, _ in v):.2f}-{max(w for w, _ in v):.2f}), median "
              f"{statistics.median(c for _, c in v):.2f} s CPU")

if __name__ == "__main__":
    main()

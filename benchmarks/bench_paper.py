"""``ehservo paper`` with warm caches: wall and CPU time of the whole command.

Runs ``python -m ehservo.cli paper --out DIR`` (the console script's code) as a child
process ``--repeat`` times after one warm-up run (numba's cache, the imports). Prints each
run's wall time, its CPU time (user + sys of the command and its children: what a shared
machine inflates least) and ``uptime`` before and after; the target (issue 21) is <= 10 s
wall on 2 cores. ``--env NAME=VALUE`` (repeatable) sets a variable in the command's
environment, e.g. ``EHSERVO_LOCAL_POOL=threads``.

    python benchmarks/bench_paper.py [--repeat 3] [--quick]
"""

from __future__ import annotations

import argparse
import os
import resource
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
    args = ap.parse_args(argv)
    env = dict(os.environ)
    for item in args.env:
        name, _, value = item.partition("=")
        env[name] = value
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "paper")
        print("load before:", _uptime())
        _run(out, env, args.quick)  # warm-up: numba's cache, the imports
        for i in range(args.repeat):
            wall, cpu = _run(out, env, args.quick)
            print(f"run {i + 1}: {wall:6.2f} s wall, {cpu:6.2f} s CPU "
                  f"({_uptime().split('load average: ')[-1]})")
        print("load after:", _uptime())


if __name__ == "__main__":
    main()

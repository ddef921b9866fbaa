"""``ehservo diff`` on a large CSV: wall time and peak RSS of the whole command.

Generates a CSV of ``--rows`` rows (time [s] in 1 ms steps, position [m]: a sine plus noise,
9 decimals; about 214 MB for 1e7 rows) in a temporary folder, then runs
``ehservo diff FILE -c position -t time -o est.csv`` as a child process (the console
script's code, ``python -m ehservo.cli``) and prints its wall time, its CPU time (user +
sys of all its threads: what a shared machine does not inflate), its peak RSS (the child's
``ru_maxrss``) and the ratio to the file size. Targets (issue 21), 1e7 rows:
<= 20 s wall and peak RSS <= 2x the file size + 400 MB.

    python benchmarks/bench_diff.py                 # 1e7 rows
    python benchmarks/bench_diff.py --rows 1e6      # quicker
    python benchmarks/bench_diff.py --rows 1e6 --args "--compare"
"""

from __future__ import annotations

import argparse
import os
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def write_csv(path: Path, rows: int) -> None:
    """time [s] (1 ms steps), position [m] (sine + noise, 9 decimals)."""
    rng = np.random.default_rng(0)
    step = 1_000_000
    with path.open("w") as fh:
        fh.write("time,position\n")
        for start in range(0, rows, step):
            k = np.arange(start, min(rows, start + step))
            t = k * 1e-3
            x = 0.05 * np.sin(2 * np.pi * 0.5 * t) + rng.uniform(-1e-5, 1e-5, k.size)
            lines = [f"{a:.3f},{b:.9f}\n" for a, b in zip(t.tolist(), x.tolist(), strict=True)]
            fh.write("".join(lines))


def run(path: Path, out: Path, extra: list) -> dict:
    """Run the command in a child; its wall time [s] and peak RSS [MB]."""
    cmd = [sys.executable, "-m", "ehservo.cli", "diff", str(path), "-c", "position",
           "-t", "time", "-o", str(out), "--force", *extra]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    stdout, stderr = proc.stdout.read(), proc.stderr.read()
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"ehservo diff failed:\n{stdout}\n{stderr}")
    return {"seconds": wall, "cpu": usage.ru_utime + usage.ru_stime,
            "peak_mb": usage.ru_maxrss / 1024, "stdout": stdout}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=float, default=1e7)
    ap.add_argument("--args", default="", help="more options of ehservo diff")
    ap.add_argument("--show", action="store_true", help="print the command's output")
    args = ap.parse_args(argv)
    rows = int(args.rows)
    print("load:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "big.csv"
        t0 = time.perf_counter()
        write_csv(path, rows)
        size_mb = path.stat().st_size / 2**20
        print(f"wrote {path.name}: {rows:,d} rows, {size_mb:.1f} MB in "
              f"{time.perf_counter() - t0:.1f} s")
        m = run(path, Path(tmp) / "est.csv", shlex.split(args.args))
        out_mb = (Path(tmp) / "est.csv").stat().st_size / 2**20
        if args.show:
            print(m["stdout"])
        budget = 2 * size_mb + 400
        print(f"ehservo diff {rows:,d} rows ({size_mb:.1f} MB): {m['seconds']:.2f} s wall "
              f"(target <= 20 s), {m['cpu']:.2f} s CPU (user + sys, all threads), "
              f"peak RSS {m['peak_mb']:.0f} MB = "
              f"{m['peak_mb'] / size_mb:.2f}x file (target <= 2x + 400 MB = {budget:.0f} MB); "
              f"wrote {out_mb:.1f} MB")


if __name__ == "__main__":
    main()

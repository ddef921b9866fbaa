"""Cost of ``method="auto"``: the bank's construction (cached per dt and options) and its run.

Usage: python benchmarks/bench_auto.py [--n 200000]

Prints the time of ``differentiate(x, 1e-3, method="auto")`` on a 1 s signal: the first call
in this process (loading the compiled kernels from numba's cache, or compiling, plus building
the bank of 45 filters), the first call at another dt (kernels loaded, bank built), and the
best of later calls at dt = 1e-3 s (bank reused; issue 20's target: <= 20 ms); then auto's
``run()`` in ns per sample on n samples and one ``step()`` call from Python, with the ARD's
measured in the same process for scale (issue 11's targets: run() <= 600 ns/sample, step()
<= 3 us).
"""

from __future__ import annotations

import argparse
import sys
import time


def _best(fn, repeat=5):
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200_000, help="samples for run() (default 2e5)")
    args = ap.parse_args(argv)
    import numpy as np

    from ehservo.differentiators import ARD, AutoKalman, differentiate
    from ehservo.differentiators.testing import measure, sine

    dt = 1e-3
    x1 = measure(sine(0.1, 0.5, duration=1.0, dt=dt).y, np.random.default_rng(0))
    t0 = time.perf_counter()
    differentiate(x1, dt, method="auto")
    first = time.perf_counter() - t0
    t0 = time.perf_counter()
    differentiate(x1, 0.5e-3, method="auto")
    other_dt = time.perf_counter() - t0
    later = _best(lambda: differentiate(x1, dt, method="auto"), repeat=10)
    print(f"python {sys.version.split()[0]}")
    print("differentiate(x, 1e-3, method='auto'), 1 s signal (1000 samples):")
    print(f"  first call in the process     {first * 1e3:9.1f} ms  (kernels loaded + bank built)")
    print(f"  first call at dt = 0.5e-3 s   {other_dt * 1e3:9.1f} ms  (bank built)")
    print(f"  later calls (best of 10)      {later * 1e3:9.2f} ms  (target <= 20 ms)")

    x = measure(sine(0.1, 0.5, duration=args.n * dt, dt=dt).y, np.random.default_rng(0))
    rows = {}
    for name, d in (("auto", AutoKalman(dt)), ("ard", ARD(dt))):
        d.run(x[:10])
        d.step(0.0)
        t_run = _best(lambda d=d: d.run(x)) / args.n * 1e9
        d.reset()
        m = 50_000

        def steps(d=d, m=m):
            step = d.step
            for v in x[:m]:
                step(v)

        rows[name] = (t_run, _best(steps, repeat=3) / m * 1e6)
    print(f"run() on {args.n:,} samples and step() from Python:")
    for name, (t_run, t_step) in rows.items():
        print(f"  {name:5s} run {t_run:8.1f} ns/sample   step {t_step:6.2f} us")
    a, r = rows["auto"], rows["ard"]
    print(f"  auto / ard: run {a[0] / r[0]:.1f}x, step {a[1] / r[1]:.2f}x  "
          "(targets: auto run <= 600 ns/sample, step <= 3 us)")


if __name__ == "__main__":
    main()

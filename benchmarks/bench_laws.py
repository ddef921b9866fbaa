"""Cost of each control law in the closed loop, against desired compensation in the same process.

Usage: python benchmarks/bench_laws.py [--seconds 60]

Prints, for every registered law, the best of 5 ``simulate()`` runs of a hold-move-hold of
``--seconds`` simulated seconds (ARD in the loop, typical bench) and its ratio to desired
compensation's; then the one-hour hold of the adaptive law's acceptance test (one run, its
wall-clock time and the real-time factor).
"""

from __future__ import annotations

import argparse
import time


def _best(fn, n=5):
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return min(out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="simulated seconds per run")
    ap.add_argument("--hour", action="store_true", help="also time the one-hour hold")
    args = ap.parse_args(argv)
    from ehservo import simulate
    from ehservo.control import controller_names
    from ehservo.plant import BenchParams
    from ehservo.trajectories import HoldMoveHold

    bench = BenchParams.typical_bench()
    traj = HoldMoveHold(0.05, 1.0, hold_before=1.0, hold_after=args.seconds - 2.0)
    times = {}
    for law in controller_names(loop=True):
        simulate(traj, law, "ard", duration=0.01, metrics_from=0.0, plant_params=bench)
        times[law] = _best(lambda law=law: simulate(traj, law, "ard", plant_params=bench))
    ref = times["desired_compensation"]
    for law, t in times.items():
        print(f"{law:22s} {t * 1e3:8.1f} ms for {args.seconds:g} s   x{t / ref:.2f} of "
              "desired compensation")
    if args.hour:
        hour = HoldMoveHold(0.05, 1.0, hold_before=1.0, hold_after=3598.0)
        t0 = time.perf_counter()
        simulate(hour, "adaptive_robust", "ard", plant_params=bench)
        t = time.perf_counter() - t0
        print(f"one-hour hold, adaptive_robust: {t:.1f} s ({3600.0 / t:.0f} x real time)")


if __name__ == "__main__":
    main()

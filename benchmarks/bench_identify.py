"""Speed of ehservo.identify.fit on a 60 s log (issue 19: under 60 s on the 2-core machines).

Usage: python benchmarks/bench_identify.py [--seconds 60]

Simulates the identification plan (ehservo.identify.experiment, lengthened to about
``--seconds`` by a longer chirp and longer holds) with desired compensation on a bench 20 %
off the typical one (3x the default sensor noise), then times ``fit`` on the log. Prints the
log length, the fit's wall time, its ratio to the log length (the figure the issue bounds:
< 1) and to one closed-loop simulation of the same log in the same process.
"""

from __future__ import annotations

import argparse
import time


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="log length [s] (about)")
    args = ap.parse_args(argv)
    from ehservo.identify import experiment, fit
    from ehservo.plant import BenchParams, SensorParams
    from ehservo.simulation import simulate

    base = BenchParams.typical_bench()
    true = base.replace(beta=1.2 * base.beta, R=0.9 * base.R, null_bias=1.2 * base.null_bias,
                        F_C=0.8 * base.F_C, b=1.2 * base.b)
    extra = max(args.seconds - 45.0, 0.0)
    plan = experiment(base, chirp_time=12.0 + 0.5 * extra, hold_time=1.0 + 0.1 * extra)
    sp = SensorParams(y_noise=30e-6, p_acc=0.003)
    simulate(plan, "desired_compensation", "ard", plant_params=true, seed=0, duration=2.0,
             sensor_params=sp)  # compile
    t0 = time.perf_counter()
    r = simulate(plan, "desired_compensation", "ard", plant_params=true, seed=0,
                 sensor_params=sp)
    t_sim = time.perf_counter() - t0
    log = {"t": r.t, "u": r.u, "y": r.y_meas, "p1": r.p1_meas, "p2": r.p2_meas}
    t0 = time.perf_counter()
    res = fit(log, base)
    t_fit = time.perf_counter() - t0
    print(f"log length          {r.t[-1]:.1f} s ({r.t.size} samples)")
    print(f"fit wall time       {t_fit:.1f} s ({res.nfev} model evaluations)")
    print(f"fit / log length    {t_fit / r.t[-1]:.2f}  (issue 19: < 1)")
    print(f"fit / one simulate  {t_fit / t_sim:.1f}  (simulate: {t_sim:.2f} s)")


if __name__ == "__main__":
    main()

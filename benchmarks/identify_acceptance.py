"""Issue 19's acceptance of ehservo.identify.fit, measured (not a test: about a minute a fit).

Usage: python benchmarks/identify_acceptance.py [--seeds 0 1 2 3 4] [--ratios 1.0 0.6]

For each area ratio and seed: a bench drawn around ``BenchParams.typical_bench`` (bulk
modulus, R, null bias, F_C, F_S, b and K_c0 each uniformly within 30 %), the plan of
``experiment`` run by desired compensation with 3x the default sensor noise, ``fit`` on the
log; then desired compensation designed on the fitted bench and on the true one, each
tracking the paper's sine on the true bench. Prints one row per case and the criteria:
R within 2 %, null bias within 0.05 % of rated input, hydraulic frequency within 3 %, F_C
within 10 %, b within 20 %, each true value inside its 95 % interval, held-out position
score <= 2, tracking ratio <= 1.2; below each row the standardised errors z (|z| <= 1.96:
inside the 95 % interval).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np


def draw(ar, seed):
    from ehservo.plant import BenchParams

    rng = np.random.default_rng(100 + seed)
    base = BenchParams.typical_bench(area_ratio=ar)

    def f():
        return 1.0 + 0.3 * rng.uniform(-1.0, 1.0)

    true = base.replace(beta=base.beta * f(), R=base.R * f(), null_bias=base.null_bias * f(),
                        F_C=base.F_C * f(), F_S=base.F_S * f(), b=base.b * f(),
                        K_c0=base.K_c0 * f())
    return base, true


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--ratios", type=float, nargs="+", default=[1.0, 0.6])
    args = ap.parse_args(argv)
    from ehservo.control import design_params
    from ehservo.identify import experiment, fit
    from ehservo.plant import SensorParams, natural_frequency
    from ehservo.simulation import simulate
    from ehservo.trajectories import PAPER_SINE_AMPLITUDE, PAPER_SINE_FREQUENCY, Sine

    sp = SensorParams(y_noise=30e-6, p_acc=0.003)
    sine = Sine(PAPER_SINE_AMPLITUDE, PAPER_SINE_FREQUENCY, phase=-math.pi / 2, duration=6.0)
    keys = ("R", "null_bias", "beta", "F_C", "F_S", "b", "K_c0")
    print("ratio seed   R%   nb[%rated] f_hyd%  F_C%   F_S%   b%   K_c0%  inside(95%)   "
          "score track  fit[s]")
    counts = {k: 0 for k in keys}
    n = 0
    for ar in args.ratios:
        for seed in args.seeds:
            base, true = draw(ar, seed)
            plan = experiment(base)
            r = simulate(plan, "desired_compensation", "ard", plant_params=true, seed=seed,
                         sensor_params=sp)
            log = {"t": r.t, "u": r.u, "y": r.y_meas, "p1": r.p1_meas, "p2": r.p2_meas}
            t0 = time.perf_counter()
            res = fit(log, base)
            t_fit = time.perf_counter() - t0
            e = {k: res.estimates[k] / getattr(true, k) - 1.0 for k in keys}
            e["null_bias"] = res.estimates["null_bias"] - true.null_bias
            fh = natural_frequency(res.params, 0.03) / natural_frequency(true, 0.03) - 1.0
            inside = {k: res.intervals[k][0] <= getattr(true, k) <= res.intervals[k][1]
                      for k in keys}
            for k in keys:
                counts[k] += inside[k]
            n += 1
            m_id = simulate(sine, "desired_compensation", "ard", plant_params=true, seed=seed,
                            model_params=design_params(res.params)).metrics["rms_error_m"]
            m_tr = simulate(sine, "desired_compensation", "ard", plant_params=true,
                            seed=seed).metrics["rms_error_m"]
            print(f"{ar:5.2f} {seed:4d} {100 * e['R']:+6.2f} {100 * e['null_bias']:+8.4f} "
                  f"{100 * fh:+7.2f} {100 * e['F_C']:+6.1f} {100 * e['F_S']:+6.1f} "
                  f"{100 * e['b']:+6.1f} {100 * e['K_c0']:+7.0f}  "
                  f"{''.join('y' if inside[k] else '.' for k in keys)}  "
                  f"{res.validation['score']:5.2f} {m_id / m_tr:5.2f} {t_fit:6.1f}", flush=True)
            z = {k: 1.96 * (res.estimates[k] - getattr(true, k))
                 / max(0.5 * (res.intervals[k][1] - res.intervals[k][0]), 1e-300) for k in keys}
            print("           z = (estimate - true) / standard error: "
                  + " ".join(f"{k} {z[k]:+.2f}" for k in keys), flush=True)
    print("true value inside its 95 % interval (of", n, "cases):",
          ", ".join(f"{k} {counts[k]}" for k in keys))


if __name__ == "__main__":
    main()

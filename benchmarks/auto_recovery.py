"""Recovery of ``method="auto"`` after a noisy step (issue 20, item 1: within 50 ms).

Usage: python benchmarks/auto_recovery.py [--seeds 300] [--draws 1000]

"Recovered" as in tests/differentiators/test_auto_bounded.py: the last sample after the step
at which |v_hat| exceeds the largest |v_hat| the bank's fastest filter (either order) gives on
the same noise alone from 0.5 s on; the time is that sample + 1 [ms] (1 kHz, 4 s signals).
Prints (1) the issue's held steps of 0.1, 1 and 10 mm in +-10 um uniform noise, the step time
uniform in [0.3, 2.5] s, ``--seeds`` noise draws each, and (2) ``--draws`` random draws of
the distribution of test_recovers_after_a_random_noisy_step (step of 1e-6 to 1e3 noise bounds
after a hold or a slow small sine), by step size. About 1 min for the defaults.
"""

from __future__ import annotations

import argparse

import numpy as np

DT = 1e-3
T = np.arange(0.0, 4.0, DT)


def _fastest_steady_error(noise):
    from ehservo.differentiators import AutoKalman, KalmanDifferentiator

    d = AutoKalman(DT)
    out = 0.0
    for n in (4, 5):
        rho = d.rhos[n][-1]
        k = KalmanDifferentiator(DT, n, q=rho / DT ** (2 * n - 1), r=1.0)
        out = max(out, float(np.abs(k.run(noise)[500:, 1]).max()))
    return out


def recovery_ms(x, noise, k):
    """Recovery time [ms] of auto on ``x`` (step at sample ``k``, noise ``noise``)."""
    from ehservo.differentiators import AutoKalman

    z = AutoKalman(DT).run(x)
    late = np.nonzero(np.abs(z[k:, 1]) > _fastest_steady_error(noise))[0]
    return 0 if late.size == 0 else int(late.max()) + 1


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=300, help="noise draws per issue step")
    ap.add_argument("--draws", type=int, default=1000, help="draws of the random test")
    args = ap.parse_args(argv)
    print("issue's steps (+-10 um noise, step time uniform in [0.3, 2.5] s):")
    for h in (1e-4, 1e-3, 1e-2):
        out = []
        for seed in range(args.seeds):
            rng = np.random.default_rng(1000 + seed)
            ts = rng.uniform(0.3, 2.5)
            noise = rng.uniform(-1e-5, 1e-5, T.size)
            out.append(recovery_ms(h * (T >= ts) + noise, noise, int(round(ts / DT))))
        out = np.array(out)
        print(f"  {h * 1e3:4g} mm: {out.size} cases, median {np.median(out):g} ms, worst "
              f"{out.max()} ms, >= 50 ms: {int((out >= 50).sum())}")
    g = np.random.default_rng(123)
    res = []
    for _ in range(args.draws):
        h, sign = g.uniform(-3, 0), g.choice([-1.0, 1.0])
        ne, ts = g.uniform(-6, -4), g.uniform(0.3, 2.0)
        before, seed = g.choice(["hold", "sine"]), int(g.integers(0, 2**16))
        rng = np.random.default_rng(seed)
        nb = 10.0 ** ne
        noise = rng.uniform(-nb, nb, T.size)
        k = int(round(ts / DT))
        base = np.zeros(T.size)
        if before == "sine":
            base[:k] = 2 * nb * np.sin(2 * np.pi * 0.5 * T[:k])
        bounds = 10.0 ** (3.0 * (h + 1.0))
        x = base + sign * nb * bounds * (T >= ts) + noise
        res.append((bounds, recovery_ms(x, noise, k)))
    r = np.array(res)
    print(f"random steps ({args.draws} draws of test_recovers_after_a_random_noisy_step): "
          f"median {np.median(r[:, 1]):g} ms, worst {r[:, 1].max():g} ms, >= 50 ms: "
          f"{int((r[:, 1] >= 50).sum())}")
    for lo, hi in ((1, 3), (3, 10), (10, 30), (30, 100), (100, 1001)):
        v = r[(r[:, 0] >= lo) & (r[:, 0] < hi), 1]
        if v.size:
            print(f"  {lo}-{hi} noise bounds ({v.size}): median {np.median(v):g} ms, worst "
                  f"{v.max():g} ms")


if __name__ == "__main__":
    main()

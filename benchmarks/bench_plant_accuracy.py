"""Accuracy of the plant integrator on the paper's runs, against a 4x-sub-step reference.

Usage: python benchmarks/bench_plant_accuracy.py [--n-sub N] [--seed 0]

For each closed-loop run of the paper (``ehservo.experiments.paper.EXPERIMENTS``: the sine
and the quintic, each law, default seed), the valve input u_k the loop applied is replayed
open loop through :func:`ehservo.plant.integrate` from the run's initial state, with
``--n-sub`` (default ``DEFAULT_SUBSTEPS``) and with 4x and 16x as many sub-steps. Printed per
run: the largest position difference [um] and the largest pointwise relative pressure
difference ``|p - p_ref| / p_ref`` [%] of the default against the 4x reference (the criterion
of issue 21 item 2: <= 1 um and <= 0.1 %) and against the 16x one (close to the exact
solution), the share of ticks that took more than the minimum of sub-steps (the stability
bound at the stops, the refinement across the friction zone: ``tick_substeps``), then the
same for the closed loop itself (``simulate`` with the two sub-step counts: the feedback and
the ADC quantisation, whose codes a sub-micron change can flip, are in the difference).
"""

from __future__ import annotations

import argparse

import numpy as np


def compare(a, b):
    """(max |y_a - y_b| [m], max |p_a - p_b| / p_b [-]) over the rows of two state arrays."""
    dy = float(np.max(np.abs(a[:, 0] - b[:, 0])))
    dp = float(np.max(np.abs(a[:, 2:4] - b[:, 2:4]) / np.abs(b[:, 2:4])))
    return dy, dp


def refined_share(x_rows, u, n_sub, params):
    """Share of the ticks whose sub-step count exceeds ``n_sub`` (from the recorded states)."""
    from ehservo.plant import rhs
    from ehservo.plant.integrate import tick_substeps

    arr = params.to_array()
    more = 0
    for k in range(u.size):
        a = rhs(0.0, x_rows[k], u[k], arr)[1]
        more += tick_substeps(x_rows[k, 0], x_rows[k, 1], a, 1e-3, n_sub, arr) > n_sub
    return more / u.size


def main(argv=None):
    from ehservo.experiments.paper import EXPERIMENTS, run_experiment
    from ehservo.plant import DEFAULT_SUBSTEPS, BenchParams, integrate

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-sub", type=int, default=DEFAULT_SUBSTEPS)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    ns = args.n_sub
    plant = BenchParams()
    worst = np.zeros(4)
    print(f"n_sub = {ns} against 4x ({4 * ns}) and 16x ({16 * ns}) sub-steps; open-loop "
          "replay of each run's input")
    print(f"{'run':34s} {'dy 4x':>9s} {'dp 4x':>9s} {'dy 16x':>9s} {'dp 16x':>9s} "
          f"{'refined':>8s} | {'loop dy':>9s} {'loop dp':>9s}")
    for e in EXPERIMENTS:
        r = run_experiment(e, seed=args.seed, n_sub=ns)
        r4 = run_experiment(e, seed=args.seed, n_sub=4 * ns)
        x0 = np.array([r.y[0], r.v[0], r.p1[0], r.p2[0], 0.0, 0.0])
        u = r.u[:-1].copy()
        a = integrate(x0, u, n_sub=ns, params=plant)
        b = integrate(x0, u, n_sub=4 * ns, params=plant)
        c = integrate(x0, u, n_sub=16 * ns, params=plant)
        dy4, dp4 = compare(a, b)
        dy16, dp16 = compare(a, c)
        share = refined_share(a[:-1], u, ns, plant)
        la = np.column_stack([r.y, r.v, r.p1, r.p2])
        lb = np.column_stack([r4.y, r4.v, r4.p1, r4.p2])
        ldy, ldp = compare(la, lb)
        worst = np.maximum(worst, [dy4, dp4, ldy, ldp])
        print(f"{e.id:34s} {dy4 * 1e6:7.3f}um {dp4 * 100:8.4f}% {dy16 * 1e6:7.3f}um "
              f"{dp16 * 100:8.4f}% {share * 100:7.1f}% | {ldy * 1e6:7.3f}um {ldp * 100:8.4f}%")
    print(f"worst: open loop {worst[0] * 1e6:.3f} um, {worst[1] * 100:.4f} % (criterion 1 um, "
          f"0.1 %); closed loop {worst[2] * 1e6:.3f} um, {worst[3] * 100:.4f} %")


if __name__ == "__main__":
    main()

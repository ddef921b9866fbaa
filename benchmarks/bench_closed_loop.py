"""Speed of one 10 s closed-loop run (1 kHz control, RK4 plant, ARD in the loop).

Usage: python benchmarks/bench_closed_loop.py [--ivp-seconds 1.0] [--repeat 9] [--no-ivp]

Prints the first-call time (compilation or numba's cache), the best of ``--repeat`` runs of
``simulate()`` for 10 s of the quintic-after-hold trajectory with backstepping and the ARD,
the real-time factor, the compiled loop's share of those runs (timed inside the same calls)
and the Python around it, the same with at least 6 plant sub-steps per tick (the default before
issue 21; interleaved, so both see the same load), and the ratio against the same loop
written in Python around ``scipy.integrate.solve_ivp`` restarted at each 1 ms tick (same
sensors, same ARD, same control law; run for ``--ivp-seconds`` and scaled to 10 s). Last,
the same runs in one thread per CPU against one thread (the compiled loop releases the GIL).
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ivp-seconds", type=float, default=2.0,
                    help="simulated seconds of the solve_ivp reference, from t = 0 (default 2:"
                         " the 1 s rest and the first second of the move)")
    ap.add_argument("--repeat", type=int, default=9, help="timed runs of each (default 9)")
    ap.add_argument("--no-ivp", action="store_true",
                    help="only the compiled loop's timings (skip solve_ivp and the threads)")
    args = ap.parse_args(argv)
    from scipy.integrate import solve_ivp

    from ehservo import simulate
    from ehservo.control import Backstepping, design_params
    from ehservo.differentiators import ARD
    from ehservo.plant import BenchParams, SensorParams, Sensors, rest_state, rhs
    from ehservo.trajectories import HoldMoveHold

    traj = HoldMoveHold(0.05, 1.0, hold_before=1.0, hold_after=8.0)  # 10 s
    t0 = time.perf_counter()
    simulate(traj, "backstepping", "ard", duration=0.01, metrics_from=0.0)
    first = time.perf_counter() - t0
    # interleaved with the same run at 6 sub-steps per tick (the default minimum before
    # issue 21), so that both see the same machine load; the compiled loop's own time is
    # taken inside the same calls (a timing wrapper around the kernel simulate() calls)
    import ehservo.simulation.api as sim_api

    kernel = sim_api._closed_loop_kernel
    k_times = []

    def timed_kernel(*a):
        t0 = time.perf_counter()
        out = kernel(*a)
        k_times.append(time.perf_counter() - t0)
        return out

    times, times6, loop_times = [], [], []
    sim_api._closed_loop_kernel = timed_kernel
    try:
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            res = simulate(traj, "backstepping", "ard", duration=10.0)
            times.append(time.perf_counter() - t0)
            loop_times.append(k_times[-1])
            t0 = time.perf_counter()
            simulate(traj, "backstepping", "ard", duration=10.0, n_sub=6)
            times6.append(time.perf_counter() - t0)
    finally:
        sim_api._closed_loop_kernel = kernel
    best, best6 = min(times), min(times6)
    around = np.array(times) - np.array(loop_times)
    print(f"first call (compile or cache load): {first:.2f} s")
    print(f"10 s closed loop (numba, at least {res.config['n_sub']} RK4 sub-steps per tick): "
          f"best {best * 1e3:.1f} ms, median {np.median(times) * 1e3:.1f} ms of "
          f"{args.repeat} -> {10.0 / best:.0f}x real time "
          f"(mean |e| {res.metrics['mean_abs_error_m'] * 1e6:.1f} um)")
    print(f"  of which the compiled loop: best {min(loop_times) * 1e3:.2f} ms; the Python "
          f"around it (checks, building the law and the differentiator, reference, noise, "
          f"metrics, result): median {np.median(around) * 1e3:.2f} ms, best "
          f"{around.min() * 1e3:.2f} ms per run")
    print(f"the same with at least 6 sub-steps (the previous default): best "
          f"{best6 * 1e3:.1f} ms -> {10.0 / best6:.0f}x real time; the default is "
          f"{best6 / best:.2f}x faster")
    print("target: >= 1000x real time (<= 10 ms per 10 s run)")
    if args.no_ivp:
        return

    # the same loop in Python with solve_ivp restarted at each tick
    plant = BenchParams()
    law = Backstepping(model=design_params(plant))
    d = ARD(1e-3)
    sens = Sensors(plant, 0, SensorParams())
    n = int(round(args.ivp_seconds / 1e-3))
    noise = sens.noise_block(res.t.size)  # the same draws as simulate(seed=0)
    p_arr = plant.to_array()
    adc = sens.adc_array()
    bits = sens.sp.adc_bits

    def q(x, lo, hi):
        lsb = (hi - lo) / 2**bits
        return lo + min(np.floor((min(max(x, lo), hi) - lo) / lsb + 0.5), 2**bits - 1) * lsb

    x = rest_state(plant, 0.0)
    ys = []
    t0 = time.perf_counter()
    for k in range(n):
        t = k * 1e-3
        ref = traj.evaluate(t)
        ym = q(x[0] + noise[k, 0], *adc[0])
        p1m, p2m = q(x[2] + noise[k, 1], *adc[1]), q(x[3] + noise[k, 2], *adc[2])
        pPm, pTm = q(plant.pP + noise[k, 3], *adc[3]), q(plant.pT + noise[k, 4], *adc[4])
        z = d.step(ym)
        u = law(ref, ym, p1m, p2m, pPm, pTm, z[1], z[2])
        ys.append(x[0])
        sol = solve_ivp(rhs, (t, t + 1e-3), x, args=(u, p_arr), method="RK45", rtol=1e-8,
                        atol=1e-10)
        x = sol.y[:, -1]
    ivp = (time.perf_counter() - t0) * 10.0 / args.ivp_seconds
    d = np.abs(np.array(ys) - res.y[:n])
    res4 = simulate(traj, "backstepping", "ard", duration=args.ivp_seconds + 0.01,
                    n_sub=4 * res.config["n_sub"], metrics_from=0.0)
    d4 = np.abs(np.array(ys) - res4.y[:n])
    print(f"same loop in Python (sensors, ARD step(), control law, solve_ivp RK45 restarted "
          f"each tick, rtol 1e-8): {ivp:.1f} s per 10 s (measured on the first "
          f"{args.ivp_seconds:g} s, scaled) -> the compiled loop is {ivp / best:.0f}x faster; "
          f"max |y_python - y_numba| over that window {d.max() * 1e9:.2f} nm"
          + (f" (first above 1 um at t = {np.argmax(d > 1e-6) * 1e-3:.3f} s)"
             if d.max() > 1e-6 else "")
          + f"; y_python against 4x the sub-steps {d4.max() * 1e9:.2f} nm; the default "
          f"against 4x the sub-steps {np.abs(res.y[:n] - res4.y[:n]).max() * 1e9:.2f} nm")
    print("  (the loop is sensitive where the piston slows into stiction: an ADC code or a "
          "stick/slip outcome flipped by a sub-micron difference, solve_ivp's tolerance "
          "included, sends it onto another branch; benchmarks/bench_plant_accuracy.py "
          "compares the integrator on each run's input)")

    # the compiled loop releases the GIL: simulate() calls in threads run in parallel
    import os
    from concurrent.futures import ThreadPoolExecutor

    n_threads = os.cpu_count() or 1

    def batch(seeds):
        for s in seeds:
            simulate(traj, "backstepping", "ard", duration=10.0, seed=s)

    seeds = list(range(8 * n_threads))
    t0 = time.perf_counter()
    batch(seeds)
    t_serial = time.perf_counter() - t0
    with ThreadPoolExecutor(n_threads) as ex:
        t0 = time.perf_counter()
        list(ex.map(batch, [seeds[i::n_threads] for i in range(n_threads)]))
        t_threads = time.perf_counter() - t0
    print(f"{len(seeds)} runs in {n_threads} threads: {t_threads:.2f} s against {t_serial:.2f} s "
          f"in one -> {t_serial / t_threads:.2f}x (the loop is compiled with nogil; the Python "
          f"around it, {np.median(around) / np.median(times):.0%} of a run above, holds the "
          "GIL)")


if __name__ == "__main__":
    main()

"""The 95 % intervals of ehservo.identify.fit contain the truth about 95 % of the time (issue
19), on a synthetic problem whose answer is known exactly.

One closed-loop run of a short identification plan on a bench off its datasheet values gives
the true position and pressures and the logged valve input; logs are made from them with
fresh white sensor noise (3x the default bounds, uniform as the simulator's sensors), so every
log has the same input and trajectory and differs only by its noise. Each log is fitted; the
estimator sees only the log's columns. With honest intervals about 95 % of the (parameter,
log) pairs have the truth inside, and the squared standardised errors average about 1.
The old intervals (least-squares Jacobian, windows started from the smoothed measured state)
covered 20-70 % per parameter on the acceptance benches (benchmarks/identify_acceptance.py).
"""

import numpy as np
import pytest

from ehservo.identify import FITTABLE, experiment, fit
from ehservo.plant import BenchParams, SensorParams
from ehservo.simulation import simulate


@pytest.mark.slow
def test_intervals_cover_the_truth_on_noise_only_replicates():
    known = BenchParams.typical_bench()
    true = known.replace(beta=1.15 * known.beta, R=0.9 * known.R,
                         null_bias=1.2 * known.null_bias, K_c0=1.25 * known.K_c0,
                         F_C=1.2 * known.F_C, F_S=0.9 * known.F_S, b=1.1 * known.b)
    plan = experiment(known, n_speeds=2, n_holds=2, hold_time=0.5, chirp_time=4.0)
    run = simulate(plan, "desired_compensation", "ard", plant_params=true, seed=0,
                   sensor_params=SensorParams(y_noise=30e-6, p_acc=0.003))
    n = run.t.size
    rng = np.random.default_rng(7)
    z = []
    for _ in range(6):
        log = {"t": run.t, "u": run.u, "y": run.y + rng.uniform(-30e-6, 30e-6, n),
               "p1": run.p1 + rng.uniform(-3e4, 3e4, n),
               "p2": run.p2 + rng.uniform(-3e4, 3e4, n)}
        res = fit(log, known)
        for k in FITTABLE:
            lo, hi = res.intervals[k]
            z.append((res.estimates[k] - getattr(true, k)) / ((hi - lo) / (2 * 1.96)))
    z = np.asarray(z)
    coverage = float(np.mean(np.abs(z) <= 1.96))
    # 42 intervals: at a true 95 %, fewer than 85 % inside has a probability below 1 %
    assert coverage >= 0.85, (coverage, z.round(2))
    # neither too narrow (mean z^2 >> 1) nor inflated (<< 1)
    assert 0.3 < float(np.mean(z * z)) < 2.0, z.round(2)

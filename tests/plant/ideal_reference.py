"""Digests of today's (pre-imperfection) plant and closed loop, for the bit-identity test.

Run ``python tests/plant/ideal_reference.py --write`` only to regenerate
``data/ideal_reference.json`` from a checkout whose numerics are the reference. It was written
from commit 7175266, before the bench imperfections were added, and rewritten once when the
friction's tanh went to one ``exp`` and the plant's divisions by M, v_s, v_tanh to reciprocals
(issue 12, a rounding-level change: against 7175266's arrays of these runs, at most 2.4e-17 m
in y, 8.5e-16 m/s in v and 7.5e-9 Pa in the pressures), and rewritten again when the
integrator started doubling the sub-steps of a tick that crosses the friction's steep zone
(issue 21 item 2, ``tick_substeps``; tests/CHANGELOG.md: against f94c22c's arrays of these runs
at most 1.6e-8 m in y and 3.6e-5 relative in the pressures); the test
``test_bench_imperfections.py::test_ideal_preset_bit_identical`` recomputes the same runs.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import numpy as np

REF = Path(__file__).with_name("data") / "ideal_reference.json"


def _digest(a):
    return hashlib.sha256(np.ascontiguousarray(a, dtype=np.float64).tobytes()).hexdigest()


def runs(params=None):
    """name -> float64 array of the reference runs on ``params`` (None: default bench)."""
    from ehservo.plant import integrate, rest_state
    from ehservo.simulation import simulate
    from ehservo.trajectories import HoldMoveHold

    out = {}
    k = np.arange(400)
    u = 0.3 * np.sin(2 * np.pi * k / 200.0) + 0.05 * np.sign(np.sin(2 * np.pi * k / 37.0))
    # 20 sub-steps: the reference was written when that was the default (now
    # DEFAULT_SUBSTEPS = 6); the stability bound and the subnormal flush leave it unchanged
    out["open_loop"] = integrate(rest_state(params, 0.01), u, n_sub=20, params=params)
    tr = HoldMoveHold(0.05, 0.3, hold_before=0.1, hold_after=0.3, start=-0.025)
    for ctrl in ("linear", "backstepping"):
        for diff in ("ard", "exact"):
            r = simulate(tr, ctrl, diff, seed=3, plant_params=params, metrics_from=0.05,
                         n_sub=20)
            out[f"{ctrl}-{diff}"] = np.column_stack(
                [r.y, r.v, r.a, r.p1, r.p2, r.y_meas, r.v_hat, r.a_hat, r.u])
    return out


def digests(params=None):
    return {k: _digest(v) for k, v in runs(params).items()}


if __name__ == "__main__":
    if "--write" in sys.argv:
        REF.parent.mkdir(exist_ok=True)
        REF.write_text(json.dumps(digests(), indent=1) + "\n")
    print(json.dumps(digests(), indent=1))

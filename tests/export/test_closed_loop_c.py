"""The exported ARD and backstepping law in the closed loop, in place of the numba kernels.

A Python-level copy of :func:`ehservo.simulation.loop.closed_loop` (same sensors and noise
draws, the plant's ``rhs_scalar`` and ``advance``) calls the C ARD and the C law through
ctypes; over 1 s it must give simulate()'s trajectory.
"""

from __future__ import annotations

import numpy as np
import pytest
from cexport_helpers import REL_TOL, rel_diff

from ehservo import simulate
from ehservo.control import Backstepping, design_params
from ehservo.export import CDifferentiator, CLaw
from ehservo.plant import BenchParams, SensorParams, Sensors, advance, rest_state, rhs_scalar
from ehservo.plant.hydraulics import spool_play
from ehservo.plant.integrate import DEFAULT_SUBSTEPS
from ehservo.plant.sensors import adc_quantise as _adc
from ehservo.simulation._kernels import REC_COLUMNS
from ehservo.trajectories import HoldMoveHold, Sine

DT = 1e-3


def c_closed_loop(traj, ard_c, law_c, seed, duration, plant=None, delay=False):
    """The loop of simulation/loop.py with the C differentiator and law."""
    plant = BenchParams() if plant is None else plant
    n = int(round(duration / DT)) + 1
    t = np.arange(n) * DT
    ref = np.column_stack(traj.evaluate(t))
    sensors = Sensors(plant, seed, SensorParams())
    noise = sensors.noise_block(n)
    adc = sensors.adc_array()
    bits = float(sensors.sp.adc_bits)
    p = plant.to_array()
    x = rest_state(plant, float(ref[0, 0]))
    rec = np.full((n, len(REC_COLUMNS)), np.nan)
    u_prev = 0.0
    w_play = 0.0
    for k in range(n):
        y, v, p1, p2 = x[0], x[1], x[2], x[3]
        a = rhs_scalar(x[0], x[1], x[2], x[3], x[4], x[5], u_prev, p)[1]
        ym = _adc(y + noise[k, 0], adc[0, 0], adc[0, 1], bits)
        p1m = _adc(p1 + noise[k, 1], adc[1, 0], adc[1, 1], bits)
        p2m = _adc(p2 + noise[k, 2], adc[2, 0], adc[2, 1], bits)
        pPm = _adc(plant.pP + noise[k, 3], adc[3, 0], adc[3, 1], bits)
        pTm = _adc(plant.pT + noise[k, 4], adc[4, 0], adc[4, 1], bits)
        z = ard_c.step_into(ym)
        uk = law_c.u(ref[k, 0], ref[k, 1], ref[k, 2], ref[k, 3], ym, z[1], z[2], p1m, p2m,
                     pPm, pTm)
        u_apply = u_prev if delay else uk
        rec[k] = (y, v, a, p1, p2, ym, p1m, p2m, z[0], z[1], z[2], u_apply)
        w_play = spool_play(u_apply, w_play, p)  # the valve's play (identity when ideal)
        advance(x, w_play, DT, DEFAULT_SUBSTEPS, p)
        u_prev = uk
    return rec


@pytest.mark.parametrize("traj", [Sine(0.05, 0.5), HoldMoveHold(0.05, 0.4, hold_before=0.3)],
                         ids=["sine", "move"])
def test_exported_ard_and_backstepping_reproduce_simulate(traj, built):
    lib_d, res_d = built("ard", shared=True, method="ard", dt=DT)
    lib_u, res_u = built("backstepping", shared=True, controller="backstepping")
    ard_c = CDifferentiator(lib_d, res_d.name, res_d.n_out)
    law_c = CLaw(lib_u, res_u.name)
    rec = c_closed_loop(traj, ard_c, law_c, seed=11, duration=1.0)
    r = simulate(traj, Backstepping(), "ard", duration=1.0, seed=11, metrics_from=0.5)
    py = np.column_stack([getattr(r, name) for name in REC_COLUMNS])
    assert py.shape == rec.shape
    d = rel_diff(rec, py)
    assert np.all(d <= REL_TOL), dict(zip(REC_COLUMNS, d, strict=True))
    # the loop did something: it tracked the reference
    assert np.abs(r.y - r.y_ref)[500:].max() < 2e-3
    assert np.abs(r.u).max() > 0.01


def test_typical_bench_with_bias_play_and_centre_leakage(built):
    """The bench with a valve null bias, input play and centre leakage (the controller's
    design model keeps the leakage, design_params strips bias and play)."""
    plant = BenchParams.typical_bench()
    law = Backstepping(model=design_params(plant))
    assert law.model.K_c0 > 0.0 and plant.hysteresis > 0.0 and plant.null_bias != 0.0
    lib_d, res_d = built("ard", shared=True, method="ard", dt=DT)
    lib_u, res_u = built("backstepping_typical", shared=True, controller=law)
    tr = HoldMoveHold(0.05, 0.4, hold_before=0.3)
    rec = c_closed_loop(tr, CDifferentiator(lib_d, "ard", 3), CLaw(lib_u, "backstepping"),
                        seed=5, duration=1.0, plant=plant)
    r = simulate(tr, law, "ard", duration=1.0, seed=5, metrics_from=0.5, plant_params=plant)
    py = np.column_stack([getattr(r, name) for name in REC_COLUMNS])
    d = rel_diff(rec, py)
    assert np.all(d <= REL_TOL), dict(zip(REC_COLUMNS, d, strict=True))


def test_exported_desired_compensation_in_the_loop(built):
    """The third law, exported, in the loop with the exported ARD: simulate()'s trajectory."""
    from ehservo.control import DesiredCompensation

    lib_d, res_d = built("ard", shared=True, method="ard", dt=DT)
    lib_u, res_u = built("desired_compensation", shared=True,
                         controller="desired_compensation")
    tr = Sine(0.05, 0.5)
    rec = c_closed_loop(tr, CDifferentiator(lib_d, "ard", 3),
                        CLaw(lib_u, "desired_compensation"), seed=3, duration=1.0)
    r = simulate(tr, DesiredCompensation(), "ard", duration=1.0, seed=3, metrics_from=0.5)
    py = np.column_stack([getattr(r, name) for name in REC_COLUMNS])
    d = rel_diff(rec, py)
    assert np.all(d <= REL_TOL), dict(zip(REC_COLUMNS, d, strict=True))

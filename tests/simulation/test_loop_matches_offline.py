"""Every method with a compiled closed-loop kernel computes, inside the loop, exactly what its
offline ``run()`` computes on the recorded measured position: bit for bit, for each name in
``method_names(loop=True)`` (a method registered later is covered without editing this file,
as long as it builds with the options below)."""

import numpy as np
import pytest

from ehservo import simulate
from ehservo.differentiators import get_method, method_names
from ehservo.trajectories import Sine

DT = 1e-3  # [s]
# options a method needs to be built at all (a bound on |y'''| [m/s^3]; Kalman noise levels)
NEEDED = {"L": 50.0, "q": 1e2, "r": 3.5e-11}
TRAJ = Sine(0.05, 0.5, duration=1.5)


def _build(name):
    info = get_method(name)
    opts = {k: v for k, v in NEEDED.items()
            if (k == "L" and info.needs_L) or (k != "L" and k in info.options)}
    return info.build(DT, 2, **opts)


@pytest.mark.parametrize("name", method_names(loop=True))
def test_compiled_loop_equals_offline_run(name):
    r = simulate(TRAJ, "desired_compensation", _build(name), seed=4)
    assert not r.metrics["diverged"]
    z = _build(name).run(r.y_meas)  # a fresh object: the loop did not use this one's state
    np.testing.assert_array_equal(z[:, 0], r.y_hat)
    np.testing.assert_array_equal(z[:, 1], r.v_hat)
    np.testing.assert_array_equal(z[:, 2], r.a_hat)


def test_every_loop_method_is_covered():
    """Levant is among them (its loop branch was never compared with Levant.run before)."""
    names = method_names(loop=True)
    assert {"ard", "levant", "central"} <= set(names)

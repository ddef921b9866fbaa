"""The method and controller registries: one entry is seen by every reader (differentiate,
make_differentiator, simulate, the CLI choices, the comparison) and refused cleanly where it
cannot go."""

import numpy as np
import pytest
from click.testing import CliRunner

from ehservo.cli import main
from ehservo.control import LinearStateFeedback, controller_names, get_controller, linear_u
from ehservo.differentiators import (
    CentralDifference,
    Differentiator,
    differentiate,
    get_method,
    make_differentiator,
    method_names,
)
from ehservo.simulation import simulate
from ehservo.trajectories import HoldMoveHold

DT = 1e-3
central_step = get_method("central").loop_kind


def _backward_step(state, xk, params, out):
    """Toy method: backward difference v[k] = (x[k] - x[k-1]) / dt (plain Python kernel)."""
    if state[0] == 0.0:
        state[0], state[1] = 1.0, xk
    out[0] = xk
    out[1] = (xk - state[1]) / params[0]
    state[1] = xk


def _backward_run(x, state, params, out):
    row = np.empty(2)
    for k in range(x.shape[0]):
        _backward_step(state, x[k], params, row)
        out[k] = row


class Backward(Differentiator):
    """Backward difference, order 1 (a toy for the registry tests)."""

    order = 1
    _state_size = 2
    _step_kernel = staticmethod(_backward_step)
    _run_kernel = staticmethod(_backward_run)

    def __init__(self, dt, gain=1.0):
        super().__init__(dt)
        self.gain = gain
        self._params = np.array([self.dt])


def test_builtin_entries():
    assert method_names() == ["ard", "central", "levant", "super_twisting", "kalman", "auto"]
    assert method_names(loop=True) == ["ard", "central", "levant", "kalman", "auto"]
    assert get_method("Super-Twisting").name == "super_twisting"
    assert get_method("classic").name == "central"
    assert get_method("levant").needs_L and not get_method("ard").needs_L
    assert get_method("ard").max_order == 2 and get_method("levant").max_order is None
    assert "adaptation" in get_method("ard").options
    assert controller_names() == ["backstepping", "desired_compensation", "adaptive_robust",
                                  "linear", "servo"]
    assert get_controller("linear").cls is LinearStateFeedback
    assert get_controller("desired-compensation").options == ("c1", "c2", "c3", "gamma1",
                                                             "eps_g", "k_i", "u_i_max")
    assert get_controller("backstepping").options == ("c1", "c2", "c3", "eps_g")


def test_unknown_names_get_a_hint_and_the_choices():
    with pytest.raises(ValueError, match=r"did you mean 'levant'\?.*choose from \['ard'"):
        get_method("levnt")
    with pytest.raises(ValueError, match=r"did you mean 'linear'\?.*backstepping"):
        get_controller("linaer")


def test_names_are_unique(method_registry, controller_registry):
    with pytest.raises(ValueError, match="'classic' is already registered"):
        method_registry.register_method("Classic", CentralDifference)
    with pytest.raises(ValueError, match="'linear' is already registered"):
        controller_registry.register_controller("linear", LinearStateFeedback)


def test_toy_method_is_seen_everywhere(method_registry, tmp_path):
    info = method_registry.register_method("Backward", Backward, aliases=("bd",), max_order=1)
    assert info.name == "backward" and info.options == ("gain",)
    assert info.summary.startswith("Backward difference")
    assert "backward" in method_names()
    x = 2.0 * np.arange(50) * DT  # f' = 2
    z = differentiate(x, DT, method="BD", order=1)
    np.testing.assert_allclose(z[1:, 1], 2.0)
    assert isinstance(make_differentiator("backward", DT, 1, gain=3.0), Backward)
    with pytest.raises(ValueError, match="up to order 1"):
        differentiate(x, DT, method="backward", order=2)
    # the CLI: offered in --help, accepted by --method, run by --compare
    src = tmp_path / "in.csv"
    src.write_text("pos\n" + "\n".join(f"{v:.9g}" for v in x) + "\n")
    r = CliRunner().invoke(main, ["diff", "--help"])
    assert "backward" in r.output
    r = CliRunner().invoke(main, ["diff", str(src), "-c", "pos", "--dt", "1e-3", "-m", "bd",
                                   "--order", "1"])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(main, ["diff", str(src), "-c", "pos", "--dt", "1e-3", "--compare"])
    assert r.exit_code == 0, r.output
    assert "│ backward" in r.output
    # not offered to the closed loop (no compiled kernel), and refused by simulate naming it
    r = CliRunner().invoke(main, ["run", "--help"])
    assert "backward" not in r.output
    with pytest.raises(ValueError, match="'backward' has no compiled closed-loop kernel"):
        simulate(HoldMoveHold(0.01, 0.5, hold_before=0.5, hold_after=0.6), "linear", "backward")
    method_registry.unregister_method("bd")
    assert "backward" not in method_names()


def test_toy_method_with_a_wired_kernel_runs_in_the_loop(method_registry):
    class Central2(CentralDifference):
        """Central difference registered under a second name."""

    traj = HoldMoveHold(0.01, 0.5, hold_before=0.5, hold_after=0.6)
    method_registry.register_method("central_copy", Central2, max_order=2,
                                    loop_kind=central_step)
    assert "central_copy" in method_names(loop=True)
    a = simulate(traj, "linear", "central_copy", duration=1.5)
    b = simulate(traj, "linear", "central", duration=1.5)
    np.testing.assert_array_equal(a.y, b.y)

    def unwired_step(state, xk, params, out):  # a kernel with no branch in the dispatcher
        central_step(state, xk, params, out)

    method_registry.register_method("central_unwired", type("C3", (CentralDifference,), {}),
                                    max_order=2, loop_kind=unwired_step)
    with pytest.raises(ValueError, match="'central_unwired': its step kernel is not wired"):
        simulate(traj, "linear", "central_unwired", duration=1.5)


def test_toy_controller_is_seen_by_simulate_and_the_cli(controller_registry):
    traj = HoldMoveHold(0.01, 0.5, hold_before=0.5, hold_after=0.6)

    def stiff(model, w_c=80.0):
        return LinearStateFeedback.design(model, poles=None, mode="tracking")

    controller_registry.register_controller("linear-tracking", LinearStateFeedback,
                                            builder=stiff, loop_kind=linear_u)
    assert "linear_tracking" in controller_names()
    assert get_controller("linear_tracking").options == ("w_c",)
    a = simulate(traj, "linear_tracking", "central", duration=1.5)
    b = simulate(traj, "linear", "central", duration=1.5,
                 controller_options={"mode": "tracking"})
    np.testing.assert_array_equal(a.u, b.u)
    assert a.config["controller"]["law"] == "linear_tracking"
    r = CliRunner().invoke(main, ["run", "--help"])
    assert "linear_tracking" in r.output

    def new_law(yd, vd, ad, jd, y, v, a, p1, p2, pP, pT, gains, pm):
        return 0.0

    controller_registry.register_controller("zero", LinearStateFeedback, builder=stiff,
                                            loop_kind=new_law)
    with pytest.raises(ValueError, match="'zero': its law kernel is not wired"):
        simulate(traj, "zero", "central", duration=1.5)
    controller_registry.register_controller("nolaw", LinearStateFeedback, builder=stiff)
    with pytest.raises(ValueError, match="'nolaw' has no compiled law kernel"):
        simulate(traj, "nolaw", "central", duration=1.5)

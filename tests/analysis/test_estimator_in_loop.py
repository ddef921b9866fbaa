"""``error_sensitivity(differentiator=...)``: the estimator inside the sampled loop (issue 20,
item 4)."""

import numpy as np
import pytest

from ehservo.analysis import error_sensitivity, law_gains, loop_safe_members
from ehservo.analysis.sensitivity import _open_loop, _zoh
from ehservo.differentiators import AutoKalman, CentralDifference, KalmanDifferentiator
from ehservo.plant import BenchParams
from ehservo.simulation import simulate
from ehservo.trajectories import HoldMoveHold

DT = 1e-3


def _radius(sys):
    return float(np.max(np.abs(sys.poles())))


def _hand_loop(law, y0, make_diff, noise):
    """The linearised sampled loop iterated by hand with the real (compiled) estimator's
    step(): x_(k+1) = Phi x_k + Gam u_k, u_k from the law's slopes fed y + n_y and the
    estimates + (n_v, n_a). Returns e_k = y_k (deviation)."""
    plant = BenchParams()
    g, A, B, _, Kx, _ = _open_loop(law, y0, None, plant, False)
    Phi, Gam = _zoh(A, B, DT)
    Kp = Kx.copy()
    Kp[:3] -= [g["y"], g["v"], g["a"]]
    d = make_diff()
    x = np.zeros(5)
    out = []
    for nv, na, ny in noise:
        out.append(x[0])
        ym = x[0] + ny
        z = d.step(ym)
        u = Kp @ x + g["y"] * ym + g["v"] * (z[1] + nv) + g["a"] * (z[2] + na)
        x = Phi @ x + Gam[:, 0] * u
    return np.array(out)


def _steady_kalman():
    """A bank filter past its diffuse start (steady gain from the first step on)."""
    k = AutoKalman(DT).bank_filter(19)
    st = k.run(np.zeros(k.n_diffuse + 5), return_state=True)[1]
    k._state[:] = st
    return k


@pytest.mark.parametrize("law", ["desired_compensation", "backstepping"])
@pytest.mark.parametrize("make_diff", [lambda: CentralDifference(DT, order=2), _steady_kalman],
                         ids=["central", "kalman"])
def test_state_space_equals_the_loop_run_by_hand(law, make_diff):
    """Same inputs (random n_v, n_a, n_y), same position error from the state space and
    from the estimator's own step() in a hand-written loop, to rounding."""
    import control

    rng = np.random.default_rng(0)
    n = 400
    noise = np.column_stack([1e-3 * rng.standard_normal(n), 0.1 * rng.standard_normal(n),
                             1e-5 * rng.standard_normal(n)])
    noise[0, 2] = 0.0  # the first sample sets the central scheme's history: start at 0
    sys = error_sensitivity(law, 0.02, differentiator=make_diff())
    e_ss = np.asarray(control.forced_response(sys, T=np.arange(n) * DT, U=noise.T).outputs)
    e_hand = _hand_loop(law, 0.02, make_diff, noise)
    scale = np.abs(e_hand).max()
    assert scale > 0 and np.abs(e_ss.ravel() - e_hand).max() < 1e-9 * scale


def test_known_destabilising_estimators():
    """Predicted by the poles, confirmed in the (nonlinear) simulation at a hold:
    eq. (22) + eq. (23) is unstable (the report's "with the classic scheme the loop
    diverged"); eq. (16) + the fastest order-5 filter of the auto bank is unstable (1.018),
    + the fastest order-4 one stable (0.996)."""
    assert _radius(error_sensitivity("linear", 0.0)) < 1.0
    assert _radius(error_sensitivity("linear", 0.0, differentiator="central")) > 1.0
    bank = AutoKalman(DT)
    f19, f44 = bank.bank_filter(19), bank.bank_filter(44)
    r19 = _radius(error_sensitivity("backstepping", 0.0, differentiator=f19))
    r44 = _radius(error_sensitivity("backstepping", 0.0, differentiator=f44))
    assert r19 < 1.0 < r44
    hold = HoldMoveHold(1e-9, 0.5, hold_before=1.0, hold_after=1.0)
    e19 = simulate(hold, "backstepping", f19).metrics["max_abs_error_whole_m"]
    e44 = simulate(hold, "backstepping", f44).metrics["max_abs_error_whole_m"]
    assert e19 < 0.5e-3 and e44 > 2e-3, (e19, e44)   # measured 0.16 mm and 2.8 mm


def test_loop_safe_members():
    """Eq. (16) (50, 700, 700) tolerates only the slowest filters and the fastest of order
    4; desired compensation and the linear law every filter."""
    bank = AutoKalman(DT)
    ys = (-0.05, 0.0, 0.05)
    m, radii = loop_safe_members("backstepping", bank, ys)
    assert m == (0, 1, 2, 3, 19, 20, 21, 22, 23), m
    assert radii.max() > 1.02
    for law in ("desired_compensation", "linear"):
        assert loop_safe_members(law, bank, ys)[0] == tuple(range(bank.bank_size))
    # the radii are those of error_sensitivity with the filter alone inside
    assert radii[44] == pytest.approx(max(
        _radius(error_sensitivity("backstepping", y, differentiator=bank.bank_filter(44)))
        for y in ys), rel=1e-9)


def test_bad_differentiators_are_refused():
    with pytest.raises(ValueError, match="sampled"):
        error_sensitivity("backstepping", 0.0, dt=None, differentiator="central")
    with pytest.raises(ValueError, match="only 'central'"):
        error_sensitivity("backstepping", 0.0, differentiator="ard")
    with pytest.raises(TypeError, match="nonlinear"):
        from ehservo.differentiators import ARD
        error_sensitivity("backstepping", 0.0, differentiator=ARD(DT))
    with pytest.raises(ValueError, match="dt"):
        error_sensitivity("backstepping", 0.0,
                          differentiator=KalmanDifferentiator(2e-3, 4, q=1.0, r=1.0))
    assert law_gains("backstepping", 0.0)["v"] != 0.0


@pytest.mark.parametrize("law, make_diff, stable", [
    ("desired_compensation", lambda: "central", True),
    ("backstepping", lambda: AutoKalman(DT).bank_filter(19), True),
    ("backstepping", lambda: AutoKalman(DT).bank_filter(44), False),
    ("linear", lambda: "central", False)], ids=["dc-central", "16-f19", "16-f44", "22-central"])
def test_margins_with_the_estimator_inside(law, make_diff, stable):
    """margins(differentiator=...) closes the loop through the same estimator blocks: its
    largest pole radius is error_sensitivity's; eq. (16) with filter 44 and eq. (22) with
    eq. (23) are unstable (radius > 1) although stable with the true v and a; the stable
    cases have a positive gain margin."""
    from ehservo.analysis import margins

    d = make_diff()
    m = margins(law, 0.0, differentiator=d)
    r = _radius(error_sensitivity(law, 0.0, differentiator=d))
    assert m["pole_radius"] == pytest.approx(r, rel=1e-9)
    assert (m["pole_radius"] < 1.0) == stable, m
    if stable:
        assert m["gain_margin_db"] > 0.0, m
    assert margins(law, 0.0)["pole_radius"] < 1.0
    if law == "backstepping" and not stable:  # the docstring's example: +1.77 dB, unstable
        assert m["gain_margin_db"] == pytest.approx(1.768, abs=1e-3)


def test_margins_estimator_gain_margin_puts_a_pole_on_the_circle():
    """With the stable filter 19 inside eq. (16): scaling the loop by the gain margin puts a
    closed-loop pole on the unit circle; one sample of delay is accepted too."""
    from ehservo.analysis import margins
    from ehservo.analysis.margins import _loop

    f19 = AutoKalman(DT).bank_filter(19)
    m = margins("backstepping", 0.0, differentiator=f19)
    k = 10 ** (m["gain_margin_db"] / 20)
    Ao, Bo, Co = _loop("backstepping", 0.0, BenchParams(), None, 0, DT, None, False, f19)
    assert Ao.shape[0] == 5 + f19.n_states
    r = float(np.max(np.abs(np.linalg.eigvals(Ao - k * np.outer(Bo, Co)))))
    assert r == pytest.approx(1.0, abs=1e-7)
    assert np.isfinite(margins("backstepping", 0.0, delay=1, differentiator=f19)["pole_radius"])
    with pytest.raises(ValueError, match="only 'central'"):
        margins("backstepping", 0.0, differentiator="ard")

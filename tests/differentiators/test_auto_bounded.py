"""``auto`` bounded whatever the input (issue 20, item 1).

The bound of the issue: finite everywhere, peak |v_hat| never above the larger of 1.5x the
ARD's peak |v_hat| on the same signal and 5 ptp(x) / dt (a jump over the signal's whole range,
five times over, in one sample). Before the fix a 1 mm step with +-10 um noise gave
1.3e8 m/s (the bank's rejection/re-initialisation loop, :mod:`ehservo.differentiators.auto`
item 6).

Recovery after a noisy step is measured against "its steady error": the largest |v_hat| the
fastest filter of the bank gives on the same noise alone (the noisiest steady estimate any
member of the bank, hence the blend, can give), from 0.5 s on.
"""

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from ehservo.differentiators import ARD, AutoKalman, KalmanDifferentiator

DT = 1e-3
T = np.arange(0.0, 4.0, DT)
#: no shrinking: a failing example is printed as drawn (shrinking one took minutes)
_NO_SHRINK = (Phase.explicit, Phase.reuse, Phase.generate)


def _bound(x, z_ard):
    return max(1.5 * np.abs(z_ard[:, 1]).max(), 5.0 * np.ptp(x) / DT)


def _fastest_steady_error(noise):
    """max |v_hat| of the bank's fastest filter (each order) on ``noise`` alone, t >= 0.5 s."""
    d = AutoKalman(DT)
    out = 0.0
    for n in (4, 5):
        rho = d.rhos[n][-1]
        k = KalmanDifferentiator(DT, n, q=rho / DT ** (2 * n - 1), r=1.0)
        out = max(out, float(np.abs(k.run(noise)[500:, 1]).max()))
    return out


@pytest.mark.parametrize("noisy", [True, False])
@pytest.mark.parametrize("ts", [0.3, 1.0, 2.5])
@pytest.mark.parametrize("h", [1e-4, 1e-3, 1e-2])
def test_step_is_bounded_and_recovers(h, ts, noisy):
    """The issue's step cases (before the fix: 4.1e7 m/s for 1 mm with noise, 347 m/s for a
    noise-free 0.1 mm step at 1 s). Measured after it, noisy: peak 0.05-1.8 m/s (bound
    0.6-50 m/s), back within the steady error in 9-15 ms with the bank's restart after a jump
    (16-94 ms without it; the bank's fastest order-4 filter alone needs 16-59 ms, the ARD
    12-412 ms); noise-free: peak 0.003-0.027 h / dt, at rounding level (< 1e-9 h / dt) 0.5 s
    after the step."""
    rng = np.random.default_rng(int(1e4 * h) + int(10 * ts))
    noise = rng.uniform(-1e-5, 1e-5, T.size) if noisy else np.zeros(T.size)
    x = h * (T >= ts) + noise
    z = AutoKalman(DT).run(x)
    assert np.all(np.isfinite(z))
    peak = np.abs(z[:, 1]).max()
    assert peak <= _bound(x, ARD(DT).run(x)), peak
    k = int(round(ts / DT))
    if noisy:
        late = np.nonzero(np.abs(z[k:, 1]) > _fastest_steady_error(noise))[0]
        assert late.size == 0 or late.max() < 50, late.max()
    else:
        assert np.abs(z[k + 500:, 1]).max() < 1e-9 * h / DT


@st.composite
def piecewise(draw):
    """A random piecewise signal [m] of 1-3 s at 1 kHz: holds, steps, ramps, sines, single-
    sample spikes, plateaus at a sensor limit (clipping), noise that switches level."""
    n_seg = draw(st.integers(1, 6))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    parts, level = [], 0.0
    scale = 10.0 ** draw(st.floats(-5.0, -1.0))          # signal scale [m]
    for _ in range(n_seg):
        kind = draw(st.sampled_from(["hold", "step", "ramp", "sine", "spike", "clip"]))
        n = draw(st.integers(50, 600))
        tt = np.arange(n) * DT
        # magnitudes within 2 decades of the scale: the bank refuses variations below
        # 1e-130 (its documented range), which a float in [-1, 1] can reach
        amp = scale * draw(st.sampled_from([-1.0, 1.0])) * draw(st.floats(0.01, 1.0))
        if kind == "hold":
            seg = np.full(n, level)
        elif kind == "step":
            level += amp
            seg = np.full(n, level)
        elif kind == "ramp":
            seg = level + amp * tt / tt[-1]
            level = seg[-1]
        elif kind == "sine":
            f = draw(st.floats(0.1, 20.0))
            seg = level + amp * np.sin(2 * np.pi * f * tt)
            level = seg[-1]
        elif kind == "spike":
            seg = np.full(n, level)
            seg[draw(st.integers(0, n - 1))] += amp
        else:  # a ramp that runs into a sensor limit and sits there
            seg = np.minimum(level + abs(amp) * 3 * tt / tt[-1], level + abs(amp))
            level = seg[-1]
        noise = draw(st.sampled_from([0.0, 1e-7, 1e-6, 1e-5, 1e-4]))
        parts.append(seg + rng.uniform(-noise, noise, n))
    return np.concatenate(parts)


@settings(max_examples=200, deadline=None, derandomize=True, phases=_NO_SHRINK,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(x=piecewise())
def test_bounded_on_random_piecewise_signals(x):
    z = AutoKalman(DT).run(x)
    assert np.all(np.isfinite(z))
    if np.ptp(x) > 0.0:
        assert np.abs(z[:, 1]).max() <= _bound(x, ARD(DT).run(x))


@settings(max_examples=60, deadline=None, derandomize=True, phases=_NO_SHRINK)
@given(h=st.floats(-3.0, 0.0), sign=st.sampled_from([-1.0, 1.0]),
       noise_exp=st.floats(-6.0, -4.0), ts=st.floats(0.3, 2.0),
       before=st.sampled_from(["hold", "sine"]), seed=st.integers(0, 2**16))
def test_recovers_after_a_random_noisy_step(h, sign, noise_exp, ts, before, seed):
    """A step of up to 1000 noise bounds after a hold or a slow small sine: bounded, and back
    within the fastest filter's steady error within 50 ms (the issue's target). Measured in
    1000 further random draws of this test's distribution: worst 44 ms (a step of 8 noise
    bounds, too small for the bank's restart after a jump; above 10 noise bounds worst 21 ms),
    before the restart worst 199 ms. For 1000 noise bounds (360 cases: 10 seeds, steps at
    0.3, 0.5, 1 s, both beginnings, both signs, 3 noise levels): median 10 ms, worst 18 ms
    (before: median 80 ms, worst 221 ms)."""
    rng = np.random.default_rng(seed)
    nb = 10.0 ** noise_exp
    height = sign * nb * 10.0 ** (3.0 * (h + 1.0))
    noise = rng.uniform(-nb, nb, T.size)
    k = int(round(ts / DT))
    base = np.zeros(T.size)
    if before == "sine":
        base[:k] = 2 * nb * np.sin(2 * np.pi * 0.5 * T[:k])
    x = base + height * (T >= ts) + noise
    z = AutoKalman(DT).run(x)
    assert np.all(np.isfinite(z))
    assert np.abs(z[:, 1]).max() <= _bound(x, ARD(DT).run(x))
    late = np.nonzero(np.abs(z[k:, 1]) > _fastest_steady_error(noise))[0]
    assert late.size == 0 or late.max() < 50, late.max()

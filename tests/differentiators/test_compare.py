"""The ground-truth-free judges, the generic method builder and :func:`compare`."""

from __future__ import annotations

import numpy as np
import pytest

from ehservo.differentiators import CentralDifference, Comparison, compare, judges, method_names
from ehservo.differentiators.comparison import (
    MethodRun,
    MethodUnavailable,
    build_for_signal,
    run_method,
)

DT = 1e-3


def smooth(n=1000):
    t = np.arange(n) * DT
    return t, np.sin(2 * np.pi * 3 * t) + 0.5 * np.sin(2 * np.pi * 7 * t)


@pytest.mark.parametrize("shift", [0, 1, 4, -3])
def test_lag_of_a_shifted_copy(shift):
    rng = np.random.default_rng(0)
    r = rng.standard_normal(800)
    lag, rho = judges.lag_match(np.roll(r, shift)[20:-20], r[20:-20], 30)
    assert lag == pytest.approx(shift, abs=0.05) and rho > 0.95


def test_lag_is_unbiased_by_noise_and_long_pulses():
    t, x = smooth()
    ref = judges.savgol_reference(x, DT, 31)
    z = CentralDifference(DT).run(x + np.random.default_rng(1).uniform(-1e-3, 1e-3, x.size))
    assert judges.xcorr_lag(z[:, 1], ref[:, 1], 100, trim=15) == pytest.approx(1.0, abs=0.1)
    assert judges.xcorr_lag(z[:, 2], ref[:, 2], 100, trim=15) == pytest.approx(2.0, abs=0.2)
    assert np.isnan(judges.xcorr_lag(z[:, 1], np.ones_like(t), 10))


def test_reference_derivatives_and_L():
    t = np.arange(400) * DT
    x = 5.0 * t**3  # f''' = 30 U/s^3
    ref = judges.savgol_reference(x, DT, 21)
    np.testing.assert_allclose(ref[:, 1], 15 * t**2, atol=1e-9)
    np.testing.assert_allclose(ref[:, 3], 30.0, rtol=1e-6)
    assert judges.estimate_L(ref, 2) == pytest.approx(2 * 30.0, rel=1e-6)
    with pytest.raises(ValueError, match="give L"):
        judges.estimate_L(ref, 3)
    with pytest.raises(ValueError, match="zero"):
        judges.estimate_L(np.zeros((10, 4)), 2)


def test_noise_and_residual_measures():
    t, x = smooth()
    assert judges.highpass_rms(x, 31) < 1e-3  # signal amplitude 1.5
    noisy = x + np.random.default_rng(2).normal(0, 0.1, x.size)
    assert 0.08 < judges.highpass_rms(noisy, 31) < 0.11
    v = np.gradient(x, DT)
    assert judges.integration_residual_rms(x, v, DT) < 1e-3
    assert np.isnan(judges.integration_residual_rms(x, np.full_like(v, np.inf), DT))


def test_metrics_keys_for_order_1():
    t, x = smooth(300)
    ref = judges.savgol_reference(x, DT, 31)
    m = judges.judge(CentralDifference(DT, order=1).run(x), x, DT, ref, 31, 50)
    assert m["a_lag"] is None and m["a_noise"] is None and m["v_lag"] == pytest.approx(1, abs=0.1)


def test_build_supplies_or_drops_L():
    d, order, kw, origin = build_for_signal("central", DT, 2, L=10.0)
    assert isinstance(d, CentralDifference) and "L" not in kw and origin == ""
    run = run_method("central", np.arange(10.0), DT, 2, L=10.0)
    assert run.note == "L not used"


def test_build_estimates_L_and_lowers_order(method_registry):
    seen = {}

    class NeedsLOrder1(CentralDifference):
        def __init__(self, dt, order=2, L=None):
            if order != 1:
                raise ValueError("order 1 only")
            if L is None:
                raise TypeError("L is required")
            seen["L"] = L
            super().__init__(dt, order=1)

    method_registry.register_method("fake_l", NeedsLOrder1)
    with pytest.raises(MethodUnavailable, match="order 1 only"):
        build_for_signal("fake_l", DT, 2, L_estimate=lambda o: 7.0)
    d, order, kw, origin = build_for_signal(
        "fake_l", DT, 2, L_estimate=lambda o: 7.0 * o, allow_lower_order=True
    )
    assert order == 1 and kw == {"L": 7.0} and origin == "estimated" and seen["L"] == 7.0


def test_every_registered_method_runs_on_a_smooth_signal():
    t, x = smooth(600)
    ref = judges.savgol_reference(x, DT, 31)
    for name in method_names():
        if name == "kalman":
            # needs q and r, which compare() does not estimate: reported, not run
            with pytest.raises(MethodUnavailable, match="'q' and 'r'"):
                run_method(name, x, DT, 2, L_estimate=lambda o: judges.estimate_L(ref, o))
            continue
        run = run_method(
            name, x, DT, 2, L_estimate=lambda o: judges.estimate_L(ref, o), allow_lower_order=True
        )
        assert run.z.shape[0] == x.size and np.all(np.isfinite(run.z)), name


def test_compare_measures_the_known_lag_of_the_central_difference():
    """Eq. (23) is a central difference about t[k-1]: used at t[k] it lags one sample per
    stage (v one sample, a two), a property of the scheme, recovered by compare()."""
    t = np.arange(3000) * DT
    x = np.sin(2 * np.pi * 2.0 * t)
    c = compare(x, DT, ["classic"], unit="m")
    m = c["central"].metrics
    assert m["v_lag"] == pytest.approx(1.0, abs=0.02)
    assert m["a_lag"] == pytest.approx(2.0, abs=0.02)
    assert m["v_match"] > 0.999 and m["a_match"] > 0.999
    # the reconstructed velocity integrates back to the signal
    assert m["residual"] < 1e-2
    df = c.to_pandas()
    assert list(df.index) == ["central"]
    assert df.loc["central", "v lag [samples]"] == pytest.approx(1.0, abs=0.02)
    assert df.loc["central", "v lag [s]"] == pytest.approx(1e-3, abs=2e-5)
    assert df.attrs["units"]["v noise RMS [m/s]"] == "m/s"
    assert df.attrs["units"]["a noise RMS [m/s^2]"] == "m/s^2"
    assert df.attrs["dt_s"] == DT and "Savitzky-Golay" in df.attrs["reference"]
    assert df.attrs["config"]["methods"] == ["central"] and df.attrs["config"]["order"] == 2


def test_compare_all_methods_and_skips_are_explicit(method_registry, tmp_path):
    class Broken(CentralDifference):
        def __init__(self, dt, order=2, L=None):
            raise ValueError("broken on purpose")

    method_registry.register_method("broken", Broken)
    t, x = smooth(600)
    c = compare(x, DT)
    assert [r.name for r in c.runs] == ["ard", "central", "levant", "super_twisting", "auto"]
    assert [s.name for s in c.skipped] == ["kalman", "broken"]
    assert "'q' and 'r'" in c.skipped[0].reason
    assert "broken on purpose" in c.skipped[1].reason
    st = c["super_twisting"]
    assert st.order == 1 and "order 1 only" in st.note and "estimated" in st.note
    assert st.metrics["a_lag"] is None
    assert all(r.z.shape == (x.size, r.order + 1) for r in c.runs)
    df = c.to_pandas()
    assert df.loc["broken", "status"] == "skipped" and "broken" in df.loc["broken", "note"]
    assert np.isnan(df.loc["super_twisting", "a lag [samples]"])
    fig = c.plot(tmp_path / "c.png", title="smooth")
    assert (tmp_path / "c.png").stat().st_size > 10_000 and len(fig.axes) == 3
    with pytest.raises(KeyError, match="skipped"):
        c["broken"]


def test_method_run_cannot_lack_estimates():
    with pytest.raises(TypeError):
        MethodRun("x", 1, {})  # z is required
    with pytest.raises(ValueError, match="shape"):
        MethodRun("x", 1, {}, None)


def test_compare_refuses_bad_input():
    t, x = smooth(100)
    with pytest.raises(ValueError, match="ref_window = 301"):
        compare(x, DT, ref_window=301)
    with pytest.raises(ValueError, match="odd"):
        compare(x, DT, ref_window=30)
    with pytest.raises(ValueError, match="did you mean 'levant'"):
        compare(x, DT, ["levnt"])
    with pytest.raises(ValueError, match="dt"):
        compare(x, 0.0)
    with pytest.raises(ValueError, match="no method could run"):
        compare(x, DT, ["super_twisting"], order=2, allow_lower_order=False)
    assert isinstance(compare(x, DT, ["central"]), Comparison)


def test_lag_match_correlation_is_the_direct_sum():
    """The one-FFT correlation gives the lag of a direct sum over every searched lag."""
    rng = np.random.default_rng(8)
    ref = np.cumsum(rng.standard_normal(4000))
    e = np.roll(ref, 3) + 0.1 * rng.standard_normal(ref.size)
    m = 40
    r = np.pad(ref, m, mode="edge")
    c = np.array([np.dot(e, r[k:k + e.size]) for k in range(2 * m + 1)])
    cr = np.concatenate([[0.0], np.cumsum(r * r)])
    k = np.arange(2 * m + 1)
    i = int(np.argmin(cr[k + e.size] - cr[k] - 2.0 * c))
    lag, rho = judges.lag_match(e, ref, m)
    assert round(lag) == m - i == 3 and rho > 0.99


def test_judge_without_lags():
    rng = np.random.default_rng(2)
    t = np.arange(3000) * 1e-3
    x = np.sin(5 * t) + 1e-4 * rng.standard_normal(t.size)
    ref = judges.savgol_reference(x, 1e-3, 31)
    full = judges.judge(ref[:, :3], x, 1e-3, ref, 31, 50)
    part = judges.judge(ref[:, :3], x, 1e-3, ref, 31, 50, lags=False)
    for key in ("v_lag", "v_match", "a_lag", "a_match"):
        assert part[key] is None and full[key] is not None
    for key in ("v_noise", "a_noise", "residual"):
        assert part[key] == full[key]


def test_compare_takes_objects_labelled_by_registry_name():
    from ehservo.differentiators import ARD, build_differentiator

    _, x = smooth(2000)
    lev = build_differentiator("levant", dt=DT, order=3, L=2e4)
    c = compare(x, DT, ["ard", ARD(DT), lev, ARD(DT)])
    assert [r.name for r in c.runs] == ["ard", "ard-2", "levant", "ard-3"]
    assert c.config["methods"] == ["ard", "ard-2", "levant", "ard-3"]
    # an object runs as it is: the same estimates as the method by name with its settings
    assert np.array_equal(c["ard-2"].z, c["ard"].z)
    assert c["ard-2"].metrics == c["ard"].metrics
    # at most the order asked for (levant was built at order 3)
    assert c["levant"].order == 2 and c["levant"].z.shape == (2000, 3)
    assert np.array_equal(c["levant"].z, lev.run(x)[:, :3])
    assert "object" in c["levant"].note


def test_compare_refuses_an_object_of_another_period():
    from ehservo.differentiators import ARD

    _, x = smooth()
    with pytest.raises(ValueError, match=r"methods\[1\].*dt = 0.002 s"):
        compare(x, DT, ["central", ARD(2e-3)])
    with pytest.raises(ValueError, match="none of the methods"):
        compare(x, DT, [ARD(DT)], options={"q": 1.0})

"""ehservo.trajectories.Tabulated (issue 19): a recorded reference made smooth by a quintic
spline, checked against the stroke and the valve capacity; ``ehservo run --reference``."""

import math

import numpy as np
import pytest
from click.testing import CliRunner

from ehservo.cli import main
from ehservo.plant import BenchParams
from ehservo.trajectories import Sine, Tabulated


def _sine_samples(dt, t_end=4.0):
    s = Sine(0.04, 0.5)
    t = np.arange(0.0, t_end + dt / 2, dt)
    return s, t, s.evaluate(t)[0]


def test_interpolating_spline_gives_the_derivatives():
    """Inside the record (away from the not-a-knot ends) v, a and the jerk of a sampled sine
    are its own to 1e-5 relative at 5 ms, and the error of the k-th derivative falls as
    dt^(6-k) (quintic spline; measured orders 4.7, 3.95, 2.97 for v, a, jerk)."""
    errs = []
    for dt in (1e-2, 5e-3):
        s, t, y = _sine_samples(dt)
        ref = Tabulated(t, y)
        tt = np.linspace(0.5, 3.5, 777)
        got, want = ref.evaluate(tt), s.evaluate(tt)
        errs.append([np.max(np.abs(g - w)) / np.max(np.abs(w))
                     for g, w in zip(got, want, strict=True)])
    errs = np.array(errs)
    assert np.all(errs[1] < 1e-5)
    for k in (1, 2, 3):
        assert errs[0, k] / errs[1, k] > 0.7 * 2.0 ** (6 - k - 1), k


def test_smoothing_spline_on_a_noisy_record():
    """smoothing = the noise RMS: the spline's v and a are close to the noise-free ones (the
    raw samples' finite differences would carry noise / dt)."""
    s, t, y = _sine_samples(1e-3)
    rng = np.random.default_rng(0)
    noise = 2e-6
    ref = Tabulated(t, y + noise * rng.standard_normal(t.size), smoothing=noise)
    tt = np.linspace(0.5, 3.5, 500)
    (yy, v, a, _), (yw, vw, aw, _) = ref.evaluate(tt), s.evaluate(tt)
    assert np.sqrt(np.mean((yy - yw) ** 2)) < noise
    assert np.max(np.abs(v - vw)) < 0.01 * np.max(np.abs(vw))
    assert np.max(np.abs(a - aw)) < 0.1 * np.max(np.abs(aw))


def test_holds_at_rest_outside_the_record():
    _, t, y = _sine_samples(1e-2)
    ref = Tabulated(t + 1.0, y + 0.01)
    yb, vb, ab, jb = ref.evaluate(np.array([0.0, 10.0]))
    assert yb[0] == pytest.approx(0.01, abs=1e-12) and yb[1] == pytest.approx(y[-1] + 0.01)
    assert np.all(vb == 0) and np.all(ab == 0) and np.all(jb == 0)
    assert ref.t_end == pytest.approx(t[-1] + 1.0)
    assert isinstance(ref.evaluate(2.0)[0], float)


@pytest.mark.parametrize("kw, match", [
    ({"t": np.zeros((3, 3))}, "Tabulated.t must be 1-D"),
    ({"y": np.full(50, np.nan)}, "Tabulated.y has non-finite"),
    ({"y": np.zeros(49)}, "same length"),
    ({"t": np.r_[np.arange(25.0), np.arange(25.0)]}, r"Tabulated.t must be strictly increasing"),
    ({"t": np.arange(5.0), "y": np.zeros(5)}, "at least 6"),
    ({"y": np.linspace(0.0, 0.2, 50)}, "Tabulated.y leaves the stroke"),
    ({"y": 0.1 * np.sin(np.arange(50.0) * 0.02 * 60)}, "too fast"),
    ({"smoothing": -1.0}, "Tabulated.smoothing"),
    ({"velocity_fraction": 0.0}, "Tabulated.velocity_fraction"),
    ({"params": "bench"}, "Tabulated.params"),
])
def test_bad_input_names_the_argument(kw, match):
    args = {"t": np.arange(50.0) * 0.02, "y": np.zeros(50)}
    args.update(kw)
    t, y = args.pop("t"), args.pop("y")
    with pytest.raises(ValueError, match=match):
        Tabulated(t, y, **args)


def test_capacity_follows_the_bench():
    """A reference the paper's bench cannot follow passes on a bench with twice the valve
    flow; check=False skips the checks."""
    t = np.arange(0.0, 2.0, 1e-3)
    y = 0.05 * np.sin(2 * math.pi * 1.6 * t)  # peak 0.50 m/s
    with pytest.raises(ValueError, match="too fast"):
        Tabulated(t, y)
    Tabulated(t, y, params=BenchParams(n_valves=4))
    Tabulated(t, y, check=False)


def test_from_file_and_cli_run(tmp_path):
    _, t, y = _sine_samples(1e-3, t_end=2.5)
    f = tmp_path / "ref.csv"
    np.savetxt(f, np.column_stack([t, y, -y]), delimiter=",", header="time,pos,neg",
               comments="")
    ref = Tabulated.from_file(f, "pos", "time")
    assert ref.evaluate(1.0)[0] == pytest.approx(np.interp(1.0, t, y), abs=1e-9)
    out = tmp_path / "out"
    r = CliRunner().invoke(main, ["run", "--reference", str(f), "--column", "neg",
                                  "--time-column", "time", "--controller",
                                  "desired_compensation", "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert (out / "metrics.json").exists()


@pytest.mark.parametrize("args, match", [
    (["--column", "z"], "no column 'z'"),
    (["--trajectory", "quintic"], "--trajectory does not apply"),
    (["--amplitude", "20"], "--amplitude does not apply"),
])
def test_cli_bad_reference_exits_2_and_writes_nothing(tmp_path, args, match):
    _, t, y = _sine_samples(1e-3, t_end=2.5)
    f = tmp_path / "ref.csv"
    np.savetxt(f, np.column_stack([t, y]), delimiter=",", header="t,y", comments="")
    fast = tmp_path / "fast.csv"
    np.savetxt(fast, np.column_stack([t, 5 * y]), delimiter=",", header="t,y", comments="")
    for extra, m, src in ((args, match, f), ([], "leaves the stroke", fast)):
        out = tmp_path / "out"
        r = CliRunner().invoke(main, ["run", "--reference", str(src), *extra, "--out",
                                      str(out)])
        assert r.exit_code == 2, r.output
        assert m in r.output
        assert not out.exists()

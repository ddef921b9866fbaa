"""``plot()`` methods draw into given axes (``ax=``) and return the figure."""

import numpy as np
import pytest
from matplotlib.figure import Figure

from ehservo import simulate
from ehservo.differentiators import compare
from ehservo.trajectories import Sine


def test_simulation_result_plot_into_given_axes():
    r = simulate(Sine(0.05, 0.5, duration=1.2), "linear", "ard")
    fig = Figure()
    axes = fig.subplots(5, 1)
    assert r.plot(ax=axes) is fig
    assert len(axes[0].lines) == 2 and len(axes[4].lines) == 1  # y_ref, y; u
    np.testing.assert_array_equal(axes[4].lines[0].get_ydata(), r.u)
    with pytest.raises(ValueError, match="ax: 5 axes"):
        r.plot(ax=axes[:3])


def test_comparison_plot_into_given_axes(tmp_path):
    t = np.arange(0, 2, 1e-3)
    c = compare(np.sin(2 * np.pi * t), 1e-3, methods=["ard", "central"])
    fig = Figure()
    axes = fig.subplots(3, 1)
    assert c.plot(tmp_path / "c.png", ax=axes) is fig
    assert (tmp_path / "c.png").stat().st_size > 0
    assert {ln.get_label() for ln in axes[1].lines} >= {"ard", "central"}
    with pytest.raises(ValueError, match="ax: 3 axes"):
        c.plot(ax=axes[:1])

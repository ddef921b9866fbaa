"""Review round after issues 19, 21, 22 and 24b: defects found by using the toolkit as a
control engineer would (each test failed on the code before its fix)."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from ehservo.cli import main
from ehservo.identify import fit
from ehservo.io import write_columns
from ehservo.plant import BenchParams


def _log(n=3000):
    t = np.arange(n) * 1e-3
    return {"t": t, "u": 0.01 * np.sin(7 * t), "y": 0.01 * np.sin(3 * t),
            "p1": 36e5 + 1e5 * np.sin(5 * t), "p2": 35e5 - 1e5 * np.sin(5 * t)}


# ---- identify: a log in the wrong units or convention is refused, not fitted --------------
# (before: a position logged from one end of the stroke, or in mm, or pressures in bar, gave
# a bench.toml of nonsense -- friction 0 with an interval [0, 0] -- and exit 0)

@pytest.mark.parametrize("change, match", [
    (lambda d: d.__setitem__("y", d["y"] + 0.3), "'y' reaches"),        # from one end
    (lambda d: d.__setitem__("y", d["y"] * 1e3), "'y' reaches"),        # in mm
    (lambda d: d.__setitem__("p1", d["p1"] / 1e5), "'p1' has a median"),  # in bar
    (lambda d: d.__setitem__("p2", d["p2"] * 1e3), "'p2' has a median"),  # in mPa
])
def test_fit_refuses_a_log_outside_the_known_bench(change, match):
    d = _log()
    change(d)
    with pytest.raises(ValueError, match=match):
        fit(d, BenchParams())


def test_identify_cli_position_beyond_the_stroke_exit_2_nothing_written(tmp_path):
    d = _log()
    d["y"] = d["y"] + 0.3  # logged from the bottom end: up to 0.31 m, the stroke is +-0.165 m
    log = tmp_path / "log.csv"
    write_columns(log, d)
    kp = tmp_path / "known.toml"
    kp.write_text("[plant]\nl = 0.33\n")
    out = tmp_path / "out"
    r = CliRunner().invoke(main, ["identify", str(log), "--known", str(kp), "--out", str(out)])
    assert r.exit_code == 2, r.output
    assert "'y' (--y)" in r.output and "mid-stroke" in r.output
    assert "Traceback" not in r.output
    assert not out.exists()

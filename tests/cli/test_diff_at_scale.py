"""``ehservo diff`` at scale (issue 21): the block writer gives the numbers of ``%.12g``, and a
signal longer than SUMMARY_MAX gets estimates of every sample with the summary on its central
window, said in the output (SUMMARY_MAX made small here so the test is quick)."""

from __future__ import annotations

import importlib
import io

import numpy as np
import pytest
from click.testing import CliRunner

from ehservo import differentiate
from ehservo.cli import main
from ehservo.differentiators.judges import judge, savgol_reference
from ehservo.io import load_signal
from ehservo.io import writers as W

cli_diff = importlib.import_module("ehservo.cli._diff_long")


def test_round_significant_is_what_12g_prints():
    rng = np.random.default_rng(3)
    v = rng.standard_normal(20000) * 10.0 ** rng.integers(-10, 30, 20000)
    r = W.round_significant(v)
    ref = np.array([float(f"{x:.12g}") for x in v])
    inside = (np.abs(v) >= 1e-11) & (np.abs(v) < 1e34)
    assert inside.mean() > 0.9
    assert np.mean(r[inside] == ref[inside]) > 0.999  # all but ties of the binary value
    assert np.all(np.abs(r - v)[inside] <= 5.01e-12 * np.abs(v[inside]))
    assert np.array_equal(r[~inside], ref[~inside])  # through "%.12g" itself
    special = np.array([0.0, -0.0, np.nan, np.inf, -np.inf, 1e-300])
    out = W.round_significant(special)
    assert np.array_equal(out, special, equal_nan=True)
    assert np.signbit(out[1])


@pytest.mark.parametrize("pyarrow", [True, False])
def test_write_delimited_blocks_with_and_without_pyarrow(monkeypatch, pyarrow):
    if not pyarrow:
        monkeypatch.setitem(__import__("sys").modules, "pyarrow", None)
    monkeypatch.setattr(W, "WRITE_BLOCK", 7)  # several blocks and a short last one
    rng = np.random.default_rng(0)
    cols = [rng.standard_normal(30), np.arange(30.0) * 1e-3]
    cols[0][4] = np.nan
    buf = io.BytesIO()
    W.write_delimited(buf, ["a [m]", "t, s"], cols, ",")
    lines = buf.getvalue().decode().splitlines()
    assert lines[0] == 'a [m],"t, s"' and len(lines) == 31
    got = np.array([[float(c) for c in ln.split(",")] for ln in lines[1:]])
    want = np.array([[float(f"{v:.12g}") for v in row] for row in np.column_stack(cols)])
    assert np.array_equal(got, want, equal_nan=True)


def _csv(path, n, dt=1e-3):
    t = np.arange(n) * dt
    x = 0.02 * np.sin(2 * np.pi * 1.3 * t) + 1e-5 * np.random.default_rng(1).standard_normal(n)
    path.write_text("time,pos\n" + "".join(f"{a:.6f},{b:.12g}\n" for a, b in
                                            zip(t, x, strict=True)))
    return load_signal(path, "pos", "time")


def test_long_signal_estimates_every_sample_and_judges_the_central_window(tmp_path,
                                                                           monkeypatch):
    monkeypatch.setattr(cli_diff, "SUMMARY_MAX", 3001)
    monkeypatch.setattr(cli_diff, "_REF_BLOCK", 1000)  # the reference in 5 blocks
    n = 5000
    sig = _csv(tmp_path / "s.csv", n)
    r = CliRunner().invoke(main, ["diff", str(tmp_path / "s.csv"), "-c", "pos", "-t", "time",
                                  "--compare", "-o", str(tmp_path / "o.csv")])
    assert r.exit_code == 0, r.output
    text = " ".join(r.output.split())
    assert "the central 3001 of the 5000 samples (rows 1000-4000" in text
    head = (tmp_path / "o.csv").read_text().splitlines()[0].split(",")
    data = np.loadtxt(tmp_path / "o.csv", delimiter=",", skiprows=1)
    out = {h.split(" [")[0]: data[:, j] for j, h in enumerate(head)}
    assert data.shape[0] == n
    # every sample's estimates are those of the whole signal
    z = differentiate(sig.x, sig.dt, method="ard")
    assert np.allclose(out["ard velocity"], z[:, 1], rtol=1e-11, atol=1e-12)
    # the reference columns, computed in blocks, are the whole signal's
    ref = savgol_reference(sig.x, sig.dt, 31)
    assert np.allclose(out["reference velocity"], ref[:, 1], rtol=1e-11, atol=1e-12)
    # the summary judges the whole signal's estimates on the central window
    win = slice(999, 4000)
    zc = differentiate(sig.x, sig.dt, method="central")
    m = judge(zc[win], sig.x[win], sig.dt, savgol_reference(sig.x[win], sig.dt, 31), 31, 500)
    line = next(ln for ln in r.output.splitlines() if ln.startswith("│ central"))
    assert f"{m['v_noise']:.3g}" in line and f"{m['a_noise']:.3g}" in line


def test_long_signal_with_an_L_method_takes_L_from_the_whole_signal(tmp_path, monkeypatch):
    monkeypatch.setattr(cli_diff, "SUMMARY_MAX", 1001)
    monkeypatch.setattr(cli_diff, "_REF_BLOCK", 700)
    sig = _csv(tmp_path / "s.csv", 4000)
    r = CliRunner().invoke(main, ["diff", str(tmp_path / "s.csv"), "-c", "pos", "-t", "time",
                                  "-m", "levant", "-o", str(tmp_path / "o.csv")])
    assert r.exit_code == 0, r.output
    ref = savgol_reference(sig.x, sig.dt, 31)
    L = 2.0 * np.max(np.abs(ref[:, 3]))
    assert f"L={L:.3g}" in r.output

"""Exported Kalman differentiator (``--method kalman``) against the numba kernels.

Through the compiled main.c filter on 1e5 samples of the noisy bench signal and of the
random signal (-O2 and -O0, sanitizers), the library API through ctypes, the CLI, float
drift, and the generated object file (no data, no dynamic memory).
"""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest
from cexport_helpers import (
    N_SAMPLES,
    REL_TOL,
    SANITIZE,
    bench_signal,
    random_signal,
    rel_diff,
    require_sanitizers,
    run_filter,
)
from click.testing import CliRunner

from ehservo.cli import main
from ehservo.differentiators import Kalman, KalmanDifferentiator
from ehservo.differentiators.testing import measure, rms_errors, sine
from ehservo.export import CDifferentiator, export_c, find_compiler, generate_c

DT = 1e-3
R = (20e-6) ** 2 / 12  # +-10 um uniform noise [m^2]

#: key -> (export_c kwargs, the Python object with the same settings)
CASES = {
    "kalman4": (dict(method="kalman", dt=DT, options={"q": 1e2, "r": R}),
                lambda: Kalman(DT, 2, q=1e2, r=R)),
    "kalman5_o3": (dict(method="kalman", dt=DT, order=3,
                        options={"q": 1e5, "r": R, "model_order": 5}),
                   lambda: Kalman(DT, 3, q=1e5, r=R, model_order=5)),
    "kalman3_coarse": (dict(method="kalman", dt=4e-3, order=1,
                            options={"q": 1.0, "r": 1e-8, "model_order": 3}),
                       lambda: Kalman(4e-3, 1, q=1.0, r=1e-8, model_order=3)),
    "kalman_obj6": (dict(method=KalmanDifferentiator(DT, 6, q=1e9, r=R)),
                    lambda: KalmanDifferentiator(DT, 6, q=1e9, r=R)),
}

SIGNALS = {"bench": bench_signal, "random": random_signal}


@pytest.mark.parametrize("signal", sorted(SIGNALS))
@pytest.mark.parametrize("key", sorted(CASES))
def test_filter_matches_python_kernels(key, signal, built):
    kw, make = CASES[key]
    exe, res = built(key, **kw)
    x = SIGNALS[signal]()
    assert x.size == N_SAMPLES
    d = make()
    ref = d.run(x)
    c = run_filter(exe, x, res.n_out)
    assert c.shape == ref.shape == (N_SAMPLES, d.order + 1)
    diff = rel_diff(c, ref)
    print(f"\n{key} on the {signal} signal: max relative difference {diff}")
    assert np.all(diff <= REL_TOL), f"{key} on the {signal} signal: relative differences {diff}"


@pytest.mark.parametrize("key", ["kalman4", "kalman5_o3"])
def test_O0_gives_the_same_numbers_as_O2(key, built):
    kw, _ = CASES[key]
    exe2, res = built(key, **kw)
    exe0, _ = built(key, opt="-O0", **kw)
    x = bench_signal(20_000)
    assert np.array_equal(run_filter(exe0, x, res.n_out), run_filter(exe2, x, res.n_out))


@pytest.mark.parametrize("key", sorted(CASES))
def test_sanitizers_find_nothing(key, built, tmp_path):
    require_sanitizers(tmp_path)
    kw, make = CASES[key]
    exe, res = built(key, opt="-O1", extra=SANITIZE, **kw)
    x = np.concatenate([bench_signal(5_000), random_signal(5_000)])
    assert np.all(rel_diff(run_filter(exe, x, res.n_out), make().run(x)) <= REL_TOL)


def test_gain_tables_are_the_objects(exported):
    """The params initialiser holds the object's diffuse-start table and steady gain, with
    as many rows as the Python filter uses."""
    kw, make = CASES["kalman4"]
    res = exported("kalman4", **kw)
    d = make()
    h = (res.out / "ehservo_kalman.h").read_text()
    assert f".n_diffuse = {d.n_diffuse}," in h
    assert dict(res.layout["tables"])["gain_K_diffuse"] == f"real[{4 * d.n_diffuse}]"
    c = (res.out / "ehservo_kalman.c").read_text()
    rows = d._params[3 + 16 + 4:]  # n, nd, nout, F (4 x 4), K_ss (4), then the table
    assert "static const ehservo_kalman_real gain_K_diffuse[" in c
    assert "    " + ", ".join(repr(float(g)) for g in rows[:4]) + "," in c
    assert ".K_ss = { " + ", ".join(repr(float(g)) for g in d.steady_gain) + " }" in h
    assert f"q = {d.q!r}" in h and f"r = {d.r!r}" in h


def test_step_reset_init_through_ctypes(built):
    """step() per sample equals run(); reset() starts over (the diffuse start included);
    check() names a bad parameter and init() refuses it; the tables are reachable by name."""
    import ctypes

    kw, make = CASES["kalman4"]
    lib, res = built("kalman4", shared=True, **kw)
    cd = CDifferentiator(lib, res.name, res.n_out, layout=res.layout)
    d = make()
    x = bench_signal(3_000)
    first = np.array([cd.step(v) for v in x])
    assert np.array_equal(first, d.run(x))
    assert cd.s.v.k == d.n_diffuse  # counted up to the end of the table, then held
    cd.reset()
    again = np.array([cd.step(v) for v in x[:500]])
    assert np.array_equal(again, first[:500])
    assert cd.check() is None
    assert list(cd.p.K_ss) == d.steady_gain.tolist()
    cd.p.n_diffuse = d.n_diffuse + 1
    assert "n_diffuse" in cd.check() and cd.init() == -1
    cd.p.n_diffuse = d.n_diffuse
    cd.p.K_ss[2] = float("nan")
    assert "K_ss" in cd.check() and cd.init() == -1
    cd.p.K_ss[2] = d.steady_gain[2]
    ctypes.c_double.from_buffer(cd.params).value = -1.0  # dt, the first member
    assert "dt" in cd.check() and cd.init() == -1


def test_cli_kalman_builds_with_make_and_matches_python(tmp_path):
    out = tmp_path / "kc"
    res = CliRunner().invoke(main, ["export-c", "--method", "kalman", "--dt", "0.002",
                                    "-O", "q=50", "-O", f"r={R!r}", "-O", "model_order=5",
                                    "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "-O q=50" in (out / "ehservo_kalman.c").read_text()
    if shutil.which("make") is None:
        pytest.skip("no make on PATH")
    proc = subprocess.run(["make", "-C", str(out)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    x = bench_signal(30_000, dt=0.002)
    c = run_filter(out / "ehservo_kalman_filter", x, 3)
    assert np.array_equal(c, Kalman(0.002, 2, q=50.0, r=R, model_order=5).run(x))


@pytest.mark.parametrize("args, words", [
    (["-O", f"r={R!r}"], "q"),
    (["-O", "q=1", "-O", "r=-1"], "r"),
    (["-O", "q=1", "-O", "r=1", "-O", "model_order=4", "--order", "4"], "order"),
])
def test_cli_bad_kalman_options_exit_2(tmp_path, args, words):
    out = tmp_path / "o"
    res = CliRunner().invoke(main, ["export-c", "--method", "kalman", *args, "--out",
                                    str(out)])
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output and words in res.output
    assert not out.exists()


@pytest.mark.skipif(shutil.which("nm") is None, reason="no nm (binutils) on PATH")
def test_no_globals_no_dynamic_memory(tmp_path):
    export_c(tmp_path / "o", method="kalman", options={"q": 1e2, "r": R})
    obj = tmp_path / "o" / "ehservo_kalman.o"
    subprocess.run([find_compiler(), "-std=c99", "-O2", "-c", "-o", str(obj),
                    "ehservo_kalman.c"], cwd=tmp_path / "o", check=True)
    out = subprocess.run(["nm", str(obj)], capture_output=True, text=True, check=True).stdout
    syms = [ln.split()[-2:] for ln in out.splitlines() if len(ln.split()) >= 2]
    assert [n for k, n in syms if k in "Tt"]
    assert not [n for k, n in syms if k in "BbDdCGgSs"], syms
    undefined = {n for k, n in syms if k == "U"}
    assert not undefined & {"malloc", "calloc", "realloc", "free"}
    assert undefined <= {"memcpy", "memset"}, undefined  # struct copies, if the compiler
    # emits them as calls


def test_float_drift_kalman(built):
    """Single precision: the filter is linear, so float rounding only adds a small error;
    measured on 1e5 samples of the noisy 50 mm, 0.5 Hz sine (printed), it stays far below
    the estimation error, and the RMS errors against the true derivatives agree within 1 %."""
    sig = sine(0.05, 0.5, duration=100.0, dt=DT)
    x = measure(sig.y, np.random.default_rng(0))
    kw, _ = CASES["kalman4"]
    out = {}
    for prec in ("double", "float"):
        for opt in ("-O2", "-O0"):
            exe, res = built("kalman4", opt=opt, precision=prec, **kw)
        out[prec] = run_filter(exe, x, res.n_out)
    err_d, err_f = rms_errors(out["double"], sig), rms_errors(out["float"], sig)
    drift = np.abs(out["float"] - out["double"])[sig.t >= 1.0].max(axis=0)
    print(f"\nkalman4: max |float - double| = {drift} (x, v, a); RMS error double {err_d}, "
          f"float {err_f}")
    assert np.all(np.isfinite(out["float"]))
    np.testing.assert_allclose(err_f, err_d, rtol=0.01)
    assert np.all(drift <= 0.5 * err_d)


def test_generate_refuses_a_changed_constructor(monkeypatch):
    """The exporter recomputes the gains as Kalman does and refuses to write anything that
    is not the object's numbers."""
    d = Kalman(DT, 2, q=1e2, r=R)
    d._params = d._params.copy()
    d._params[-1] *= 1.0 + 1e-15
    with pytest.raises(RuntimeError, match="differ"):
        generate_c(method=d)

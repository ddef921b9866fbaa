"""Exported tuning-free Kalman bank (``--method auto``) against the numba kernels.

Through the compiled main.c filter on 1e5 samples of the noisy bench signal, of the random
signal, of a bench signal with single-sample glitches and a noise-level switch (so the
outlier guard, the re-initialisation and the start-up tables all act) and of one with held
1 mm steps (the bank's restart after a jump), at -O2 and -O0 and
with sanitizers; the library API through ctypes; the CLI; float drift; and the generated
object file (no data, no dynamic memory).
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
from ehservo.differentiators import AutoKalman
from ehservo.differentiators.testing import measure, rms_errors, sine
from ehservo.export import CDifferentiator, export_c, find_compiler, generate_c

DT = 1e-3
#: the filters of the default bank with which eq. (16) is stable (loop_safe_members)
LOOP_SAFE_16 = (0, 1, 2, 3, 19, 20, 21, 22, 23)

#: key -> (export_c kwargs, the Python object with the same settings)
CASES = {
    "auto": (dict(method="auto", dt=DT), lambda: AutoKalman(DT)),
    # selection instead of blending, no re-initialisation, a longer guard run, coarse dt
    "auto_select": (dict(method="auto", dt=2e-3, options={"blend": 0.0, "reset_gap": 0.0,
                                                          "guard_run": 5, "tau_ll": 0.5}),
                    lambda: AutoKalman(2e-3, blend=0.0, reset_gap=0.0, guard_run=5,
                                       tau_ll=0.5)),
    # the bank simulate(differentiator="auto") keeps for eq. (16) (its loop-safe filters)
    "auto_members": (dict(method="auto", dt=DT, options={"members": LOOP_SAFE_16}),
                     lambda: AutoKalman(DT, members=LOOP_SAFE_16)),
}


def glitch_signal(n=N_SAMPLES, seed=3):
    """The bench signal with 1 mm single-sample glitches every 7 s and the noise bound
    switched from 10 um to 100 um halfway [m]."""
    rng = np.random.default_rng(seed)
    x = bench_signal(n, seed=seed)
    x[n // 2:] += rng.uniform(-90e-6, 90e-6, n - n // 2)
    x[3_000::7_000] += 1e-3
    return x


def jump_signal(n=N_SAMPLES, seed=4):
    """The bench signal with its level switched by 1 mm (100 noise bounds) every 7 s, up and
    down, held [m]: every filter exhausts its guard run, so the bank restarts."""
    return bench_signal(n, seed=seed) + 1e-3 * ((np.arange(n) + 3_000) // 7_000 % 2)


SIGNALS = {"bench": bench_signal, "random": random_signal, "glitch": glitch_signal,
           "jump": jump_signal}


@pytest.mark.parametrize("signal", sorted(SIGNALS))
@pytest.mark.parametrize("key", sorted(CASES))
def test_filter_matches_python_kernels(key, signal, built):
    kw, make = CASES[key]
    exe, res = built(key, **kw)
    x = SIGNALS[signal]()
    assert x.size == N_SAMPLES
    ref = make().run(x)
    c = run_filter(exe, x, res.n_out)
    assert c.shape == ref.shape == (N_SAMPLES, 3)
    diff = rel_diff(c, ref)
    print(f"\n{key} on the {signal} signal: max relative difference {diff}")
    assert np.all(diff <= REL_TOL), f"{key} on the {signal} signal: relative differences {diff}"


def test_the_signals_exercise_the_guard_and_the_reinitialisation():
    """The glitch signal makes filters reject samples and the bank re-initialise trailing
    filters, so the comparison above covers those branches (read from the Python state)."""
    from ehservo.differentiators._kalman_kernels import S_HEAD

    d = AutoKalman(DT)
    x = glitch_signal()
    m = d.m4 + d.m5
    rejected = reinit = 0
    state = None
    for chunk in np.array_split(x, 200):
        _, state = d.run(chunk, state=state, return_state=True)
        o = S_HEAD + 4 * d.m4 + 5 * d.m5
        rejected += int(np.count_nonzero(state[o + m:o + 2 * m]))
        reinit += int(np.count_nonzero(np.isclose(state[o:o + m], state[o:o + m].max()
                                                  - d.params.reset_to, rtol=0, atol=1e-15)))
    assert rejected > 0 and reinit > 0


def test_the_jump_signal_restarts_the_bank():
    """At each held 1 mm step of the jump signal the bank restarts: the start-up row (state
    S_ROW, otherwise the sample index capped at the tables' length) is back near 0."""
    from ehservo.differentiators._kalman_kernels import S_ROW

    d = AutoKalman(DT)
    nt = int(d._params[10])
    x = jump_signal()
    assert nt > 100
    for k in (4_000, 11_000, 18_000):      # steps at 4 s (up), 11 s (down), 18 s (up)
        assert abs(x[k + 5] - x[k - 5]) > 0.9e-3
        _, state = d.run(x[:k + 40], return_state=True)
        assert state[S_ROW] < 40, (k, state[S_ROW])


def test_O0_gives_the_same_numbers_as_O2(built):
    kw, _ = CASES["auto"]
    exe2, res = built("auto", **kw)
    exe0, _ = built("auto", opt="-O0", **kw)
    x = glitch_signal(20_000)
    assert np.array_equal(run_filter(exe0, x, 3), run_filter(exe2, x, 3))


@pytest.mark.parametrize("key", sorted(CASES))
def test_sanitizers_find_nothing(key, built, tmp_path):
    require_sanitizers(tmp_path)
    kw, make = CASES[key]
    exe, res = built(key, opt="-O1", extra=SANITIZE, **kw)
    x = np.concatenate([glitch_signal(8_000), random_signal(5_000)])
    assert np.all(rel_diff(run_filter(exe, x, 3), make().run(x)) <= REL_TOL)


def test_bank_tables_are_the_objects(exported):
    kw, make = CASES["auto"]
    res = exported("auto", **kw)
    d = make()
    h = (res.out / "ehservo_auto.h").read_text()
    c = (res.out / "ehservo_auto.c").read_text()
    nt = int(d._params[10])
    assert f"#define M4 {d.m4}\n" in c and f"#define M5 {d.m5}\n" in c
    assert f"#define NT {nt}\n" in c
    tables = dict(res.layout["tables"])
    assert tables["bank_T4"] == f"real[{4 * nt}]" and tables["bank_K5"] == f"real[{5 * d.m5}]"
    # the bank is const data that step() reads in place, not a copy in the state (RAM)
    assert f"static const ehservo_auto_real bank_T4[{4 * nt}] = {{" in c
    assert not {"T4", "K4", "s_rel"} & {n for n, _ in res.layout["params"]}
    assert ".tau_ll = 1.0," in h and ".guard_run = 3," in h


def test_step_reset_init_through_ctypes(built):
    """step() per sample equals run(); reset() starts over; run-time settings changed in
    the params struct give the Python numbers for those settings; check() names a bad one."""
    import ctypes

    kw, make = CASES["auto"]
    lib, res = built("auto", shared=True, **kw)
    cd = CDifferentiator(lib, res.name, res.n_out, layout=res.layout)
    x = glitch_signal(4_000)
    first = np.array([cd.step(v) for v in x])
    assert np.array_equal(first, make().run(x))
    cd.reset()
    again = np.array([cd.step(v) for v in x[:700]])
    assert np.array_equal(again, first[:700])
    assert cd.check() is None
    cd.p.tau_r = 0.5
    cd.p.guard_sigmas = 4.0
    cd.p.blend = 0.5
    assert cd.init() == 0
    changed = np.array([cd.step(v) for v in x])
    ref = AutoKalman(DT, tau_r=0.5, guard_sigmas=4.0, blend=0.5).run(x)
    assert np.array_equal(changed, ref) and not np.array_equal(changed, first)
    for field, bad, word in [("tau_ll", 5e-4, "tau_ll"), ("guard_run", -1, "guard_run"),
                             ("warmup", 0.0, "warmup"), ("reset_gap", -1.0, "reset_gap")]:
        good = getattr(cd.p, field)
        setattr(cd.p, field, bad)
        assert word in cd.check() and cd.init() == -1
        setattr(cd.p, field, good)
    # the state holds the filters (4 + 5 numbers each), their scores and runs, 30 scalars,
    # no table (the tables are const data)
    bank = make()
    assert cd.sizeof_state <= 8 * (6 * bank.m4 + 7 * bank.m5 + 30)
    ctypes.c_double.from_buffer(cd.params).value = -1.0  # dt, the first member
    assert "dt" in cd.check() and cd.init() == -1


def test_cli_auto_builds_with_make_and_matches_python(tmp_path):
    out = tmp_path / "ac"
    res = CliRunner().invoke(main, ["export-c", "--method", "auto", "--dt", "0.002",
                                    "-O", "tau_r=0.3", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "-O tau_r=0.3" in (out / "ehservo_auto.c").read_text()
    if shutil.which("make") is None:
        pytest.skip("no make on PATH")
    proc = subprocess.run(["make", "-C", str(out)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    x = bench_signal(30_000, dt=0.002)
    c = run_filter(out / "ehservo_auto_filter", x, 3)
    assert np.array_equal(c, AutoKalman(0.002, tau_r=0.3).run(x))


@pytest.mark.parametrize("args, words", [
    (["-O", "tau_ll=-1"], "tau_ll"),
    (["-O", "bandwidth=3"], "bandwidth"),
    (["-O", "orders=4,6"], "orders"),
    (["--order", "3"], "order"),
])
def test_cli_bad_auto_options_exit_2(tmp_path, args, words):
    out = tmp_path / "o"
    res = CliRunner().invoke(main, ["export-c", "--method", "auto", *args, "--out", str(out)])
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output and words in res.output
    assert not out.exists()


def test_single_order_bank_is_refused_with_a_reason():
    with pytest.raises(ValueError, match="orders"):
        generate_c(method=AutoKalman(DT, orders=(5,)))
    # a bank restricted to one order: the message says that, not "the bank differs"
    for m in ((0, 1, 2), (20, 44)):
        with pytest.raises(ValueError, match=r"keeps only filters of order .* at least one "
                                             r"filter of each order"):
            generate_c(method=AutoKalman(DT, members=m))


def test_restricted_bank_bit_identical_and_its_tables(built):
    """A bank restricted with members= (an object or the option) exports exactly that bank:
    its sizes and tables in the C, the same numbers as the restricted numba bank, bit for
    bit (not merely within REL_TOL), and not those of the whole bank."""
    kw, make = CASES["auto_members"]
    exe, res = built("auto_members", **kw)
    d = make()
    c = (res.out / "ehservo_auto.c").read_text()
    assert (d.m4, d.m5) == (5, 4)
    assert "#define M4 5\n" in c and "#define M5 4\n" in c
    assert f"#define NT {int(d._params[10])}\n" in c
    assert "Restricted bank: filters [0, 1, 2, 3, 19, 20, 21, 22, 23]" in (
        res.out / "ehservo_auto.h").read_text()
    x = glitch_signal(30_000)
    out = run_filter(exe, x, 3)
    assert np.array_equal(out, d.run(x))
    assert not np.array_equal(out, AutoKalman(DT).run(x))
    # the object and the option give the same code (the banner's command line aside)
    same = generate_c(method=d, command="x").files()
    assert same["ehservo_auto.c"] == generate_c(**kw, command="x").files()["ehservo_auto.c"]


@pytest.mark.parametrize("value", ["0,1,2,3,19,20,21,22,23", "23,0,1,2,3,19,20,21,22"])
def test_cli_members_option(tmp_path, value):
    out = tmp_path / "m"
    res = CliRunner().invoke(main, ["export-c", "--method", "auto", "-O", f"members={value}",
                                    "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "#define M4 5\n" in (out / "ehservo_auto.c").read_text()


@pytest.mark.parametrize("value, words", [("0,1,2", "keeps only filters of order 4"),
                                          ("5", "keeps only filters of order 4"),
                                          ("0,1.5", "whole numbers"), ("x", "whole numbers"),
                                          ("0,45", "0..44")])
def test_cli_bad_members_exit_2(tmp_path, value, words):
    out = tmp_path / "m"
    res = CliRunner().invoke(main, ["export-c", "--method", "auto", "-O", f"members={value}",
                                    "--out", str(out)])
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output and words in res.output, res.output
    assert not out.exists()


@pytest.mark.skipif(shutil.which("nm") is None, reason="no nm (binutils) on PATH")
def test_no_globals_no_dynamic_memory(tmp_path):
    export_c(tmp_path / "o", method="auto")
    obj = tmp_path / "o" / "ehservo_auto.o"
    subprocess.run([find_compiler(), "-std=c99", "-O2", "-c", "-o", str(obj),
                    "ehservo_auto.c"], cwd=tmp_path / "o", check=True)
    out = subprocess.run(["nm", str(obj)], capture_output=True, text=True, check=True).stdout
    syms = [ln.split()[-2:] for ln in out.splitlines() if len(ln.split()) >= 2]
    assert [n for k, n in syms if k in "Tt"]
    assert not [n for k, n in syms if k in "BbDdCGgSs"], syms
    undefined = {n for k, n in syms if k == "U"}
    assert not undefined & {"malloc", "calloc", "realloc", "free"}
    assert undefined <= {"exp", "pow", "ceil", "memcpy", "memset"}, undefined


def test_float_drift_auto(built):
    """Single precision, measured on 1e5 samples of the noisy 50 mm, 0.5 Hz sine (printed).
    The bank's scores and its outlier guard decide by comparisons, so float and double can
    weigh the filters differently; what must hold is equal accuracy against the truth."""
    sig = sine(0.05, 0.5, duration=100.0, dt=DT)
    x = measure(sig.y, np.random.default_rng(0))
    kw, _ = CASES["auto"]
    out = {}
    for prec in ("double", "float"):
        for opt in ("-O2", "-O0"):
            exe, res = built("auto", opt=opt, precision=prec, **kw)
        out[prec] = run_filter(exe, x, res.n_out)
    err_d, err_f = rms_errors(out["double"], sig), rms_errors(out["float"], sig)
    drift = np.abs(out["float"] - out["double"])[sig.t >= 1.0].max(axis=0)
    print(f"\nauto: max |float - double| = {drift} (x, v, a); RMS error double {err_d}, "
          f"float {err_f}")
    assert np.all(np.isfinite(out["float"]))
    np.testing.assert_allclose(err_f, err_d, rtol=0.01)
    assert np.all(drift <= 0.5 * err_d)

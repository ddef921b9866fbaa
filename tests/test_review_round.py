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
    (lambda d: d.__setitem__("u", d["u"] * 1e3), "'u' reaches"),  # in per mille / mA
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


# ---- export-fmu: the FMUs refuse what simulate and the Python classes refuse ---------------

@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory):
    pytest.importorskip("fmpy")
    from ehservo.export import export_fmu

    root = tmp_path_factory.mktemp("review_fmus")
    return {"ard": export_fmu(root / "ard", method="ard").path,
            "central": export_fmu(root / "central", method="central", fmi_version=2).path,
            "law": export_fmu(root / "law", controller="backstepping", method="ard").path,
            "plant": export_fmu(root / "plant", plant=True).path}


def _slave(path, **start):
    from ehservo.export.cosim import FmuSlave

    return FmuSlave(path, start=start)


def test_fmu_ard_refuses_input_beyond_its_range(fmu_dir):
    """Before: y = 1e308 after zeros gave NaN estimates with status OK from then on, where
    ``ARD`` refuses |x| > 1e150 (and export-c's filter exits 2)."""
    from fmpy.fmi1 import FMICallException

    sl = _slave(fmu_dir["ard"])
    try:
        for k in range(5):
            sl.set({"y": 0.0})
            sl.step(k * 1e-3, 1e-3)
        sl.set({"y": 1e308})
        with pytest.raises(FMICallException):
            sl.step(5e-3, 1e-3)
    finally:
        sl.close()


def test_fmu_differentiator_estimates_that_overflow_are_an_error(fmu_dir):
    """Before: the central difference of 0 then 1.7e308 returned inf / NaN with status OK."""
    from fmpy.fmi1 import FMICallException

    sl = _slave(fmu_dir["central"])
    try:
        sl.set({"y": -1.7e308})
        sl.step(0.0, 1e-3)
        sl.set({"y": 1.7e308})
        with pytest.raises(FMICallException):
            for k in range(1, 4):
                sl.step(k * 1e-3, 1e-3)
        assert np.isfinite(sl.get(["y_hat"])[0])
    finally:
        sl.close()


@pytest.mark.parametrize("start", [{"plant.y0": 10.0}, {"plant.y0": -0.2},
                                   {"plant.n_sub": 10**9}])
def test_fmu_plant_refuses_y0_beyond_the_stroke_and_unbounded_n_sub(fmu_dir, start):
    """Before: y0 = 10 m started the piston 10 m out (it shot to the end stop at 67 m/s,
    status OK), and n_sub = 1e9 hung the first doStep; simulate refuses both."""
    from fmpy.fmi1 import FMICallException

    with pytest.raises(FMICallException):
        _slave(fmu_dir["plant"], **start).close()


@pytest.mark.parametrize("kw, match", [({"y0": 0.2}, "stroke"), ({"n_sub": 10**9}, "n_sub")])
def test_export_fmu_plant_refuses_y0_beyond_the_stroke_and_n_sub(tmp_path, kw, match):
    from ehservo.export import export_fmu

    with pytest.raises(ValueError, match=match):
        export_fmu(tmp_path / "p", plant=True, **kw)
    assert not (tmp_path / "p").exists()


def test_cli_export_fmu_y0_beyond_the_stroke_exit_2(tmp_path):
    out = tmp_path / "p"
    r = CliRunner().invoke(main, ["export-fmu", "--plant", "--y0", "0.5", "--out", str(out)])
    assert r.exit_code == 2, r.output
    assert "stroke" in r.output and "Traceback" not in r.output
    assert not out.exists()


# ---- export-c: the printed build hint is safe to paste into a shell ------------------------

def test_export_c_build_hint_is_shell_quoted(tmp_path):
    """Before: ``--out $'d\\nall: ; touch PWNED\\n#'`` printed ``build: make -C d`` and then a
    line ``all: ; touch PWNED``: pasting the hint into a shell ran ``touch PWNED``."""
    import shlex

    out = tmp_path / "d\nall: ; touch PWNED\n#"
    r = CliRunner().invoke(main, ["export-c", "-m", "central", "--out", str(out)])
    assert r.exit_code == 0, r.output
    hint = r.output[r.output.index("build: "):]
    cmd = hint[len("build: "):hint.index("   then: ")]
    assert shlex.split(cmd) == ["make", "-C", str(out)]
    then = hint[hint.index("then: ") + 6:hint.index(" < in.txt")]
    assert shlex.split(then) == [str(out / "ehservo_central_filter")]


# ---- the library names the argument ------------------------------------------------------

def test_tabulated_names_a_non_numeric_argument():
    from ehservo.trajectories import Tabulated

    with pytest.raises(TypeError, match=r"Tabulated\.y must be an array of numbers"):
        Tabulated(np.arange(10) * 1e-3, ["a"] * 10)


@pytest.mark.parametrize("out", [None, ""])
def test_export_fmu_names_a_missing_out(out):
    """Before: out=None gave 'expected str, bytes or os.PathLike object' (after generating
    the C); now the folder is checked first and named."""
    from ehservo.export import export_fmu
    from ehservo.io.atomic import OutputPathError

    with pytest.raises(OutputPathError, match="out"):
        export_fmu(out, method="central")


# ---- the delimited writer: the same numbers whichever formatter writes them ----------------

def test_write_delimited_tiny_and_huge_values_are_12_digits_with_and_without_pyarrow(
        monkeypatch):
    """Before: with pyarrow, |v| < 1e-11 or >= 1e34 was written with 17 digits, without it
    with 12 (numpy.savetxt "%.12g"): ``ehservo diff -o`` gave other numbers (e.g. an
    acceleration of 1.3877787807814457e-17 against 1.38777878078e-17) by install."""
    import io
    import sys

    from ehservo.io import writers as W

    v = np.array([1.3877787807814457e-17, -7.0373523580699254e-12, 6.40422650443282e-30,
                  -1.2654214710460525e35, 5e-324, 1.7976931348623157e308, 0.1, 1 / 3])
    got = {}
    for pyarrow in (True, False):
        if not pyarrow:
            monkeypatch.setitem(sys.modules, "pyarrow", None)
        buf = io.BytesIO()
        W.write_delimited(buf, ["x"], [v], ",")
        got[pyarrow] = np.array([float(x) for x in buf.getvalue().decode().split()[1:]])
    want = np.array([float(f"{x:.12g}") for x in v])
    assert np.array_equal(got[False], want)
    assert np.array_equal(got[True], want)


# ---- excite: --margin is in mm, and its messages say so ------------------------------------

@pytest.mark.parametrize("margin, want", [("-5", "got -5 mm"), ("200", "[0, 165] mm"),
                                          ("165", "--margin 165 mm leaves too little")])
def test_excite_margin_messages_are_in_the_flags_unit(tmp_path, margin, want):
    """Before: ``--margin -5`` said "must be in [0, 0.165], got -0.005" (metres for a flag in
    mm) and ``--margin 165`` named chirp_amplitude, which has no flag."""
    out = tmp_path / "plan.csv"
    r = CliRunner().invoke(main, ["excite", "--margin", margin, "--out", str(out)])
    assert r.exit_code == 2, r.output
    assert want in r.output and "Traceback" not in r.output
    assert not out.exists()


# ---- export-fmu: options that would be silently left out are refused -----------------------

@pytest.mark.parametrize("args, flag", [
    (["--plant", "--order", "3"], "--order"),
    (["--plant", "--L", "5"], "--L"),
    (["--controller", "backstepping", "--order", "1"], "--order"),
    (["--controller", "backstepping", "-M", "gamma=2"], "--method-option"),
])
def test_export_fmu_refuses_options_it_would_ignore(tmp_path, args, flag):
    """Before: each wrote an FMU, exit 0, without the option (no differentiator to take it)."""
    out = tmp_path / "o"
    r = CliRunner().invoke(main, ["export-fmu", *args, "--out", str(out)])
    assert r.exit_code == 2, r.output
    assert flag in r.output and "Traceback" not in r.output
    assert not out.exists()


def test_fmu_levant_whose_estimates_overflow_is_an_error(tmp_path):
    """Levant with L = 1e300 diverges at its third sample (DivergedError in Python, exit 3
    in export-c's filter); the FMU gave NaN with status OK before."""
    pytest.importorskip("fmpy")
    from fmpy.fmi1 import FMICallException

    from ehservo.export import export_fmu

    sl = _slave(export_fmu(tmp_path / "lv", method="levant", L=1e300).path)
    try:
        with pytest.raises(FMICallException):
            for k in range(5):
                sl.set({"y": 0.0})
                sl.step(k * 1e-3, 1e-3)
    finally:
        sl.close()


def test_identify_known_with_a_second_table_names_only_that_table(tmp_path):
    """Before: [plant] beside [controller] said "unknown key(s) ['controller', 'plant']"."""
    d = _log()
    log = tmp_path / "log.csv"
    write_columns(log, d)
    kp = tmp_path / "known.toml"
    kp.write_text("[plant]\nl = 0.33\n[controller]\nc1 = 40\n")
    out = tmp_path / "out"
    r = CliRunner().invoke(main, ["identify", str(log), "--known", str(kp), "--out", str(out)])
    assert r.exit_code == 2, r.output
    assert "['controller']" in r.output and "'plant'" not in r.output
    assert not out.exists()


def test_export_fmu_does_not_write_through_a_symlink_at_its_temporary_name(tmp_path):
    """Before: the FMU was first written to the fixed name ``.<name>.fmu.tmp`` in --out,
    following a symlink there (here: over a file outside the folder)."""
    from ehservo.export import export_fmu

    out = tmp_path / "o"
    out.mkdir()
    victim = tmp_path / "victim.txt"
    victim.write_text("keep")
    (out / ".ehservo_central.fmu.tmp").symlink_to(victim)
    res = export_fmu(out, method="central")
    assert victim.read_text() == "keep"
    assert res.path.is_file() and not res.path.is_symlink()


# ---- generated filters read decimal numbers only, as ehservo.io does ------------------------

@pytest.mark.parametrize("kw, line", [({"method": "central"}, "0x10"),
                                      ({"method": "ard"}, "0X1p3"),
                                      ({"controller": "linear"}, " ".join(["0"] * 10 + ["0x1"]))])
def test_generated_filter_refuses_hexadecimal_input(tmp_path, kw, line):
    """Before: strtod read "0x10" as 16 (exit 0) where ehservo.io refuses the cell."""
    import subprocess

    from ehservo.export import compile_c, export_c
    from ehservo.export._build import find_compiler

    if find_compiler() is None:
        pytest.skip("no C compiler on PATH")
    res = export_c(tmp_path / "c", **kw)
    exe = compile_c(res.out, res.name)
    n = 1 if "method" in kw else 11
    ok = subprocess.run([str(exe)], input=(" ".join(["0"] * n) + "\n").encode(),
                        capture_output=True, timeout=60)
    assert ok.returncode == 0, ok
    p = subprocess.run([str(exe)], input=f"{' '.join(['0'] * n)}\n{line}\n".encode(),
                       capture_output=True, timeout=60)
    assert p.returncode == 2, p
    assert b"stdin line 2" in p.stderr and b"hexadecimal" in p.stderr
    assert len(p.stdout.splitlines()) == 1


def test_export_fmu_without_fmpy_names_the_extra_exit_2(tmp_path, monkeypatch):
    """Before: exit 1 with "pip install fmpy"; sweep and tune name their extra with exit 2."""
    import sys

    monkeypatch.setitem(sys.modules, "fmpy", None)
    out = tmp_path / "o"
    r = CliRunner().invoke(main, ["export-fmu", "--method", "central", "--out", str(out)])
    assert r.exit_code == 2, r.output
    assert 'pip install "ehservo[fmu]"' in r.output and "Traceback" not in r.output
    assert not out.exists()


def test_fit_names_given_twice_are_one_parameter():
    """Before: fit=("R", "R") refined two copies of R (its interval came out wider than
    with fit=("R",): -1.552e-07 .. 2.700e-07 against -1.501e-07 .. 2.648e-07)."""
    twice = fit(_log(), BenchParams(), fit=("R", "R"), max_nfev=2)
    once = fit(_log(), BenchParams(), fit=("R",), max_nfev=2)
    assert list(twice.estimates) == ["R"]
    assert twice.estimates == once.estimates and twice.intervals == once.intervals


def test_fmu_differentiator_dt_other_than_its_step_is_refused(fmu_dir):
    """Before: the start value ard.dt = 0.002 was taken while the FMU steps by 0.001 s: the
    velocity of a 0.1 m/s ramp came out 0.05 m/s, status OK."""
    from fmpy.fmi1 import FMICallException

    with pytest.raises(FMICallException):
        _slave(fmu_dir["ard"], **{"ard.dt": 0.002}).close()
    with pytest.raises(FMICallException):
        _slave(fmu_dir["law"], **{"ard.dt": 0.002}).close()
    sl = _slave(fmu_dir["ard"], **{"ard.dt": 1e-3})  # the exported value itself is fine
    sl.close()


@pytest.mark.parametrize("kw, exc, match", [
    ({"dt": 0.0}, ValueError, "dt"), ({"dt": "1e-3"}, ValueError, "dt"),
    ({"duration": float("nan")}, ValueError, "duration"),
    ({"duration": 1e9}, ValueError, "duration"), ({"duration": -1.0}, ValueError, "duration"),
])
def test_cosimulate_checks_dt_and_duration(fmu_dir, kw, exc, match):
    """Before: dt = 0 was a ZeroDivisionError, duration = 1e9 a MemoryError, NaN a
    ValueError from numpy ("cannot convert float NaN to integer")."""
    from ehservo.export import cosimulate
    from ehservo.trajectories import Sine

    with pytest.raises(exc, match=match):
        cosimulate(fmu_dir["law"], fmu_dir["plant"], Sine(0.01, 1.0), **kw)


def test_excite_option_without_a_flag_says_how_to_set_it(tmp_path):
    """Before: a bench with a small valve said "slow_speed 0.005 m/s must be below ...", an
    option the command has no flag for, and nothing more."""
    params = tmp_path / "p.toml"
    params.write_text("[plant]\nR = 1e-10\n")
    out = tmp_path / "plan.csv"
    r = CliRunner().invoke(main, ["excite", "--params", str(params), "--out", str(out)])
    assert r.exit_code == 2, r.output
    assert "slow_speed has no flag" in r.output and "experiment(params, slow_speed=" in r.output
    assert not out.exists()


def test_diff_to_stdout_that_cannot_take_it_says_stdout(tmp_path):
    """Before: stdout that could take only 64 KiB got 64 KiB of the CSV and exit 0 (the
    buffered writer's short count was not checked, pyarrow's blocks are large writes); a
    failed write to ``-o -`` also said "no output file was changed (... renamed ...)"."""
    import os
    import resource
    import signal
    import subprocess
    import sys

    t = np.arange(20000) * 1e-3
    src = tmp_path / "in.csv"
    write_columns(src, {"t": t, "y": 0.01 * np.sin(3 * t)})

    def limit():  # stdout is a file in tmp_path that may not grow beyond 64 KiB
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (1 << 16, 1 << 16))

    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    with open(tmp_path / "stdout.csv", "wb") as fh:
        p = subprocess.run([sys.executable, "-m", "ehservo.cli", "diff", str(src), "-c", "y",
                            "-t", "t", "-o", "-"], stdout=fh, stderr=subprocess.PIPE,
                           preexec_fn=limit, env=env, timeout=300)
    err = p.stderr.decode()
    assert p.returncode == 2, err
    assert "--out - (stdout)" in err and "renamed" not in err and "Traceback" not in err

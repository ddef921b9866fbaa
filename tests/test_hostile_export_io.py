"""Hostile inputs, round 2 (issue 24, cases 5, 8, 12, 14, 18, 19 and part of 20): generated C
and Makefiles that paths and options cannot inject into, generated filters that refuse
out-of-range input as the Python classes do, the library enforcing the CLI's ranges, bounded
CSV parsing, BenchParams cross-field checks in sweep specs, ``diff --compare -O`` routing,
library TypeErrors and Ctrl-C.

Every C test compiles the generated code with the real compiler (``make`` where the case is
about the Makefile, else ``compile_c`` with the strict flags) and runs the program.
"""

from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from click.testing import CliRunner

from ehservo.cli import main
from ehservo.export import compile_c, export_c, find_compiler

CLI = [sys.executable, "-m", "ehservo.cli"]
needs_cc = pytest.mark.skipif(find_compiler() is None, reason="no C compiler on PATH")
needs_make = pytest.mark.skipif(shutil.which("make") is None or find_compiler() is None,
                                reason="no make / C compiler on PATH")


def cli(*args):
    res = CliRunner().invoke(main, [str(a) for a in args])
    assert "Traceback" not in res.output, res.output
    return res


def refused(res, *words):
    assert res.exit_code == 2, res.output
    assert "Error:" in res.output, res.output
    for w in words:
        assert w in res.output, (w, res.output)


def feed(exe, text: bytes | str):
    data = text.encode() if isinstance(text, str) else text
    return subprocess.run([str(exe)], input=data, capture_output=True, timeout=60)


def make(folder):
    return subprocess.run(["make", "-C", str(folder)], capture_output=True, text=True,
                          timeout=300)


# ------------------------------------------------------------ case 8: injection ----------
INJECT = "d\nall: ; touch PWNED\n#"


@needs_make
def test_out_with_newlines_cannot_inject_a_makefile_rule(tmp_path):
    out = tmp_path / (INJECT + "/*x")  # a newline rule, and '/*' for -Werror=comment
    res = cli("export-c", "-m", "ard", "--out", out)
    assert res.exit_code == 0, res.output
    proc = make(out)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert not (out / "PWNED").exists() and not list(tmp_path.rglob("PWNED"))
    assert (out / "ehservo_ard_filter").is_file()
    mk = (out / "Makefile").read_text()
    assert "\nall: ; touch" not in mk and "--out" in mk
    assert all(ln.startswith("#") for ln in mk.split("\n\n")[0].splitlines())


@needs_make
def test_command_argument_and_options_with_newlines_are_inert(tmp_path):
    cmd = "x\nall: ; touch PWNED\n# /* */ ??/ trailing \\"
    out = tmp_path / "cmd"
    export_c(out, method="levant", L=5.0, command=cmd)
    proc = make(out)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert not (out / "PWNED").exists()
    out2 = tmp_path / "opt"
    res = cli("export-c", "-c", "backstepping", "-O", "c1=40\n", "--out", out2)
    assert res.exit_code == 0, res.output
    proc = make(out2)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    with pytest.raises(TypeError, match="command"):
        export_c(tmp_path / "t", method="ard", command=5)


# ------------------------------------------------ case 5: out-of-range filter input --------
@pytest.fixture(scope="module")
def filters(tmp_path_factory):
    """Compiled filters (strict flags), one per key, built on first use."""
    cache = {}

    def get(key, **kw):
        if key not in cache:
            res = export_c(tmp_path_factory.mktemp(key) / "c", **kw)
            cache[key] = compile_c(res.out, res.name)
        return cache[key]

    return get


@needs_cc
def test_ard_filter_refuses_what_python_refuses(filters):
    exe = filters("ard", method="ard")
    p = feed(exe, "1\n2\n1e308\n3\n")
    assert p.returncode == 2, p
    assert len(p.stdout.decode().splitlines()) == 2 and b"nan" not in p.stdout
    err = p.stderr.decode()
    assert "stdin line 3" in err and "exceeds 1e+150" in err and err.count("\n") == 1
    assert feed(exe, "1\n1e150\n-1e150\n").returncode == 0  # the bound itself is accepted


@needs_cc
def test_float_filters_refuse_what_does_not_fit(filters):
    exe = filters("ard_f", method="ard", precision="float")
    for x in ("1e39", "1e20"):
        p = feed(exe, f"1\n{x}\n")
        assert p.returncode == 2 and b"nan" not in p.stdout, p
        assert b"stdin line 2" in p.stderr and b"exceeds 1e+15" in p.stderr
    law = filters("bs_f", controller="backstepping", precision="float")
    p = feed(law, " ".join(["0"] * 10 + ["1e39"]) + "\n")
    assert p.returncode == 2 and b"stdin line 1" in p.stderr, p


@needs_cc
def test_diverging_filter_exits_3_not_nan(filters):
    from ehservo.differentiators import DivergedError, Levant

    with pytest.raises(DivergedError):  # what Python does with it
        Levant(1e-3, order=2, L=1e300).run(np.zeros(100))
    exe = filters("levant_big", method="levant", L=1e300)
    p = feed(exe, "0\n" * 100)
    assert p.returncode == 3, p
    assert b"nan" not in p.stdout.lower() and b"inf" not in p.stdout.lower()
    assert b"diverged" in p.stderr


@needs_cc
def test_nul_byte_in_an_input_line_is_refused(filters):
    exe = filters("ard", method="ard")
    p = feed(exe, b"1\n2\x00 junk\n3\n")
    assert p.returncode == 2 and b"stdin line 2" in p.stderr and b"NUL" in p.stderr, p
    p = feed(exe, "1\n" + "1" * 5000 + "\n")
    assert p.returncode == 2 and b"longer than 4094" in p.stderr


def test_library_enforces_the_cli_dt_range(tmp_path):
    from ehservo import differentiate
    from ehservo.checks import DT_RANGE
    from ehservo.cli._common import DT_RANGE as CLI_RANGE
    from ehservo.differentiators import ARD

    assert CLI_RANGE is DT_RANGE
    for dt in (1e-300, 1e300):
        with pytest.raises(ValueError, match="dt"):
            export_c(tmp_path / "x", method="ard", dt=dt)
        with pytest.raises(ValueError, match="dt"):
            ARD(dt)
        with pytest.raises(ValueError, match="dt"):
            differentiate(np.zeros(10), dt, method="central")
    assert not (tmp_path / "x").exists()


# ---------------------------------------------- case 19: float overflow at generation ------
@pytest.mark.parametrize(("args", "word"), [
    (["-m", "levant", "--L", "1e300"], "L = 1e+300"),
    (["-m", "ard", "-O", "tau_m=1e300"], "tau_m"),
    (["-m", "super_twisting", "--L", "1e300"], "L = 1e+300"),
    (["-c", "backstepping", "-O", "beta=1e300"], "beta"),
])
def test_float_export_refuses_values_beyond_float(tmp_path, args, word):
    out = tmp_path / "f"
    refused(cli("export-c", *args, "--float", "--out", out), word, "single precision")
    assert not out.exists()


# ---------------------------------------------- case 12: CSV cells, linear parsing ---------
def test_huge_digit_cell_fails_fast_with_a_bounded_message(tmp_path):
    from ehservo.io import SignalFileError, read_signal

    p = tmp_path / "big.csv"
    p.write_text("t,x\n0,1\n1," + "1" * 100_000 + "x\n2,3\n")
    t0 = time.perf_counter()
    with pytest.raises(SignalFileError) as err:
        read_signal(p, "x", dt=1e-3)
    took = time.perf_counter() - t0
    assert took < 10, took  # measured 0.5 s; the quadratic regex took > 60 s
    msg = str(err.value)
    assert "row 2" in msg and "100001 characters" in msg and len(msg) < 300


def test_number_regex_is_linear():
    from ehservo.io._table import _NUMBER

    t0 = time.perf_counter()
    assert _NUMBER.fullmatch("1" * 20_000 + "x") is None
    assert _NUMBER.fullmatch("1" * 20_000 + ".5e3")
    assert time.perf_counter() - t0 < 2  # quadratic: 10 000 digits took 2.6 s


def test_nul_filled_file_fails_fast_in_little_memory(tmp_path):
    p = tmp_path / "zeros.csv"
    with p.open("wb") as fh:  # 200 MB of NUL bytes (sparse: no disk used)
        fh.truncate(200_000_000)
    # the peak RSS of this interpreter: VmHWM of /proc/self/status (ru_maxrss would keep the
    # forked parent's peak across exec, a whole pytest worker's under xdist)
    code = ("import sys\nfrom ehservo.io import read_signal, SignalFileError\n"
            "try:\n    read_signal(sys.argv[1], 'x', dt=1e-3)\n"
            "except SignalFileError as e:\n    print(e)\n"
            "print(next(ln.split()[1] for ln in open('/proc/self/status') "
            "if ln.startswith('VmHWM:')))\n")
    r = subprocess.run([sys.executable, "-c", code, str(p)], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    msg, rss_kb = r.stdout.splitlines()
    assert "NUL" in msg and "line 1" in msg and len(msg) < 300
    assert int(rss_kb) < 600_000, rss_kb  # measured 177 MB (113 MB imports); before: 2.3 GB


def test_nul_after_the_first_lines_is_refused_by_line(tmp_path):
    from ehservo.io import SignalFileError, read_signal

    rows = [f"{i},{i}.5,ok" for i in range(100)]
    rows[70] = "70,70.5,o\x00k"  # in a column that is not read
    p = tmp_path / "n.csv"
    p.write_text("t,x,note\n" + "\n".join(rows) + "\n")
    with pytest.raises(SignalFileError, match="line 72 holds a NUL byte"):
        read_signal(p, "x", time_column="t")


def test_huge_column_names_are_cut_in_messages(tmp_path):
    from ehservo.io import SignalFileError, read_signal

    p = tmp_path / "h.csv"
    p.write_text("t," + "y" * 1_000_000 + "\n0,1\n1,2\n")
    with pytest.raises(SignalFileError) as err:
        read_signal(p, "x", dt=1e-3)
    assert len(str(err.value)) < 400 and "1000000 characters" in str(err.value)


# ---------------------------------------------- case 14: BenchParams cross-field -----------
SPEC = """[sweep]
runs = 2
trajectory = "quintic"
controller = "backstepping"
differentiator = "ard"
duration = 1.5
[trajectory]
hold_before = 0.2
move_time = 0.6
hold_after = 0.7
[plant]
"""


@pytest.mark.parametrize(("plant", "words"), [
    ("pT = 50e5\npP = 30e5\n", ["pT", "pP"]),
    # each value alone fits the defaults (p_min 0.1 bar, pT 1 bar); together they do not
    ("p_min = 0.6e5\npT = 0.5e5\n", ["p_min", "pT"]),
    ("pT = 0.5e5\np_min = { uniform = [0.05e5, 0.6e5] }\n", ["p_min", "pT"]),
])
def test_sweep_plant_cross_field_is_exit_2(tmp_path, plant, words):
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC + plant)
    res = cli("sweep", spec, "--out", tmp_path / "o")
    refused(res, *words)
    assert not (tmp_path / "o").exists()


def test_benchparams_cross_field_names_the_fields():
    from ehservo.plant import BenchParams

    with pytest.raises(ValueError, match=r"pP must be > pT"):
        BenchParams(pT=50e5, pP=30e5)
    with pytest.raises(ValueError, match=r"p_min must be < pT"):
        BenchParams(p_min=2e5)


# ---------------------------------------------- case 18: compare options -------------------
@pytest.fixture(scope="module")
def noisy():
    t = np.arange(3000) * 1e-3
    return 0.05 * np.sin(2 * t) + 1e-6 * np.random.default_rng(0).normal(size=t.size)


def test_compare_routes_options_to_the_methods_that_take_them(noisy):
    from ehservo.differentiators import compare

    c = compare(noisy, 1e-3, options={"q": 100.0, "r": 3.3e-11})
    ran = {r.name for r in c.runs}
    assert {"kalman", "ard", "central", "levant"} <= ran, c.skipped
    assert all("unexpected keyword" not in s.reason for s in c.skipped), c.skipped
    with pytest.raises(ValueError, match="bogus"):
        compare(noisy, 1e-3, options={"bogus": 1.0})


def test_compare_never_gives_kalman_an_L(noisy):
    from ehservo.differentiators import compare

    c = compare(noisy, 1e-3)
    reasons = {s.name: s.reason for s in c.skipped}
    assert "'L'" not in reasons.get("kalman", ""), reasons
    c = compare(noisy, 1e-3, ["kalman", "levant"], L=50.0, options={"q": 100.0, "r": 1e-12})
    assert {r.name for r in c.runs} == {"kalman", "levant"}, c.skipped


def test_cli_diff_compare_with_kalman_options(tmp_path, noisy):
    p = tmp_path / "s.csv"
    np.savetxt(p, noisy, header="x", comments="")
    res = cli("diff", p, "-c", "x", "--dt", "1e-3", "--compare", "-O", "q=100",
              "-O", "r=3.3e-11", "--out", tmp_path / "o.csv")
    assert res.exit_code == 0, res.output
    assert "unexpected keyword" not in res.output and "kalman" in res.output
    refused(cli("diff", p, "-c", "x", "--dt", "1e-3", "--compare", "-O", "bogus=1",
                "--out", tmp_path / "o2.csv"), "bogus")


# ---------------------------------------------- case 20: types, bounds, Ctrl-C -------------
def test_library_type_errors(tmp_path):
    from ehservo.io import read_signal
    from ehservo.simulation import simulate

    with pytest.raises(TypeError, match="trajectory"):
        simulate(None)
    p = tmp_path / "a.csv"
    p.write_text("x\n1\n2\n3\n")
    with pytest.raises(TypeError, match="column"):
        read_signal(p, None, dt=1e-3)
    with pytest.raises(TypeError, match="time_column"):
        read_signal(p, "x", time_column=3)


def test_simulate_bounds_substeps_and_duration():
    from ehservo.checks import MAX_DURATION_S, MAX_SUBSTEPS
    from ehservo.cli.run import MAX_DURATION_S as CLI_MAX
    from ehservo.simulation import simulate
    from ehservo.trajectories import Sine

    assert CLI_MAX is MAX_DURATION_S
    traj = Sine(0.01, 1.0, duration=2.0)
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=f"n_sub must be an integer <= {MAX_SUBSTEPS}"):
        simulate(traj, n_sub=10**9)
    with pytest.raises(ValueError, match="duration"):
        simulate(traj, duration=1e6)
    with pytest.raises(ValueError, match="sub-steps"):  # 3.6e6 ticks x 1000: ~30 minutes
        simulate(traj, duration=3600.0, n_sub=1000)
    assert time.perf_counter() - t0 < 5


def test_compare_refuses_bad_t_and_string_dt(noisy):
    from ehservo.differentiators import compare

    with pytest.raises(ValueError, match="t must be 3000"):
        compare(noisy, 1e-3, ["central"], t=np.arange(10.0))
    with pytest.raises(ValueError, match="dt"):
        compare(noisy, "1e-3", ["central"])


def test_ctrl_c_during_run_start_up_exits_130(tmp_path):
    code = ("import sys, ehservo.cli\nprint('ready', flush=True)\n"
            "ehservo.cli.main(sys.argv[1:], prog_name='ehservo')\n")
    p = subprocess.Popen([sys.executable, "-c", code, "run", "--duration", "600", "--out",
                          str(tmp_path / "r")], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    assert p.stdout.readline().strip() == "ready"
    time.sleep(0.2)  # inside the command: parsing, building or simulating (600 s of run)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=300)
    assert p.returncode == 130, (out, err)
    assert "Traceback" not in err and "Aborted" not in err and "interrupted" in err
    assert not (tmp_path / "r").exists()


def test_long_valid_number_cells_read_alike_on_both_paths(tmp_path):
    """The pyarrow fast path and the strict reader agree on long valid cells (no length
    refusal in one only); a blank line inside the data forces the strict reader."""
    from ehservo.io import read_signal

    cell = "1." + "0" * 100_000 + "1"
    fast, strict = tmp_path / "f.csv", tmp_path / "s.csv"
    fast.write_text(f"x\n1\n{cell}\n2\n")
    strict.write_text(f"x\n1\n\n{cell}\n2\n")
    t0 = time.perf_counter()
    for p in (fast, strict):
        assert read_signal(p, "x", dt=1e-3)[1].tolist() == [1.0, 1.0, 2.0]
    assert time.perf_counter() - t0 < 10


def test_simulate_refuses_or_reports_what_run_refuses():
    """A sine at or above Nyquist is refused; a reference beyond the stroke is a study the
    library runs, but never silently: a HealthWarning and a count in the metrics."""
    from ehservo.simulation import simulate
    from ehservo.simulation.health import HealthWarning
    from ehservo.trajectories import HoldMoveHold, Sine

    for tr in (Sine(0.2, 1.0, duration=2.0), HoldMoveHold(0.2, 0.5)):  # stroke +-0.165 m
        with pytest.warns(HealthWarning, match="stroke"):
            r = simulate(tr)
        assert r.metrics["ref_outside_stroke_ticks"] > 0
    with pytest.raises(ValueError, match="Nyquist"):
        simulate(Sine(0.01, 600.0, duration=2.0))


def test_ctrl_c_interrupts_a_long_simulate_at_once():
    """1e8 sub-steps (about a minute of compiled loop): SIGINT raises KeyboardInterrupt in
    the caller within seconds, not after the loop."""
    code = ("import os, sys, time\n"
            "from ehservo.simulation import simulate\n"
            "from ehservo.trajectories import Sine\n"
            "tr = Sine(0.01, 1.0, duration=2.0)\n"
            "simulate(tr)\n"  # compiled (or loaded from numba's cache) before 'ready'
            "print('ready', flush=True)\n"
            "try:\n"
            "    simulate(tr, duration=99.0, n_sub=1000)\n"
            "    print('finished', flush=True)\n"
            "except KeyboardInterrupt:\n"
            "    print('interrupted', time.perf_counter(), flush=True)\n"
            "    os._exit(0)\n")
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "ready", p.stderr.read()
        time.sleep(0.5)
        sent = time.perf_counter()
        p.send_signal(signal.SIGINT)
        word, when = p.stdout.readline().split()
        assert word == "interrupted"
        assert float(when) - sent < 5, float(when) - sent  # measured 0.2 ms
    finally:
        p.kill()
        p.wait()

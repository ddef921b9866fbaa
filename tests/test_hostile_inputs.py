"""Hostile and careless inputs (issue 14), driven through the real commands as subprocesses:
exit status, one message without a traceback, and what is on disk afterwards (content, file
type and mode). FIFOs, device nodes, sockets and symlinks are made here in tmp_path; no test
touches a system device. Full disks are simulated with RLIMIT_FSIZE in the child process."""

from __future__ import annotations

import json
import os
import resource
import signal
import socket
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

CLI = [sys.executable, "-m", "ehservo.cli"]


def cli(*args, cwd=None, preexec=None, timeout=300):
    return subprocess.run(CLI + [str(a) for a in args], capture_output=True, text=True,
                          cwd=cwd, preexec_fn=preexec, timeout=timeout)


def refused(r, *words, status=2):
    """Exit ``status``, no traceback, one 'Error:' message holding every word."""
    both = r.stdout + r.stderr
    assert r.returncode == status, both
    assert "Traceback" not in both, both
    assert r.stderr.count("Error:") == 1, r.stderr
    for w in words:
        assert w in r.stderr, (w, r.stderr)


def strict_json(path: Path):
    """Parse refusing NaN / Infinity (what a strict JSON parser does)."""
    def bad(c):
        raise AssertionError(f"{path}: non-standard JSON constant {c}")
    return json.loads(path.read_text(), parse_constant=bad)


@pytest.fixture
def good(tmp_path):
    t = np.arange(400) * 1e-3
    p = tmp_path / "good.csv"
    np.savetxt(p, np.column_stack([t, 0.01 * np.sin(5 * t)]), delimiter=",",
               header="time,pos", comments="")
    return p


def diff_args(good, *more):
    return ["diff", good, "-c", "pos", "-t", "time", "-m", "central", *more]


def no_temporaries(folder: Path):
    left = [p.name for p in folder.iterdir() if p.name.startswith(".")]
    assert not left, left


# --- item 1: --out never destroys what it should not ----------------------------------------


def test_fifo_is_refused_even_with_force(good, tmp_path):
    f = tmp_path / "f"
    os.mkfifo(f)
    refused(cli(*diff_args(good, "-o", f, "--force"), timeout=60), "FIFO", "only a regular")
    assert stat.S_ISFIFO(os.lstat(f).st_mode)
    no_temporaries(tmp_path)


@pytest.mark.skipif(os.geteuid() != 0, reason="mknod of a device node needs root")
def test_device_node_is_refused_even_with_force(good, tmp_path):
    dev = tmp_path / "dev"
    os.mknod(dev, stat.S_IFCHR | 0o600, os.makedev(1, 3))  # our own node, in tmp_path
    refused(cli(*diff_args(good, "-o", dev, "--force")), "character device")
    assert stat.S_ISCHR(os.lstat(dev).st_mode)


def test_socket_is_refused(good, tmp_path):
    sock_path = tmp_path / "s"
    s = socket.socket(socket.AF_UNIX)
    s.bind(str(sock_path))
    try:
        refused(cli(*diff_args(good, "-o", sock_path, "--force")), "socket")
        assert stat.S_ISSOCK(os.lstat(sock_path).st_mode)
    finally:
        s.close()


def test_dangling_symlink_is_not_clobbered(good, tmp_path):
    link = tmp_path / "d.csv"
    link.symlink_to("missing.csv")
    for extra in ([], ["--force"]):
        refused(cli(*diff_args(good, "-o", link, *extra)), "symlink", "dangling")
        assert link.is_symlink() and os.readlink(link) == "missing.csv"
        assert not (tmp_path / "missing.csv").exists()


def test_symlink_to_a_file_is_followed_and_kept(good, tmp_path):
    target = tmp_path / "target.csv"
    target.write_text("old\n")
    target.chmod(0o640)
    link = tmp_path / "link.csv"
    link.symlink_to(target.name)
    refused(cli(*diff_args(good, "-o", link)), "already exists", "--force")
    assert target.read_text() == "old\n"
    r = cli(*diff_args(good, "-o", link, "--force"))
    assert r.returncode == 0, r.stderr
    assert link.is_symlink() and os.readlink(link) == target.name
    assert target.read_text().startswith("time [s],pos")
    assert stat.S_IMODE(target.stat().st_mode) == 0o640
    no_temporaries(tmp_path)


def test_directory_is_refused_even_with_force(good, tmp_path):
    d = tmp_path / "adir"
    d.mkdir()
    refused(cli(*diff_args(good, "-o", d, "--force")), "directory")
    assert d.is_dir() and not any(d.iterdir())


@pytest.mark.parametrize("mask", [0o022, 0o027, 0o077])
def test_new_files_get_the_umask_mode(good, tmp_path, mask):
    out, fig = tmp_path / "o.csv", tmp_path / "o.png"
    r = cli(*diff_args(good, "-o", out, "-p", fig), preexec=lambda: os.umask(mask))
    assert r.returncode == 0, r.stderr
    for p in (out, fig):
        assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~mask, (p, oct(p.stat().st_mode))


def test_force_keeps_the_old_mode(good, tmp_path):
    out = tmp_path / "o.csv"
    out.write_text("old\n")
    out.chmod(0o604)
    r = cli(*diff_args(good, "-o", out, "--force"))
    assert r.returncode == 0, r.stderr
    assert stat.S_IMODE(out.stat().st_mode) == 0o604
    assert out.read_text().startswith("time [s],pos")


# --- item 7: atomic outputs on a full disk / interrupted ------------------------------------


def _fsize_limit(nbytes):
    def pre():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # write() fails with EFBIG instead
        resource.setrlimit(resource.RLIMIT_FSIZE, (nbytes, nbytes))
    return pre


def test_diff_out_on_full_disk_keeps_the_old_file(good, tmp_path):
    out = tmp_path / "o.csv"
    out.write_text("previous\n")
    r = cli(*diff_args(good, "-o", out, "--force"), preexec=_fsize_limit(2000))
    refused(r, "cannot write output", "no output file was changed")
    assert out.read_text() == "previous\n"
    no_temporaries(tmp_path)


def test_run_out_on_full_disk_keeps_the_previous_run(tmp_path):
    out = tmp_path / "run"
    r = cli("run", "--duration", "1.5", "--out", out)
    assert r.returncode == 0, r.stderr
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert set(before) == {"metrics.json", "timeseries.csv", "run.png"}
    r = cli("run", "--duration", "1.5", "--seed", "7", "--out", out,
            preexec=_fsize_limit(50_000))
    refused(r, "--out", "cannot write there", "previous complete run")
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    no_temporaries(tmp_path)


def test_run_out_new_folder_on_full_disk_leaves_nothing(tmp_path):
    out = tmp_path / "new"
    refused(cli("run", "--duration", "1.5", "--out", out, preexec=_fsize_limit(50_000)),
            "nothing was written")
    assert not out.exists()
    no_temporaries(tmp_path)


def test_paper_interrupted_leaves_the_previous_set(tmp_path):
    out = tmp_path / "res"
    (out / "figures").mkdir(parents=True)
    (out / "figures" / "old.png").write_bytes(b"old figure")
    (out / "metrics.json").write_text('{"previous": true}\n')
    (out / "report.md").write_text("previous report\n")
    (out / "notes.txt").write_text("mine\n")  # not part of the set: must survive anyway
    before = {str(p.relative_to(out)): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    proc = subprocess.Popen(CLI + ["paper", "--quick", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # the signal comes once the new set is being written (its temporary folder beside res
    # exists: the runs are done, the figures and side studies under way), the moment the
    # previous set is most at risk, instead of after a fixed 6 s, which a faster command
    # outruns; should the folder come and go between two looks, the command finishes and
    # the complete-new-set branch below holds
    deadline = time.monotonic() + 240
    while not list(tmp_path.glob(".res.*.tmp")) and proc.poll() is None:
        assert time.monotonic() < deadline, "ehservo paper --quick wrote nothing in 240 s"
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    after = {str(p.relative_to(out)): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    if proc.returncode == 0:  # finished before the signal: a complete new set
        assert "previous" not in (out / "metrics.json").read_text()
        assert not (out / "figures" / "old.png").exists()
        assert after["notes.txt"] == b"mine\n"
    else:
        assert after == before, err
    no_temporaries(tmp_path)


# --- item 2: no tracebacks; arguments named ---------------------------------------------------


@pytest.mark.parametrize("args, words", [
    (["--dt", "1e-300"], ["--dt", "outside"]),
    (["--dt", "1e300"], ["--dt", "outside"]),
    (["-t", "time", "--time-scale", "1e-300"], ["--time-scale", "outside"]),
    (["--dt", "1e-3", "-O", "n_run=inf"], ["n_run=inf", "finite"]),
    (["--dt", "1e-3", "-m", "ard", "-O", "reference_dt=1e-300"], ["reference_dt"]),
    (["--dt", "1e-3", "-O", "order=3"], ["--order"]),
    (["--dt", "1e-3", "-m", "levant", "--L", "1", "-O", "L=5"], ["--L"]),
    (["--dt", "1e-3", "--time-scale", "2"], ["--time-scale", "ignored"]),
])
def test_diff_bad_options(good, args, words):
    r = cli("diff", good, "-c", "pos", *args)
    refused(r, *words)
    assert "multiple values" not in r.stderr


def test_long_line_in_the_sniffed_head(tmp_path):
    p = tmp_path / "long.csv"
    rows = ["time,pos,note"] + [f"{k * 1e-3:.3f},{k * 1e-4:.6f},x" for k in range(100)]
    rows[3] = rows[3][:-1] + "y" * 200_000  # a huge cell in a column nobody asked for
    p.write_text("\n".join(rows) + "\n")
    r = cli("diff", p, "-c", "pos", "-t", "time", "-m", "central")
    assert r.returncode == 0, r.stderr
    p.write_text("\n".join(rows[:3] + ["0.003," + "9" * 200_000 + ",x"] + rows[4:]) + "\n")
    refused(cli("diff", p, "-c", "pos", "-t", "time", "-m", "central"), "row 3 (line 4)")


@pytest.mark.parametrize("toml, words", [
    ("[sensors]\ny_noise = inf\n", ["[sensors]", "y_noise", "finite"]),
    ("[sensors]\nadc_bits = inf\n", ["[sensors]", "adc_bits"]),
    ("[sensors]\nadc_bits = 1e6\n", ["[sensors]", "adc_bits"]),
    ("[ard]\nn_run = inf\n", ["[ard]", "n_run"]),
    ("plant = 5\n", ["plant must be a table"]),
    ("[ard]\nrho = 'x'\n", ["[ard]", "rho"]),
])
def test_run_bad_params(tmp_path, toml, words):
    p = tmp_path / "p.toml"
    p.write_text(toml)
    refused(cli("run", "--params", p, "--out", tmp_path / "o"), *words)
    assert not (tmp_path / "o").exists()


def test_library_names_arguments_not_flags(tmp_path):
    from ehservo.differentiators.judges import estimate_L
    from ehservo.io import SignalFileError, load_signal

    p = tmp_path / "nan.csv"
    p.write_text("t,x\n0,1\n1,\n2,3\n")
    with pytest.raises(SignalFileError) as e:
        load_signal(p, "x", "t")
    assert "missing='fill'" in str(e.value) and "--" not in str(e.value)
    with pytest.raises(ValueError) as e:
        estimate_L(np.zeros((10, 4)), 2)
    assert "give L" in str(e.value) and "--L" not in str(e.value)
    r = cli("diff", p, "-c", "x", "-t", "t", "-m", "central")
    refused(r, "--fill", "--drop")


# --- item 3: a diverged run says so ------------------------------------------------------------


@pytest.mark.parametrize("args, toml", [
    (["--differentiator", "levant", "--L", "1e300"], None),
    ([], "[plant]\nM = 1e-9\n"),
])
def test_diverged_run_is_reported_not_hidden(tmp_path, args, toml):
    out = tmp_path / "o"
    if toml:
        (tmp_path / "p.toml").write_text(toml)
        args = [*args, "--params", tmp_path / "p.toml"]
    r = cli("run", *args, "--duration", "2", "--out", out)
    assert r.returncode == 3, r.stdout + r.stderr
    assert "Traceback" not in r.stderr and "DIVERGED at t = " in r.stderr
    m = strict_json(out / "metrics.json")["metrics"]
    assert m["diverged"] is True and 0.0 <= m["diverged_at_s"] < 2.0
    for k in ("mean_abs_error_m", "max_abs_error_m", "rms_error_m", "vel_rms_error"):
        assert m[k] is None, (k, m[k])  # diverged before the metrics window: no numbers


def test_divergence_exit_status_is_documented():
    from ehservo.cli._common import EXIT_DIVERGED

    text = cli("run", "--help").stdout
    assert "Exit status" in text and f"{EXIT_DIVERGED}  the loop DIVERGED" in text
    readme = (Path(__file__).parents[1] / "README.md").read_text()
    assert f"exit status {EXIT_DIVERGED}" in readme


def test_metrics_stop_at_the_divergence():
    from ehservo.simulation import compute_metrics

    t = np.arange(3000) * 1e-3
    y_ref = np.zeros_like(t)
    y = np.full_like(t, 1e-3)
    y[2500:] = np.nan  # diverges at 2.5 s
    z = np.zeros_like(t)
    m = compute_metrics(t, y, y_ref, z, z, z, z, z, stroke=0.3, t_from=1.0)
    assert m["diverged"] and m["diverged_at_s"] == pytest.approx(2.5)
    assert m["mean_abs_error_m"] == pytest.approx(1e-3) and m["max_abs_error_m"] == 1e-3
    y[:] = np.nan
    m = compute_metrics(t, y, y_ref, z, z, z, z, z, stroke=0.3, t_from=1.0)
    assert m["mean_abs_error_m"] is None and m["diverged_at_s"] == 0.0


# --- item 6: ARD range ---------------------------------------------------------------------------


def test_ard_scale_range_holds_or_is_refused():
    from ehservo.differentiators import ARD

    t = np.arange(0, 2, 1e-3)
    x = 0.1 * np.sin(np.pi * t)
    z = ARD(1e-3).run(x)
    for c in (1e149, 1e-129):
        zc = ARD(1e-3).run(x * c) / c
        np.testing.assert_allclose(zc, z, rtol=1e-9, atol=1e-9 * np.abs(z).max())
    for c, word in ((1e160, "exceeds"), (1e-160, "varies by only")):
        with pytest.raises(ValueError, match=f"^x: .*{word}"):
            ARD(1e-3).run(x * c)
    with pytest.raises(ValueError, match="x_k"):
        ARD(1e-3).step(1e200)


# --- item 8: large files -------------------------------------------------------------------------

_PEAK = r"""
import sys
from ehservo.io import load_signal

def status(key):
    return [int(l.split()[1]) for l in open("/proc/self/status") if l.startswith(key)][0]

load_signal(sys.argv[2], "position", "time")  # imports, thread pools
with open("/proc/self/clear_refs", "w") as fh:  # reset the peak (VmHWM) to the current RSS
    fh.write("5")
base = status("VmRSS:")
load_signal(sys.argv[1], "position", "time")
print(status("VmHWM:") - base)
"""


def _big_csv(path: Path, rows: int):
    t = np.round(np.arange(rows) * 1e-3, 6)
    x = np.round(0.05 * np.sin(t), 9)
    # the bytes of np.savetxt(fmt=["%.6f", "%.9f,ok"]), in half its time
    text = "\n".join([f"{a:.6f},{b:.9f},ok" for a, b in zip(t.tolist(), x.tolist(),
                                                           strict=True)])
    path.write_text("time,position,note\n" + text + "\n")
    return path.stat().st_size


def test_reading_memory_grows_at_most_twice_the_file(tmp_path):
    """Peak RSS growth of load_signal per file byte, marginal between 1e6 and 2e6 rows (so
    pyarrow's fixed ~40 MB of reader buffers cancels), stays below 2; the line-by-line
    reader needed about 14. (The 1e7-row figures: benchmarks/bench_read.py.)"""
    warm = tmp_path / "warm.csv"
    _big_csv(warm, 100)
    grow = {}
    for rows in (1_000_000, 2_000_000):
        p = tmp_path / f"{rows}.csv"
        size = _big_csv(p, rows)
        out = subprocess.run([sys.executable, "-c", _PEAK, str(p), str(warm)],
                             capture_output=True, text=True, check=True, timeout=300)
        grow[rows] = (size, int(out.stdout.strip()) * 1024)
    (s0, g0), (s1, g1) = grow[1_000_000], grow[2_000_000]
    assert (g1 - g0) / (s1 - s0) < 2.0, grow


def test_out_of_memory_is_a_clear_error(tmp_path):
    """Under an address-space limit just above what the process already uses, reading a
    1e6-row file fails at once with a message, exit 2 (not minutes of swapping)."""
    p, warm = tmp_path / "big.csv", tmp_path / "warm.csv"
    _big_csv(p, 1_000_000)
    _big_csv(warm, 100)
    code = (
        "import resource, sys\n"
        "import scipy.signal, matplotlib.pyplot\n"
        "from ehservo.cli import main\n"
        "from ehservo.io import load_signal\n"
        f"load_signal({str(warm)!r}, 'position', 'time')  # imports and thread pools first\n"
        "vm = [int(l.split()[1]) for l in open('/proc/self/status') if l.startswith('VmSize')]\n"
        "lim = vm[0] * 1024 + (8 << 20)\n"
        "resource.setrlimit(resource.RLIMIT_AS, (lim, resource.RLIM_INFINITY))\n"
        f"main(['diff', {str(p)!r}, '-c', 'position', '-t', 'time', '-m', 'central'])\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=300)
    refused(r, "not enough memory")


# --- item 9 and beyond -----------------------------------------------------------------------


@pytest.mark.parametrize("cell", ["1_000", "\uff11\uff12", "0x10", "1,5"])
def test_not_plain_numbers_are_refused(tmp_path, cell):
    p = tmp_path / "c.tsv"
    p.write_text("t\tx\n0\t1\n1\t" + cell + "\n2\t3\n", encoding="utf-8")
    refused(cli("diff", p, "-c", "x", "--dt", "1e-3", "-m", "central"), "row 2 (line 3)",
            "not a finite number")


def test_parquet_bool_column_is_refused(tmp_path):
    import pyarrow as pa
    import pyarrow.parquet as pq

    p = tmp_path / "b.parquet"
    pq.write_table(pa.table({"x": [True, False, True]}), p)
    refused(cli("diff", p, "-c", "x", "--dt", "1e-3", "-m", "central"), "booleans")


def test_run_option_mistakes(tmp_path):
    out = tmp_path / "o"
    refused(cli("run", "--L", "5", "--out", out), "--L", "levant")
    bad = tmp_path / "a.toml"
    bad.write_text("[ard]\nrho = 2.0\n")
    refused(cli("run", "--differentiator", "central", "--params", bad, "--out", out), "rho")
    refused(cli("run", "--out", "", cwd=tmp_path), "--out")
    refused(cli("run", "--out", ".", cwd=tmp_path), "current folder")
    refused(cli("run", "--duration", "1e9", "--out", out), "--duration")
    refused(cli("run", "--trajectory", "quintic", "--move-time", "1e9", "--out", out),
            "--move-time")
    assert not out.exists() and sorted(os.listdir(tmp_path)) == ["a.toml"]


def test_api_type_mistakes():
    from ehservo.differentiators import ARD, CentralDifference

    with pytest.raises(ValueError, match="dt"):
        CentralDifference(True)
    d = CentralDifference(1e-3)
    with pytest.raises(ValueError, match="x_k"):
        d.step("1.5")
    with pytest.warns(UserWarning, match=r"shape \(3, 500\)"):
        ARD(1e-3).run(np.zeros((3, 500)))


def test_special_files_as_inputs_never_block(good, tmp_path):
    fifo = tmp_path / "in.fifo"
    os.mkfifo(fifo)
    refused(cli("diff", fifo, "-c", "pos", "--dt", "1e-3", timeout=60), "not a regular file")
    refused(cli("run", "--params", fifo, "--out", tmp_path / "o", timeout=60),
            "--params", "not a regular file")


def test_huge_order_is_refused_not_looped(good):
    refused(cli("diff", good, "-c", "pos", "--dt", "1e-3", "--compare", "--order", "100000000",
                timeout=120), "--order")


def test_stdout_closed_early_is_not_an_error(tmp_path):
    p = tmp_path / "big.csv"
    _big_csv(p, 200_000)
    proc = subprocess.Popen(CLI + ["diff", str(p), "-c", "position", "-t", "time", "-m",
                                   "central", "-o", "-"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().startswith("time [s],position")
    proc.stdout.close()  # like `| head -1`
    err = proc.stderr.read()
    assert proc.wait(timeout=120) == 0, err
    assert "Traceback" not in err and "Error" not in err


# --- commands added in this wave: the same rules --------------------------------------------------

@pytest.mark.parametrize("dt", ["1e-300", "1e300"])
def test_export_c_sampling_period_out_of_range(tmp_path, dt):
    out = tmp_path / "c"
    r = cli("export-c", "--method", "ard", "--dt", dt, "--out", out)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "--dt" in r.stderr and "outside" in r.stderr
    assert not out.exists()


@pytest.mark.parametrize("command", ["sweep", "tune"])
def test_spec_fifo_is_refused_without_reading(tmp_path, command):
    fifo = tmp_path / "spec.toml"
    os.mkfifo(fifo)
    r = cli(command, fifo, "--out", tmp_path / "o")
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "not a regular file" in r.stderr
    assert stat.S_ISFIFO(os.stat(fifo).st_mode) and not (tmp_path / "o").exists()

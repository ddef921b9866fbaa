"""ehservo.io.write_columns / check_output_path: formats, refusal to clobber, atomicity."""

from __future__ import annotations

import numpy as np
import pytest

from ehservo.io import SignalFileError, check_output_path, read_signal, write_columns


def cols(n=4):
    return {"time [s]": np.arange(n) * 0.5, "velocity [mm/s]": np.linspace(0, 1, n)}


def test_csv_and_tsv(tmp_path):
    p = write_columns(tmp_path / "o.csv", cols())
    assert p.read_text().splitlines()[0] == "time [s],velocity [mm/s]"
    t, v = read_signal(p, "velocity [mm/s]", "time [s]")
    np.testing.assert_allclose(v, np.linspace(0, 1, 4))
    q = write_columns(tmp_path / "o.tsv", cols())
    assert q.read_text().splitlines()[1] == "0\t0"


def test_refuses_existing_unless_force(tmp_path):
    p = tmp_path / "o.csv"
    p.write_text("keep me")
    with pytest.raises(SignalFileError, match="already exists.*force=True"):
        write_columns(p, cols())
    assert p.read_text() == "keep me"
    write_columns(p, cols(), force=True)
    assert p.read_text().startswith("time [s]")
    assert [f.name for f in tmp_path.iterdir()] == ["o.csv"]  # no temporary left


def test_directory_and_missing_parent(tmp_path):
    with pytest.raises(SignalFileError, match="is a directory"):
        check_output_path(tmp_path, force=True)
    with pytest.raises(SignalFileError, match="does not exist"):
        check_output_path(tmp_path / "no" / "o.csv")


def test_failure_leaves_no_file(tmp_path):
    with pytest.raises(SignalFileError, match="different lengths"):
        write_columns(tmp_path / "o.csv", {"a": [1, 2], "b": [1]})
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("kind", ["file", "dir"])
def test_ctrl_c_right_after_the_temporary_is_created_leaves_nothing(tmp_path, monkeypatch,
                                                                    kind):
    """A SIGINT landing inside tempfile.mkstemp/mkdtemp, after the temporary exists but
    before its clean-up is armed, used to leave it behind (seen 1 time in 20 when a sweep
    is interrupted). Here the signal is sent at exactly that point: the Ctrl-C still
    arrives (KeyboardInterrupt) and no temporary is left."""
    import os
    import signal
    import tempfile

    from ehservo.io.atomic import atomic_file, atomic_output_dir

    name = "mkstemp" if kind == "file" else "mkdtemp"
    real = getattr(tempfile, name)

    def then_ctrl_c(*args, **kwargs):
        made = real(*args, **kwargs)
        os.kill(os.getpid(), signal.SIGINT)
        return made

    monkeypatch.setattr(tempfile, name, then_ctrl_c)
    target = tmp_path / ("out.csv" if kind == "file" else "outdir")
    cm = (atomic_file(target) if kind == "file"
          else atomic_output_dir(target, members=("a.txt",)))
    body_ran = []
    with pytest.raises(KeyboardInterrupt):
        with cm:
            body_ran.append(1)
    assert os.listdir(tmp_path) == [] and body_ran == []
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_held_ctrl_c_reaches_the_installed_handler_once_per_signal(tmp_path):
    import os
    import signal

    from ehservo.io.atomic import sigint_held

    calls = []
    old = signal.signal(signal.SIGINT, lambda signum, frame: calls.append(signum))
    try:
        with sigint_held():
            os.kill(os.getpid(), signal.SIGINT)
            os.kill(os.getpid(), signal.SIGINT)
            assert calls == []  # held
        assert calls == [signal.SIGINT, signal.SIGINT]
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        with sigint_held():
            os.kill(os.getpid(), signal.SIGINT)
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN  # dropped, as ignored
    finally:
        signal.signal(signal.SIGINT, old)

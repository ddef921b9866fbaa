"""A Ctrl-C that Python drops (raised while a ``__del__`` runs) still stops a command: the
CLI remembers it and its progress callbacks raise it again."""

import signal

import pytest
from click.testing import CliRunner

from ehservo.cli import main
from ehservo.cli._common import raise_missed_ctrl_c, watch_ctrl_c


class _InterruptedWhileDeleted:
    def __del__(self):
        signal.raise_signal(signal.SIGINT)  # the handler runs in here: its exception is dropped
        for _ in range(1000):
            pass


def test_a_ctrl_c_dropped_in_a_del_is_raised_at_the_next_check_and_not_printed(monkeypatch):
    import sys

    printed = []  # what Python's hook would print ("Exception ignored in ...")
    monkeypatch.setattr(sys, "unraisablehook", printed.append)
    restore = watch_ctrl_c()
    try:
        raise_missed_ctrl_c()  # nothing yet
        obj = _InterruptedWhileDeleted()
        del obj  # "Exception ignored in ... __del__": KeyboardInterrupt, not printed
        with pytest.raises(KeyboardInterrupt):
            raise_missed_ctrl_c()
        obj = _RaisesWhileDeleted()
        del obj  # any other exception is printed as before
    finally:
        restore()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    assert sys.unraisablehook == printed.append
    assert [type(u.exc_value) for u in printed] == [ValueError]


class _RaisesWhileDeleted:
    def __del__(self):
        raise ValueError("not a Ctrl-C")


def test_a_command_puts_the_handler_back_and_starts_without_an_old_ctrl_c():
    restore = watch_ctrl_c()
    try:
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)
    finally:
        restore()
    r = CliRunner().invoke(main, ["run", "--help"])  # through the group's invoke
    assert r.exit_code == 0, r.output
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    restore = watch_ctrl_c()  # a new command: the earlier Ctrl-C is forgotten
    try:
        raise_missed_ctrl_c()
    finally:
        restore()


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_ehservo_sweep_stops_on_a_ctrl_c_dropped_during_the_runs(tmp_path, monkeypatch):
    import ehservo.sweep

    def run_sweep(spec, *, progress, **kw):  # noqa: ARG001 - run_sweep's keywords
        progress(0, spec.n_runs)
        obj = _InterruptedWhileDeleted()
        del obj  # the Ctrl-C is raised and dropped in a __del__
        progress(1, spec.n_runs)  # the next update raises it again
        raise AssertionError("the sweep went on after the Ctrl-C")

    monkeypatch.setattr(ehservo.sweep, "run_sweep", run_sweep)
    spec = tmp_path / "s.toml"
    spec.write_text('[sweep]\nruns = 2\ncontroller = "backstepping"\nduration = 1.5\n')
    r = CliRunner().invoke(main, ["sweep", str(spec), "--out", str(tmp_path / "o")])
    assert r.exit_code == 130, r.output
    assert "interrupted" in r.output and "AssertionError" not in r.output
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler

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


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_a_ctrl_c_dropped_in_a_del_is_raised_at_the_next_check():
    restore = watch_ctrl_c()
    try:
        raise_missed_ctrl_c()  # nothing yet
        obj = _InterruptedWhileDeleted()
        del obj  # "Exception ignored in ... __del__": KeyboardInterrupt
        with pytest.raises(KeyboardInterrupt):
            raise_missed_ctrl_c()
    finally:
        restore()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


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

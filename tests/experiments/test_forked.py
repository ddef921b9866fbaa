"""One call in a forked process (ehservo.experiments._forked, issue 21: the paper's figures
beside the side studies): its value and its exception come back, a dead child is an error
(no hang), ``stop`` ends it; a thread where processes do not fork."""

import os
import threading
import time

import numpy as np
import pytest

from ehservo.experiments._forked import ForkedCall, _ThreadCall, start_call
from ehservo.sweep._local import POOL_ENV, fork_available

needs_fork = pytest.mark.skipif(not fork_available(), reason="no fork on this platform")


def _pid_and_sum(data):
    return os.getpid(), float(data.sum())


def _fail(msg):
    raise ValueError(msg)


def _sleep(seconds):
    time.sleep(seconds)
    return "slept"


@needs_fork
def test_the_child_reads_this_process_memory_and_returns_a_value():
    data = np.arange(1e6)  # not pickled: the child is a copy of this process
    pid, total = ForkedCall(_pid_and_sum, data=data).result()
    assert pid != os.getpid() and total == float(data.sum())


@needs_fork
def test_the_childs_exception_is_raised_here():
    with pytest.raises(ValueError, match="bad figure"):
        ForkedCall(_fail, msg="bad figure").result()


@needs_fork
def test_a_child_that_dies_is_an_error_not_a_hang():
    call = ForkedCall(os._exit, name="ehservo-test", status=7)
    with pytest.raises(RuntimeError, match="ended without a result .exit code 7"):
        call.result()


@needs_fork
def test_stop_ends_the_child_at_once():
    call = ForkedCall(_sleep, seconds=60)
    t = time.monotonic()
    call.stop()
    call.stop()  # idempotent
    assert time.monotonic() - t < 10
    with pytest.raises(RuntimeError, match="ended without a result"):
        call.result()


def test_threads_where_asked(monkeypatch):
    monkeypatch.setenv(POOL_ENV, "threads")
    cancel = threading.Event()
    call = start_call(_sleep_or_cancel, cancel=cancel)
    assert isinstance(call, _ThreadCall)
    call.stop()  # sets cancel and waits
    assert call.result() == "cancelled"
    monkeypatch.delenv(POOL_ENV)
    call = start_call(_sleep, seconds=0)
    assert isinstance(call, ForkedCall if fork_available() else _ThreadCall)
    assert call.result() == "slept"


def _sleep_or_cancel(cancel):
    return "cancelled" if cancel.wait(60) else "slept"

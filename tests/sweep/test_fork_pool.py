"""The forked pool of the local engine (ehservo.sweep._fork): this process and forked worker
processes take the tasks; errors, a dying worker, close and this process's exit."""

import os
import subprocess
import sys
import threading
import time
from concurrent.futures import CancelledError, Future
from pathlib import Path

import pytest

from ehservo.sweep import _fork
from ehservo.sweep._fork import ForkPool, RemoteTraceback
from ehservo.sweep._local import fork_available

pytestmark = pytest.mark.skipif(not fork_available(), reason="no fork on this platform")

SRC = str(Path(__file__).resolve().parents[2] / "src")


def _pid_after(seconds):
    time.sleep(seconds)
    return os.getpid()


def _a_lambda():
    return lambda: None  # a result that cannot be pickled


class _ExitsWhenUnpickled:
    def __reduce__(self):
        return (sys.exit, (3,))


def _exits_when_unpickled():
    return _ExitsWhenUnpickled()


def _bounded_close(pool, seconds=30.0, **kw):
    """pool.close(**kw) within ``seconds`` (a hang fails the test instead of the run)."""
    th = threading.Thread(target=pool.close, kwargs=kw, daemon=True)
    th.start()
    th.join(seconds)
    assert not th.is_alive(), f"close() did not return within {seconds} s"


@pytest.fixture
def pool():
    p = ForkPool(2)
    yield p
    _bounded_close(p)


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, None])
def test_the_worker_count_is_checked(bad):
    with pytest.raises(ValueError, match="workers must be a whole number >= 1"):
        ForkPool(bad)


def test_the_first_task_goes_to_a_worker_process_and_this_process_works_too(pool):
    first = pool.submit(_pid_after, 0.2)
    rest = [pool.submit(_pid_after, 0.05) for _ in range(8)]
    assert first.result(timeout=60) != os.getpid()
    pids = {f.result(timeout=60) for f in rest}
    assert os.getpid() in pids and len(pids) == 2, pids
    assert [p.name for p in pool.processes] == ["ehservo-sweep-worker"]


def test_a_worker_process_error_reaches_the_future_with_its_type_message_and_traceback(pool):
    with pytest.raises(ValueError, match="invalid literal") as info:
        pool.submit(int, "x").result(timeout=60)  # the first task: run by the worker
    cause = info.value.__cause__
    assert isinstance(cause, RemoteTraceback) and "ValueError: invalid literal" in str(cause)
    assert pool.submit(pow, 2, 10).result(timeout=60) == 1024


def test_a_result_whose_unpickling_raises_fails_its_future_not_the_pool(pool):
    with pytest.raises(SystemExit):  # raised here, by the receiver's unpickling
        pool.submit(_exits_when_unpickled).result(timeout=60)
    assert [f.result(timeout=60) for f in [pool.submit(pow, 2, 3) for _ in range(6)]] == [8] * 6


def test_a_result_that_cannot_be_pickled_fails_its_future_not_the_pool(pool):
    with pytest.raises(RuntimeError, match="result could not be sent back"):
        pool.submit(_a_lambda).result(timeout=60)
    assert [f.result(timeout=60) for f in [pool.submit(pow, 3, 2) for _ in range(4)]] == [9] * 4


def test_a_worker_that_dies_fails_its_task_and_the_others_go_on(pool):
    with pytest.raises(Exception, match="terminated abruptly"):
        pool.submit(os._exit, 3).result(timeout=60)
    assert [pool.submit(pow, 2, k).result(timeout=60) for k in range(5)] == [1, 2, 4, 8, 16]
    pool.processes[0].join(timeout=10)
    assert pool.processes[0].exitcode == 3


def test_close_cancels_the_queued_tasks_and_ends_a_busy_worker_at_once():
    pool = ForkPool(2)
    busy = pool.submit(time.sleep, 60)  # in the worker process
    local = pool.submit(time.sleep, 0.3)  # the worker holds two tasks: this one may be here
    queued = [pool.submit(time.sleep, 0.3) for _ in range(6)]
    time.sleep(0.1)
    t0 = time.monotonic()
    pool.close()
    assert time.monotonic() - t0 < 10
    with pytest.raises(Exception, match="ended by close"):
        busy.result(timeout=10)
    assert sum(f.cancelled() for f in queued) >= 4  # at most one here, one in the pipe
    for f in [local, *queued]:
        try:
            f.result(timeout=10)
        except CancelledError:
            pass
        except Exception as exc:  # noqa: BLE001 - the task waiting in the worker's pipe
            assert "ended by close" in str(exc)
    worker = pool.processes[0]
    worker.join(timeout=10)
    assert worker.exitcode is not None and worker.exitcode < 0  # killed
    _bounded_close(pool)  # idempotent
    with pytest.raises(RuntimeError, match="closed"):
        pool.submit(pow, 2, 2)


def test_a_task_given_back_after_close_fails_instead_of_staying_running(pool):
    pool.submit(pow, 2, 2).result(timeout=60)
    task = (pow, (2, 3), {}, Future())
    task[3].set_running_or_notify_cancel()  # taken by a worker's sender, as _take does
    pool.close()
    pool._put_back(task)  # its worker was ended before the task was sent
    with pytest.raises(CancelledError):
        task[3].result(timeout=10)


def test_a_ctrl_c_while_forking_is_held_until_the_pool_started_then_cleans_up(monkeypatch):
    import signal

    made = []
    real = _fork._Worker.__init__

    def ctrl_c_after_the_fork(self, pool, first):
        real(self, pool, first)
        made.append(self)
        signal.raise_signal(signal.SIGINT)  # held: raised once the pool has started

    monkeypatch.setattr(_fork._Worker, "__init__", ctrl_c_after_the_fork)
    pool = ForkPool(3)
    with pytest.raises(KeyboardInterrupt):
        pool.submit(time.sleep, 60)
    assert len(made) == 2  # both forked before the Ctrl-C took effect
    for w in made:
        w.proc.join(timeout=10)
        assert w.proc.exitcode is not None  # killed, not left running the first task
    with pytest.raises(RuntimeError, match="closed"):
        pool.submit(pow, 2, 2)
    _bounded_close(pool)


def test_an_interrupt_while_forking_kills_the_forked_workers_and_closes_the_pool(monkeypatch):
    made = []
    real = _fork._Worker.__init__

    def second_fails(self, pool, first):
        if made:
            raise KeyboardInterrupt  # Ctrl-C between two forks
        real(self, pool, first)
        made.append(self)

    monkeypatch.setattr(_fork._Worker, "__init__", second_fails)
    pool = ForkPool(3)
    with pytest.raises(KeyboardInterrupt):
        pool.submit(time.sleep, 60)
    first = made[0].proc
    first.join(timeout=10)
    assert first.exitcode is not None  # killed, not left running the first task
    with pytest.raises(RuntimeError, match="closed"):
        pool.submit(pow, 2, 2)
    _bounded_close(pool)


def test_the_workers_exit_after_close():
    pool = ForkPool(3)
    assert sum(pool.submit(pow, 2, k).result(timeout=60) for k in range(10)) == 1023
    _bounded_close(pool)
    for p in pool.processes:
        p.join(timeout=10)
        assert p.exitcode == 0


NOT_CLOSED = f"""
import sys, time
sys.path.insert(0, {SRC!r})
from ehservo.sweep._fork import ForkPool
pool = ForkPool(2)
if sys.argv[1] == "busy":
    pool.submit(time.sleep, 120)  # the first task: the worker process is busy at the exit
else:
    assert pool.submit(pow, 2, 2).result() == 4
print("exiting", flush=True)
"""


@pytest.mark.parametrize("state", ["idle", "busy"])
def test_exiting_without_close_does_not_wait_for_the_workers(state):
    t0 = time.monotonic()
    out = subprocess.run([sys.executable, "-c", NOT_CLOSED, state], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0 and out.stdout.strip() == "exiting", out.stderr
    assert time.monotonic() - t0 < 50  # not the 120 s task


EXITS = f"""
import os, sys, time
sys.path.insert(0, {SRC!r})
from ehservo.sweep._fork import ForkPool
pool = ForkPool(2)
fut = pool.submit(time.sleep, 1.0)  # the worker process is busy when this process ends
print(pool.processes[0].pid, flush=True)
os._exit(0)  # no close, no clean-up: as killed
"""


def test_a_worker_ends_when_this_process_ends_without_closing():
    out = subprocess.run([sys.executable, "-c", EXITS], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    pid = int(out.stdout.split()[0])
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.05)
    else:
        pytest.fail(f"worker process {pid} still runs after its parent ended")


def test_pools_made_one_after_another_lose_no_task():
    """A pool forked while the last one's threads still close their pipe ends: each worker
    starts with its own pipe intact (a closed end copied at a fork once killed workers)."""
    for i in range(150):
        pool = ForkPool(3)
        futs = [pool.submit(pow, 2, k) for k in range(4)]
        assert [f.result(timeout=60) for f in futs] == [1, 2, 4, 8], i
        pool.close()

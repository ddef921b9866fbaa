"""The forked pool of the local engine: this process and ``workers - 1`` worker processes
forked from it take the tasks from one queue, in submission order.

Why not ``concurrent.futures.ProcessPoolExecutor``: for a sweep of a fraction of a second
its fixed costs were a tenth of the time (``python benchmarks/bench_sweep.py``). Each fork of
the warm process (numba's kernels loaded) takes 3-5 ms, and the executor's first task reached
its worker 5-15 ms after the fork (its manager and feeder threads, the pickled task); the
calling process only waited. Here:

* the first submitted task is in the first worker's memory when it is forked: it starts at
  once, nothing pickled;
* this process runs tasks too, in one thread (the compiled loop releases the GIL): one fork
  fewer, and none of a new process's first-run page copies for its share;
* each worker holds two tasks (one running, one waiting in its pipe), so it never waits for
  the next one; a sender and a receiver thread per worker, so a large task and a large
  result cannot block each other in the pipe;
* at the end the workers are told to exit, not waited for (``multiprocessing`` reaps them).

A task's arguments and result are pickled only when it goes through a worker's pipe (not
the first task, nor one run in this process). A task that ends its worker process (killed,
out of memory, ``os._exit``) fails with :class:`concurrent.futures.process.BrokenProcessPool`
("terminated abruptly"), and so does the one waiting in that worker's pipe; the other
workers and this process go on with the rest. A task run in this process shares its fate:
one that ends the process ends the sweep. A pool left open at the interpreter's exit has its
workers killed then (so that ``multiprocessing``'s exit, which joins them, does not wait).
"""

from __future__ import annotations

import atexit
import collections
import concurrent.futures
import multiprocessing
import multiprocessing.util  # noqa: F401 - its exit hook registered before this module's
import os
import signal
import threading
import traceback
import warnings
import weakref
from concurrent.futures import CancelledError
from concurrent.futures.process import BrokenProcessPool
from multiprocessing.reduction import ForkingPickler

__all__ = ["DEPTH", "ForkPool", "RemoteTraceback"]

#: tasks a worker process holds: one running, one waiting in its pipe
DEPTH = 2
_DIED = ("A process in the process pool was terminated abruptly while the future was "
         "running or pending.")
_ENDED = "the worker process was ended by close() while it held this task"
#: this process's ends of the workers' pipes, of every pool: a worker forked later inherits
#: them and closes its copies, so that a worker sees the end of its pipe when this process
#: exits or dies (else it would wait for ever, holding the other end open itself)
_OUR_ENDS: weakref.WeakSet = weakref.WeakSet()
#: the pools not closed (killed at the interpreter's exit)
_OPEN: weakref.WeakSet = weakref.WeakSet()


class RemoteTraceback(Exception):
    """The ``__cause__`` of an exception raised by a task in a worker process: its
    traceback there, as text."""

    def __str__(self):
        return self.args[0]


def _call(task):
    """The task's outcome, pickled: ``(True, result, "")`` or ``(False, exception, its
    traceback as text)``."""
    fn, args, kwargs = task
    try:
        msg = (True, fn(*args, **kwargs), "")
    except BaseException as exc:  # noqa: BLE001 - the caller's future raises it
        msg = (False, exc, "".join(traceback.format_exception(exc)))
    try:
        return ForkingPickler.dumps(msg)
    except BaseException as exc:  # noqa: BLE001 - a result or exception that cannot be pickled
        what = "result" if msg[0] else f"exception ({type(msg[1]).__name__}: {msg[1]})"
        return ForkingPickler.dumps((False, RuntimeError(
            f"the task's {what} could not be sent back: {type(exc).__name__}: {exc}"), msg[2]))


def _raise(exc):
    raise exc


def _child_main(conn, box):
    """A worker process: run the task in ``box`` (the first, or none), then each task read
    from ``conn`` (its outcome sent back), until ``None`` or the end of the pipe. Ctrl-C
    (SIGINT to the terminal's process group) is left to the parent, which ends the workers;
    it was blocked across the fork, so a pending one is dropped here."""
    for end in list(_OUR_ENDS):
        try:
            end.close()
        except OSError:  # pragma: no cover - closed in this process while it forked
            pass
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    task = box[0] if box else None
    while True:
        try:
            if task is not None:
                conn.send_bytes(_call(task))
            data = conn.recv_bytes()
        except (EOFError, OSError):  # this process's end is closed: it exited or died
            return
        try:
            task = ForkingPickler.loads(data)
        except BaseException as exc:  # noqa: BLE001 - answered, so the pipe stays in step
            task = (_raise, (exc,), {})
            continue
        if task is None:
            return


def _outcome(data):
    """``(ok, value)`` of a worker's pickled answer (the exception with its remote
    traceback as ``__cause__``), or ``(False, exception)`` when it cannot be unpickled."""
    try:
        ok, value, tb = ForkingPickler.loads(data)
    except BaseException as exc:  # noqa: BLE001 - the future raises it
        return False, exc
    if not ok and tb and isinstance(value, BaseException):
        value.__cause__ = RemoteTraceback(tb)
    return ok, value


class _Worker:
    """One forked worker process, its pipe, and the futures of the tasks it holds."""

    def __init__(self, pool, first):
        ctx = multiprocessing.get_context("fork")
        self._pool = pool
        self.conn, theirs = ctx.Pipe()
        _OUR_ENDS.add(self.conn)
        self.held = collections.deque()  # futures of the tasks sent, in order
        self.lock = threading.Lock()
        self.dead = False
        self.ending = False  # close() has ended it
        self._running = 2  # the sender and the receiver: the last one to end closes the pipe
        if first is not None:
            self.held.append(first[3])
        self._room = threading.Semaphore(DEPTH - len(self.held))
        box = [] if first is None else [first[:3]]  # emptied after the fork: not kept here
        self.proc = ctx.Process(target=_child_main, name="ehservo-sweep-worker",
                                args=(theirs, box))
        try:
            with warnings.catch_warnings():
                # Python >= 3.12 warns when a process with threads forks; the workers run
                # only the sweep's tasks, no lock of another thread
                warnings.simplefilter("ignore", DeprecationWarning)
                self.proc.start()
        finally:
            box.clear()
            theirs.close()
        self._threads = [threading.Thread(target=f, daemon=True, name=f"ehservo-sweep-{n}")
                         for f, n in ((self._send, "send"), (self._receive, "receive"))]

    def start_threads(self):
        for t in self._threads:
            t.start()

    def join_sender(self):
        """Wait until the sender has sent the end (``None``) or stopped."""
        if self._threads[0].is_alive():
            self._threads[0].join()

    def _thread_done(self):
        """The sender or the receiver ends; the last one closes this process's end of the
        pipe (out of ``_OUR_ENDS`` first, so no later fork copies a closed one). The
        process is not joined here: ``multiprocessing`` reaps it (a join here raced the
        caller's)."""
        with self.lock:
            self._running -= 1
            last = self._running == 0
        if last:
            _OUR_ENDS.discard(self.conn)
            self.conn.close()

    def _send(self):
        try:
            self._send_loop()
        finally:
            self._thread_done()

    def _send_loop(self):
        while True:
            self._room.acquire()
            task = None if self.dead or self.ending else self._pool._take()
            if task is None:  # closed, ended or the process died
                if not self.dead:
                    try:
                        self.conn.send_bytes(ForkingPickler.dumps(None))
                    except OSError:
                        pass
                return
            try:
                data = ForkingPickler.dumps(task[:3])
            except BaseException as exc:  # noqa: BLE001 - e.g. a lambda: its future fails
                task[3].set_exception(exc)
                self._room.release()
                continue
            with self.lock:
                stop = self.dead or self.ending
                if not stop:
                    self.held.append(task[3])
            if stop:
                self._pool._put_back(task)
                return
            try:
                self.conn.send_bytes(data)
            except OSError:  # the process died: the receiver fails the held futures
                return

    def _receive(self):
        try:
            self._receive_loop()
        finally:
            self._thread_done()

    def _receive_loop(self):
        while True:
            try:
                data = self.conn.recv_bytes()
            except EOFError:  # the process exited or died
                break
            except BaseException:  # noqa: BLE001 - the pipe is out of step: end the process
                self.proc.kill()
                break
            with self.lock:
                fut = self.held.popleft() if self.held else None
            if fut is not None:
                ok, value = _outcome(data)
                if ok:
                    fut.set_result(value)
                else:
                    fut.set_exception(value)
            self._room.release()
        self._died(_ENDED if self.ending else _DIED)

    def _died(self, why):
        with self.lock:
            self.dead = True
            lost = list(self.held)
            self.held.clear()
        for fut in lost:
            try:
                fut.set_exception(BrokenProcessPool(why))
            except concurrent.futures.InvalidStateError:  # failed by _start's clean-up
                pass
        self._room.release()  # the sender sees it and stops

    def end(self, kill_idle=False):
        """No more tasks for this worker; killed at once if it holds one (close before the
        end of the runs) or if ``kill_idle`` (the interpreter's exit), else told to exit."""
        with self.lock:
            self.ending = True
            busy = bool(self.held) and not self.dead
        self._room.release()  # a sender waiting for room sees ``ending``
        if (busy or kill_idle) and self.proc.is_alive():
            self.proc.kill()


class ForkPool:
    """This process and ``workers - 1`` processes forked from it, taking ``submit``'s tasks
    in order; the part of ``distributed.Client`` the sweep engine uses.

    Parameters
    ----------
    workers : int
        Workers, >= 1, this process included (1: this process alone, in one thread).

    Raises
    ------
    ValueError
        For ``workers`` below 1 or not a whole number, naming it.
    """

    def __init__(self, workers: int):
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"workers must be a whole number >= 1, got {workers!r}")
        self.n_workers = workers
        self._tasks = collections.deque()
        self._returned = collections.deque()  # taken, set running, given back
        self._cond = threading.Condition()
        self._start_lock = threading.Lock()
        self._closed = False
        self._workers: list = []
        self._local = None

    def submit(self, fn, *args, **kwargs):
        """Queue ``fn(*args, **kwargs)``; returns a ``concurrent.futures.Future``. The first
        call forks the worker processes (the calling thread must be this process's only
        busy one) and hands the first task to the first of them.

        Raises
        ------
        RuntimeError
            After :meth:`close`.
        """
        fut = concurrent.futures.Future()
        task = (fn, args, kwargs, fut)
        with self._start_lock:
            if self._local is None and not self._closed:
                self._start(task)
                return fut
        with self._cond:
            if self._closed:
                raise RuntimeError("cannot submit to a closed pool")
            self._tasks.append(task)
            self._cond.notify()
        return fut

    def _start(self, first):
        """Fork the workers (the first one holding ``first``) and start the threads. On any
        exception (a Ctrl-C included) the forked workers are killed, ``first`` fails and
        the pool is closed before the exception goes on."""
        from ..io.atomic import sigint_held

        _OPEN.add(self)
        n_forked = self.n_workers - 1
        first[3].set_running_or_notify_cancel()
        try:
            # a Ctrl-C meanwhile is held (recorded, raised when the pool has started; it
            # reaches this thread even with SIGINT blocked when another thread runs); and
            # SIGINT blocked in this thread while it forks, so that a worker cannot get it
            # before it ignores it
            with sigint_held():
                old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
                try:
                    for i in range(n_forked):
                        self._workers.append(_Worker(self, first if i == 0 else None))
                finally:
                    signal.pthread_sigmask(signal.SIG_SETMASK, old)
                for w in self._workers:
                    w.start_threads()
                if n_forked == 0:
                    self._returned.append(first)  # set running: this process runs it
                local = threading.Thread(target=self._run_here, daemon=True,
                                         name="ehservo-sweep-local")
                local.start()
                self._local = local
        except BaseException as exc:
            self.close(wait=False)  # the forked workers killed
            for w in self._workers:
                w.proc.join()
            try:
                first[3].set_exception(exc if isinstance(exc, Exception) else CancelledError())
            except concurrent.futures.InvalidStateError:  # failed already (its worker, close)
                pass
            raise

    def _take(self):
        """The next task (its future set running), or None once the pool is closed."""
        with self._cond:
            while True:
                if self._closed:
                    return None
                if self._returned:  # already running: taken by a worker that then died
                    return self._returned.popleft()
                while self._tasks:
                    task = self._tasks.popleft()
                    if task[3].set_running_or_notify_cancel():
                        return task
                self._cond.wait()

    def _put_back(self, task):
        """A taken task whose worker died or was ended before it was sent: first for the
        others, or failed if the pool is closed."""
        with self._cond:
            if not self._closed:
                self._returned.append(task)
                self._cond.notify()
                return
        task[3].set_exception(CancelledError())

    def _run_here(self):
        while (task := self._take()) is not None:
            fn, args, kwargs, fut = task
            try:
                fut.set_result(fn(*args, **kwargs))
            except BaseException as exc:  # noqa: BLE001 - the caller's future raises it
                fut.set_exception(exc)

    def close(self, *, wait=True):
        """Cancel the tasks not started, end the worker processes (a task still held by one
        fails with BrokenProcessPool) and wait for the one running in this process
        (idempotent; ``wait=False``: do not wait for it, and kill the idle workers too).
        """
        with self._cond:
            self._closed = True
            while self._tasks:
                self._tasks.popleft()[3].cancel()
            while self._returned:  # running: cannot be cancelled
                self._returned.popleft()[3].set_exception(CancelledError())
            self._cond.notify_all()
        for w in self._workers:
            w.end(kill_idle=not wait)
        for w in self._workers:
            w.join_sender()
        if wait and self._local is not None and self._local is not threading.current_thread():
            self._local.join()
        _OPEN.discard(self)

    @property
    def processes(self) -> list:
        """The worker processes (``multiprocessing.Process``), once forked."""
        return [w.proc for w in self._workers]


@atexit.register  # after multiprocessing's own exit hook, so it runs before it (LIFO)
def _close_open_pools():
    for pool in list(_OPEN):
        pool.close(wait=False)


# a process forked from this one (a worker, or a task's own fork) does not own these pools
os.register_at_fork(after_in_child=_OPEN.clear)

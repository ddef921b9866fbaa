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
* the workers are not waited for at the end (they exit on their own; ``multiprocessing``
  reaps them).

A task that ends its worker process (killed, out of memory, ``os._exit``) fails with
:class:`concurrent.futures.process.BrokenProcessPool` ("terminated abruptly"), and so does
the one waiting in that worker's pipe; the other workers and this process go on with the
rest. A task run in this process shares its fate: one that ends the process ends the sweep.
"""

from __future__ import annotations

import collections
import concurrent.futures
import multiprocessing
import signal
import threading
import warnings
import weakref
from concurrent.futures import CancelledError
from concurrent.futures.process import BrokenProcessPool
from multiprocessing.reduction import ForkingPickler

__all__ = ["ForkPool"]

#: tasks a worker process holds: one running, one waiting in its pipe
DEPTH = 2
#: this process's ends of the workers' pipes, of every pool: a worker forked later inherits
#: them and closes its copies, so that a worker sees the end of its pipe when this process
#: exits or dies (else it would wait for ever, holding the other end open itself)
_OUR_ENDS: weakref.WeakSet = weakref.WeakSet()
_DIED = ("A process in the process pool was terminated abruptly while the future was "
         "running or pending.")


def _call(task):
    """``(True, fn(*args, **kwargs))`` or ``(False, exception)``, pickled."""
    fn, args, kwargs = task
    try:
        msg = (True, fn(*args, **kwargs))
    except BaseException as exc:  # noqa: BLE001 - the caller's future raises it
        msg = (False, exc)
    try:
        return ForkingPickler.dumps(msg)
    except Exception as exc:  # noqa: BLE001 - a result or exception that cannot be pickled
        what = "result" if msg[0] else f"exception ({type(msg[1]).__name__}: {msg[1]})"
        return ForkingPickler.dumps((False, RuntimeError(
            f"the task's {what} could not be sent back: {type(exc).__name__}: {exc}")))


def _raise(exc):
    raise exc


def _child_main(conn, first):
    """A worker process: run ``first``, then each task read from ``conn`` (its result sent
    back), until ``None`` or the end of the pipe. Ctrl-C (SIGINT to the terminal's process
    group) is left to the parent, which ends the workers."""
    for end in list(_OUR_ENDS):
        end.close()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    task = first
    while True:
        try:
            if task is not None:
                conn.send_bytes(_call(task))
            data = conn.recv_bytes()
        except (EOFError, OSError):  # this process's end is closed: it exited or died
            return
        try:
            task = ForkingPickler.loads(data)
        except Exception as exc:  # noqa: BLE001 - answered, so the pipe stays in step
            task = (_raise, (exc,), {})
            continue
        if task is None:
            return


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
        self._ending = False
        if first is not None:
            self.held.append(first[3])
        self._room = threading.Semaphore(DEPTH - len(self.held))
        self.proc = ctx.Process(target=_child_main, name="ehservo-sweep-worker",
                                args=(theirs, None if first is None else first[:3]))
        with warnings.catch_warnings():
            # Python >= 3.12 warns when a process with threads forks; the workers run
            # only the sweep's tasks, no lock of another thread
            warnings.simplefilter("ignore", DeprecationWarning)
            self.proc.start()
        theirs.close()
        self._threads = [threading.Thread(target=f, daemon=True, name=f"ehservo-sweep-{n}")
                         for f, n in ((self._send, "send"), (self._receive, "receive"))]

    def start_threads(self):
        for t in self._threads:
            t.start()

    def join_sender(self):
        """Wait until the sender has sent the end (``None``) or stopped."""
        self._threads[0].join()

    def _send(self):
        while True:
            self._room.acquire()
            task = None if self.dead else self._pool._take()
            if task is None:  # closed, or the process died
                if not self.dead:
                    try:
                        self.conn.send_bytes(ForkingPickler.dumps(None))
                    except OSError:
                        pass
                return
            try:
                data = ForkingPickler.dumps(task[:3])
            except Exception as exc:  # noqa: BLE001 - e.g. a lambda: its future fails
                task[3].set_exception(exc)
                self._room.release()
                continue
            with self.lock:
                if self.dead:
                    self._pool._put_back(task)
                    return
                self.held.append(task[3])
            try:
                self.conn.send_bytes(data)
            except OSError:  # the process died: the receiver fails the held futures
                return

    def _receive(self):
        while True:
            try:
                data = self.conn.recv_bytes()
            except (EOFError, OSError):
                self._died("the worker process was ended by close() while it ran this task"
                           if self._ending else _DIED)
                return
            with self.lock:
                fut = self.held.popleft()
            try:
                ok, value = ForkingPickler.loads(data)
            except Exception as exc:  # noqa: BLE001 - a result that cannot be unpickled
                ok, value = False, exc
            if ok:
                fut.set_result(value)
            else:
                fut.set_exception(value)
            self._room.release()

    def _died(self, why):
        with self.lock:
            self.dead = True
            lost = list(self.held)
            self.held.clear()
        for fut in lost:
            fut.set_exception(BrokenProcessPool(why))
        self._room.release()  # the sender sees it and stops

    def end(self):
        """Stop the process now if it holds a task (close before the end of the runs)."""
        with self.lock:
            busy = bool(self.held) and not self.dead
        if busy:
            self._ending = True
            self.proc.kill()


class ForkPool:
    """This process and ``workers - 1`` processes forked from it, taking ``submit``'s tasks
    in order; the part of ``distributed.Client`` the sweep engine uses.

    Parameters
    ----------
    workers : int
        Workers, >= 1, this process included (1: this process alone, in one thread).
    """

    def __init__(self, workers: int):
        self.n_workers = int(workers)
        self._tasks = collections.deque()
        self._returned = collections.deque()  # taken, set running, given back
        self._cond = threading.Condition()
        self._closed = False
        self._workers = None
        self._local = None

    def submit(self, fn, *args, **kwargs):
        """Queue ``fn(*args, **kwargs)``; returns a ``concurrent.futures.Future``. The first
        call forks the worker processes (the calling thread must be this process's only
        busy one) and hands them the first task."""
        fut = concurrent.futures.Future()
        task = (fn, args, kwargs, fut)
        if self._closed:
            raise RuntimeError("cannot submit to a closed pool")
        if self._workers is None:
            self._start(task)
            return fut
        with self._cond:
            self._tasks.append(task)
            self._cond.notify()
        return fut

    def _start(self, first):
        n_forked = self.n_workers - 1
        if n_forked == 0:
            self._tasks.append(first)
        else:
            first[3].set_running_or_notify_cancel()
        # SIGINT blocked while forking: a Ctrl-C then reaches this process after the fork,
        # never a worker before it ignores SIGINT
        old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            self._workers = [_Worker(self, first if i == 0 else None) for i in range(n_forked)]
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
        for w in self._workers:
            w.start_threads()
        self._local = threading.Thread(target=self._run_here, daemon=True,
                                       name="ehservo-sweep-local")
        self._local.start()

    def _take(self):
        """The next task (its future set running), or None once the pool is closed."""
        with self._cond:
            while True:
                if self._returned:  # already running: taken by a worker that then died
                    return self._returned.popleft()
                while self._tasks:
                    task = self._tasks.popleft()
                    if task[3].set_running_or_notify_cancel():
                        return task
                if self._closed:
                    return None
                self._cond.wait()

    def _put_back(self, task):
        """A taken task whose worker died before it was sent: first for the others."""
        with self._cond:
            self._returned.append(task)
            self._cond.notify()

    def _run_here(self):
        while (task := self._take()) is not None:
            fn, args, kwargs, fut = task
            try:
                fut.set_result(fn(*args, **kwargs))
            except BaseException as exc:  # noqa: BLE001 - the caller's future raises it
                fut.set_exception(exc)

    def close(self):
        """Cancel the tasks not started, end the worker processes (a task still running in
        one fails with BrokenProcessPool) and wait for the one running in this process
        (idempotent)."""
        with self._cond:
            self._closed = True
            while self._tasks:
                self._tasks.popleft()[3].cancel()
            while self._returned:  # running: cannot be cancelled
                self._returned.popleft()[3].set_exception(CancelledError())
            self._cond.notify_all()
        for w in self._workers or ():
            w.end()
        for w in self._workers or ():
            w.join_sender()
        if self._local is not None:
            self._local.join()

    @property
    def processes(self) -> list:
        """The worker processes (``multiprocessing.Process``), once forked."""
        return [w.proc for w in self._workers or ()]

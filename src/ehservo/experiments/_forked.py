"""One call in a process forked from this one, beside the work of this process.

``ehservo paper`` draws its figures (matplotlib, pure Python: seconds under the GIL) while
this process runs the side studies: in a forked child the two no longer share one
interpreter lock. A fork copies this process's memory, so the child reads the runs it
draws without pickling them; only the call's (small) return value comes back, pickled
through a pipe. Where ``fork`` is missing (:func:`ehservo.sweep._local.fork_available`)
the call runs in a thread instead.
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
import signal
import traceback
import warnings

__all__ = ["ForkedCall", "start_call"]


def _child(send, fn, kwargs):
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and ends us
    try:
        out = ("ok", fn(**kwargs))
    except BaseException as exc:  # noqa: BLE001 - every failure goes back to the parent
        out = ("err", exc, traceback.format_exc())
    try:
        send.send(out)
    except Exception:  # an unpicklable value or exception: its text instead
        send.send(("err", None, traceback.format_exc()))
    send.close()


class ForkedCall:
    """``fn(**kwargs)`` in a forked child process, started at once.

    Parameters
    ----------
    fn : callable
        Runs in the child; its return value must pickle.
    name : str
        The child's process name (in ``ps``).
    **kwargs
        Its arguments: not pickled (the child is a copy of this process).
    """

    def __init__(self, fn, name="ehservo-forked", **kwargs):
        ctx = multiprocessing.get_context("fork")
        self._recv, send = ctx.Pipe(duplex=False)
        self._proc = ctx.Process(target=_child, args=(send, fn, kwargs), name=name,
                                 daemon=True)
        with warnings.catch_warnings():
            # Python >= 3.12 warns when a process with threads forks; the child runs only
            # ``fn``, none of the other threads' work
            warnings.simplefilter("ignore", DeprecationWarning)
            self._proc.start()
        send.close()
        self._done = None

    def result(self):
        """The call's return value (waits for it); its exception is raised here, or
        RuntimeError when the child died without an answer."""
        if self._done is None:
            try:
                self._done = self._recv.recv()
            except EOFError:
                self._proc.join()
                self._done = ("err", RuntimeError(
                    f"the {self._proc.name} process ended without a result (exit code "
                    f"{self._proc.exitcode})"), "")
            finally:
                self._recv.close()
            self._proc.join()
        if self._done[0] == "ok":
            return self._done[1]
        exc = self._done[1]
        if exc is None:
            raise RuntimeError(f"the {self._proc.name} process failed:\n{self._done[2]}")
        raise exc

    def stop(self):
        """End the child now (its result is dropped); idempotent."""
        if self._proc.is_alive():
            self._proc.terminate()
        self._proc.join()


class _ThreadCall:
    """The same interface, ``fn(**kwargs)`` in a thread (no fork on this platform);
    ``stop`` sets ``kwargs["cancel"]`` (a threading.Event) and waits."""

    def __init__(self, fn, name="ehservo-thread", **kwargs):
        self._cancel = kwargs.get("cancel")
        pool = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix=name)
        try:
            self._fut = pool.submit(fn, **kwargs)
        finally:
            pool.shutdown(wait=False)

    def result(self):
        return self._fut.result()

    def stop(self):
        if self._cancel is not None:
            self._cancel.set()
        concurrent.futures.wait([self._fut])


def start_call(fn, name="ehservo-forked", **kwargs):
    """``fn(**kwargs)`` started beside this process's work: a :class:`ForkedCall` where
    processes fork (and ``EHSERVO_LOCAL_POOL`` is not ``threads``), else in a thread. The
    returned object has ``result()`` and ``stop()``."""
    from ..sweep._local import POOL_ENV, fork_available

    if fork_available() and os.environ.get(POOL_ENV, "").strip().lower() != "threads":
        return ForkedCall(fn, name=name, **kwargs)
    return _ThreadCall(fn, name=name, **kwargs)

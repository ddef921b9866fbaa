"""Dask worker preload of a sweep's local cluster: the worker ignores SIGINT, so that a
Ctrl-C to the terminal's process group stops the sweep (exit 130) without every worker
printing a KeyboardInterrupt traceback. The cluster is closed by the sweep itself."""

import signal
import threading


def dask_setup(worker=None):
    """Ignore SIGINT in this worker process (only possible from its main thread)."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)

"""The windows' re-simulation split over threads (ehservo.identify.shooting.run_windows)
gives one call's numbers bit for bit, and the kernel's ticks are the plant's own."""

import threading

import numpy as np
import pytest

from ehservo.identify import shooting
from ehservo.identify._kernels import windows_run
from ehservo.plant import BenchParams, advance


def _problem(nw=7, W=60, seed=3):
    p = BenchParams.typical_bench(area_ratio=0.6).to_array()
    rng = np.random.default_rng(seed)
    w = 0.2 * np.sin(np.arange(nw * W + 10) * 2e-2) + 0.02 * rng.standard_normal(nw * W + 10)
    starts = np.sort(rng.choice(w.size - W, nw, replace=False))  # windows inside w
    x0 = np.zeros((nw, 6))
    x0[:, 0] = rng.uniform(-0.05, 0.05, nw)
    x0[:, 1] = rng.uniform(-0.02, 0.02, nw)
    x0[:, 2:4] = rng.uniform(2e6, 5e6, (nw, 2))
    return starts, W, x0, w, p


def test_threads_give_one_calls_numbers(monkeypatch):
    starts, W, x0, w, p = _problem()
    one = np.empty((starts.size, W, 3))
    windows_run(starts, W, x0, w, 1e-3, 4, p, one)
    calls = []

    def recorded(st, *args):
        calls.append((st.size, threading.current_thread().name))  # unique per thread
        return windows_run(st, *args)

    monkeypatch.setattr(shooting, "windows_run", recorded)
    monkeypatch.setattr(shooting, "THREADED_TICKS", 0)
    for cores in (2, 3, 16):  # 7 windows in uneven blocks, and more cores than windows
        monkeypatch.setattr(shooting, "_cores", lambda c=cores: c)
        calls.clear()
        split = np.full_like(one, np.nan)
        shooting.run_windows(starts, W, x0, w, 1e-3, 4, p, split)
        assert np.array_equal(split, one), cores
        # one block per core (at most one per window), covering the windows, in threads
        assert len(calls) == min(cores, starts.size) and sum(n for n, _ in calls) == 7
        assert len({t for _, t in calls}) == len(calls)
    monkeypatch.setattr(shooting, "THREADED_TICKS", starts.size * W + 1)  # below: one call
    calls.clear()
    shooting.run_windows(starts, W, x0, w, 1e-3, 4, p, split)
    assert calls == [(7, threading.current_thread().name)] and np.array_equal(split, one)


def test_a_window_is_the_plants_advance_tick_by_tick():
    starts, W, x0, w, p = _problem(nw=2, W=40)
    out = np.empty((2, W, 3))
    windows_run(starts, W, x0, w, 1e-3, 4, p, out)
    for j in range(2):
        x = x0[j].copy()
        for i in range(W):
            advance(x, w[starts[j] + i], 1e-3, 4, p)
            assert np.array_equal(out[j, i], x[[0, 2, 3]]), (j, i)


def test_an_error_in_a_started_thread_reaches_the_caller(monkeypatch):
    starts, W, x0, w, p = _problem()
    caller = threading.get_ident()

    def failing_elsewhere(*args):
        if threading.get_ident() != caller:
            raise FloatingPointError("in a started thread")
        return windows_run(*args)

    monkeypatch.setattr(shooting, "windows_run", failing_elsewhere)
    monkeypatch.setattr(shooting, "THREADED_TICKS", 0)
    monkeypatch.setattr(shooting, "_cores", lambda: 2)
    out = np.empty((starts.size, W, 3))
    with pytest.raises(FloatingPointError, match="in a started thread"):
        shooting.run_windows(starts, W, x0, w, 1e-3, 4, p, out)

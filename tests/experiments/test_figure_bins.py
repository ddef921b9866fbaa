"""The paper figures' per-pixel-column reduction of a dense line (drawing only): each bin's
first, last, smallest and largest samples kept in time order; short or non-finite lines
unchanged."""

import numpy as np

from ehservo.experiments.figures import _bin_extremes


def test_each_bin_keeps_its_ends_and_extremes_in_time_order():
    rng = np.random.default_rng(3)
    t = np.arange(10001) * 1e-3
    y = rng.standard_normal(t.size)
    tr, yr = _bin_extremes(t, y, bins=880)
    assert tr.size <= 4 * 880 and tr.size < t.size / 2
    assert np.all(np.diff(tr) > 0) and tr[0] == t[0] and tr[-1] == t[-1]
    idx = np.rint(tr / 1e-3).astype(int)
    np.testing.assert_array_equal(yr, y[idx])  # samples of the line, not new values
    k = -(-t.size // 880)
    for b in range(0, t.size, k):
        seg = y[b:b + k]
        kept = set(idx[(idx >= b) & (idx < b + k)])
        assert {b, min(b + k, t.size) - 1, b + int(seg.argmin()), b + int(seg.argmax())} <= kept


def test_short_or_non_finite_lines_are_unchanged():
    t = np.arange(4001) * 1e-3
    y = np.sin(t)
    assert _bin_extremes(t, y, bins=880)[0] is t  # under 8 samples per bin
    t = np.arange(10001) * 1e-3
    y = np.sin(t)
    y[5000] = np.nan
    assert _bin_extremes(t, y, bins=880)[1] is y

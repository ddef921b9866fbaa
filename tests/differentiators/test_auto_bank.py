"""The ``auto`` bank built once per (dt, options) and its restriction to some filters
(issue 20, items 2 and 4)."""

import numpy as np
import pytest

from ehservo.differentiators import AutoKalman, differentiate
from ehservo.differentiators._auto_bank import _tables

DT = 1e-3


def test_tables_are_built_once_and_shared_read_only():
    a, b = AutoKalman(DT), AutoKalman(DT, tau_ll=2.0)   # tau_ll does not change the bank
    t = _tables(DT, 0.2, 60.0, 1.0, (4, 5))
    assert t is _tables(DT, 0.2, 60.0, 1.0, (4, 5))
    assert not t.K4.flags.writeable and not t.T5.flags.writeable
    assert a._params.flags.writeable and a._params is not b._params
    np.testing.assert_array_equal(a._params[12:], b._params[12:])
    # a cached bank gives the same numbers as a fresh one
    x = np.sin(np.arange(3000) * 2e-3) * 1e-2
    _tables.cache_clear()
    z1 = differentiate(x, DT, method="auto")
    z2 = differentiate(x, DT, method="auto")
    np.testing.assert_array_equal(z1, z2)


def test_members_keep_those_filters():
    full = AutoKalman(DT)
    part = AutoKalman(DT, members=(19, 0, 44, 19))
    assert part.members == (0, 19, 44) and (part.m4, part.m5) == (2, 1)
    for j, i in enumerate(part.members):
        n, k = full.bank_gain(i)
        n2, k2 = part.bank_gain(j)
        assert n == n2 and np.array_equal(k, k2)
    assert AutoKalman(DT, members=range(full.bank_size)).members is None
    z = part.run(np.sin(np.arange(2000) * 1e-2) * 1e-2)
    assert np.all(np.isfinite(z))
    assert "members=(0, 19, 44)" in repr(part)


@pytest.mark.parametrize("bad", [(), (45,), (-1,), ("a",), 3])
def test_bad_members_are_refused(bad):
    with pytest.raises(ValueError, match="members"):
        AutoKalman(DT, members=bad)


def test_a_state_belongs_to_its_bank():
    a, b = AutoKalman(DT, members=(1, 20)), AutoKalman(DT, members=(0, 19))
    _, st = a.run(np.zeros(10), return_state=True)
    with pytest.raises(ValueError, match="members"):
        b.run(np.zeros(10), state=st)

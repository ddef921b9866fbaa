import dataclasses
import math

import numpy as np
import pytest

from ehservo.plant import (
    N_PARAMS,
    PARAM_NAMES,
    BenchParams,
    dead_volume_for_frequency,
    natural_frequency,
)


def test_paper_values():
    p = BenchParams()
    assert p.S == pytest.approx(1.2566e-3, rel=1e-4)
    assert p.M == 5.9
    assert p.R_total == pytest.approx(2 * 1.69e-7, rel=2e-3)
    # each valve passes its rated 19 l/min at 35 bar per land
    assert p.R * math.sqrt(35e5) * 60e3 == pytest.approx(19.0, rel=2e-3)


def test_natural_frequency_285_hz_at_30mm():
    p = BenchParams()
    assert natural_frequency(p, y=0.03) == pytest.approx(285.0, rel=0.05)
    assert natural_frequency(p, y=0.03) == pytest.approx(285.0, rel=1e-9)
    assert natural_frequency(p, y=-0.03) == pytest.approx(285.0, rel=1e-9)
    # minimum at mid-stroke, higher towards the ends
    f = natural_frequency(p, np.array([0.0, 0.03, 0.1, 0.16]))
    assert np.all(np.diff(f) > 0)
    assert p.V_D > 0


def test_with_natural_frequency_other_beta():
    p = BenchParams.with_natural_frequency(beta=1.3e9)
    assert p.beta == 1.3e9
    assert natural_frequency(p, 0.03) == pytest.approx(285.0, rel=1e-9)
    with pytest.raises(ValueError, match="raise beta"):
        dead_volume_for_frequency(285.0, 0.03, beta=1.0e9, S=p.S, M=p.M, l=p.l)


def test_array_roundtrip():
    p = BenchParams(beta=1.2e9, C_leak=1e-13)
    arr = p.to_array()
    assert arr.shape == (N_PARAMS,) and arr.dtype == np.float64
    assert arr[PARAM_NAMES.index("beta")] == 1.2e9
    assert BenchParams.from_array(arr) == p


@pytest.mark.parametrize(
    "field,value",
    [("M", -1.0), ("S", 0.0), ("V_D", 0.0), ("V_D", -1e-6), ("beta", -1e9), ("l", 0.0),
     ("b", -1.0), ("F_C", -1.0), ("pP", 0.5e5), ("p_min", 2e5), ("M", float("nan")),
     ("n_valves", 1.5), ("v_tanh", 0.0), ("omega_v", 0.0)],
)
def test_bad_parameters_raise_naming_field(field, value):
    with pytest.raises(ValueError, match=rf"BenchParams\.{field}\b"):
        BenchParams(**{field: value})


def test_frozen():
    p = BenchParams()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.M = 3.0

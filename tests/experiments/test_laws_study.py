"""The every-law study of ``ehservo paper`` (ehservo.experiments.laws), quick runs."""

import math

import pytest

from ehservo.experiments.laws import GRID_DIFFERENTIATORS, GRID_LAWS, law_study, law_study_lines
from ehservo.experiments.paper import PAPER_RESULTS


@pytest.fixture(scope="module")
def study():
    return law_study(seed=0, quick=True)


def test_grid_ids_follow_the_experiments_pattern(study):
    want = {f"{tr}-{law.replace('_', '-')}-{d}" for tr in ("sine", "quintic")
            for law in GRID_LAWS for d in GRID_DIFFERENTIATORS}
    assert "sine-adaptive-robust-ard" in want and "quintic-servo-ard" in want
    for bench in ("ideal", "typical"):
        assert set(study[bench]) == want
        for m in study[bench].values():
            assert m["mean_abs_error_m"] is None or math.isfinite(m["mean_abs_error_m"])


def test_differentiator_verdicts(study):
    """Desired compensation, the adaptive law and the servo do not care which estimate they
    get; eq. (16) does (the issue's finding)."""
    d = study["differentiator"]
    for law in ("desired_compensation", "adaptive_robust", "servo"):
        assert d[f"{law}, ideal"]["ratio"] < 1.2, law
    assert d["servo, ideal"]["ard"] == d["servo, ideal"]["exact"]  # position sensor only
    assert d["backstepping, ideal"]["ratio"] > 1.2
    lines = "\n".join(law_study_lines(study))
    assert "## Every law, every estimate" in lines and "## Fit one, predict two" in lines
    assert "the estimate matters for backstepping, ideal" in lines


def test_margins_and_fits(study):
    m = study["margins"]
    assert set(m) == set(GRID_LAWS)
    assert m["servo"]["delay 0"]["modulus_margin"] >= 0.5
    assert m["desired_compensation"]["delay 1"]["pole_radius"] > 1.0
    for law, key in (("linear", "sine-linear-ard"), ("backstepping", "sine-backstepping-ard")):
        f = study["fits"][law]
        target = PAPER_RESULTS[key]["mean_abs_error_m"]
        assert f["sine_mean_abs_error_m"] == pytest.approx(target, rel=0.05), law
        assert len(f["static_error_m"]) == 3 and len(f["max_abs_error_m"]) == 3

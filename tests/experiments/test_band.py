"""The paper's numbers against a Monte Carlo band (ehservo.experiments.band)."""

import json
import math

import pytest

from ehservo.experiments.band import (
    band_lines,
    band_specs,
    has_null_bias,
    run_bands,
    verdict_lines,
    write_bands_json,
)
from ehservo.experiments.report import COMPARISONS
from ehservo.sweep import load_spec


def test_band_specs_are_valid_sweeps_over_the_documented_uncertainties():
    for quick in (False, True):
        specs = band_specs(quick=quick)
        for d in specs.values():
            s = load_spec(d)
            assert s.runs == (8 if quick else 40)
            assert {"beta", "R", "F_C", "F_S", "b"} <= set(d["plant"])
            assert ("null_bias" in d["plant"]) == has_null_bias()
            assert sorted(c["controller"] for c in s.combos) == ["backstepping", "linear"]


@pytest.mark.slow
def test_bands_bracket_their_medians_and_judge_the_paper_value(tmp_path):
    b = run_bands(quick=True, runs=4, workers=2)
    assert [(r["id"], r["metric"]) for r in b["bands"]] == [(e, m) for e, m, _, _ in
                                                           COMPARISONS]
    for r in b["bands"]:
        assert r["n_ok"] + r["n_bad"] == 4
        assert r["p5"] <= r["median"] <= r["p95"]
        assert r["inside"] == (r["p5"] <= r["paper"] <= r["p95"])
    text = "\n".join(band_lines(b))
    for _, _, _, label in COMPARISONS:
        assert label in text
    assert ("null bias is NOT in the band" in text) == (not has_null_bias())
    write_bands_json(tmp_path / "bands.json", b)
    assert json.loads((tmp_path / "bands.json").read_text())["runs"] == 4


def test_report_comparison_table_gains_the_band_columns(tmp_path):
    """Issue 12: each paper number's row of the headline table carries its band and the
    verdict (a made-up band here: the table must show exactly what it is given)."""
    from ehservo.experiments.report import _fmt_len, write_report
    from ehservo.plant import BenchParams

    bands = {"runs": 7, "bands": [
        {"id": e, "metric": m, "label": lab, "paper": v, "p5": v * (0.5 + k),
         "median": v * (1 + k), "p95": v * (1.5 + k), "inside": k == 0, "n_ok": 7, "n_bad": 0}
        for k, (e, m, v, lab) in enumerate(COMPARISONS)]}
    base = {"u_total_variation_per_s": 1.0, "u_rms": 0.1, "vel_rms_error": 1e-3,
            "acc_rms_error": 1.0, "mean_abs_error_m": 1e-4, "max_abs_error_m": 1e-4,
            "static_error_m": 1e-5, "diverged": False}
    metrics = {e: dict(base) for e, _, _, _ in COMPARISONS}
    write_report(tmp_path / "r.md", metrics, BenchParams(), {"seed": 0}, "", [], bands=bands)
    text = (tmp_path / "r.md").read_text()
    assert "| quantity | paper | simulation | band p5 - p95 (median) | paper inside? |" in text
    for r in bands["bands"]:
        row = next(line for line in text.splitlines() if f"(`{r['id']}`, `{r['metric']}`)" in line)
        assert row.endswith(f"| {_fmt_len(r['p5'])} - {_fmt_len(r['p95'])} "
                           f"({_fmt_len(r['median'])}) | {'yes' if r['inside'] else 'no'} |")
    write_report(tmp_path / "plain.md", metrics, BenchParams(), {"seed": 0}, "", [])
    assert "band p5" not in (tmp_path / "plain.md").read_text()


def test_a_band_with_no_finished_run_is_not_a_verdict():
    """All runs diverged: the band is undefined ("n/a"), not "nan mm" and not "outside"."""
    from ehservo.experiments.report import band_cells

    r = {"id": "x", "metric": "m", "label": "l", "paper": 1e-4, "p5": math.nan,
         "median": math.nan, "p95": math.nan, "inside": False, "n_ok": 0, "n_bad": 8}
    assert band_cells(r) == ("n/a (no finished run of 8)", "n/a")
    b = {"runs": 8, "bands": [r], "uncertainties": {}, "null_bias": True}
    assert "nan" not in "\n".join(band_lines(b) + verdict_lines(b))
    ok = dict(r, p5=1e-4, median=2e-4, p95=3e-4, inside=True, n_ok=8, n_bad=0)
    assert band_cells(ok) == ("0.100 mm - 0.300 mm (0.200 mm)", "yes")

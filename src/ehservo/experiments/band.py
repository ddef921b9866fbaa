"""The paper's numbers against a band: 5th-95th percentile over the bench's uncertainty.

One Monte Carlo sweep per trajectory (the local pool of :mod:`ehservo.sweep._local`, this
process and worker processes forked from it, or threads; or Dask with a ``scheduler``:
:func:`ehservo.sweep.run_sweep`), both
controllers with the ARD, over these documented uncertainties of the simulated bench
(the controller keeps its nominal design model, as on a real bench):

- sensor noise: a new noise seed for every run (``SensorParams`` defaults);
- bulk modulus ``beta``: uniform 1.2e9-1.4e9 Pa, the part of the typical 0.7e9-1.4e9 Pa
  range that can give the paper's 285 Hz at 30 mm (``BenchParams`` notes; ``V_D`` is kept);
- valve flow coefficient ``R``: +-5 % (the datasheet's rating tolerance);
- friction: Coulomb ``F_C`` 20-60 N, breakaway ``F_S`` 60-120 N, viscous ``b`` 100-600
  N s/m (the low end of the ranges in ``BenchParams``: the paper calls its friction low);
- valve null bias ``null_bias``: uniform +-0.01 (normalised input), when
  ``BenchParams`` has that field; otherwise it is left out and the report says so.

For each number the paper reports (:data:`ehservo.experiments.report.COMPARISONS`) the
band is the 5th-95th percentile of that metric over the runs, with a verdict: is the
paper's value inside?
"""

from __future__ import annotations

import json
import math
from dataclasses import fields
from pathlib import Path

import numpy as np

from ..io.atomic import write_text_atomic
from .paper import QUINTIC_DISTANCE, QUINTIC_DURATION, SINE_AMPLITUDE, SINE_FREQUENCY
from .report import COMPARISONS, _fmt_len, band_cells

__all__ = ["UNCERTAINTIES", "band_lines", "band_specs", "run_bands", "start_bands",
           "verdict_lines",
           "write_bands_json"]

#: the [plant] table of the band sweeps (value forms of ehservo.sweep)
UNCERTAINTIES = {
    "beta": {"uniform": [1.2e9, 1.4e9]},
    "R": {"relative": [-0.05, 0.05]},
    "F_C": {"uniform": [20.0, 60.0]},
    "F_S": {"uniform": [60.0, 120.0]},
    "b": {"uniform": [100.0, 600.0]},
}
NULL_BIAS = {"uniform": [-0.01, 0.01]}


def has_null_bias() -> bool:
    from ..plant import BenchParams

    return "null_bias" in {f.name for f in fields(BenchParams)}


def band_specs(quick: bool = False, seed: int = 0, runs: int | None = None) -> dict:
    """The two sweep specs (``"sine"``, ``"quintic"``), as dicts of :mod:`ehservo.sweep`."""
    n = runs if runs is not None else (8 if quick else 40)
    plant = dict(UNCERTAINTIES)
    if has_null_bias():
        plant["null_bias"] = NULL_BIAS
    common = {"runs": n, "seed": seed, "controller": ["linear", "backstepping"],
              "differentiator": "ard"}
    return {
        "sine": {"sweep": {**common, "trajectory": "sine", "duration": 3.0 if quick else 10.0},
                 "trajectory": {"amplitude": SINE_AMPLITUDE, "frequency": SINE_FREQUENCY},
                 "plant": plant},
        "quintic": {"sweep": {**common, "trajectory": "quintic"},
                    "trajectory": {"distance": QUINTIC_DISTANCE, "move_time": QUINTIC_DURATION,
                                   "hold_before": 1.0, "hold_after": 1.0 if quick else 2.0},
                    "plant": plant},
    }


def run_bands(quick: bool = False, seed: int = 0, runs: int | None = None, scheduler=None,
              workers=None, threads: bool = False) -> dict:
    """Run the band sweeps; returns ``{"bands": [...], "runs": n, "uncertainties": ...}``.

    Each entry of ``bands``: experiment ID, metric, paper value, p5, median, p95 [SI],
    ``inside`` (bool), ``n_ok`` and ``n_bad`` (diverged or failed runs, left out of the
    percentiles). Without a ``scheduler`` the runs go to the local pool
    (:func:`ehservo.sweep._local.local_client`), or to threads of this process with
    ``threads=True``.
    """
    if scheduler is None:  # the local pool: no Dask, no pandas (a core install)
        return start_bands(quick, seed, runs, workers, threads=threads).result()
    from ..sweep import run_sweep
    from ..sweep.engine import connect

    specs = band_specs(quick, seed, runs)
    rows = {}
    client, cluster = connect(scheduler, workers)  # one cluster for both sweeps
    try:
        for name, spec in specs.items():
            rows[name] = run_sweep(spec, scheduler=client).to_dict("records")
    finally:
        if cluster is not None or isinstance(scheduler, str):
            client.close()
        if cluster is not None:
            cluster.close()
    return _bands(rows, specs, quick, seed)


def start_bands(quick: bool = False, seed: int = 0, runs: int | None = None, workers=None,
                threads: bool = False):
    """Submit both band sweeps to one local pool and return a :class:`BandJob`, whose
    ``result()`` is :func:`run_bands`' dict.

    The pool is :func:`ehservo.sweep._local.local_client`'s (this process and worker
    processes forked by the calling thread), or threads of this process with
    ``threads=True`` (``ehservo paper``: measured faster there, its other work keeping the
    cores busy).
    """
    from ..sweep import ThreadClient, local_client, start_rows

    specs = band_specs(quick, seed, runs)
    client = ThreadClient(workers) if threads else local_client(workers)
    try:
        waits = {name: start_rows(spec, client) for name, spec in specs.items()}
    except BaseException:
        client.close()
        raise
    return BandJob(client, waits, specs, quick, seed)


class BandJob:
    """The band's sweeps running in a local pool (:func:`start_bands`)."""

    def __init__(self, client, waits, specs, quick, seed):
        self._client, self._waits, self._args = client, waits, (specs, quick, seed)
        self._result = None

    def result(self) -> dict:
        """:func:`run_bands`' dict (waits for the runs; the pool is closed after)."""
        if self._result is None:
            try:
                rows = {name: w() for name, w in self._waits.items()}
            finally:
                self._client.close()
            self._result = _bands(rows, *self._args)
        return self._result

    def stop(self):
        """Cancel the runs not started and close the pool (idempotent)."""
        self._client.close()


def _bands(rows, specs, quick, seed) -> dict:
    bands = []
    for exp_id, metric, paper_value, label in COMPARISONS:
        traj, ctrl, _ = exp_id.split("-")
        g = [r for r in rows[traj] if r["controller"] == ctrl]
        ok = [r for r in g if r["status"] == "ok"]
        x = np.array([r[metric] for r in ok], dtype=float)
        x = x[np.isfinite(x)]
        p5, p50, p95 = (float(v) for v in np.percentile(x, [5, 50, 95])) if x.size else (
            math.nan,) * 3
        bands.append({"id": exp_id, "metric": metric, "label": label, "paper": paper_value,
                      "p5": p5, "median": p50, "p95": p95,
                      "inside": bool(x.size and p5 <= paper_value <= p95),
                      "n_ok": int(len(ok)), "n_bad": int(len(g) - len(ok))})
    unc = {k: v for k, v in specs["sine"]["plant"].items()}
    return {"bands": bands, "runs": specs["sine"]["sweep"]["runs"], "uncertainties": unc,
            "null_bias": has_null_bias(), "quick": quick, "seed": seed}


def band_lines(b: dict) -> list:
    """Markdown section of the report: one row per paper number."""
    lines = ["## The paper's numbers against a band", "",
             f"5th-95th percentile over {b['runs']} Monte Carlo runs per experiment "
             "(`ehservo.experiments.band`): a new sensor-noise seed per run, and the simulated "
             "bench drawn from " + ", ".join(f"`{k}` {v}" for k, v in b["uncertainties"].items())
             + "; the controllers keep their nominal design model."
             + ("" if b["null_bias"] else " The valve null bias is NOT in the band: this "
                "version's `BenchParams` has no `null_bias` field."), "",
             "| quantity | paper | band p5 - p95 (median) | paper inside? | runs ok / bad |",
             "|---|---|---|---|---|"]
    for r in b["bands"]:
        band, verdict = band_cells(r)
        lines.append(f"| {r['label']} | {_fmt_len(r['paper'])} | {band} | {verdict} | "
                     f"{r['n_ok']} / {r['n_bad']} |")
    return lines + [""]


def verdict_lines(b: dict) -> list:
    """Plain-text lines for the terminal: each paper number, its band and the verdict."""
    out = [f"the paper's numbers against the 5th-95th percentile of {b['runs']} runs over "
           "the bench's uncertainty:"]
    for r in b["bands"]:
        band, verdict = band_cells(r, median=False)
        out.append(f"  {r['label']:44s} paper {_fmt_len(r['paper']):>9s}   band {band}   "
                   + {"yes": "inside", "no": "OUTSIDE"}.get(verdict, "n/a"))
    if not b["null_bias"]:
        out.append("  (valve null bias not in the band: BenchParams has no null_bias)")
    return out


def write_bands_json(path: Path, b: dict) -> None:
    """``bands.json`` (SI units), written atomically."""
    write_text_atomic(path, json.dumps(b, indent=2, default=str) + "\n", force=True,
                      what="bands.json")

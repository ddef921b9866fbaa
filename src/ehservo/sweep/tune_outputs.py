"""What a tuning writes: ``tuned.toml`` (the gains, each with its SI unit where the law declares
one), ``trials.csv`` with ``trials_units.csv`` (the unit of each column), ``tune_cost.png``."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..io.atomic import atomic_file
from .tune_spec import TuneSpec

__all__ = ["TRIAL_UNITS", "trial_units", "write_outputs"]

#: SI unit of each of ``trials.csv``'s own columns (None: not a quantity); the gains' units
#: are the law's (:meth:`TuneSpec.option_units`)
TRIAL_UNITS = {"trial": None, "cost_m": "m", "bad_fraction": "-", "defaults": None}


def trial_units(ts: TuneSpec, columns) -> dict:
    """Column -> SI unit of the trials' table (``cost_m``, ``bad_fraction``, and the gains
    whose law declares a unit); the other columns are left out.

    Parameters
    ----------
    ts : TuneSpec
        The tuning's spec.
    columns : iterable of str
        The table's columns.
    """
    known = {**{k: u for k, u in TRIAL_UNITS.items() if u is not None}, **ts.option_units()}
    return {c: known[c] for c in columns if c in known}


def _toml_value(v) -> str:
    """``v`` (a number, bool or string option) as a TOML value."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    return json.dumps(str(v))


def _atomic(path: Path, write):
    with atomic_file(path, force=True, what="tune output") as tmp:
        write(tmp)


def write_outputs(ts: TuneSpec, res: dict, out: Path) -> list:
    """Write ``tuned.toml`` ([controller] table, each value's SI unit in a comment where the
    law declares one), ``trials.csv``, ``trials_units.csv`` (``column``, ``unit``: one row
    per column of ``trials.csv``, the unit empty where none is known, as ``summary.csv``'s
    ``unit`` column) and ``tune_cost.png``; each file atomically."""
    import matplotlib
    import pandas as pd

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    ctrl = ts.base.combos[0]["controller"]
    const = ts.fixed_options()
    lines = [f"# ehservo tune: {ctrl}, best of {len(res['trials'])} trials on "
             f"{ts.runs} draws (seed {ts.base.seed})",
             f"# robust cost {res['cost']:.6g} m (p95 max |e| + {ts.tv_weight:g} m s x p95 "
             f"TV(u)); the controller's defaults: {res['default_cost']:.6g} m",
             "# use: simulate(..., controller_options=tomllib.load(f)['controller'])",
             "# SI units; a value's unit follows it where the law declares one",
             "[controller]"]
    units = ts.option_units()
    for k, v in {**const, **res["gains"]}.items():
        lines.append(f"{k} = {_toml_value(v)}" + (f"  # [{units[k]}]" if k in units else ""))
    text = "\n".join(lines) + "\n"
    paths = [out / "trials.csv", out / "trials_units.csv", out / "tune_cost.png"]
    cols = list(res["trials"].columns)
    known = trial_units(ts, cols)
    unit_tab = pd.DataFrame({"column": cols, "unit": [known.get(c, "") for c in cols]})
    _atomic(paths[0], lambda p: res["trials"].to_csv(p, index=False))
    _atomic(paths[1], lambda p: unit_tab.to_csv(p, index=False))
    if res.get("improved", True):
        paths.insert(0, out / "tuned.toml")
        _atomic(paths[0], lambda p: p.write_text(text))
    h = res["trials"]
    fig, ax = plt.subplots(figsize=(7, 4))
    c = h["cost_m"].to_numpy(float)
    fin = np.isfinite(c)
    ax.plot(h["trial"][fin], c[fin] * 1e3, "o", ms=4, label="trial")
    ax.plot(h["trial"][~fin], np.full((~fin).sum(), np.nanmax(c[fin]) * 1e3 if fin.any()
                                      else 1.0), "rx", label="diverged (ruled out)")
    ax.plot(h["trial"], np.minimum.accumulate(np.where(fin, c, np.inf)) * 1e3, "k-",
            label="best so far")
    if math.isfinite(res["default_cost"]):
        ax.axhline(res["default_cost"] * 1e3, color="C1", ls="--", label="default gains")
    ax.set_xlabel("trial")
    ax.set_ylabel("robust cost [mm]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    _atomic(paths[-1], lambda p: fig.savefig(p, dpi=100))
    plt.close(fig)
    return paths

"""What people look at after a sweep: a percentile table per combination, and figures."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..io.atomic import atomic_file
from ..simulation.metrics import METRIC_UNITS

__all__ = ["SUMMARY_METRICS", "axis_label", "summary_table", "write_figures", "write_summary"]

#: metrics summarised (SI units; see ehservo.simulation.metrics)
SUMMARY_METRICS = ("max_abs_error_m", "mean_abs_error_m", "rms_error_m", "static_error_m",
                   "u_total_variation_per_s", "vel_rms_error", "acc_rms_error")
_META = {"run", "combo", "draw", "seed", "status", "error", "diverged", "estimator_fault"}


def group_columns(df) -> list:
    """Columns that define a combination: controller, differentiator and every other axis
    (grid values, list-valued [sweep] keys) that takes more than one value.

    Parameters
    ----------
    df : pandas.DataFrame
        Rows of a sweep (:func:`ehservo.sweep.run_sweep`, :func:`ehservo.sweep.load_results`).

    Returns
    -------
    list of str
        The column names.
    """
    cols = ["controller", "differentiator"]
    combo_cols = [c for c in df.columns if c not in _META and c not in cols
                  and c not in SUMMARY_METRICS and df.groupby("combo")[c].nunique().max() <= 1
                  and df[c].nunique() > 1]
    return cols + combo_cols


def summary_table(df):
    """Percentiles of each metric per combination, over the runs that finished.

    Parameters
    ----------
    df : pandas.DataFrame
        Rows of a sweep (:func:`ehservo.sweep.run_sweep`, :func:`ehservo.sweep.load_results`).

    Returns
    -------
    pandas.DataFrame
        One row per combination and metric of :data:`SUMMARY_METRICS`: the combination's
        columns (:func:`group_columns`), ``metric``, its SI ``unit``
        (:data:`ehservo.simulation.metrics.METRIC_UNITS`), ``median``, ``p5``, ``p95`` (in
        that unit, over the runs with status ``"ok"``; NaN when none) and the counts ``ok``,
        ``diverged``, ``error`` of the combination's runs.
    """
    import pandas as pd

    keys = group_columns(df)
    rows = []
    for gkey, g in df.groupby(keys, sort=False, dropna=False):
        gkey = gkey if isinstance(gkey, tuple) else (gkey,)
        ok = g[g["status"] == "ok"]
        counts = {s: int((g["status"] == s).sum()) for s in ("ok", "diverged", "error")}
        for m in SUMMARY_METRICS:
            x = ok[m].to_numpy(dtype=float)
            x = x[np.isfinite(x)]
            p50, p5, p95 = (np.percentile(x, [50, 5, 95]) if x.size
                            else (math.nan,) * 3)
            rows.append(dict(zip(keys, gkey, strict=True)) | {
                "metric": m, "unit": METRIC_UNITS[m], "median": float(p50), "p5": float(p5),
                "p95": float(p95), **counts})
    return pd.DataFrame(rows)


def _atomic_csv(df, path: Path):
    with atomic_file(path, force=True, what="summary") as tmp:
        df.to_csv(tmp, index=False)


def _save(fig, path: Path, written: list):
    import matplotlib.pyplot as plt

    try:
        fig.tight_layout()
        with atomic_file(path, force=True, what="figure") as tmp:
            fig.savefig(tmp, dpi=100)
    finally:
        plt.close(fig)
    written.append(path)


def _label(keys, gkey):
    gkey = gkey if isinstance(gkey, tuple) else (gkey,)
    return ", ".join(str(v) if k in ("controller", "differentiator") else f"{k}={v:.4g}"
                     if isinstance(v, float) else f"{k}={v}" for k, v in zip(keys, gkey,
                                                                             strict=True))


#: how a figure shows a quantity of a unit: factor and unit on the axis (errors in mm)
_SHOWN = {"m": (1e3, "mm")}


def axis_label(column, unit, *, name=None):
    """An axis label from a column's SI unit: ``"plant.beta [Pa]"``, metres shown in mm.

    Parameters
    ----------
    column : str
        The column (``"plant.beta"``, ``"max_abs_error_m"``).
    unit : str or None
        Its SI unit (the Parquet schema's, :func:`ehservo.sweep.schema.column_units`);
        None: the label has no unit.
    name : str or None
        What the label calls the column (default: the column, without a ``_UNIT`` suffix
        that repeats the unit).

    Returns
    -------
    tuple
        ``(label, factor)``: the label and the factor from SI to the plotted values.
    """
    if name is None:
        name = column.removesuffix(f"_{unit}") if unit else column
    if not unit:
        return name, 1.0
    factor, shown = _SHOWN.get(unit, (1.0, unit))
    return f"{name} [{shown}]", factor


def write_figures(df, folder, units=None) -> list:
    """Histograms of the tracking errors per combination, and the maximum error against
    every drawn parameter; the axes labelled from the columns' units (errors in mm).

    Parameters
    ----------
    df : pandas.DataFrame
        Rows of a sweep.
    folder : str or pathlib.Path
        Where the PNG files go (created): ``hist_max_abs_error_m.png``,
        ``hist_mean_abs_error_m.png``, ``hist_static_error_m.png`` and
        ``max_abs_error_vs_COLUMN.png`` per drawn numeric column (e.g. ``plant.beta``).
    units : dict or None
        Column -> SI unit (a part file's schema: :func:`ehservo.sweep.storage.read_units`);
        default ``df.attrs["units"]`` (set by :func:`ehservo.sweep.run_sweep` and
        :func:`ehservo.sweep.load_results`). A column without a unit is labelled by its
        name alone.

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    units = dict(df.attrs.get("units") or {}) if units is None else dict(units)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    ok = df[df["status"] == "ok"]
    keys = group_columns(df)
    written: list = []
    for m in ("max_abs_error_m", "mean_abs_error_m", "static_error_m"):
        fig, ax = plt.subplots(figsize=(7, 4))
        label, factor = axis_label(m, units.get(m))
        for gkey, g in ok.groupby(keys, sort=False):
            x = g[m].to_numpy(dtype=float) * factor
            x = x[np.isfinite(x)]
            if x.size:
                ax.hist(x, bins=min(40, max(5, x.size // 5)), alpha=0.5,
                        label=_label(keys, gkey))
        ax.set_xlabel(label)
        ax.set_ylabel("runs")
        if ax.get_legend_handles_labels()[0]:  # no finished run: an empty figure, no legend
            ax.legend(fontsize=7)
        else:
            ax.set_title("no run finished with a finite value")
        ax.grid(alpha=0.3)
        _save(fig, folder / f"hist_{m}.png", written)
    drawn = [c for c in df.columns if "." in c and c not in keys
             and np.issubdtype(df[c].dtype, np.number) and df[c].nunique() > 1]
    ylabel, yfactor = axis_label("max_abs_error_m", units.get("max_abs_error_m"),
                                 name="max |y - y_d|")
    for c in drawn:
        xlabel, xfactor = axis_label(c, units.get(c))
        fig, ax = plt.subplots(figsize=(7, 4))
        for gkey, g in ok.groupby(keys, sort=False):
            ax.plot(g[c] * xfactor, g["max_abs_error_m"] * yfactor, ".", ms=3,
                    label=_label(keys, gkey))
        bad = df[df["status"] != "ok"]
        if len(bad):
            ax.plot(bad[c] * xfactor, np.zeros(len(bad)), "rx",
                    label="diverged / error (at 0)")
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
        _save(fig, folder / f"max_abs_error_vs_{c}.png", written)
    return written


def write_summary(df, out, units=None) -> tuple:
    """Write ``out/summary.csv`` (:func:`summary_table`) and ``out/figures/*.png``
    (:func:`write_figures`), atomically.

    Parameters
    ----------
    df : pandas.DataFrame
        Rows of a sweep.
    out : str or pathlib.Path
        The sweep's results folder.
    units : dict or None
        Column -> SI unit for the figures' axes; default ``df.attrs["units"]``, else the
        units in the schema of ``out``'s part files.

    Returns
    -------
    tuple
        ``(table, paths)``: the summary DataFrame and the list of figure paths.
    """
    out = Path(out)
    if units is None and not df.attrs.get("units"):
        from .storage import read_units

        units = read_units(out)
    tab = summary_table(df)
    _atomic_csv(tab, out / "summary.csv")
    figs = write_figures(df, out / "figures", units)
    return tab, figs

"""Terminal table of the ground-truth-free judges of ``ehservo diff`` (rich)."""

from __future__ import annotations

import numpy as np

from ..differentiators.judges import judge

__all__ = ["WEAK_MATCH", "print_comparison"]


def _fmt(v, digits=3) -> str:
    if v is None:
        return "—"
    if not np.isfinite(v):
        return "diverged"
    return f"{v:.{digits}g}"


#: below this correlation at the best lag, the lag is flagged as weak
WEAK_MATCH = 0.5


def _fmt_lag(v, rho, dt) -> str:
    if v is None:
        return "—"
    if not np.isfinite(v):
        return "n/a"
    v = v + 0.0  # no "-0.0"
    text = f"{v:.1f} ({v * dt * 1e3:.3g} ms)"
    if not (rho is not None and np.isfinite(rho) and rho >= WEAK_MATCH):
        text += f" weak, r={rho:.2f}"
    return text


def print_comparison(con, comparison, title):
    """Print a rich table of each run's noise, lag and residual, a reference row, the skipped
    methods with their reasons, and a legend.

    Parameters
    ----------
    con : rich.console.Console
        Where to print.
    comparison : ehservo.differentiators.Comparison
        The runs (with metrics unless it has no reference) and the skipped methods.
    title : str
        Table title.
    """
    from rich.table import Table

    c = comparison
    u = c.unit or "U"
    tab = Table(title=title, title_justify="left")
    tab.add_column("method")
    tab.add_column("options / note", overflow="fold", max_width=40)
    tab.add_column(f"v noise RMS [{u}/s]", justify="right")
    tab.add_column("v lag [samples (ms)]", justify="right")
    tab.add_column(f"a noise RMS [{u}/s^2]", justify="right")
    tab.add_column("a lag [samples (ms)]", justify="right")
    tab.add_column(f"∫v residual RMS [{u}]", justify="right")
    rows = [(r.name, r.note, r.metrics, False) for r in c.runs]
    if c.reference is not None:
        # its lags are 0 by definition (not shown): only its noise and residual are computed
        m = judge(c.reference[:, :3], c.x, c.dt, c.reference, c.ref_window, c.max_lag,
                  lags=False)
        rows.append(("reference", "Savitzky-Golay, zero-phase", m, True))
    for name, note, m, is_ref in rows:
        if m is None:
            tab.add_row(name, note, *["—"] * 5)
            continue
        tab.add_row(
            name,
            note,
            _fmt(m["v_noise"]),
            "0 (by definition)" if is_ref else _fmt_lag(m["v_lag"], m["v_match"], c.dt),
            _fmt(m["a_noise"]),
            "0 (by definition)" if is_ref else _fmt_lag(m["a_lag"], m["a_match"], c.dt),
            _fmt(m["residual"]),
        )
    for s in c.skipped:
        tab.add_row(s.name, f"skipped: {s.reason}", *["—"] * 5)
    con.print(tab)
    if c.reference is not None:
        con.print(
            f"noise: RMS of estimate minus its own Savitzky-Golay smoothing ({c.ref_window} "
            f"samples); lag: cross-correlation peak against the {c.reference_description}"
            f", positive = behind, searched within ±{c.max_lag} samples ('weak': correlation "
            f"r < {WEAK_MATCH} at that lag: noise or transients dominate and the lag says "
            "little); ∫v residual: RMS of signal minus the integrated velocity estimate "
            "(started at the first sample)."
        )

"""Terminal table of the ground-truth-free judges of ``ehservo diff`` (rich)."""

from __future__ import annotations

import numpy as np

from . import _compare as cmp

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


def print_comparison(con, runs, sig, ref, window, unit, title):
    """Print a rich table of each run's noise, lag and residual (see :func:`metrics`), plus a
    reference row and a legend.

    Parameters
    ----------
    con : rich.console.Console
    runs : sequence of MethodRun
        ``z is None`` rows are shown as skipped with their note.
    sig : ehservo.io.Signal
        The signal (``x`` [U], ``dt`` [s]).
    ref : numpy.ndarray or None
        :func:`savgol_reference` of ``sig.x`` (None: no metrics).
    window : int
        Reference window [samples].
    unit : str or None
        Unit label U.
    title : str
    """
    from rich.table import Table

    u = unit or "U"
    tab = Table(title=title, title_justify="left")
    tab.add_column("method")
    tab.add_column("options / note", overflow="fold", max_width=40)
    tab.add_column(f"v noise RMS [{u}/s]", justify="right")
    tab.add_column("v lag [samples (ms)]", justify="right")
    tab.add_column(f"a noise RMS [{u}/s^2]", justify="right")
    tab.add_column("a lag [samples (ms)]", justify="right")
    tab.add_column(f"∫v residual RMS [{u}]", justify="right")
    max_lag = max(1, min(sig.x.size // 4, 500))
    rows = list(runs)
    if ref is not None:
        rows.append(cmp.MethodRun("reference", 2, {}, ref[:, :3], "Savitzky-Golay, zero-phase"))
    for r in rows:
        if r.z is None:
            tab.add_row(r.name, f"skipped: {r.note}", *["—"] * 5)
            continue
        if ref is None:
            tab.add_row(r.name, r.note, *["—"] * 5)
            continue
        m = cmp.metrics(r.z, sig.x, sig.dt, ref, window, max_lag)
        is_ref = r.name == "reference"
        tab.add_row(
            r.name,
            r.note,
            _fmt(m["v_noise"]),
            "0 (by definition)" if is_ref else _fmt_lag(m["v_lag"], m["v_match"], sig.dt),
            _fmt(m["a_noise"]),
            "0 (by definition)" if is_ref else _fmt_lag(m["a_lag"], m["a_match"], sig.dt),
            _fmt(m["residual"]),
        )
    con.print(tab)
    if ref is not None:
        con.print(
            f"noise: RMS of estimate minus its own Savitzky-Golay smoothing ({window} samples); "
            f"lag: cross-correlation peak against the {cmp.reference_description(window, sig.dt)}"
            f", positive = behind, searched within ±{max_lag} samples ('weak': correlation r < "
            f"{WEAK_MATCH} at that lag: noise or transients dominate and the lag says little); "
            "∫v residual: RMS of "
            "signal minus the integrated velocity estimate (started at the first sample)."
        )

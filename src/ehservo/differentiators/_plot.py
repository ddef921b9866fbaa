"""Figure of a signal and its derivative estimates (one or several methods)."""

from __future__ import annotations

import numpy as np

__all__ = ["plot_estimates"]

_NAMES = ("position", "velocity", "acceleration")


def _label(name: str, unit: str, power: int) -> str:
    per = "" if power == 0 else ("/s" if power == 1 else f"/s^{power}")
    return f"{name} [{unit}{per}]"


def _limits(ref_col: np.ndarray) -> tuple[float, float]:
    lo, hi = float(np.min(ref_col)), float(np.max(ref_col))
    span = hi - lo if hi > lo else max(abs(hi), 1.0)
    return lo - 0.5 * span, hi + 0.5 * span


def plot_estimates(
    path,
    t: np.ndarray,
    x: np.ndarray,
    runs,
    *,
    ref=None,
    ref_label: str = "reference",
    unit: str | None = None,
    title: str = "",
    ax=None,
):
    """A figure with one panel per derivative: the signal, each run's estimates and the
    offline reference (dashed).

    Parameters
    ----------
    path : str or pathlib.Path or None
        Image file (format from the suffix); None: not saved.
    t : numpy.ndarray, shape (N,)
        Times [s].
    x : numpy.ndarray, shape (N,)
        Signal [U].
    runs : sequence of MethodRun
        Estimates; column j of ``run.z`` is f^(j) [U/s^j].
    ref : numpy.ndarray, shape (N, >= 3), optional
        Reference f, f', f''; when given (and several runs are shown) the derivative panels'
        y ranges are set to the reference range widened by half of it on each side, so that
        one very noisy estimate does not flatten the others.
    unit : str, optional
        Unit label U of the signal.
    title : str
        Figure title.
    ax : sequence of matplotlib.axes.Axes, optional
        Axes to draw into, one per panel (position, velocity, ...; extra axes are left
        alone); None makes a new figure.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (of ``ax[0]`` when ``ax`` is given).
    """
    n_panels = max([r.z.shape[1] for r in runs if r.z is not None] + [2])
    if ax is None:
        from matplotlib.figure import Figure

        fig = Figure(figsize=(9, 2.4 * n_panels + 0.6), layout="constrained")
        axes = fig.subplots(n_panels, 1, sharex=True, squeeze=False)[:, 0]
    else:
        axes = list(np.ravel(ax))
        if len(axes) < n_panels:
            raise ValueError(f"ax: {n_panels} axes needed (one per panel), got {len(axes)}")
        axes = axes[:n_panels]
        fig = axes[0].figure
    axes[0].plot(t, x, color="0.6", lw=2.5, label="signal")
    for j in range(n_panels):
        # one colour per method in every panel; the noisiest drawn first (underneath)
        here = [(i, r) for i, r in enumerate(runs) if r.z is not None and r.z.shape[1] > j]
        here.sort(key=lambda ir: -float(np.nanstd(np.diff(ir[1].z[:, j]))))
        for i, r in here:
            axes[j].plot(t, r.z[:, j], color=f"C{i}", lw=0.8, alpha=0.85, label=r.name)
    if ref is not None:
        for j in range(n_panels):
            axes[j].plot(t, ref[:, j], "k--", lw=1.0, label=ref_label)
            if j > 0 and len(runs) > 1:
                axes[j].set_ylim(*_limits(ref[:, j]))
    for j, ax in enumerate(axes):
        name = _NAMES[j] if j < len(_NAMES) else f"derivative {j}"
        ax.set_ylabel(_label(name, unit or "U", j))
        ax.grid(True, alpha=0.3)
    for ax in axes[:2]:
        handles, labels = ax.get_legend_handles_labels()
        order = sorted(range(len(labels)), key=lambda k: labels[k] == ref_label)
        ax.legend(
            [handles[k] for k in order], [labels[k] for k in order], loc="best", fontsize="small"
        )
    axes[-1].set_xlabel("time [s]")
    if title:
        fig.suptitle(title, fontsize="medium")
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig

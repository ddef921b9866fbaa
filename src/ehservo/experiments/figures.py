"""Figures of the paper's section 5 (figs. 2-17 in content), from simulated runs.

Axes in mm, mm/s, mm/s^2 and s; one PNG per figure, named after what it shows.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = ["FiguresCancelled", "write_figures"]


class _Panels:
    """One figure of 8 x 3.6 in with one axes, reused for every time-series panel.

    A new figure per panel costs about 95 ms of CPU (under the GIL) where a reused one costs
    about 60: its axes, ticks and grid lines are built once. Between panels the data lines
    and the legend are removed, and the colour cycle, the data limits, the autoscaling and
    the subplot parameters are reset, so each panel is laid out and drawn as on a new figure.
    Agg directly (``matplotlib.figure.Figure``), without pyplot's figure manager. The figure
    is made at the PNGs' 110 dpi, so the layout and the drawing share their text metrics
    (about 0.4 s less; the axes land within a pixel or two of a layout made at 100 dpi).
    """

    def __init__(self):
        self.fig = Figure(figsize=(8, 3.6), dpi=110)
        FigureCanvasAgg(self.fig)
        self.ax = self.fig.subplots()
        self._params = {k: getattr(self.fig.subplotpars, k)
                        for k in ("left", "right", "bottom", "top", "wspace", "hspace")}
        self.ax.set_xlabel("time [s]")
        self.ax.grid(alpha=0.3)

    def new(self, title, ylabel):
        self.ax.set_title(title, fontsize=10)
        self.ax.set_ylabel(ylabel)
        return self.fig, self.ax

    def save(self, path: Path):
        fig, ax = self.fig, self.ax
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        legend = ax.get_legend()
        for artist in [*ax.lines, *([legend] if legend is not None else [])]:
            artist.remove()
        ax.set_prop_cycle(None)
        ax.relim()
        ax.set_autoscale_on(True)
        fig.subplots_adjust(**self._params)


#: time bins of :func:`_bin_extremes`: the panels' width in pixels at 110 dpi (8 in)
_BINS = 880


def _bin_extremes(t, y, bins=_BINS):
    """``(t, y)`` reduced, for drawing only, to the first, smallest, largest and last sample
    of each of ``bins`` equal runs of samples (about one per pixel column of a panel): the
    line drawn covers the same pixels with a quarter of the segments or fewer. Unchanged
    when short or not all finite."""
    y = np.asarray(y)
    n = len(y)
    k = -(-n // bins)  # samples per bin
    if k < 8 or not np.all(np.isfinite(y)):
        return t, y
    m = -(-n // k)
    pad = np.concatenate([y, np.full(m * k - n, y[-1])]).reshape(m, k)
    base = np.arange(m) * k
    keep = np.concatenate([base, np.minimum(base + k - 1, n - 1),
                           base + pad.argmin(axis=1), base + pad.argmax(axis=1)])
    keep = np.unique(np.minimum(keep, n - 1))
    return np.asarray(t)[keep], y[keep]


def _save(fig, path: Path, written: list):
    written.panels.save(path)
    written.append(path)


def _panel(title, ylabel, written):
    return written.panels.new(title, ylabel)


def _position(r, title, path, written):
    fig, ax = _panel(title, "position [mm]", written)
    ax.plot(r.t, r.y_ref * 1e3, "k--", lw=1, label="desired position")
    ax.plot(r.t, r.y * 1e3, lw=0.9, label="position")
    ax.legend(fontsize=8)
    _save(fig, path, written)


def _error(r, title, path, written):
    fig, ax = _panel(title, "position error [mm]", written)
    ax.plot(r.t, r.error * 1e3, lw=0.8)
    _save(fig, path, written)


def _estimates(runs, true_run, key, title, ylabel, path, written, ref=None, ylim=None):
    fig, ax = _panel(title, ylabel, written)
    # the simulated true value first, in grey (in closed loop it carries the hydraulic
    # mode's ringing), then the estimates, then the desired value (as in the paper's figures)
    # (its thousands of full-height strokes drawn once per pixel column: 4x faster to draw)
    ax.plot(*_bin_extremes(true_run.t, getattr(true_run, key) * 1e3), color="0.6", lw=0.5,
            alpha=0.35, label="true (simulation, with the hydraulic mode's ringing)", zorder=1)
    for label, r in runs:
        ax.plot(r.t, getattr(r, key + "_hat") * 1e3, lw=0.6, label=f"estimated, {label}",
                alpha=0.6 if label.startswith("classic") else 1.0, zorder=2)
    desired = ref if ref is not None else getattr(true_run, key + "_ref")
    ax.plot(true_run.t, desired * 1e3, "k--", lw=0.9, label="desired", zorder=3)
    if ylim is None and key == "a":
        # scale to the estimates and the reference; the true acceleration's hydraulic ringing
        # (lightly damped 285 Hz mode) would otherwise flatten everything: it is clipped
        top = max([float(np.percentile(np.abs(r.a_hat), 99.9)) for _, r in runs]
                  + [float(np.abs(desired).max())]) * 1.3e3
        ylim = (-top, top)
    if ylim is not None:
        ax.set_ylim(*ylim)
    ax.legend(fontsize=8, loc="upper right")
    _save(fig, path, written)


def _inputs(runs, title, path, written):
    fig, ax = _panel(title, "valve input u [-]", written)
    for label, r in runs:
        ax.plot(r.t, r.u, lw=0.6, label=label, alpha=0.6 if label.startswith("classic") else 1)
    ax.legend(fontsize=8, loc="upper right")
    _save(fig, path, written)


def _lim(r, key, margin=1.5):
    m = float(abs(getattr(r, key)).max()) * 1e3 * margin
    return (-m, m) if m > 0 else None


class _Written(list):
    """The list of written paths; raises :class:`FiguresCancelled` once ``cancel`` is set
    (checked after each figure), so a figure thread stops within one figure."""

    def __init__(self, cancel):
        super().__init__()
        self._cancel = cancel
        self.panels = _Panels()

    def append(self, path):
        super().append(path)
        if self._cancel is not None and self._cancel.is_set():
            raise FiguresCancelled


class FiguresCancelled(Exception):
    """Raised by :func:`write_figures` when its ``cancel`` event was set."""


def write_figures(results: dict, out_dir: Path, cancel=None) -> list:
    """Write the figures for the runs in ``results`` (ID -> SimulationResult); returns paths.

    Figures (paper numbering in brackets): sine, linear law: position [2], error [3],
    velocity ARD vs classic [4], acceleration classic [5] and ARD [6], inputs [7];
    sine, backstepping: error [8], velocity [9], acceleration [10], input [11], and the same
    law fed by the classic scheme (not shown in the paper: "unusable"); quintic: errors
    [12, 14], inputs [13, 17], velocity [15] and acceleration [16] with the backstepping law;
    the desired-compensation law (not in the paper): errors and input, and its quintic error
    beside eq. (16)'s.

    ``cancel``: an optional :class:`threading.Event`; once set, the next figure written
    raises :class:`FiguresCancelled` (for a call in a thread).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    w: list = _Written(cancel)
    sla, slc = results.get("sine-linear-ard"), results.get("sine-linear-central")
    sba, sbc = results.get("sine-backstepping-ard"), results.get("sine-backstepping-central")
    qla, qba = results.get("quintic-linear-ard"), results.get("quintic-backstepping-ard")
    if sla is not None:
        _position(sla, "Sine, linear state feedback (22) with ARD: position",
                  out / "fig02_sine_linear_ard_position.png", w)
        _error(sla, "Sine, linear state feedback with ARD: position error",
               out / "fig03_sine_linear_ard_error.png", w)
        runs = [("ARD", sla)] + ([("classic eq. (23)", slc)] if slc is not None else [])
        _estimates(runs[::-1], sla, "v", "Sine, linear law: velocity, ARD vs classic scheme",
                   "velocity [mm/s]", out / "fig04_sine_linear_velocity_ard_vs_classic.png", w)
        if slc is not None:
            _estimates([("classic eq. (23), cascaded", slc)], slc, "a",
                       "Sine, linear law: acceleration by the classic scheme",
                       "acceleration [mm/s$^2$]",
                       out / "fig05_sine_linear_acceleration_classic.png", w)
        _estimates([("ARD", sla)], sla, "a", "Sine, linear law: acceleration by the ARD",
                   "acceleration [mm/s$^2$]", out / "fig06_sine_linear_acceleration_ard.png", w)
        _inputs(runs[::-1], "Sine, linear law: control input u1 (ARD and classic)",
                out / "fig07_sine_linear_control_input_ard_vs_classic.png", w)
    if sba is not None:
        _error(sba, "Sine, backstepping (16) with ARD: position error",
               out / "fig08_sine_backstepping_ard_error.png", w)
        _estimates([("ARD", sba)], sba, "v", "Sine, backstepping: velocity, ARD vs desired",
                   "velocity [mm/s]", out / "fig09_sine_backstepping_ard_velocity.png", w,
                   ref=sba.v_ref)
        _estimates([("ARD", sba)], sba, "a", "Sine, backstepping: acceleration, ARD vs desired",
                   "acceleration [mm/s$^2$]",
                   out / "fig10_sine_backstepping_ard_acceleration.png", w, ref=sba.a_ref,
                   ylim=_lim(sba, "a_ref", 2.0))
        _inputs([("ARD", sba)], "Sine, backstepping: control input u",
                out / "fig11_sine_backstepping_ard_control_input.png", w)
    if sbc is not None:
        _error(sbc, "Sine, backstepping fed by the classic scheme: position error",
               out / "sine_backstepping_classic_error.png", w)
        _inputs([("classic eq. (23)", sbc)] + ([("ARD", sba)] if sba is not None else []),
                "Sine, backstepping: control input with the classic scheme vs ARD",
                out / "sine_backstepping_control_input_classic_vs_ard.png", w)
    if qla is not None:
        _error(qla, "Polynomial, linear state feedback with ARD: position error",
               out / "fig12_quintic_linear_ard_error.png", w)
        _inputs([("ARD", qla)], "Polynomial, linear law: control input u1",
                out / "fig13_quintic_linear_ard_control_input.png", w)
    if qba is not None:
        _error(qba, "Polynomial, backstepping with ARD: position error",
               out / "fig14_quintic_backstepping_ard_error.png", w)
        _estimates([("ARD", qba)], qba, "v", "Polynomial, backstepping: velocity vs desired",
                   "velocity [mm/s]", out / "fig15_quintic_backstepping_ard_velocity.png", w,
                   ref=qba.v_ref)
        _estimates([("ARD", qba)], qba, "a",
                   "Polynomial, backstepping: acceleration vs desired", "acceleration [mm/s$^2$]",
                   out / "fig16_quintic_backstepping_ard_acceleration.png", w, ref=qba.a_ref,
                   ylim=_lim(qba, "a_ref", 2.0))
        _inputs([("ARD", qba)], "Polynomial, backstepping: control input u",
                out / "fig17_quintic_backstepping_ard_control_input.png", w)
    sda = results.get("sine-desired-compensation-ard")
    qda = results.get("quintic-desired-compensation-ard")
    if sda is not None:
        _error(sda, "Sine, desired-compensation backstepping with ARD: position error",
               out / "sine_desired_compensation_ard_error.png", w)
        _inputs([("ARD", sda)], "Sine, desired-compensation backstepping: control input u",
                out / "sine_desired_compensation_ard_control_input.png", w)
    if qda is not None:
        _error(qda, "Polynomial, desired-compensation backstepping with ARD: position error",
               out / "quintic_desired_compensation_ard_error.png", w)
        if qba is not None:
            fig, ax = _panel("Polynomial with ARD: position error, backstepping (16) vs desired "
                             "compensation", "position error [um]", w)
            ax.plot(qba.t, qba.error * 1e6, lw=0.7, label="backstepping (16)")
            ax.plot(qda.t, qda.error * 1e6, lw=0.7, label="desired compensation")
            ax.legend(fontsize=8, loc="upper right")
            _save(fig, out / "quintic_error_backstepping_vs_desired_compensation.png", w)
    return list(w)

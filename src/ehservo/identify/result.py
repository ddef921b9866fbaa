"""What :func:`ehservo.identify.fit` returns: :class:`FitResult`, with the fitted bench as a
``[plant]`` TOML table, a Markdown report and a figure (written together, atomically)."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from ..fields import settings_fields
from ..plant import BenchParams

__all__ = ["UNITS", "FitResult"]

#: unit of each BenchParams field (the fittable ones among them), read from its declaration
UNITS = {i.name: i.unit for i in settings_fields(BenchParams)}


@dataclass
class FitResult:
    """What :func:`fit` found.

    Attributes
    ----------
    params : BenchParams
        The fitted bench (the known fields, the fitted ones, defaults elsewhere).
    estimates : dict
        Fitted name -> value (SI, units in ``UNITS``).
    intervals : dict
        Fitted name -> (low, high), the 95 % interval.
    start : dict
        Fitted name -> the equation-error value that started the refinement.
    residuals : dict
        ``"y"`` [m], ``"p1"``, ``"p2"`` [Pa]: measured less re-simulated (from the fitted
        initial states), training windows, shape (n_windows, window).
    validation : dict
        Held-out windows: ``y_rms`` [m], ``p1_rms``, ``p2_rms`` [Pa], the noise levels
        ``y_noise_rms`` [m], ``p_noise_rms`` [Pa] estimated from the log, and
        ``score = y_rms / y_noise_rms`` (the held-out windows are re-simulated from the
        smoothed measured state: nothing is fitted to them), and ``velocity_dither_rms``
        [m/s] (the friction start's unseen velocity dither).
    held_out : dict
        ``t`` [s] and ``meas``, ``sim`` (``y``, ``p1``, ``p2``) of the held-out windows.
    nfev : int
        Model evaluations of the output-error stage.
    directional : dict
        Equation-error valve gain per flow direction, ``R_extend`` and ``R_retract``
        [m^3 s^-1 Pa^-1/2] (opening > 0 and < 0): the plant has one R; a large difference
        says the valve is not symmetric (the report prints both).
    """

    params: BenchParams
    estimates: dict
    intervals: dict
    start: dict
    residuals: dict
    validation: dict
    held_out: dict
    nfev: int
    directional: dict
    UNITS = UNITS

    def bench_toml(self):
        """The fitted bench as a ``[plant]`` table (what ``ehservo run --params`` reads)."""
        lines = ["# fitted by ehservo identify (SI units)", "[plant]"]
        for f in fields(BenchParams):
            v = getattr(self.params, f.name)
            lines.append(f"{f.name} = {int(v) if f.name == 'n_valves' else repr(float(v))}")
        return "\n".join(lines) + "\n"

    def report(self):
        """A Markdown report: the estimates, intervals, starts, validation."""
        rows = ["| parameter | estimate | 95 % interval | equation-error start | unit |",
                "|---|---|---|---|---|"]
        for k, v in self.estimates.items():
            lo, hi = self.intervals[k]
            rows.append(f"| {k} | {v:.6g} | [{lo:.6g}, {hi:.6g}] | {self.start[k]:.6g} | "
                        f"{UNITS[k]} |")
        va = self.validation
        return "\n".join([
            "# Identification report", "",
            "Equation-error start, then output-error refinement over re-simulated windows, "
            "each window's initial state fitted with the parameters (multiple shooting); "
            "95 % intervals from the delete-one-window jackknife "
            "(ehservo.identify.fit).", "", *rows, "",
            "## Held-out validation", "",
            f"- position RMS error {va['y_rms'] * 1e6:.3g} um against a sensor noise RMS of "
            f"{va['y_noise_rms'] * 1e6:.3g} um: score {va['score']:.3g}",
            f"- pressure RMS errors {va['p1_rms'] / 1e5:.4g} bar, {va['p2_rms'] / 1e5:.4g} bar "
            f"(noise {va['p_noise_rms'] / 1e5:.3g} bar)",
            f"- {self.nfev} model evaluations", "",
            "## Valve gain per flow direction (equation error)", "",
            f"- extending (opening > 0): R = {self.directional['R_extend']:.6g}, retracting: "
            f"R = {self.directional['R_retract']:.6g} m^3 s^-1 Pa^-1/2 (ratio "
            f"{self.directional['R_extend'] / self.directional['R_retract']:.4g}); the "
            "model has one R (a symmetric valve): a ratio far from 1 says it is not", "",
            "Figure: fit.png (measured against re-simulated position and pressures on "
            "held-out windows).", ""])

    def plot(self, path):
        """Measured against re-simulated position and pressures on a few held-out windows."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        h = self.held_out
        fig, ax = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
        for j in np.linspace(0, h["t"].shape[0] - 1, min(6, h["t"].shape[0])).astype(int):
            for i, (k, s) in enumerate((("y", 1e3), ("p1", 1e-5), ("p2", 1e-5))):
                ax[i].plot(h["t"][j], h["meas"][k][j] * s, "k.", ms=1)
                ax[i].plot(h["t"][j], h["sim"][k][j] * s, "r-", lw=1)
        for i, lab in enumerate(("y [mm]", "p1 [bar]", "p2 [bar]")):
            ax[i].set_ylabel(lab)
        ax[-1].set_xlabel("t [s] (held-out windows; black measured, red re-simulated)")
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)

    def write(self, out_dir):
        """bench.toml, report.md and fit.png into ``out_dir``, replaced together (atomic)."""
        from ..io.atomic import atomic_output_dir

        with atomic_output_dir(out_dir, members=("bench.toml", "report.md", "fit.png"),
                               what="out_dir") as tmp:
            (tmp / "bench.toml").write_text(self.bench_toml())
            (tmp / "report.md").write_text(self.report())
            self.plot(tmp / "fit.png")


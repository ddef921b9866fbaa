"""The report's sensitivity study: why each law holds (or wanders) at rest behind the ARD.

Numbers from :func:`ehservo.analysis.error_sensitivity` (the loop linearised at rest at the
final position of the polynomial move, sampled at 1 kHz) and from the polynomial runs.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..analysis import error_sensitivity, predict_error
from ..control import Backstepping
from ..plant import linearize
from .paper import QUINTIC_DISTANCE, paper_trajectories

__all__ = ["LAW_LABELS", "band_rms", "sensitivity_study", "write_bode"]

LAW_LABELS = {"linear": "linear (22)", "backstepping": "backstepping (16)",
              "desired_compensation": "desired compensation"}
SETTLE_S = 0.5  # [s] after the move, before the hold window of the prediction


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def band_rms(x, dt, lo=150.0, hi=450.0):
    """RMS of ``x`` in the band [lo, hi] Hz (zero-phase 4th-order Butterworth), same unit."""
    from scipy.signal import butter, sosfiltfilt

    sos = butter(4, [lo, hi], btype="bandpass", fs=1.0 / dt, output="sos")
    return _rms(sosfiltfilt(sos, x))


def sensitivity_study(plant, model, results: dict, quick: bool = False) -> dict:
    """DC gains and RMS predictions per law (keys of :data:`LAW_LABELS`), plus eq. (16)'s
    a2, q1, q0 computed from the formulas. ``results``: ID -> SimulationResult (the
    ``quintic-*-ard`` runs are used); ``model``: the controllers' design model."""
    y0 = QUINTIC_DISTANCE
    out: dict = {"y0_m": y0, "laws": {}}
    bs = Backstepping(model=model)
    a2 = linearize(model, y0=y0).a2
    c1, c2, c3 = bs.c1, bs.c2, bs.c3
    q1 = c1 * c2 + c1 * c3 + c2 * c3 + 2.0
    q0 = c1 * c2 * c3 + c1 + c3
    out["paper_law"] = {"gains_per_s": [c1, c2, c3], "a2_per_s2": a2, "q1_per_s2": q1,
                        "q0_per_s3": q0,
                        "dc_formula_m_per_m_s": (a2 - q1) / q0}
    import control

    for law in LAW_LABELS:
        sys = error_sensitivity(law, y0, params=plant)
        dc = np.ravel(control.dcgain(sys))
        row = {"dc_n_v_m_per_m_s": float(dc[0]), "dc_n_a_m_per_m_s2": float(dc[1]),
               "dc_n_y": float(dc[2]),
               "max_pole_radius": float(np.abs(control.poles(sys)).max())}
        r = results.get(f"quintic-{law.replace('_', '-')}-ard")
        if r is not None:
            t_hold = paper_trajectories(quick)["quintic"].t_move_end  # the final hold
            w = r.t >= t_hold + SETTLE_S
            t, e = predict_error(sys, r, t_from=t_hold)
            _, ev = predict_error(sys, r, inputs=("n_v",), t_from=t_hold)
            ww = t >= t_hold + SETTLE_S
            row.update({"hold_rms_simulated_m": _rms(r.error[w]),
                        "hold_rms_predicted_m": _rms(e[ww]),
                        "hold_rms_predicted_from_n_v_m": _rms(ev[ww]),
                        "hold_peak_to_peak_m": float(np.ptp(r.error[w])),
                        "n_v_rms_m_per_s": _rms(r.v_hat[w] - r.v[w]),
                        "a_rms_150_450_Hz_m_per_s2": band_rms(r.a[w], float(r.t[1] - r.t[0]))})
        out["laws"][law] = row
    return out


def write_bode(path: Path, plant, written: list) -> None:
    """Magnitude of the sampled sensitivities e / n_v, e / n_a, e / n_y for the three laws."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    dt = 1e-3
    f = np.logspace(-1, math.log10(0.5 / dt), 400)  # [Hz], up to Nyquist
    z = np.exp(2j * math.pi * f * dt)
    fig = Figure(figsize=(12, 3.8))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 3)
    titles = ("velocity-estimate error -> position error [m per m/s]",
              "acceleration-estimate error -> position error [m per m/s$^2$]",
              "position noise -> position error [m per m]")
    for law, label in LAW_LABELS.items():
        sys = error_sensitivity(law, QUINTIC_DISTANCE, params=plant)
        A, B, C = np.asarray(sys.A), np.asarray(sys.B), np.asarray(sys.C)
        eye = np.eye(A.shape[0])
        H = np.array([(C @ np.linalg.solve(zk * eye - A, B))[0] for zk in z])
        for i, ax in enumerate(axes):
            ax.loglog(f, np.abs(H[:, i]), lw=1, label=label)
    for ax, title in zip(axes, titles, strict=True):
        ax.set_title(title, fontsize=8)
        ax.set_xlabel("frequency [Hz]")
        ax.grid(alpha=0.3, which="both")
    axes[0].legend(fontsize=8)
    fig.suptitle(f"Error sensitivities, loop linearised at rest at {QUINTIC_DISTANCE * 1e3:.0f}"
                 " mm, sampled at 1 kHz (ehservo.analysis.error_sensitivity)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    written.append(path)

"""The report's discussion, written from the numbers of the run (no fixed verdicts)."""

from __future__ import annotations

import math

__all__ = ["discussion", "linear_sine_error_prediction"]


def _g(m, exp, key):
    return m.get(exp, {}).get(key)


def linear_sine_error_prediction(law, amplitude: float, frequency: float) -> float:
    """Mean abs tracking error [m] of the linear law (22) (paper form) on a sine, from the
    linear closed loop: |1 - b0 K_y / D(j w)| A 2 / pi with D the closed-loop polynomial."""
    w = 2.0 * math.pi * frequency
    s = 1j * w
    q2 = law.a1 + law.b0 * law.K_a
    q1 = law.a2 + law.b0 * law.K_v
    q0 = law.b0 * law.K_y
    e = 1.0 - q0 / (s**3 + q2 * s**2 + q1 * s + q0)
    return abs(e) * amplitude * 2.0 / math.pi


def discussion(m: dict, quick: bool = False, pred: float | None = None) -> str:
    """Paragraphs comparing the simulated metrics ``m`` (ID -> metrics) with the paper;
    ``pred`` is the linear-model prediction of the linear law's mean abs error [m]."""
    out = []
    la, ba = _g(m, "sine-linear-ard", "mean_abs_error_m"), _g(m, "sine-backstepping-ard",
                                                              "mean_abs_error_m")
    if la and ba:
        verdict = ("agrees with the paper's finding that backstepping tracks better"
                   if ba < la else "does NOT reproduce the paper's ordering")
        out.append(
            f"Sine: mean |error| {la * 1e3:.3f} mm with the linear law and {ba * 1e3:.3f} mm "
            f"with backstepping (ratio {la / ba:.2f}; paper 0.85 / 0.39 = 2.18); the simulation "
            f"{verdict}. The linear law (22) feeds back v and a without their references, so "
            "on a moving reference it lags: with its closed-loop polynomial the error is "
            "1 - b0 K_y / (s^3 + q2 s^2 + q1 s + q0) times the reference, "
            + (f"which predicts {pred * 1e3:.3f} mm of mean abs error on this sine (linear "
               "model, no noise), " if pred else "")
            + "set by its slow pole (50 rad/s by default). Backstepping uses the reference "
            "derivatives and cancels the model's f3 through g3 (eq. (16)); the simulated plant "
            "is described by that model almost exactly (only the smoothed friction and the "
            "spool dynamics differ), which is why it does much better here than on the "
            "paper's bench, whose perforated block and valves the model leaves out.")
    for ctrl in ("linear", "backstepping"):
        tva = _g(m, f"sine-{ctrl}-ard", "u_total_variation_per_s")
        tvc = _g(m, f"sine-{ctrl}-central", "u_total_variation_per_s")
        if tva is not None and tvc is not None:
            dv = _g(m, f"sine-{ctrl}-central", "diverged")
            ea = _g(m, f"sine-{ctrl}-ard", "mean_abs_error_m")
            ec = _g(m, f"sine-{ctrl}-central", "mean_abs_error_m")
            out.append(
                f"Chattering, {ctrl} law: total variation of u {tva:.1f} 1/s with the ARD and "
                f"{tvc:.1f} 1/s with the classic scheme (x{tvc / max(tva, 1e-12):.1f}); mean "
                f"abs error {ea * 1e3:.3f} mm and {ec * 1e3:.3f} mm"
                + ("; with the classic scheme the loop diverged." if dv else ".")
                + " The classic scheme's acceleration noise (about eps / Te^2 with +-10 um "
                "LVDT noise at 1 kHz) enters the law through the acceleration gain."
                + (" The paper calls backstepping with the classic scheme unusable; in this "
                   "simulation, with these gains, it is usable but its input varies several "
                   "times more." if ctrl == "backstepping" and not dv else ""))
    ql, qb = _g(m, "quintic-linear-ard", "static_error_m"), _g(m, "quintic-backstepping-ard",
                                                               "static_error_m")
    if ql is not None and qb is not None:
        out.append(
            f"Polynomial: static error {ql * 1e6:.0f} um (linear) and {qb * 1e6:.0f} um "
            f"(backstepping), paper 80 and 40 um. In the simulation the static error is set "
            "by the sensor noise and quantisation (about 5 um LSB, +-10 um noise), the "
            "differentiator's noise fed back through the gains, and the dry friction model; "
            "the bench's real friction and valve offsets are not modelled, so these numbers "
            "are a floor rather than a prediction.")
    mq_l = _g(m, "quintic-linear-ard", "max_abs_error_m")
    mq_b = _g(m, "quintic-backstepping-ard", "max_abs_error_m")
    if mq_l and mq_b:
        out.append(
            f"Polynomial, maximum dynamic error: {mq_l * 1e3:.3f} mm (linear) and "
            f"{mq_b * 1e3:.3f} mm (backstepping), paper 0.94 and 0.38 mm.")
    out.append(
        "What the simulation leaves out: the perforated block's capacitance, inertia and "
        "pressure drop (the paper's resistive-effect argument for backstepping), valve "
        "nonlinearities beyond the turbulent orifice (lap, hysteresis), and the real "
        "friction. Parameters the paper does not give (bulk modulus, dead volume, supply "
        "pressure, friction) are typical values listed below with their sources; the bulk "
        "modulus and the dead volume are tied together by the paper's 285 Hz figure.")
    if quick:
        out.append("These are quick (shortened) runs; use `ehservo paper` without --quick "
                   "for the full-length numbers.")
    return "\n\n".join(out)

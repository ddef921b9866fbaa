"""The report's discussion, written from the numbers of the run (no fixed verdicts)."""

from __future__ import annotations

import math

from .report import _fmt_len

__all__ = ["discussion", "linear_sine_error_prediction"]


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


def _g(m, exp, key):
    return m.get(exp, {}).get(key)


def _order(lin, bs, what):
    if lin is None or bs is None:
        return ""
    if bs < lin:
        return f"backstepping is better on {what}, as in the paper"
    return f"backstepping is NOT better on {what}: the paper's ordering is reversed here"


def _sensitivity_paragraph(sens: dict) -> str:
    pl = sens["paper_law"]
    laws = sens["laws"]
    bs, dc, li = laws["backstepping"], laws["desired_compensation"], laws["linear"]
    y0 = _fmt_len(sens["y0_m"])
    txt = (
        "Cause of the wander (`ehservo.analysis.error_sensitivity`: plant, spool and law "
        f"linearised at rest at {y0}, sampled at 1 kHz with a zero-order hold; inputs "
        "the velocity-estimate error n_v = v_hat - v, the acceleration-estimate error n_a and "
        "the position noise; figure `sensitivity_bode.png`). Eq. (16) cancels f3 with the "
        f"ESTIMATED velocity: the hydraulic stiffness a2 = {pl['a2_per_s2']:.3g} 1/s^2 is far "
        f"above the error polynomial's q1 = {pl['q1_per_s2']:.3g} 1/s^2 (gains "
        f"({', '.join(f'{c:g}' for c in pl['gains_per_s'])}) 1/s), "
        "so the law feeds the velocity estimate back positively and the error obeys "
        "e1 = (a2 - q1) / (s^3 + q2 s^2 + q1 s + q0) n_v (+ a smaller n_a term): "
        f"(a2 - q1) / q0 = {pl['dc_formula_m_per_m_s']:.3f} m of position error per m/s of "
        f"velocity-estimate error at DC (the linearised loop gives {bs['dc_n_v_m_per_m_s']:.3f}),"
        " low-passed near c1.")
    if "hold_rms_simulated_m" in bs:
        txt += (
            f" Fed the estimate errors logged in the final hold of the polynomial run (n_v RMS "
            f"{bs['n_v_rms_m_per_s'] * 1e3:.2f} mm/s), the linear model predicts "
            f"{_fmt_len(bs['hold_rms_predicted_m'])} RMS, "
            f"{_fmt_len(bs['hold_rms_predicted_from_n_v_m'])}"
            f" of it from n_v alone, against {_fmt_len(bs['hold_rms_simulated_m'])} simulated "
            f"(peak-to-peak {_fmt_len(bs['hold_peak_to_peak_m'])}): the velocity estimate, not "
            "the acceleration's 285 Hz content nor the ARD's gains at rest (the explanation "
            "this report gave before), sets the wander")
        if "a_rms_150_450_Hz_m_per_s2" in dc:
            txt += ("; the 285 Hz ringing of the true acceleration is itself excited by this "
                    "loop (RMS of the true acceleration in 150-450 Hz over the hold: "
                    f"{bs['a_rms_150_450_Hz_m_per_s2']:.2f} m/s^2, against "
                    f"{dc['a_rms_150_450_Hz_m_per_s2']:.3f} m/s^2 with the desired-compensation "
                    "law and the same ARD)")
        txt += "."
    txt += (
        " The desired-compensation law (`controller=\"desired_compensation\"`, "
        "`ehservo.control.desired_compensation`) compensates the stiffness at the virtual "
        "velocity alpha_1 = v_d - c1 e1 and the damping along the reference, so the estimates "
        "enter only through small negative gains: its DC gain from n_v is "
        f"{dc['dc_n_v_m_per_m_s']:.2e} m per m/s (linear law: {li['dc_n_v_m_per_m_s']:.2e})")
    if "hold_rms_simulated_m" in dc:
        txt += (f"; in the final hold it keeps {_fmt_len(dc['hold_rms_simulated_m'])} RMS "
                f"(predicted {_fmt_len(dc['hold_rms_predicted_m'])}, almost all from the "
                "position noise, which every law follows below its bandwidth), peak-to-peak "
                f"{_fmt_len(dc['hold_peak_to_peak_m'])}")
    return txt + "."


def _dc_valve_gain_lag(mm: dict) -> str:
    """The desired-compensation law's predicted sine error with R 20 % off, beside the runs."""
    from ..control import DesiredCompensation
    from .paper import SINE_AMPLITUDE, SINE_FREQUENCY

    rows = {f: mm.get(f"desired_compensation, R {s} %") for f, s in ((1.2, "+20"), (0.8, "-20"))}
    if not all(rows.values()):
        return ""
    v_max = SINE_AMPLITUDE * 2.0 * math.pi * SINE_FREQUENCY
    pred = 0.2 * v_max / DesiredCompensation().c1
    return (f": on the sine (v_d up to {v_max * 1e3:.0f} mm/s) this predicts a maximum error of "
            f"{_fmt_len(pred)} for R_m = R +- 20 %, simulated "
            f"{_fmt_len(rows[1.2]['max_abs_error_m'])} and "
            f"{_fmt_len(rows[0.8]['max_abs_error_m'])}")


def _mismatch_chatter(mm: dict, m: dict, factor: float = 10.0) -> str:
    """Sentence naming the mismatch runs whose input varies ``factor`` times more than the
    same law's nominal sine run (a limit cycle that 'not diverged' does not reveal)."""
    bad = []
    for key, row in mm.items():
        ctrl = key.split(",")[0]
        nom = _g(m, f"sine-{ctrl.replace('_', '-')}-ard", "u_total_variation_per_s")
        tv = row["u_total_variation_per_s"]
        if nom and tv > factor * nom:
            bad.append(f"{key} ({tv:.0f} 1/s against {nom:.1f} 1/s nominal)")
    if not bad:
        return ""
    return (" Not diverged is not well behaved: the input varies more than "
            f"{factor:.0f} times the nominal run's in " + "; ".join(bad)
            + ", a limit cycle.")


def _auto_paragraph(studies: dict) -> str:
    """What ``auto`` does in the loop, from the linear analysis and the gains table."""
    al, g = studies["auto_loop"], studies["gains"]
    parts = []
    for name, d in al.items():
        row = g.get(f"{name}, auto")
        err = (f": mean abs error {_fmt_len(row['mean_abs_error_m'])}, max "
               f"{_fmt_len(row['max_abs_error_m'])}" if row else "")
        parts.append(f"{name}: {d['n_kept']} of {d['n_bank']} filters kept (largest pole "
                     f"modulus over the bank {d['radius_max']:.4f} per tick){err}")
    return (
        "`auto` in the loop. Each filter of its bank, alone inside the loop linearised at "
        "rest (`error_sensitivity(..., differentiator=AutoKalman(dt).bank_filter(i))`, at the "
        "sine's lowest, middle and highest positions), either keeps every pole inside the "
        "unit circle or not; `simulate` keeps only the filters that do ("
        + "; ".join(parts)
        + "). With eq. (16) and its default gains every filter between about 0.8 and 40 Hz "
        "destabilises the loop: the bank's likelihood then favours the filter that explains "
        "the loop's own oscillation best, so without this restriction (measured over seeds "
        "0-49) 6 sine runs locked onto the fastest order-5 filter and oscillated at 22-28 mm "
        "and 13 quintic runs exceeded 1 mm (up to 7.4 mm); with it, no run exceeds 0.27 mm "
        "over the whole run (tests/simulation/test_auto_in_loop.py). The report called this "
        "a loop oscillation: it was one, set off by the estimator the bank chose. An "
        "older `auto` also produced estimates of 1e6-1e8 m/s on steps (its outlier guard and "
        "re-initialisation fed open-loop predictions back into the bank); that is fixed in "
        "the bank, and `simulate` flags any estimate beyond twice the bench's physical "
        "velocity or acceleration (`metrics['estimator_fault']`).")


def discussion(m: dict, quick: bool = False, pred: float | None = None,
               studies: dict | None = None, w_c: float | None = None,
               zeta_h: float | None = None, sens: dict | None = None) -> str:
    """Paragraphs comparing the simulated metrics ``m`` (ID -> metrics) with the paper.

    ``pred``: linear-model prediction of the linear law's mean abs error on the sine [m];
    ``studies``: the output of :func:`ehservo.experiments.studies.run_studies`;
    ``w_c``: the linear law's slowest closed-loop pole [rad/s]; ``zeta_h``: damping ratio of
    the plant's hydraulic mode at rest (linearised).
    """
    out = []
    la, ba = _g(m, "sine-linear-ard", "mean_abs_error_m"), _g(m, "sine-backstepping-ard",
                                                              "mean_abs_error_m")
    da = _g(m, "sine-desired-compensation-ard", "mean_abs_error_m")
    if la and ba:
        out.append(
            f"Sine: mean abs error {_fmt_len(la)} (linear) and {_fmt_len(ba)} (backstepping), "
            f"ratio {la / ba:.1f} (paper 0.85 / 0.39 = 2.2); {_order(la, ba, 'the sine')}. The "
            "linear law (22) feeds back v and a without their references, so it lags the "
            "sine by its closed-loop error transfer 1 - b0 K_y / (s^3 + q2 s^2 + q1 s + q0)"
            + (f", which predicts {_fmt_len(pred)} (linear model, no noise)" if pred else "")
            + ": its error is set by its slowest pole (a design choice"
            + (f", {w_c:.0f} rad/s here" if w_c else "")
            + "; the error scales as its inverse). Backstepping uses the reference derivatives "
            "and cancels the model's f3 through g3 (eq. (16))"
            + (f"; the desired-compensation law gives {_fmt_len(da)}" if da else "") + ".")
    for ctrl in ("linear", "backstepping"):
        tva = _g(m, f"sine-{ctrl}-ard", "u_total_variation_per_s")
        tvc = _g(m, f"sine-{ctrl}-central", "u_total_variation_per_s")
        if tva is not None and tvc is not None:
            ea = _g(m, f"sine-{ctrl}-ard", "mean_abs_error_m")
            ec = _g(m, f"sine-{ctrl}-central", "mean_abs_error_m")
            dv = _g(m, f"sine-{ctrl}-central", "diverged")
            out.append(
                f"Chattering, {ctrl} law: total variation of u {tva:.1f} 1/s with the ARD and "
                f"{tvc:.1f} 1/s with the classic scheme (x{tvc / max(tva, 1e-12):.1f}); mean "
                f"abs error {_fmt_len(ea)} and {_fmt_len(ec)}"
                + ("; with the classic scheme the loop diverged." if dv else ".")
                + " The classic scheme's acceleration noise (of order eps / Te^2 for LVDT noise "
                "eps at the period Te) enters the law through its acceleration gain."
                + (" The paper calls backstepping with the classic scheme unusable; here, with "
                   "these gains, it runs, with an input that varies several times more."
                   if ctrl == "backstepping" and not dv else ""))
    ql, qb = _g(m, "quintic-linear-ard", "static_error_m"), _g(m, "quintic-backstepping-ard",
                                                               "static_error_m")
    qd = _g(m, "quintic-desired-compensation-ard", "static_error_m")
    ex_st = None
    if studies:
        ex = studies["gains"].get("default (50, 700, 700), exact")
        ex_st = ex.get("quintic static_error_m") if ex else None
    if ql is not None and qb is not None:
        out.append(
            f"Polynomial, static error: {_fmt_len(ql)} (linear) and {_fmt_len(qb)} (backstepping), "
            f"paper 80 and 40 um; {_order(ql, qb, 'the static error')}. The simulated bench "
            "is ideal (no valve null bias, hysteresis or leakage, smooth friction), so the "
            "linear law holds the position to about the sensor's resolution; backstepping (16), "
            "fed by the ARD, wanders at rest (see the figure of its error)"
            + (f", while fed the true states it holds {_fmt_len(ex_st)} (table above)"
               if ex_st is not None else "")
            + (f". The desired-compensation law holds {_fmt_len(qd)}" if qd is not None else "")
            + ". Why: see the next paragraph; what a real valve adds (null bias, play, "
            "leakage) is in the last section of this discussion.")
    if sens:
        out.append(_sensitivity_paragraph(sens))
    mq_l = _g(m, "quintic-linear-ard", "max_abs_error_m")
    mq_b = _g(m, "quintic-backstepping-ard", "max_abs_error_m")
    if mq_l and mq_b:
        out.append(
            f"Polynomial, maximum dynamic error: {_fmt_len(mq_l)} (linear) and {_fmt_len(mq_b)} "
            f"(backstepping), paper 0.94 and 0.38 mm; {_order(mq_l, mq_b, 'the dynamic error')}.")
    if studies:
        g = studies["gains"]
        hi_ard = g.get("high (30, 1000, 1000), ard")
        hi_ex = g.get("high (30, 1000, 1000), exact")
        df_ex = g.get("default (50, 700, 700), exact")
        if hi_ard and hi_ex and df_ex:
            out.append(
                "Gains and estimator interact: the high-gain set gives "
                f"{_fmt_len(hi_ard['mean_abs_error_m'])} behind the ARD but, fed the true states, "
                f"its input varies {hi_ex['u_total_variation_per_s']:.0f} 1/s (a limit "
                "cycle at the sampling rate: it only works behind the ARD's low-pass), which is "
                "why the default is the lower set (with the true states: "
                f"{_fmt_len(df_ex['mean_abs_error_m'])}, "
                f"{df_ex['u_total_variation_per_s']:.1f} 1/s).")
        if "auto_loop" in studies:
            out.append(_auto_paragraph(studies))
        mm = studies["mismatch"]
        worst = {c: max((mm[k]["max_abs_error_m"] for k in mm if k.startswith(c + ",")),
                        default=None)
                 for c in ("linear", "backstepping", "desired_compensation")}
        anydiv = any(v["diverged"] for v in mm.values())
        out.append(
            "Model mismatch (table above): "
            + ("no run diverged" if not anydiv else "SOME RUNS DIVERGED")
            + f"; the worst maximum error is {_fmt_len(worst['linear'])} for the linear law, "
            f"{_fmt_len(worst['backstepping'])} for backstepping and "
            f"{_fmt_len(worst['desired_compensation'])} for desired compensation. Both "
            "backstepping laws are sensitive to the valve gain R of their model (they divide by "
            "g3, so their feedforward scales with 1/R): with the model's R_m instead of the "
            "bench's R the desired-compensation law's input is scaled by R / R_m, and the "
            "plant's -a2 v balances the law's (R / R_m) a2 (v_d - c1 e1) only with "
            "e1 = (1 - R_m / R) v_d / c1 (no integral action)"
            + _dc_valve_gain_lag(mm)
            + "; beta cancels out of its feedforward (a2 / g3 does not depend on beta). Their "
            "advantage over the linear law holds only while R is known well."
            + _mismatch_chatter(mm, m))
    out.append(
        "What the headline runs leave out: the perforated block's capacitance, inertia and "
        "pressure drop (the paper's resistive-effect argument for backstepping), the spool's "
        "lap, and the real friction. They run on the ideal bench (`BenchParams.ideal()`: no "
        "valve null bias, play or valve-centre leakage); those three imperfections are "
        "modelled (`BenchParams` fields null_bias, hysteresis, K_c0) and their effect on the "
        "static error is the subject of the last section below, which also reruns the "
        "experiments on `BenchParams.typical_bench()`. Parameters the paper does not give "
        "(bulk modulus, dead volume, supply pressure, friction) are typical values listed "
        "below with their sources; the bulk modulus and the dead volume are tied together "
        "by the paper's 285 Hz figure. The hydraulic mode is lightly damped"
        + (f" (damping ratio {zeta_h:.3f} at rest, linearised)" if zeta_h else "")
        + ": viscous friction only, no valve leakage in the headline runs (the typical "
        "bench's leakage barely changes it, see below), so the true acceleration in closed "
        "loop rings at the hydraulic frequency; the acceleration errors in the tables "
        "include that ringing.")
    if quick:
        out.append("These are quick (shortened) runs; use `ehservo paper` without --quick "
                   "for the full-length numbers.")
    return "\n\n".join(out)

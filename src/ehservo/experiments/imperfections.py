r"""Static error of a real bench: valve null bias, hysteresis (play) and leakage (issue 10).

Both laws of the paper are type 0 with respect to anything added at the valve input: at
rest (v = a = 0, estimates unbiased, reference constant) the law's output must equal the
input ``u_ss`` that holds the plant still, and the position error is what makes it so.

Plant at rest at ``y`` (``S (p1 - p2) = -M g_y = S dp``): the chamber equations with the
valve-centre leakage (``n K_c0`` per land) and the piston-seal leakage ``C_leak`` give
balanced pressures ``p1 + p2 = pP + pT`` and the spool opening
``xs_ss = (C_leak + n K_c0) dp / (R_tot sqrt_reg((pP - pT - |dp|) / 2))`` (sign of dp); the
spool sits at ``sat(u) - null_bias``, so ``u_ss = xs_ss + null_bias``, and with a play of
full width H any ``u`` within ``u_ss +- H / 2`` holds it (:func:`rest_input`).

Linear law (22): ``u = u_e - K_y e`` at rest, so exactly
``e_ss = (u_e - u_ss) / K_y`` (band ``+- H / (2 K_y)``), ``K_y = q0 / b0`` [1/m]
(:func:`linear_static_error`); ``u_e`` is the design model's ``u_op`` (leakage only: the
controller cannot know the bias).

Backstepping (16): at rest ``e2 = c1 e1``, ``e3 = (1 + c1 c2) e1`` and
``k1 + c1 k2 + (1 + c1 c2) k3 = c1 c2 c3 + c1 + c3 = q0`` (the constant of the error
polynomial), so ``w = -f3 - q0 e1`` and ``u = w / g3`` give exactly
``e_ss = -(g3 u_ss + f3) / q0`` (:func:`backstepping_static_error`): the same form, with
the position stiffness ``q0 / g3`` [1/m] and ``-f3 / g3`` as the model's leakage feedforward.

Desired compensation (:mod:`ehservo.control.desired_compensation`): at rest ``e2 = c1 e1``,
``e3 = (gamma1 + c1 c2) e1``, the compensation is ``-f3 - a2(y) c1 e1`` and
``k1 + c1 k2 + (gamma1 + c1 c2) k3 = c1 c2 c3 + c3 gamma1``, so ``w = -f3 - q0 e1`` with
``q0 = c1 c2 c3 + c1 a2(y) + c3 gamma1`` (the constant of its error polynomial, gamma2 =
a2(y) the model's hydraulic stiffness): exactly ``e_ss = -(g3 u_ss + f3) / q0``
(:func:`desired_compensation_static_error`). The hydraulic stiffness enters q0 through
``c1 a2``: this law is the stiffest of the three at rest.

So a bias b moves each law by ``b g3 / q0`` (``b / K_y`` for the linear one): the ratio of
their static errors is the ratio of their position stiffnesses, whatever the bias.
:func:`study` puts numbers on this.
"""

from __future__ import annotations

import math

import numpy as np

from ..control import Backstepping, DesiredCompensation, LinearStateFeedback, design_params
from ..control.desired_compensation import hydraulic_stiffness_nb
from ..plant import BenchParams, f3_nb, g3_nb, linearize, natural_frequency
from ..plant.hydraulics import sqrt_reg
from ..plant.params import (
    TYPICAL_HYSTERESIS,
    TYPICAL_NULL_BIAS,
    TYPICAL_P_S,
    TYPICAL_Q_C,
)
from ..simulation import simulate

__all__ = ["rest_input", "linear_static_error", "backstepping_static_error",
           "desired_compensation_static_error", "rest_q0", "study",
           "PAPER_STATIC_ERRORS", "DATASHEET"]

#: The paper's static errors after the polynomial move [m] (section 5).
PAPER_STATIC_ERRORS = {"linear": 80e-6, "backstepping": 40e-6}
#: Datasheet bounds of two-stage flow servovalves of the paper's size (MOOG 760 / G761
#: class), fractions of rated input; leakage as the typical bench's (see plant.params).
DATASHEET = {"null_shift_temperature_per_55K": 0.02, "null_shift_supply_80_110pct": 0.02,
             "hysteresis_max": 0.03, "threshold_max": 0.005}


def _bench(params):
    return BenchParams() if params is None else params


def rest_input(params=None, y=0.0):
    """Input holding the plant at rest at ``y`` [m], exactly (the plant's sqrt_reg).

    Returns
    -------
    dict with ``u_ss`` [-] (middle of the holding band), ``half_band`` [-] (H / 2, the
    play's half width), ``xs_ss`` [-] (spool opening feeding the leakage), ``p1``, ``p2``
    [Pa] (rest pressures). ``y`` enters only through the (unused) volumes: at rest the
    flows balance whatever the position.
    """
    p = _bench(params)
    dp = -p.M * p.g_y / p.S
    pm = 0.5 * (p.pP + p.pT)
    p1, p2 = pm + 0.5 * dp, pm - 0.5 * dp
    drop = 0.5 * (p.pP - p.pT - abs(dp))  # across each metering land, both chambers
    kq = p.R_total * float(sqrt_reg(drop, p.p_reg))
    xs = (p.C_leak + p.n_valves * p.K_c0) * dp / kq
    return {"u_ss": xs + p.null_bias, "half_band": 0.5 * p.hysteresis, "xs_ss": xs,
            "p1": p1, "p2": p2}


def linear_static_error(law, params=None, y=0.0):
    """Static error [m] of the linear law (22) on the bench ``params`` at rest at ``y``.

    ``e_ss = (u_e - u_ss) / K_y`` (exact at rest); returns ``(e_ss, e_lo, e_hi)`` with the
    band the play of width H allows, ``(u_e - u_ss -+ H / 2) / K_y``.
    """
    r = rest_input(params, y)
    e = (law.u_e - r["u_ss"]) / law.K_y
    d = r["half_band"] / law.K_y
    return e, e - d, e + d


def rest_q0(law, y=0.0):
    """Constant q0 [1/s^3] of the error polynomial of a model-based law at rest.

    Backstepping (16): ``c1 c2 c3 + c1 + c3``; desired compensation:
    ``c1 c2 c3 + c1 a2(y) + c3 gamma1`` with a2 the law's model stiffness (module docstring).

    Parameters
    ----------
    law : Backstepping or DesiredCompensation
        The law (its gains c1, c2, c3 [1/s], gamma1 [1/s^2] and design model).
    y : float
        Rest position [m] (a2 depends on it through the chamber volumes).

    Raises
    ------
    ValueError
        If ``law`` is neither of the two model-based laws.
    """
    c1, c2, c3 = law.c1, law.c2, law.c3
    if isinstance(law, DesiredCompensation):
        a2 = float(hydraulic_stiffness_nb(float(y), law.model_array()))
        return c1 * c2 * c3 + c1 * a2 + c3 * law.gamma1
    if isinstance(law, Backstepping):
        return c1 * c2 * c3 + c1 + c3
    raise ValueError(f"law must be a Backstepping or DesiredCompensation, got {law!r}")


def _model_law_static_error(law, params, y):
    r = rest_input(params, y)
    p = _bench(params)
    pm = law.model_array()
    q0 = rest_q0(law, y)
    f3 = float(f3_nb(float(y), 0.0, 0.0, r["p1"], r["p2"], pm))

    def e_of(u):
        g3 = float(g3_nb(float(y), r["p1"], r["p2"], p.pP, p.pT, 1.0 if u >= 0 else -1.0, pm))
        return -(g3 * u + f3) / q0

    lo, hi = e_of(r["u_ss"] + r["half_band"]), e_of(r["u_ss"] - r["half_band"])
    return e_of(r["u_ss"]), lo, hi


def backstepping_static_error(law, params=None, y=0.0):
    """Static error [m] of backstepping (16) on the bench ``params`` at rest at ``y`` [m].

    ``e_ss = -(g3 u_ss + f3) / q0``, ``q0 = c1 c2 c3 + c1 + c3``, g3 and f3 of the law's
    model at the rest pressures (branch of sign(u_ss)); returns ``(e_ss, e_lo, e_hi)`` with
    the play's band ``u_ss -+ H / 2``.
    """
    return _model_law_static_error(law, params, y)


def desired_compensation_static_error(law, params=None, y=0.0):
    """Static error [m] of the desired-compensation law on a bench at rest.

    ``e_ss = -(g3 u_ss + f3) / q0``, ``q0 = c1 c2 c3 + c1 a2(y) + c3 gamma1`` (module
    docstring), g3 and f3 of the law's model at the rest pressures.

    Parameters
    ----------
    law : DesiredCompensation
        The law, with its design model (which knows neither the bias nor the play).
    params : BenchParams or None
        The bench (plant) the law runs on; None gives the ideal bench.
    y : float
        Rest position [m].

    Returns
    -------
    tuple of float
        ``(e_ss, e_lo, e_hi)`` [m]: the error at the middle of the play's band
        ``u_ss -+ H / 2`` and at its two edges.
    """
    if not isinstance(law, DesiredCompensation):
        raise ValueError(f"law must be a DesiredCompensation, got {law!r}")
    return _model_law_static_error(law, params, y)


def _stiffness(law, y):
    """Position stiffness q0 / g3 [1/m] of a model-based law at rest at ``y`` (balanced p)."""
    r = rest_input(law.model, y)
    g3 = float(g3_nb(float(y), r["p1"], r["p2"], law.model.pP, law.model.pT, 1.0,
                     law.model_array()))
    return rest_q0(law, y) / g3


def study(plant=None, *, y_hold=0.05, seed=0, quick=False, simulate_runs=True,
          sim=simulate):
    """The paper's static errors explained from datasheet imperfections (no fitting).

    Parameters
    ----------
    plant : BenchParams or None, the bench the laws are designed on (default: ideal).
    y_hold : float, position of the final hold of the paper's polynomial [m].
    seed : int, noise seed of the check runs. quick : shorter check runs.
    simulate_runs : bool, also simulate the polynomial on ``BenchParams.typical_bench()``
        with both laws fed by the ARD and compare with the predictions.
    sim : callable, called for :func:`ehservo.simulate` (``ehservo paper``: a
        :class:`~ehservo.experiments._runs.RunCache`).

    Returns
    -------
    dict: numbers with their unit in the key (``_m``, ``_per_m``, ``_frac``, ``_um``),
    and ``"text"``, a short paragraph for the report.
    """
    p = _bench(plant)
    design = design_params(p)
    lin = LinearStateFeedback.design(design)
    bs = Backstepping(model=design)
    dc = DesiredCompensation(model=design)
    k_lin = lin.K_y
    k_bs = _stiffness(bs, y_hold)
    k_dc = _stiffness(dc, y_hold)
    out: dict = {"linear_stiffness_K_y_per_m": k_lin,
                 "backstepping_stiffness_q0_over_g3_per_m": k_bs,
                 "desired_compensation_stiffness_q0_over_g3_per_m": k_dc,
                 "desired_compensation_q0_per_s3": rest_q0(dc, y_hold),
                 "linear_error_per_percent_bias_m": 0.01 / k_lin,
                 "backstepping_error_per_percent_bias_m": 0.01 / k_bs,
                 "desired_compensation_error_per_percent_bias_m": 0.01 / k_dc}
    # offsets at the valve input that would give the paper's numbers with these laws
    need_lin = PAPER_STATIC_ERRORS["linear"] * k_lin
    need_bs = PAPER_STATIC_ERRORS["backstepping"] * k_bs
    out["input_offset_for_paper_linear_frac"] = need_lin
    out["input_offset_for_paper_backstepping_frac"] = need_bs
    # temperature drift (datasheet null shift) that produces those offsets
    per_k = DATASHEET["null_shift_temperature_per_55K"] / 55.6
    out["oil_temperature_change_for_paper_linear_K"] = need_lin / per_k
    out["oil_temperature_change_for_paper_backstepping_K"] = need_bs / per_k
    # a threshold-wide play alone: half band
    out["threshold_play_band_linear_m"] = 0.5 * DATASHEET["threshold_max"] / k_lin
    out["threshold_play_band_backstepping_m"] = 0.5 * DATASHEET["threshold_max"] / k_bs
    # a play alone (error anywhere in +-H / (2 K)): the full width reaching the paper's numbers
    out["play_width_for_paper_linear_frac"] = 2.0 * need_lin
    out["play_width_for_paper_backstepping_frac"] = 2.0 * need_bs
    # a common input offset gives e_bs / e_lin = K_y / (q0 / g3); the paper's 0.5 needs
    out["ratio_backstepping_over_linear_common_offset"] = k_lin / k_bs
    out["paper_ratio_backstepping_over_linear"] = (PAPER_STATIC_ERRORS["backstepping"]
                                                  / PAPER_STATIC_ERRORS["linear"])
    out["backstepping_q0_per_s3"] = bs.c1 * bs.c2 * bs.c3 + bs.c1 + bs.c3
    out["backstepping_q0_for_paper_ratio_per_s3"] = (
        (bs.c1 * bs.c2 * bs.c3 + bs.c1 + bs.c3) * (k_lin / k_bs) / out[
            "paper_ratio_backstepping_over_linear"])
    # leakage: the input it needs at rest with the gravity load, and the damping it adds
    typ = BenchParams.typical_bench()
    r_leak = rest_input(typ.replace(null_bias=0.0, hysteresis=0.0), y_hold)
    out["typical_leakage_K_c0_m3_per_s_Pa"] = typ.K_c0
    out["typical_leakage_Q_c_m3_per_s"] = TYPICAL_Q_C
    out["typical_leakage_p_s_Pa"] = TYPICAL_P_S
    out["leakage_rest_input_frac"] = r_leak["xs_ss"]
    out["leakage_static_error_linear_if_uncompensated_m"] = r_leak["xs_ss"] / k_lin
    # the datasheet leakage Q_c (at p_s, Merritt's relation) that alone would give the paper's
    # 80 um to an uncompensated linear law: xs_ss scales with n K_c0
    q_c_paper = TYPICAL_Q_C * need_lin / r_leak["xs_ss"]
    out["leakage_Q_c_for_paper_linear_m3_per_s"] = q_c_paper
    out["rated_flow_per_valve_m3_per_s"] = 19e-3 / 60.0
    z = {}
    for name, bp in (("ideal", p.replace(K_c0=0.0, C_leak=0.0)), ("typical", typ)):
        ev = np.linalg.eigvals(linearize(bp, y0=0.0, form="pressure").A)
        osc = ev[np.abs(ev.imag) > 1.0]
        z[name] = float(-osc[0].real / abs(osc[0])) if osc.size else math.nan
    out["hydraulic_damping_ratio_ideal"] = z["ideal"]
    out["hydraulic_damping_ratio_typical_leakage"] = z["typical"]
    out["hydraulic_frequency_mid_stroke_Hz"] = natural_frequency(p, 0.0)
    out["typical_null_bias_frac"] = TYPICAL_NULL_BIAS
    out["typical_hysteresis_frac"] = TYPICAL_HYSTERESIS
    # predictions on the typical bench (the laws designed on its design model)
    tdes = design_params(typ)
    tlin = LinearStateFeedback.design(tdes)
    tbs = Backstepping(model=tdes)
    out["typical_predicted_linear_m"] = list(linear_static_error(tlin, typ, y_hold))
    out["typical_predicted_backstepping_m"] = list(backstepping_static_error(tbs, typ, y_hold))
    out["typical_predicted_desired_compensation_m"] = list(desired_compensation_static_error(
        DesiredCompensation(model=tdes), typ, y_hold))
    if simulate_runs:
        from .paper import EXPERIMENTS, paper_trajectories, run_experiment

        tr = paper_trajectories(quick)["quintic"]
        runs = {}
        for exp in EXPERIMENTS:  # every headline experiment, on the typical bench
            r = run_experiment(exp, seed=seed, quick=quick, plant_params=typ, sim=sim)
            runs[exp.id] = {k: r.metrics[k] for k in ("mean_abs_error_m", "max_abs_error_m",
                                                      "static_error_m", "diverged")}
            if exp.trajectory == "quintic" and exp.differentiator == "ard":
                hm = tr.hold_mask(r.t, settle=0.2)
                e = r.y[hm] - r.y_ref[hm]
                out[f"typical_simulated_{exp.controller}_mean_error_m"] = float(np.mean(e))
                out[f"typical_simulated_{exp.controller}_static_error_m"] = r.metrics[
                    "static_error_m"]
        out["typical_bench_experiments"] = runs
    out["headline_bench_is_ideal"] = p == BenchParams.ideal()
    out["text"] = _text(out)
    return out


def _typical_runs_sentence(runs: dict) -> str:
    if not runs:
        return ""
    parts = []
    for exp_id, m in runs.items():
        if exp_id.endswith("-ard"):
            st = m["static_error_m"]
            parts.append(f"{exp_id} mean {_um(m['mean_abs_error_m'])}"
                         + (f", static {_um(st)}" if st is not None else "")
                         + (" (DIVERGED)" if m["diverged"] else ""))
    from .paper import PAPER_RESULTS as P

    paper = (f"paper: sine {_um(P['sine-linear-ard']['mean_abs_error_m'])} / "
             f"{_um(P['sine-backstepping-ard']['mean_abs_error_m'])}, static "
             f"{_um(P['quintic-linear-ard']['static_error_m'])} / "
             f"{_um(P['quintic-backstepping-ard']['static_error_m'])}")
    return (f" The paper's experiments on the typical bench (ARD; {paper}, linear / "
            "backstepping): " + "; ".join(parts) + ".")


def _um(v):
    return f"{v * 1e6:.0f} um" if abs(v) >= 2e-6 else f"{v * 1e6:.2f} um"


def _text(d: dict) -> str:
    s = [
        "Static error and the bench's imperfections (ehservo.experiments.imperfections). The "
        "three laws are type 0 at the valve input: at rest the law must output the input u_ss that "
        "holds the plant still (u_ss = null bias + the opening feeding the leakage, within "
        "+-H/2 of a play of width H), and the error is e_ss = -(u_ss - u_e) / K with the "
        f"position stiffness K = K_y = {d['linear_stiffness_K_y_per_m']:.1f} /m for the linear "
        "law and K = q0 / g3 = "
        f"{d['backstepping_stiffness_q0_over_g3_per_m']:.1f} /m for backstepping (q0 = c1 c2 c3"
        " + c1 + c3) and "
        f"{d['desired_compensation_stiffness_q0_over_g3_per_m']:.1f} /m for desired "
        "compensation (q0 = c1 c2 c3 + c1 a2 + c3 gamma1 = "
        f"{d['desired_compensation_q0_per_s3']:.3g} 1/s^3, a2 the hydraulic stiffness; "
        "derivations in the module). A 1 % null bias thus gives "
        f"{_um(d['linear_error_per_percent_bias_m'])} (linear), "
        f"{_um(d['backstepping_error_per_percent_bias_m'])} (backstepping) and "
        f"{_um(d['desired_compensation_error_per_percent_bias_m'])} (desired compensation). "
        "The linear law and desired compensation are about equally stiff because both keep "
        "the hydraulic stiffness in q0 (q0 close to c1 a2 with the same position bandwidth "
        "c1: K close to c1 a2 / g3, c1 over the valve-cylinder velocity gain), while eq. (16) "
        "replaces a2 by c2 c3: no gain choice removes a null bias's error from a law "
        "without integral action, only a stiffer position loop shrinks it.",
        "The paper's 80 um (linear) needs an input offset of "
        f"{100 * d['input_offset_for_paper_linear_frac']:.2f} % with our linear gains: the "
        "datasheet null shift (< "
        f"{100 * DATASHEET['null_shift_temperature_per_55K']:g} % per 55 K of oil "
        f"temperature, < {100 * DATASHEET['null_shift_supply_80_110pct']:g} % over 80-110 % "
        "supply) "
        f"reaches it after {d['oil_temperature_change_for_paper_linear_K']:.0f} K of drift "
        "from the commissioning null, and a play as wide as the datasheet threshold "
        f"({100 * DATASHEET['threshold_max']:g} %) "
        f"alone leaves +-{_um(d['threshold_play_band_linear_m'])} (a play alone would need a "
        f"width of {100 * d['play_width_for_paper_linear_frac']:.1f} %: "
        + ("inside" if d['play_width_for_paper_linear_frac'] <= DATASHEET['hysteresis_max']
           else "outside")
        + f" the {100 * DATASHEET['hysteresis_max']:g} % hysteresis bound, "
        + ("above" if d['play_width_for_paper_linear_frac'] > DATASHEET['threshold_max']
           else "below")
        + f" the {100 * DATASHEET['threshold_max']:g} % threshold): numbers of the paper's "
        "size are what a datasheet valve gives. Its 40 um (backstepping) needs "
        f"{100 * d['input_offset_for_paper_backstepping_frac']:.3f} % with our backstepping "
        f"gains ({d['oil_temperature_change_for_paper_backstepping_K']:.1f} K of drift): the "
        "same valve under both laws gives a backstepping static error "
        f"{d['ratio_backstepping_over_linear_common_offset']:.1f} times the linear one, not "
        f"{d['paper_ratio_backstepping_over_linear']:.1f} times. The paper's ordering "
        "therefore says its backstepping loop was stiffer at rest (q0 near "
        f"{d['backstepping_q0_for_paper_ratio_per_s3']:.2g} 1/s^3 against our "
        f"{d['backstepping_q0_per_s3']:.3g}), or that the bias differed between the runs; "
        "it is not a consequence of the nonlinear law, and dry friction (the paper's "
        "explanation) cannot set it: with a valve-controlled cylinder a force at rest only "
        "changes the load pressure, which costs leakage flow and nothing else (stiction can "
        "make the loop stick and slip, not hold an offset).",
        "Leakage: a land leakage of "
        f"{d['typical_leakage_Q_c_m3_per_s'] * 6e4:.1f} l/min at "
        f"{d['typical_leakage_p_s_Pa'] / 1e5:.0f} bar (K_c0 = Q_c / (2 p_s) = "
        f"{d['typical_leakage_K_c0_m3_per_s_Pa']:.2g} m^3/(s Pa) per valve) asks "
        f"{100 * d['leakage_rest_input_frac']:.4f} % of input to carry the gravity load: "
        f"{_um(d['leakage_static_error_linear_if_uncompensated_m'])} if uncompensated, so "
        "leakage cannot explain the paper's numbers (80 um would need a land leakage of "
        f"{d['leakage_Q_c_for_paper_linear_m3_per_s'] * 6e4:.0f} l/min at the same pressure, "
        f"{d['leakage_Q_c_for_paper_linear_m3_per_s'] / d['rated_flow_per_valve_m3_per_s']:.0f}"
        " times the valve's rated flow); it raises the hydraulic damping ratio "
        f"from {d['hydraulic_damping_ratio_ideal']:.4f} to "
        f"{d['hydraulic_damping_ratio_typical_leakage']:.4f}.",
    ]
    if "typical_simulated_linear_mean_error_m" in d:
        pl, pb = d["typical_predicted_linear_m"], d["typical_predicted_backstepping_m"]
        pd = d["typical_predicted_desired_compensation_m"]
        s.append(
            "Check on `BenchParams.typical_bench()` (null bias "
            f"{100 * d['typical_null_bias_frac']:.2f} %, play "
            f"{100 * d['typical_hysteresis_frac']:.1f} %, the leakage above), polynomial with "
            "the ARD: linear law mean error "
            f"{_um(d['typical_simulated_linear_mean_error_m'])} (predicted {_um(pl[0])}, band "
            f"{_um(pl[1])} to {_um(pl[2])}), backstepping "
            f"{_um(d['typical_simulated_backstepping_mean_error_m'])} (predicted {_um(pb[0])}, "
            f"band {_um(pb[1])} to {_um(pb[2])})"
            + (", desired compensation "
               f"{_um(d['typical_simulated_desired_compensation_mean_error_m'])} (predicted "
               f"{_um(pd[0])}, band {_um(pd[1])} to {_um(pd[2])})"
               if "typical_simulated_desired_compensation_mean_error_m" in d else "")
            + "; inside the band the play makes the loop hunt "
            "slowly (datasheets' 'high threshold: hunting'), around the band's middle."
            + _typical_runs_sentence(d.get("typical_bench_experiments", {}))
            + (" The headline runs above use the ideal bench (today's plant): the bias of the "
               "paper's bench is unknown and drifts, and choosing one would fit, not explain, "
               "its numbers." if d.get("headline_bench_is_ideal") else ""))
    return "\n\n".join(s)

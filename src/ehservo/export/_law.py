"""C99 templates of the control laws: backstepping (eqs. (16)-(21)) and linear state feedback
(eq. (22)).

``u = ehservo_<law>_u(&params, y_d, v_d, a_d, a_d', y, v_hat, a_hat, p1, p2, pP, pT)``: a
pure function of the reference, the measured position and pressures and the
differentiator's estimates, with the gains and the design model's parameters in a struct.
The arithmetic mirrors the numba kernels (:func:`ehservo.control.backstepping_u`,
:func:`ehservo.plant.f3_nb`, :func:`ehservo.plant.g3_nb`,
:func:`ehservo.control.linear_u`) operation by operation; the values are read by name from
the controller's dataclass fields and its design model's :class:`~ehservo.plant.BenchParams`
fields.
"""

from __future__ import annotations

from ..control import (
    Backstepping,
    DesiredCompensation,
    LinearStateFeedback,
    Servo,
)
from ._common import CField, setting
from ._law_common import LAW_INPUTS, _assemble, _model_checks, _model_fields, _unused_note

#: the emitters of the registry entries (``ControllerInfo.c_emitter``: ``emitter(law,
#: precision, meta) -> CModule``); adaptive_robust is in _law_arc
__all__ = ["LAW_INPUTS", "backstepping_module", "desired_compensation_module", "linear_module",
           "servo_module"]

_BS_HELPERS = r"""
/* eq. (15) with chamber 2's area A2 = area_ratio S, floored at V_D / 10 (hydraulics.py:
   chamber_volumes) */
static void chamber_volumes(const P *p, R y, R *v1, R *v2)
{
    const R S = p->S;
    const R a2 = S * p->area_ratio;
    const R v0 = p->V_D + RL(0.5) * S * p->l;
    const R v02 = p->V_D + RL(0.5) * a2 * p->l;
    const R vmin = RL(0.1) * p->V_D;
    *v1 = py_max(v0 + S * y, vmin);
    *v2 = py_max(v02 - a2 * y, vmin);
}

/* dh/dv [N s/m] of the smoothed dry friction (hydraulics.py: friction_dry_slope) */
static R friction_dry_slope(const P *p, R v)
{
    const R fc = p->F_C;
    const R dfs = p->F_S - fc;
    const R vs = p->v_s;
    const R vt = p->v_tanh;
    const R e = EXP(-FABS(v) / vs);
    const R th = TANH(v / vt);
    const R sgn = v > RL(0.0) ? RL(1.0) : (v < RL(0.0) ? RL(-1.0) : RL(0.0));
    return -dfs * e * sgn / vs * th + (fc + dfs * e) * (RL(1.0) - th * th) / vt;
}

/* drift f3 [m/s^3] of eqs. (13)/(19) (design.py: f3_nb) */
static R f3(const P *p, R y, R v, R a, R p1, R p2)
{
    const R M = p->M;
    const R S = p->S;
    const R beta = p->beta;
    const R ar = p->area_ratio;
    R v1, v2, sig, sig1, hdot, f;
    chamber_volumes(p, y, &v1, &v2);
    sig = RL(1.0) / v1 + ar * ar / v2;
    sig1 = RL(1.0) / v1 + ar / v2;
    hdot = friction_dry_slope(p, v) * a;
    f = (-p->b * a - hdot - S * S * beta * sig * v
         - S * beta * p->C_leak * sig1 * (p1 - p2)) / M;
    if (p->K_c0 != RL(0.0)) { /* valve-centre leakage, with the model's pP, pT */
        const R k = p->n_valves * p->K_c0;
        const R sp = p->pP + p->pT;
        f += S * beta / M * k * ((sp - RL(2.0) * p1) / v1 - ar * (sp - RL(2.0) * p2) / v2);
    }
    return f;
}

/* signed root of eq. (10) (design.py: _sroot) */
static R sroot(R d)
{
    return COPYSIGN(SQRT(FABS(d)), d);
}

/* input gain g3 [m/s^3] of eqs. (14)/(20) on the branch of sign(u) (design.py: g3_nb) */
static R g3(const P *p, R y, R p1, R p2, R pP, R pT, R u)
{
    R v1, v2, c1, c2, rt;
    chamber_volumes(p, y, &v1, &v2);
    if (u >= RL(0.0)) {
        c1 = sroot(pP - p1);
        c2 = sroot(p2 - pT);
    } else {
        c1 = sroot(p1 - pT);
        c2 = sroot(pP - p2);
    }
    rt = p->n_valves * p->R;
    return p->S * p->beta / p->M * rt * (c1 / v1 + p->area_ratio * c2 / v2);
}
"""

_BS_BODY = r"""    const R c1 = p->c1;
    const R c2 = p->c2;
    const R c3 = p->c3;
    const R eps_g = p->eps_g;
    const R e1 = y - y_d;
    const R alpha_1 = v_d - c1 * e1;
    const R e2 = v_hat - alpha_1;
    const R alpha_2 = a_d + (c1 * c1 - RL(1.0)) * e1 - (c1 + c2) * e2;
    const R e3 = a_hat - alpha_2;
    /* eq. (17) corrected (backstepping_gains); c1^3 as the kernel computes it */
    const R k1 = c1 * c1 * c1 - RL(2.0) * c1 - c2;
    const R k2 = RL(2.0) - c1 * c1 - c1 * c2 - c2 * c2;
    const R k3 = c1 + c2 + c3;
    const R w = -f3(p, y, v_hat, a_hat, p1, p2) + j_d - k1 * e1 - k2 * e2 - k3 * e3;
    /* sign(u) = sign(w): g3 > 0 on each branch */
    const R branch = w >= RL(0.0) ? RL(1.0) : RL(-1.0);
    const R g3u = g3(p, y, p1, p2, pP, pT, branch);
    R v1, v2, g3_nom, g3_eff, u;
    chamber_volumes(p, y, &v1, &v2);
    g3_nom = (p->S * p->beta / p->M * p->n_valves * p->R
              * SQRT(py_max(RL(0.5) * (pP - pT), RL(0.0))) * (RL(1.0) / v1 + p->area_ratio / v2));
    g3_eff = py_max(g3u, eps_g * g3_nom);
    u = w / g3_eff;"""


def backstepping_module(law: Backstepping, precision, meta):
    params = [*(setting(law, n) for n in ("c1", "c2", "c3", "eps_g")),
              *_model_fields(law.model)]
    notes = _unused_note(law.model)
    checks = _model_checks(("c1", "c2", "c3", "eps_g"))
    st = "ehservo_backstepping"
    T = f"{st}_real"
    helpers = (f"\ntypedef {st}_params P;\ntypedef {T} R;\n" + _BS_HELPERS)
    body = _BS_BODY
    doc = ("Backstepping position controller of Sidhom, Smaoui and Brun, eqs. (16)-(21),\n"
           "with eq. (17) corrected, g3 floored at eps_g of its balanced-pressure value.\n"
           "Mirrors ehservo.control.backstepping_u operation by operation.")
    return _assemble("backstepping", doc, params, checks, helpers, body, precision, meta,
                     notes)


def linear_module(law: LinearStateFeedback, precision, meta):
    mode = {"paper": 0, "tracking": 1}[law.mode]
    params = [*(setting(law, n) for n in ("u_e", "K_y", "K_v", "K_a")),
              CField("mode", mode, "0: eq. (22) (sign fixed), 1: error feedback + feedforward",
                     "int"),
              *(setting(law, n) for n in ("a1", "a2", "b0"))]
    checks = """#define EHS_FINITE(f) \\
    if (!isfinite(p->f)) { \\
        return #f " must be finite"; \\
    }
    EHS_FINITE(u_e) EHS_FINITE(K_y) EHS_FINITE(K_v) EHS_FINITE(K_a) EHS_FINITE(a1)
    EHS_FINITE(a2) EHS_FINITE(b0)
#undef EHS_FINITE
    if (!(p->K_y > RL(0.0))) {
        return "K_y must be > 0";
    }
    if (!(p->b0 > RL(0.0))) {
        return "b0 must be > 0";
    }
    if (!(FABS(p->u_e) <= RL(1.0))) {
        return "u_e must be in [-1, 1]";
    }
    if (p->mode != 0 && p->mode != 1) {
        return "mode must be 0 (paper) or 1 (tracking)";
    }"""
    T = "ehservo_linear_real"
    body = f"""    {T} u;
    (void)p1;
    (void)p2;
    (void)pP;
    (void)pT;
    if (p->mode == 0) {{
        u = p->u_e - p->K_y * (y - y_d) - p->K_v * v_hat - p->K_a * a_hat;
    }} else {{
        u = (p->u_e - p->K_y * (y - y_d) - p->K_v * (v_hat - v_d) - p->K_a * (a_hat - a_d)
             + (j_d + p->a1 * a_d + p->a2 * v_d) / p->b0);
    }}"""
    doc = ("Linear state-feedback position controller, eq. (22) with the sign fixed (mode 0),\n"
           "or full error feedback plus model feedforward (mode 1).\n"
           "Mirrors ehservo.control.linear_u operation by operation; the pressures are\n"
           "accepted for a common signature and not used.")
    return _assemble("linear", doc, params, checks, "", body, precision, meta)


#: the errors e1..e3 and gains k1..k3 of desired compensation, the start of its body and of
#: adaptive_robust's (which builds on it)
DC_ERRORS = r"""    const R c1 = p->c1;
    const R c2 = p->c2;
    const R c3 = p->c3;
    const R gamma1 = p->gamma1;
    const R eps_g = p->eps_g;
    const R e1 = y - y_d;
    const R alpha_1 = v_d - c1 * e1;
    const R e2 = v_hat - alpha_1;
    const R alpha_2 = a_d + (c1 * c1 - gamma1) * e1 - (c1 + c2) * e2;
    const R e3 = a_hat - alpha_2;
    /* desired_compensation_gains; c1^3 as the kernel computes it */
    const R k1 = c1 * c1 * c1 - RL(2.0) * c1 * gamma1 - c2 * gamma1;
    const R k2 = gamma1 - c1 * c1 - c1 * c2 - c2 * c2;
    const R k3 = c1 + c2 + c3;
"""
_DC_BODY = DC_ERRORS + r"""    /* -f3 with the stiffness at alpha_1 = v_d - c1 e1 and the damping
       and friction at (v_d, a_d): no v_hat, no a_hat */
    const R comp = -f3(p, y, v_d, a_d, p1, p2) - hydraulic_stiffness(p, y) * c1 * e1;
    const R w = comp + j_d - k1 * e1 - k2 * e2 - k3 * e3;
    const R branch = w >= RL(0.0) ? RL(1.0) : RL(-1.0);
    const R g3u = g3(p, y, p1, p2, pP, pT, branch);
    R v1, v2, g3_nom, u;
    chamber_volumes(p, y, &v1, &v2);
    g3_nom = (p->S * p->beta / p->M * p->n_valves * p->R
              * SQRT(py_max(RL(0.5) * (pP - pT), RL(0.0))) * (RL(1.0) / v1 + p->area_ratio / v2));
    u = w / py_max(g3u, eps_g * g3_nom);"""

_DC_HELPER = r"""
/* a2(y) = S^2 beta / M (1/V1 + area_ratio^2/V2) [1/s^2] (desired_compensation.py:
   hydraulic_stiffness_nb) */
static R hydraulic_stiffness(const P *p, R y)
{
    R v1, v2;
    chamber_volumes(p, y, &v1, &v2);
    return p->S * p->S * p->beta / p->M * (RL(1.0) / v1 + p->area_ratio * p->area_ratio / v2);
}
"""


def desired_compensation_module(law: DesiredCompensation, precision, meta):
    params = [*(setting(law, n) for n in ("c1", "c2", "c3", "gamma1", "eps_g")),
              *_model_fields(law.model)]
    st = "ehservo_desired_compensation"
    helpers = (f"\ntypedef {st}_params P;\ntypedef {st}_real R;\n" + _BS_HELPERS + _DC_HELPER)
    doc = ("Desired-compensation backstepping position controller (Yao et al. 2000): eq. (16)'s\n"
           "structure with the model's stiffness compensated at alpha_1 = v_d - c1 e1 and the\n"
           "damping along the reference, so no positive feedback of the velocity estimate.\n"
           "Mirrors ehservo.control.desired_compensation_u operation by operation.")
    return _assemble("desired_compensation", doc, params,
                     _model_checks(("c1", "c2", "c3", "gamma1", "eps_g")), helpers, _DC_BODY,
                     precision, meta, _unused_note(law.model))


def servo_module(law: Servo, precision, meta):
    params = [setting(law, n) for n in ("K", "K_vu", "T_ff", "u_e", "K_vu_ret")]
    checks = """    if (!(isfinite(p->K) && p->K > RL(0.0))) {
        return "K must be finite and > 0";
    }
    if (!(isfinite(p->K_vu) && p->K_vu > RL(0.0))) {
        return "K_vu must be finite and > 0";
    }
    if (!(isfinite(p->K_vu_ret) && p->K_vu_ret > RL(0.0))) {
        return "K_vu_ret must be finite and > 0";
    }
    if (!(isfinite(p->T_ff) && p->T_ff >= RL(0.0))) {
        return "T_ff must be finite and >= 0";
    }
    if (!(FABS(p->u_e) <= RL(1.0))) {
        return "u_e must be in [-1, 1]";
    }"""
    T = "ehservo_servo_real"
    body = f"""    {T} u, n;
    (void)j_d;
    (void)v_hat;
    (void)a_hat;
    (void)p1;
    (void)p2;
    (void)pP;
    (void)pT;
    n = p->K * (y_d - y) + v_d + p->T_ff * a_d;
    u = p->u_e + n / (n >= RL(0.0) ? p->K_vu : p->K_vu_ret);"""
    doc = ("Servo position controller: proportional position loop plus velocity and\n"
           "acceleration feedforward from the reference, position sensor only.\n"
           "Mirrors ehservo.control.servo.servo_u operation by operation; the estimates and\n"
           "pressures are accepted for a common signature and not used.")
    return _assemble("servo", doc, params, checks, "", body, precision, meta)

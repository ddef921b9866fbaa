"""C99 template of the adaptive robust law (:mod:`ehservo.control.adaptive_robust`).

Unlike the other laws it has a state (the estimates and the smoothed tuning error):
``ehservo_adaptive_robust_init(&s, &p)`` once, then every period
``u = ehservo_adaptive_robust_u(&p, &s, y_d, v_d, a_d, j_d, y, v_hat, a_hat, p1, p2, pP, pT)``,
which returns u and advances ``s``. The arithmetic mirrors the numba kernel
:func:`ehservo.control.adaptive_robust.adaptive_robust_u` operation by operation (the model
helpers are the desired-compensation template's).
"""

from __future__ import annotations

from ..control import AdaptiveRobust
from ._common import (
    CField,
    CModule,
    banner,
    field_comment,
    initialiser,
    precision_prelude,
    setting,
    struct_fields,
)
from ._law import _BS_HELPERS, _DC_HELPER, DC_ERRORS
from ._law_common import (
    _INPUT_DOC,
    LAW_INPUTS,
    _model_checks,
    _model_fields,
    _unused_note,
)
from ._main_c import main_source

__all__ = ["adaptive_robust_module"]

_NAME = "adaptive_robust"
_ST = f"ehservo_{_NAME}"

_BODY = DC_ERRORS + r"""    const R th1 = s->theta_1;
    const R th2 = s->theta_2;
    const R gamma2 = hydraulic_stiffness(p, y);
    const R ff = -f3(p, y, v_d, a_d, p1, p2) + j_d;
    const R w = ff - gamma2 * c1 * e1 - k1 * e1 - k2 * e2 - k3 * e3;
    const R us = -p->k_r * e3;
    R v1, v2, g_nom, floor_g, g_p, g, u, u_d, e_t, e3f, sc, n1, n2;
    chamber_volumes(p, y, &v1, &v2);
    g_nom = (p->S * p->beta / p->M * p->n_valves * p->R
             * SQRT(py_max(RL(0.5) * (pP - pT), RL(0.0))) * (RL(1.0) / v1 + p->area_ratio / v2));
    floor_g = eps_g * g_nom;
    /* branch of eq. (10): the candidate whose sign agrees with its branch */
    g_p = py_max(g3(p, y, p1, p2, pP, pT, RL(1.0)), floor_g);
    u = (w / g_p - th2 + us) / th1;
    g = g_p;
    if (!(u >= RL(0.0))) {
        const R g_m = py_max(g3(p, y, p1, p2, pP, pT, RL(-1.0)), floor_g);
        u = (w / g_m - th2 + us) / th1;
        g = g_m;
        if (!(u < RL(0.0))) {
            u = RL(0.0);
        }
    }
    if (!isfinite(u)) {
        return RL(0.0);
    }
    u = py_min(py_max(u, RL(-1.0)), RL(1.0));
    /* adaptation: regressor at the desired trajectory, smoothed tuning error, projection */
    u_d = (ff / g - th2) / th1;
    e_t = p->tune != 0 ? e3 : c1 * (c1 + c2) * e1;
    e3f = s->e_f + p->lp * (e_t - s->e_f);
    if (isfinite(e3f)) {
        s->e_f = e3f;
    }
    sc = g * s->e_f / (gamma1 * gamma2) * p->dt;
    n1 = th1 + p->gamma_R * u_d * sc;
    n2 = th2 + p->gamma_d * sc;
    if (isfinite(n1) && isfinite(n2)) {
        s->theta_1 = py_min(py_max(n1, p->R_min), p->R_max);
        s->theta_2 = py_min(py_max(n2, p->d_min), p->d_max);
    }
    return u;"""

_EXTRA_CHECKS = r"""
    if (!(isfinite(p->gamma_R) && p->gamma_R >= RL(0.0))) {
        return "gamma_R must be finite and >= 0";
    }
    if (!(isfinite(p->gamma_d) && p->gamma_d >= RL(0.0))) {
        return "gamma_d must be finite and >= 0";
    }
    if (!(isfinite(p->k_r) && p->k_r >= RL(0.0))) {
        return "k_r must be finite and >= 0";
    }
    if (!(p->lp > RL(0.0) && p->lp <= RL(1.0))) {
        return "lp must be in (0, 1]";
    }
    if (p->tune != 0 && p->tune != 1) {
        return "tune must be 0 (position part of e3) or 1 (e3)";
    }
    if (!(isfinite(p->R_min) && isfinite(p->R_max) && p->R_min > RL(0.0)
          && p->R_min <= p->R_max)) {
        return "R_min, R_max must be finite with 0 < R_min <= R_max";
    }
    if (!(isfinite(p->d_min) && isfinite(p->d_max) && p->d_min <= p->d_max)) {
        return "d_min, d_max must be finite with d_min <= d_max";
    }
    if (!(p->theta_1_0 >= p->R_min && p->theta_1_0 <= p->R_max)) {
        return "theta_1_0 must be in [R_min, R_max]";
    }
    if (!(p->theta_2_0 >= p->d_min && p->theta_2_0 <= p->d_max)) {
        return "theta_2_0 must be in [d_min, d_max]";
    }"""


def adaptive_robust_module(law: AdaptiveRobust, precision: str, meta: dict) -> CModule:
    """The C module of an :class:`~ehservo.control.AdaptiveRobust` law."""
    from ..control import ARC_GAINS_LAYOUT

    g = dict(zip(ARC_GAINS_LAYOUT, law.gains_array().tolist(), strict=True))
    th0 = law.initial_state()
    params = [*(CField(n, g[n], field_comment(AdaptiveRobust, n))
                for n in ("c1", "c2", "c3", "gamma1", "eps_g")),
              setting(law, "dt"),
              *(CField(n, g[n], field_comment(AdaptiveRobust, n)) for n in ("gamma_R", "gamma_d")),
              CField("R_min", g["R_min"], "lower bound of theta_1 = R_scale [-]"),
              CField("R_max", g["R_max"], "upper bound of theta_1 [-]"),
              CField("d_min", g["d_min"], "lower bound of theta_2 [fraction of rated input]"),
              CField("d_max", g["d_max"], "upper bound of theta_2 [-]"),
              CField("k_r", g["k_r"], "robust gain g_nom h^2 / (4 eps_r) [s^2/m], >= 0"),
              CField("lp", g["lp"], "smoothing factor of the tuning error, (0, 1]"),
              CField("tune", int(g["tune"]), "tuning error: 0 position part of e3, 1 e3", "int"),
              CField("theta_1_0", float(th0[0]), "initial theta_1 [-]"),
              CField("theta_2_0", float(th0[1]), "initial theta_2 [-]"),
              *_model_fields(law.model)]
    real = "float" if precision == "float" else "double"
    unused = _unused_note(law.model)
    T = f"{_ST}_real"
    N = _NAME.upper()
    pad = " " * len(f"{T} {_ST}_u(")
    args = f",\n{pad}".join(f"{T} {n}" for n in LAW_INPUTS)
    sig = f"{T} {_ST}_u(const {_ST}_params *p, {_ST}_state *s,\n{pad}{args})"
    doc = ("Adaptive robust position controller on desired compensation (Yao, Bu, Reedy and\n"
           "Chiu 2000): on-line valve-gain scale theta_1 = R_scale and valve-input offset\n"
           "theta_2 with projection into [R_min, R_max] x [d_min, d_max], robust term -k_r e3.\n"
           "Mirrors ehservo.control.adaptive_robust.adaptive_robust_u operation by operation.")
    title = doc.splitlines()[0]
    hdr = f"""{banner(_ST + '.h', title + ' (C99 interface)', meta)}
#ifndef EHSERVO_{N}_H
#define EHSERVO_{N}_H

#include <stddef.h>

/*
{doc}

Use (no dynamic memory, no globals; the law's state is the caller's struct):

    {_ST}_params p = EHSERVO_{N}_PARAMS_DEFAULT;   (or fill p at run time)
    {_ST}_state s;
    if ({_ST}_check(&p) != NULL) {{ ... the message names the bad field ... }}
    {_ST}_init(&s, &p);
    every control period:  u = {_ST}_u(&p, &s, y_d, v_d, a_d, j_d, y, v_hat, a_hat,
                                       p1, p2, pP, pT);

Inputs: {_INPUT_DOC}.
Output: the valve input u, normalised, saturated to [-1, 1]; 0 (valve closed, state kept)
if the computation gave no finite number. s then holds the estimates for the next period:
R_scale = s.theta_1, u_offset = s.theta_2 / s.theta_1 (fraction of rated input).{unused}
 */

typedef {real} {T};

/* gains, bounds, initial estimates and design-model parameters (SI units) */
typedef struct {{
{struct_fields(params, T)}
}} {_ST}_params;

/* the law's state */
typedef struct {{
    {T} theta_1;                 /* valve-gain scale estimate R_scale [-] */
    {T} theta_2;                 /* offset estimate theta_2 [fraction of rated input] */
    {T} e_f;                     /* smoothed tuning error [m/s^2] */
}} {_ST}_state;

/* the parameters this file was generated with */
#define EHSERVO_{N}_PARAMS_DEFAULT {initialiser(params, precision)}

/* fills p with EHSERVO_{N}_PARAMS_DEFAULT */
void {_ST}_default_params({_ST}_params *p);
/* NULL if p is usable, else a message naming the bad field */
const char *{_ST}_check(const {_ST}_params *p);
/* s at the initial estimates (theta_1_0, theta_2_0) */
void {_ST}_init({_ST}_state *s, const {_ST}_params *p);
/* the control law: u in [-1, 1]; advances s */
{sig};
/* sizeof({_ST}_params), sizeof({_ST}_state) in bytes */
size_t {_ST}_sizeof_params(void);
size_t {_ST}_sizeof_state(void);

#endif /* EHSERVO_{N}_H */
"""
    checks = _model_checks(("c1", "c2", "c3", "gamma1", "eps_g", "dt")) + _EXTRA_CHECKS
    src = f"""{banner(_ST + '.c', title + ' (C99 implementation)', meta)}
/* Compile without floating-point contraction (-ffp-contract=off, see the Makefile): the
   operations below follow the Python kernel's order one by one. */
#include "{_ST}.h"

#include <math.h>
#include <stddef.h>

{precision_prelude(precision)}
/* Python's max(a, b) and min(a, b) */
static {T} py_max({T} a, {T} b)
{{
    return b > a ? b : a;
}}

static {T} py_min({T} a, {T} b)
{{
    return b < a ? b : a;
}}

typedef {_ST}_params P;
typedef {T} R;
{_BS_HELPERS}{_DC_HELPER}
void {_ST}_default_params({_ST}_params *p)
{{
    const {_ST}_params d = EHSERVO_{N}_PARAMS_DEFAULT;
    *p = d;
}}

const char *{_ST}_check(const {_ST}_params *p)
{{
{checks}
    return NULL;
}}

void {_ST}_init({_ST}_state *s, const {_ST}_params *p)
{{
    s->theta_1 = p->theta_1_0;
    s->theta_2 = p->theta_2_0;
    s->e_f = RL(0.0);
}}

{sig}
{{
{_BODY}
}}

size_t {_ST}_sizeof_params(void)
{{
    return sizeof({_ST}_params);
}}

size_t {_ST}_sizeof_state(void)
{{
    return sizeof({_ST}_state);
}}
"""
    setup = f"""    {_ST}_params p;
    {_ST}_state s;
    {T} u;
    const char *msg;
    {_ST}_default_params(&p);
    msg = {_ST}_check(&p);
    if (msg != NULL) {{
        fprintf(stderr, "{_ST}: bad parameter: %s\\n", msg);
        return 2;
    }}
    {_ST}_init(&s, &p);"""
    cargs = ", ".join(f"({T})in[{i}]" for i in range(len(LAW_INPUTS)))
    compute = f"        u = {_ST}_u(&p, &s, {cargs});"
    mdoc = (" * Filter: one line of inputs per control period on stdin,\n *   "
            + " ".join(LAW_INPUTS)
            + "\n * (SI: m, m/s, m/s^2, m/s^3, m, m/s, m/s^2, Pa x 4); per line on stdout "
            "(%.17g):\n * u, then the state after the period: theta_1 (R_scale) and theta_2. "
            "The\n * state carries over from line to line. Blank lines and '#' lines are "
            "skipped; a\n * line without exactly these 11 finite numbers stops the filter with "
            "a message\n * naming the line and exit status 2.")
    outs = ("u", "s.theta_1", "s.theta_2")
    main = main_source(_ST, banner("main.c", f"stdin -> stdout filter of {_ST}", meta), mdoc,
                       len(LAW_INPUTS), setup, compute, 3, lambda i: outs[i])
    return CModule(_NAME, "controller", hdr, src, main, meta, n_in=len(LAW_INPUTS), n_out=3,
                   layout={"params": [(f.name, f.kind) for f in params],
                           "state": [("theta_1", "real"), ("theta_2", "real"),
                                     ("e_f", "real")]})

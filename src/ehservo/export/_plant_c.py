"""C99 template of the bench plant (double precision), mirroring :mod:`ehservo.plant`
(``model.rhs_scalar``, ``hydraulics``, ``integrate.advance``, ``stable_substeps`` and
``tick_substeps``, ``hydraulics.spool_play``) operation by operation: compiled with
``-ffp-contract=off`` it gives the numba kernels' numbers to within libm rounding (the same
exp / sqrt / ceil).

Used by the plant FMU (:func:`ehservo.export.export_fmu` with ``plant=``); the generated
``ehservo_plant.h`` / ``.c`` have the exporter's shape: a params struct with the
:class:`~ehservo.plant.BenchParams` fields by name, a state struct (the six plant states
and the play's output), ``check`` / ``init`` / ``advance`` / ``rhs``.
"""

from __future__ import annotations

from dataclasses import fields

from ..checks import MAX_SUBSTEPS
from ..fields import settings_fields
from ..plant import BenchParams
from ._common import CModule, banner, initialiser, setting, struct_fields

__all__ = ["PLANT_UNITS", "plant_module"]

#: the BenchParams fields the C template below implements (a new field needs the template
#: updated first)
_TEMPLATE_FIELDS = (
    "M", "S", "l", "beta", "V_D", "R", "n_valves", "pP", "pT", "p_min", "p_reg", "C_leak",
    "F_C", "F_S", "v_s", "v_tanh", "b", "g_y", "omega_v", "zeta_v", "rate_v", "k_stop",
    "c_stop", "null_bias", "hysteresis", "K_c0", "area_ratio",
)
#: field -> (unit, description) for the FMU's variables, from the fields' declarations
#: (:func:`ehservo.fields.quantity`; a dimensionless unit is ``""`` there)
PLANT_UNITS = {i.name: ("" if i.unit == "-" else i.unit, i.doc.partition("; ")[0])
               for i in settings_fields(BenchParams)}

_CODE = r"""
#define I_MAX_SUB 200
#define FLUSH_BELOW 1e-150

static double py_max(double a, double b)
{
    return b > a ? b : a;
}

static double py_min(double a, double b)
{
    return b < a ? b : a;
}

static double sqrt_reg(double dp, double p_reg)
{
    if (p_reg == 0.0) {
        return copysign(sqrt(fabs(dp)), dp);
    }
    return dp / sqrt(sqrt(dp * dp + p_reg * p_reg));
}

static double tanh_exp(double x)
{
    const double t = exp(-2.0 * fabs(x));
    return copysign((1.0 - t) / (1.0 + t), x);
}

static double spool_accel(double xs, double vs, double u, const ehservo_plant_params *p)
{
    const double us = py_min(py_max(u, -1.0), 1.0) - p->null_bias;
    const double w = p->omega_v;
    const double z = p->zeta_v;
    const double q = (us - xs) * (w / (2.0 * z));
    const double qr = q * (1.0 / p->rate_v);
    const double vd = q / sqrt(1.0 + qr * qr);
    return 2.0 * z * w * (vd - vs);
}

static double stop_force(double y, double v, const ehservo_plant_params *p)
{
    const double half = 0.5 * p->l;
    if (y > half) {
        const double d = y - half;
        return -p->k_stop * d - p->c_stop * v * py_min(d * 1e4, 1.0);
    }
    if (y < -half) {
        const double d = -half - y;
        return p->k_stop * d - p->c_stop * v * py_min(d * 1e4, 1.0);
    }
    return 0.0;
}

void ehservo_plant_rhs(const ehservo_plant_params *p, const double x[6], double u,
                       double dx[6])
{
    const double y = x[0], v = x[1], p1 = x[2], p2 = x[3], xs = x[4], vs = x[5];
    const double M = p->M;
    const double S = p->S;
    const double beta = p->beta;
    const double ar = p->area_ratio;   /* single rod: A2 = ar S (docs/single-rod.md) */
    const double a2 = S * ar;
    double q1, q2, ql, v0, v02, vmin, v1, v2, bv, dp1, dp2, force, fc, stribeck, fric;
    {   /* valve_flows */
        const double xx = py_min(py_max(xs, -1.0), 1.0);
        const double rt = (double)p->n_valves * p->R;
        if (xx >= 0.0) {
            q1 = rt * xx * sqrt_reg(p->pP - p1, p->p_reg);
            q2 = rt * xx * sqrt_reg(p2 - p->pT, p->p_reg);
        } else {
            q1 = rt * xx * sqrt_reg(p1 - p->pT, p->p_reg);
            q2 = rt * xx * sqrt_reg(p->pP - p2, p->p_reg);
        }
    }
    if (p->K_c0 != 0.0) {   /* valve_centre_leakage */
        const double k = (double)p->n_valves * p->K_c0;
        const double s = p->pP + p->pT;
        q1 += k * (s - 2.0 * p1);
        q2 += k * (2.0 * p2 - s);
    }
    ql = p->C_leak * (p1 - p2);
    v0 = p->V_D + 0.5 * S * p->l;   /* chamber_volumes, eq. (15), floored at V_D / 10 */
    v02 = p->V_D + 0.5 * a2 * p->l;
    vmin = 0.1 * p->V_D;
    v1 = py_max(v0 + S * y, vmin);
    v2 = py_max(v02 - a2 * y, vmin);
    bv = beta / (v1 * v2);   /* one division: beta / V1 = bv V2, beta / V2 = bv V1 */
    dp1 = bv * v2 * (q1 - S * v - ql);
    dp2 = bv * v1 * (-q2 + S * ar * v + ql);
    if ((p1 <= p->p_min && dp1 < 0.0) || (p1 >= p->pP && dp1 > 0.0)) {
        dp1 = 0.0;
    }
    if ((p2 <= p->p_min && dp2 < 0.0) || (p2 >= p->pP && dp2 > 0.0)) {
        dp2 = 0.0;
    }
    fc = p->F_C;   /* friction_total */
    stribeck = exp(-fabs(v) * (1.0 / p->v_s));
    fric = (fc + (p->F_S - fc) * stribeck) * tanh_exp(v * (1.0 / p->v_tanh)) + p->b * v;
    force = S * (p1 - ar * p2) - fric + M * p->g_y + stop_force(y, v, p);
    dx[0] = v;
    dx[1] = force * (1.0 / M);
    dx[2] = dp1;
    dx[3] = dp2;
    dx[4] = vs;
    dx[5] = spool_accel(xs, vs, u, p);
}

int ehservo_plant_stable_substeps(const ehservo_plant_params *p, double y, double v, double dt)
{
    const double S = p->S;
    const double M = p->M;
    const double beta = p->beta;
    const double half = 0.5 * p->l;
    const double yb = fabs(y) + fabs(v) * dt;
    const double v0 = p->V_D + S * half;
    const double vmin_floor = 0.1 * p->V_D;
    const double a2 = S * p->area_ratio;   /* single rod: chamber 2's area */
    const double v_small = py_max(py_min(v0 - S * yb, p->V_D + a2 * half - a2 * yb),
                                  vmin_floor);
    const double v_big = v0 + S * yb;
    const double nv = (double)p->n_valves;
    const double lam_p = beta / v_small * (nv * p->R / sqrt(p->p_reg) + p->C_leak
                                           + 2.0 * nv * p->K_c0);
    const double fc = p->F_C;
    const double fs = p->F_S;
    const double lam_f = (py_max(fc, fs) / p->v_tanh + fabs(fs - fc) / p->v_s + p->b) / M;
    const double lam_h = sqrt(beta * S * S / M * (1.0 / v_small + 1.0 / v_big));
    double lam = py_max(lam_p, py_max(lam_h, p->omega_v));
    double n;
    if (yb > half - 1e-3) {
        lam = py_max(lam, p->c_stop / M + sqrt(p->k_stop / M));
    }
    /* RK4's real-axis limit is 2.785: margin 2.5, 2.7 for the friction's (larger) bound */
    n = py_max(lam * dt / 2.5, lam_f * dt / 2.7);
    if (!(n < (double)I_MAX_SUB)) {
        return I_MAX_SUB;
    }
    n = ceil(n);
    return n > 1.0 ? (int)n : 1;
}

int ehservo_plant_tick_substeps(const ehservo_plant_params *p, double y, double v, double a,
                                double dt, int n_min)
{
    /* the stability bound, doubled for a tick that crosses the friction's steep zone */
    const int n_st = ehservo_plant_stable_substeps(p, y, v, dt);
    const double vt = p->v_tanh;
    const double zone = p->v_s + 3.0 * vt;
    const double dv = a * dt;
    const double v1 = v + dv;
    int n = n_min > n_st ? n_min : n_st;
    if (py_min(v, v1) < zone && py_max(v, v1) > -zone && fabs(dv) > py_max(p->v_s, vt)) {
        const int cap = n > I_MAX_SUB ? n : I_MAX_SUB;
        n = 2 * n < cap ? 2 * n : cap;
    }
    return n;
}

void ehservo_plant_advance(ehservo_plant_state *s, double u_in, double dt)
{
    const ehservo_plant_params *p = &s->p;
    double *x = s->x;
    double a[6], b[6], c[6], d[6], t[6];
    double u, h, h2, h6;
    int i, j, n_sub;
    {   /* spool_play: the valve's input play, per held input */
        const double hh = 0.5 * p->hysteresis;
        if (hh <= 0.0) {
            u = u_in;
        } else {
            const double us = py_min(py_max(u_in, -1.0), 1.0);
            u = py_min(py_max(s->w, us - hh), us + hh);
        }
        s->w = u;
    }
    ehservo_plant_rhs(p, x, u, a);
    n_sub = ehservo_plant_tick_substeps(p, x[0], x[1], a[1], dt, s->n_sub);
    h = dt / (double)n_sub;
    h2 = 0.5 * h;
    h6 = h / 6.0;
    for (i = 0; i < n_sub; ++i) {
        if (i > 0) {
            ehservo_plant_rhs(p, x, u, a);
        }
        for (j = 0; j < 6; ++j) {
            t[j] = x[j] + h2 * a[j];
        }
        ehservo_plant_rhs(p, t, u, b);
        for (j = 0; j < 6; ++j) {
            t[j] = x[j] + h2 * b[j];
        }
        ehservo_plant_rhs(p, t, u, c);
        for (j = 0; j < 6; ++j) {
            t[j] = x[j] + h * c[j];
        }
        ehservo_plant_rhs(p, t, u, d);
        for (j = 0; j < 6; ++j) {
            x[j] += h6 * (a[j] + 2.0 * (b[j] + c[j]) + d[j]);
        }
        x[2] = py_min(py_max(x[2], p->p_min), p->pP);
        x[3] = py_min(py_max(x[3], p->p_min), p->pP);
    }
    for (i = 0; i < 6; ++i) {
        if (fabs(x[i]) < FLUSH_BELOW) {
            x[i] = 0.0;
        }
    }
}

const char *ehservo_plant_check(const ehservo_plant_params *p)
{
#define EHS_POS(f) \
    if (!(isfinite(p->f) && p->f > 0.0)) { \
        return #f " must be finite and > 0"; \
    }
#define EHS_FIN(f) \
    if (!isfinite(p->f)) { \
        return #f " must be finite"; \
    }
    EHS_POS(M) EHS_POS(S) EHS_POS(l) EHS_POS(beta) EHS_POS(V_D) EHS_POS(R) EHS_POS(pP)
    EHS_POS(pT) EHS_POS(p_min) EHS_POS(v_s) EHS_POS(v_tanh) EHS_POS(omega_v) EHS_POS(zeta_v)
    EHS_POS(rate_v) EHS_POS(area_ratio)
    EHS_FIN(p_reg) EHS_FIN(C_leak) EHS_FIN(F_C) EHS_FIN(F_S) EHS_FIN(b) EHS_FIN(g_y)
    EHS_FIN(k_stop) EHS_FIN(c_stop) EHS_FIN(null_bias) EHS_FIN(hysteresis) EHS_FIN(K_c0)
#undef EHS_POS
#undef EHS_FIN
    if (p->n_valves < 1) {
        return "n_valves must be an integer >= 1";
    }
    if (!(p->pT < p->pP)) {
        return "pT must be below pP";
    }
    return NULL;
}

void ehservo_plant_default_params(ehservo_plant_params *p)
{
    static const ehservo_plant_params d = EHSERVO_PLANT_PARAMS_DEFAULT;
    *p = d;
}

void ehservo_plant_rest(const ehservo_plant_params *p, double y, double x[6])
{
    /* rest_state(): balanced pressures holding gravity, spool closed */
    x[0] = y;
    x[1] = 0.0;
    if (p->area_ratio != 1.0) {   /* single rod: S (p1 - ar p2) = -M g_y, p1 + p2 = pP + pT */
        const double ps = p->pP + p->pT;
        const double p1 = (-p->M * p->g_y / p->S + p->area_ratio * ps)
                          / (1.0 + p->area_ratio);
        x[2] = p1;
        x[3] = ps - p1;
    } else {
        const double dp = -p->M * p->g_y / p->S;
        const double pm = 0.5 * (p->pP + p->pT);
        x[2] = pm + 0.5 * dp;
        x[3] = pm - 0.5 * dp;
    }
    x[4] = 0.0;
    x[5] = 0.0;
}

int ehservo_plant_init(ehservo_plant_state *s, const ehservo_plant_params *p, double y0,
                       int n_sub)
{
    /* n_sub at most ehservo.checks.MAX_SUBSTEPS; y0 within the stroke, as simulate */
    if (ehservo_plant_check(p) != NULL || n_sub < 1 || n_sub > EHSERVO_PLANT_MAX_SUBSTEPS
            || !isfinite(y0) || fabs(y0) > 0.5 * p->l) {
        return -1;
    }
    s->p = *p;
    s->n_sub = n_sub;
    s->w = 0.0;
    ehservo_plant_rest(p, y0, s->x);
    return 0;
}
"""


def plant_module(plant: BenchParams, meta: dict) -> CModule:
    """The C module of the bench plant ``plant`` (double precision)."""
    names = [f.name for f in fields(BenchParams)]
    unknown = [n for n in names if n not in _TEMPLATE_FIELDS]
    if unknown:
        raise NotImplementedError(
            f"BenchParams field(s) {unknown} are unknown to the plant's C template: it must "
            "be updated before the plant can be exported")
    params = []
    for n in names:
        params.append(setting(plant, n, "int" if n == "n_valves" else "real"))
    st = "ehservo_plant"
    hdr = f"""{banner(st + '.h', 'the bench plant (C99 interface)', meta)}
#ifndef EHSERVO_PLANT_H
#define EHSERVO_PLANT_H

/* The bench plant of ehservo.plant: state x = [y (m), v (m/s), p1 (Pa), p2 (Pa), xs (-),
   vs (1/s)], input u (normalised valve input, held over each advance() interval), fixed-step
   RK4 with at least n_sub sub-steps (raised to the stability bound, doubled across the
   friction's steep zone: tick_substeps), pressures clamped to
   [p_min, pP]. Mirrors ehservo.plant.integrate.advance operation by operation. */

typedef double ehservo_plant_real;

typedef struct {{
{struct_fields(params, 'double')}
}} {st}_params;

#define EHSERVO_PLANT_PARAMS_DEFAULT {initialiser(params, 'double')}
/* most RK4 sub-steps per advance() accepted by init() (ehservo.checks.MAX_SUBSTEPS) */
#define EHSERVO_PLANT_MAX_SUBSTEPS {MAX_SUBSTEPS}

typedef struct {{
    {st}_params p;
    int n_sub;                    /* minimum RK4 sub-steps per advance() */
    double w;                     /* output of the valve's play [-] */
    double x[6];                  /* y, v, p1, p2, xs, vs (SI) */
}} {st}_state;

void {st}_default_params({st}_params *p);
const char *{st}_check(const {st}_params *p);
/* x at rest at y [m] with gravity held (ehservo.plant.rest_state) */
void {st}_rest(const {st}_params *p, double y, double x[6]);
int {st}_init({st}_state *s, const {st}_params *p, double y0, int n_sub);
void {st}_rhs(const {st}_params *p, const double x[6], double u, double dx[6]);
int {st}_stable_substeps(const {st}_params *p, double y, double v, double dt);
/* sub-steps of one tick from (y [m], v [m/s], a = dv/dt [m/s^2]), at least n_min */
int {st}_tick_substeps(const {st}_params *p, double y, double v, double a, double dt,
                       int n_min);
/* the state over dt [s] under the held input u [-] (through the play) */
void {st}_advance({st}_state *s, double u, double dt);

#endif /* EHSERVO_PLANT_H */
"""
    src = f"""{banner(st + '.c', 'the bench plant (C99 implementation)', meta)}
#include "{st}.h"

#include <math.h>
#include <stddef.h>
{_CODE}"""
    layout = {"params": [(f.name, f.kind) for f in params]}
    return CModule("plant", "plant", hdr, src, "", meta, n_in=1, n_out=5, layout=layout)

"""C99 template of the ARD (adaptive and paper laws), mirroring :mod:`ehservo.differentiators.ard`
operation by operation; the values come from the ``ARD.params`` fields by name."""

from __future__ import annotations

import math
from dataclasses import fields

from ..differentiators import ARD, ARDParams
from ._common import CField, field_comment
from ._diff_base import assemble

__all__ = ["ard_module"]

#: ARDParams field -> its C kind (the layout the template below reads); the comments come from
#: the fields' declarations (:func:`ehservo.fields.quantity`)
_ARD_FIELDS = {
    "adaptation": "int", "K0": "real", "K1": "real", "gamma": "real", "rho": "real",
    "tau_m": "real", "gamma_up": "real", "n_run": "real", "T_f": "real", "tau_sigma": "real",
    "warmup_factor": "real", "T_w": "real", "L_min": "real", "L_max": "real",
    "lambda0_init": "real", "lambda1_init": "real", "lambda2_init": "real",
    "rates": "real[3]", "reference_dt": "real", "jump_sigmas": "real",
}

_ARD_CHECKS = r"""    ehservo_ard_real k;
    int i;
    if (!(isfinite(p->dt) && p->dt > RL(0.0))) {
        return "dt must be a finite sampling period > 0 s";
    }
    if (p->adaptation != 0 && p->adaptation != 1) {
        return "adaptation must be 0 (adaptive) or 1 (paper)";
    }
#define EHS_NONNEG(f) \
    if (!(isfinite(p->f) && p->f >= RL(0.0))) { \
        return #f " must be finite and >= 0"; \
    }
#define EHS_POS(f) \
    if (!(isfinite(p->f) && p->f > RL(0.0))) { \
        return #f " must be finite and > 0"; \
    }
    EHS_NONNEG(K0) EHS_NONNEG(K1) EHS_NONNEG(L_min) EHS_NONNEG(L_max)
    EHS_NONNEG(lambda0_init) EHS_NONNEG(lambda1_init) EHS_NONNEG(lambda2_init)
    EHS_NONNEG(jump_sigmas)
    EHS_POS(gamma) EHS_POS(tau_m) EHS_POS(gamma_up) EHS_POS(T_f) EHS_POS(tau_sigma)
    EHS_POS(T_w) EHS_POS(reference_dt)
#undef EHS_NONNEG
#undef EHS_POS
    if (!(p->rho > RL(0.0) && p->rho < RL(1.0))) {
        return "rho must be in (0, 1)";
    }
    if (!(isfinite(p->warmup_factor) && p->warmup_factor >= RL(1.0))) {
        return "warmup_factor must be >= 1";
    }
    if (!(isfinite(p->n_run) && FLOOR(p->n_run) == p->n_run && p->n_run >= RL(2.0))) {
        return "n_run must be an integer >= 2";
    }
    if (p->L_max != RL(0.0) && p->L_min > p->L_max) {
        return "L_min exceeds L_max";
    }
    for (i = 0; i < 3; ++i) {
        if (!(isfinite(p->rates[i]) && p->rates[i] >= RL(0.0))) {
            return "rates[i] must be finite and >= 0";
        }
    }
    /* time constants stretched by dt / reference_dt (ARDParams.to_array) */
    k = py_max(RL(1.0), p->dt / p->reference_dt);
    if (p->dt >= k * p->tau_m) {
        return "tau_m (times max(1, dt / reference_dt)) must exceed dt";
    }
    if (p->dt >= k * p->tau_sigma) {
        return "tau_sigma (times max(1, dt / reference_dt)) must exceed dt";
    }
    if (p->dt >= k * p->T_w) {
        return "T_w (times max(1, dt / reference_dt)) must exceed dt";
    }
    if (p->gamma_up / k * p->dt >= RL(1.0) || p->gamma / k * p->warmup_factor * p->dt >= RL(1.0)) {
        return "adaptation rates too large for dt (gamma_up dt and gamma warmup_factor dt "
               "must be < 1)";
    }"""

_ARD_DERIVE = r"""    {
        const ehservo_ard_real dt = p->dt;
        const ehservo_ard_real k = py_max(RL(1.0), dt / p->reference_dt);
        const ehservo_ard_real tau_m = k * p->tau_m;
        const ehservo_ard_real tau_s = k * p->tau_sigma;
        const ehservo_ard_real T_w = k * p->T_w;
        const ehservo_ard_real T_f = k * p->T_f;
        s->c.gamma = p->gamma / k;
        s->c.gamma_up = p->gamma_up / k;
        s->c.a_m = dt / tau_m;
        s->c.a_s = dt / tau_s;
        s->c.w_decay = RL(1.0) - dt / T_w;
        s->c.Tf3 = POW(T_f, RL(3.0));
    }"""

_ARD_HELPERS = r"""/* Python's max(a, b): the first argument unless the second is larger */
static ehservo_ard_real py_max(ehservo_ard_real a, ehservo_ard_real b)
{
    return b > a ? b : a;
}

/* 1.5 sqrt(2): lambda_1 / lambda_0^(3/2) ratio of the fused corrections */
#define EHS_C1 RL(C1_LITERAL)

/* eqs. (2)-(5) as printed, explicit Euler (ard.py: _paper_run) */
static void paper_step(ehservo_ard_state *s, ehservo_ard_real xk, ehservo_ard_real out[3])
{
    ehservo_ard_vars *v = &s->v;
    const ehservo_ard_real dt = s->p.dt;
    const ehservo_ard_real K0 = s->p.K0;
    const ehservo_ard_real K1 = s->p.K1;
    ehservo_ard_real s0, sg0, v0, s1, sg1, v1;
    if (!v->flag) {
        ehservo_ard_reset(s);
        v->flag = 1;
        v->z0 = xk;
        v->lam0 = s->p.lambda0_init;
        v->lam1 = s->p.lambda1_init;
        v->lam2 = s->p.lambda2_init;
    }
    s0 = v->z0 - xk;
    sg0 = s0 >= RL(0.0) ? RL(1.0) : RL(-1.0);
    v0 = -v->lam0 * POW(FABS(s0), RL(2.0) / RL(3.0)) * sg0 + v->z1 - K0 * s0;
    s1 = v->z1 - v0;
    sg1 = s1 >= RL(0.0) ? RL(1.0) : RL(-1.0);
    v1 = -v->lam1 * SQRT(FABS(s1)) * sg1 - v->lam2 * v->Isg - K1 * s1;
    out[0] = v->z0;
    out[1] = v->z1;
    out[2] = v1;
    v->lam0 += dt * s->p.rates[0] * POW(FABS(s0), RL(5.0) / RL(3.0));
    v->lam1 += dt * s->p.rates[1] * POW(FABS(s1), RL(1.5));
    v->lam2 += dt * s->p.rates[2] * s1 * v->Isg;
    v->Isg += dt * sg1;
    v->z0 += dt * v0;
    v->z1 += dt * v1;
}

/* the adaptive law (ard.py: _adaptive_run / _adaptive_core) */
static void adaptive_step(ehservo_ard_state *s, ehservo_ard_real xk, ehservo_ard_real out[3])
{
    ehservo_ard_vars *v = &s->v;
    const ehservo_ard_params *p = &s->p;
    const ehservo_ard_consts *c = &s->c;
    const ehservo_ard_real dt = p->dt;
    const ehservo_ard_real K0 = p->K0;
    const ehservo_ard_real K1 = p->K1;
    const ehservo_ard_real Tf3 = c->Tf3;
    ehservo_ard_real z0, z1, z2, L, m, run, sprev, sig2, wf, e;
    int started;
    if (!v->flag) {
        ehservo_ard_reset(s);
        v->flag = 1;
        v->z0 = xk;
        v->xfirst = xk;
        v->wf = RL(1.0);
        out[0] = xk;
        out[1] = RL(0.0);
        out[2] = RL(0.0);
        return;
    }
    z0 = v->z0;
    z1 = v->z1;
    z2 = v->z2;
    L = v->L;
    m = v->m;
    run = v->run;
    sprev = v->sprev;
    sig2 = v->sig2;
    wf = v->wf;
    started = v->started;
    /* Taylor prediction to t_k, then innovation e = s0 (eq. (3)) */
    z0 = z0 + dt * z1 + RL(0.5) * dt * dt * z2;
    z1 = z1 + dt * z2;
    e = z0 - xk;
    if (!started && xk != v->xfirst) {
        const ehservo_ard_real dx = xk - v->xfirst;
        started = 1;
        sig2 = dx * dx;
        L = FABS(dx) / Tf3;
    }
    if (started) {
        const ehservo_ard_real sg = e >= RL(0.0) ? RL(1.0) : RL(-1.0);
        const ehservo_ard_real ae = FABS(e);
        ehservo_ard_real r;
        /* corrections of eq. (2): lambda_0 = 2 L^(1/3), lambda_1 = 1.5 L^(1/2),
           lambda_2 = 1.1 L */
        if (K0 == RL(0.0) && K1 == RL(0.0)) {
            const ehservo_ard_real ell = CBRT(L);
            const ehservo_ard_real q = CBRT(ae);
            z0 -= dt * (RL(2.0) * ell * q * q) * sg;
            z1 -= dt * (EHS_C1 * ell * ell * q) * sg;
        } else {
            const ehservo_ard_real phi0 = RL(2.0) * CBRT(L * ae * ae) * sg + K0 * e;
            z0 -= dt * phi0;
            z1 -= dt * (RL(1.5) * SQRT(L * FABS(phi0)) * sg + K1 * phi0);
        }
        z2 -= dt * RL(1.1) * L * sg;
        /* adaptation of ln L (rate r in 1/s) */
        m += c->a_m * (sg - m);
        if (sg == sprev) {
            run += RL(1.0);
        } else {
            run = RL(1.0);
            sprev = sg;
        }
        r = c->gamma * (RL(1.0) + (p->warmup_factor - RL(1.0)) * wf) * (FABS(m) - p->rho);
        if (run >= p->n_run) {
            r += c->gamma_up;
        }
        L *= RL(1.0) + dt * r;
        if (run >= p->n_run && p->jump_sigmas > RL(0.0)) {
            /* re-initialise from the data: the part of |e| above the noise grew over the
               run like L T^3 / 6 */
            const ehservo_ard_real ex = ae - p->jump_sigmas * SQRT(sig2);
            if (ex > RL(0.0)) {
                const ehservo_ard_real T = run * dt;
                const ehservo_ard_real Lj = RL(6.0) * ex / (T * T * T);
                if (Lj > L) {
                    L = Lj;
                }
            }
        }
        sig2 += c->a_s * (e * e - sig2);
        if ((L * Tf3) * (L * Tf3) < sig2) { /* floor L >= sigma / T_f^3 */
            L = SQRT(sig2) / Tf3;
        }
        if (L < p->L_min) {
            L = p->L_min;
        }
        if (p->L_max > RL(0.0) && L > p->L_max) {
            L = p->L_max;
        }
        /* warm-up factor decays to 0 (flushed below 1e-12: subnormals are slow) */
        wf *= c->w_decay;
        if (wf < RL(1e-12)) {
            wf = RL(0.0);
        }
    }
    v->z0 = z0;
    v->z1 = z1;
    v->z2 = z2;
    v->L = L;
    v->m = m;
    v->run = run;
    v->sprev = sprev;
    v->sig2 = sig2;
    v->wf = wf;
    v->started = started;
    out[0] = z0;
    out[1] = z1;
    out[2] = z2;
}
"""

_ARD_STEP = r"""void ehservo_ard_step(ehservo_ard_state *s, ehservo_ard_real x,
                      ehservo_ard_real out[3])
{
    if (s->p.adaptation == 1) {
        paper_step(s, x, out);
    } else {
        adaptive_step(s, x, out);
    }
}"""

_ARD_CONSTS = [
    ("gamma", "real", "gamma / max(1, dt / reference_dt) [1/s]"),
    ("gamma_up", "real", "gamma_up / max(1, dt / reference_dt) [1/s]"),
    ("a_m", "real", "dt / tau_m (stretched) [-]"),
    ("a_s", "real", "dt / tau_sigma (stretched) [-]"),
    ("w_decay", "real", "1 - dt / T_w (stretched) [-]"),
    ("Tf3", "real", "T_f^3 (stretched) [s^3]"),
]
_ARD_VARS = [
    ("flag", "int", "0 until the first sample"),
    ("z0", "real", "estimate of f [U]"),
    ("z1", "real", "estimate of f' [U/s]"),
    ("z2", "real", "estimate of f'' [U/s^2] (adaptive law)"),
    ("L", "real", "adapted Lipschitz estimate [U/s^3]"),
    ("m", "real", "running mean of sign(s0) [-]"),
    ("run", "real", "current run of equal signs [samples]"),
    ("sprev", "real", "previous sign(s0)"),
    ("sig2", "real", "running innovation power [U^2]"),
    ("wf", "real", "warm-up weight [-]"),
    ("started", "int", "1 once the signal first changed"),
    ("xfirst", "real", "first sample [U]"),
    ("Isg", "real", "paper law: integral of sign(s1) [s]"),
    ("lam0", "real", "paper law: lambda_0"),
    ("lam1", "real", "paper law: lambda_1"),
    ("lam2", "real", "paper law: lambda_2"),
]


def ard_module(d: ARD, precision, meta):
    known = set(_ARD_FIELDS)
    names = [f.name for f in fields(ARDParams)]
    unknown = [n for n in names if n not in known]
    if unknown:
        raise NotImplementedError(
            f"ARDParams field(s) {unknown} are unknown to the C exporter: its template must "
            "be updated before the ARD can be exported")
    pr = d.params
    params = [CField("dt", d.dt, "sampling period [s], > 0")]
    for n in names:
        kind, comment = _ARD_FIELDS[n], field_comment(ARDParams, n)
        val = getattr(pr, n)
        if n == "adaptation":
            val = {"adaptive": 0, "paper": 1}[val]
            comment = "adaptation law: 0 adaptive (default), 1 eqs. (2)-(5) as printed"
        elif kind.startswith("real["):
            val = tuple(float(x) for x in val)
        params.append(CField(n, val, comment, kind))
    doc = ("Adaptive robust differentiator (ARD) of Sidhom, Smaoui and Brun, eqs. (2)-(6):\n"
           "estimates of f, f', f'' from samples of f, without knowing L.\n"
           "Mirrors ehservo.differentiators.ARD (ard.py) operation by operation.")
    c1 = 1.5 * math.sqrt(2.0)  # ard._C1, as Python computes it
    helpers = _ARD_HELPERS.replace("C1_LITERAL", repr(c1))
    # floorf in float: no promotion to double (no double helpers on a single-precision FPU)
    helpers = f"#define FLOOR {'floorf' if precision == 'float' else 'floor'}\n" + helpers
    return assemble("ard", doc, 3, params, _ARD_CONSTS, _ARD_VARS, _ARD_CHECKS, _ARD_DERIVE,
                     helpers, _ARD_STEP, precision, meta)

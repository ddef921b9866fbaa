"""C99 templates of the differentiators (ARD, Levant, super-twisting, central difference).

Each template mirrors the arithmetic of its numba kernel operation by operation (same
operand order, same libm functions: ``cbrt``, ``sqrt``, ``pow``), so that compiled without
floating-point contraction (``-ffp-contract=off``) it gives the kernel's numbers. The
parameter values are read by name from the Python object (``ARD.params`` fields,
``Levant.L`` / ``gains``, ...), never from the kernels' parameter arrays; the derived
constants (the ARD's stretched time constants, Levant's effective gains) are recomputed by
the C ``init()`` exactly as the Python constructors compute them.
"""

from __future__ import annotations

from ..differentiators import CentralDifference, Levant, SuperTwisting
from ._common import CField
from ._diff_base import assemble

#: the emitters of the registry entries (``MethodInfo.c_emitter``: ``emitter(d, precision,
#: meta) -> CModule``); ard, kalman and auto are in _ard_c, _kalman_c and _auto_c
__all__ = ["central_module", "levant_module", "super_twisting_module"]


# ------------------------------------------------------------------ Levant / super-twisting
_FRAC_POW = r"""/* mag^((q-1)/q) for mag >= 0, with the exponents 1/2 and 2/3 by sqrt / cbrt
   (levant.py: _frac_pow) */
static NAME_real frac_pow(NAME_real mag, int q)
{
    if (q == 2) {
        return SQRT(mag);
    }
    if (q == 3) {
        return CBRT(mag * mag);
    }
    return POW(mag, ((NAME_real)q - RL(1.0)) / (NAME_real)q);
}
"""

_LEVANT_STEP = r"""void NAME_step(NAME_state *s, NAME_real x, NAME_real out[NOUT])
{
    NAME_real *z = s->v.z;
    int i, j;
    if (!s->v.flag) {
        s->v.flag = 1;
        z[0] = x;
        for (i = 1; i <= ORD; ++i) {
            z[i] = RL(0.0);
        }
    } else {
        const NAME_real dt = s->p.dt;
        NAME_real c[ORD + 1];
        NAME_real e, sg, mag;
        /* Taylor predictor, in increasing i so that z_j (j > i) are still the old values */
        for (i = 0; i <= ORD; ++i) {
            NAME_real acc = z[i];
            for (j = i + 1; j <= ORD; ++j) {
                acc += s->c.h[j - i] * z[j]; /* h_m = dt^m / m!, as the kernel builds it */
            }
            z[i] = acc;
        }
        /* corrections (levant_corrections): c_i with the sign of e = z_0 - x */
        e = z[0] - x;
        sg = e >= RL(0.0) ? RL(1.0) : RL(-1.0);
        mag = FABS(e);
        for (i = 0; i < ORD; ++i) {
            mag = s->c.k[i] * frac_pow(mag, ORD - i + 1);
            c[i] = sg * mag;
        }
        c[ORD] = sg * s->c.k[ORD];
        for (i = 0; i <= ORD; ++i) {
            z[i] -= dt * c[i];
        }
    }
    for (i = 0; i <= ORD; ++i) {
        out[i] = z[i];
    }
}"""


def _levant_like(name, n, params, derive, checks, doc, precision, meta):
    st = f"ehservo_{name}"
    helpers = _FRAC_POW.replace("NAME", st)
    step = (_LEVANT_STEP.replace("NOUT", f"EHSERVO_{name.upper()}_N_OUT")
            .replace("NAME", st).replace("ORD", str(n)))
    consts = [("k", f"real[{n + 1}]",
               "effective gains k_i = lambda_(n-i) L^(1/(n-i+1)) of equation i"),
              ("h", f"real[{n + 1}]", "Taylor coefficients h_m = h_(m-1) (dt / m), h_0 = 1")]
    derive = derive + f"""
    {{
        int m;
        s->c.h[0] = RL(1.0);
        for (m = 1; m <= {n}; ++m) {{
            s->c.h[m] = s->c.h[m - 1] * (p->dt / ({st}_real)m);
        }}
    }}"""
    vars_ = [("flag", "int", "0 until the first sample"),
             ("z", f"real[{n + 1}]", "estimates z_0..z_n of f..f^(n) [U/s^i]")]
    return assemble(name, doc, n + 1, params, consts, vars_, checks, derive, helpers, step,
                     precision, meta)


def levant_module(d: Levant, precision, meta):
    n = d.order
    params = [CField("dt", d.dt, "sampling period [s], > 0"),
              CField("L", d.L, f"Lipschitz constant of f^({n}): bound on |f^({n + 1})| "
                     f"[U/s^{n + 1}], > 0"),
              CField("lambda", tuple(float(g) for g in d.gains),
                     "Levant's gains lambda_0..lambda_n (lambda_0 in the last equation), > 0",
                     f"real[{n + 1}]")]
    checks = f"""    int i;
    if (!(isfinite(p->dt) && p->dt > RL(0.0))) {{
        return "dt must be a finite sampling period > 0 s";
    }}
    if (!(isfinite(p->L) && p->L > RL(0.0))) {{
        return "L must be finite and > 0";
    }}
    for (i = 0; i <= {n}; ++i) {{
        if (!(isfinite(p->lambda[i]) && p->lambda[i] > RL(0.0))) {{
            return "lambda[i] must be finite and > 0";
        }}
    }}"""
    # levant_effective_gains: gains[n - i] * L ** (1.0 / (n - i + 1))
    derive = f"""    {{
        int i;
        for (i = 0; i <= {n}; ++i) {{
            s->c.k[i] = p->lambda[{n} - i]
                        * POW(p->L, RL(1.0) / (ehservo_levant_real)({n} - i + 1));
        }}
    }}"""
    doc = (f"Levant's robust exact differentiator of order {n} with fixed gains (Levant 2003):\n"
           f"estimates of f..f^({n}) from samples of f, exact for |f^({n + 1})| <= L.\n"
           "Mirrors ehservo.differentiators.Levant (levant.py) operation by operation.")
    return _levant_like("levant", n, params, derive, checks, doc, precision, meta)


def super_twisting_module(d: SuperTwisting, precision, meta):
    params = [CField("dt", d.dt, "sampling period [s], > 0"),
              CField("L", d.L, "bound on |f''| [U/s^2], > 0"),
              CField("lambda_", d.lambda_, "gain of the root term (Levant: 1.5), > 0"),
              CField("alpha", d.alpha, "gain of the sign term (Levant: 1.1), > 0")]
    checks = """#define EHS_POS(f) \\
    if (!(isfinite(p->f) && p->f > RL(0.0))) { \\
        return #f " must be finite and > 0"; \\
    }
    EHS_POS(dt) EHS_POS(L) EHS_POS(lambda_) EHS_POS(alpha)
#undef EHS_POS"""
    # SuperTwisting.__init__: [lambda_ * L**0.5, alpha * L]
    derive = """    s->c.k[0] = p->lambda_ * POW(p->L, RL(0.5));
    s->c.k[1] = p->alpha * p->L;"""
    doc = ("Super-twisting first-order robust exact differentiator (Levant 1998): estimates\n"
           "of f and f' from samples of f, exact for |f''| <= L.\n"
           "Mirrors ehservo.differentiators.SuperTwisting (Levant's kernels, order 1).")
    return _levant_like("super_twisting", 1, params, derive, checks, doc, precision, meta)


# ------------------------------------------------------------------------------ central ----
def central_module(d: CentralDifference, precision, meta):
    params = [CField("dt", d.dt, "sampling period Te [s], > 0")]
    checks = """    if (!(isfinite(p->dt) && p->dt > RL(0.0))) {
        return "dt must be a finite sampling period > 0 s";
    }"""
    acc = ("\n    out[2] = (v - s->v.v2) / (RL(2.0) * te);" if d.order == 2 else "")
    step = f"""void ehservo_central_step(ehservo_central_state *s, ehservo_central_real x,
                          ehservo_central_real out[EHSERVO_CENTRAL_N_OUT])
{{
    const ehservo_central_real te = s->p.dt;
    ehservo_central_real v;
    if (!s->v.flag) {{
        s->v.flag = 1;
        s->v.x1 = x;
        s->v.x2 = x;
        s->v.v1 = RL(0.0);
        s->v.v2 = RL(0.0);
    }}
    v = (x - s->v.x2) / (RL(2.0) * te);
    out[0] = x;
    out[1] = v;{acc}
    s->v.x2 = s->v.x1;
    s->v.x1 = x;
    s->v.v2 = s->v.v1;
    s->v.v1 = v;
}}"""
    vars_ = [("flag", "int", "0 until the first sample"), ("x1", "real", "x[k-1] [U]"),
             ("x2", "real", "x[k-2] [U]"), ("v1", "real", "v[k-1] [U/s]"),
             ("v2", "real", "v[k-2] [U/s]")]
    consts = [("unused", "int", "no constants (C99 forbids an empty struct)")]
    doc = (f"Classic finite difference of eq. (23), order {d.order}: v[k] = (x[k] - x[k-2]) /\n"
           "(2 Te), a[k] = (v[k] - v[k-2]) / (2 Te) (cascaded).\n"
           "Mirrors ehservo.differentiators.CentralDifference (central.py).")
    return assemble("central", doc, d.order + 1, params, consts, vars_, checks, "", "", step,
                     precision, meta)

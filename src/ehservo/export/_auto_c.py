"""C99 template of the tuning-free Kalman bank (``method="auto"``), mirroring
:func:`ehservo.differentiators._kalman_kernels.auto_run` operation by operation.

The bank (steady gains and innovation ratios of every filter, the start-up least-squares
gain tables of orders 4 and 5 and the sample at which each filter leaves them) depends on
dt and the bank settings through the discrete Riccati equation: it is precomputed in Python
exactly as :class:`ehservo.differentiators.AutoKalman` computes it and baked into file-scope
``static const`` tables (checked bit for bit against the object's numbers) that the step
reads in place: on a microcontroller they stay in flash and the state (RAM) holds only the
filters' estimates and scores, about 1.3 KB in float for the default bank. The run-time
settings (``tau_ll``, ``tau_r``, ``guard_sigmas``, ``guard_run``, ``warmup``, ``reset_gap``,
``reset_to``, ``blend``) are params fields read by name from ``AutoKalman.params``; the C
``init()`` derives the forgetting factors from them as the constructor does.
"""

from __future__ import annotations

import numpy as np

from ..differentiators.auto import AutoKalman
from ..differentiators.kalman import diffuse_gains, steady_state
from ._common import CField, literal, setting
from ._const import const_array, table_layout
from ._diff_base import assemble

__all__ = ["auto_tables", "auto_module"]

#: longest start-up table [samples], as in ehservo.differentiators.auto (a difference would
#: change the tables and is caught by the bit-for-bit check of auto_tables)
_MAX_START = 20_000


def auto_tables(d: AutoKalman):
    """The precomputed bank of ``d`` as :class:`AutoKalman` builds it (from its public
    ``rhos``, ``dt`` and ``params`` with the public functions of
    :mod:`ehservo.differentiators.kalman`): dict of K4 (4, m4),
    K5 (5, m5), s_rel (m,), log_s (m,), sw (m,), T4 (nt, 4), T5 (nt, 5), all SI.

    Raises
    ------
    ValueError
        for a bank without both orders 4 and 5 (the C template has both).
    RuntimeError
        if the numbers differ from the object's kernel parameters.
    """
    p, dt = d.params, d.dt
    if tuple(p.orders) != (4, 5):
        raise ValueError(f"orders: the C template of 'auto' needs the bank of orders (4, 5), "
                         f"got {tuple(p.orders)!r}")
    if d.m4 == 0 or d.m5 == 0:
        full4 = len(AutoKalman(dt, p).rhos[4])
        raise ValueError(f"members={d.members!r} keeps only filters of order "
                         f"{4 if d.m5 == 0 else 5}: the C template of 'auto' needs at least "
                         f"one filter of each order (order 4: indices 0..{full4 - 1}, "
                         f"order 5: {full4}..); a bank restricted to one order is not "
                         "exported")
    bank = {}
    for n in (4, 5):  # the steady filters at the object's q / r levels (AutoKalman.rhos)
        to_si = dt ** -np.arange(n, dtype=float)
        K = np.empty((n, len(d.rhos[n])))
        s = np.empty(len(d.rhos[n]))
        for i, rho in enumerate(d.rhos[n]):
            k, s[i] = steady_state(n, rho)
            K[:, i] = k * to_si
        bank[n] = K, s
    (K4, s4), (K5, s5) = bank[4], bank[5]
    s_all = np.concatenate([s4, s5])
    ls = {n: diffuse_gains(n, 0.0, np.zeros(n), max_rows=_MAX_START)
          * dt ** -np.arange(n, dtype=float) for n in (4, 5)}
    sw = []
    for n, K in ((4, K4), (5, K5)):
        for i in range(K.shape[1]):
            below = np.nonzero(ls[n][:, 0] <= K[0, i])[0]
            sw.append(float(below[0]) if below.size else float(_MAX_START))
    sw = np.array(sw)
    nt = int(sw.max()) + 1
    t = dict(K4=K4, K5=K5, s_rel=s_all, log_s=np.log(s_all), sw=sw, T4=ls[4][:nt],
             T5=ls[5][:nt])
    tail = np.concatenate([t["K4"].ravel(), t["K5"].ravel(), t["s_rel"], t["log_s"], t["sw"],
                           t["T4"].ravel(), t["T5"].ravel()])
    head = d._params[:12]
    if not (np.array_equal(tail, d._params[12:]) and (K4.shape[1], K5.shape[1], nt) == (
            d.m4, d.m5, int(head[10]))):
        raise RuntimeError("the 'auto' bank recomputed for the C export differs from the "
                           "object's (ehservo.differentiators.auto changed?)")
    return t


_STEP = r"""/* index of the first largest score (_argmax) */
static int argmax(const NAME_real *v, int n)
{
    int i, b = 0;
    NAME_real bv = v[0];
    for (i = 1; i < n; ++i) {
        if (v[i] > bv) {
            bv = v[i];
            b = i;
        }
    }
    return b;
}

void NAME_step(NAME_state *s, NAME_real y, NAME_real out[NOUT])
{
    const NAME_params *p = &s->p;
    const NAME_consts *c = &s->c;
    NAME_vars *v = &s->v;
    NAME_real *X4 = v->X4;
    NAME_real *X5 = v->X5;
    NAME_real *LL = v->LL;
    NAME_real *RUN = v->RUN;
    NAME_real dd, r, wr, nseen;
    int i, j, b, guarding, kidx, tab, reject, jumped;
    if (!v->flag) {
        /* first sample: everything zeroed, the positions set to it */
        NAME_reset(s);
        v->flag = 1;
        v->x1 = y;
        v->x2 = y;
        v->x3 = y;
        for (i = 0; i < M4; ++i) {
            X4[i] = y;
        }
        for (i = 0; i < M5; ++i) {
            X5[i] = y;
        }
        out[0] = y;
        out[1] = RL(0.0);
        out[2] = RL(0.0);
        return;
    }
    /* measurement-noise variance from the 3rd difference (variance 20 r for white noise),
       each term clipped at guard2 times the current estimate */
    nseen = (NAME_real)v->n;
    dd = y - RL(3.0) * v->x1 + RL(3.0) * v->x2 - v->x3;
    v->x3 = v->x2;
    v->x2 = v->x1;
    v->x1 = y;
    r = v->r;
    if (nseen >= RL(3.0)) {
        NAME_real q = dd * dd / RL(20.0);
        if (nseen > RL(3.0) + c->warm) {
            if (q > c->guard2 * r) {
                q = c->guard2 * r;
            }
            r += c->lam_r * (q - r);
        } else {
            r += (q - r) / (nseen - RL(2.0));
        }
    }
    {
        const NAME_real ef = RL(1e-30) * y * y + R_FLOOR;
        if (r < ef) {
            r = ef;
        }
    }
    v->r = r;
    if (v->n < c->n_cap) {
        v->n += RL(1.0); /* the count only matters until the start-up and warm-up end */
    }
    wr = RL(1.0) / r;
    guarding = nseen > RL(3.0) + c->warm;
    kidx = (int)v->row + 1; /* start-up row of this sample (0 again after a jump) */
    if (kidx <= NT) {
        v->row = (NAME_real)kidx;
    }
    tab = kidx < NT;
    /* the outlier guard: off during the warm-up and the first start-up samples after a jump */
    reject = guarding && (NAME_real)kidx > c->warm;
    jumped = reject && p->guard_run > 0; /* every filter's guard run exhausted (below) */
    /* order-4 filters (gains: start-up table row kidx until sample sw[i], then steady) */
    for (i = 0; i < M4; ++i) {
        NAME_real g0, g1, g2, g3, a0, a1, a2, a3, p0, p1, p2, e, z;
        if (tab && (NAME_real)kidx < bank_sw[i]) {
            g0 = bank_T4[kidx * 4 + 0];
            g1 = bank_T4[kidx * 4 + 1];
            g2 = bank_T4[kidx * 4 + 2];
            g3 = bank_T4[kidx * 4 + 3];
        } else {
            g0 = bank_K4[0 * M4 + i];
            g1 = bank_K4[1 * M4 + i];
            g2 = bank_K4[2 * M4 + i];
            g3 = bank_K4[3 * M4 + i];
        }
        a0 = X4[0 * M4 + i];
        a1 = X4[1 * M4 + i];
        a2 = X4[2 * M4 + i];
        a3 = X4[3 * M4 + i];
        p0 = a0 + c->d1 * a1 + c->d2 * a2 + c->d3 * a3;
        p1 = a1 + c->d1 * a2 + c->d2 * a3;
        p2 = a2 + c->d1 * a3;
        e = y - p0;
        z = e * e * wr / bank_s_rel[i];
        if (z <= c->guard2) {
            RUN[i] = RL(0.0);
            jumped = 0;
        } else if (reject && RUN[i] < (NAME_real)p->guard_run) {
            jumped = 0;
            /* outlier: prediction only (the score still sees the innovation) */
            RUN[i] += RL(1.0);
            e = RL(0.0);
        } else if (z <= c->zmax) {
            jumped = 0;
        }
        X4[0 * M4 + i] = p0 + g0 * e;
        X4[1 * M4 + i] = p1 + g1 * e;
        X4[2 * M4 + i] = p2 + g2 * e;
        X4[3 * M4 + i] = a3 + g3 * e;
        if (guarding) {
            const NAME_real cc = (z < c->zmax ? z : c->zmax) + bank_log_s[i];
            LL[i] = c->lam_ll * LL[i] - (RL(1.0) - c->lam_ll) * cc;
        }
    }
    /* order-5 filters */
    for (i = 0; i < M5; ++i) {
        const int k = M4 + i;
        NAME_real g0, g1, g2, g3, g4, a0, a1, a2, a3, a4, p0, p1, p2, p3, e, z;
        if (tab && (NAME_real)kidx < bank_sw[k]) {
            g0 = bank_T5[kidx * 5 + 0];
            g1 = bank_T5[kidx * 5 + 1];
            g2 = bank_T5[kidx * 5 + 2];
            g3 = bank_T5[kidx * 5 + 3];
            g4 = bank_T5[kidx * 5 + 4];
        } else {
            g0 = bank_K5[0 * M5 + i];
            g1 = bank_K5[1 * M5 + i];
            g2 = bank_K5[2 * M5 + i];
            g3 = bank_K5[3 * M5 + i];
            g4 = bank_K5[4 * M5 + i];
        }
        a0 = X5[0 * M5 + i];
        a1 = X5[1 * M5 + i];
        a2 = X5[2 * M5 + i];
        a3 = X5[3 * M5 + i];
        a4 = X5[4 * M5 + i];
        p0 = a0 + c->d1 * a1 + c->d2 * a2 + c->d3 * a3 + c->d4 * a4;
        p1 = a1 + c->d1 * a2 + c->d2 * a3 + c->d3 * a4;
        p2 = a2 + c->d1 * a3 + c->d2 * a4;
        p3 = a3 + c->d1 * a4;
        e = y - p0;
        z = e * e * wr / bank_s_rel[k];
        if (z <= c->guard2) {
            RUN[k] = RL(0.0);
            jumped = 0;
        } else if (reject && RUN[k] < (NAME_real)p->guard_run) {
            jumped = 0;
            RUN[k] += RL(1.0);
            e = RL(0.0);
        } else if (z <= c->zmax) {
            jumped = 0;
        }
        X5[0 * M5 + i] = p0 + g0 * e;
        X5[1 * M5 + i] = p1 + g1 * e;
        X5[2 * M5 + i] = p2 + g2 * e;
        X5[3 * M5 + i] = p3 + g3 * e;
        X5[4 * M5 + i] = a4 + g4 * e;
        if (guarding) {
            const NAME_real cc = (z < c->zmax ? z : c->zmax) + bank_log_s[k];
            LL[k] = c->lam_ll * LL[k] - (RL(1.0) - c->lam_ll) * cc;
        }
    }
    if (jumped) {
        /* a jump (every filter beyond zmax right after guard_run rejections): every filter
           restarts from this sample as at the first one; scores and r kept */
        v->row = RL(0.0);
        for (i = 0; i < M4; ++i) {
            X4[i] = y;
            for (j = 1; j < 4; ++j) {
                X4[j * M4 + i] = RL(0.0);
            }
            RUN[i] = RL(0.0);
        }
        for (i = 0; i < M5; ++i) {
            X5[i] = y;
            for (j = 1; j < 5; ++j) {
                X5[j * M5 + i] = RL(0.0);
            }
            RUN[M4 + i] = RL(0.0);
        }
    }
    /* before the noise estimate is usable: no scores, the fastest order-4 filter */
    b = guarding ? argmax(LL, M) : M4 - 1;
    v->best = b;
    /* re-initialisation of the filters trailing the best by more than reset_gap */
    if (p->reset_gap > RL(0.0) && guarding && RUN[b] == RL(0.0)) {
        const NAME_real lim = LL[b] - p->reset_gap;
        for (i = 0; i < M; ++i) {
            if (LL[i] < lim) {
                LL[i] = LL[b] - p->reset_to;
                RUN[i] = RL(0.0);
                for (j = 0; j < 4; ++j) {
                    const NAME_real q = b < M4 ? X4[j * M4 + b] : X5[j * M5 + (b - M4)];
                    if (i < M4) {
                        X4[j * M4 + i] = q;
                    } else {
                        X5[j * M5 + (i - M4)] = q;
                    }
                }
                if (i >= M4) {
                    X5[4 * M5 + (i - M4)] = b >= M4 ? X5[4 * M5 + (b - M4)] : RL(0.0);
                }
            }
        }
    }
    if (c->beta > RL(0.0) && guarding) {
        /* posterior-weighted mean, negligible weights skipped */
        const NAME_real lb = LL[b];
        NAME_real sw_ = RL(0.0), o0 = RL(0.0), o1 = RL(0.0), o2 = RL(0.0);
        for (i = 0; i < M; ++i) {
            const NAME_real u = c->beta * (LL[i] - lb);
            if (u > RL(-30.0)) {
                const NAME_real w = EXP(u);
                sw_ += w;
                if (i < M4) {
                    o0 += w * X4[0 * M4 + i];
                    o1 += w * X4[1 * M4 + i];
                    o2 += w * X4[2 * M4 + i];
                } else {
                    o0 += w * X5[0 * M5 + (i - M4)];
                    o1 += w * X5[1 * M5 + (i - M4)];
                    o2 += w * X5[2 * M5 + (i - M4)];
                }
            }
        }
        out[0] = o0 / sw_;
        out[1] = o1 / sw_;
        out[2] = o2 / sw_;
    } else if (b < M4) {
        out[0] = X4[0 * M4 + b];
        out[1] = X4[1 * M4 + b];
        out[2] = X4[2 * M4 + b];
    } else {
        out[0] = X5[0 * M5 + (b - M4)];
        out[1] = X5[1 * M5 + (b - M4)];
        out[2] = X5[2 * M5 + (b - M4)];
    }
}"""


#: AutoKalmanParams field -> its C kind; the comments come from the fields' declarations
#: (:func:`ehservo.fields.quantity`)
_SETTINGS = {"tau_ll": "real", "tau_r": "real", "guard_sigmas": "real", "guard_run": "int",
             "warmup": "real", "reset_gap": "real", "reset_to": "real", "blend": "real"}


def auto_module(d: AutoKalman, precision, meta):
    """The C module of an :class:`~ehservo.differentiators.AutoKalman`."""
    t = auto_tables(d)
    m4, m5 = t["K4"].shape[1], t["K5"].shape[1]
    m, nt = m4 + m5, t["T4"].shape[0]
    st = "ehservo_auto"
    params = [CField("dt", d.dt, "sampling period [s] the bank below was computed for, > 0")]
    for name, kind in _SETTINGS.items():
        params.append(setting(d.params, name, kind))
    # the bank: const tables (flash on a microcontroller) that step() reads in place
    tables = [
        ("bank_K4", t["K4"].ravel(), f"steady gains of the {m4} order-4 filters, row-major "
         "(4 x M4), row j in [1/s^j]"),
        ("bank_K5", t["K5"].ravel(), f"steady gains of the {m5} order-5 filters, row-major "
         "(5 x M5), row j in [1/s^j]"),
        ("bank_s_rel", t["s_rel"], "steady innovation variance / r of each filter (order 4 "
         "first), > 0"),
        ("bank_log_s", t["log_s"], "ln(s_rel)"),
        ("bank_sw", t["sw"], "sample index at which each filter leaves the start-up table "
         "for its steady gain [samples]"),
        ("bank_T4", t["T4"].ravel(), "start-up (growing-memory least-squares) gains of order "
         "4, row-major (NT x 4) [1/s^j]"),
        ("bank_T5", t["T5"].ravel(), "start-up gains of order 5, row-major (NT x 5) [1/s^j]"),
    ]
    checks = """    if (!(isfinite(p->dt) && p->dt > RL(0.0))) {
        return "dt must be a finite sampling period > 0 s";
    }
#define EHS_POS(f) \\
    if (!(isfinite(p->f) && p->f > RL(0.0))) { \\
        return #f " must be finite and > 0"; \\
    }
    EHS_POS(tau_ll) EHS_POS(tau_r) EHS_POS(guard_sigmas) EHS_POS(warmup)
#undef EHS_POS
    if (!(p->tau_ll > p->dt)) {
        return "tau_ll must exceed dt";
    }
    if (!(p->tau_r > p->dt)) {
        return "tau_r must exceed dt";
    }
    if (!(p->warmup / p->dt <= RL(1e6))) {
        return "warmup must be at most 1e6 samples (warmup / dt)";
    }
    if (p->guard_run < 0) {
        return "guard_run must be an integer >= 0";
    }
    if (!(isfinite(p->reset_gap) && p->reset_gap >= RL(0.0))) {
        return "reset_gap must be finite and >= 0";
    }
    if (!isfinite(p->reset_to)) {
        return "reset_to must be finite";
    }
    if (!(isfinite(p->blend) && p->blend >= RL(0.0))) {
        return "blend must be finite and >= 0";
    }"""
    # AutoKalman.__init__: exp(-dt / tau_ll), 1 - exp(-dt / tau_r), guard_sigmas**2,
    # ceil(warmup / dt), blend * 0.5 / (1 - exp(-dt / tau_ll)); auto_run: 4 guard2, d1..d4
    derive = f"""    s->c.lam_ll = EXP(-p->dt / p->tau_ll);
    s->c.lam_r = RL(1.0) - EXP(-p->dt / p->tau_r);
    s->c.guard2 = POW(p->guard_sigmas, RL(2.0));
    s->c.zmax = RL(4.0) * s->c.guard2;
    s->c.warm = CEIL(p->warmup / p->dt);
    s->c.beta = p->blend * RL(0.5) / (RL(1.0) - EXP(-p->dt / p->tau_ll));
    s->c.d1 = p->dt;
    s->c.d2 = p->dt * p->dt / RL(2.0);
    s->c.d3 = p->dt * p->dt * p->dt / RL(6.0);
    s->c.d4 = p->dt * p->dt * p->dt * p->dt / RL(24.0);
    /* the sample count matters only until the start-up table and the warm-up are over */
    s->c.n_cap = RL({nt + 8}.0) + s->c.warm;"""
    consts = [("lam_ll", "real", "score forgetting factor exp(-dt / tau_ll)"),
              ("lam_r", "real", "noise-estimate rate 1 - exp(-dt / tau_r)"),
              ("guard2", "real", "guard_sigmas^2"),
              ("zmax", "real", "cap of a score term, 4 guard2"),
              ("warm", "real", "warm-up length ceil(warmup / dt) [samples]"),
              ("beta", "real", "blend / (2 (1 - lam_ll))"),
              ("d1", "real", "dt [s]"), ("d2", "real", "dt^2 / 2 [s^2]"),
              ("d3", "real", "dt^3 / 6 [s^3]"), ("d4", "real", "dt^4 / 24 [s^4]"),
              ("n_cap", "real", "largest sample count kept [samples]")]
    vars_ = [("flag", "int", "0 until the first sample"),
             ("n", "real", "samples after the first, counted up to n_cap"),
             ("row", "real", "start-up table row of the last sample, up to NT (0 at a "
              "jump)"),
             ("best", "int", "index of the best-scored filter at the last sample"),
             ("r", "real", "measurement-noise variance estimate [U^2]"),
             ("x1", "real", "x[k-1] [U]"), ("x2", "real", "x[k-2] [U]"),
             ("x3", "real", "x[k-3] [U]"),
             ("X4", f"real[{4 * m4}]", "order-4 filter states, row-major (4 x M4) [U/s^j]"),
             ("X5", f"real[{5 * m5}]", "order-5 filter states, row-major (5 x M5) [U/s^j]"),
             ("LL", f"real[{m}]", "windowed log-likelihood scores"),
             ("RUN", f"real[{m}]", "current run of rejected samples of each filter")]
    floor = literal(1e-300, precision) if precision == "double" else literal(1e-37, "float")
    step = (_STEP.replace("NOUT", "EHSERVO_AUTO_N_OUT").replace("NAME", st))
    helpers = f"""/* bank sizes (baked: the tables below have them) */
#define M4 {m4}
#define M5 {m5}
#define M {m}
#define NT {nt}
/* floor of the noise variance (the float resolution of the signal: never 0, so never 0/0;
   1e-300 in double as in the Python kernel, 1e-37 in float, its smallest normal range) */
#define R_FLOOR {floor}
#define CEIL {"ceilf" if precision == "float" else "ceil"}

""" + "\n".join(const_array(f"{st}_real", n, v, precision, c) for n, v, c in tables)
    p_ = d.params
    doc = (f"Tuning-free differentiator (ehservo method \"auto\"): a bank of {m4} order-4 and\n"
           f"{m5} order-5 steady-state Kalman filters (bandwidths {p_.bandwidth_min:g} to "
           f"{min(p_.bandwidth_max, 0.1 / d.dt):g} Hz,\n{p_.per_decade:g} per decade of q), "
           "measurement noise estimated online, windowed-likelihood\nscores with an outlier "
           "guard, re-initialisation of trailing filters, posterior-weighted\noutput; "
           "estimates of f, f', f''. The bank was computed in Python for the dt above:\n"
           "to change dt or the bandwidths, re-run the generator. Like the Python class it "
           "is\nexact for |x| <= 1e150 (it squares innovations); in float, keep |x| well "
           "below 1e15.\nMirrors ehservo.differentiators.AutoKalman (_kalman_kernels.auto_run) "
           "operation by\noperation." + (
               "" if d.members is None else
               f"\nRestricted bank: filters {list(d.members)} of the full bank (AutoKalman("
               "members=...), order 4 first, each order slow to fast)."))
    mod = assemble("auto", doc, 3, params, consts, vars_, checks, derive, helpers, step,
                   precision, meta)
    mod.layout["tables"] = table_layout(tables)
    return mod

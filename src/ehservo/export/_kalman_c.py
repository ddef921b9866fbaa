"""C99 template of the Kalman differentiator, mirroring :func:`ehservo.differentiators.
_kalman_kernels.kalman_run` operation by operation.

The gains depend on q, r and dt through the discrete Riccati equation (scipy): they are not
recomputed in C but precomputed in Python exactly as :class:`ehservo.differentiators.Kalman`
computes them (:func:`~ehservo.differentiators.kalman.steady_state`,
:func:`~ehservo.differentiators.kalman.diffuse_gains`, from the object's ``n_states`` and
``rho``) and baked into the generated code: the transition matrix F and the steady-state
gain in the params initialiser, the diffuse-start gain table as a file-scope ``static const``
table that the step reads in place (flash on a microcontroller, not copied into the state).
The exporter checks that they equal the object's own numbers bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

from ..differentiators.kalman import Kalman, diffuse_gains, steady_state, wiener_model
from ._common import CField
from ._const import const_array, table_layout
from ._diff_base import assemble

__all__ = ["kalman_gains", "kalman_module"]


def kalman_gains(d: Kalman):
    """F (SI, n x n), steady gain (SI, n) and diffuse gain table (SI, nd x n) of ``d``,
    computed from its ``n_states`` and ``rho`` as :class:`Kalman` does.

    Raises
    ------
    RuntimeError
        if they differ from the numbers the object's kernel uses (the constructor changed
        and this exporter was not updated).
    """
    n, dt = d.n_states, d.dt
    k_ss, _ = steady_state(n, d.rho)
    table = diffuse_gains(n, d.rho, k_ss)
    to_si = dt ** -np.arange(n, dtype=float)
    F, _ = wiener_model(n, d.rho)
    F_si = np.triu(F * (dt ** (np.arange(n)[None, :] - np.arange(n)[:, None]).astype(float)))
    K_ss = k_ss * to_si
    K_tab = table * to_si
    ref = np.concatenate([[float(n), float(table.shape[0]), float(d.order + 1)],
                          F_si.ravel(), K_ss, K_tab.ravel()])
    if not (np.array_equal(ref, d._params) and np.array_equal(K_ss, d.steady_gain)):
        raise RuntimeError("the Kalman gains recomputed for the C export differ from the "
                           "object's (ehservo.differentiators.kalman changed?)")
    return F_si, K_ss, K_tab


_STEP = r"""void NAME_step(NAME_state *s, NAME_real x, NAME_real out[NOUT])
{
    NAME_real *z = s->v.z;
    NAME_real pr[NS];
    NAME_real e;
    const NAME_real *g;
    int i, j;
    if (!s->v.flag) {
        /* first sample: prior mean [x, 0, ...] with the diffuse covariance the gain table
           assumes; the update then leaves z = [x, 0, ...] */
        s->v.flag = 1;
        z[0] = x;
        for (i = 1; i < NS; ++i) {
            z[i] = RL(0.0);
        }
        s->v.k = 0;
        for (i = 0; i < NS; ++i) {
            pr[i] = z[i];
        }
    } else {
        /* prediction by the upper-triangular F */
        for (i = 0; i < NS; ++i) {
            NAME_real acc = RL(0.0);
            for (j = i; j < NS; ++j) {
                acc += s->p.F[i * NS + j] * z[j];
            }
            pr[i] = acc;
        }
    }
    e = x - pr[0];
    /* gain: row k of the diffuse-start table, then the steady-state gain */
    g = s->v.k < s->p.n_diffuse ? gain_K_diffuse + s->v.k * NS : s->p.K_ss;
    for (i = 0; i < NS; ++i) {
        z[i] = pr[i] + g[i] * e;
    }
    if (s->v.k < s->p.n_diffuse) {
        ++s->v.k;
    }
    for (i = 0; i < NOUT; ++i) {
        out[i] = z[i];
    }
}"""


def kalman_module(d: Kalman, precision, meta):
    """The C module of a :class:`~ehservo.differentiators.Kalman` (or
    :class:`~ehservo.differentiators.KalmanDifferentiator`)."""
    n, nout = d.n_states, d.order + 1
    F_si, K_ss, K_tab = kalman_gains(d)
    nd = K_tab.shape[0]
    cap = max(nd, 1)  # C99 has no zero-length arrays: one unused row if the table is empty
    rows = K_tab.ravel().tolist() + [0.0] * (n * (cap - nd))
    params = [
        CField("dt", d.dt, "sampling period [s] the gains below were computed for, > 0"),
        CField("n_diffuse", nd, f"rows of gain_K_diffuse used (0..{cap}) [samples]", "int"),
        CField("F", tuple(F_si.ravel()), "transition matrix, row-major, F_ij = dt^(j-i) / "
               "(j-i)! for j >= i [s^(j-i)]", f"real[{n * n}]"),
        CField("K_ss", tuple(K_ss), "steady-state gain, entry j in [1/s^j]", f"real[{n}]"),
    ]
    # the diffuse-start table: const data (flash on a microcontroller) read in place
    tables = [("gain_K_diffuse", rows, "gains of samples 0..n_diffuse-1 of the diffuse start, "
               "row-major (rows x states) [1/s^j]")]
    st = "ehservo_kalman"
    checks = f"""    int i;
    if (!(isfinite(p->dt) && p->dt > RL(0.0))) {{
        return "dt must be a finite sampling period > 0 s";
    }}
    if (p->n_diffuse < 0 || p->n_diffuse > {cap}) {{
        return "n_diffuse must be in 0..{cap} (the rows of gain_K_diffuse)";
    }}
    for (i = 0; i < {n * n}; ++i) {{
        if (!isfinite(p->F[i])) {{
            return "F[i] must be finite";
        }}
    }}
    for (i = 0; i < {n}; ++i) {{
        if (!isfinite(p->K_ss[i])) {{
            return "K_ss[i] must be finite";
        }}
    }}"""
    step = (_STEP.replace("NOUT", "EHSERVO_KALMAN_N_OUT").replace("NAME", st)
            .replace("NS", str(n)))
    consts = [("unused", "int", "no constants (C99 forbids an empty struct)")]
    vars_ = [("flag", "int", "0 until the first sample"),
             ("k", "int", "samples seen, counted up to n_diffuse"),
             ("z", f"real[{n}]", "state estimate f, f', ... [U/s^j]")]
    bw = d.rho ** (1.0 / (2 * n)) / (2 * math.pi * d.dt)
    doc = (f"Kalman differentiator on an integrated-Wiener model of {n} states (white noise on\n"
           f"f^({n}) of spectral density q = {d.q!r} U^2/s^{2 * n - 1}, measurement noise\n"
           f"variance r = {d.r!r} U^2; rho = q dt^{2 * n - 1} / r = {d.rho!r}, bandwidth\n"
           f"about {bw:.3g} Hz): estimates of f..f^({nout - 1}). Diffuse start with the\n"
           f"{nd} precomputed gains of the covariance recursion, then the steady-state gain.\n"
           "The gains were computed in Python (discrete Riccati equation) for the dt, q and\n"
           "r above: to change them, re-run the generator.\n"
           "Mirrors ehservo.differentiators.Kalman (_kalman_kernels.kalman_run) operation\n"
           "by operation.")
    helpers = "\n".join(const_array(f"{st}_real", n_, v, precision, c) for n_, v, c in tables)
    mod = assemble("kalman", doc, nout, params, consts, vars_, checks, "", helpers, step,
                   precision, meta)
    mod.layout["tables"] = table_layout(tables)
    return mod

"""What every exported control law's C shares: the inputs of ``ehservo_<law>_u`` and their
documentation, the design model's fields and their checks, and the assembly of the header,
source and main.c of one law (:func:`_assemble`)."""

from __future__ import annotations

from dataclasses import fields

from ..fields import field_info
from ..plant import BenchParams
from ._common import (
    CField,
    CModule,
    banner,
    field_comment,
    initialiser,
    precision_prelude,
    struct_fields,
)
from ._main_c import main_source

__all__ = ["LAW_INPUTS"]

#: inputs of every exported law, in the order of the C function and of a main.c input line
LAW_INPUTS = ("y_d", "v_d", "a_d", "j_d", "y", "v_hat", "a_hat", "p1", "p2", "pP", "pT")
_INPUT_DOC = ("y_d [m], v_d [m/s], a_d [m/s^2], j_d = a_d' [m/s^3]: the reference;\n"
              "y [m]: the measured position; v_hat [m/s], a_hat [m/s^2]: the "
              "differentiator's\nestimates; p1, p2, pP, pT [Pa, absolute]: the measured "
              "chamber, supply and tank\npressures")

#: BenchParams fields the backstepping law's design model uses (f3, g3, volumes, friction);
#: their comments and which must be > 0 come from the fields' declarations
_MODEL_FIELDS = ("M", "S", "l", "beta", "V_D", "R", "n_valves", "C_leak", "F_C", "F_S", "v_s",
                 "v_tanh", "b", "pP", "pT", "K_c0", "area_ratio")
_POSITIVE = tuple(n for n in _MODEL_FIELDS if field_info(BenchParams, n).strict == "low")


def _signature(st, T):
    pad = " " * (len(f"{T} {st}_u("))
    args = f",\n{pad}".join(f"{T} {n}" for n in LAW_INPUTS)
    return f"{T} {st}_u(const {st}_params *p,\n{pad}{args})"


def _assemble(name, doc, params, checks, helpers, body, precision, meta, notes=""):
    real = "float" if precision == "float" else "double"
    N = name.upper()
    st = f"ehservo_{name}"
    T = f"{st}_real"
    sig = _signature(st, T)
    title = doc.splitlines()[0].rstrip(":,")
    hdr = f"""{banner(st + '.h', title + ' (C99 interface)', meta)}
#ifndef EHSERVO_{N}_H
#define EHSERVO_{N}_H

#include <stddef.h>

/*
{doc}

Use (no dynamic memory, no globals, no state: a pure function):

    {st}_params p = EHSERVO_{N}_PARAMS_DEFAULT;   (or fill p at run time)
    if ({st}_check(&p) != NULL) {{ ... the message names the bad field ... }}
    every control period:  u = {st}_u(&p, y_d, v_d, a_d, j_d, y, v_hat, a_hat,
                                      p1, p2, pP, pT);

Inputs: {_INPUT_DOC}.
Output: the valve input u, normalised, saturated to [-1, 1]; 0 (valve closed) if the
computation gave no finite number.{notes}
 */

typedef {real} {T};

/* gains and design-model parameters (SI units) */
typedef struct {{
{struct_fields(params, T)}
}} {st}_params;

/* the parameters this file was generated with */
#define EHSERVO_{N}_PARAMS_DEFAULT {initialiser(params, precision)}

/* fills p with EHSERVO_{N}_PARAMS_DEFAULT */
void {st}_default_params({st}_params *p);
/* NULL if p is usable, else a message naming the bad field */
const char *{st}_check(const {st}_params *p);
/* the control law: u in [-1, 1] */
{sig};
/* sizeof({st}_params) in bytes (for callers that allocate it as opaque memory) */
size_t {st}_sizeof_params(void);

#endif /* EHSERVO_{N}_H */
"""
    src = f"""{banner(st + '.c', title + ' (C99 implementation)', meta)}
/* Compile without floating-point contraction (-ffp-contract=off, see the Makefile): the
   operations below follow the Python kernels' order one by one. */
#include "{st}.h"

#include <math.h>
#include <stddef.h>

{precision_prelude(precision)}
/* Python's max(a, b) and min(a, b) (the first argument unless the second is larger /
   smaller) */
static {T} py_max({T} a, {T} b)
{{
    return b > a ? b : a;
}}

static {T} py_min({T} a, {T} b)
{{
    return b < a ? b : a;
}}
{helpers}
void {st}_default_params({st}_params *p)
{{
    const {st}_params d = EHSERVO_{N}_PARAMS_DEFAULT;
    *p = d;
}}

const char *{st}_check(const {st}_params *p)
{{
{checks}
    return NULL;
}}

{sig}
{{
{body}
    if (!isfinite(u)) {{
        return RL(0.0);
    }}
    return py_min(py_max(u, RL(-1.0)), RL(1.0));
}}

size_t {st}_sizeof_params(void)
{{
    return sizeof({st}_params);
}}
"""
    setup = f"""    {st}_params p;
    {T} u;
    const char *msg;
    {st}_default_params(&p);
    msg = {st}_check(&p);
    if (msg != NULL) {{
        fprintf(stderr, "{st}: bad parameter: %s\\n", msg);
        return 2;
    }}"""
    args = ", ".join(f"({T})in[{i}]" for i in range(len(LAW_INPUTS)))
    compute = f"        u = {st}_u(&p, {args});"
    mdoc = (" * Filter: one line of inputs on stdin,\n *   " + " ".join(LAW_INPUTS)
            + "\n * (SI: m, m/s, m/s^2, m/s^3, m, m/s, m/s^2, Pa x 4), the valve input u per "
            "line\n * on stdout (%.17g). Blank lines and '#' lines are skipped; a line "
            "without\n * exactly these 11 finite numbers stops the filter with a message "
            "naming the\n * line and exit status 2; a u that is not finite, with exit status 3.")
    main = main_source(st, banner("main.c", f"stdin -> stdout filter of {st}", meta), mdoc,
                       len(LAW_INPUTS), setup, compute, 1, lambda i: "u", precision=precision)
    return CModule(name, "controller", hdr, src, main, meta, n_in=len(LAW_INPUTS), n_out=1,
                   layout={"params": [(f.name, f.kind) for f in params]})


def _model_fields(model: BenchParams):
    names = {f.name for f in fields(BenchParams)}
    missing = [n for n in _MODEL_FIELDS if n not in names]
    if missing:
        raise NotImplementedError(
            f"BenchParams has no field(s) {missing}: the C template of the design model "
            "must be updated")
    return [CField(n, float(getattr(model, n)), field_comment(BenchParams, n))
            for n in _MODEL_FIELDS]


def _model_checks(gains):
    """C check() body: the gains > 0, eps_g <= 1, the design model's fields."""
    return """#define EHS_POS(f) \\
    if (!(isfinite(p->f) && p->f > RL(0.0))) { \\
        return #f " must be finite and > 0"; \\
    }
#define EHS_NONNEG(f) \\
    if (!(isfinite(p->f) && p->f >= RL(0.0))) { \\
        return #f " must be finite and >= 0"; \\
    }
    """ + " ".join(f"EHS_POS({g})" for g in gains) + """
    if (p->eps_g > RL(1.0)) {
        return "eps_g must be <= 1";
    }
""" + "    " + " ".join(f"EHS_POS({n})" for n in _POSITIVE) + "\n    " + " ".join(
        f"EHS_NONNEG({n})" for n in _MODEL_FIELDS if n not in _POSITIVE) + """
#undef EHS_POS
#undef EHS_NONNEG"""


def _unused_note(model):
    unused = [f"{f.name}={getattr(model, f.name)!r}" for f in fields(BenchParams)
              if f.name not in _MODEL_FIELDS]
    return ("\n\nDesign-model fields the law does not use (for the record):\n  "
            + _wrap(", ".join(unused), "  "))


def _wrap(text, indent, width=86):
    import textwrap

    return ("\n" + indent).join(textwrap.wrap(text, width, break_long_words=False,
                                              break_on_hyphens=False))

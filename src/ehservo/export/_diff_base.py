"""Assembly of an exported differentiator: header, source and main.c from its pieces (the
params, constants and per-sample variables of its state struct, the check, the derived
constants and the step function), shared by the templates of :mod:`._ard_c` and
:mod:`._diff`."""

from __future__ import annotations

from ..differentiators.ard import X_MAX
from ._common import (
    CField,
    CModule,
    banner,
    initialiser,
    precision_prelude,
    struct_fields,
)
from ._main_c import main_source

__all__ = ["INPUT_MAX", "assemble"]

#: exported name -> the largest |sample| its Python class accepts (in double; see
#: ``_main_c.input_bound`` for float): the generated filter refuses more, as Python does
INPUT_MAX = {"ard": X_MAX, "auto": X_MAX}


def _fields_block(decls, real):
    return struct_fields([CField(n, None, c, k) for n, k, c in decls], real)


def _reset_body(vars_):
    lines = []
    for name, kind, _ in vars_:
        if kind == "int":
            lines.append(f"    s->v.{name} = 0;")
        elif kind.startswith("real["):
            n = kind[5:-1]
            lines.append(f"    for (i = 0; i < {n}; ++i) {{\n        s->v.{name}[i] = RL(0.0);"
                         "\n    }")
        else:
            lines.append(f"    s->v.{name} = RL(0.0);")
    if any(k.startswith("real[") for _, k, _ in vars_):
        lines.insert(0, "    int i;")
    return "\n".join(lines)


def assemble(name, doc, n_out, params, consts, vars_, checks, derive, helpers, step,
              precision, meta):
    """Header, source and main.c of one differentiator from its pieces."""
    real = "float" if precision == "float" else "double"
    N = name.upper()
    st = f"ehservo_{name}"
    T = f"{st}_real"
    title = doc.splitlines()[0].rstrip(":,")
    hdr = f"""{banner(st + '.h', title + ' (C99 interface)', meta)}
#ifndef EHSERVO_{N}_H
#define EHSERVO_{N}_H

#include <stddef.h>

/*
{doc}

Use (no dynamic memory, no globals; one state per signal):

    {st}_params p = EHSERVO_{N}_PARAMS_DEFAULT;   (or fill p at run time)
    {st}_state s;
    {T} out[EHSERVO_{N}_N_OUT];
    if ({st}_init(&s, &p) != 0) {{ ... {st}_check(&p) says why ... }}
    every sample period dt:  {st}_step(&s, x, out);

step() must be called exactly once per sampling period p.dt [s]; out[j] is the estimate
of the j-th derivative at the time of x (unit of x per s^j).
 */

typedef {real} {T};

/* number of estimates written by step(): f, f', ... */
#define EHSERVO_{N}_N_OUT {n_out}

/* parameters (SI units; the signal's unit U for amplitudes) */
typedef struct {{
{struct_fields(params, T)}
}} {st}_params;

/* the parameters this file was generated with */
#define EHSERVO_{N}_PARAMS_DEFAULT {initialiser(params, precision)}

/* constants computed by init() from the parameters */
typedef struct {{
{_fields_block(consts, T)}
}} {st}_consts;

/* what changes from sample to sample; reset() zeroes it */
typedef struct {{
{_fields_block(vars_, T)}
}} {st}_vars;

/* the whole state of one differentiator */
typedef struct {{
    {st}_params p;                /* copy of the parameters given to init() */
    {st}_consts c;
    {st}_vars v;
}} {st}_state;

/* fills p with EHSERVO_{N}_PARAMS_DEFAULT */
void {st}_default_params({st}_params *p);
/* NULL if p is usable, else a message naming the bad parameter */
const char *{st}_check(const {st}_params *p);
/* checks and copies p, computes the constants, resets; 0 on success, -1 if check fails */
int {st}_init({st}_state *s, const {st}_params *p);
/* forgets all samples: the next one initialises the estimates (f = x, derivatives 0) */
void {st}_reset({st}_state *s);
/* one sample x (unit U): out[j] = j-th derivative estimate at its time (U/s^j) */
void {st}_step({st}_state *s, {T} x, {T} out[EHSERVO_{N}_N_OUT]);
/* sizeof({st}_state) and sizeof({st}_params) in bytes (for callers that allocate
   them as opaque memory, e.g. from Python's ctypes) */
size_t {st}_sizeof_state(void);
size_t {st}_sizeof_params(void);

#endif /* EHSERVO_{N}_H */
"""
    src = f"""{banner(st + '.c', title + ' (C99 implementation)', meta)}
/* Compile without floating-point contraction (-ffp-contract=off, see the Makefile): the
   operations below follow the Python kernel's order one by one. */
#include "{st}.h"

#include <math.h>

{precision_prelude(precision)}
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

void {st}_reset({st}_state *s)
{{
{_reset_body(vars_)}
}}

int {st}_init({st}_state *s, const {st}_params *p)
{{
    if ({st}_check(p) != NULL) {{
        return -1;
    }}
    s->p = *p;
{derive}
    {st}_reset(s);
    return 0;
}}

{step}

size_t {st}_sizeof_state(void)
{{
    return sizeof({st}_state);
}}

size_t {st}_sizeof_params(void)
{{
    return sizeof({st}_params);
}}
"""
    setup = f"""    {st}_params p;
    {st}_state s;
    {T} out[EHSERVO_{N}_N_OUT];
    const char *msg;
    {st}_default_params(&p);
    msg = {st}_check(&p);
    if (msg != NULL || {st}_init(&s, &p) != 0) {{
        fprintf(stderr, "{st}: bad parameter: %s\\n", msg != NULL ? msg : "?");
        return 2;
    }}"""
    heads = " ".join(["x", "v", "a"][:n_out] + [f"d{j}" for j in range(3, n_out)])
    mdoc = (f" * Filter: one sample of the signal per line on stdin, the estimates\n"
            f" * \"{heads}\" per line on stdout (%.17g, exactly the doubles computed). Blank\n"
            " * lines and '#' lines are skipped; anything else that is not one finite number\n"
            " * (within the method's input range) stops the filter with a message naming the\n"
            " * line and exit status 2; estimates that leave the floating-point range stop it\n"
            " * with exit status 3 (diverged).")
    main = main_source(st, banner("main.c", f"stdin -> stdout filter of {st}", meta), mdoc,
                       1, setup, f"        {st}_step(&s, ({T})in[0], out);", n_out,
                       lambda i: f"out[{i}]", precision=precision, x_max=INPUT_MAX.get(name))
    layout = {"params": [(f.name, f.kind) for f in params],
              "consts": [(n, k) for n, k, _ in consts], "vars": [(n, k) for n, k, _ in vars_]}
    return CModule(name, "differentiator", hdr, src, main, meta, n_in=1, n_out=n_out,
                   layout=layout)

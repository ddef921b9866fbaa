"""The stdin -> stdout filter ``main.c`` of every exported module: its line reader, the
input bound, the exit statuses (:func:`main_source`)."""

from __future__ import annotations

from ._common import FLOAT_MAX

__all__ = ["EXIT_BAD_INPUT", "EXIT_DIVERGED", "MAIN_READER", "X_MAX_FLOAT", "input_bound",
           "main_source"]

#: exit statuses of a generated main.c filter (as ``ehservo run``): unusable input line (or
#: parameters), and estimates / output that left the floating-point range (diverged)
EXIT_BAD_INPUT = 2
EXIT_DIVERGED = 3

#: C helpers of every main.c: read n numbers from a line (blanks or commas between them)
MAIN_READER = r"""
/* 1 if the line holds nothing but blanks (or is a '#' comment). */
static int blank_line(const char *p)
{
    while (*p == ' ' || *p == '\t' || *p == '\r' || *p == '\n') {
        ++p;
    }
    return *p == '\0' || *p == '#';
}

/* Reads exactly n finite numbers separated by blanks or commas; 0 on success, else 1 and
   *why says what was wrong. */
static int read_numbers(const char *line, double *vals, int n, const char **why)
{
    const char *p = line;
    int i;
    for (i = 0; i < n; ++i) {
        char *end;
        while (*p == ' ' || *p == '\t' || *p == ',') {
            ++p;
        }
        vals[i] = strtod(p, &end);
        if (end == p) {
            *why = i == 0 ? "not a number" : "too few numbers on the line";
            return 1;
        }
        {   /* decimal only, as ehservo.io reads: strtod also takes hex ("0x10" = 16) */
            const char *q;
            for (q = p; q < end; ++q) {
                if (*q == 'x' || *q == 'X') {
                    *why = "not a decimal number (hexadecimal is not read)";
                    return 1;
                }
            }
        }
        if (!isfinite(vals[i])) {
            *why = "not a finite number (NaN, inf or out of range): a sensor fault?";
            return 1;
        }
        p = end;
    }
    while (*p == ' ' || *p == '\t' || *p == ',' || *p == '\r' || *p == '\n') {
        ++p;
    }
    if (*p != '\0') {
        *why = "unexpected text after the numbers";
        return 1;
    }
    return 0;
}
"""


def input_bound(precision: str, x_max: float | None = None):
    """Largest input magnitude a generated filter accepts, and what the bound is.

    ``x_max`` is the method's own bound in double (the ARD's and auto's ``X_MAX``, 1e150:
    they square their innovations); in float it becomes ``X_MAX_FLOAT`` (1e15, the same
    margin of 1e4 below the overflow of the squares at ~1.8e19), and without a method bound
    a float filter still refuses what does not fit in a float (``FLOAT_MAX``). Returns
    ``(None, "")`` when strtod's own finiteness check is the bound (double, no method bound).
    """
    if x_max is not None:
        bound = X_MAX_FLOAT if precision == "float" else float(x_max)
        return bound, ("the largest magnitude this method handles exactly (it squares its "
                       "innovations); rescale the signal (change its unit)")
    if precision == "float":
        return FLOAT_MAX, "the largest single-precision (float) number"
    return None, ""


#: the float counterpart of the ARD's X_MAX (see :func:`input_bound`)
X_MAX_FLOAT = 1e15


def main_source(mod_stem: str, banner_text: str, doc: str, n_in: int, setup: str,
                compute: str, n_out: int, out_expr: str, *, precision: str = "double",
                x_max: float | None = None) -> str:
    """A main.c filter: ``n_in`` numbers per line in, ``n_out`` numbers (%.17g) per line out.

    ``setup`` declares and initialises what ``compute`` (run once per line, inputs in
    ``in[0..n_in-1]``) needs; ``out_expr(i)`` is the i-th printed value (a C expression).

    Out-of-range input stops the filter the way the Python classes refuse it: a line with a
    NUL byte, more than 4094 characters, not exactly ``n_in`` finite numbers, or a number
    above :func:`input_bound` (``x_max``, the method's bound; the float range in float)
    prints ``<name>: stdin line N: <why>`` on stderr and exits with status 2
    (``EXIT_BAD_INPUT``); an output that is not finite (the estimates overflowed, as
    Python's ``DivergedError``) prints ``<name>: stdin line N: diverged: ...`` and exits
    with status 3 (``EXIT_DIVERGED``). The lines before are printed and flushed.
    """
    fmt = " ".join(["%.17g"] * n_out)
    outs = ", ".join(f"(double){out_expr(i)}" for i in range(n_out))
    finite = " && ".join(f"isfinite((double){out_expr(i)})" for i in range(n_out))
    bound, reason = input_bound(precision, x_max)
    range_check = "" if bound is None else f"""
        for (i = 0; i < {n_in}; ++i) {{
            if (fabs(in[i]) > {bound!r}) {{
                fprintf(stderr, "{mod_stem}: stdin line %lu: |%.17g| exceeds %g, %s\\n",
                        lineno, in[i], {bound!r}, "{reason}");
                return {EXIT_BAD_INPUT};
            }}
        }}"""
    return f"""{banner_text}
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "{mod_stem}.h"

/*
{doc}
 */
{MAIN_READER}
/* Reads one line of stdin (with its newline) into buf, NUL-terminated: its length, or -1 at
   the end of input, -2 if it is longer than size - 2 characters, -3 if it holds a NUL byte
   (which would hide the rest of the line from the number reader). */
static long read_line(char *buf, size_t size)
{{
    size_t n = 0;
    int c = EOF;
    int nul = 0;
    while ((c = getchar()) != EOF) {{
        if (n >= size - 1) {{
            return -2;
        }}
        nul |= c == '\\0';
        buf[n++] = (char)c;
        if (c == '\\n') {{
            break;
        }}
    }}
    if (n == 0 && c == EOF) {{
        return -1;
    }}
    buf[n] = '\\0';
    return nul ? -3 : (long)n;
}}

int main(int argc, char **argv)
{{
    char line[4096];
    unsigned long lineno = 0;
    double in[{n_in}];
    long len;{"" if bound is None else chr(10) + "    int i;"}
{setup}
    if (argc > 1) {{
        fprintf(stderr, "usage: %s < input > output\\n%s\\n", argv[0],
                "({n_in} number(s) per line in, {n_out} per line out; see main.c)");
        return 2;
    }}
    while ((len = read_line(line, sizeof line)) != -1) {{
        const char *why = "";
        ++lineno;
        if (len == -2) {{
            fprintf(stderr, "{mod_stem}: stdin line %lu: longer than %d characters\\n",
                    lineno, (int)sizeof line - 2);
            return {EXIT_BAD_INPUT};
        }}
        if (len == -3) {{
            fprintf(stderr, "{mod_stem}: stdin line %lu: holds a NUL byte (binary data?)\\n",
                    lineno);
            return {EXIT_BAD_INPUT};
        }}
        if (blank_line(line)) {{
            continue;
        }}
        if (read_numbers(line, in, {n_in}, &why) != 0) {{
            fprintf(stderr, "{mod_stem}: stdin line %lu: %s\\n", lineno, why);
            return {EXIT_BAD_INPUT};
        }}{range_check}
{compute}
        if (!({finite})) {{
            fflush(stdout);
            fprintf(stderr, "{mod_stem}: stdin line %lu: diverged: %s\\n", lineno,
                    "the output left the floating-point range (overflow or NaN)");
            return {EXIT_DIVERGED};
        }}
        printf("{fmt}\\n", {outs});
    }}
    if (ferror(stdin)) {{
        fprintf(stderr, "{mod_stem}: error reading stdin after line %lu\\n", lineno);
        return 1;
    }}
    return fflush(stdout) == 0 ? 0 : 1;
}}
"""

"""What :func:`ehservo.export.export_fmu` wraps, by kind of model (differentiator, law,
plant): its FMU variables (parameters with units and start values from the generated
params struct, inputs, outputs), the wrapper's members and its init / step code."""

from __future__ import annotations

import re
from dataclasses import fields

from ..checks import MAX_SUBSTEPS
from ..plant import BenchParams
from ..simulation.result import signal_unit
from ._diff_base import INPUT_MAX
from ._fmi import FmuVar
from ._law import LAW_INPUTS
from ._plant_c import PLANT_UNITS, plant_module

#: the order the FMU lists a law's inputs in (the issue's names)
_LAW_FMU_ORDER = ("y_d", "v_d", "a_d", "j_d", "y", "p1", "p2", "pP", "pT", "v_hat", "a_hat")
#: a differentiator's outputs (units from SimulationResult's declaration)
_DIFF_OUT = ("y_hat", "v_hat", "a_hat")


def _fmi_units(unit: str) -> str:
    """The comment's unit as an FMU unit name (the signal's U is a position: m)."""
    u = unit.strip()
    if u in ("", "-"):
        return ""
    u = re.sub(r"\bU\b", "m", u)
    from ._fmi import parse_unit

    return u if parse_unit(u) else ""


def _struct_info(mod):
    """name -> (comment unit, start value or list) of the params struct of ``mod``."""
    st = mod.stem
    body = mod.header.split(f"}} {st}_params;")[0].rsplit("typedef struct {", 1)[-1]
    comments = {}
    for ln in body.splitlines():
        mt = re.match(r"\s+\S+\s+(\w+)(?:\[\d+\])?;\s+/\* (.*) \*/", ln)
        if mt:
            units = re.findall(r"\[([^\]]*)\]", mt[2])
            comments[mt[1]] = (units[-1] if units else "", mt[2])
    macro = mod.header.split(f"#define EHSERVO_{mod.name.upper()}_PARAMS_DEFAULT", 1)[1]
    macro = macro.split("\n\n", 1)[0].replace("\\\n", " ")
    starts = {}
    for mt in re.finditer(r"\.(\w+) = (\{[^}]*\}|[^,{}]+)", macro):
        val = mt[2].strip().rstrip("}").strip()
        if mt[2].strip().startswith("{"):
            starts[mt[1]] = [float(x) for x in mt[2].strip("{} ").split(",")]
        else:
            starts[mt[1]] = float(val) if ("." in val or "e" in val) else int(val)
    return comments, starts


def _param_vars(mod, prefix, member):
    """FMU parameters of the params struct ``m->member`` of ``mod``."""
    comments, starts = _struct_info(mod)
    out = []
    for name, kind in mod.layout["params"]:
        unit, comment = comments.get(name, ("", ""))
        unit = _fmi_units(unit)
        if kind.startswith("real["):
            for i, x in enumerate(starts[name]):
                out.append(FmuVar(f"{prefix}.{name}[{i}]", "real", "parameter",
                                  f"m->{member}.{name}[{i}]", x, unit, comment))
        else:
            k = "int" if kind == "int" else "real"
            out.append(FmuVar(f"{prefix}.{name}", k, "parameter", f"m->{member}.{name}",
                              starts[name], unit, comment))
    return out


def _diff_spec(mod, dt, with_outputs=True):
    st, n = mod.stem, min(mod.n_out, 3)
    vars_ = _param_vars(mod, mod.name, "dp")
    io = [FmuVar("y", "real", "input", "m->in_y", 0.0, signal_unit("y"), "measured position")]
    if with_outputs:
        io += [FmuVar(nm, "real", "output", f"m->out[{i}]", None, signal_unit(nm),
                      f"estimate of the {['position', 'velocity', 'acceleration'][i]}")
               for i, nm in enumerate(_DIFF_OUT[:n])]
    members = (f"    {st}_params dp;\n    {st}_state ds;\n    double in_y;\n"
               f"    double out[{max(mod.n_out, 3)}];")
    step_dt = _dt_of(mod)
    # dt is a parameter of the algorithm but the FMU steps by the exported period only: a
    # start value of another dt would scale every derivative silently
    init = (f"    if (m->dp.dt != {step_dt!r}) {{\n"
            f"        return \"{mod.name}.dt must stay {step_dt!r} s, the period this FMU "
            "steps by (fixed at export: export again with --dt to change it)\";\n    }\n"
            f"    if ({st}_init(&m->ds, &m->dp) != 0) {{\n"
            f"        const char *msg = {st}_check(&m->dp);\n"
            "        return msg != NULL ? msg : \"init failed\";\n    }\n    return NULL;")
    # out-of-range input and estimates that left the floating-point range are errors of the
    # step (as the Python class refuses them, and as the filter of export-c exits 2 / 3)
    bound = INPUT_MAX.get(mod.name)
    step = "" if bound is None else (
        f"    if (fabs(m->in_y) > {bound!r}) {{\n"
        f"        return \"input y: |y| exceeds {bound:g}, the largest magnitude {mod.name} "
        "handles exactly (it squares its innovations); rescale the signal\";\n    }\n")
    finite = " && ".join(f"isfinite(m->out[{i}])" for i in range(mod.n_out))
    step += (f"    {st}_step(&m->ds, m->in_y, m->out);\n"
             f"    if (!({finite})) {{\n"
             "        return \"diverged: the estimates left the floating-point range\";\n"
             "    }")
    return vars_, io, members, init, step


def _law_spec(mod, v_hat, a_hat):
    st = mod.stem
    vars_ = _param_vars(mod, mod.name, "lp")
    names = [n for n in _LAW_FMU_ORDER if not (n in ("v_hat", "a_hat") and v_hat)]
    io = [FmuVar(n, "real", "input", f"m->in_{n}", 0.0, signal_unit(n)) for n in names]
    args = ", ".join(
        {"v_hat": v_hat or "m->in_v_hat", "a_hat": a_hat or "m->in_a_hat"}.get(n, f"m->in_{n}")
        for n in LAW_INPUTS)
    members = (f"    {st}_params lp;\n" + "".join(f"    double in_{n};\n" for n in names)
               + "    double u;")
    init = (f"    {{\n        const char *msg = {st}_check(&m->lp);\n"
            "        if (msg != NULL) {\n            return msg;\n        }\n    }")
    step = (f"    m->u = {st}_u(&m->lp, {args});\n"
            "    if (!isfinite(m->u)) {\n"
            "        return \"diverged: the law's output u is not finite (check its inputs)\";"
            "\n    }")
    return vars_, io, members, init, step


def _plant_spec(plant: BenchParams, y0: float, n_sub: int, meta):
    mod = plant_module(plant, meta)
    vars_ = []
    for f in fields(BenchParams):
        unit, comment = PLANT_UNITS[f.name]
        kind = "int" if f.name == "n_valves" else "real"
        vars_.append(FmuVar(f"plant.{f.name}", kind, "parameter", f"m->pp.{f.name}",
                            getattr(plant, f.name), unit, comment))
    vars_ += [FmuVar("plant.y0", "real", "parameter", "m->y0", float(y0), "m",
                     "initial position, at rest with gravity held"),
              FmuVar("plant.n_sub", "int", "parameter", "m->n_sub", int(n_sub), "",
                     "minimum RK4 sub-steps per communication step")]
    io = [FmuVar("u", "real", "input", "m->in_u", 0.0, "", "valve input, normalised")]
    outs = [("y", "position"), ("v", "velocity"), ("a", "acceleration"),
            ("p1", "chamber-1 pressure, absolute"), ("p2", "chamber-2 pressure, absolute")]
    io += [FmuVar(n, "real", "output", f"m->out[{i}]", None, signal_unit(n), d, "continuous")
           for i, (n, d) in enumerate(outs)]
    members = ("    ehservo_plant_params pp;\n    ehservo_plant_state ps;\n    double y0;\n"
               "    int n_sub;\n    double in_u;\n    double out[5];")
    init = ("    if (ehservo_plant_init(&m->ps, &m->pp, m->y0, m->n_sub) != 0) {\n"
            "        const char *msg = ehservo_plant_check(&m->pp);\n"
            "        return msg != NULL ? msg : \"n_sub must be in 1 .. "
            f"{MAX_SUBSTEPS} and y0 within the stroke (|y0| <= l / 2)\";\n"
            "    }\n    return NULL;")
    outputs = """    {
        double dx[6];
        ehservo_plant_rhs(&m->ps.p, m->ps.x, m->ps.w, dx);
        m->out[0] = m->ps.x[0];
        m->out[1] = m->ps.x[1];
        m->out[2] = dx[1];
        m->out[3] = m->ps.x[2];
        m->out[4] = m->ps.x[3];
    }"""
    step = ("    int i;\n    ehservo_plant_advance(&m->ps, m->in_u, h);\n"
            "    for (i = 0; i < 6; ++i) {\n        if (!isfinite(m->ps.x[i])) {\n"
            "            return \"the plant state became non-finite\";\n        }\n    }\n"
            "    model_outputs_at_init(m);\n    return NULL;")
    return mod, vars_, io, members, init, step, outputs


def _dt_of(mod) -> float:
    mt = re.search(r"\.dt = ([^,\s\\]+)", mod.header)
    return float(mt[1])

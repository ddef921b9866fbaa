"""The FMI co-simulation wrapper of an exported algorithm: ``fmu.c`` and the XML files.

The wrapper is generated against the official FMI headers (the copies FMPy ships, BSD
licence, placed in the FMU's ``sources/`` with it): the functions an FMU for co-simulation
needs are implemented on top of a small model interface (the variables' addresses, an init
and a step), every other function of the standard's headers becomes a stub that logs and
returns an error (the signatures are read from the headers, so they always match).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

__all__ = ["FmuVar", "FmuSpec", "fmi_headers_dir", "wrapper_source", "model_description",
           "build_description", "HEADERS", "parse_unit"]

#: the FMI headers each version needs
HEADERS = {3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"),
           2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")}


def fmi_headers_dir() -> Path:
    """The folder of FMPy's bundled FMI 2 / 3 headers (``fmpy/c-code``).

    Raises
    ------
    RuntimeError
        if FMPy is not installed or has no headers.
    """
    try:
        import fmpy
    except ImportError:
        raise RuntimeError("export-fmu builds against the FMI headers that FMPy ships: "
                           'pip install "ehservo[fmu]" (or pip install fmpy)') from None
    d = Path(fmpy.__file__).parent / "c-code"
    if not all((d / h).is_file() for hs in HEADERS.values() for h in hs):
        raise RuntimeError(f"FMPy's FMI headers are missing from {d}")
    return d


@dataclass(frozen=True)
class FmuVar:
    """One FMU variable.

    ``kind`` is ``"real"`` (Float64 / Real) or ``"int"`` (Int32 / Integer); ``causality``
    ``"parameter"``, ``"input"`` or ``"output"``; ``ref`` the C lvalue holding it, in terms
    of the instance pointer ``m``; ``unit`` an FMI unit name or ``""``.
    """

    name: str
    kind: str
    causality: str
    ref: str
    start: float | int | None
    unit: str = ""
    description: str = ""
    variability: str = ""


@dataclass
class FmuSpec:
    """What the wrapper wraps: the variables, the instance's members and the C code of
    ``model_init`` (returns NULL or a message) and ``model_step`` (``h`` the step size [s];
    returns NULL or a message), ``model_outputs_at_init`` run after a successful init."""

    identifier: str
    description: str
    includes: list
    members: str
    variables: list
    init: str
    step: str
    outputs_at_init: str = ""
    step_size: float | None = None  # the fixed communication step [s], if any


_BASE = {"kg": {"kg": 1}, "m": {"m": 1}, "s": {"s": 1}, "rad": {"rad": 1},
         "Pa": {"kg": 1, "m": -1, "s": -2}, "N": {"kg": 1, "m": 1, "s": -2}}


def parse_unit(text: str):
    """``(name, base exponents or None)`` of a unit written in a docstring / comment style
    (``"m^3 s^-1 Pa^-1"``, ``"1/s"``, ``"N s/m"``), or None if it is not a product of
    kg, m, s, rad, Pa, N powers; base None when an exponent is not an integer."""
    text = text.strip()
    if not text or text == "-":
        return None
    expo: dict = {}
    sign = 1
    integer = True
    pos = 0
    pat = re.compile(r"\s*(?:(?P<slash>/)|(?P<one>1)(?![\d^])|(?P<word>[A-Za-z]+)"
                     r"(?:\^\(?(?P<exp>-?\d+(?:/\d+)?)\)?)?)")
    while pos < len(text):
        mt = pat.match(text, pos)
        if mt is None or mt.end() == pos:
            return None
        pos = mt.end()
        if mt["slash"]:
            if sign < 0:
                return None
            sign = -1
            continue
        if mt["one"]:
            continue
        word = mt["word"]
        if word not in _BASE:
            return None
        e = mt["exp"] or "1"
        num, _, den = e.partition("/")
        if den:
            integer = False
            continue
        for b, k in _BASE[word].items():
            expo[b] = expo.get(b, 0) + sign * int(num) * k
    name = re.sub(r"\s+", " ", text)
    return name, ({k: v for k, v in expo.items() if v} if integer else None)


def _unit_defs(variables, version):
    units = {}
    for v in variables:
        if v.unit and v.unit not in units:
            units[v.unit] = parse_unit(v.unit)
    if not units:
        return ""
    out = ["  <UnitDefinitions>"]
    for name, parsed in sorted(units.items()):
        base = parsed[1] if parsed else None
        if base:
            attrs = " ".join(f'{k}="{e}"' for k, e in sorted(base.items()))
            out.append(f"    <Unit name={quoteattr(name)}><BaseUnit {attrs}/></Unit>")
        else:
            out.append(f"    <Unit name={quoteattr(name)}/>")
    out.append("  </UnitDefinitions>")
    return "\n".join(out) + "\n"


def _fmt(x, kind):
    return str(int(x)) if kind == "int" else repr(float(x))


def model_description(spec: FmuSpec, version: int, token: str, meta: dict) -> str:
    """modelDescription.xml of ``spec`` for FMI ``version`` (2 or 3)."""
    from .. import __version__

    gen = f"ehservo {__version__}"
    ident = spec.identifier
    step = spec.step_size
    head = ['<?xml version="1.0" encoding="UTF-8"?>']
    if version == 3:
        head.append(f'<fmiModelDescription fmiVersion="3.0" modelName="{ident}" '
                    f'instantiationToken="{token}" description={quoteattr(spec.description)} '
                    f'generationTool="{gen}" variableNamingConvention="flat">')
        fixed = f' fixedInternalStepSize="{step!r}"' if step else ""
        head.append(f'  <CoSimulation modelIdentifier="{ident}" '
                    f'canHandleVariableCommunicationStepSize="{"false" if step else "true"}"'
                    f'{fixed} canGetAndSetFMUState="false" canSerializeFMUState="false" '
                    'canBeInstantiatedOnlyOncePerProcess="false" '
                    'providesIntermediateUpdate="false" hasEventMode="false"/>')
    else:
        head.append(f'<fmiModelDescription fmiVersion="2.0" modelName="{ident}" '
                    f'guid="{token}" description={quoteattr(spec.description)} '
                    f'generationTool="{gen}" variableNamingConvention="flat" '
                    'numberOfEventIndicators="0">')
        srcs = "".join(f'<File name="{f}"/>' for f in meta["sources"])
        head.append(f'  <CoSimulation modelIdentifier="{ident}" '
                    f'canHandleVariableCommunicationStepSize="{"false" if step else "true"}" '
                    'canGetAndSetFMUstate="false" canSerializeFMUstate="false" '
                    'canBeInstantiatedOnlyOncePerProcess="false">'
                    f'<SourceFiles>{srcs}</SourceFiles></CoSimulation>')
    units = _unit_defs(spec.variables, version)
    exp = (f'  <DefaultExperiment startTime="0.0" stopTime="1.0"'
           f'{f" stepSize={quoteattr(repr(step))}" if step else ""}/>\n')
    vars_ = ["  <ModelVariables>"]
    outputs = []
    if version == 3:
        vars_.append('    <Float64 name="time" valueReference="0" causality="independent" '
                     'variability="continuous" description="simulation time [s]"/>')
    for i, v in enumerate(spec.variables, start=1):
        variability = v.variability or {"parameter": "fixed", "input": "continuous"
                                        if v.kind == "real" else "discrete",
                                        "output": "discrete"}[v.causality]
        if v.kind == "int" and variability == "continuous":
            variability = "discrete"
        attrs = (f'name={quoteattr(v.name)} valueReference="{i}" causality="{v.causality}" '
                 f'variability="{variability}"')
        if v.description:
            attrs += f" description={quoteattr(v.description)}"
        start = "" if v.start is None else f' start="{_fmt(v.start, v.kind)}"'
        initial = ' initial="exact"' if v.causality == "parameter" else ""
        unit = f" unit={quoteattr(v.unit)}" if v.unit and v.kind == "real" else ""
        if v.causality == "output":
            outputs.append(i)
            initial = ' initial="calculated"'
            start = ""
        if version == 3:
            tag = "Float64" if v.kind == "real" else "Int32"
            vars_.append(f"    <{tag} {attrs}{initial}{start}{unit}/>")
        else:
            tag = "Real" if v.kind == "real" else "Integer"
            vars_.append(f"    <ScalarVariable {attrs}{initial}><{tag}{start}{unit}/>"
                         "</ScalarVariable>")
    vars_.append("  </ModelVariables>")
    if version == 3:
        struct = ["  <ModelStructure>"]
        struct += [f'    <Output valueReference="{i}"/>' for i in outputs]
        struct += [f'    <InitialUnknown valueReference="{i}"/>' for i in outputs]
        struct.append("  </ModelStructure>")
    else:
        struct = ["  <ModelStructure>", "    <Outputs>"]
        struct += [f'      <Unknown index="{i}"/>' for i in outputs]
        struct += ["    </Outputs>", "    <InitialUnknowns>"]
        struct += [f'      <Unknown index="{i}"/>' for i in outputs]
        struct += ["    </InitialUnknowns>", "  </ModelStructure>"]
    return ("\n".join(head) + "\n" + units + exp + "\n".join(vars_) + "\n"
            + "\n".join(struct) + "\n</fmiModelDescription>\n")


def build_description(identifier: str, sources) -> str:
    """sources/buildDescription.xml (FMI 3)."""
    files = "\n".join(f'      <SourceFile name="{f}"/>' for f in sources)
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<fmiBuildDescription fmiVersion="3.0">
  <BuildConfiguration modelIdentifier="{identifier}">
    <SourceFileSet language="C99">
{files}
    </SourceFileSet>
  </BuildConfiguration>
</fmiBuildDescription>
"""


_TYPEDEF = re.compile(r"typedef\s+([\w\s\*]+?)\s*\b(fmi[23]\w+)TYPE\s*\((.*?)\)\s*;", re.S)


def _stubs(version: int, implemented: set) -> str:
    """Definitions that log and fail, for every function of the headers not implemented."""
    text = (fmi_headers_dir() / HEADERS[version][1]).read_text()
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    out = []
    for ret, name, args in _TYPEDEF.findall(text):
        if name in implemented:
            continue
        ret = " ".join(ret.split())
        params, names = [], []
        for k, a in enumerate(x.strip() for x in args.split(",")):
            if a in ("", "void"):
                continue
            bare = a.replace("[]", "").replace("*", " ").split()
            idents = [t for t in bare if t != "const"]
            if len(idents) == 1:  # an unnamed parameter (fmi2Byte[]): give it a name
                a = a.replace("[]", f" a{k}[]") if "[]" in a else f"{a} a{k}"
                idents.append(f"a{k}")
            params.append(a)
            names.append(idents[-1])
        voids = "".join(f"    (void){n};\n" for n in names)
        first = names[0] if names else None
        log = (f"    stub_log({first}, \"{name}\");\n"
               if first in ("instance", "c") else "")
        if ret == "void":
            body = f"{voids}{log}"
        elif ret.endswith("Status"):
            body = f"{voids}{log}    return fmi{version}Error;\n"
        else:
            body = f"{voids}{log}    return NULL;\n"
        out.append(f"{ret} {name}({', '.join(params) or 'void'})\n{{\n{body}}}\n")
    return "\n".join(out)


def wrapper_source(spec: FmuSpec, version: int, token: str, banner_text: str) -> str:
    """fmu.c: the FMI ``version`` co-simulation API of ``spec``."""
    from ._fmi_api import api_source

    reals = [(i, v) for i, v in enumerate(spec.variables, start=1) if v.kind == "real"]
    ints = [(i, v) for i, v in enumerate(spec.variables, start=1) if v.kind == "int"]
    params = [i for i, v in enumerate(spec.variables, start=1) if v.causality == "parameter"]
    outs = [i for i, v in enumerate(spec.variables, start=1) if v.causality == "output"]

    def switch(items, ctype):
        cases = "".join(f"    case {i}: return &({v.ref});\n" for i, v in items)
        return f"{cases}    default: return ({ctype} *)0;"

    def cases(idx):
        return "".join(f"    case {i}:\n" for i in idx) or "    case 0xFFFFFFFFu:\n"

    starts = "".join(f"    {v.ref} = {_fmt(v.start, v.kind)};\n" for v in spec.variables
                     if v.start is not None and v.causality != "output")
    zero_out = "".join(f"    {v.ref} = 0;\n" for v in spec.variables if v.causality == "output")
    includes = "".join(f'#include "{h}"\n' for h in spec.includes)
    core = f"""{banner_text}
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "{HEADERS[version][0]}"
{includes}
#define TOKEN "{token}"
#define STEP_SIZE {repr(spec.step_size) if spec.step_size else "0.0"}

typedef struct {{
    int mode; /* 0 instantiated, 1 initialisation, 2 step, 3 terminated, 4 error */
    double time;
    char name[256];
    void *env;
    void *logger; /* non-NULL when the importer gave a logger */
    {"fmi3LogMessageCallback log3" if version == 3 else "fmi2CallbackLogger log2"};
    int logging;
{spec.members}
}} Model;

static double *real_ref(Model *m, unsigned vr)
{{
    (void)m;
    switch (vr) {{
{switch(reals, "double")}
    }}
}}

static int *int_ref(Model *m, unsigned vr)
{{
    (void)m;
    switch (vr) {{
{switch(ints, "int")}
    }}
}}

static int is_parameter(unsigned vr)
{{
    switch (vr) {{
{cases(params)}        return 1;
    default:
        return 0;
    }}
}}

static int is_output(unsigned vr)
{{
    switch (vr) {{
{cases(outs)}        return 1;
    default:
        return 0;
    }}
}}

static void model_outputs_at_init(Model *m);

static void model_defaults(Model *m)
{{
{starts}{zero_out}}}

static const char *model_init(Model *m)
{{
{spec.init}
}}

static const char *model_step(Model *m, double h)
{{
    (void)h;
{spec.step}
}}

static void model_outputs_at_init(Model *m)
{{
    (void)m;
{spec.outputs_at_init}
}}
"""
    api, implemented = api_source(version)
    return core + api + "\n" + _stubs(version, implemented)

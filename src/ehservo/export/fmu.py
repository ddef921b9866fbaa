"""``export_fmu``: a differentiator, a control law (alone or with a differentiator inside) or
the bench plant as an FMI co-simulation unit (FMI 3.0 by default, 2.0 on request).

The FMU holds ``modelDescription.xml`` (the variables, the parameters with their units and
start values from the Python objects), ``sources/`` (the exported C99 of
:func:`ehservo.export.generate_c`, the FMI wrapper ``fmu.c`` and the official FMI headers
from FMPy's copy) and ``binaries/<platform>/<name>.so`` built at export time with the system
C compiler (``-ffp-contract=off``: the numbers of the numba kernels).

Timing. ``doStep(t, h)`` consumes the inputs set for time t and leaves the outputs of that
sample: a differentiator's estimates of the sample y(t), a law's u(t) -- so a master that
sets the inputs, steps and reads the outputs at each point gets simulate()'s data flow. A
differentiator (and a law with one inside) steps by its sampling period dt only. Outputs
read before the first step are 0, except the plant's (its initial state).

Errors. What the Python objects refuse, the FMU refuses with an error status and a logged
message: an ARD / auto input beyond their ``X_MAX`` (1e150), estimates or a law output that
left the floating-point range (``DivergedError``), a plant ``y0`` beyond the stroke or
``n_sub`` above ``ehservo.checks.MAX_SUBSTEPS``, a differentiator's ``dt`` parameter set to
another value than the period the FMU steps by; a non-finite input is refused when set.
"""

from __future__ import annotations

import hashlib
import math
import platform
import re
import shlex
import subprocess
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

from ..checks import MAX_SUBSTEPS, check_integer
from ..io.atomic import atomic_file
from ..plant import BenchParams
from ..plant.integrate import DEFAULT_SUBSTEPS
from ._build import find_compiler
from ._common import banner
from ._fmi import (
    HEADERS,
    FmuSpec,
    FmuVar,
    build_description,
    fmi_headers_dir,
    model_description,
    wrapper_source,
)
from ._fmu_specs import _diff_spec, _dt_of, _law_spec, _plant_spec
from .api import generate_c

__all__ = ["FmuResult", "export_fmu", "FMI_VERSIONS"]

FMI_VERSIONS = (2, 3)



@dataclass(frozen=True)
class FmuResult:
    """What :func:`export_fmu` wrote.

    Attributes
    ----------
    path : Path
        The ``.fmu`` file.
    name : str
        The model identifier (the binary's name).
    kind : str
        ``"differentiator"``, ``"controller"`` or ``"plant"``.
    fmi_version : int
        2 or 3.
    variables : tuple of str
        The FMU's variable names (parameters, inputs, outputs).
    """

    path: Path
    name: str
    kind: str
    fmi_version: int
    variables: tuple


def _platform_dir(version):
    machine = platform.machine().lower()
    system = platform.system().lower()
    arch = {"amd64": "x86_64", "arm64": "aarch64"}.get(machine, machine)
    if version == 3:
        return f"{arch}-{ {'darwin': 'darwin', 'windows': 'windows'}.get(system, 'linux')}"
    bits = "64" if arch in ("x86_64", "aarch64") else "32"
    return {"darwin": f"darwin{bits}", "windows": f"win{bits}"}.get(system, f"linux{bits}")


def _compile(folder: Path, ident: str, sources, output: Path):
    cc = find_compiler()
    if cc is None:
        raise RuntimeError("export-fmu builds the FMU's binary with the system C compiler: "
                           "none found (set CC, or install cc / gcc / clang)")
    ext = ".dylib" if platform.system() == "Darwin" else ".so"
    out = output / f"{ident}{ext}"
    cmd = [cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-ffp-contract=off", "-fPIC",
           "-shared", "-I.", "-o", str(out), *sources, "-lm"]
    proc = subprocess.run(cmd, cwd=folder, capture_output=True, text=True)
    if proc.returncode != 0 or proc.stderr.strip():
        raise RuntimeError(f"building the FMU binary failed: {' '.join(cmd)}\n{proc.stderr}")
    return out


def export_fmu(out, *, method=None, controller=None, plant=None, dt: float = 1e-3,
               order: int | None = None, L: float | None = None, options: dict | None = None,
               method_options: dict | None = None, fmi_version: int = 3, y0: float = 0.0,
               n_sub: int = DEFAULT_SUBSTEPS, force: bool = False,
               command: str | None = None) -> FmuResult:
    """Write a co-simulation FMU ``<out>/<name>.fmu``.

    Parameters
    ----------
    out : str or Path
        Folder to write the FMU into (created; its parent must exist).
    method : str or Differentiator, optional
        A differentiator (as in :func:`ehservo.export.generate_c`): alone, the FMU has the
        input ``y`` [m] and outputs ``y_hat``, ``v_hat``, ``a_hat``; with ``controller``, it
        runs inside the law (which then has no ``v_hat`` / ``a_hat`` inputs).
    controller : str or controller object, optional
        A law: inputs ``y_d, v_d, a_d, j_d, y, p1, p2, pP, pT`` (SI) plus ``v_hat, a_hat``
        without ``method``; output ``u`` [-].
    plant : BenchParams or bool, optional
        The bench plant (True: the paper's; False or None: no plant): input ``u`` [-],
        outputs ``y, v, a, p1, p2``;
        RK4 with at least ``n_sub`` sub-steps per communication step, as ``simulate``.
    dt : float
        Sampling period of the differentiator [s].
    order : int, optional
        Its highest derivative (default 2, or the method's own if lower).
    L : float, optional
        Lipschitz constant of levant / super_twisting [m/s^(order+1)].
    options : dict, optional
        Options of the controller (with ``controller``) or else of the method, as in
        :func:`ehservo.export.generate_c`.
    method_options : dict, optional
        Options of the method inside a controller FMU.
    fmi_version : {3, 2}
        FMI 3.0 (default) or 2.0.
    y0 : float
        The plant's initial position [m] (at rest, gravity held); an FMU parameter.
    n_sub : int
        The plant's minimum RK4 sub-steps per step (an FMU parameter).
    force : bool
        Replace an existing ``<name>.fmu``.
    command : str, optional
        The command line recorded in the generated files.

    Returns
    -------
    FmuResult

    Raises
    ------
    ValueError
        for an unknown method / controller / option or a bad value (the message names it).
    FileExistsError
        if the FMU exists and ``force`` is False (nothing is written).
    RuntimeError
        if FMPy's FMI headers or a C compiler are missing or the build fails.
    """
    _check_out(out)  # first: a bad folder costs no generation and no build
    if plant is False:
        plant = None
    if fmi_version not in FMI_VERSIONS or isinstance(fmi_version, bool):
        raise ValueError(f"fmi_version must be 2 or 3, got {fmi_version!r}")
    if plant is not None and (method is not None or controller is not None):
        raise ValueError("plant= is an FMU of its own: give it without method= / controller=")
    if plant is None and method is None and controller is None:
        raise ValueError("give method=, controller= (optionally with method=) or plant=")
    cmd = command or _command(method, controller, plant, dt, order, L, options,
                              method_options, fmi_version)
    sources, files = [], {}
    if plant is not None:
        bench = BenchParams() if plant is True else plant
        if not isinstance(bench, BenchParams):
            raise TypeError(f"plant must be a BenchParams or True, got {type(plant).__name__}")
        if isinstance(y0, bool) or not (isinstance(y0, int | float) and math.isfinite(y0)):
            raise ValueError(f"y0 must be a finite position [m], got {y0!r}")
        if abs(y0) > 0.5 * bench.l:
            raise ValueError(f"y0 = {y0:g} m is beyond the stroke: the end stops are at "
                             f"+-{0.5 * bench.l:g} m (plant l / 2) from mid-stroke")
        n_sub = check_integer("n_sub", n_sub, minimum=1, maximum=MAX_SUBSTEPS)
        meta = {"command": cmd, "precision": "double", "options": {"y0": y0, "n_sub": n_sub}}
        mod, pvars, io, members, init, step, outputs = _plant_spec(bench, y0, n_sub, meta)
        mods, kind, ident, step_size = [mod], "plant", "ehservo_plant", None
        desc = "ehservo bench plant (RK4, the sub-steps of simulate)"
        defaults = "    ehservo_plant_default_params(&m->pp);\n"
    else:
        ord_ = order
        dmod = None
        if method is not None:
            if ord_ is None and isinstance(method, str):
                from ..differentiators.registry import get_method

                try:
                    ord_ = min(2, get_method(method).max_order or 2)
                except (ValueError, TypeError):
                    ord_ = None  # generate_c names the unknown method
            dopts = (method_options if controller is not None else options) or None
            dmod = generate_c(method=method, dt=dt, order=ord_, L=L, options=dopts,
                              command=cmd)
            if controller is not None and dmod.n_out < 3:
                raise ValueError(f"method {dmod.name!r} estimates no acceleration: a law "
                                 "needs order 2")
        if controller is not None:
            lmod = generate_c(controller=controller, options=options, command=cmd)
            mods = [m for m in (dmod, lmod) if m is not None]
            if dmod is not None:
                dvars, _, dmem, dinit, dstep = _diff_spec(dmod, dt, with_outputs=False)
                lvars, io, lmem, linit, lstep = _law_spec(lmod, "m->out[1]", "m->out[2]")
                pvars = dvars + lvars
                # the law's input y is the differentiator's too (one member, m->in_y)
                members = dmem.replace("    double in_y;\n", "") + "\n" + lmem
                init = dinit.replace("    return NULL;", "") + "\n" + linit + "\n    return NULL;"
                step = dstep + "\n" + lstep
                step_size = _dt_of(dmod)
                ident = f"ehservo_{lmod.name}_{dmod.name}"
                desc = f"ehservo {lmod.name} law with the {dmod.name} differentiator inside"
                defaults = (f"    {dmod.stem}_default_params(&m->dp);\n"
                            f"    {lmod.stem}_default_params(&m->lp);\n")
            else:
                pvars, io, members, init, step = _law_spec(lmod, None, None)
                init += "\n    return NULL;"
                step_size = None
                ident = f"ehservo_{lmod.name}"
                desc = f"ehservo {lmod.name} law"
                defaults = f"    {lmod.stem}_default_params(&m->lp);\n"
            kind = "controller"
            io.append(FmuVar("u", "real", "output", "m->u", None, "", "valve input [-]"))
            step += "\n    return NULL;"
        else:
            mods = [dmod]
            pvars, io, members, init, step = _diff_spec(dmod, dt)
            step += "\n    return NULL;"
            kind, ident = "differentiator", f"ehservo_{dmod.name}"
            step_size = _dt_of(dmod)
            desc = f"ehservo {dmod.name} differentiator"
            defaults = f"    {dmod.stem}_default_params(&m->dp);\n"
        outputs = ""
    variables = pvars + io
    token = "{" + _uuid(ident, variables, cmd, fmi_version) + "}"
    spec = FmuSpec(ident, desc, [f"{m.stem}.h" for m in mods], members, variables, init,
                   step, outputs, step_size)
    wrapper = wrapper_source(spec, fmi_version, token, banner(
        "fmu.c", f"FMI {fmi_version}.0 co-simulation wrapper of {ident}",
        {"command": cmd, "precision": "double", "options": {}}))
    wrapper = wrapper.replace("static void model_defaults(Model *m)\n{\n",
                              "static void model_defaults(Model *m)\n{\n" + defaults, 1)
    for m in mods:
        files[f"{m.stem}.h"] = m.header
        files[f"{m.stem}.c"] = m.source
    files["fmu.c"] = wrapper
    sources = ["fmu.c"] + [f"{m.stem}.c" for m in mods]
    return _write_fmu(Path(out), ident, kind, fmi_version, spec, token, files, sources, cmd,
                      force)


def _uuid(ident, variables, cmd, version) -> str:
    h = hashlib.sha256(repr((ident, [(v.name, v.start) for v in variables], cmd,
                             version)).encode()).hexdigest()
    return f"{h[:8]}-{h[8:12]}-{h[12:16]}-{h[16:20]}-{h[20:32]}"


def _check_out(out) -> Path:
    """The output folder: an existing folder, or a new one in an existing folder."""
    from ..io.atomic import OutputPathError

    if out is None or str(out).strip() == "":
        raise OutputPathError("out: empty path; give a folder name")
    p = Path(out)
    if p.is_symlink() and not p.exists():
        raise OutputPathError(f"out {p}: dangling symlink; not following it")
    if p.exists() and not p.is_dir():
        raise OutputPathError(f"out {p}: exists and is not a folder")
    if not p.exists() and not p.absolute().parent.is_dir():
        raise OutputPathError(f"out {p}: its parent folder does not exist")
    return p


def _write_fmu(out: Path, ident, kind, version, spec, token, files, sources, cmd, force):
    target = _check_out(out)
    fmu_path = Path(out) / f"{ident}.fmu"
    if fmu_path.exists() and not force:
        raise FileExistsError(f"{fmu_path} exists (use force=True / --force to replace it)")
    hdir = fmi_headers_dir()
    md = model_description(spec, version, token, {"sources": sources})
    with tempfile.TemporaryDirectory(prefix="ehservo-fmu-") as tmp:
        src = Path(tmp) / "sources"
        src.mkdir()
        for name, text in files.items():
            (src / name).write_text(text, encoding="utf-8", newline="\n")
        for h in HEADERS[version]:
            (src / h).write_bytes((hdir / h).read_bytes())
        if version == 3:
            (src / "buildDescription.xml").write_text(build_description(ident, sources))
        bdir = Path(tmp) / "binaries" / _platform_dir(version)
        bdir.mkdir(parents=True)
        _compile(src, ident, sources, bdir)
        (Path(tmp) / "modelDescription.xml").write_text(md, encoding="utf-8")
        packed = Path(tmp) / f"{ident}.fmu"
        with zipfile.ZipFile(packed, "w", zipfile.ZIP_DEFLATED) as zf:
            zf.write(Path(tmp) / "modelDescription.xml", "modelDescription.xml")
            zf.writestr("documentation/licenses/LICENSES.txt", _licences(hdir, version))
            for p in sorted(src.iterdir()):
                zf.write(p, f"sources/{p.name}")
            for p in sorted(bdir.iterdir()):
                zf.write(p, f"binaries/{bdir.name}/{p.name}")
        target.mkdir(exist_ok=True)
        # a fresh temporary name beside the FMU (a fixed one was followed if a symlink, and
        # shared by two exports at once), renamed onto it when complete
        with atomic_file(fmu_path, force=True, what="out") as tmp_dest:
            tmp_dest.write_bytes(packed.read_bytes())
    return FmuResult(fmu_path, ident, kind, version, tuple(v.name for v in spec.variables))


def _licences(hdir: Path, version: int) -> str:
    """The licence notices of what the FMU ships: ehservo's code (MIT) and the FMI headers
    (2-clause BSD, their own copyright notice, reproduced from the header)."""
    head = (hdir / HEADERS[version][0]).read_text()
    notice = next((b for b in re.findall(r"/\*(.*?)\*/", head, flags=re.S)
                   if "Copyright" in b), "")
    return ("sources/ehservo_*.c, *.h and fmu.c: generated by ehservo; MIT licence (the "
            "notice at the top of each file).\n\n"
            f"sources/{', '.join(HEADERS[version])}: the FMI {version} standard headers, as "
            "shipped by FMPy; their licence:\n" + notice.strip() + "\n")


def _command(method, controller, plant, dt, order, L, options, method_options, version):
    parts = ["ehservo", "export-fmu"]
    if plant is not None:
        parts.append("--plant")
    if controller is not None:
        parts += ["--controller", controller if isinstance(controller, str)
                  else type(controller).__name__]
    if method is not None:
        parts += ["--method", method if isinstance(method, str) else type(method).__name__,
                  "--dt", repr(float(dt))]
    if order is not None:
        parts += ["--order", str(order)]
    if L is not None:
        parts += ["--L", repr(float(L))]
    for k, v in (options or {}).items():
        parts += ["-O", f"{k}={v}"]
    for k, v in (method_options or {}).items():
        parts += ["-M", f"{k}={v}"]
    if version == 2:
        parts += ["--fmi-version", "2"]
    return shlex.join(parts + ["--out", "DIR"])

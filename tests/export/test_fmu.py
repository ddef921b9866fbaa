"""FMI co-simulation units (export_fmu, ``ehservo export-fmu``), checked by FMPy.

Every kind of FMU (each differentiator, each law alone and with a differentiator inside,
the plant), in FMI 3.0 and 2.0, passes ``fmpy.validation.validate_fmu``; FMPy's own
simulation loop (``simulate_fmu``) reproduces differentiate(), the law's u and the plant's
integrate(); a controller FMU and a plant FMU coupled by :func:`ehservo.export.cosimulate`
reproduce simulate().

Timing of ``simulate_fmu``: it sets the input at t_k, calls doStep(t_k, dt) and records the
outputs at t_(k+1), so its row k+1 holds the estimate (or u) of sample k; row 0 is the
output before any step (0).
"""

from __future__ import annotations

import os

import numpy as np
import pytest
from cexport_helpers import bench_signal
from click.testing import CliRunner
from test_laws_c import loop_states, python_u, random_states

from ehservo import simulate
from ehservo.cli import main
from ehservo.control import Backstepping, DesiredCompensation, LinearStateFeedback, design_params
from ehservo.control.registry import get_controller
from ehservo.differentiators import differentiate
from ehservo.experiments.paper import paper_trajectories
from ehservo.export import LAW_INPUTS, cosimulate, export_fmu
from ehservo.export.cosim import FmuSlave
from ehservo.plant import BenchParams, rest_state
from ehservo.plant.hydraulics import spool_play
from ehservo.plant.integrate import DEFAULT_SUBSTEPS, advance, integrate

fmpy = pytest.importorskip("fmpy")
from fmpy.validation import validate_fmu  # noqa: E402

DT = 1e-3
DIFFS = {"ard": {}, "central": {}, "levant": {"L": 10.0}, "super_twisting": {"L": 2.0},
         "kalman": {"options": {"q": 100.0, "r": 3.3e-11}}, "auto": {}}
LAWS = {"backstepping": Backstepping, "desired_compensation": DesiredCompensation,
        "linear": LinearStateFeedback}
KINDS = ([("diff", m) for m in DIFFS] + [("law", c) for c in LAWS]
         + [("law+ard", c) for c in LAWS] + [("plant", "plant")])


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    """``fmus(kind, name, version)`` -> path of the exported FMU, cached for the module."""
    root = tmp_path_factory.mktemp("fmus")
    cache = {}

    def get(kind, name, version=3):
        key = (kind, name, version)
        if key not in cache:
            out = root / f"{kind}_{name}_{version}"
            if kind == "diff":
                res = export_fmu(out, method=name, fmi_version=version, **DIFFS[name])
            elif kind == "law":
                res = export_fmu(out, controller=name, fmi_version=version)
            elif kind == "law+ard":
                res = export_fmu(out, controller=name, method="ard", fmi_version=version)
            else:
                res = export_fmu(out, plant=True, fmi_version=version)
            cache[key] = res
        return cache[key]

    return get


@pytest.mark.parametrize("version", [3, 2])
@pytest.mark.parametrize("kind, name", KINDS, ids=[f"{k}-{n}" for k, n in KINDS])
def test_fmpy_validation_reports_no_problem(kind, name, version, fmus):
    res = fmus(kind, name, version)
    assert res.path.name == f"{res.name}.fmu" and res.fmi_version == version
    assert validate_fmu(str(res.path)) == []
    md = fmpy.read_model_description(str(res.path))
    names = {v.name: v for v in md.modelVariables}
    if kind == "diff":
        outs = ["y_hat", "v_hat"] + (["a_hat"] if name != "super_twisting" else [])
        assert [v.name for v in md.modelVariables if v.causality == "input"] == ["y"]
    elif kind == "plant":
        outs = ["y", "v", "a", "p1", "p2"]
        assert names["plant.beta"].unit == "Pa"
        assert float(names["plant.beta"].start) == BenchParams().beta
    else:
        outs = ["u"]
        ins = [v.name for v in md.modelVariables if v.causality == "input"]
        base = ["y_d", "v_d", "a_d", "j_d", "y", "p1", "p2", "pP", "pT"]
        assert ins == (base if kind == "law+ard" else base + ["v_hat", "a_hat"])
    assert [v.name for v in md.modelVariables if v.causality == "output"] == outs
    # parameters carry units and the Python objects' values
    params = [v for v in md.modelVariables if v.causality == "parameter"]
    assert params and all(v.start is not None for v in params)
    if kind != "plant" and name == "ard":
        assert names["ard.tau_m"].unit == "s" and float(names["ard.tau_m"].start) == 0.03
    unit_names = {u.name for u in md.unitDefinitions}
    assert {v.unit for v in md.modelVariables if v.unit} <= unit_names


def _simulate(path, columns: dict, n, outputs):
    t = np.arange(n) * DT
    inp = np.zeros(n, dtype=[("time", float)] + [(k, float) for k in columns])
    inp["time"] = t
    for k, v in columns.items():
        inp[k] = v
    res = fmpy.simulate_fmu(str(path), stop_time=(n - 1) * DT, step_size=DT,
                            output_interval=DT, input=inp, output=list(outputs))
    return np.column_stack([res[k] for k in outputs])


def _check_differentiator(name, version, fmus, n):
    res = fmus("diff", name, version)
    x = bench_signal(n)
    outs = ["y_hat", "v_hat", "a_hat"][: 2 if name == "super_twisting" else 3]
    got = _simulate(res.path, {"y": x}, n, outs)
    kw = DIFFS[name]
    ref = differentiate(x, DT, method=name, order=len(outs) - 1,
                        **({"L": kw["L"]} if "L" in kw else {}), **kw.get("options", {}))
    assert np.all(got[0] == 0.0)
    assert np.array_equal(got[1:], np.asarray(ref)[:-1, : len(outs)])


@pytest.mark.parametrize("version", [3, 2])
def test_simulate_fmu_reproduces_differentiate_ard(version, fmus):
    """1e5 samples of the noisy bench signal through FMPy: differentiate()'s numbers."""
    _check_differentiator("ard", version, fmus, 100_000)


@pytest.mark.slow
@pytest.mark.parametrize("name", [m for m in DIFFS if m != "ard"])
def test_simulate_fmu_reproduces_differentiate(name, fmus):
    _check_differentiator(name, 3, fmus, 100_000)


@pytest.mark.parametrize("law", sorted(LAWS))
def test_simulate_fmu_reproduces_the_law(law, fmus):
    """Closed-loop states (3 s) then 1e5 random states: the law's u exactly."""
    X = np.vstack([loop_states(), random_states(100_000)])
    res = fmus("law", law, 3)
    got = _simulate(res.path, {k: X[:, i] for i, k in enumerate(LAW_INPUTS)}, len(X),
                    ["u"])[:, 0]
    obj = get_controller(law).build(design_params())  # what export_fmu(controller=law) builds
    assert np.array_equal(got[1:], python_u(obj, X)[:-1])


def test_law_with_the_ard_inside_is_the_ard_then_the_law(fmus):
    n = 20_000
    X = random_states(n, seed=4)
    X[:, 4] = bench_signal(n)  # the measured position, through the ARD inside
    res = fmus("law+ard", "backstepping", 2)
    cols = {k: X[:, i] for i, k in enumerate(LAW_INPUTS) if k not in ("v_hat", "a_hat")}
    got = _simulate(res.path, cols, n, ["u"])[:, 0]
    z = differentiate(X[:, 4], DT, method="ard")
    X[:, 5], X[:, 6] = z[:, 1], z[:, 2]
    assert np.array_equal(got[1:], python_u(Backstepping(), X)[:-1])


@pytest.mark.parametrize("area_ratio", [1.0, 0.6])
def test_plant_fmu_is_the_plant(fmus, tmp_path, area_ratio):
    """Stepped by exactly dt (FmuSlave): integrate()'s states bit for bit, the typical bench
    (centre leakage, play, null bias) included, double and single rod; through simulate_fmu,
    whose step sizes are differences of communication points ((k+1) dt - k dt, a few ulps off
    dt), integrate()'s tick stepped by those same sizes, bit for bit."""
    plant = BenchParams.typical_bench(area_ratio=area_ratio)
    res = export_fmu(tmp_path, plant=plant, y0=0.01)
    n = 3000
    rng = np.random.default_rng(1)
    u = np.clip(np.cumsum(rng.normal(0.0, 0.02, n)), -1.0, 1.0) * 0.3
    ref = integrate(rest_state(plant, 0.01), u, params=plant)
    sl = FmuSlave(res.path)
    rows = []
    try:
        for k in range(n + 1):
            rows.append(sl.get(["y", "v", "p1", "p2"]))
            if k < n:
                sl.set({"u": u[k]})
                sl.step(k * DT, DT)
    finally:
        sl.close()
    assert np.array_equal(np.array(rows), ref[:, :4])
    got = _simulate(res.path, {"u": u}, n, ["y", "v", "p1", "p2"])
    assert np.array_equal(got, _stepped_by(plant, 0.01, u[: n - 1], np.diff(np.arange(n) * DT)))


def _stepped_by(plant, y0, u, steps):
    """The plant's own tick (the valve's play, then ``advance``) over the given step sizes
    [s]: the states y, v, p1, p2 at the n + 1 points, shape (n + 1, 4)."""
    p = plant.to_array()
    x = np.array(rest_state(plant, y0), dtype=float)
    w = 0.0
    rows = [x[:4].copy()]
    for uk, h in zip(u, steps, strict=True):
        w = spool_play(uk, w, p)
        advance(x, w, h, DEFAULT_SUBSTEPS, p)
        rows.append(x[:4].copy())
    return np.array(rows)


COSIM = [("sine", "desired_compensation"), ("quintic", "desired_compensation"),
         ("sine", "backstepping"), ("quintic", "backstepping")]


@pytest.mark.parametrize("traj, law", COSIM, ids=[f"{t}-{c}" for t, c in COSIM])
def test_cosimulation_reproduces_simulate(traj, law, fmus):
    """Controller FMU (law + ARD) and plant FMU at 1 ms over the paper's whole sine (10 s)
    and quintic: simulate()'s position within 1 um (measured: equal), same seeded sensors."""
    tr = paper_trajectories()[traj]
    rec = cosimulate(fmus("law+ard", law, 3).path, fmus("plant", "plant", 3).path, tr,
                     seed=7)
    r = simulate(tr, law, "ard", seed=7)
    assert np.abs(rec["y"] - r.y).max() <= 1e-6
    assert np.array_equal(rec["u"], r.u)
    assert np.abs(r.y - r.y_ref)[r.t >= 1.0].max() < 1e-3  # and the loop tracks


def test_cosimulation_fmi2(fmus):
    tr = paper_trajectories(quick=True)["quintic"]
    rec = cosimulate(fmus("law+ard", "backstepping", 2).path, fmus("plant", "plant", 2).path,
                     tr, seed=3, duration=2.0)
    r = simulate(tr, "backstepping", "ard", seed=3, duration=2.0)
    assert np.abs(rec["y"] - r.y).max() <= 1e-6


def test_bad_parameter_wrong_step_and_late_set_are_errors(fmus):
    from fmpy.fmi1 import FMICallException

    path = fmus("diff", "ard", 3).path
    with pytest.raises(FMICallException):
        FmuSlave(path, start={"ard.gamma": -1.0})
    sl = FmuSlave(path)
    try:
        with pytest.raises(FMICallException):
            sl.step(0.0, 2e-3)  # the ARD steps by its dt only
        with pytest.raises(FMICallException):
            sl.set({"ard.gamma": 2.0})  # a fixed parameter, after initialisation
        sl.set({"y": 0.1})
        sl.step(0.0, DT)
        assert sl.get(["y_hat"]) == [0.1]
    finally:
        sl.close()


# ---- the CLI ------------------------------------------------------------------------------

def _run(args):
    return CliRunner().invoke(main, ["export-fmu", *args])


def test_cli_writes_the_fmu(tmp_path):
    out = tmp_path / "f"
    res = _run(["--controller", "linear", "--method", "central", "--fmi-version", "2",
                "--out", str(out)])
    assert res.exit_code == 0, res.output
    fmu = out / "ehservo_linear_central.fmu"
    assert validate_fmu(str(fmu)) == []
    assert fmpy.read_model_description(str(fmu)).fmiVersion == "2.0"


@pytest.mark.parametrize("args, flag", [
    (["--method", "nosuch"], "--method"),
    (["--method", "ard", "--dt", "-1"], "--dt"),
    (["--method", "ard", "--dt", "0"], "--dt"),
    (["--method", "ard", "--dt", "nan"], "--dt"),
    (["--controller", "backstepping", "-O", "zz=1"], "--controller"),
    (["--method", "levant"], "--L"),
    (["--plant", "--method", "ard"], "--plant"),
    (["--plant", "-O", "beta=-1"], "--plant"),
    (["--method", "ard", "--fmi-version", "1"], "--fmi-version"),
])
def test_cli_bad_options_exit_2_naming_the_flag(tmp_path, args, flag):
    out = tmp_path / "o"
    res = _run([*args, "--out", str(out)])
    assert res.exit_code == 2, res.output
    assert flag in res.output and "Traceback" not in res.output
    assert not out.exists()


@pytest.mark.parametrize("what", ["file", "fifo", "dangling"])
def test_cli_out_that_is_not_a_folder_exit_2(tmp_path, what):
    out = tmp_path / "x"
    if what == "file":
        out.write_text("keep")
    elif what == "fifo":
        os.mkfifo(out)
    else:
        out.symlink_to(tmp_path / "missing")
    res = _run(["--method", "ard", "--out", str(out)])
    assert res.exit_code == 2, res.output
    assert "--out" in res.output and "Traceback" not in res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x"]
    if what == "file":
        assert out.read_text() == "keep"


def test_cli_existing_fmu_needs_force(tmp_path):
    assert _run(["--method", "central", "--out", str(tmp_path)]).exit_code == 0
    res = _run(["--method", "central", "--out", str(tmp_path)])
    assert res.exit_code == 2 and "--force" in res.output
    assert _run(["--method", "central", "--force", "--out", str(tmp_path)]).exit_code == 0


def test_parameters_reach_the_algorithm(fmus):
    """A start value given to FMPy changes the law as the same option changes the Python
    object (the parameters are wired, not decoration)."""
    X = random_states(5_000, seed=9)
    res = fmus("law", "backstepping", 3)
    t = np.arange(len(X)) * DT
    inp = np.zeros(len(X), dtype=[("time", float)] + [(k, float) for k in LAW_INPUTS])
    inp["time"] = t
    for i, k in enumerate(LAW_INPUTS):
        inp[k] = X[:, i]
    out = fmpy.simulate_fmu(str(res.path), stop_time=(len(X) - 1) * DT, step_size=DT,
                            output_interval=DT, input=inp, output=["u"],
                            start_values={"backstepping.c1": 80.0, "backstepping.beta": 1.1e9})
    law = get_controller("backstepping").build(design_params().replace(beta=1.1e9), c1=80.0)
    ref = python_u(law, X)
    assert np.array_equal(out["u"][1:], ref[:-1])
    assert not np.array_equal(ref, python_u(Backstepping(), X))


def test_law_with_a_restricted_auto_bank_reproduces_simulate(tmp_path, fmus):
    """``simulate(..., "backstepping", "auto")`` runs the bank restricted to its loop-safe
    filters; ``export-fmu --controller backstepping --method auto -M members=...`` with those
    filters and the plant FMU reproduce it (same u, position within 1 um)."""
    tr = paper_trajectories(quick=True)["quintic"]
    r = simulate(tr, "backstepping", "auto", seed=3, duration=2.0)
    note = r.config["auto_bank"]
    members = note.rsplit(": ", 1)[1].strip("()").replace(" ", "")
    assert members == "0,1,2,3,19,20,21,22,23", note
    out = tmp_path / "f"
    res = _run(["--controller", "backstepping", "--method", "auto", "-M",
                f"members={members}", "--out", str(out)])
    assert res.exit_code == 0, res.output
    fmu = out / "ehservo_backstepping_auto.fmu"
    rec = cosimulate(fmu, fmus("plant", "plant", 3).path, tr, seed=3, duration=2.0)
    assert np.array_equal(rec["u"], r.u)
    assert np.abs(rec["y"] - r.y).max() <= 1e-6
    # the whole bank (no members) is another controller: not simulate()'s
    full = export_fmu(tmp_path / "full", controller="backstepping", method="auto")
    rec = cosimulate(full.path, fmus("plant", "plant", 3).path, tr, seed=3, duration=2.0)
    assert not np.array_equal(rec["u"], r.u)

"""The generic registry (ehservo.registry), the one builder per kind (build_differentiator,
build_controller) that every consumer calls, and the compiled loop's kernel table and
dispatcher branches derived from the registries' explicit order."""

import inspect

import numpy as np
import pytest
from click.testing import CliRunner

from ehservo.cli import main
from ehservo.control import (
    Backstepping,
    DesiredCompensation,
    build_controller,
    controller_names,
    design_params,
    get_controller,
)
from ehservo.control.registry import CONTROLLER_ORDER, CONTROLLERS, ControllerInfo
from ehservo.differentiators import (
    ARD,
    CentralDifference,
    Levant,
    build_differentiator,
    compare,
    differentiate,
    get_method,
    method_names,
)
from ehservo.differentiators.registry import METHOD_ORDER, METHODS, MethodInfo
from ehservo.export import generate_c
from ehservo.export.api import exportable_methods
from ehservo.registry import Entry, OptionError, Registry
from ehservo.simulation import _kernels, simulate
from ehservo.trajectories import HoldMoveHold

DT = 1e-3
TRAJ = HoldMoveHold(0.01, 0.5, hold_before=0.5, hold_after=0.6)


def test_generic_registry_names_aliases_order_and_hints():
    reg = Registry("gadget", order=("b-one", "a_two"))
    assert reg.order == ("b_one", "a_two") and reg.missing() == ["b_one", "a_two"]
    late = reg.register(Entry("zeta", int))
    reg.register(Entry("a_two", float, aliases=("second",)))
    reg.register(Entry("b_one", str))
    # the explicit order first, then the entries registered at run time
    assert reg.names() == ["b_one", "a_two", "zeta"] and reg.missing() == []
    assert reg.get("Second") is reg.get("A-Two") and reg.get("zeta") is late
    assert "SECOND" in reg and "nothing" not in reg and 3 not in reg
    with pytest.raises(ValueError, match=r"unknown gadget 'a_tow'; did you mean 'a_two'\?"
                                         r" \(choose from \['b_one', 'a_two', 'zeta'\]\)"):
        reg.get("a_tow")
    with pytest.raises(ValueError, match="gadget name 'second' is already registered"):
        reg.register(Entry("third", bool, aliases=("second",)))
    assert "third" not in reg  # nothing entered
    with pytest.raises(ValueError, match="must be normalised"):
        reg.register(Entry("Fourth", bool))
    with pytest.raises(TypeError, match="gadget name must be a str"):
        reg.get(5)
    assert reg.find("x").name == "b_one" and reg.find(2.0).name == "a_two"
    assert reg.find(True).name == "zeta" and reg.find(None) is None  # bool: a base class
    saved = reg.snapshot()
    assert reg.unregister("second").name == "a_two" and "second" not in reg
    reg.restore(saved)
    assert reg.names() == ["b_one", "a_two", "zeta"]


def test_both_registries_are_instances_with_one_explicit_order():
    assert isinstance(METHODS, Registry) and isinstance(CONTROLLERS, Registry)
    assert METHODS.missing() == [] and CONTROLLERS.missing() == []
    assert method_names() == list(METHOD_ORDER)
    assert controller_names() == list(CONTROLLER_ORDER)
    assert all(isinstance(e, MethodInfo) for e in METHODS)
    assert all(isinstance(e, ControllerInfo) for e in CONTROLLERS)


@pytest.mark.parametrize("registry, table, dispatcher", [
    (METHODS, _kernels.LOOP_DIFF_KERNELS, _kernels.diff_step),
    (CONTROLLERS, _kernels.LOOP_CTRL_KERNELS, _kernels.control_u),
])
def test_kernel_table_and_branches_come_from_the_registry(registry, table, dispatcher):
    """The table is the built-in entries' kernels in the explicit order; each entry's code is
    its kernel's index; the generated dispatcher's branch i calls table[i] (every kernel
    once, none numbered by hand)."""
    kernels = [registry.get(n).loop_kind for n in registry.order]
    assert table == tuple(k for k in kernels if k is not None)
    for name in registry.names(loop=True):
        info = registry.get(name)
        assert table[_kernels.loop_code(info)] is info.loop_kind
    src = _kernels.DISPATCH_SOURCES[dispatcher.py_func.__name__]
    glob = dispatcher.py_func.__globals__
    called = [glob[f"_k{i}"] for i in range(len(table))]
    assert called == list(table) and f"_k{len(table)}" not in glob
    for i in range(len(table) - (registry is CONTROLLERS)):  # the last law is the else
        assert f"kind == {i}:" in src
    assert src.count("kind ==") == len(table) - (registry is CONTROLLERS)
    for i, k in enumerate(table):  # each call passes the arguments the kernel names
        args = ", ".join(inspect.signature(k.py_func).parameters)
        assert f"_k{i}({args})" in src


def test_build_differentiator_names_and_objects():
    d = build_differentiator("Classic", dt=DT, order=1)
    assert isinstance(d, CentralDifference) and d.order == 1
    assert isinstance(build_differentiator("levant", dt=DT, order=None, L=5.0), Levant)
    ard = ARD(DT)
    assert build_differentiator(ard, dt=DT) is ard
    assert build_differentiator(ard) is ard  # dt and order checked only when given
    with pytest.raises(ValueError, match="not both"):
        build_differentiator(ard, dt=DT, K0=2.0)
    with pytest.raises(ValueError, match="differs from dt"):
        build_differentiator(ard, dt=2e-3)
    with pytest.raises(ValueError, match="up to order 1; order 2 is needed"):
        build_differentiator(CentralDifference(DT, order=1), order=2)
    with pytest.raises(OptionError, match=r"method 'kalman'.*options: q, r, model_order"):
        build_differentiator("kalman", dt=DT)
    with pytest.raises(TypeError, match="dt"):
        build_differentiator("ard")
    with pytest.raises(TypeError, match="method name or a Differentiator"):
        build_differentiator(3.0, dt=DT)
    x = np.sin(np.arange(500) * DT)
    np.testing.assert_array_equal(differentiate(x, DT, ARD(DT)), differentiate(x, DT, "ard"))


def test_build_controller_names_and_objects():
    law = build_controller("backstepping", c1=40.0)
    assert isinstance(law, Backstepping) and law.c1 == 40.0
    model = design_params().replace(M=20.0)
    assert build_controller("desired-compensation", model=model).model == model
    dc = DesiredCompensation()
    assert build_controller(dc) is dc
    with pytest.raises(OptionError, match=r"unknown backstepping option\(s\) \['c9'\]"):
        build_controller("backstepping", c9=1.0)
    with pytest.raises(ValueError, match="not both"):
        build_controller(dc, c1=3.0)
    with pytest.raises(ValueError, match="unknown controller"):
        build_controller(object())
    with pytest.raises(TypeError, match="BenchParams"):
        build_controller("linear", model=5)


def test_simulate_takes_objects():
    """The library API takes objects; names are the convenience, resolved to the same."""
    a = simulate(TRAJ, controller=DesiredCompensation(), differentiator=ARD(dt=DT),
                 duration=1.5)
    b = simulate(TRAJ, controller="desired_compensation", differentiator="ard", duration=1.5)
    np.testing.assert_array_equal(a.y, b.y)
    np.testing.assert_array_equal(a.u, b.u)
    assert a.config["controller"] == b.config["controller"]
    with pytest.raises(ValueError, match="not both"):
        simulate(TRAJ, "linear", ARD(DT), differentiator_options={"K0": 2.0})
    with pytest.raises(ValueError, match="not both"):
        simulate(TRAJ, Backstepping(), "ard", controller_options={"c1": 3.0})


class Backward(CentralDifference):
    """Backward difference of order 1 (a toy registered at run time)."""

    def __init__(self, dt, order=1, gain=1.0):
        super().__init__(dt, order=1)
        self.gain = gain


def test_entry_registered_through_the_generic_registry_reaches_every_consumer(
        method_registry, controller_registry, tmp_path):
    info = METHODS.register(MethodInfo("backward_toy", Backward, aliases=("bt",), max_order=1,
                                       options=("gain",), summary="backward difference"))
    assert method_names()[-1] == "backward_toy" and get_method("BT") is info
    x = 2.0 * np.arange(1000) * DT
    np.testing.assert_allclose(differentiate(x, DT, "bt", order=1)[2:, 1], 2.0)
    assert isinstance(build_differentiator("backward_toy", dt=DT, order=1, gain=2.0), Backward)
    assert "backward_toy" in [r.name for r in compare(x, DT, ["bt", "central"], order=1).runs]
    # the CLI's choices read the registry at parse time
    assert "backward_toy" in CliRunner().invoke(main, ["diff", "--help"]).output
    assert "backward_toy" not in CliRunner().invoke(main, ["run", "--help"]).output
    # no compiled kernel: refused by simulate, naming it; no C template: refused by export
    with pytest.raises(ValueError, match="'backward_toy' has no compiled closed-loop kernel"):
        simulate(TRAJ, "linear", "backward_toy", duration=1.5)
    with pytest.raises(ValueError, match="'backward_toy' has no C template"):
        generate_c(method="backward_toy")
    # an entry that carries an emitter is exported by it (here central's template)
    METHODS.register(MethodInfo("central_again", type("C2", (CentralDifference,), {}),
                                max_order=2, c_emitter=get_method("central").c_emitter))
    assert "central_again" in exportable_methods()
    assert "EHSERVO_CENTRAL_N_OUT 3" in generate_c(method="central_again").files()[
        "ehservo_central.h"]
    # a controller entered the same way is offered to the loop and runs there
    lin = get_controller("linear")
    CONTROLLERS.register(ControllerInfo("linear_toy", lin.cls, loop_kind=lin.loop_kind,
                                        options=lin.options, builder=lin.builder))
    assert "linear_toy" in CliRunner().invoke(main, ["run", "--help"]).output
    a = simulate(TRAJ, "linear_toy", "central", duration=1.5)
    b = simulate(TRAJ, "linear", "central", duration=1.5)
    np.testing.assert_array_equal(a.u, b.u)
    assert a.config["controller"]["law"] == "linear_toy"

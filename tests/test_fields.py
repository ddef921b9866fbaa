"""One declaration per settings field (ehservo.fields.quantity): every field of the settings
dataclasses has a unit and a description, the validation reads its bounds and names the field,
the docs site shows the unit, the C export's comments carry it, and the kernels' parameter
indices are the positions in PARAM_NAMES."""

from __future__ import annotations

import dataclasses
import importlib.util
import math
from pathlib import Path

import pytest

from ehservo.control import (
    AdaptiveRobust,
    Backstepping,
    DesiredCompensation,
    LinearStateFeedback,
    Servo,
)
from ehservo.differentiators import ARDParams, AutoKalmanParams
from ehservo.fields import bounds_text, describe, field_info, field_unit, settings_fields
from ehservo.plant import BenchParams, SensorParams
from ehservo.plant import params as params_module
from ehservo.simulation import SimulationResult

SETTINGS = (BenchParams, SensorParams, ARDParams, AutoKalmanParams, Backstepping,
            DesiredCompensation, AdaptiveRobust, LinearStateFeedback, Servo)
DOCS = Path(__file__).resolve().parent.parent / "docs"
#: a valid instance of each class (LinearStateFeedback has no defaults for its gains)
MAKE = {LinearStateFeedback: lambda **kw: LinearStateFeedback(
    **{"K_y": 1.0, "K_v": 0.0, "K_a": 0.0, **kw})}


def _make(cls, **kw):
    return MAKE.get(cls, cls)(**kw)


@pytest.mark.parametrize("cls", SETTINGS, ids=lambda c: c.__name__)
def test_every_field_declares_unit_and_doc(cls):
    declared = {i.name: i for i in settings_fields(cls)}
    for f in dataclasses.fields(cls):
        assert f.name in declared, f"{cls.__name__}.{f.name} is not declared with quantity()"
        info = declared[f.name]
        assert info.doc and "\n" not in info.doc, f"{cls.__name__}.{f.name}: no one-line doc"
        numeric = info.choices is None and f.name != "model"
        if numeric:  # a physical quantity or a ratio: a unit, "-" when dimensionless
            assert info.unit, f"{cls.__name__}.{f.name} has no unit"


def test_units_named_by_the_schema_contract():
    assert field_unit(BenchParams, "beta") == "Pa"
    assert field_unit(BenchParams(), "V_D") == "m^3"
    assert field_unit(SensorParams, "y_noise") == "m"
    assert field_unit(ARDParams, "tau_m") == "s"
    assert field_unit(BenchParams, "no_such_field") is None
    assert SimulationResult.UNITS["a_hat"] == "m/s^2"


def _outside(info):
    """A value just outside the declared bounds (None if the field has none)."""
    if info.bounds is None:
        return None
    lo, hi = info.bounds
    if lo is not None:
        return lo if info.strict in ("low", "both") else lo - 1.0
    return hi if info.strict in ("high", "both") else hi + 1.0


CASES = [(cls, i.name, _outside(i)) for cls in SETTINGS for i in settings_fields(cls)
         if _outside(i) is not None and i.name not in ("rates",)]


@pytest.mark.parametrize("cls, name, bad", CASES,
                         ids=[f"{c.__name__}.{n}" for c, n, _ in CASES])
def test_bound_violation_names_the_field(cls, name, bad):
    with pytest.raises(ValueError, match=rf"\b{cls.__name__}\.{name}\b.*must be"):
        _make(cls, **{name: bad})


@pytest.mark.parametrize("cls", SETTINGS, ids=lambda c: c.__name__)
def test_nan_and_strings_are_refused_naming_the_field(cls):
    info = next(i for i in settings_fields(cls) if i.unit not in (None,) and i.choices is None
                and not isinstance(getattr(_make(cls), i.name), tuple))
    for bad in (math.nan, "1.0", True):
        with pytest.raises(ValueError, match=rf"{cls.__name__}\.{info.name}\b"):
            _make(cls, **{info.name: bad})


def test_choices_and_integers():
    with pytest.raises(ValueError, match=r"SensorParams\.noise must be 'uniform' or 'gaussian'"):
        SensorParams(noise="pink")
    with pytest.raises(ValueError, match=r"ARDParams\.n_run must be an integer >= 2"):
        ARDParams(n_run=2.5)
    with pytest.raises(ValueError, match=r"ARDParams\.rates\[1\] must be >= 0"):
        ARDParams(rates=(1.0, -1.0, 1.0))
    assert ARDParams(n_run=3.0).n_run == 3.0  # a whole float is a whole number


def test_describe_puts_unit_and_range_after_the_name():
    info = field_info(BenchParams, "M")
    assert describe(info) == "moving mass [kg], > 0; paper Table 1"
    assert bounds_text(field_info(ARDParams, "rho")) == "in (0, 1)"
    assert bounds_text(field_info(SensorParams, "adc_bits")) == "in [1, 52]"
    assert bounds_text(field_info(BenchParams, "hysteresis")) == "in [0, 0.5]"


def test_param_indices_are_param_names_positions():
    for i, name in enumerate(params_module.PARAM_NAMES):
        assert getattr(params_module, params_module.index_name(name)) == i
        assert params_module.PARAM_INDEX[name] == i
    # the short names the kernels use
    assert params_module.I_BETA == params_module.PARAM_NAMES.index("beta")
    assert params_module.I_NV == params_module.PARAM_NAMES.index("n_valves")
    assert params_module.I_AR == params_module.PARAM_NAMES.index("area_ratio")
    names = [params_module.index_name(n) for n in params_module.PARAM_NAMES]
    assert len(set(names)) == len(names)


def test_recorded_series_declared_once():
    from ehservo.simulation._kernels import REC_COLUMNS, R

    assert REC_COLUMNS == ("y", "v", "a", "p1", "p2", "y_meas", "p1_meas", "p2_meas",
                           "y_hat", "v_hat", "a_hat", "u")
    assert [int(R[n]) for n in REC_COLUMNS] == list(range(len(REC_COLUMNS)))
    for name in REC_COLUMNS + ("t", "y_ref", "jerk_ref"):
        assert field_info(SimulationResult, name).unit == SimulationResult.UNITS[name]


def _griffe_extension():
    spec = importlib.util.spec_from_file_location("griffe_rst", DOCS / "griffe_rst.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_docs_site_shows_each_field_with_its_unit():
    """The docs build's griffe extension gives every declared field its description and unit
    (what the API pages render, tested here without building the site)."""
    griffe = pytest.importorskip("griffe")
    ext = _griffe_extension()
    loader = griffe.GriffeLoader(extensions=griffe.load_extensions(ext.FieldMetadata()),
                                 search_paths=[str(DOCS.parent / "src")])
    mod = loader.load("ehservo.plant.params")
    beta = mod["BenchParams"].members["beta"]
    assert "[Pa]" in beta.docstring.value and "bulk modulus" in beta.docstring.value
    assert str(beta.value) == repr(BenchParams().beta)  # the true default, not quantity(...)
    ard = loader.load("ehservo.differentiators.ard")["ARDParams"]
    for info in settings_fields(ARDParams):
        assert ard.members[info.name].docstring.value.startswith(describe(info))


def test_c_export_comments_read_the_declarations():
    from ehservo.export import generate_c

    mod = generate_c(controller="backstepping")
    assert f"/* {describe(field_info(BenchParams, 'beta'))} */" in mod.header
    assert f"/* {describe(field_info(Backstepping, 'c1'))} */" in mod.header


@pytest.mark.parametrize("cls", SETTINGS + (SimulationResult,), ids=lambda c: c.__name__)
def test_help_lists_every_field_with_its_unit(cls):
    """help() shows the declarations too (document_fields writes the Attributes section)."""
    doc = cls.__doc__
    assert "Attributes\n----------" in doc
    for info in settings_fields(cls):
        assert f"\n{info.name} : " in doc and f"    {describe(info)}\n" in doc

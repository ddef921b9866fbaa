"""Units in a sweep's outputs: each Parquet column carries its SI unit in the schema's field
metadata, read from one declaration (settings fields, [trajectory] options, metrics), and
the figures label their axes from it."""

import dataclasses
import types

import pyarrow.parquet as pq
import pytest
from sweep_specs import short_spec

from ehservo import fields as fields_mod
from ehservo.control.backstepping import Backstepping
from ehservo.differentiators.ard import ARDParams
from ehservo.fields import field_unit
from ehservo.plant import BenchParams, SensorParams
from ehservo.simulation.metrics import METRIC_NAMES, METRIC_UNITS
from ehservo.sweep import load_results, load_spec, run_sweep
from ehservo.sweep import summary as summary_mod
from ehservo.sweep.schema import column_units, part_schema, schema_units
from ehservo.sweep.summary import axis_label

#: two cheap runs: backstepping + ARD on the short quintic
TINY = short_spec(sweep={"runs": 2, "controller": "backstepping"},
                  controller={"c1": {"uniform": [90.0, 110.0]}},
                  differentiator={"K0": {"choice": [1.5, 2.0]}})


def _declare(monkeypatch, cls, name, unit):
    """Declare ``unit`` on field ``name`` of dataclass ``cls`` for one test (the metadata
    :func:`ehservo.fields.quantity` writes; the per-class cache of declarations is swapped
    for the test so the change is seen and undone after)."""
    f = cls.__dataclass_fields__[name]
    monkeypatch.setattr(f, "metadata", types.MappingProxyType(
        {**f.metadata, "unit": unit, "doc": f"test: {name}", "bounds": None}))
    monkeypatch.setattr(fields_mod, "_DECLARED", {})
    assert field_unit(cls, name) == unit


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    out = tmp_path_factory.mktemp("units")
    df = run_sweep(TINY, out=out, workers=1)
    return df, out, sorted((out / "runs").glob("part-*.parquet"))


def test_every_metric_declares_a_unit_or_is_a_flag():
    assert tuple(METRIC_UNITS) == METRIC_NAMES
    flags = {k for k, u in METRIC_UNITS.items() if u is None}
    assert flags == {"diverged", "estimator_fault"}
    assert METRIC_UNITS["max_abs_error_m"] == "m"
    assert METRIC_UNITS["u_total_variation_per_s"] == "1/s"
    assert METRIC_UNITS["acc_rms_error"] == "m/s^2"


def test_part_files_carry_the_metric_and_trajectory_units(swept):
    _, _, parts = swept
    assert parts
    for f in parts:
        schema = pq.read_schema(f)
        for m in METRIC_NAMES:
            md = schema.field(m).metadata
            if METRIC_UNITS[m] is None:
                assert not md or b"unit" not in md
            else:
                assert md[b"unit"] == METRIC_UNITS[m].encode(), m
        assert schema.field("trajectory.hold_before").metadata[b"unit"] == b"s"
        assert schema.field("duration").metadata[b"unit"] == b"s"
        for name in ("run", "seed", "controller", "status", "error", "delay"):
            assert not schema.field(name).metadata  # names, indices, flags: no unit


def test_parameter_columns_carry_their_fields_declared_unit(swept):
    """Whatever the dataclasses declare today: the schema says the same, and nothing for a
    field without a unit (no guess)."""
    _, _, parts = swept
    got = schema_units(pq.read_schema(parts[0]))
    for col, cls in (("plant.beta", BenchParams), ("plant.F_C", BenchParams),
                     ("sensors.y_noise", SensorParams)):
        assert got.get(col) == field_unit(cls, col.split(".", 1)[1]), col


def test_a_declared_field_unit_reaches_the_schema():
    """Each swept settings field's own declaration (ehservo.fields.quantity) is what the
    schema carries: plant, sensors, the law's gains and the differentiator's settings."""
    schema = part_schema(load_spec(TINY))
    for col, cls in (("plant.beta", BenchParams), ("sensors.y_noise", SensorParams),
                     ("controller.c1", Backstepping), ("differentiator.K0", ARDParams)):
        unit = field_unit(cls, col.split(".", 1)[1])
        assert unit, f"{cls.__name__} declares no unit for {col}"
        assert schema.field(col).metadata[b"unit"] == unit.encode(), col
    assert schema.field("sensors.y_noise").metadata[b"unit"] == b"m"


def test_plant_beta_is_in_pascal_from_bench_params_own_metadata(swept):
    """The issue's own check: BenchParams declares beta in Pa and the part file says so."""
    _, _, parts = swept
    md = pq.read_schema(parts[0]).field("plant.beta").metadata or {}
    assert md.get(b"unit") == b"Pa", "BenchParams.beta declares no unit (fields.quantity)"


def test_frames_carry_the_schemas_units(swept):
    df, out, parts = swept
    units = schema_units(pq.read_schema(parts[0]))
    assert df.attrs["units"] == units == column_units(load_spec(TINY))
    assert load_results(out).attrs["units"] == units


def test_axis_labels_come_from_the_unit():
    assert axis_label("plant.beta", "Pa") == ("plant.beta [Pa]", 1.0)
    assert axis_label("max_abs_error_m", "m") == ("max_abs_error [mm]", 1e3)
    assert axis_label("max_abs_error_m", "m", name="max |y - y_d|") == ("max |y - y_d| [mm]",
                                                                         1e3)
    assert axis_label("u_total_variation_per_s", "1/s")[0] == "u_total_variation_per_s [1/s]"
    assert axis_label("plant.M", None) == ("plant.M", 1.0)  # no unit declared: no "[SI]"


def test_figures_label_their_axes_from_the_schema(swept, monkeypatch, tmp_path):
    df, out, _ = swept
    labels = {}
    save = summary_mod._save

    def record(fig, path, written):
        ax = fig.axes[0]
        labels[path.name] = (ax.get_xlabel(), ax.get_ylabel())
        save(fig, path, written)

    monkeypatch.setattr(summary_mod, "_save", record)
    units = dict(df.attrs["units"], **{"plant.beta": "Pa"})
    df = df.copy()
    df.attrs = {}  # write_summary reads the units from out's part files
    summary_mod.write_summary(df, out)
    assert labels["hist_max_abs_error_m.png"][0] == "max_abs_error [mm]"
    assert labels["max_abs_error_vs_plant.F_C.png"][1] == "max |y - y_d| [mm]"
    summary_mod.write_figures(df, tmp_path / "f", units)
    assert labels["max_abs_error_vs_plant.beta.png"][0] == "plant.beta [Pa]"
    assert not any("[SI]" in x or "[SI]" in y for x, y in labels.values())
    f_c = field_unit(BenchParams, "F_C")
    assert labels["max_abs_error_vs_plant.F_C.png"][0] == (f"plant.F_C [{f_c}]" if f_c
                                                            else "plant.F_C")


def test_option_units_from_the_class_or_the_settings_it_takes():
    from ehservo.fields import quantity
    from ehservo.sweep.schema import _settings_class_unit

    @dataclasses.dataclass(frozen=True)
    class _Settings:
        k: float = quantity(1.0, unit="N", doc="a test gain")
        j: float = 2.0

    class _Method:
        def __init__(self, dt: float, params: _Settings | None = None, **overrides):
            pass

    assert _settings_class_unit(_Settings, "k") == "N"
    assert _settings_class_unit(_Settings, "j") is None  # declares nothing
    assert _settings_class_unit(_Method, "k") == "N"  # through the settings it takes
    assert _settings_class_unit(_Method, "missing") is None


def test_an_option_with_two_units_across_laws_gets_none(monkeypatch):
    from ehservo.control.desired_compensation import DesiredCompensation

    _declare(monkeypatch, Backstepping, "c1", "1/s")
    _declare(monkeypatch, DesiredCompensation, "c1", "rad/s")
    spec = load_spec(short_spec(sweep={"controller": ["backstepping", "desired_compensation"]},
                                controller={"c1": 100.0}))
    assert "controller.c1" not in column_units(spec)
    _declare(monkeypatch, DesiredCompensation, "c1", "1/s")
    assert column_units(spec)["controller.c1"] == "1/s"


def test_summary_names_each_metrics_unit_and_the_cli_shows_it(swept):
    from rich.console import Console

    from ehservo.cli.sweep import print_summary
    from ehservo.sweep.summary import SUMMARY_METRICS, summary_table

    tab = summary_table(swept[0])
    assert dict(zip(tab["metric"], tab["unit"], strict=True)) == {
        m: METRIC_UNITS[m] for m in SUMMARY_METRICS}
    con = Console(record=True, width=400)
    print_summary(con, tab)
    text = con.export_text()
    for head in ("max_abs_error [mm]", "u_total_variation_per_s [1/s]", "vel_rms_error [m/s]"):
        assert head in text, text
    assert "┃ unit" not in text  # the unit is in the headers, not a column of its own

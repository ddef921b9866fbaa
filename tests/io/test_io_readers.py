"""ehservo.io.read_signal / load_signal: formats, column selection, value and time checks."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from ehservo import differentiate
from ehservo.io import SignalFileError, load_signal, read_signal, write_columns

REPO = Path(__file__).resolve().parents[2]
SHARED = REPO / ".." / "shared" / "data" / "actuator"
SHARED_LOG = SHARED / "Act_1__Base_000_104_512_9-11-2019-8-56-09_AM.txt"
FIXTURE = REPO / "examples" / "data" / "actuator_act1_base_first600.txt"


def write(tmp_path, text, name="data.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def ramp_csv(n=10, dt=1e-3, sep=","):
    lines = [f"t{sep}x{sep}note"]
    lines += [f"{k * dt:.6f}{sep}{2.0 * k}{sep}row {k}" for k in range(n)]
    return "\n".join(lines) + "\n"


# --- formats ---------------------------------------------------------------------------------
def test_csv_with_time_column(tmp_path):
    t, x = read_signal(write(tmp_path, ramp_csv()), "x", time_column="t")
    np.testing.assert_allclose(t, np.arange(10) * 1e-3)
    np.testing.assert_allclose(x, 2.0 * np.arange(10))


@pytest.mark.parametrize("sep", ["\t", ";", "|"])
def test_delimiter_is_sniffed(tmp_path, sep):
    sig = load_signal(write(tmp_path, ramp_csv(sep=sep), "d.txt"), "x", time_column="t")
    assert sig.dt == pytest.approx(1e-3)
    assert sig.columns == ("t", "x", "note")


def test_whitespace_separated_and_explicit_sep(tmp_path):
    p = write(tmp_path, "t   x\n0   1\n1   2\n2   4\n", "w.dat")
    assert read_signal(p, "x", "t")[1].tolist() == [1, 2, 4]
    assert read_signal(p, "x", "t", sep="whitespace")[1].tolist() == [1, 2, 4]
    q = write(tmp_path, "t;x\n0;1,5\n1;2,5\n", "semi.csv")  # decimal commas: ';' must win
    with pytest.raises(SignalFileError, match="not a finite number"):
        read_signal(q, "x", "t", sep=";")
    with pytest.raises(SignalFileError, match="sep must be"):
        read_signal(q, "x", "t", sep="colons")


def test_other_columns_may_hold_anything(tmp_path):
    text = "Time\tAngle\tF_Names\tF_Values\n1\t10\tVar\t1.5\n2\t11\t\t\n3\t13\n4\t16\tx\ty\n"
    t, x = read_signal(write(tmp_path, text, "log.txt"), "Angle", dt=0.01)
    np.testing.assert_allclose(x, [10, 11, 13, 16])
    np.testing.assert_allclose(t, [0, 0.01, 0.02, 0.03])


def test_blank_lines_skipped_and_rows_vs_lines(tmp_path):
    p = write(tmp_path, "t,x\n0,1\n\n1,2\n2,oops\n")
    with pytest.raises(SignalFileError, match=r"column 'x', row 3 \(line 5\): 'oops'"):
        read_signal(p, "x", "t")


# --- path and file problems ------------------------------------------------------------------
def test_missing_file_directory_empty(tmp_path):
    with pytest.raises(SignalFileError, match="file not found"):
        read_signal(tmp_path / "nope.csv", "x", dt=1)
    with pytest.raises(SignalFileError, match="is a directory"):
        read_signal(tmp_path, "x", dt=1)
    with pytest.raises(SignalFileError, match="empty"):
        read_signal(write(tmp_path, ""), "x", dt=1)
    with pytest.raises(SignalFileError, match="empty"):
        read_signal(write(tmp_path, "\n\n  \n", "b.csv"), "x", dt=1)
    with pytest.raises(SignalFileError, match="no data rows"):
        read_signal(write(tmp_path, "t,x\n", "h.csv"), "x", dt=1)
    with pytest.raises(SignalFileError, match="UTF-8"):
        (tmp_path / "bin.csv").write_bytes(b"t,x\n\xff\xfe\x00\x01")
        read_signal(tmp_path / "bin.csv", "x", dt=1)


def test_signal_file_error_is_value_error():
    assert issubclass(SignalFileError, ValueError)


@pytest.mark.parametrize(("asked", "suggested"), [("angle", "Angle"), ("Angel", "Angle")])
def test_misspelt_column_lists_columns_and_suggests(tmp_path, asked, suggested):
    p = write(tmp_path, "Time,Angle,PG_1\n1,2,3\n2,3,4\n")
    with pytest.raises(SignalFileError) as err:
        read_signal(p, asked, dt=1e-3)
    msg = str(err.value)
    assert f"no column {asked!r}" in msg and f"Did you mean {suggested!r}" in msg
    assert "'Time', 'Angle', 'PG_1'" in msg and str(p) in msg


def test_duplicate_column_refused(tmp_path):
    with pytest.raises(SignalFileError, match="appears 2 times"):
        read_signal(write(tmp_path, "t,x,x\n0,1,2\n1,2,3\n"), "x", "t")


# --- values ----------------------------------------------------------------------------------
@pytest.mark.parametrize("bad", ["abc", "inf", "1.2.3"])
def test_non_numeric_names_row_line_column(tmp_path, bad):
    p = write(tmp_path, f"t,x\n0,1\n1,{bad}\n2,3\n")
    with pytest.raises(SignalFileError, match=rf"column 'x', row 2 \(line 3\): '{bad}'"):
        read_signal(p, "x", "t")


def test_empty_and_nan_cells_refused_by_default(tmp_path):
    p = write(tmp_path, "t,x\n0,1\n1,\n2,NaN\n3,4\n4,5\n5,\n")
    with pytest.raises(SignalFileError) as err:
        read_signal(p, "x", "t")
    msg = str(err.value)
    assert "3 empty or NaN cell(s)" in msg
    assert "rows 2-3 (lines 3-4)" in msg and "row 6 (line 7)" in msg
    assert "missing='fill'" in msg and "missing='drop'" in msg and "--" not in msg


def test_fill_interpolates_linearly_in_time(tmp_path):
    p = write(tmp_path, "t,x\n0,0\n1,\n2,\n3,6\n4,8\n5,\n")
    sig = load_signal(p, "x", "t", missing="fill")
    np.testing.assert_allclose(sig.x, [0, 2, 4, 6, 8, 8])  # end held at the last valid value
    assert sig.filled_rows == (2, 3, 6)


def test_fill_missing_time(tmp_path):
    p = write(tmp_path, "t,x\n,0\n0.1,1\n,2\n0.3,3\n,4\n")
    t, _ = read_signal(p, "x", "t", missing="fill")
    np.testing.assert_allclose(t, [0.0, 0.1, 0.2, 0.3, 0.4], atol=1e-12)


def test_drop(tmp_path):
    ends = write(tmp_path, "t,x\n0,\n1,1\n2,2\n3,3\n4,\n")
    sig = load_signal(ends, "x", dt=0.5, missing="drop")
    np.testing.assert_allclose(sig.x, [1, 2, 3])
    np.testing.assert_allclose(sig.t, [0.5, 1.0, 1.5])  # times of the original rows
    assert sig.dropped_rows == (1, 5)
    inner = write(tmp_path, "t,x\n0,0\n1,1\n2,\n3,3\n4,4\n", "inner.csv")
    with pytest.raises(SignalFileError, match=r"gaps.*row 3 \(line 4\).*missing='fill'"):
        read_signal(inner, "x", dt=0.5, missing="drop")
    with pytest.raises(SignalFileError, match="unevenly sampled.*use fill instead of drop"):
        read_signal(inner, "x", "t", missing="drop")


# --- time base -------------------------------------------------------------------------------
def test_time_must_increase(tmp_path):
    p = write(tmp_path, "t,x\n0,0\n1,1\n1,2\n3,3\n")
    with pytest.raises(SignalFileError, match=r"not strictly increasing: row 3 \(line 4\)"):
        read_signal(p, "x", "t")


def test_uneven_sampling_refused_with_largest_deviation(tmp_path):
    times = [0, 1, 2, 3, 4.5, 5.5, 6.5, 7.51]
    text = "t,x\n" + "".join(f"{v},{k}\n" for k, v in enumerate(times))
    with pytest.raises(SignalFileError) as err:
        read_signal(write(tmp_path, text), "x", "t")
    msg = str(err.value)
    assert "unevenly sampled" in msg and "row 5 (line 6)" in msg
    assert "1.5 s against a median step of 1 s" in msg and "50.00%" in msg
    assert "2 step(s) outside it" in msg


def test_jitter_within_tolerance_accepted_and_dt_is_mean_step(tmp_path):
    rng = np.random.default_rng(1)
    t = np.arange(200) * 1e-3 + rng.uniform(-1e-7, 1e-7, 200)
    text = "t,x\n" + "".join(f"{a:.10f},{k}\n" for k, a in enumerate(t))
    p = write(tmp_path, text)
    sig = load_signal(p, "x", "t")
    assert sig.dt == pytest.approx((t[-1] - t[0]) / 199)
    with pytest.raises(SignalFileError, match="unevenly"):
        load_signal(p, "x", "t", rtol=1e-5)


def test_time_scale(tmp_path):
    p = write(tmp_path, "ms,x\n0,0\n2,1\n4,2\n")
    assert load_signal(p, "x", "ms", time_scale=1e-3).dt == pytest.approx(2e-3)


def test_argument_errors(tmp_path):
    p = write(tmp_path, ramp_csv())
    with pytest.raises(ValueError, match="exactly one"):
        read_signal(p, "x")
    with pytest.raises(ValueError, match="exactly one"):
        read_signal(p, "x", "t", dt=1e-3)
    with pytest.raises(ValueError, match="dt"):
        read_signal(p, "x", dt=-1)
    with pytest.raises(ValueError, match="missing"):
        read_signal(p, "x", dt=1, missing="ignore")
    with pytest.raises(ValueError, match="same"):
        read_signal(p, "x", "x")


def test_too_few_samples(tmp_path):
    with pytest.raises(SignalFileError, match="1 usable sample"):
        read_signal(write(tmp_path, "t,x\n0,1\n"), "x", dt=1)
    with pytest.raises(SignalFileError, match="at least 50"):
        load_signal(write(tmp_path, ramp_csv(), "r.csv"), "x", "t", min_samples=50)


# --- Parquet ---------------------------------------------------------------------------------
def test_parquet_without_pyarrow_is_a_clear_error(tmp_path, monkeypatch):
    p = tmp_path / "d.parquet"
    p.write_bytes(b"PAR1 not really")
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    monkeypatch.setitem(sys.modules, "pyarrow.parquet", None)
    with pytest.raises(SignalFileError, match="needs pyarrow"):
        read_signal(p, "x", dt=1)


def test_parquet_round_trip(tmp_path):
    pytest.importorskip("pyarrow")
    p = write_columns(tmp_path / "d.parquet", {"t": np.arange(5) * 0.1, "x": np.arange(5.0)})
    t, x = read_signal(p, "x", "t")
    np.testing.assert_allclose(t, np.arange(5) * 0.1)
    with pytest.raises(SignalFileError, match="Did you mean 'x'"):
        read_signal(p, "X", "t")


# --- real data -------------------------------------------------------------------------------
def test_fixture_and_api_chain():
    t, x = read_signal(FIXTURE, "Angle", dt=1e-3)
    assert x.size == 600 and x[0] == 7377 and np.all(x == np.round(x))
    z = differentiate(x, t[1] - t[0], method="central")
    assert z.shape == (600, 3) and 9e3 < np.median(z[100:400, 1]) < 1.2e4  # counts/s


@pytest.mark.skipif(not SHARED_LOG.exists(), reason="shared actuator logs not available")
def test_shared_log_time_column_is_a_sample_index():
    sig = load_signal(SHARED_LOG, "Angle", time_column="Time", time_scale=1e-3)
    assert sig.x.size == 3000 and sig.dt == pytest.approx(1e-3)
    with pytest.raises(SignalFileError, match=r"'F_Names', row 1 \(line 2\): 'Var_Accel1'"):
        read_signal(SHARED_LOG, "F_Names", dt=1e-3)


def test_rows_without_an_index_array(tmp_path):
    """No row dropped: Signal.rows is ConsecutiveLines (rows[k] == k + 1, no N-element
    array) and reads like the array; after a drop it is the array of kept rows."""
    from ehservo.io._table import ConsecutiveLines

    p = tmp_path / "r.csv"
    p.write_text("t,x\n" + "".join(f"{k * 1e-3:.3f},{k % 5}\n" for k in range(20)))
    rows = load_signal(p, "x", "t").rows
    assert isinstance(rows, ConsecutiveLines) and len(rows) == 20 and rows.shape == (20,)
    want = np.arange(1, 21)
    assert np.array_equal(np.asarray(rows), want)
    assert rows[0] == 1 and rows[-1] == 20 and np.array_equal(rows[2:5], want[2:5])
    assert np.array_equal(rows[np.array([0, 7])], [1, 8])
    assert np.array_equal(rows[want % 2 == 0], want[want % 2 == 0])
    assert np.isin(rows, [3, 4]).sum() == 2
    p.write_text("t,x\n0,\n0.001,1\n0.002,2\n0.003,3\n")
    sig = load_signal(p, "x", "t", missing="drop")
    assert isinstance(sig.rows, np.ndarray) and np.array_equal(sig.rows, [2, 3, 4])


def test_fast_reader_missing_cells_over_many_batches_match_the_strict_reader(
        tmp_path, monkeypatch):
    """Nulls are read from the Arrow validity bitmaps (not to_numpy): over many small parse
    blocks (batch offsets) the fast path gives the strict reader's numbers and missing cells,
    and imports no pandas."""
    from ehservo.io import _fast, _table

    monkeypatch.setattr(_fast, "_BLOCK", 1 << 10)
    rng = np.random.default_rng(5)
    n = 3000
    x = rng.standard_normal(n)
    miss = rng.random(n) < 0.05
    cells = ["" if m else ("NaN" if k % 11 == 0 else repr(float(v)))
             for k, (v, m) in enumerate(zip(x, miss, strict=True))]
    p = tmp_path / "m.csv"
    p.write_text("time,pos,note\n" + "".join(f"{k * 1e-3:.3f},{c},z\n"
                                            for k, c in enumerate(cells)))
    fast = _table.read_columns(p, ["time", "pos"])
    assert isinstance(fast.cells["pos"], np.ndarray)  # the fast path was taken
    strict = _table._read_text_strict(p, ["time", "pos"], None)
    for name in ("time", "pos"):
        a, ma = _table.parse_numeric(fast, name)
        b, mb = _table.parse_numeric(strict, name)
        assert np.array_equal(ma, mb) and np.array_equal(a[~ma], b[~mb])
    assert _table.parse_numeric(fast, "pos")[1].sum() == np.sum(miss | (np.arange(n) % 11 == 0))


def test_reading_and_writing_csv_import_no_pandas(tmp_path):
    import subprocess

    p = tmp_path / "a.csv"
    p.write_text("t,x\n" + "".join(f"{k * 1e-3:.3f},{k % 7}\n" for k in range(50)))
    code = ("import sys; from ehservo.io import load_signal, write_columns; "
            f"s = load_signal({str(p)!r}, 'x', 't'); "
            f"write_columns({str(tmp_path / 'o.csv')!r}, {{'t': s.t, 'x': s.x}}); "
            "print('pandas' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"


def test_parquet_numeric_columns_chunk_by_chunk(tmp_path):
    """Float, int, float32 and decimal columns over several row groups (chunks), with nulls
    and NaN: read one column at a time into float64 arrays, NaN for the missing cells."""
    import decimal

    pa = pytest.importorskip("pyarrow")
    pq = pytest.importorskip("pyarrow.parquet")
    n = 50
    x = np.sin(np.arange(n) / 7.0)
    miss = np.zeros(n, dtype=bool)
    miss[[3, 17, 40]] = True
    table = pa.table({
        "t": pa.array(np.arange(n) * 1e-3),
        "x": pa.array([None if m else float(v) for v, m in zip(x, miss, strict=True)]),
        "i": pa.array([None if m else k for k, m in enumerate(miss)], type=pa.int32()),
        "f": pa.array(x.astype(np.float32)),
        "d": pa.array([decimal.Decimal(f"{v:.3f}") for v in x], type=pa.decimal128(6, 3)),
    })
    p = tmp_path / "c.parquet"
    pq.write_table(table, p, row_group_size=16)
    assert pq.read_table(p).column("x").num_chunks > 1
    sig = load_signal(p, "x", "t", missing="fill")
    assert sig.filled_rows == (4, 18, 41)
    assert np.array_equal(sig.x[~miss], x[~miss])
    ints = load_signal(p, "i", "t", missing="fill")
    assert ints.filled_rows == (4, 18, 41) and np.array_equal(ints.x, np.arange(float(n)))
    assert np.array_equal(load_signal(p, "f", "t").x, x.astype(np.float32).astype(float))
    assert np.allclose(load_signal(p, "d", "t").x, np.round(x, 3), rtol=0, atol=1e-12)

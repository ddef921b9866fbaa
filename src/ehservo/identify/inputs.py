"""The inputs of :func:`ehservo.identify.fit`: the log's columns and what is known of the bench,
checked (each error names the column or key and what was wrong)."""

from __future__ import annotations

from dataclasses import fields

import numpy as np

from ..plant import BenchParams

__all__ = ["LOG_COLUMNS", "check_against", "known_params", "read_log"]

#: the log's columns: time [s], valve input [-], position [m], pressures [Pa]
LOG_COLUMNS = ("t", "u", "y", "p1", "p2")


def read_log(log):
    """The five columns of ``log`` (by key or attribute) as float arrays, and the median
    time step [s]; raises ValueError naming the column on a missing, non-finite, short,
    constant or unevenly timed one."""
    out = {}
    for name in LOG_COLUMNS:
        try:
            val = log[name]
        except (KeyError, IndexError, TypeError):
            val = getattr(log, name, None)
        if val is None:
            raise ValueError(f"log has no column {name!r} (needs {list(LOG_COLUMNS)})")
        a = np.asarray(val, dtype=np.float64)
        if a.ndim != 1:
            raise ValueError(f"log column {name!r} must be 1-D, got shape {a.shape}")
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise ValueError(f"log column {name!r} has non-finite values (first at row "
                             f"{bad[0]})")
        out[name] = a
    n = out["t"].size
    for name, a in out.items():
        if a.size != n:
            raise ValueError(f"log column {name!r} has {a.size} rows, column 't' {n}")
    if n < 2000:
        raise ValueError(f"log has {n} rows; identification needs at least 2000 (2 s at 1 kHz)")
    step = np.diff(out["t"])
    if np.any(step <= 0):
        k = int(np.flatnonzero(step <= 0)[0]) + 1
        raise ValueError(f"log column 't' must be strictly increasing (row {k})")
    dt = float(np.median(step))
    if np.max(np.abs(step - dt)) > 1e-3 * dt:
        raise ValueError("log column 't' must be evenly spaced (within 0.1 % of its median "
                         "step)")
    for name in ("u", "y", "p1", "p2"):
        if np.ptp(out[name]) == 0.0:
            raise ValueError(f"log column {name!r} is constant: nothing to identify from it")
    return out, dt


def check_against(d, kn):
    """The log in the bench's units and convention: the position within the stroke (from
    mid-stroke, as ``BenchParams``), the valve input within twice the rated one, each
    pressure's median between the plant's floor
    ``p_min`` and the supply ``pP`` (absolute Pa). A log from one end of the stroke, in mm or
    in bar would otherwise be fitted into a nonsense bench."""
    half = 0.5 * kn.l
    peak = float(np.max(np.abs(d["y"])))
    if peak > half + 0.01 * kn.l:
        raise ValueError(f"log column 'y' reaches |y| = {peak:.4g} m, beyond the stroke "
                         f"(+-{half:.4g} m from mid-stroke, known l = {kn.l:g} m): the "
                         "position must be in m from mid-stroke (not from one end, not in mm)")
    u_peak = float(np.max(np.abs(d["u"])))
    if u_peak > 2.0:  # the valve saturates at +-1 (rated): twice that is another unit
        raise ValueError(f"log column 'u' reaches |u| = {u_peak:.4g}: the valve input must "
                         "be a fraction of the rated input (+-1 = rated, the model saturates "
                         "there), not %, mA or V")
    for name in ("p1", "p2"):
        med = float(np.median(d[name]))
        if not kn.p_min <= med <= kn.pP:
            raise ValueError(f"log column {name!r} has a median of {med:.4g}, outside "
                             f"[{kn.p_min:g}, {kn.pP:g}] Pa (known p_min .. pP): the "
                             "pressures must be absolute, in Pa (not bar, not gauge)")


def known_params(known):
    """``known`` (BenchParams, dict of its fields or None) as a BenchParams."""
    if known is None:
        return BenchParams()
    if isinstance(known, BenchParams):
        return known
    if isinstance(known, dict):
        names = {f.name for f in fields(BenchParams)}
        bad = sorted(set(known) - names)
        if bad:
            raise ValueError(f"known has unknown key(s) {bad} (BenchParams fields)")
        return BenchParams(**known)
    raise ValueError(f"known must be a BenchParams, a dict of its fields or None, got "
                     f"{type(known).__name__}")


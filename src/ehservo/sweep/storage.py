"""Storage and resume of a sweep's results folder.

``DIR/runs/part-FIRST-LAST.parquet`` holds one finished batch (temp file, then rename: an
interrupted sweep leaves only complete files); the spec and the package version are in every
file's metadata and in ``DIR/spec.json``; each column's SI unit is in its field's metadata
(:mod:`ehservo.sweep.schema`). A different spec on the same DIR is refused unless
``force=True`` (which deletes the old results).

Integrity: one sweep at a time writes into DIR (an exclusive ``fcntl`` lock on
``DIR/.lock``, held for the whole sweep); every part file read is checked against the spec
stored with it, and a part of another spec (or an unreadable one) is refused, or deleted
with ``force``; deletion removes only what is inside DIR (a ``runs`` symlink is removed, not
followed) and checks that it is gone.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import shutil
import stat
from pathlib import Path

from ..io.atomic import OutputPathError, atomic_file, write_text_atomic
from ._base import SpecError
from .schema import part_schema, schema_units
from .spec import SweepSpec

__all__ = ["RUN_LAYOUT", "SweepExistsError", "SweepPartError", "check_out_dir",
           "load_results", "read_units"]

_META_SPEC = b"ehservo.spec"
_META_VERSION = b"ehservo.version"


class SweepExistsError(SpecError):
    """DIR holds results of a different spec (use force=True / --force to replace them), or
    another sweep is writing into it."""


class SweepPartError(SweepExistsError):
    """A part file of DIR/runs is unreadable or was written by another spec (named)."""


def _write_part(rows, spec: SweepSpec, folder: Path) -> Path:
    """Write one finished batch, ``rows`` (dicts, as :func:`ehservo.sweep.worker.run_one`
    returns them), to ``folder/part-FIRST-LAST.parquet`` atomically, sorted by run.

    The Arrow table is built from the rows column by column with the part schema's types
    (no pandas frame per batch: the client process runs this while the workers compute);
    NaN in a float column is stored as null, as pandas' conversion stores it, and read back
    as NaN.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    from .. import __version__

    schema = getattr(spec, "_part_schema", None)
    if schema is None:
        schema = spec._part_schema = part_schema(spec)
    rows = sorted(rows, key=lambda r: r["run"])
    arrays = [pa.array([r.get(f.name) for r in rows], type=f.type, from_pandas=True)
              for f in schema]
    table = pa.Table.from_arrays(arrays, schema=schema)
    meta = dict(table.schema.metadata or {})
    meta[_META_SPEC] = spec.canonical().encode()
    meta[_META_VERSION] = __version__.encode()
    table = table.replace_schema_metadata(meta)
    name = f"part-{int(rows[0]['run']):07d}-{int(rows[-1]['run']):07d}.parquet"
    path = folder / name
    with atomic_file(path, force=True, what="sweep batch") as tmp:
        pq.write_table(table, tmp)
    return path


def _write_text(path: Path, text: str):
    write_text_atomic(path, text, force=True, what="sweep spec")


def load_results(out, spec=None) -> object:
    """All finished runs of a sweep folder as one DataFrame.

    Parameters
    ----------
    out : str or pathlib.Path
        The sweep's results folder (the ``out`` of :func:`ehservo.sweep.run_sweep`, ``--out`` of
        ``ehservo sweep``); its ``runs/part-*.parquet`` files are read.
    spec : SweepSpec or None
        The spec every part file must hold in its metadata (default: the one of
        ``out/spec.json``).

    Returns
    -------
    pandas.DataFrame
        The rows of every complete part file, sorted by ``run`` (columns as
        :func:`ehservo.sweep.run_sweep` returns); empty when there is none.
        ``attrs["units"]``: column -> SI unit (:func:`read_units`).

    Raises
    ------
    SweepPartError
        Naming a part file that is unreadable or holds another spec than ``spec`` (or
        ``out/spec.json``), or when ``out/spec.json`` is missing or unreadable.
    """
    import pandas as pd
    import pyarrow.parquet as pq

    out = Path(out)
    files = sorted(Path(out, "runs").glob("part-*.parquet"))
    if not files:
        return pd.DataFrame()
    stored = _read_spec_json(out)[0] if spec is None else json.loads(spec.canonical())
    frames = []
    for f in files:
        _check_part(f, stored)
        try:
            frames.append(pq.read_table(f).to_pandas())
        except (OSError, ValueError) as exc:  # pyarrow's ArrowInvalid is a ValueError
            raise SweepPartError(f"{f}: unreadable part file ({exc})") from None
    df = pd.concat(frames, ignore_index=True)
    df = df.sort_values("run").drop_duplicates("run").reset_index(drop=True)
    df.attrs["units"] = read_units(out)
    return df


def read_units(out) -> dict:
    """Column name -> SI unit of a sweep folder's rows, from a part file's schema.

    Parameters
    ----------
    out : str or pathlib.Path
        The sweep's results folder.

    Returns
    -------
    dict
        The columns whose field metadata carries a unit (empty without a readable part).
    """
    import pyarrow.parquet as pq

    for f in sorted(Path(out, "runs").glob("part-*.parquet")):
        try:
            units = schema_units(pq.read_schema(f))
        except (OSError, ValueError):  # unreadable: the next one
            continue
        if units:  # a part written before the units were: the next one
            return units
    return {}


#: numbering of runs in a results folder (spec.json "layout"): 2 since a [controller.NAME]
#: grid varies only NAME's combinations (SweepSpec._expand), 3 since repeated axis values
#: are merged (ehservo.sweep.validate.merge_repeats); 1 (absent) before
RUN_LAYOUT = 3
#: largest spec.json read [bytes]
_MAX_SPEC_JSON = 16 * 1024 * 1024


def _read_regular(path: Path, limit: int) -> bytes:
    """The bytes of the regular file ``path`` (not a FIFO, device or symlink: OSError
    without blocking), at most ``limit`` (else OSError)."""
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOFOLLOW)
    with os.fdopen(fd, "rb") as fh:
        if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):
            raise OSError(errno.EINVAL, "not a regular file")
        data = fh.read(limit + 1)
    if len(data) > limit:
        raise OSError(errno.EFBIG, f"larger than {limit} bytes")
    return data


def _read_spec_json(out: Path):
    """(stored spec dict, layout) of ``out/spec.json``; SweepPartError when it is missing,
    not a regular file or not the JSON a sweep writes."""
    f = out / "spec.json"
    try:
        doc = json.loads(_read_regular(f, _MAX_SPEC_JSON))
    except FileNotFoundError:
        raise SweepPartError(f"{f}: missing; the part files cannot be checked") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise SweepPartError(f"{f}: unreadable ({exc})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("spec"), dict):
        raise SweepPartError(f"{f}: not a sweep's spec.json (no 'spec' table)")
    return doc["spec"], doc.get("layout", 1)


def _part_spec(f: Path):
    """The canonical spec stored in part file ``f``'s metadata (a dict); SweepPartError for
    a part that is not a readable Parquet file of a sweep."""
    import pyarrow.parquet as pq

    try:
        if not stat.S_ISREG(os.lstat(f).st_mode):
            raise OSError(errno.EINVAL, "not a regular file")
        meta = pq.read_schema(f).metadata or {}
        return json.loads(meta[_META_SPEC])
    except KeyError:
        raise SweepPartError(f"{f}: a Parquet file without the sweep's spec in its metadata; "
                             "not a part of this sweep") from None
    except (OSError, ValueError) as exc:  # ArrowInvalid is a ValueError
        raise SweepPartError(f"{f}: unreadable part file ({exc})") from None


def _check_part(f: Path, stored: dict):
    """SweepPartError unless part ``f`` holds the spec ``stored`` (both read with today's
    defaults)."""
    held = _part_spec(f)
    if held == stored:
        return
    try:
        same = SweepSpec(held).canonical() == SweepSpec(stored).canonical()
    except SpecError:
        same = False
    if not same:
        raise SweepPartError(f"{f}: written by another spec than the folder's spec.json (two "
                             "sweeps wrote into one folder?); move it away, or use --force "
                             "(force=True) to delete the part files and start again")


def _remove_inside(out: Path, path: Path):
    """Delete ``path`` (a file, folder or symlink inside ``out``) without following a
    symlink, and check that it is gone (OutputPathError naming it otherwise)."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return
    if Path(os.path.abspath(path)).parent != Path(os.path.abspath(out)) and \
            Path(os.path.abspath(path)).parent.parent != Path(os.path.abspath(out)):
        raise OutputPathError(f"{path}: outside {out}; not deleted")
    try:
        if stat.S_ISDIR(st.st_mode):  # a real folder (lstat): rmtree does not follow links
            shutil.rmtree(path)
        else:  # a file, FIFO or symlink: the entry itself, never its target
            os.unlink(path)
    except OSError as exc:
        raise OutputPathError(f"{path}: cannot delete it ({exc.strerror or exc}); nothing "
                              "was run") from None
    if os.path.lexists(path):
        raise OutputPathError(f"{path}: still there after deleting it; nothing was run")


@contextlib.contextmanager
def _folder_lock(out: Path):
    """Hold an exclusive lock on ``out/.lock`` (SweepExistsError when another sweep or tuning
    holds it); released when the process ends, whatever the way."""
    out.mkdir(parents=True, exist_ok=True)
    lock = out / ".lock"
    try:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK, 0o644)
    except OSError as exc:
        raise OutputPathError(f"{lock}: cannot open the folder's lock ({exc.strerror or exc})"
                              ) from None
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise OutputPathError(f"{lock}: not a regular file")
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise SweepExistsError(f"{out}: another ehservo sweep is writing into this folder "
                                   "(it holds .lock); wait for it or use another folder"
                                   ) from None
        yield
    finally:
        os.close(fd)


def _same_spec(stored, spec: SweepSpec) -> bool:
    """Whether ``stored`` (the spec saved in spec.json, a dict) is ``spec``, both read with
    today's defaults (a spec saved before a default was written in still matches)."""
    if not isinstance(stored, dict):
        return False
    sw = stored.get("sweep")
    if isinstance(sw, dict) and "metrics_from" not in sw and spec.metrics_from != 1.0:
        return False  # written when the window always started at 1 s
    try:
        return SweepSpec(stored).canonical() == spec.canonical()
    except SpecError:
        return False


def check_out_dir(out) -> Path:
    """Check that ``out`` can be a results folder (of a sweep or a tuning) and return it.

    A sweep writes into the folder (it is not replaced), so the current folder is allowed,
    unlike :func:`ehservo.io.atomic.check_output_dir`.

    Parameters
    ----------
    out : str or Path
        The folder; missing is fine (it is created).

    Returns
    -------
    Path
        ``out`` as a Path.

    Raises
    ------
    OutputPathError
        ``out`` exists and is not a folder (a file, a FIFO, ...), or is a dangling symlink.
    """
    out = Path(out)
    if out.is_symlink() and not out.exists():
        raise OutputPathError(f"{out}: dangling symlink; not following it")
    if out.exists() and not out.is_dir():
        raise OutputPathError(f"{out}: exists and is not a folder")
    return out


def _prepare_dir(spec: SweepSpec, out: Path, force: bool):
    """Check ``out`` against ``spec`` (the caller holds the folder's lock), delete what
    ``force`` allows, write spec.json; returns ``out/runs``. Raises before deleting anything
    when the folder cannot be used."""
    runs_dir = out / "runs"
    spec_file = out / "spec.json"
    check_out_dir(out)
    wipe, why = False, ""
    if os.path.lexists(spec_file):
        try:
            stored, layout = _read_spec_json(out)
        except SweepPartError as exc:
            wipe, why = True, f"an unreadable spec.json ({exc})"
        else:
            if not _same_spec(stored, spec):
                wipe, why = True, "a different spec"
            elif layout < (3 if spec.merged else 2 if spec.pruned else 1):
                wipe, why = True, ("an older ehservo, which numbered the runs of this spec "
                                   "differently")
    elif os.path.lexists(runs_dir) and (runs_dir.is_symlink() or any(
            runs_dir.glob("part-*.parquet"))):
        wipe, why = True, "results without a spec.json"
    if not wipe and runs_dir.is_symlink():
        wipe, why = True, f"a {runs_dir} that is a symlink (not followed)"
    if not wipe and runs_dir.is_dir():
        for f in sorted(runs_dir.glob("part-*.parquet")):
            try:
                _check_part(f, json.loads(spec.canonical()))
            except SweepPartError as exc:
                if not force:
                    raise
                _remove_inside(out, f)
                del exc
    if wipe:
        if not force:
            raise SweepExistsError(
                f"{out} holds {why}; use another folder, or --force (force=True) to delete "
                "them and start again")
        _remove_inside(out, runs_dir)
        if os.path.lexists(spec_file) and not stat.S_ISREG(os.lstat(spec_file).st_mode):
            _remove_inside(out, spec_file)  # a FIFO or symlink: removed, not written through
    runs_dir.mkdir(parents=True, exist_ok=True)
    from .. import __version__

    _write_text(spec_file, json.dumps({"spec": json.loads(spec.canonical()),
                                       "layout": RUN_LAYOUT, "ehservo_version": __version__},
                                      indent=2) + "\n")
    for stale in runs_dir.glob(".part-*.tmp*"):  # left by a killed (not interrupted) run
        stale.unlink()
    return runs_dir

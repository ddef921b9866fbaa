"""Safe outputs: write a file or a whole output folder atomically, never clobbering what it
should not.

Two building blocks, meant to be reused by every command that writes results:

:func:`atomic_file` (and its shorthands :func:`write_text_atomic`, :func:`write_bytes_atomic`)
    one output file. The content goes to a temporary sibling, is flushed to disk (fsync) and
    renamed over the target in one step, so a reader sees the old file or the new one, never
    a half-written one; a failure (full disk, exception, Ctrl-C) removes the temporary file
    and leaves the old file as it was. Only a *regular file* (or a new path) is ever
    replaced: a FIFO, device node, socket or directory is refused even with ``force``; a
    symlink is followed to the regular file it names (that file is replaced, the link stays)
    and refused if it dangles or names anything else. A new file gets the mode the umask
    gives (``0o666 & ~umask``, as ``open()`` would); a file replaced with ``force`` keeps its
    mode.

:func:`atomic_output_dir`
    a folder holding one output *set* (e.g. ``metrics.json`` + ``timeseries.csv`` +
    ``run.png``). Everything is written into a temporary sibling folder, which is then
    renamed into place; the previous folder (if any) is moved aside first and deleted after.
    An interrupted or failed command leaves the previous complete set, or nothing -- never a
    mix of new and old files. Entries of the old folder that are not part of the set (e.g. a
    ``run/`` subfolder inside ``results/``) are carried over into the new folder unchanged.

Both raise :class:`OutputPathError` (a :class:`~ehservo.io.SignalFileError`, so a
``ValueError``) for an unusable target, with a message naming the path and the argument
(``what``). OS errors while writing (``OSError``: full disk, permissions) propagate unchanged
after the clean-up.

Examples
--------
>>> from ehservo.io.atomic import atomic_file, atomic_output_dir
>>> with atomic_file("out.csv", force=True) as tmp:          # doctest: +SKIP
...     np.savetxt(tmp, data, delimiter=",")
>>> with atomic_output_dir("results/run", members=("metrics.json",)) as d:  # doctest: +SKIP
...     (d / "metrics.json").write_text("{}")
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import stat
import tempfile
import threading
from collections.abc import Iterable, Iterator
from pathlib import Path

from .errors import SignalFileError

__all__ = [
    "OutputPathError",
    "atomic_file",
    "atomic_output_dir",
    "check_output_dir",
    "check_output_file",
    "current_umask",
    "sigint_held",
    "write_bytes_atomic",
    "write_text_atomic",
]


class OutputPathError(SignalFileError):
    """An output path cannot be written safely (not a regular file, exists without ``force``,
    dangling symlink, missing parent folder, ...). The message names the path."""


def current_umask() -> int:
    """The process's umask (read from ``/proc/self/status`` where available, else by setting
    and restoring it)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    old = os.umask(0o022)
    os.umask(old)
    return old


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a regular file"


def check_output_file(path, *, force: bool = False, what: str = "output") -> Path:
    """Check that ``path`` may be written as an output file and return the file to write.

    Parameters
    ----------
    path : str or Path
        Output file. A symlink is followed: the returned path is the regular file it names.
    force : bool
        Allow replacing an existing regular file (never anything else).
    what : str
        Name of the output in messages, e.g. ``"--out"`` or ``"plot"``.

    Returns
    -------
    Path
        The path to replace (``path`` itself, or the symlink's target).

    Raises
    ------
    OutputPathError
        Empty path; the path (or a symlink's target) is a directory, FIFO, device, socket or
        other non-regular file; a dangling symlink; an existing file without ``force``; a
        parent folder that does not exist.
    """
    if path is None or str(path) == "":
        raise OutputPathError(f"{what}: empty path; give a file name")
    path = Path(path)
    target = path
    if path.is_symlink():
        real = Path(os.path.realpath(path))
        if not real.exists():
            raise OutputPathError(
                f"{what} path {path} is a symlink to {real}, which does not exist; not "
                "following a dangling symlink (remove it or give another name)")
        target = real
    try:
        st = os.stat(target)
    except FileNotFoundError:
        st = None
    if st is not None:
        if not stat.S_ISREG(st.st_mode):
            via = f" (via the symlink {path})" if target != path else ""
            raise OutputPathError(
                f"{what} path {target}{via} is {_kind(st.st_mode)}; only a regular file "
                "can be replaced (not even with force=True)")
        if not force:
            raise OutputPathError(
                f"{what} file {path} already exists; not overwriting it (use "
                "force=True)")
    parent = target.parent
    if not parent.is_dir():
        kind = "is not a directory" if parent.exists() else "does not exist"
        raise OutputPathError(f"{what} path {path}: directory {parent} {kind}")
    return target


def _fsync_path(p: Path, *, directory: bool = False) -> None:
    flags = os.O_RDONLY | (getattr(os, "O_DIRECTORY", 0) if directory else 0)
    try:
        fd = os.open(p, flags)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:  # some filesystems refuse fsync on directories
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_file(path, *, force: bool = False, what: str = "output") -> Iterator[Path]:
    """Context manager: yield a temporary path beside ``path``; on a clean exit it is flushed
    to disk and renamed onto ``path`` (see :func:`check_output_file` for what may be replaced).

    Parameters
    ----------
    path : str or Path
        Output file.
    force : bool
        Replace an existing regular file (its permission bits are kept).
    what : str
        Name of the output in messages.

    Yields
    ------
    Path
        Write the content there (by name: ``np.savetxt``, ``fig.savefig``, ``open(...)``).
        The temporary file already exists (empty) and keeps ``path``'s suffix, so writers
        that pick the format by suffix work.

    Raises
    ------
    OutputPathError
        See :func:`check_output_file`.
    OSError
        When writing or renaming fails (full disk, ...); the temporary file is removed and
        ``path`` is untouched.
    """
    target = check_output_file(path, force=force, what=what)
    try:
        mode = stat.S_IMODE(os.stat(target).st_mode)
    except FileNotFoundError:
        mode = 0o666 & ~current_umask()
    tmp = None
    try:
        with sigint_held():  # no Ctrl-C between creating the file and owning its clean-up
            fd, name = tempfile.mkstemp(prefix=f".{target.name}.",
                                        suffix=f".tmp{target.suffix}", dir=target.parent)
            os.close(fd)
            tmp = Path(name)
        yield tmp
        os.chmod(tmp, mode)
        _fsync_path(tmp)
        os.replace(tmp, target)
        _fsync_path(target.parent, directory=True)
    except BaseException:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
        raise


def write_bytes_atomic(path, data: bytes, *, force: bool = False, what: str = "output") -> Path:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_file`); return the file written."""
    with atomic_file(path, force=force, what=what) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text_atomic(path, text: str, *, force: bool = False, what: str = "output",
                      encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_file`); return the file
    written."""
    return write_bytes_atomic(path, text.encode(encoding), force=force, what=what)


# --- whole output folders --------------------------------------------------------------------


def check_output_dir(path, *, what: str = "path") -> Path:
    """Check that ``path`` may hold an output set and return the folder to (re)create.

    Parameters
    ----------
    path : str or Path
        Output folder (created with its parents if missing). A symlink to a folder is
        followed.
    what : str
        Name of the argument in messages.

    Returns
    -------
    Path
        The absolute folder path to replace.

    Raises
    ------
    OutputPathError
        Empty path; an existing non-folder; a dangling symlink; the current folder or one of
        its ancestors (replacing it would pull the ground from under the process).
    """
    if path is None or str(path).strip() == "":
        raise OutputPathError(f"{what}: empty path; give a folder name")
    p = Path(path)
    if p.is_symlink() and not p.exists():
        raise OutputPathError(f"{what} {p}: dangling symlink; not following it")
    real = Path(os.path.realpath(p))
    if real.exists() and not real.is_dir():
        raise OutputPathError(f"{what} {p}: exists and is not a folder")
    cwd = Path(os.path.realpath(os.getcwd()))
    if real == cwd or real in cwd.parents:
        raise OutputPathError(
            f"{what} {p}: is the current folder or one of its parents; give a subfolder "
            "(the output set replaces the whole folder)")
    for anc in real.parents:
        if anc.exists() and not anc.is_dir():
            raise OutputPathError(f"{what} {p}: cannot write there ({anc} exists and is not "
                                  "a folder)")
    return real


@contextlib.contextmanager
def sigint_held():
    """Hold Ctrl-C (SIGINT) over a few statements that must not be split: creating a
    temporary file or folder and entering the ``try`` that removes it. A SIGINT arriving
    meanwhile is delivered when the block ends, once per signal received, to the handler
    that was installed: with Python's default handler (``KeyboardInterrupt``) or any handler
    that raises, inside the caller's clean-up, so it is never lost and never leaves a
    temporary behind (it did, about 1 time in 20, from inside ``tempfile.mkstemp``); with
    ``SIG_DFL`` the process ends as it would have; ``SIG_IGN`` drops it. Nothing is held off
    the main thread, or when the installed handler is not Python's (``signal.getsignal``
    gives None: it could not be put back)."""
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is None):
        yield
        return
    held = []
    old = signal.signal(signal.SIGINT, lambda signum, frame: held.append(frame))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
        for frame in held:
            if callable(old):
                old(signal.SIGINT, frame)
            elif old == signal.SIG_DFL:
                os.kill(os.getpid(), signal.SIGINT)


@contextlib.contextmanager
def _sigint_deferred():
    """Ignore Ctrl-C (SIGINT) during the few renames that commit a finished output set (the
    work is done by then: the command completes)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, lambda *a: None)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def _fsync_tree(root: Path) -> None:
    for dirpath, _dirs, files in os.walk(root):
        for f in files:
            _fsync_path(Path(dirpath) / f)
        _fsync_path(Path(dirpath), directory=True)


def _commit_dir(tmp: Path, target: Path, members: set[str]) -> None:
    """Rename ``tmp`` onto ``target``, carrying over the old folder's foreign entries."""
    if not target.exists():
        os.rename(tmp, target)
        return
    mode = stat.S_IMODE(os.stat(target).st_mode)
    moved = []
    old = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".old", dir=target.parent))
    os.rmdir(old)
    try:
        for entry in os.listdir(target):
            if entry in members or (tmp / entry).exists() or os.path.lexists(tmp / entry):
                continue
            os.rename(target / entry, tmp / entry)
            moved.append(entry)
        os.chmod(tmp, mode)
        os.rename(target, old)
        try:
            os.rename(tmp, target)
        except BaseException:
            os.rename(old, target)
            raise
    except BaseException:
        for entry in moved:  # put the foreign entries back
            with contextlib.suppress(OSError):
                os.rename(tmp / entry, target / entry)
        raise
    shutil.rmtree(old, ignore_errors=True)


@contextlib.contextmanager
def atomic_output_dir(path, *, members: Iterable[str], what: str = "path"
                      ) -> Iterator[Path]:
    """Context manager: yield a temporary sibling folder of ``path`` to write an output set
    into; on a clean exit it replaces ``path`` in one rename.

    Parameters
    ----------
    path : str or Path
        Output folder; created (with its parents) if missing, replaced if present.
    members : iterable of str
        Names of the entries that make up the output set (files or subfolders directly in
        the folder). The old folder's entries with these names are dropped; its other
        entries are carried over into the new folder untouched.
    what : str
        Name of the argument in messages.

    Yields
    ------
    Path
        The temporary folder (mode from the umask; an existing folder's mode is kept). Write
        the set there with plain file operations.

    Raises
    ------
    OutputPathError
        See :func:`check_output_dir`.
    OSError, KeyboardInterrupt, any exception of the body
        The temporary folder is removed and ``path`` is left as it was (the previous complete
        output set, or nothing). Ctrl-C during the final renames (work already done) is ignored.
    """
    target = check_output_dir(path, what=what)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = None
    try:
        with sigint_held():  # no Ctrl-C between creating the folder and owning its clean-up
            tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp",
                                        dir=target.parent))
        os.chmod(tmp, 0o777 & ~current_umask())
        yield tmp
        _fsync_tree(tmp)
        with _sigint_deferred():
            _commit_dir(tmp, target, set(members))
        _fsync_path(target.parent, directory=True)
    except BaseException:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
        raise

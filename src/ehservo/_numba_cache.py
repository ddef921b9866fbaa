"""Keep numba's on-disk cache of the package's kernels consistent with their sources.

numba (``@njit(cache=True)``) keys each cached function on the modification time and size of
the one file that defines it. A compiled function that calls kernels of other files (the
closed loop of :mod:`ehservo.simulation._kernels` calls the laws, the differentiators and the
plant) is therefore NOT recompiled when only a callee's file changes: after a ``git pull``,
a merge or an edit in a source checkout, the loop would run the old law. A pip upgrade
rewrites every file and is not affected.

:func:`ensure_fresh` (called when :mod:`ehservo` is imported) fingerprints the package's
Python sources (SHA-256 over their paths and contents, a few milliseconds) and, when the
fingerprint differs from the one recorded beside the cache, deletes the package's cached
kernels (``__pycache__/*.nbi`` and ``*.nbc`` under the package) before numba can load any,
then records the new fingerprint: any source change recompiles every kernel once. Where the
package folder is not writable (an installed copy), numba keeps its cache elsewhere and this
does nothing.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

__all__ = ["ensure_fresh", "source_fingerprint"]

#: where the fingerprint of the sources the cached kernels were compiled from is kept
STAMP = Path("__pycache__") / "ehservo-numba-sources.sha256"
_CACHE_SUFFIXES = (".nbi", ".nbc")


def source_fingerprint(root: Path) -> str:
    """SHA-256 (hex) of every ``.py`` file under ``root``: relative paths and contents."""
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root).as_posix()
        if "__pycache__" in rel:
            continue
        h.update(rel.encode() + b"\0")
        h.update(path.read_bytes() + b"\0")
    return h.hexdigest()


def _cache_files(root: Path):
    for cache_dir in root.rglob("__pycache__"):
        for f in cache_dir.iterdir():
            if f.suffix in _CACHE_SUFFIXES:
                yield f


def ensure_fresh(root: Path | None = None) -> bool:
    """Delete the cached kernels under ``root`` if its sources changed since they were cached.

    Parameters
    ----------
    root : pathlib.Path, optional
        The package folder (default: this package's).

    Returns
    -------
    bool
        True when cached kernels were deleted (the next call of each kernel recompiles it).
    """
    root = Path(__file__).resolve().parent if root is None else Path(root)
    stamp = root / STAMP
    try:
        fingerprint = source_fingerprint(root)
        if stamp.is_file() and stamp.read_text().strip() == fingerprint:
            return False
        if not os.access(root, os.W_OK):
            return False
        deleted = False
        for f in _cache_files(root):
            try:
                f.unlink()
                deleted = True
            except FileNotFoundError:  # another process cleaned it first
                pass
        stamp.parent.mkdir(exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=stamp.parent, prefix=".stamp-")
        try:
            with os.fdopen(fd, "w") as fh:
                fh.write(fingerprint + "\n")
            os.replace(tmp, stamp)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
        return deleted
    except OSError:  # a read-only or vanishing tree: leave numba's own behaviour
        return False

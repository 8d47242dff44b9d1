"""Point numba's on-disk cache at a folder keyed by the package's source hash.

numba invalidates a cached function only when *its own* file changes, not when a compiled
function it calls (in another module) does; a stale cache then runs old code silently.
Keying the cache folder by a hash of every source file of the package that uses numba makes
any edit of compiled code start a fresh cache.  ``NUMBA_CACHE_DIR``, when set, is used as the parent folder.  Must run before
any ``@numba.njit`` of the package is decorated (it is imported first by ``semiactive``).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path


def source_hash() -> str:
    """SHA-256 (first 16 hex digits) over the package's ``.py`` files that use numba.

    Files without compiled code (CLI, reports, ...) do not affect compiled code, so editing
    them keeps the cache.
    """
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for p in sorted(root.rglob("*.py")):
        text = p.read_bytes()
        if b"numba" not in text or p.name == "_numba_cache.py":
            continue
        h.update(str(p.relative_to(root)).encode())
        h.update(text)
    return h.hexdigest()[:16]


def configure() -> Path | None:
    """Point numba's cache at ``<base>/semiactive-<hash>``; returns the folder.

    Cheap and import-free when numba is not loaded yet: the folder goes into the
    ``NUMBA_CACHE_DIR`` environment variable, which numba reads when it is first imported
    (lazily, by the first compiled module a command uses).  The user's own
    ``NUMBA_CACHE_DIR`` is kept as the base in ``SEMIACTIVE_NUMBA_BASE`` so child processes
    resolve the same folder.
    """
    import sys

    base = os.environ.get("SEMIACTIVE_NUMBA_BASE") or os.environ.get("NUMBA_CACHE_DIR")
    if not base:
        xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
        base = str(Path(xdg) / "semiactive" / "numba")
    folder = Path(base) / f"semiactive-{source_hash()}"
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None  # unwritable: numba falls back to its own locators
    os.environ["SEMIACTIVE_NUMBA_BASE"] = base
    os.environ["NUMBA_CACHE_DIR"] = str(folder)
    if "numba" in sys.modules:  # already imported: its config has read the environment
        sys.modules["numba"].config.CACHE_DIR = str(folder)
    return folder


def cache_is_warm(folder: Path | None = None) -> bool:
    """Whether the cache folder of this source version holds compiled kernels."""
    folder = folder or CACHE_DIR
    return folder is not None and any(folder.rglob("*.nbi"))


CACHE_DIR = configure()

"""Provenance of results: which source made them, with which full specification.

Every saved run records :func:`source_hash` beside its full specification (duration
included).  A saved run is reused only when both match (:func:`same_provenance`).

* :func:`source_hash` is ``pkg:<digest>``, a SHA-256 over the package's files (sources and
  the data files it ships, such as tuned controller TOMLs): the identity of the code that
  made a result.  It is the same for a git checkout, an editable install and an installed
  wheel of the same sources, so a sweep resumed from another install mode of the same code
  reuses its runs; any edit, committed or not, changes it.
* :func:`source_version` is the human-readable version recorded beside it:
  ``git:<commit>`` for a clean package tree, ``git:<commit>+dirty.<digest>`` when files of
  the package differ from the commit, or ``installed:<version>`` outside a checkout.

:func:`content_hash` is the same digest as :func:`source_hash`; a Dask worker compares it
with the client's to refuse running different code under the client's name.
"""

from __future__ import annotations

import functools
import hashlib
import json
import subprocess
from pathlib import Path
from typing import Any

from semiactive.base import __version__

__all__ = [
    "content_hash", "package_root", "same_provenance", "source_hash", "source_version",
    "spec_hash",
]  # fmt: skip


def package_root() -> Path:
    """Folder of the installed or checked-out ``semiactive`` package."""
    return Path(__file__).resolve().parents[1]  # this module is semiactive/base/provenance.py


@functools.lru_cache(maxsize=1)
def content_hash() -> str:
    """``pkg:`` + SHA-256 (16 hex digits) over the package's files and their paths.

    Every file under the package except byte code and caches (``__pycache__``, ``*.pyc``,
    numba's ``*.nbi``/``*.nbc``): the sources and the data the package ships.
    """
    root = package_root()
    h = hashlib.sha256()
    skip = {".pyc", ".pyo", ".nbi", ".nbc"}
    files = (p for p in root.rglob("*") if p.is_file() and p.suffix not in skip)
    for p in sorted(f for f in files if "__pycache__" not in f.parts):
        h.update(str(p.relative_to(root).as_posix()).encode())
        h.update(b"\0")
        h.update(p.read_bytes())
    return "pkg:" + h.hexdigest()[:16]


def _git(root: Path, *args: str) -> str | None:
    try:
        out = subprocess.run(
            ["git", "-C", str(root), *args], capture_output=True, timeout=20, check=True
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.decode("utf-8", "replace")


def source_hash() -> str:
    """Identity of the source that produces results: ``pkg:<digest16>`` (module docstring)."""
    return content_hash()


@functools.lru_cache(maxsize=1)
def source_version() -> str:
    """Human-readable version of the source (module docstring).

    Returns
    -------
    str
        ``git:<commit12>``, ``git:<commit12>+dirty.<digest8>`` or ``installed:<version>``.
    """
    root = package_root()
    commit = _git(root, "rev-parse", "HEAD")
    # The package must be tracked by that repository (not a venv inside some other checkout).
    tracked = _git(root, "ls-files", "--", "__init__.py")
    if not commit or not tracked or not tracked.strip():
        return f"installed:{__version__}"
    commit = commit.strip()[:12]
    diff = _git(root, "diff", "HEAD", "--", ".") or ""
    untracked = _git(root, "ls-files", "--others", "--exclude-standard", "--", ".") or ""
    if not diff and not untracked.strip():
        return f"git:{commit}"
    h = hashlib.sha256(diff.encode())
    for name in sorted(untracked.split()):
        p = root / name
        if p.is_file():
            h.update(name.encode())
            h.update(p.read_bytes())
    return f"git:{commit}+dirty.{h.hexdigest()[:8]}"


def canonical_json(obj: Any) -> str:
    """JSON with sorted keys and no whitespace: equal specs give equal text."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)


def spec_hash(spec: dict[str, Any], source: str | None = None, n: int = 16) -> str:
    """Hash (``n`` hex digits) of a full run specification and the source hash."""
    src = source_hash() if source is None else source
    return hashlib.sha256((canonical_json(spec) + "|" + src).encode()).hexdigest()[:n]


def same_provenance(meta: dict[str, Any], spec: dict[str, Any], source: str | None = None) -> bool:
    """True when saved metadata holds exactly ``spec`` made by the current source."""
    src = source_hash() if source is None else source
    return meta.get("study_run") == spec and meta.get("source_hash") == src

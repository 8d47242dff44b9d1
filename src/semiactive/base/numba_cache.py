"""Point numba's on-disk cache at a folder keyed by the source of everything compiled code uses.

numba invalidates a cached function only when *its own* file changes, not when a module it
depends on does: a compiled function it calls in another file, or a constant it reads, such
as a named layout (``semiactive.base.layout``), the measurement layout
(``control/measurements.py``), the kinds table (``control/kinds.py``) or an exception class
(``base/errors.py``); all of them are frozen into the machine code.  A stale cache then runs old
code silently.  The cache folder is therefore keyed by a hash over every module a kernel can
depend on:

* roots: the package's modules that define compiled code (an ``@njit``/``@jit``/``@cfunc``,
  ``numba.njit(...)``, an ``@intrinsic``, an ``@overload`` or a numba ``typeof_impl``);
* and, transitively, every package module they import (absolute or relative imports,
  module level or inside functions, and ``"semiactive.x.y:name"`` strings such as the step
  paths of the kinds table), with the ``__init__.py`` of every package on the way (importing
  a module runs them).

Why the import closure rather than "files that mention numba" (the old rule, which missed
``control/measurements.py``) or "every file": compiled code can only read Python objects
that its module can reach through imports, so the closure is exactly the set whose edits can
change machine code, while edits of pure front ends (CLI, study reports, plotting) that no
compiled module imports keep the cache warm.  The scan is textual (regular expressions, a
few milliseconds at import), so it errs on the side of including a module.

``NUMBA_CACHE_DIR``, when set, is used as the parent folder.  Must run before any
``@numba.njit`` of the package is decorated (it is imported first by ``semiactive``).
"""

from __future__ import annotations

import hashlib
import os
import re
import sys
from pathlib import Path

_PACKAGE = "semiactive"
_SELF = Path(__file__).resolve()
_ROOT = _SELF.parents[1]  # the package folder (this module is semiactive/base/numba_cache.py)
_COMPILED = re.compile(
    rb"@(?:numba\.)?(?:njit|jit|cfunc|vectorize|guvectorize|intrinsic|overload\w*)\b"
    rb"|\bnumba\.(?:njit|jit|cfunc)\(|\btypeof_impl\b"
)
_IMPORT = re.compile(
    rb"^[ \t]*(?:from[ \t]+(\.+[\w.]*|" + _PACKAGE.encode() + rb"\b[\w.]*)[ \t]+import[ \t]+"
    rb"(\([^)]*\)|[^\n#]+)|import[ \t]+(" + _PACKAGE.encode() + rb"\b[\w.]*))",
    re.M,
)
_STRING_PATH = re.compile(rb"[\"'](" + _PACKAGE.encode() + rb"(?:\.\w+)+)[:\"']")


def _module_file(root: Path, name: str) -> Path | None:
    parts = name.split(".")[1:]  # drop the package name
    base = root.joinpath(*parts) if parts else root
    if base.with_suffix(".py").is_file() and parts:
        return base.with_suffix(".py")
    if (base / "__init__.py").is_file():
        return base / "__init__.py"
    return None


def _module_name(root: Path, path: Path) -> str:
    rel = path.relative_to(root).with_suffix("")
    parts = [p for p in rel.parts if p != "__init__"]
    return ".".join([_PACKAGE, *parts])


def _imports(root: Path, path: Path, text: bytes) -> set[str]:
    """Package modules named by the imports and module-path strings of one file."""
    here = _module_name(root, path)
    package = here if path.name == "__init__.py" else here.rpartition(".")[0]
    out: set[str] = set()
    for m in _IMPORT.finditer(text):
        src, names, plain = m.group(1), m.group(2), m.group(3)
        if plain is not None:
            out.add(plain.decode())
            continue
        mod = src.decode()
        if mod.startswith("."):
            dots = len(mod) - len(mod.lstrip("."))
            base = package.split(".")
            base = base[: len(base) - (dots - 1)] if dots > 1 else base
            rest = mod[dots:]
            mod = ".".join(base + ([rest] if rest else []))
        out.add(mod)
        for n in names.decode().strip("()").replace("\n", " ").split(","):
            n = n.strip().split(" as ")[0].strip()
            if n and n != "*":
                out.add(f"{mod}.{n}")  # a submodule, if one of that name exists
    out.update(s.decode() for s in _STRING_PATH.findall(text))
    return out


def _is_self(root: Path, path: Path) -> bool:
    """Whether ``path`` is this module's file in the package folder ``root``."""
    return path.relative_to(root) == _SELF.relative_to(_ROOT)


def kernel_sources(root: Path | None = None) -> list[Path]:
    """The package's source files compiled code can depend on (see module docstring).

    Parameters
    ----------
    root : Path, optional
        Package folder (default: this package).

    Returns
    -------
    list of Path
        Sorted file paths: the compiled modules and their package import closure.
    """
    root = _ROOT if root is None else Path(root)
    texts = {p: p.read_bytes() for p in root.rglob("*.py")}
    todo = [p for p, t in texts.items() if _COMPILED.search(t) and not _is_self(root, p)]
    seen: set[Path] = set()
    while todo:
        p = todo.pop()
        if p in seen:
            continue
        seen.add(p)
        names = _imports(root, p, texts[p])
        # Importing a.b.c runs a/__init__ and a/b/__init__ too.
        for name in list(names):
            parts = name.split(".")
            names.update(".".join(parts[:i]) for i in range(1, len(parts)))
        for name in names:
            if name.split(".")[0] != _PACKAGE:
                continue
            f = _module_file(root, name)
            if f is not None and f not in seen and f in texts:
                todo.append(f)
    seen = {p for p in seen if not _is_self(root, p)}
    return sorted(seen)


def source_hash(root: Path | None = None) -> str:
    """SHA-256 (first 16 hex digits) over :func:`kernel_sources` (paths and contents).

    Parameters
    ----------
    root : Path, optional
        Package folder (default: this package).
    """
    root = _ROOT if root is None else Path(root)
    h = hashlib.sha256()
    for p in kernel_sources(root):
        h.update(str(p.relative_to(root)).encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def _file_signature(root: Path) -> str:
    """Digest of the path, size and modification time of every ``.py`` file under ``root``
    (about 1 ms: a stat per file, no reads)."""
    h = hashlib.sha256(str(root).encode())
    for d, dirs, files in sorted(os.walk(root)):
        dirs.sort()
        for f in sorted(files):
            if f.endswith(".py"):
                st = os.stat(os.path.join(d, f))
                h.update(f"{d}/{f}:{st.st_size}:{st.st_mtime_ns};".encode())
    return h.hexdigest()


def _memo_source_hash(base: Path) -> str:
    """:func:`source_hash`, memoised in ``base`` under the files' signature.

    The import-closure scan reads and searches every source file (60-70 ms, at every
    start); its result is reused while no ``.py`` file of the package was added, removed,
    resized or touched since (any edit changes the modification time).
    """
    root = _ROOT
    sig = _file_signature(root)
    memo = base / "source-hash.txt"
    try:
        stored_sig, stored_hash = memo.read_text().split()
        if stored_sig == sig:
            return stored_hash
    except (OSError, ValueError):
        pass
    value = source_hash(root)
    try:
        tmp = memo.with_name(f"{memo.name}.{os.getpid()}.tmp")
        tmp.write_text(f"{sig} {value}\n")
        os.replace(tmp, memo)  # atomic: concurrent starts read one whole memo or none
    except OSError:
        pass
    return value


def configure() -> Path | None:
    """Point numba's cache at ``<base>/semiactive-<hash>``; returns the folder.

    Cheap and import-free when numba is not loaded yet: the folder goes into the
    ``NUMBA_CACHE_DIR`` environment variable, which numba reads when it is first imported
    (lazily, by the first compiled module a command uses).  The user's own
    ``NUMBA_CACHE_DIR`` is kept as the base in ``SEMIACTIVE_NUMBA_BASE`` so child processes
    resolve the same folder.
    """
    base = os.environ.get("SEMIACTIVE_NUMBA_BASE") or os.environ.get("NUMBA_CACHE_DIR")
    if not base:
        xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
        base = str(Path(xdg) / "semiactive" / "numba")
    try:
        Path(base).mkdir(parents=True, exist_ok=True)
        folder = Path(base) / f"semiactive-{_memo_source_hash(Path(base))}"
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

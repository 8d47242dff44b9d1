"""Atomic file writes: a target is either its previous complete version or the new one.

Writers write to a hidden temporary file in the target's directory, which is fsynced and
renamed onto the target with :func:`os.replace` (atomic on POSIX and Windows within one
file system).  If anything fails, including ``KeyboardInterrupt``, the temporary file is
removed and the previous target, if any, is left untouched.  Operating-system errors
(permission denied, a directory given as output, disk full, ...) become one-line
:class:`semiactive.base.errors.OutputError` messages that name the path the caller gave, never
the temporary file.

Example::

    with atomic_path("out/run.h5") as tmp:
        with h5py.File(tmp, "w") as f:
            ...
"""

from __future__ import annotations

import contextlib
import os
import secrets
import stat
from collections.abc import Iterator
from pathlib import Path

from semiactive.base.errors import OutputError, os_reason

__all__ = ["atomic_path", "atomic_write_bytes", "atomic_write_text", "TMP_MARKER"]

#: Marker in the names of temporary files, ``.<name>.tmp-<random><suffix>``.
TMP_MARKER = ".tmp-"

# Keep temporary names below the usual 255-byte limit of file names.
_MAX_NAME_PREFIX = 180


def _create_temp(target: Path) -> Path:
    """Create an empty, uniquely named temporary file beside ``target``."""
    prefix = f".{target.name[:_MAX_NAME_PREFIX]}{TMP_MARKER}"
    while True:
        tmp = target.with_name(f"{prefix}{secrets.token_hex(6)}{target.suffix}")
        try:
            # O_EXCL: never clobber another writer's file; mode 0o666 lets the umask apply,
            # so the result gets the same permissions as a file written directly.
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        os.close(fd)
        return tmp


def _fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(path: Path) -> None:
    # Makes the rename itself durable; directories cannot be opened on Windows.
    if os.name != "posix":
        return
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path that replaces ``path`` atomically on success.

    The temporary file ``.<name>.tmp-<random><suffix>`` is created (empty) in the directory
    of ``path``, keeping the suffix so that writers choosing a format by suffix still work.
    Parent directories are created.  On normal exit the file is fsynced and renamed onto
    ``path`` (keeping the permission bits of an existing target); on any exception,
    including ``KeyboardInterrupt``, it is removed and ``path`` is left untouched.

    Parameters
    ----------
    path : str or os.PathLike
        Final location of the file.

    Yields
    ------
    pathlib.Path
        Temporary path to write to; the writer must close it before the block ends.
    """
    target = Path(path)
    if target.is_dir():
        raise OutputError(str(path), "is a directory (give a file name)")
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = _create_temp(target)
    except OSError as exc:
        raise OutputError(str(path), os_reason(exc)) from None
    try:
        yield tmp
        with contextlib.suppress(FileNotFoundError):
            os.chmod(tmp, stat.S_IMODE(target.stat().st_mode))
        _fsync_file(tmp)
        os.replace(tmp, target)
    except OutputError:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise OutputError(str(path), os_reason(exc)) from None
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    _fsync_dir(target.parent)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically.

    Parameters
    ----------
    path : str or os.PathLike
        Target file; parent directories are created.
    data : bytes
        Content.

    Returns
    -------
    pathlib.Path
        The target path.
    """
    target = Path(path)
    with atomic_path(target) as tmp, open(tmp, "wb") as f:
        f.write(data)
    return target


def atomic_write_text(path: str | os.PathLike[str], text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (no newline translation).

    Parameters
    ----------
    path : str or os.PathLike
        Target file; parent directories are created.
    text : str
        Content.
    encoding : str
        Text encoding.

    Returns
    -------
    pathlib.Path
        The target path.
    """
    return atomic_write_bytes(path, text.encode(encoding))

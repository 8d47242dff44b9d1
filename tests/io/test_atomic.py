"""Tests of semiactive.io.atomic: all-or-nothing replacement of files."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from semiactive.io.atomic import TMP_MARKER, atomic_path, atomic_write_bytes, atomic_write_text


def _temps(directory: Path) -> list[str]:
    return [p.name for p in directory.iterdir() if TMP_MARKER in p.name]


def test_write_text_creates_parents_and_content(tmp_path: Path) -> None:
    target = tmp_path / "a" / "b" / "note.txt"
    assert atomic_write_text(target, "line 1\nline 2\n") == target
    assert target.read_bytes() == b"line 1\nline 2\n"
    assert _temps(target.parent) == []


def test_write_bytes_replaces_previous(tmp_path: Path) -> None:
    target = tmp_path / "blob.bin"
    atomic_write_bytes(target, b"old")
    atomic_write_bytes(target, b"\x00new")
    assert target.read_bytes() == b"\x00new"
    assert _temps(tmp_path) == []


def test_temp_path_is_hidden_sibling_with_same_suffix(tmp_path: Path) -> None:
    target = tmp_path / "run.h5"
    with atomic_path(target) as tmp:
        assert tmp.parent == target.parent
        assert tmp.name.startswith(".run.h5" + TMP_MARKER)
        assert tmp.suffix == ".h5"
        assert tmp.exists() and not target.exists()
        tmp.write_bytes(b"data")
    assert target.read_bytes() == b"data"
    assert not tmp.exists()


@pytest.mark.parametrize("exc", [RuntimeError("disk full"), KeyboardInterrupt()])
def test_failure_keeps_previous_target_and_removes_temp(tmp_path: Path, exc: BaseException) -> None:
    target = tmp_path / "out.csv"
    target.write_text("complete\n")
    with pytest.raises(type(exc)), atomic_path(target) as tmp:
        tmp.write_text("partial")
        raise exc
    assert target.read_text() == "complete\n"
    assert _temps(tmp_path) == []


@pytest.mark.parametrize("exc", [RuntimeError("disk full"), KeyboardInterrupt()])
def test_failure_without_previous_leaves_nothing(tmp_path: Path, exc: BaseException) -> None:
    target = tmp_path / "new" / "out.csv"
    with pytest.raises(type(exc)), atomic_path(target) as tmp:
        tmp.write_text("partial")
        raise exc
    assert not target.exists()
    assert _temps(target.parent) == []


def test_failure_during_rename_removes_temp(tmp_path: Path, monkeypatch) -> None:
    target = tmp_path / "x.txt"

    def broken_replace(src, dst):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(KeyboardInterrupt):
        atomic_write_text(target, "abc")
    assert not target.exists()
    assert _temps(tmp_path) == []


@pytest.mark.skipif(os.name != "posix", reason="POSIX permission bits")
def test_permissions_follow_umask_or_previous_target(tmp_path: Path) -> None:
    umask = os.umask(0o022)
    try:
        fresh = atomic_write_text(tmp_path / "fresh.txt", "x")
        assert stat.S_IMODE(fresh.stat().st_mode) == 0o644  # not mkstemp's 0o600

        kept = tmp_path / "kept.txt"
        kept.write_text("old")
        kept.chmod(0o640)
        atomic_write_text(kept, "new")
        assert stat.S_IMODE(kept.stat().st_mode) == 0o640
    finally:
        os.umask(umask)


# -- operating-system errors: one line naming the user's path, never the temporary file ----
def test_directory_given_as_output_names_the_path(tmp_path):
    from semiactive.base.errors import OutputError

    (tmp_path / "out").mkdir()
    with pytest.raises(OutputError, match=r"cannot write .*out: is a directory") as ei:
        atomic_write_text(tmp_path / "out", "x")
    assert TMP_MARKER not in str(ei.value)


def test_disk_full_inside_the_writer_names_the_target(tmp_path):
    import errno

    from semiactive.base.errors import OutputError

    target = tmp_path / "run.h5"
    with pytest.raises(OutputError) as ei, atomic_path(target) as tmp:
        raise OSError(errno.ENOSPC, "No space left on device", str(tmp))
    msg = str(ei.value)
    assert msg == f"cannot write {target}: disk full (no space left on device)"
    assert TMP_MARKER not in msg and "\n" not in msg
    assert list(tmp_path.iterdir()) == []  # no temporary file left behind


@pytest.mark.skipif(
    not hasattr(os, "geteuid") or os.geteuid() == 0, reason="root ignores permission bits"
)
def test_permission_denied_names_the_path(tmp_path):
    from semiactive.base.errors import OutputError

    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        with pytest.raises(OutputError, match="permission denied") as ei:
            atomic_write_text(locked / "a.csv", "x")
        assert str(locked / "a.csv") in str(ei.value) and TMP_MARKER not in str(ei.value)
    finally:
        locked.chmod(0o700)


def test_cli_prints_one_line_for_an_unwritable_output(tmp_path):
    from typer.testing import CliRunner

    from semiactive.cli.main import app

    (tmp_path / "res.csv").mkdir()
    out = CliRunner().invoke(
        app, ["road", "--road", "sine:amplitude=0.01,frequency=1", "--duration", "1",
              "--out", str(tmp_path / "res.csv")],
    )  # fmt: skip
    assert out.exit_code == 2, out.output
    lines = [ln for ln in out.output.splitlines() if ln.strip()]
    assert lines == [
        f"error: cannot write {tmp_path / 'res.csv'}: is a directory (give a file name)"
    ]

"""The compile-cache key covers every module compiled code depends on."""

import shutil
from pathlib import Path

from semiactive.base import numba_cache as _numba_cache

PKG = Path(_numba_cache.__file__).resolve().parents[1]  # the package folder


def _copy(tmp_path):
    dst = tmp_path / "semiactive"
    shutil.copytree(PKG, dst, ignore=shutil.ignore_patterns("__pycache__"))
    return dst


def test_closure_holds_layout_modules_and_skips_front_ends():
    files = {p.relative_to(PKG).as_posix() for p in _numba_cache.kernel_sources()}
    # Modules without compiled code of their own that kernels read constants from.
    for f in ("control/measurements.py", "base/layout.py", "base/errors.py", "control/kinds.py",
              "models/kernels.py", "simulation/kernels.py", "control/fuzzy_de_pid.py"):  # fmt: skip
        assert f in files, f
    for f in ("cli/main.py", "studies/report.py"):
        assert f not in files, f


def test_editing_a_layout_module_changes_the_key_and_a_front_end_does_not(tmp_path):
    root = _copy(tmp_path)
    h0 = _numba_cache.source_hash(root)
    assert h0 == _numba_cache.source_hash(PKG)  # the key does not depend on the location
    cli = root / "cli" / "main.py"
    cli.write_text(cli.read_text() + "\n# a front-end edit\n")
    assert _numba_cache.source_hash(root) == h0
    # base/errors.py holds exception classes frozen into compiled code; the old rule ("files that
    # mention numba") skipped it.
    err = root / "base" / "errors.py"
    assert b"numba" not in err.read_bytes()
    err.write_text(err.read_text() + "\n# an edit of compiled code's dependency\n")
    assert _numba_cache.source_hash(root) != h0
    h1 = _numba_cache.source_hash(root)
    meas = root / "control" / "measurements.py"
    meas.write_text(meas.read_text() + "\n# a layout edit\n")
    assert _numba_cache.source_hash(root) != h1


def test_relative_and_string_imports_are_followed(tmp_path):
    root = _copy(tmp_path)
    (root / "extra_const.py").write_text("LIMIT = 3\n")
    (root / "extra_str.py").write_text("X = 1\n")
    (root / "control" / "extra_kernel.py").write_text(
        "import numba\nfrom ..extra_const import LIMIT\nPATH = 'semiactive.extra_str:X'\n"
        "@numba.njit(cache=True)\ndef f():\n    return LIMIT\n"
    )
    files = {p.relative_to(root).as_posix() for p in _numba_cache.kernel_sources(root)}
    assert {"control/extra_kernel.py", "extra_const.py", "extra_str.py"} <= files

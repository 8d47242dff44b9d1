"""Provenance: source hash, run reuse only on equal spec and source, manifest-only tables."""

import re

from semiactive.base import provenance
from semiactive.io.results import read_metadata
from semiactive.studies.paper import ROADS, RunSpec, controllers
from semiactive.studies.runner import is_complete, run_path, run_study
from semiactive.studies.tables import load_runs


def _runs(seeds, duration, settle):
    c = controllers()
    road = ROADS["random-9cm"][0]
    return [RunSpec("paper-sim", "random-9cm", road, "skyhook", c["skyhook"], s, duration, settle)
            for s in seeds]  # fmt: skip


def test_source_hash_format_and_content_hash():
    h = provenance.source_hash()
    assert re.fullmatch(r"pkg:[0-9a-f]{16}", h), h
    assert h == provenance.content_hash()
    v = provenance.source_version()
    assert re.fullmatch(r"git:[0-9a-f]{12}(\+dirty\.[0-9a-f]{8})?|installed:.+", v), v


def test_source_hash_is_the_same_for_a_copy_of_the_package_elsewhere(tmp_path):
    # An installed wheel and a checkout of the same sources must give the same identity
    # (a resumed sweep reuses its runs); an edit must change it.
    import shutil
    import subprocess
    import sys

    dst = tmp_path / "site" / "semiactive"
    shutil.copytree(provenance.package_root(), dst,
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))  # fmt: skip
    code = "from semiactive.base.provenance import source_hash; print(source_hash())"
    env = {"PYTHONPATH": str(dst.parent), "PATH": "/usr/bin:/bin", "NUMBA_DISABLE_JIT": "1"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True, cwd=tmp_path).stdout.strip()  # fmt: skip
    assert out == provenance.source_hash()
    (dst / "presets_extra.toml").write_text("x = 1\n")
    out2 = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          check=True, cwd=tmp_path).stdout.strip()  # fmt: skip
    assert out2 != out


def test_spec_hash_depends_on_spec_and_source():
    spec = {"controller": "passive", "duration": 10.0, "seed": 1}
    a = provenance.spec_hash(spec, "git:abc")
    assert a == provenance.spec_hash(dict(reversed(spec.items())), "git:abc")  # key order
    assert a != provenance.spec_hash({**spec, "duration": 20.0}, "git:abc")
    assert a != provenance.spec_hash(spec, "git:abd")


def test_run_files_record_source_and_are_reused_only_with_the_same_source(tmp_path, monkeypatch):
    runs = _runs([1], 2.0, 1.0)
    assert run_study(tmp_path, runs=runs, jobs=1, progress=False)["simulated"] == 1
    meta = read_metadata(run_path(tmp_path, runs[0]))
    assert meta["source_hash"] == provenance.source_hash()
    assert meta["study_run"]["duration"] == 2.0
    assert run_study(tmp_path, runs=runs, jobs=1, progress=False)["simulated"] == 0
    # Other code: the saved run is not reused.
    import semiactive.studies.runner as runner

    monkeypatch.setattr(runner, "same_provenance",
                        lambda m, s: provenance.same_provenance(m, s, "git:000000000000"))  # fmt: skip
    assert not is_complete(run_path(tmp_path, runs[0]), runs[0])


def test_quick_study_after_full_study_uses_only_its_own_runs(tmp_path):
    # The case, shrunk: a "full" study (seeds 1-4, 3 s) then a "quick" one (seeds
    # 1-2, 2 s) in the same folder.  Before the manifest fix the tables held seeds 3-4 of
    # the full study beside seeds 1-2 of the quick one.
    full, quick = _runs([1, 2, 3, 4], 3.0, 1.0), _runs([1, 2], 2.0, 1.0)
    run_study(tmp_path, runs=full, jobs=1, progress=False)
    run_study(tmp_path, runs=quick, jobs=1, progress=False)
    df = load_runs(tmp_path)
    assert sorted(df.seed) == [1, 2]
    assert set(df.duration) == {2.0}

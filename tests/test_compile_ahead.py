"""The helper process of a cold start (:mod:`semiactive._compile_ahead`) compiles exactly
what the closed loop asks for, and the run's results do not depend on it.

The helper only saves time if its signatures are those the loop compiles: a mismatch would
not change any result (the run compiles what is missing itself), so only a test can see it.
The script below runs, in a fresh process with an EMPTY cache (every callee is compiled
there, so its signatures are recorded), a passive run (the cold start of the issue; no MR
damper, ``dp=None``), records the jobs the loop would hand to the helper, and checks each
against the signatures numba compiled.  Then it starts the real helper on those jobs
against a second empty cache and checks that it compiled every job (its exit status counts
failures).  The damper's type for the other layouts (the DamperDp array, the DamperVh
tuple) is checked in this process against what ``dp_tuple`` compiles to, without a cold
compile of an MR loop (seconds of the suite).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from semiactive import _compile_ahead as CA

SCRIPT = r"""
import importlib, json, os, sys
from semiactive import _compile_ahead as CA

recorded = []
CA.loop = lambda *args: recorded.append(CA.loop_jobs(*args))  # record, compile nothing

from semiactive import simulate
from semiactive.metrics import performance as P, _sos

a = simulate(controller="passive", duration=1.0)
report = {"jobs": 0, "missing": []}
for jobs in recorded:
    for module, name, sig in jobs:
        report["jobs"] += 1
        compiled = [tuple(s) for s in getattr(importlib.import_module(module), name).signatures]
        if tuple(sig) not in compiled:
            report["missing"].append([name, str(sig), [str(s) for s in compiled]])
kernels = (P._record_stats, P._scan_record, _sos._sosfilt_rows)
before = [list(k.signatures) for k in kernels]
CA._metrics_pass()  # the helper's metrics pass: no new signature
report["metrics_same"] = before == [list(k.signatures) for k in kernels] and all(before)

# The real helper on the passive run's jobs, into another empty cache.
os.environ["NUMBA_CACHE_DIR"] = sys.argv[1]
os.environ.pop("SEMIACTIVE_NUMBA_BASE", None)
CA._spawn()
import pickle
CA._proc.stdin.write(pickle.dumps([*recorded[0][:-1], CA._METRICS]))
CA._proc.stdin.close()
report["helper_status"] = CA._proc.wait(timeout=240)
print("RESULT " + json.dumps(report))
"""


def test_helper_jobs_are_the_loops_signatures_and_the_helper_compiles_them(
    tmp_path, fresh_cache_env
):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    env = fresh_cache_env(tmp_path / "a")
    p = subprocess.run([sys.executable, "-c", SCRIPT, str(tmp_path / "b")], env=env,
                       capture_output=True, text=True, timeout=600)  # fmt: skip
    assert p.returncode == 0, p.stderr[-3000:]
    rep = json.loads(next(x for x in p.stdout.splitlines() if x.startswith("RESULT "))[7:])
    assert rep["jobs"] == 4 and rep["missing"] == [], rep["missing"]
    assert rep["metrics_same"]
    assert rep["helper_status"] == 0
    assert any((tmp_path / "b").rglob("*observe*.nbi")), "the helper wrote no observe kernel"


def test_damper_type_of_the_jobs_is_what_dp_tuple_compiles_to():
    import numba

    from semiactive.models import SpencerDamper
    from semiactive.models.kernels import dp_tuple

    as_loop = numba.njit(lambda dp: dp_tuple(dp))
    s, z = np.zeros(7), np.zeros(3)
    sens = (np.int64(0), z, z, np.zeros(3, np.uint64), z, z)
    for dp in (
        SpencerDamper.preset("paper").kernel_dp(),
        SpencerDamper.preset("dyke-fit").kernel_dp(),
    ):
        as_loop(dp)
        want = as_loop.nopython_signatures[-1].return_type
        jobs = CA.loop_jobs(s, dp, z, 2, 5e-4, 0, z, z, z, sens, z)
        assert {job[2][5] for job in jobs if job[1] == "observe"} == {want}
        assert {job[2][7] for job in jobs if job[1] == "advance_counted"} == {want}


def test_off_switch_and_single_core(monkeypatch):
    monkeypatch.setattr(CA, "_warm", False)
    monkeypatch.setenv("SEMIACTIVE_COMPILE_AHEAD", "0")
    assert not CA.enabled()
    monkeypatch.delenv("SEMIACTIVE_COMPILE_AHEAD")
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0})
    assert not CA.enabled()


def test_warm_cache_starts_no_helper(monkeypatch):
    from semiactive import simulate
    from semiactive.base import numba_cache as _numba_cache

    if _numba_cache.CACHE_DIR is None:
        pytest.skip("numba caching is off (NUMBA_CACHE_DIR unusable): no helper ever starts")
    monkeypatch.setattr(CA, "_warm", False)
    monkeypatch.setattr(CA, "_proc", None)
    monkeypatch.setattr(CA, "_sent", False)
    monkeypatch.setattr(_numba_cache, "cache_is_warm", lambda folder=None: True)
    spawned = []
    monkeypatch.setattr(CA, "_spawn", lambda: spawned.append(1) or False)
    r = simulate(controller="passive", duration=1.0)
    assert spawned == [] and np.isfinite(r.metrics["rms_body_acc"])

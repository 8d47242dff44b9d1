"""``semiactive warmup`` (semiactive.studies.warmup.warmup) and the bench table's rows.

Nothing here times anything: the benchmarks' figures are measured by ``semiactive bench``.
"""

from __future__ import annotations

import os

from semiactive.benchmarks.suite import summary_rows
from semiactive.control.registry import EXAMPLE_SPECS
from semiactive.studies.warmup import _warmup_steps, warmup


def test_warmup_runs_every_step_in_worker_processes():
    before = os.environ.get("SEMIACTIVE_COMPILE_AHEAD")
    times = warmup(progress=False, jobs=2)
    assert list(times) == _warmup_steps()
    assert {f"simulate --controller {s}" for s in EXAMPLE_SPECS.values()} <= set(times)
    assert {"damper", "identify"} <= set(times)
    assert all(t >= 0.0 for t in times.values())
    assert os.environ.get("SEMIACTIVE_COMPILE_AHEAD") == before  # restored after the pool


def test_warmup_steps_put_the_online_de_first():
    steps = _warmup_steps()
    assert steps[0] == "simulate --controller fuzzy-de-pid"
    assert steps[1] == "simulate --controller fuzzy-pid"


def test_summary_rows_show_target_and_verdict():
    rows = summary_rows({"startup": {"cold_start_s": 4.2, "help_s": 0.9, "extra": 1}})
    by_label = {r[0]: r for r in rows}
    cold = by_label["cold start, simulate --controller passive [s]"]
    assert cold[2] == "<= 8" and cold[3] == "yes"
    assert by_label["semiactive --help [s]"][3] == "NO"
    assert any(r[0] == "startup.extra" for r in rows)

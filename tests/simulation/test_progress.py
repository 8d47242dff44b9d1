"""run(progress=...) runs the same kernel in spans: bit-identical to one call, stoppable."""

from __future__ import annotations

import numpy as np
import pytest

from semiactive.base.errors import ConfigError, RunStopped
from semiactive.control import PythonController
from semiactive.simulation import SimulationConfig, run

WALL_METRICS = {"controller_step_us", "deadline_misses", "realtime_factor"}  # wall clock


def _physics(metrics):
    return {k: v for k, v in metrics.items() if k not in WALL_METRICS}


@pytest.mark.parametrize(
    ("controller", "sensors"),
    [("passive", "ideal"), ("skyhook", "ideal"), ("fuzzy-pid", "ideal"),
     ("fuzzy-de-pid:pop=8,max_gen=2,budget=10", "ideal"),  # a long budget: no clock in play
     ("skyhook", "car"), ("fuzzy-pid", "car+force")],
)  # fmt: skip
def test_spans_bit_identical(controller, sensors):
    cfg = SimulationConfig.build(controller=controller, road="iso8608:class=C,speed=20",
                                 duration=1.5, settle=0.2, seed=3, sensors=sensors)  # fmt: skip
    ref = run(cfg)
    calls = []
    got = run(
        cfg,
        progress=lambda sp: calls.append((sp.i0, sp.done, sp.total, sp.latency_s.size)),
        chunk=97,
    )
    for name, col in ref.columns.items():
        np.testing.assert_array_equal(got.columns[name], col, err_msg=name)
    assert _physics(got.metrics) == _physics(ref.metrics)
    n = ref.t.size
    assert calls[-1][1:3] == (n, n)
    assert [c[1] for c in calls] == sorted({min(k, n) for k in range(97, n + 97, 97)})
    assert all(c[3] == c[1] - c[0] for c in calls)


def test_progress_sees_filled_rows_and_stops():
    cfg = SimulationConfig.build(controller="skyhook", duration=2.0)
    ref = run(cfg)
    seen = []

    def progress(sp):
        seen.append(sp.out[: sp.done, 0].copy())
        return sp.done < 500

    with pytest.raises(RunStopped, match="t = 0.5 s"):
        run(cfg, progress=progress, chunk=250)
    np.testing.assert_array_equal(seen[-1], ref.t[:500])


class _Sky(PythonController):
    def step(self, m):
        return 2.0 if m.body_vel * m.susp_vel > 0 else 0.0


def test_python_path_progress_identical_and_stoppable():
    cfg = SimulationConfig.build(controller=_Sky(), duration=1.2)
    ref = run(cfg)
    spans = []
    got = run(cfg, progress=lambda sp: spans.append((sp.i0, sp.done)), chunk=300)
    assert spans == [(0, 300), (300, 600), (600, 900), (900, 1200)]
    np.testing.assert_array_equal(got.columns["body_acc"], ref.columns["body_acc"])
    with pytest.raises(RunStopped):
        run(cfg, progress=lambda sp: False, chunk=300)


def test_bad_chunk():
    with pytest.raises(ConfigError, match="chunk"):
        run(SimulationConfig.build(duration=1.0), progress=lambda *a: None, chunk=0)

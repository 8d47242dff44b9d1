"""Batches of runs in one compiled call equal the single runs."""

import numpy as np
import pytest

from semiactive.base.errors import ConfigError
from semiactive.simulation import SimulationConfig, simulate
from semiactive.simulation.batch import simulate_batch


def test_batch_equals_single_runs():
    base = dict(vehicle="paper-sim", damper="paper", road="iso8608:class=C,speed=20", duration=2.0)
    cfgs = [SimulationConfig.build(**base, controller=c, seed=s)
            for s, c in enumerate(["constant:voltage=1", "skyhook", "fuzzy-pid", "pid"])]  # fmt: skip
    batch = simulate_batch(cfgs, jobs=2)
    for cfg, b in zip(cfgs, batch, strict=True):
        single = simulate(cfg)
        np.testing.assert_array_equal(single["body_acc"], b["body_acc"])
        assert single.metrics["rms_body_acc"] == b.metrics["rms_body_acc"]


def test_batch_mixes_fuzzy_de_pid_with_other_controllers():
    """Before the fix the int parameters were padded and Fuzzy-DE-PID read zeros from the end."""
    base = dict(vehicle="paper-sim", damper="paper", road="iso8608:class=C,speed=20", duration=1.0)
    specs = ["constant:voltage=1", "fuzzy-de-pid:pop=8,max_gen=2", "fuzzy-pid", "skyhook"]
    cfgs = [SimulationConfig.build(**base, controller=c, seed=s) for s, c in enumerate(specs)]
    batch = simulate_batch(cfgs, jobs=2)
    for cfg, b in zip(cfgs, batch, strict=True):
        single = simulate(cfg)
        np.testing.assert_array_equal(single["voltage"], b["voltage"])
        np.testing.assert_array_equal(single["body_acc"], b["body_acc"])
    assert batch[1].metrics["de"]["steps"] == 1000


def test_batch_refuses_mixed_durations_and_python_controllers():
    a = SimulationConfig.build(duration=2.0)
    b = SimulationConfig.build(duration=3.0)
    with pytest.raises(ConfigError, match=r"configs\[1\]"):
        simulate_batch([a, b])
    from semiactive.control import PythonController

    class P(PythonController):
        def step(self, m):
            return 0.0

    with pytest.raises(ConfigError, match="compiled"):
        simulate_batch([SimulationConfig.build(duration=2.0, controller=P())])

"""The step-by-step quarter car equals the closed loop with the same voltages."""

import numpy as np
import pytest

from semiactive.base.errors import ConfigError
from semiactive.simulation import simulate
from semiactive.simulation.stepper import QuarterCarSim

ROAD = "iso8608:class=C,speed=20"


def test_stepper_equals_closed_loop():
    ref = simulate(controller="skyhook", damper="paper", road=ROAD, duration=2.0, seed=3)
    sim = QuarterCarSim(damper="paper", road=ROAD, duration=2.0)
    m = sim.reset(seed=3)
    acc = []
    while not sim.done:
        acc.append(m.body_acc)
        m = sim.step(2.25 if m.body_vel * m.susp_vel > 0 else 0.0)
    np.testing.assert_array_equal(np.array(acc), ref["body_acc"])


def test_stepper_contract():
    sim = QuarterCarSim(damper="paper", road=ROAD, duration=1.0)
    with pytest.raises(ConfigError, match="reset"):
        sim.step(1.0)
    a = sim.reset(seed=1)
    b = sim.reset(seed=1)
    assert a == b
    sim.step(99.0)
    assert sim.last_voltage == 2.25
    while not sim.done:
        sim.step(0.0)
    with pytest.raises(ConfigError, match="duration"):
        sim.step(0.0)

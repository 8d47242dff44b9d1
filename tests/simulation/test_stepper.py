"""The step-by-step quarter car: Gymnasium's reset/step contract, and the same bits as the loop."""

import numpy as np
import pytest

from semiactive.base.errors import ConfigError
from semiactive.control.base import Controller
from semiactive.simulation import simulate
from semiactive.simulation.assembly import plan, prepare
from semiactive.simulation.config import SimulationConfig
from semiactive.simulation.stepper import QuarterCarSim

ROAD = "iso8608:class=C,speed=20"


def _skyhook(m) -> float:
    return 2.25 if m.body_vel * m.susp_vel > 0 else 0.0


@pytest.mark.parametrize("sensors", ["ideal", "car"])
def test_stepper_equals_closed_loop(sensors):
    # On-off skyhook by hand through the stepper, against the compiled skyhook in simulate:
    # the same plant, sensing and estimator set-up (one assembly), the same bits.
    ref = simulate(controller="skyhook", damper="paper", road=ROAD, duration=2.0, seed=3,
                   sensors=sensors)  # fmt: skip
    sim = QuarterCarSim(damper="paper", road=ROAD, duration=2.0, sensors=sensors)
    m, info = sim.reset(seed=3)
    assert info["t"] == 0.0 and info["step"] == 0
    acc, volts = [], []
    done = False
    while not done:
        acc.append(m.body_acc)
        v = _skyhook(m)
        volts.append(v)
        m, reward, terminated, truncated, info = sim.step(v)
        assert reward == 0.0 and not terminated
        done = truncated
    assert sim.done and info["step"] == sim.n_ctrl
    np.testing.assert_array_equal(np.array(acc), ref["meas_body_acc" if sensors != "ideal"
                                                    else "body_acc"])  # fmt: skip
    np.testing.assert_array_equal(np.array(volts), ref["voltage"])


def test_stepper_contract():
    sim = QuarterCarSim(damper="paper", road=ROAD, duration=1.0)
    with pytest.raises(ConfigError, match="reset"):
        sim.step(1.0)
    a, _ = sim.reset(seed=1)
    b, _ = sim.reset(seed=1)
    np.testing.assert_array_equal(a.to_array(), b.to_array())
    sim.step(99.0)
    assert sim.last_voltage == 2.25  # saturated to v_max
    sim.step(float("nan"))
    assert sim.last_voltage == 0.0  # NaN -> the safe 0 V
    n = 2
    truncated = False
    while not truncated:
        _, _, terminated, truncated, _ = sim.step(0.0)
        assert not terminated
        n += 1
    assert n == sim.n_ctrl
    with pytest.raises(ConfigError, match="ended"):
        sim.step(0.0)
    with pytest.raises(ConfigError, match="options"):
        sim.reset(seed=1, options={"road": 1})


def test_reset_with_road_samples_skips_the_synthesis():
    sim = QuarterCarSim(damper="paper", road=ROAD, duration=1.0)
    zr = plan(sim.config, caller_driven=True).road_samples(seed=5)
    a, _ = sim.reset(seed=5)
    b, _ = sim.reset(seed=5, options={"road_samples": zr})
    np.testing.assert_array_equal(a.to_array(), b.to_array())
    np.testing.assert_array_equal(sim.zr, zr)


class _Half(Controller):
    name = "half"

    def step(self, m):
        return 1.0


def test_python_path_runs_over_the_stepper_of_the_same_setup():
    # run() builds one RunSetup; the Python path's stepper reuses it (no second set-up):
    # a constant 1 V from Python equals the compiled constant controller bit for bit.
    cfg = SimulationConfig.build(damper="paper", road=ROAD, duration=1.0, seed=4, sensors="car")
    ref = simulate(cfg, controller="constant:voltage=1.0")
    r = simulate(cfg, controller=_Half())
    for c in ("body_acc", "susp_travel", "meas_body_acc", "est_body_vel", "voltage"):
        np.testing.assert_array_equal(r[c], ref[c])
    setup = prepare(cfg.model_copy(update={"controller": _Half()}))
    sim = QuarterCarSim.from_setup(setup)
    np.testing.assert_array_equal(
        sim.start().to_array(), QuarterCarSim(cfg).reset(seed=4)[0].to_array()
    )

"""What a controller is given never carries the truth unless the run is ``ideal``."""

from __future__ import annotations

import numpy as np
import pytest

from semiactive import simulate
from semiactive.base.errors import ConfigError
from semiactive.control.base import Controller
from semiactive.sensing.channels import SensorSet

ROAD = "iso8608:class=C,speed=20"


class _Keeps(Controller):
    """A Python controller that keeps what set-up gives it."""

    name = "keeps"
    seen: list = []

    def setup(self, ctx):
        type(self).seen.append(ctx.road_preview)

    def step(self, m):
        return 0.0


@pytest.mark.parametrize(("sensors", "leaks"), [("ideal", True), ("car", False)])
def test_the_true_road_reaches_a_controller_only_when_ideal(sensors, leaks):
    _Keeps.seen = []
    r = simulate(controller=_Keeps(), road=ROAD, duration=1.0, seed=1, sensors=sensors)
    (preview,) = _Keeps.seen
    if leaks:  # the ideal run, an upper bound: the road on the integration grid
        assert preview is not None and preview[0] == r["road"][0]
    else:
        assert preview is None


def test_preview_is_refused_with_a_real_sensor_set():
    with pytest.raises(ConfigError, match=r"controller\.preview.*sensors = ideal"):
        simulate(controller="fuzzy-de-pid:preview=true,budget=1", road=ROAD, duration=1.0,
                 sensors="car")  # fmt: skip


def test_an_ideal_set_with_a_channel_removed_is_no_longer_ideal():
    s = SensorSet.from_mapping({"preset": "ideal", "damper_force": False})
    assert not s.is_ideal and not s.has("damper_force")
    r = simulate(controller="skyhook", road=ROAD, duration=1.0, seed=1,
                 sensors={"preset": "ideal", "damper_force": False})  # fmt: skip
    assert np.isnan(r["meas_damper_force"]).all()  # the removed load cell reads nothing
    # the states are the estimator's, not the plant's
    assert not np.array_equal(r["est_body_vel"], r["body_vel"])
    assert np.isfinite(r["est_body_vel"]).all()

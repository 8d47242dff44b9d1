"""The default step rule: converged (halving changes RMS body acc < 0.1 %), unstable refused."""

import numpy as np
import pytest

from semiactive.base.errors import ConfigError
from semiactive.models import QuarterCar, SpencerDamper
from semiactive.simulation import simulate
from semiactive.simulation.integrators import choose_step, max_default_step


@pytest.mark.parametrize(
    "damper,controller,road",
    [
        ("spencer1997", "constant:voltage=2.25", "sine:amplitude=0.12,frequency=2"),
        ("paper", "constant:voltage=1.0", "iso8608:class=D,speed=20"),
        ("vehicle-scale", "constant:voltage=0.0", "sine:amplitude=0.04,frequency=2"),
        ("paper", "passive", "iso8608:class=C,speed=20"),
    ],
)
def test_halving_the_default_step_changes_rms_body_acc_below_0p1_percent(damper, controller, road):
    kw = dict(
        vehicle="paper-sim",
        damper=damper,
        controller=controller,
        road=road,
        duration=4.0,
        settle=1.0,
    )
    r1 = simulate(**kw)
    h = r1.config["integration"]["dt"]
    r2 = simulate(**kw, dt=h / 2)
    assert r2.config["integration"]["dt"] == pytest.approx(h / 2)
    a1, a2 = r1.metrics["rms_body_acc"], r2.metrics["rms_body_acc"]
    assert abs(a1 - a2) / a2 < 1e-3


def test_rule_follows_parameters():
    car = QuarterCar.preset("paper-sim")
    d = SpencerDamper.preset("spencer1997")
    h, n = choose_step(1e-3, car, d)
    assert h * n == pytest.approx(1e-3)
    assert h <= max_default_step(car, d)
    # Stiffer hysteresis (larger A) -> smaller step.
    assert max_default_step(car, d.replace(A=3000.0)) < max_default_step(car, d)


def test_unstable_step_is_refused():
    car = QuarterCar.preset("paper-sim")
    d = SpencerDamper.preset("spencer1997")
    with pytest.raises(ConfigError, match=r"dt: value 0\.01 is invalid; valid: <= .*stability"):
        choose_step(1e-2, car, d, dt=1e-2)
    with pytest.raises(ConfigError, match="dt"):
        choose_step(1e-3, car, d, dt=-1.0)
    with pytest.raises(ConfigError, match="control period"):
        choose_step(1e-3, car, d, dt=2e-3)


def test_z_stays_in_its_invariant_interval_at_a_coarse_step():
    # At 1 ms the 12 cm, 3 Hz sine at 0 V sweeps z across the loop within one step; before
    # the projection onto |z| <= z_max (clip_z) this run overshot and diverged.
    d = SpencerDamper.preset("paper")
    r = simulate(vehicle="paper-sim", damper=d, controller="constant:voltage=0.0",
                 road="sine:amplitude=0.12,frequency=3", duration=3.0, dt=1e-3)  # fmt: skip
    z = r["damper_z"]
    assert np.all(np.isfinite(z))
    assert np.max(np.abs(z)) <= d.z_max * (1 + 1e-12)
    assert np.max(np.abs(z)) >= 0.99 * d.z_max  # the loop saturates: the bound is active

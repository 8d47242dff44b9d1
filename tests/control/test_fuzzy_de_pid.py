"""Fuzzy-DE-PID: internal model, early stop/fallback, determinism, figures."""

from dataclasses import dataclass

import numpy as np
import pytest

from semiactive.control.fuzzy_de_pid import FuzzyDEPID, rollout_iae
from semiactive.control.pid import PID
from semiactive.errors import ConfigError
from semiactive.simulation import simulate

ROAD = "sine:amplitude=0.04,frequency=2"


@dataclass(frozen=True)
class StepRoad:
    """A road step of ``height`` at t = 0 (held afterwards)."""

    height: float
    is_random: bool = False

    def elevation(self, t, seed=None):
        return np.full_like(np.asarray(t, dtype=float), self.height)

    def to_config(self):
        return {"type": "step", "height": self.height}


def _pid_from_rest_below_step(gains, n=51):
    """Body displacement and acceleration of the plant under a PID, from rest at zero below
    a 1 cm road step.  Runs start at equilibrium over zr(0), so the stepper's state is set to
    zero by hand and the PID stepped from Python (the same compiled plant and controller
    step as simulate())."""
    from semiactive.control.base import ControlContext
    from semiactive.simulation.stepper import QuarterCarSim

    sim = QuarterCarSim(damper="paper", road=StepRoad(0.01), duration=1.0, dt=1e-3)
    sim.reset()
    sim.state[:] = 0.0
    m = sim._observe()
    pid = PID(kp=gains[0], ki=gains[1], kd=gains[2])
    pid.setup(ControlContext(sim.plant.vehicle, sim.plant.damper, 1e-3, sim.v_max))
    pid.reset(0)
    zs, acc = [], []
    for _ in range(n):
        zs.append(m.body_disp)
        acc.append(m.body_acc)
        m = sim.step(pid.step(m))
    return np.array(zs), np.array(acc)


def test_rollout_equals_an_independent_simulation_of_the_pid():
    """The internal model rolled out from rest with a held road step equals simulate()."""
    from semiactive.control.base import ControlContext
    from semiactive.control.fuzzy_de_pid import D_DE0, D_PID, D_S0, D_T0, D_ZR
    from semiactive.models import QuarterCar, SpencerDamper

    gains = np.array([15000.0, 1500.0, 2500.0])
    ctrl = FuzzyDEPID(horizon=0.05)
    zs, _ = _pid_from_rest_below_step(gains)
    iae_plant = np.sum(np.abs(zs[1:51])) * 1e-3
    # Build the controller's data block for the same situation (rest, road held at 1 cm).

    ctrl.setup(
        ControlContext(QuarterCar.preset("paper-sim"), SpencerDamper.preset("paper"), 1e-3, 2.25)
    )
    fp, ip, st = ctrl.packed_arrays()
    data = st[int(ip[-1]) :]
    data[D_S0 : D_S0 + 7] = 0.0
    data[D_ZR], data[D_T0], data[D_DE0] = 0.01, 0.0, 0.0
    data[D_PID : D_PID + 4] = [0.0, 0.0, 0.0, 1.0]  # initialised filter at e = 0
    iae_model = rollout_iae(gains, data)
    assert iae_model == pytest.approx(iae_plant, rel=1e-9)


def test_de_figures_and_columns():
    r = simulate(
        controller="fuzzy-de-pid", damper="paper", road=ROAD, duration=2.0, settle=1.0, seed=2
    )
    de = r.metrics["de"]
    assert de["steps"] == 2000
    assert 0.0 <= de["improved_fraction"] <= 1.0
    assert de["improved_fraction"] + de["fallback_fraction"] == pytest.approx(1.0)
    assert de["evaluations_mean"] >= 1.0
    for col in ("kp", "ki", "kd", "de_improved"):
        assert col in r.columns
    # Gains stay within their ranges; voltage within [0, v_max].
    assert r["kp"].min() >= 0 and r["kp"].max() <= 40000
    assert r["voltage"].min() >= 0 and r["voltage"].max() <= 2.25
    # Improved steps apply gains that differ from a pure fuzzy schedule at least sometimes.
    assert de["improved_fraction"] > 0.2


def test_deterministic_for_a_seed():
    kw = dict(controller="fuzzy-de-pid:budget=1", damper="paper", road=ROAD, duration=1.0)
    a, b = simulate(**kw, seed=7), simulate(**kw, seed=7)
    np.testing.assert_array_equal(a["kp"], b["kp"])
    np.testing.assert_array_equal(a["voltage"], b["voltage"])
    c = simulate(**kw, seed=8)
    assert not np.array_equal(a["kp"], c["kp"])


def test_zero_budget_falls_back_to_the_fuzzy_gains():
    kw = dict(damper="paper", road=ROAD, duration=1.0)
    fz = simulate(controller="fuzzy-pid", **kw)
    de = simulate(controller="fuzzy-de-pid:budget=1e-9", **kw)
    assert de.metrics["de"]["fallback_fraction"] == 1.0
    np.testing.assert_array_equal(fz["voltage"], de["voltage"])
    np.testing.assert_array_equal(fz["kp"], de["kp"])


def test_generation_cap_and_every_k_steps():
    r = simulate(controller="fuzzy-de-pid:every=5,max_gen=1,budget=1", damper="paper", road=ROAD,
                 duration=1.0)  # fmt: skip
    assert r.metrics["de"]["steps"] == 200
    assert r["de_generations"].max() <= 1


def test_model_mismatch_and_preview_run():
    r = simulate(controller="fuzzy-de-pid:model_damper=spencer1997,preview=true,budget=1",
                 damper="paper", road=ROAD, duration=1.0)  # fmt: skip
    assert np.all(np.isfinite(r["voltage"]))
    assert r.config["controller"]["model_damper"]["name"] == "spencer1997"


def test_acceleration_objective():
    """objective=acc: the rollout integrates |body acceleration| (checked against simulate)."""
    from semiactive.control.base import ControlContext
    from semiactive.control.fuzzy_de_pid import D_DE0, D_PID, D_S0, D_T0, D_ZR
    from semiactive.models import QuarterCar, SpencerDamper

    gains = np.array([15000.0, 1500.0, 2500.0])
    _, acc = _pid_from_rest_below_step(gains)
    iaa_plant = np.sum(np.abs(acc[:50])) * 1e-3
    ctrl = FuzzyDEPID(objective="acc")
    ctrl.setup(
        ControlContext(QuarterCar.preset("paper-sim"), SpencerDamper.preset("paper"), 1e-3, 2.25)
    )
    fp, ip, st = ctrl.packed_arrays()
    data = st[int(ip[-1]) :]
    data[D_S0 : D_S0 + 7] = 0.0
    data[D_ZR], data[D_T0], data[D_DE0] = 0.01, 0.0, 0.0
    data[D_PID : D_PID + 4] = [0.0, 0.0, 0.0, 1.0]
    assert rollout_iae(gains, data) == pytest.approx(iaa_plant, rel=1e-9)
    r = simulate(controller="fuzzy-de-pid:objective=acc,budget=1", damper="paper", road=ROAD,
                 duration=1.0)  # fmt: skip
    assert r.config["controller"]["objective"] == "acc"


def test_options_are_validated():
    with pytest.raises(ConfigError, match=r"controller\.objective"):
        FuzzyDEPID(objective="speed")
    with pytest.raises(ConfigError, match=r"controller\.pop"):
        FuzzyDEPID(pop=2)
    with pytest.raises(ConfigError, match=r"controller\.F"):
        FuzzyDEPID(F=5.0)
    with pytest.raises(ConfigError, match=r"controller\.model_dt"):
        simulate(controller="fuzzy-de-pid:model_dt=0.01", damper="paper", duration=1.0)

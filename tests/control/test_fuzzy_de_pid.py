"""Fuzzy-DE-PID: internal model, early stop/fallback, determinism, figures."""

import numpy as np
import pytest

from semiactive.base.errors import ConfigError
from semiactive.control import parse_controller
from semiactive.control.fuzzy_de_pid import FuzzyDEPID, rollout_iae
from semiactive.simulation import simulate

ROAD = "sine:amplitude=0.04,frequency=2"


def test_rollout_equals_an_independent_simulation_of_the_pid(pid_from_rest_below_step):
    """The internal model rolled out from rest with a held road step equals simulate()."""
    from semiactive.control.base import ControlContext
    from semiactive.models import QuarterCar, SpencerDamper

    gains = np.array([15000.0, 1500.0, 2500.0])
    ctrl = FuzzyDEPID(horizon=0.05)
    zs, _ = pid_from_rest_below_step(gains)
    iae_plant = np.sum(np.abs(zs[1:51])) * 1e-3
    # Build the controller's data block for the same situation (rest, road held at 1 cm).

    ctrl.setup(
        ControlContext(QuarterCar.preset("paper-sim"), SpencerDamper.preset("paper"), 1e-3, 2.25)
    )
    fp, ip, st = ctrl.packed_arrays()
    data = ctrl.rollout_data(st)
    # rest, road held at 1 cm, initialised derivative filter at e = 0
    ctrl.set_rollout_start(data, s0=np.zeros(7), road=0.01, t0=0.0, de0=0.0,
                           pid_state=[0.0, 0.0, 0.0, 1.0])  # fmt: skip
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


def test_acceleration_objective(pid_from_rest_below_step):
    """objective=acc: the rollout integrates |body acceleration| (checked against simulate)."""
    from semiactive.control.base import ControlContext
    from semiactive.models import QuarterCar, SpencerDamper

    gains = np.array([15000.0, 1500.0, 2500.0])
    _, acc = pid_from_rest_below_step(gains)
    iaa_plant = np.sum(np.abs(acc[:50])) * 1e-3
    ctrl = FuzzyDEPID(objective="acc")
    ctrl.setup(
        ControlContext(QuarterCar.preset("paper-sim"), SpencerDamper.preset("paper"), 1e-3, 2.25)
    )
    fp, ip, st = ctrl.packed_arrays()
    data = ctrl.rollout_data(st)
    ctrl.set_rollout_start(data, s0=np.zeros(7), road=0.01, t0=0.0, de0=0.0,
                           pid_state=[0.0, 0.0, 0.0, 1.0])  # fmt: skip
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


def _burn(seconds):
    import time

    end = time.monotonic() + seconds  # bounded: the burner ends by itself
    x = 0
    while time.monotonic() < end:
        x += 1


def _de_voltages(spec, duration=1.0):
    r = simulate(controller=spec, damper="paper", road="iso8608:class=C,speed=20",
                 duration=duration, seed=2)  # fmt: skip
    return r["voltage"].copy(), r.metrics["de"]


def test_default_is_bit_identical_alone_and_beside_busy_processes():
    """The default stopping rule counts generations only: the machine's load cannot matter."""
    import multiprocessing as mp

    spec = "fuzzy-de-pid"
    _de_voltages(spec, 1.0)  # compile outside the comparison
    alone, de_alone = _de_voltages(spec)
    ctx = mp.get_context("spawn")
    burners = [ctx.Process(target=_burn, args=(60.0,), daemon=True) for _ in range(2)]
    for b in burners:
        b.start()
    try:
        busy, de_busy = _de_voltages(spec)
        busy2, _ = _de_voltages(spec)
    finally:
        for b in burners:
            b.terminate()
            b.join(timeout=10)
    np.testing.assert_array_equal(alone, busy)
    np.testing.assert_array_equal(alone, busy2)
    assert de_alone == de_busy
    assert de_alone["n_timed_out"] == 0


def test_outcomes_are_counted_separately():
    r = simulate(controller="fuzzy-de-pid:max_gen=2", damper="paper", road=ROAD, duration=1.0)
    de = r.metrics["de"]
    n = de["n_improved"] + de["n_max_gen"] + de["n_flat"] + de["n_timed_out"]
    assert n == de["steps"] == 1000
    assert de["n_timed_out"] == 0  # no budget: no clock
    assert de["n_improved"] > 0 and de["n_flat"] + de["n_max_gen"] > 0
    status = r["de_status"]
    assert set(np.unique(status)) <= {0.0, 1.0, 2.0}
    assert de["improved_fraction"] == pytest.approx(de["n_improved"] / n)
    # The generation cap is an outcome of its own: max_gen generations ran.
    assert np.all(r["de_generations"][status == 1.0] == 2)
    # A budget that is always exhausted makes every step time out and fall back.
    t = simulate(controller="fuzzy-de-pid:budget=1e-9", damper="paper", road=ROAD, duration=1.0)
    assert t.metrics["de"]["n_timed_out"] == 1000


def test_the_default_packs_no_clock():
    from semiactive.control.base import ControlContext
    from semiactive.control.fuzzy_de_pid import DeFp
    from semiactive.models import QuarterCar, SpencerDamper

    ctx = ControlContext(QuarterCar.preset("paper-sim"), SpencerDamper.preset("paper"), 1e-3, 2.25)
    for spec, budget in (("fuzzy-de-pid", 0.0), ("fuzzy-de-pid:budget=0.0005", 5e-4)):
        ctrl = parse_controller(spec)
        ctrl.setup(ctx)
        fp, _, _ = ctrl.packed_arrays()
        assert fp[DeFp.budget] == budget
        assert (fp[DeFp.tick] > 0) == (budget > 0)


def _observer_track(gain, force_measured, z0, model_damper=None):
    """Run the Fuzzy-DE-PID damper observer along a plant run; returns est and true z, F."""
    from semiactive.control import measurements as M
    from semiactive.control.base import ControlContext
    from semiactive.control.fuzzy_de_pid import (
        FORCE_SLOT,
        DeState,
        observer_force,
        observer_update,
    )
    from semiactive.models import QuarterCar, SpencerDamper

    r = simulate(controller="skyhook", damper="paper", road="iso8608:class=C,speed=20",
                 duration=1.0, seed=3)  # fmt: skip
    extra = f",model_damper={model_damper}" if model_damper else ""
    ctrl = parse_controller(f"fuzzy-de-pid:obs_gain={gain}{extra}")
    ctx = ControlContext(QuarterCar.preset("paper-sim"), SpencerDamper.preset("paper"), 1e-3, 2.25)
    ctrl.setup(ctx)
    fp, ip, st = ctrl.packed_arrays()
    data = ctrl.rollout_data(st)
    est = st[DeState.est : DeState.est + 3]
    dp = data[ctrl_dp_slice()]
    n = r.t.size
    z_est, f_err = np.zeros(n), np.zeros(n)
    for k in range(n):
        m = np.full(M.N_MEAS, np.nan)
        m[M.T], m[M.ZS], m[M.TRAVEL], m[M.TRAVEL_VEL] = (r.t[k], r["body_disp"][k],
                                                        r["susp_travel"][k], r["susp_vel"][k])  # fmt: skip
        m[M.U_EFF] = r["voltage_eff"][k]
        if force_measured:
            m[FORCE_SLOT] = r["damper_force"][k]  # the load-cell slot
        observer_update(est, st, m, fp, data, 1e-3)
        if k == 0:
            est[1] = z0  # a wrong initial estimate of the hysteretic state
        st[DeState.x_prev], st[DeState.xd_prev] = m[M.TRAVEL], m[M.TRAVEL_VEL]
        st[DeState.v_prev] = r["voltage"][k]
        z_est[k] = est[1]
        f, _ = observer_force(est, m[M.TRAVEL], m[M.TRAVEL_VEL], dp, 0.0)
        f_err[k] = f - r["damper_force"][k]
    return z_est, r["damper_z"], f_err, r["damper_force"]


def ctrl_dp_slice():
    from semiactive.control.fuzzy_de_pid import N_DP, RolloutData

    return slice(RolloutData.dp, RolloutData.dp + N_DP)


def test_observer_force_correction_and_nan_means_none():
    """The measured damper force corrects the observer; NaN (not measured) means open loop.

    f_err is the model's force after the step's correction minus the measured force, i.e.
    the force the internal model starts each horizon with.
    """
    from semiactive.models import SpencerDamper

    zm = SpencerDamper.preset("paper").z_max
    z_open, z_true, f_open, f_true = _observer_track(0.5, False, zm)
    z_gain0, _, _, _ = _observer_track(0.0, True, zm)
    np.testing.assert_array_equal(z_open, z_gain0)  # no force (NaN) == gain 0: open loop
    early = slice(1, 30)  # the first 30 ms after a wrong initial z

    def rms(a):
        return float(np.sqrt(np.mean(a**2)))

    z_one, _, f_one, _ = _observer_track(1.0, True, zm)
    assert rms(z_one[early] - z_true[early]) < 1e-3 * rms(z_open[early] - z_true[early])
    _, _, f_half, _ = _observer_track(0.5, True, zm)
    assert rms(f_half) < 0.5 * rms(f_open)
    assert rms(f_one) < 0.25 * rms(f_open)
    assert rms(f_one) / rms(f_true) < 0.005
    # A mismatched model damper: the correction moves the model force towards the measured
    # one as far as the model's z bound allows.
    # Runs start at equilibrium over zr(0), so there is no start transient: the remaining
    # error is the model mismatch itself, which a z correction reduces only in part.
    _, _, f_mis_open, _ = _observer_track(0.0, True, 0.0, "spencer1997")
    _, _, f_mis_half, _ = _observer_track(0.5, True, 0.0, "spencer1997")
    _, _, f_mis_one, _ = _observer_track(1.0, True, 0.0, "spencer1997")
    assert rms(f_mis_one[early]) < 0.9 * rms(f_mis_open[early])
    assert rms(f_mis_one) < rms(f_mis_half) < rms(f_mis_open)

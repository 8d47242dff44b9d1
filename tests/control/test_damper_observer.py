"""The damper-state observer against the plant it observes."""

import numpy as np
import pytest

from semiactive.base.errors import ConfigError
from semiactive.control import measurements as M
from semiactive.control.damper_observer import (
    ObsState,
    new_observer,
    observer_correct,
    observer_force,
    observer_measure,
    observer_reset,
    observer_set_voltage,
    observer_update,
)
from semiactive.models import SpencerDamper
from semiactive.simulation import simulate

ROAD = "iso8608:class=C,speed=20"


def _replay(res, damper, nsub=1):
    """Feed the run's true travel, rate and commands to an observer; its z, u and force."""
    dp = damper.kernel_dp()
    obs = new_observer(nsub)
    x, xd, v = res["susp_travel"], res["susp_vel"], res["voltage"]
    dt = float(res.t[1] - res.t[0])
    n = x.size
    z, u, f = np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        observer_update(obs, x[i], xd[i], v[i - 1] if i else 0.0, dt, dp)
        z[i], u[i] = obs[ObsState.z], obs[ObsState.u]
        f[i] = observer_force(obs, x[i], xd[i], dp)[0]
    return z, u, f


@pytest.mark.parametrize("damper", ["paper", "dyke-fit"])
def test_observer_tracks_the_plants_damper_with_ideal_measurements(damper):
    # Skyhook switches the voltage between 0 and v_max: the observer sees every transient.
    res = simulate(controller="skyhook", road=ROAD, damper=damper, duration=2.0, seed=1)
    d = SpencerDamper.preset(damper)
    z, u, f = _replay(res, d)
    zp, up, fp = res["damper_z"], res["voltage_eff"], res["damper_force"]
    rms = lambda a: float(np.sqrt(np.mean(a**2)))  # noqa: E731
    assert rms(z - zp) < 0.05 * d.z_max
    assert rms(u - up) < 0.02 * d.v_max
    # The plant's force includes the fluid inertia m_e*x'' (dyke-fit), which no travel
    # sensor gives; the observer's force is c1*y' + k1*x.
    assert rms(f - fp) < 0.05 * rms(fp), (rms(f - fp), rms(fp))
    # Finer integration inside the observer: closer still (the plant steps at h < 1 ms).
    z4, _, f4 = _replay(res, d, nsub=4)
    assert rms(f4 - fp) <= rms(f - fp) * 1.05


def test_load_cell_correction_pulls_a_wrong_state_towards_the_measured_force():
    d = SpencerDamper.preset("paper")
    dp = d.kernel_dp()
    obs = new_observer()
    observer_update(obs, 0.0, 0.0, 0.0, 1e-3, dp)  # initialise
    obs[ObsState.z] = 0.5 * d.z_max
    x, xd = 0.001, 0.2
    f_true = observer_force(obs, x, xd, dp)[0]
    obs[ObsState.z] = -0.5 * d.z_max  # wrong
    f_wrong = observer_force(obs, x, xd, dp)[0]
    c_par = 300.0
    keep = obs.copy()
    observer_correct(obs, x, xd, np.nan, 1.0, c_par, dp)
    assert np.array_equal(obs, keep)  # NaN: not measured
    observer_correct(obs, x, xd, f_true + c_par * xd, 0.0, c_par, dp)
    assert np.array_equal(obs, keep)  # gain 0: open loop
    observer_correct(obs, x, xd, f_true + c_par * xd, 0.5, c_par, dp)
    f_half = observer_force(obs, x, xd, dp)[0]
    assert f_half == pytest.approx(0.5 * (f_true + f_wrong), rel=1e-9)
    observer_correct(obs, x, xd, f_true + c_par * xd, 1.0, c_par, dp)
    assert observer_force(obs, x, xd, dp)[0] == pytest.approx(f_true, rel=1e-9)
    observer_set_voltage(obs, np.nan)
    assert obs[ObsState.u] == 0.0
    observer_set_voltage(obs, 1.5)
    assert obs[ObsState.u] == 1.5


def test_measure_reset_and_settings():
    d = SpencerDamper.preset("paper")
    dp = d.kernel_dp()
    obs = new_observer(3)
    meas = np.full(M.N_MEAS, np.nan)
    meas[M.DT] = 1e-3
    meas[M.ZS], meas[M.ZU], meas[M.TRAVEL_VEL] = 0.01, 0.004, 0.1
    x, xd = observer_measure(obs, meas, 0.0, dp, 0.5, 0.0)
    assert (x, xd) == (pytest.approx(0.006), 0.1)  # no travel sensor: zs - zu
    assert obs[ObsState.init] == 1.0 and obs[ObsState.y] == pytest.approx(0.006)
    meas[M.TRAVEL] = 0.0062
    meas[M.U_EFF] = 0.7
    observer_measure(obs, meas, 2.25, dp, 0.5, 0.0)
    assert obs[ObsState.u] == 0.7 and obs[ObsState.x_prev] == 0.0062
    assert obs[ObsState.z] != 0.0
    observer_reset(obs)
    assert obs[ObsState.init] == 0.0 and obs[ObsState.nsub] == 3.0
    observer_update(obs, np.nan, 0.1, 0.0, 1e-3, dp)  # no travel yet: stays uninitialised
    assert obs[ObsState.init] == 0.0
    observer_update(obs, 0.002, 0.1, 0.0, 1e-3, dp)
    assert obs[ObsState.init] == 1.0 and obs[ObsState.y] == 0.002
    with pytest.raises(ConfigError, match="observer.nsub"):
        new_observer(0)

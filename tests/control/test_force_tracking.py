"""Force-tracking continuous skyhook / groundhook / hybrid (inverse model + observer)."""

import numpy as np
import pytest

from semiactive.base.errors import ConfigError, SpecError
from semiactive.control import measurements as M
from semiactive.control.base import ControlContext
from semiactive.control.damper_observer import ObsState, new_observer, observer_measure
from semiactive.control.force_tracking import TrackingHybrid, damper_block
from semiactive.control.kinds import Kind
from semiactive.control.laws import Hybrid
from semiactive.control.registry import parse_controller
from semiactive.models import QuarterCar, SpencerDamper
from semiactive.models.inverse import command_for, effective_voltage_for, force_range
from semiactive.simulation import simulate

CAR = QuarterCar.preset("paper-sim")
DAMPER = SpencerDamper.preset("paper")
PERIOD = 1e-3
C_PAR = 120.0
CTX = ControlContext(CAR, DAMPER, PERIOD, 2.25, parallel_damping=C_PAR)
DP = tuple(float(v) for v in damper_block(DAMPER, 2.25))
ROAD = "iso8608:class=C,speed=20"


def _rows(n, seed):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * PERIOD
    m = np.full((n, M.N_MEAS), np.nan)
    m[:, M.T], m[:, M.DT] = t, PERIOD
    ph = rng.uniform(0, 2 * np.pi, 4)
    m[:, M.VS] = 0.15 * np.sin(2 * np.pi * 1.2 * t + ph[0]) + 0.03 * np.sin(2 * np.pi * 7 * t)
    m[:, M.VU] = 0.2 * np.sin(2 * np.pi * 10 * t + ph[1]) + 0.1 * np.sin(2 * np.pi * 1.2 * t)
    vrel = m[:, M.VS] - m[:, M.VU]
    m[:, M.TRAVEL_VEL] = vrel
    m[:, M.TRAVEL] = np.cumsum(vrel) * PERIOD
    return m


def twin_f_des(vs, vu, alpha, c_sky, c_gnd):
    vrel = vs - vu
    sky = np.where(vs * vrel > 0, alpha * c_sky * vs, 0.0)
    gnd = np.where(-vu * vrel > 0, -(1 - alpha) * c_gnd * vu, 0.0)
    return sky + gnd


@pytest.mark.parametrize(
    "spec,alpha,lag",
    [("skyhook:mode=continuous,c_sky=3000", 1.0, True),
     ("groundhook:mode=continuous,c_gnd=2500,lag=false", 0.0, False),
     ("hybrid:alpha=0.4,mode=continuous,c_sky=3000,c_gnd=2000", 0.4, True)],
)  # fmt: skip
def test_law_matches_its_twin(spec, alpha, lag):
    rows = _rows(1200, 1)
    c = parse_controller(spec)
    assert isinstance(c, TrackingHybrid) and c.kind is Kind.HYBRID_FT
    c.setup(CTX)
    c.reset()
    c_sky, c_gnd = c.c_sky, c.c_gnd
    obs = new_observer()
    v_prev = 0.0
    n_mid = 0
    for row in rows:
        v = c.step(M.Measurement.from_array(row))
        f_des_log, u_t_log = c.log()
        x, xd = observer_measure(obs, row, v_prev, DP, 0.5, C_PAR)
        f_des = float(twin_f_des(row[M.VS], row[M.VU], alpha, c_sky, c_gnd))
        assert f_des_log == pytest.approx(f_des, rel=1e-14, abs=1e-12)
        u_t = effective_voltage_for(f_des - C_PAR * xd, x, xd, obs[ObsState.y], obs[ObsState.z],
                                    DP)  # fmt: skip
        assert u_t_log == pytest.approx(u_t, abs=1e-12)
        expect = command_for(u_t, obs[ObsState.u], PERIOD, DP) if lag else u_t
        assert v == pytest.approx(expect, abs=1e-12)
        n_mid += 0.0 < v < 2.25
        v_prev = v
    assert n_mid > 20  # force tracking, not only the end voltages


def test_registry_forms_and_errors():
    c = parse_controller("skyhook:mode=continuous")
    assert isinstance(c, TrackingHybrid) and (c.alpha, c.lag, c.obs_gain) == (1.0, True, 0.5)
    assert parse_controller("groundhook:mode=continuous").alpha == 0.0
    assert c.config()["force"] == "inverse-model"
    lin = parse_controller("skyhook:mode=continuous,f_gain=400")  # the linear form stays
    assert type(lin) is Hybrid and lin.kind is Kind.HYBRID and lin.f_gain == 400.0
    assert type(parse_controller("skyhook")) is Hybrid  # on-off: unchanged
    for spec, exc, match in [
        ("skyhook:lag=false", SpecError, "lag.*mode=continuous"),
        ("skyhook:mode=continuous,f_gain=400,obs_gain=0.2", SpecError, "obs_gain"),
        ("hybrid:alpha=0.5,mode=continuous,obs_gain=2", ConfigError, r"controller\.obs_gain"),
        ("hybrid:alpha=1.5,mode=continuous", ConfigError, r"controller\.alpha"),
        ("skyhook:mode=continuous,c_sky=-3", ConfigError, r"controller\.c_sky"),
    ]:
        with pytest.raises(exc, match=match) as e:
            parse_controller(spec)
        assert "\n" not in str(e.value)
    with pytest.raises(ConfigError, match="not passive"):
        t = TrackingHybrid()
        t.setup(ControlContext(CAR, None, PERIOD, 0.0))
        t.reset()


def test_closed_loop_tracks_the_force_and_beats_on_off_skyhook():
    """ISO C, 20 m/s, ideal sensors, 2.5 s.  Where the command is not saturated the driver
    reaches the aimed voltage after one period (measured 1e-4 V RMS; without the lag
    inversion 0.35 V); the plant's force follows the desired force clipped to the reachable
    range (measured 11 % RMS of the force); the weighted body acceleration is below on-off
    skyhook's (measured 0.65 of it)."""
    kw = dict(vehicle="paper-sim", damper="paper", road=ROAD, duration=2.5, seed=1)
    onoff = simulate(controller="skyhook", **kw).metrics["rms_body_acc_wk"]
    errs = {}
    for lag in ("true", "false"):
        r = simulate(controller=f"skyhook:mode=continuous,lag={lag}", **kw)
        ut, ue, v = r["u_target"], r["voltage_eff"], r["voltage"]
        mid = (v[:-1] > 0) & (v[:-1] < 2.25)
        errs[lag] = float(np.sqrt(np.mean((ue[1:] - ut[:-1])[mid] ** 2)))
        if lag == "true":
            assert r.metrics["rms_body_acc_wk"] < 0.85 * onoff
            dp = DAMPER.kernel_dp()
            x, xd, y, z = r["susp_travel"], r["susp_vel"], r["damper_y"], r["damper_z"]
            rng_ = np.array([force_range(*s, dp)[:2] for s in zip(x, xd, y, z, strict=True)])
            wanted = np.clip(r["f_des"], rng_[:, 0], rng_[:, 1])
            force = r["damper_force"]
            assert np.sqrt(np.mean((force - wanted) ** 2)) < 0.2 * np.sqrt(np.mean(force**2))
    assert errs["true"] < 1e-2 and errs["false"] > 10 * errs["true"]

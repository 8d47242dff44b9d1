"""ADD and mixed SH-ADD against plain-numpy twins; options; closed loop."""

import math

import numpy as np
import pytest

from semiactive.base.errors import ConfigError, SpecError
from semiactive.control import measurements as M
from semiactive.control.base import ControlContext
from semiactive.control.damper_observer import (
    ObsState,
    new_observer,
    observer_force,
    observer_measure,
)
from semiactive.control.force_tracking import damper_block
from semiactive.control.registry import parse_controller
from semiactive.control.sh_add import ALPHA_DEFAULT
from semiactive.models import QuarterCar, SpencerDamper
from semiactive.models.inverse import command_for, effective_voltage_for
from semiactive.simulation import simulate

CAR = QuarterCar.preset("paper-sim")
DAMPER = SpencerDamper.preset("paper")
PERIOD = 1e-3
C_PAR = 150.0
CTX = ControlContext(CAR, DAMPER, PERIOD, 2.25, parallel_damping=C_PAR)
# The controllers' packed damper: a DamperVh block (the same code for every damper model).
DP = tuple(float(v) for v in damper_block(DAMPER, 2.25))
ROAD = "iso8608:class=C,speed=20"


def _random_meas(rng, n):
    """Independent random measurement vectors (the on-off laws keep no state)."""
    m = np.full((n, M.N_MEAS), np.nan)
    m[:, M.DT] = PERIOD
    m[:, M.AS] = rng.normal(0.0, 2.0, n)
    m[:, M.VS] = rng.normal(0.0, 0.1, n)
    m[:, M.VU] = rng.normal(0.0, 0.3, n)
    m[:, M.TRAVEL_VEL] = m[:, M.VS] - m[:, M.VU] + rng.normal(0.0, 0.01, n)
    return m


def _trajectory(rng, n):
    """A smooth travel record (two sines and noise-free rate) as measurement vectors."""
    t = np.arange(n) * PERIOD
    w1, w2 = 2 * np.pi * 1.3, 2 * np.pi * 9.0
    a1, a2 = rng.uniform(0.005, 0.02), rng.uniform(0.001, 0.004)
    m = np.full((n, M.N_MEAS), np.nan)
    m[:, M.T], m[:, M.DT] = t, PERIOD
    m[:, M.TRAVEL] = a1 * np.sin(w1 * t) + a2 * np.sin(w2 * t + 1.0)
    m[:, M.TRAVEL_VEL] = a1 * w1 * np.cos(w1 * t) + a2 * w2 * np.cos(w2 * t + 1.0)
    m[:, M.AS] = rng.normal(0.0, 2.0, n)
    m[:, M.VS] = rng.normal(0.0, 0.1, n)
    return m


def _run(spec, rows):
    c = parse_controller(spec)
    c.setup(CTX)
    c.reset()
    v, logs = [], []
    for row in rows:
        v.append(c.step(M.Measurement.from_array(row)))
        logs.append(c.log())
    return c, np.array(v), np.array(logs)


# --- twins ------------------------------------------------------------------------


def twin_add(a_s, v_rel, v_max=2.25):
    return np.where(a_s * v_rel > 0.0, v_max, 0.0)


def twin_sh_add(a_s, v_s, v_rel, alpha, v_max=2.25):
    sky = v_s * v_rel > 0.0
    add = a_s * v_rel > 0.0
    return np.where(a_s**2 <= alpha**2 * v_s**2, sky, add) * v_max


def test_add_onoff_matches_its_twin():
    m = _random_meas(np.random.default_rng(1), 3000)
    _, v, logs = _run("add", m)
    np.testing.assert_array_equal(v, twin_add(m[:, M.AS], m[:, M.TRAVEL_VEL]))
    np.testing.assert_array_equal(logs[:, 0], v / 2.25)
    assert 0.3 < np.mean(v > 0) < 0.7


@pytest.mark.parametrize("alpha", [ALPHA_DEFAULT, 3.0, 60.0])
def test_sh_add_two_sensor_matches_its_twin_and_uses_both_branches(alpha):
    m = _random_meas(np.random.default_rng(2), 3000)
    _, v, logs = _run(f"sh-add:alpha={alpha!r}", m)
    a_s, v_s, v_rel = m[:, M.AS], m[:, M.VS], m[:, M.TRAVEL_VEL]
    np.testing.assert_array_equal(v, twin_sh_add(a_s, v_s, v_rel, alpha))
    sh_region = a_s**2 <= alpha**2 * v_s**2
    assert 0.02 < np.mean(sh_region) < 0.98  # both tests are exercised
    # Where SH and ADD disagree the region decides (the law is not one of them).
    differ = (v_s * v_rel > 0) != (a_s * v_rel > 0)
    assert np.any(differ & sh_region) and np.any(differ & ~sh_region)
    np.testing.assert_array_equal(logs[:, 2], a_s)
    np.testing.assert_array_equal(logs[:, 3], v_s)


def test_default_alpha_is_the_documented_crossover():
    assert ALPHA_DEFAULT == pytest.approx(2 * math.pi * 1.8)
    assert parse_controller("sh-add").alpha == ALPHA_DEFAULT


def _observer_replay(rows, commands, dp):
    """The damper observer fed the rows and the commands held (the compiled observer,
    tested against the plant in test_damper_observer.py); its state after each row."""
    obs = new_observer()
    out = []
    v_prev = 0.0
    for row, v in zip(rows, commands, strict=True):
        x, xd = observer_measure(obs, row, v_prev, dp, 0.5, C_PAR)
        out.append((x, xd, obs.copy()))
        v_prev = v
    return out


@pytest.mark.parametrize("mode", ["onoff", "force"])
def test_sh_add_one_sensor_matches_its_twin(mode):
    rows = _trajectory(np.random.default_rng(3), 1500)
    alpha = 12.0
    _, v, logs = _run(f"sh-add:sensors=1,alpha={alpha},f_hp=0.3,mode={mode},c_max=3000", rows)
    dp = DP
    vs_hat = 0.0
    w_hp = 2 * np.pi * 0.3
    n_sky = n_add = 0
    for i, (x, xd, obs) in enumerate(_observer_replay(rows, v, dp)):
        assert x == rows[i, M.TRAVEL] and xd == rows[i, M.TRAVEL_VEL]
        f = observer_force(obs, x, xd, dp)[0] + C_PAR * xd
        a_s = -(CAR.ks * x + f) / CAR.ms
        vs_hat = (vs_hat + PERIOD * a_s) / (1.0 + PERIOD * w_hp)
        assert logs[i, 2] == pytest.approx(a_s, rel=1e-12, abs=1e-12)
        assert logs[i, 3] == pytest.approx(vs_hat, rel=1e-12, abs=1e-15)
        sky_region = a_s**2 <= alpha**2 * vs_hat**2
        on = (vs_hat * xd > 0) if sky_region else (a_s * xd > 0)
        n_sky += sky_region
        n_add += not sky_region
        assert logs[i, 0] == float(on)
        if mode == "onoff":
            assert v[i] == (2.25 if on else 0.0)
        else:
            f_des = (3000.0 if on else 0.0) * xd
            assert logs[i, 1] == f_des
            u_t = effective_voltage_for(f_des - C_PAR * xd, x, xd, obs[ObsState.y],
                                        obs[ObsState.z], dp)  # fmt: skip
            assert v[i] == pytest.approx(command_for(u_t, obs[ObsState.u], PERIOD, dp), abs=1e-12)
    assert n_sky > 100 and n_add > 100


def test_add_force_mode_tracks_c_times_travel_rate_through_the_inverse_model():
    rows = _trajectory(np.random.default_rng(4), 800)
    _, v, logs = _run("add:mode=force,c_min=200,c_max=3500,lag=false", rows)
    dp = DP
    for i, (x, xd, obs) in enumerate(_observer_replay(rows, v, dp)):
        on = rows[i, M.AS] * xd > 0
        f_des = (3500.0 if on else 200.0) * xd
        assert logs[i, 1] == f_des
        u_t = effective_voltage_for(f_des - C_PAR * xd, x, xd, obs[ObsState.y], obs[ObsState.z],
                                    dp)  # fmt: skip
        assert v[i] == pytest.approx(u_t, abs=1e-12)  # lag=false: the effective voltage
    assert 0.0 < np.mean(v) < 2.25


# --- options ------------------------------------------------------------------------


@pytest.mark.parametrize(
    "spec,exc,match",
    [
        ("add:mode=bogus", ConfigError, r"controller\.mode: value 'bogus'"),
        ("add:c_max=-1", ConfigError, r"controller\.c_max"),
        ("add:c_min=2000,c_max=1000", ConfigError, r"controller\.c_max: value 1000.*>= c_min"),
        ("add:obs_gain=2", ConfigError, r"controller\.obs_gain"),
        ("add:alpha=3", SpecError, "alpha"),
        ("sh-add:sensors=3", ConfigError, r"controller\.sensors"),
        ("sh-add:sensors=1.5", SpecError, "sensors"),
        ("sh-add:alpha=0", ConfigError, r"controller\.alpha"),
        ("sh-add:f_hp=-1", ConfigError, r"controller\.f_hp"),
        ("sh-add:lag=maybe", SpecError, "lag"),
    ],
)
def test_bad_options_give_one_line_errors(spec, exc, match):
    with pytest.raises(exc, match=match) as e:
        parse_controller(spec)
    assert "\n" not in str(e.value)


def test_options_reach_the_controller_and_its_config():
    c = parse_controller("sh-add:sensors=1,alpha=9,f_hp=0.5,mode=force,c_min=100,c_max=3000")
    assert c.config() == {"type": "sh-add", "mode": "force", "c_min": 100.0, "c_max": 3000.0,
                          "lag": True, "obs_gain": 0.5, "alpha": 9.0, "sensors": 1,
                          "f_hp": 0.5}  # fmt: skip
    assert c.requires == ("susp_travel",)
    assert parse_controller("sh-add").requires == ("body_acc", "susp_travel")
    assert parse_controller("add").config() == {"type": "add", "mode": "onoff"}
    with pytest.raises(ConfigError, match="not passive"):
        c.setup(ControlContext(CAR, None, PERIOD, 0.0))
        c.reset()


def test_sensor_requirements_are_checked_and_the_one_sensor_form_runs_on_a_travel_sensor():
    travel_only = {"preset": "car", "body_acc": False, "wheel_acc": False}
    with pytest.raises(ConfigError, match="body_acc"):
        simulate(controller="sh-add", road=ROAD, sensors=travel_only, duration=1.0)
    r = simulate(controller="sh-add:sensors=1", road=ROAD, sensors=travel_only, duration=1.0)
    assert np.all(np.isfinite(r["voltage"]))


# --- closed loop ------------------------------------------------------------------------


def test_closed_loop_runs_are_finite_and_beat_the_stiff_damper():
    """ISO C at 20 m/s, paper-sim, paper damper, 2.5 s: every law finite, far below the
    damper held at v_max in weighted body acceleration (measured: 0.47-0.49 of it), and the
    one-sensor form close to the two-sensor one (measured within 1 %)."""
    kw = dict(vehicle="paper-sim", damper="paper", road=ROAD, duration=2.5, settle=0.5, seed=1)
    stiff = simulate(controller="constant:voltage=2.25", **kw).metrics["rms_body_acc_wk"]
    acc = {}
    for spec in ("add", "add:mode=force", "sh-add", "sh-add:sensors=1"):
        r = simulate(controller=spec, **kw)
        for col in ("body_acc", "voltage", "susp_travel"):
            assert np.all(np.isfinite(r[col])), (spec, col)
        acc[spec] = r.metrics["rms_body_acc_wk"]
        assert acc[spec] < 0.7 * stiff, (spec, acc[spec], stiff)
    assert acc["sh-add:sensors=1"] == pytest.approx(acc["sh-add"], rel=0.05)

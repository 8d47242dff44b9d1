"""Kalman estimator: discretisation, gain (python-control, doubling), filter vs numpy twin."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import quad_vec, solve_ivp
from sensing_naive import kalman_sequence, riccati_doubling

from semiactive.base.errors import ConfigError
from semiactive.base.rng import rng_new
from semiactive.models.damper import SpencerDamper
from semiactive.models.reference import damper_ode
from semiactive.models.vehicle import QuarterCar
from semiactive.sensing import N_CHANNELS, Ch, SensorSet, new_sensor_state, sensor_step
from semiactive.sensing.estimator import (
    N00,
    NX,
    EstOut,
    KfX,
    KfY,
    design_estimator,
    estimator_step,
    highpass,
    linear_model,
)

DT = 1e-3
CAR = QuarterCar.preset("paper-sim")
DAMPER = SpencerDamper.resolve("paper")


def design(preset="car", **kw):
    damper = kw.pop("damper", DAMPER)
    return design_estimator(CAR, damper, SensorSet.preset(preset), DT, **kw)


def test_discretisation_against_quadrature():
    est = design("car")
    a, b, g, c, d = linear_model(CAR, est.c_lin)
    a[KfX.zr, KfX.zr] = -2 * np.pi * N00 * 20.0
    # Ad only from the quarter-car part (fe and bias blocks as designed are checked via Ad);
    # the physical block of the filter's model (the sensor states follow it, they do not
    # feed it back).
    assert not est.ad[:NX, NX:].any() and not est.ad[NX:, NX:].diagonal(1).any()
    ad = est.ad[:NX, :NX]
    # Bd = int_0^dt e^{A s} ds B, by adaptive quadrature.
    a_full = scipy.linalg.logm(ad).real / DT
    bd = quad_vec(lambda s: scipy.linalg.expm(a_full * s) @ b, 0, DT, epsabs=1e-16)[0]
    np.testing.assert_allclose(est.bd[:NX], bd, rtol=1e-6, atol=1e-14)
    np.testing.assert_allclose(a_full[:5, :5], a[:5, :5], rtol=1e-6, atol=1e-6)


def test_road_noise_gives_the_iso_variance():
    # The stationary road-state variance of the design equals pi n0^2 Gd(n0)/(2 n00).
    est = design("car")
    q = est.info["road_intensity"]
    a = 2 * np.pi * N00 * 20.0
    gd0 = 256e-6
    assert q / (2 * a) == pytest.approx(np.pi * 0.1**2 * gd0 / (2 * N00), rel=1e-12)


@pytest.mark.parametrize("preset", ["car", "car+force", "paper-rig"])
def test_gain_against_python_control_dlqe(preset):
    control = pytest.importorskip("control")
    est = design(preset)
    rows = [getattr(KfY, r) for r in est.rows]
    cs = est.c[rows]
    lq, pq, _ = control.dlqe(est.ad, np.eye(est.ad.shape[0]), cs, est.qd, est.r)
    # dlqe is the predictor form: L = Ad K with K our current-estimate gain.
    np.testing.assert_allclose(np.asarray(pq), est.p, rtol=1e-6, atol=1e-12 * np.abs(est.p).max())
    np.testing.assert_allclose(np.asarray(lq), est.ad @ est.gain[:, rows], rtol=1e-5,
                               atol=1e-9 * np.abs(lq).max())  # fmt: skip
    # Columns of absent rows are zero.
    unused = [getattr(KfY, r) for r in KfY._fields[:-1] if r not in est.rows]
    assert not est.gain[:, unused].any()


@pytest.mark.parametrize("preset", ["car", "car+force"])
def test_gain_against_doubling_algorithm(preset):
    est = design(preset)
    rows = [getattr(KfY, r) for r in est.rows]
    cs = est.c[rows]
    p = riccati_doubling(est.ad, cs, est.qd, est.r)
    np.testing.assert_allclose(p, est.p, rtol=1e-6, atol=1e-10 * np.abs(p).max())
    k = p @ cs.T @ np.linalg.inv(cs @ p @ cs.T + est.r)
    np.testing.assert_allclose(est.gain[:, rows], k, rtol=1e-5, atol=1e-9 * np.abs(k).max())
    # The filter is stable.
    closed = (np.eye(est.ad.shape[0]) - est.gain[:, rows] @ cs) @ est.ad
    assert np.abs(np.linalg.eigvals(closed)).max() < 1.0


def _record(n=1500, seed=4):
    """A short closed-loop record of the true channels (constant 1 V, ISO C road)."""
    from semiactive import simulate

    r = simulate(controller="constant:voltage=1.0", road="iso8608:class=C,speed=20",
                 duration=n * DT, seed=seed)  # fmt: skip
    truth = np.zeros((n, N_CHANNELS))
    truth[:, Ch.body_acc] = r["body_acc"]
    truth[:, Ch.wheel_acc] = r["wheel_acc"]
    truth[:, Ch.susp_travel] = r["susp_travel"]
    truth[:, Ch.damper_force] = r["damper_force"]
    truth[:, Ch.road] = r["road"]
    truth[:, Ch.command] = r["voltage_eff"]
    return r, truth


def _run_estimator(est, sensors, truth, v, seed=1):
    n = truth.shape[0]
    sfp, st, rng = sensors.packed(DT), new_sensor_state(), rng_new(seed)
    efp, es = est.packed(), est.new_state()
    ys = np.empty((n, N_CHANNELS))
    outs = np.empty((n, EstOut.size))
    fs = np.empty(n)
    y = np.empty(N_CHANNELS)
    o = np.empty(EstOut.size)
    for i in range(n):
        sensor_step(sfp, st, rng, np.ascontiguousarray(truth[i]), y)
        fs[i] = estimator_step(efp, es, y, v[i - 1] if i else 0.0, o)
        ys[i], outs[i] = y, o
    return ys, outs, fs


@pytest.mark.parametrize("preset", ["car", "car+force", "paper-rig"])
def test_filter_sequence_matches_numpy_twin(preset):
    r, truth = _record()
    sensors = SensorSet.preset(preset)
    est = design(preset)
    ys, outs, fs = _run_estimator(est, sensors, truth, r["voltage"])
    want = kalman_sequence(est, ys, fs)
    for name in ("body_vel", "wheel_vel", "susp_vel", "damper_force"):
        np.testing.assert_allclose(outs[:, getattr(EstOut, name)], want[name], rtol=1e-9,
                                   atol=1e-12, err_msg=name)  # fmt: skip
    for name in ("body_disp", "wheel_disp", "road"):
        np.testing.assert_allclose(outs[:, getattr(EstOut, name)], want[name], rtol=1e-7,
                                   atol=1e-10, err_msg=name)  # fmt: skip
    if preset == "car+force":
        np.testing.assert_array_equal(fs, ys[:, Ch.damper_force])  # the load cell is the input


def test_predicted_force_follows_the_damper_model():
    # Without a load cell the force input is Spencer's model under the travel and rate the
    # estimator used; check it against solve_ivp of the reference model on the same motion
    # (piecewise linear between control steps, the previous voltage held).
    from semiactive.models.reference import spencer_rhs_reference
    from semiactive.sensing import Channel

    r, truth = _record(n=1000)
    r, truth = r, truth[:400]
    sensors = SensorSet({"body_acc": Channel(), "wheel_acc": Channel(), "susp_travel": Channel()})
    est = design_estimator(CAR, DAMPER, sensors, DT)
    ys, outs, fs = _run_estimator(est, sensors, truth, r["voltage"])
    x = ys[:, Ch.susp_travel]
    xd = outs[:, EstOut.susp_vel]
    t = np.arange(x.size) * DT
    v_held = np.concatenate([[0.0], r["voltage"][:-1]])  # voltage acting on (t_{k-1}, t_k]

    def motion(tt):
        k = min(int(tt / DT), x.size - 2)
        w = tt / DT - k
        return x[k] + w * (x[k + 1] - x[k]), xd[k] + w * (xd[k + 1] - xd[k])

    def voltage(tt):
        return v_held[min(int(np.ceil(tt / DT - 1e-9)), x.size - 1)]

    sol = solve_ivp(damper_ode(DAMPER, motion, voltage), (0, t[-1]), [x[0], 0.0, 0.0],
                    t_eval=t, method="LSODA", rtol=1e-8, atol=1e-10, max_step=DT / 4)  # fmt: skip
    # Dynamic force (preload balanced): c1 y' + k1 x = F_ref + k1 x0.
    f_ref = np.array([spencer_rhs_reference(DAMPER, x[i], xd[i], *sol.y[:, i], v_held[i])[3]
                      for i in range(x.size)]) + DAMPER.k1 * DAMPER.x0  # fmt: skip
    err = np.sqrt(np.mean((fs[50:] - f_ref[50:]) ** 2)) / np.sqrt(np.mean(f_ref[50:] ** 2))
    assert err < 0.02


def test_deterministic_and_estimates_reasonable():
    r, truth = _record(n=3000, seed=2)
    est = design("car")
    sensors = SensorSet.preset("car")
    a = _run_estimator(est, sensors, truth, r["voltage"], seed=3)[1]
    b = _run_estimator(est, sensors, truth, r["voltage"], seed=3)[1]
    np.testing.assert_array_equal(a, b)
    sl = slice(1000, None)
    ref = r["body_vel"][sl]
    nrmse = np.sqrt(np.mean((a[sl, EstOut.body_vel] - ref) ** 2)) / np.sqrt(np.mean(ref**2))
    assert nrmse < 0.2


def test_highpass_definition():
    from scipy.signal import freqz

    from semiactive.sensing.estimator import highpass_coefficient

    t = np.arange(20000) * DT
    trend = 0.3 + 0.01 * t
    y = highpass(trend, 0.5, DT)
    assert y[0] == 0.0 and np.abs(y[10000:]).max() < 1e-6  # offset and ramp removed
    # A sine passes with the frequency response of (a (1 - z^-1) / (1 - a z^-1))^2.
    a = highpass_coefficient(0.5, DT)
    assert a == pytest.approx(1 / (1 + 2 * np.pi * 0.5 * DT))
    w = 2 * np.pi * 5.0 * DT
    _, h = freqz([a, -a], [1.0, -a], worN=[w])
    h2 = h[0] ** 2
    y = highpass(np.sin(2 * np.pi * 5 * t), 0.5, DT)
    want = np.abs(h2) * np.sin(2 * np.pi * 5 * t + np.angle(h2))
    assert np.abs(y[10000:] - want[10000:]).max() < 1e-6
    assert 0.98 < np.abs(h2) < 1.0  # nearly unity at 10 fc


def test_bad_design_input():
    with pytest.raises(ConfigError, match="estimator.disp_cutoff_hz"):
        design("car", disp_cutoff_hz=0.0)
    with pytest.raises(ConfigError, match="estimator.dt"):
        design_estimator(CAR, DAMPER, SensorSet.preset("car"), -1.0)


def test_passive_car_design():
    est = design("car", damper=None)
    assert not est.mr and est.c_lin == CAR.cs

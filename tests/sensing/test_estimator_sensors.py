"""The estimator's model of the sensors' anti-alias filter and delay (issue 24).

References: the sensor kernel itself (noise-free channels: the augmented model must reproduce
:func:`sensor_step`'s outputs sample by sample), a from-scratch numpy construction of the
augmented matrices (``sensing_naive.sensor_augmented``), and the filter of before (no
filter and no delay in the channels: the same design, bit for bit).
"""

from __future__ import annotations

import numpy as np
import pytest
from sensing_naive import sensor_augmented

from semiactive.base.rng import rng_new
from semiactive.models.damper import SpencerDamper
from semiactive.models.vehicle import QuarterCar
from semiactive.sensing import (
    N_CHANNELS,
    Ch,
    Channel,
    SensorSet,
    new_sensor_state,
    sensor_step,
)
from semiactive.sensing.estimator import NX, ROW_CHANNEL, EstOut, KfY, design_estimator

DT = 1e-3
CAR = QuarterCar.preset("paper-sim")
DAMPER = SpencerDamper.resolve("paper")


def _mixed_set(noise: bool = False) -> SensorSet:
    """Every kind of row: filter and delay 1, delay only (3), filter only, delay 2 + filter."""

    def ch(fs, cutoff, delay, rms):
        return Channel(noise_rms=rms if noise else 0.0, full_scale=fs, cutoff_hz=cutoff,
                       delay=delay)  # fmt: skip

    return SensorSet({
        "body_acc": ch(1e3, 200.0, 1, 0.02),
        "wheel_acc": ch(1e4, None, 3, 0.05),
        "susp_travel": ch(1.0, 150.0, 0, 5e-5),
        "road": ch(1.0, 100.0, 2, 5e-5),
    })  # fmt: skip


def test_augmented_matrices_against_construction_from_definition():
    sensors = _mixed_set()
    est = design_estimator(CAR, DAMPER, sensors, DT)
    base = design_estimator(CAR, DAMPER, sensors, DT, model_sensors=False)
    a, b, c, d = sensor_augmented(base.ad, base.bd, base.c, base.d, sensors, DT)
    assert est.n_z == NX + 1 + 3 + 1 + 2
    np.testing.assert_allclose(est.ad, a, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(est.bd, b, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(est.c, c, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(est.d, d, rtol=1e-12, atol=1e-15)


def test_augmented_model_reproduces_the_sensor_kernel():
    # Noise-free channels with filters and delays: propagate the filter's model z_{k+1} =
    # Ad z_k + Bd F_k under a random force and the physical state's own dynamics; the true
    # channel values c x_k + d F_k through sensor_step must equal c z_k + d F_k of the model.
    sensors = _mixed_set()
    est = design_estimator(CAR, DAMPER, sensors, DT)
    base = design_estimator(CAR, DAMPER, sensors, DT, model_sensors=False)
    rng = np.random.default_rng(3)
    n = 300
    f = 300.0 * rng.standard_normal(n)
    x = np.zeros(NX)
    x[:5] = 1e-2 * rng.standard_normal(5)
    x[6:] = [0.01, -0.02]  # biases
    sfp, sst, srng = sensors.packed(DT), new_sensor_state(), rng_new(1)
    y = np.empty(N_CHANNELS)
    rows = [getattr(KfY, r) for r in est.rows]
    chans = [ROW_CHANNEL[r] for r in est.rows]
    z = None
    worst = 0.0
    for k in range(n):
        truth = np.zeros(N_CHANNELS)
        truth[chans] = base.c[rows] @ x + base.d[rows] * f[k]
        sensor_step(sfp, sst, srng, truth, y)
        if z is None:  # the channels start in steady state: so do the sensor states
            z = np.zeros(est.n_z)
            z[:NX] = x
            for row, at, cnt, _, _ in est.lags:
                z[at : at + cnt] = truth[ROW_CHANNEL[row]]
        pred = est.c[rows] @ z + est.d[rows] * f[k]
        scale = np.abs(y[chans]).max()
        worst = max(worst, np.abs(pred - y[chans]).max() / scale)
        z = est.ad @ z + est.bd * f[k]
        x = base.ad @ x + base.bd * f[k]
    assert worst < 1e-9
    # and the physical block of z is the plant's own state
    np.testing.assert_allclose(z[:NX], x, rtol=1e-9, atol=1e-12)


def test_without_filter_and_delay_the_filter_is_unchanged():
    # Channels with neither: the design is the filter of before, bit for bit.
    sensors = SensorSet({
        "body_acc": Channel(noise_rms=0.02, full_scale=50.0, bits=16),
        "wheel_acc": Channel(noise_rms=0.05, full_scale=500.0, bits=16),
        "susp_travel": Channel(noise_rms=5e-5, full_scale=0.1, bits=16),
    })  # fmt: skip
    est = design_estimator(CAR, DAMPER, sensors, DT)
    old = design_estimator(CAR, DAMPER, sensors, DT, model_sensors=False)
    assert est.n_z == NX and est.lags == ()
    np.testing.assert_array_equal(est.packed(), old.packed())


def test_gain_is_the_dare_of_the_augmented_model():
    import scipy.linalg

    est = design_estimator(CAR, DAMPER, SensorSet.preset("car"), DT)
    rows = [getattr(KfY, r) for r in est.rows]
    cs = est.c[rows]
    # Riccati equation residual of the a-priori covariance, and stability of the filter.
    p = est.p
    s = cs @ p @ cs.T + est.r
    res = est.ad @ (p - p @ cs.T @ np.linalg.solve(s, cs @ p)) @ est.ad.T + est.qd - p
    assert np.abs(res).max() < 1e-9 * np.abs(p).max()
    closed = (np.eye(est.n_z) - est.gain[:, rows] @ cs) @ est.ad
    assert np.abs(np.linalg.eigvals(closed)).max() < 1.0
    assert np.allclose(scipy.linalg.solve_discrete_are(est.ad.T, cs.T, est.qd, est.r), p)


def _record(n, seed):
    from semiactive import simulate

    r = simulate(controller="constant:voltage=1.0", road="iso8608:class=C,speed=20",
                 duration=n * DT, seed=seed)  # fmt: skip
    truth = np.zeros((n, N_CHANNELS))
    for name in ("body_acc", "wheel_acc", "susp_travel", "damper_force", "road"):
        truth[:, getattr(Ch, name)] = r[name]
    truth[:, Ch.command] = r["voltage_eff"]
    return r, truth


def _nrmse(est, true):
    return np.sqrt(np.mean((est - true) ** 2)) / np.sqrt(np.mean(true**2))


@pytest.mark.parametrize("seed", [1, 2])
def test_modelling_the_delay_lowers_the_velocity_errors(seed):
    # The `car` set (200 Hz filter, one sample delay) on an ISO C road: the wheel-velocity
    # error falls by a third at least, the body-velocity error does not grow.
    from semiactive.sensing.estimator import estimator_step

    n = 4000
    r, truth = _record(n, seed)
    sensors = SensorSet.preset("car")
    errs = {}
    for model in (True, False):
        est = design_estimator(CAR, DAMPER, sensors, DT, model_sensors=model)
        sfp, st, rng = sensors.packed(DT), new_sensor_state(), rng_new(seed + 10)
        efp, es = est.packed(), est.new_state()
        y, o = np.empty(N_CHANNELS), np.empty(EstOut.size)
        out = np.empty((n, EstOut.size))
        v = r["voltage"]
        for i in range(n):
            sensor_step(sfp, st, rng, np.ascontiguousarray(truth[i]), y)
            estimator_step(efp, es, y, v[i - 1] if i else 0.0, o)
            out[i] = o
        sl = slice(1000, None)
        errs[model] = {q: _nrmse(out[sl, getattr(EstOut, q)], r[q][sl])
                       for q in ("body_vel", "wheel_vel")}  # fmt: skip
    assert errs[True]["wheel_vel"] < 0.67 * errs[False]["wheel_vel"], errs
    assert errs[True]["body_vel"] < errs[False]["body_vel"], errs

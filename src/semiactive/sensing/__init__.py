"""Sensors and state estimation: what a controller on a real car or rig can know.

* :class:`Channel`, :class:`SensorSet` and the presets (``ideal``, ``car``, ``car+force``,
  ``paper-rig``) in :mod:`semiactive.sensing.channels`; the channel table :data:`CHANNELS`.
* :func:`sensor_step`, the compiled sensor model (noise, bias, anti-alias low-pass, range,
  ADC, delay), one call per control step (:mod:`semiactive.sensing.kernels`).
* :func:`design_estimator` and the compiled :func:`estimator_step`, a steady-state Kalman
  filter on the linear quarter car with the road as a stochastic state
  (:mod:`semiactive.sensing.estimator`).

Both compiled steps are plain functions of packed arrays, so a rig runtime can call them per
tick outside the simulation loop::

    import numpy as np
    from semiactive.base.rng import rng_new
    from semiactive.sensing import N_CHANNELS, Ch, SensorSet, new_sensor_state, sensor_step

    sensors = SensorSet.preset("car")          # or SensorSet.parse("my_rig.toml")
    fp = sensors.packed(dt=1e-3)               # control period [s]
    st = new_sensor_state()
    rng = rng_new(seed)
    truth = np.zeros(N_CHANNELS)               # true values, channel order (Ch.body_acc, ...)
    out = np.empty(N_CHANNELS)                 # sensor outputs, NaN where absent
    truth[Ch.body_acc] = 0.3
    sensor_step(fp, st, rng, truth, out)

    from semiactive.sensing import design_estimator, estimator_step
    est = design_estimator(vehicle, damper, sensors, dt=1e-3)   # frozen, packed arrays
    efp, est_state = est.packed(), est.new_state()
    xhat = np.empty(est.n_out)                 # see EstOut for the order
    force = estimator_step(efp, est_state, out, v_prev, xhat)   # each tick, after the sensors
    xhat[EstOut.body_vel]                      # body velocity estimate [m/s]

``v_prev`` is the voltage commanded at the previous tick [V] (the damper model predicts the
force from it when the set has no load cell).  Inside the simulation both steps run in the
compiled loop before the controller (:func:`semiactive.simulation.kernels.observe`); select a
set with ``simulate(..., sensors="car")``, ``SimulationConfig(sensors=...)`` or
``semiactive simulate --sensors car``.  The user guide page ``docs/guide/sensing.md`` gives
the presets, the estimator's equations, what each set can observe and the measured figures.
"""

from semiactive.sensing.channels import (
    CHANNEL_NAMES,
    CHANNELS,
    MAX_DELAY,
    MEAS_COLUMNS,
    N_CHANNELS,
    SENSOR_PRESETS,
    Ch,
    Channel,
    ChannelFp,
    ChannelState,
    SensorFp,
    SensorSet,
    SensorState,
    new_sensor_state,
)
from semiactive.sensing.estimator import (
    N_EST_OUT,
    Estimator,
    EstOut,
    design_estimator,
    estimator_step,
    highpass,
)
from semiactive.sensing.kernels import sensor_step

__all__ = [
    "CHANNELS",
    "CHANNEL_NAMES",
    "MAX_DELAY",
    "MEAS_COLUMNS",
    "N_CHANNELS",
    "N_EST_OUT",
    "EstOut",
    "Estimator",
    "design_estimator",
    "estimator_step",
    "highpass",
    "SENSOR_PRESETS",
    "Ch",
    "Channel",
    "ChannelFp",
    "ChannelState",
    "SensorFp",
    "SensorSet",
    "SensorState",
    "new_sensor_state",
    "sensor_step",
]

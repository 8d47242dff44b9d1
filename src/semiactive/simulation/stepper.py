"""A step-by-step quarter car (Gymnasium-style): ``reset(seed)`` then ``step(voltage)``.

The same compiled plant as :func:`semiactive.simulation.run`, advanced one control period
per call from Python.  It is the Python path of the closed loop and the shape a hardware-in-
the-loop runtime or a learning agent needs: the caller owns the controller.

Example::

    from semiactive.simulation.stepper import QuarterCarSim

    sim = QuarterCarSim(road="iso8608:class=C,speed=20", duration=10.0)
    m = sim.reset(seed=1)
    while not sim.done:
        m = sim.step(2.25 if m.body_vel * m.susp_vel > 0 else 0.0)
"""

from __future__ import annotations

from typing import Any

import numpy as np

from semiactive.base.errors import ConfigError, SimulationDiverged
from semiactive.control.measurements import N_MEAS, Measurement
from semiactive.models.kernels import N_STATE
from semiactive.roads.profiles import elevation_on_grid
from semiactive.sensing.channels import N_CHANNELS
from semiactive.sensing.estimator import N_EST_OUT
from semiactive.simulation import kernels as K
from semiactive.simulation.config import SimulationConfig
from semiactive.simulation.integrators import choose_step
from semiactive.simulation.plant import (
    STATE_NAMES,
    Sensing,
    equilibrium_state,
    resolve,
    resolve_sensing,
)


def saturate(voltage: Any, v_max: float) -> float:
    """Voltage held by the loop: clipped to [0, v_max] [V], NaN/inf -> 0 V (the safe state).

    The compiled loop applies the same rule (:func:`semiactive.simulation.kernels.closed_loop`).

    Raises
    ------
    ConfigError
        If ``voltage`` is not a number.
    """
    try:
        v = float(voltage)
    except (TypeError, ValueError):
        raise ConfigError("controller.step()", voltage, "a voltage (float) [V]") from None
    return 0.0 if not np.isfinite(v) else min(max(v, 0.0), v_max)


class QuarterCarSim:
    """Quarter car advanced one control period per :meth:`step`.

    Parameters
    ----------
    config : SimulationConfig, optional
        Run description (its controller is ignored: the caller provides the voltages).
    **kwargs
        Fields of :class:`SimulationConfig` when ``config`` is not given.
    """

    def __init__(self, config: SimulationConfig | None = None, **kwargs: Any) -> None:
        cfg = config if config is not None else SimulationConfig.build(**kwargs)
        # The caller provides the voltages: resolve with an MR controller so the damper stays.
        plant, _, road = resolve(cfg.model_copy(update={"controller": "constant:voltage=0"}))
        period = 1.0 / cfg.control_rate
        h, n_sub = choose_step(period, plant.vehicle, plant.damper, cfg.dt)
        self._init(cfg, plant, road, h, n_sub, resolve_sensing(cfg, plant, None))

    @classmethod
    def from_plant(cls, config: SimulationConfig, plant: Any, road: Any, h: float,
                   n_sub: int, sensing: Sensing | None = None) -> QuarterCarSim:  # fmt: skip
        """Build from models already resolved by :func:`semiactive.simulation.run`."""
        sim = cls.__new__(cls)
        sensing = sensing if sensing is not None else resolve_sensing(config, plant, None)
        sim._init(config, plant, road, h, n_sub, sensing)
        return sim

    def _init(self, config: SimulationConfig, plant: Any, road: Any, h: float, n_sub: int,
              sensing: Sensing) -> None:  # fmt: skip
        self.config = config
        self.plant = plant
        self.road = road
        self.period = 1.0 / config.control_rate
        self.n_ctrl = int(round(config.duration * config.control_rate))
        self.h, self.n_sub = h, n_sub
        # Tuples, as the compiled loop passes them: the same machine code, the same bits.
        self._vp, self._dp = tuple(plant.vp), tuple(plant.dp)
        self._work = [np.zeros(N_STATE) for _ in range(4)]
        self._meas = np.zeros(N_MEAS)
        self._truth = np.zeros(N_CHANNELS)
        self._y = np.zeros(N_CHANNELS)
        self._eo = np.zeros(N_EST_OUT)
        self.sensing = sensing
        self._sense = sensing.arrays(config.seed)
        self.state = np.zeros(N_STATE)
        self.k = 0
        self.zr = np.zeros(0)
        self.force = 0.0
        self.last_voltage = 0.0
        self.limits = plant.limits()  # divergence bounds; reset() adds the road's range
        #: Integration steps since :meth:`reset` whose subdivision hit ``MAX_SPLIT``.
        self.capped_steps = 0

    @property
    def done(self) -> bool:
        """True once ``duration`` has been simulated."""
        return self.k >= self.n_ctrl

    @property
    def v_max(self) -> float:
        """Voltage saturation [V]."""
        return self.plant.v_max

    def _observe(self) -> Measurement:
        j = self.k * self.n_sub
        self.force = K.observe(self.state, self.k * self.period, self.zr[j], self.period,
                               self._vp, self._dp, self._work[3], *self._sense,
                               self.last_voltage, self._truth, self._y, self._eo,
                               self._meas)  # fmt: skip
        return Measurement.from_array(self._meas)

    def record(self, row: np.ndarray, voltage: float) -> None:
        """Write the output row of the current step (:data:`semiactive.simulation.kernels.Out`)."""
        K.record(row, self.state, self.zr[self.k * self.n_sub], self._truth, self._meas,
                 self.force, voltage)  # fmt: skip

    def reset(self, seed: int | None = None, road_samples: np.ndarray | None = None) -> Measurement:
        """Start at static equilibrium over the road of ``seed``; returns the first measurement.

        The car starts at rest over zr(0) (:func:`semiactive.simulation.plant.equilibrium_state`);
        the sensors and the estimator restart with the noise stream of ``seed``.
        ``road_samples`` (the road on the integration grid [m]) skips the road synthesis
        when the caller has it already.
        """
        s = self.config.seed if seed is None else int(seed)
        if road_samples is None:
            road_samples = elevation_on_grid(
                self.road, self.n_ctrl * self.n_sub + 1, self.h, seed=s
            )
        self.zr = np.ascontiguousarray(road_samples, dtype=np.float64)
        self.state[:] = equilibrium_state(self.zr[0])
        self._sense = self.sensing.arrays(s)
        self.last_voltage = 0.0
        self.limits = self.plant.limits(self.zr)
        self.capped_steps = 0
        self.k = 0
        return self._observe()

    @property
    def measurement_array(self) -> np.ndarray:
        """The packed measurement vector of the current step (a view)."""
        return self._meas

    def step(self, voltage: float) -> Measurement:
        """Hold ``voltage`` [V] (saturated to [0, v_max]; NaN -> 0 V) for one control period.

        Raises
        ------
        SimulationDiverged
            The state became non-finite or left physical bounds
            (:meth:`semiactive.simulation.plant.Plant.disp_limit`).
        """
        if self.zr.size == 0:
            raise ConfigError("QuarterCarSim", "not reset", "call reset() before step()")
        if self.done:
            raise ConfigError(
                "QuarterCarSim.step", self.k, f"< {self.n_ctrl} steps (duration reached)"
            )
        v = saturate(voltage, self.v_max)
        self.last_voltage = v
        k1, k2, tmp, _ = self._work
        j = self.k * self.n_sub
        capped = K.advance_counted(self.state, self.zr, j, self.n_sub, self.h, v, self._vp,
                                   self._dp, k1, k2, tmp)  # fmt: skip
        if capped < 0 or K.state_out_of_bounds(self.state, self.zr[j + self.n_sub], self.limits):
            raise SimulationDiverged(
                (self.k + 1) * self.period, dict(zip(STATE_NAMES, self.state.tolist(), strict=True))
            )
        self.capped_steps += capped
        self.k += 1
        if self.done:
            return Measurement.from_array(self._meas)
        return self._observe()

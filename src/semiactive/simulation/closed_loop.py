"""Closed-loop simulation of the quarter car: the single run function of every front end."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from semiactive.control.base import CompiledController, ControlContext
from semiactive.errors import ConfigError, SimulationDiverged
from semiactive.simulation import kernels as K
from semiactive.simulation.clock import tick_seconds
from semiactive.simulation.config import SimulationConfig
from semiactive.simulation.integrators import choose_step
from semiactive.simulation.plant import (  # noqa: F401 - re-exported (batch, older imports)
    DISP_LIMIT,
    STATE_NAMES,
    Plant,
    Sensing,
    equilibrium_state,
    resolve,
    resolve_sensing,
)
from semiactive.simulation.result import SimulationResult
from semiactive.simulation.stepper import QuarterCarSim, saturate


def run(config: SimulationConfig) -> SimulationResult:
    """Run one closed-loop simulation described by ``config``.

    Built-in (compiled) controllers run inside the compiled loop; any other
    :class:`~semiactive.control.Controller` runs through the Python path.

    Raises
    ------
    ConfigError, SpecError
        Invalid configuration.
    SimulationDiverged
        The state became non-finite or left physical bounds; the error names the time.
    """
    plant, controller, road = resolve(config)
    sensing = resolve_sensing(config, plant, controller)
    period = 1.0 / config.control_rate
    n_ctrl = int(round(config.duration * config.control_rate))
    if n_ctrl < 2:
        raise ConfigError("duration", config.duration, f">= 2 control periods ({2 * period:g} s)")
    h, n_sub = choose_step(period, plant.vehicle, plant.damper, config.dt)
    stride = 1
    if config.sample_rate is not None:
        ratio = config.control_rate / config.sample_rate
        stride = int(round(ratio))
        if stride < 1 or abs(ratio - stride) > 1e-9:
            raise ConfigError(
                "sample_rate",
                config.sample_rate,
                f"control_rate/k for an integer k >= 1 [Hz] (control_rate = {config.control_rate:g})",
            )
    t_grid = np.arange(n_ctrl * n_sub + 1) * h
    zr = np.ascontiguousarray(road.elevation(t_grid, seed=config.seed), dtype=np.float64)
    ctx = ControlContext(plant.vehicle, plant.damper, period, plant.v_max, config.seed, zr, h)
    controller.setup(ctx)
    controller.reset(config.seed)

    out = np.zeros((n_ctrl, K.N_OUT), order="F")  # columns contiguous: results are views
    n_log = len(controller.log_names)
    log_out = np.zeros((n_ctrl, n_log))
    s = equilibrium_state(zr[0])
    wall0 = time.perf_counter()
    if isinstance(controller, CompiledController):
        fp, ip, st = controller.packed_arrays()
        lat = np.zeros(n_ctrl, dtype=np.int64)
        status = K.closed_loop(
            s, plant.vp, plant.dp, zr, n_ctrl, n_sub, h, plant.v_max, controller.kind, fp, ip,
            st, out, log_out, lat, DISP_LIMIT, plant.z_limit, *sensing.arrays(config.seed),
        )  # fmt: skip
        lat_s = lat * tick_seconds()
    else:
        sim = QuarterCarSim.from_plant(config, plant, road, h, n_sub, sensing)
        s = sim.state
        status, lat_s = _python_loop(sim, zr, controller, out, log_out)
    wall = time.perf_counter() - wall0
    if status != K.STATUS_OK:
        raise SimulationDiverged(
            (status + 1) * period,
            dict(zip(STATE_NAMES, s.tolist(), strict=True)),
            hint="try a smaller --dt or check the parameters",
        )
    return SimulationResult.from_run(
        config=config,
        plant=plant,
        controller=controller,
        road=road,
        out=out,
        log_out=log_out,
        latency_s=lat_s,
        step=h,
        n_sub=n_sub,
        stride=stride,
        wall_time=wall,
        sensing=sensing,
    )


def _python_loop(sim, zr, controller, out, log_out):
    """The Python path: the stepper's compiled plant, the controller called from Python."""
    lat = np.zeros(sim.n_ctrl)
    n_log = log_out.shape[1]
    m = sim.reset(road_samples=zr)
    for i in range(sim.n_ctrl):
        t0 = time.perf_counter()
        v = controller.step(m)
        lat[i] = time.perf_counter() - t0
        v = saturate(v, sim.v_max)
        sim.record(out[i], v)
        if n_log:
            log_out[i, :] = controller.log()
        try:
            m = sim.step(v)
        except SimulationDiverged:
            return i, lat
    return K.STATUS_OK, lat


def simulate(config: SimulationConfig | None = None, **kwargs: Any) -> SimulationResult:
    """Simulate the quarter car; keyword arguments are the fields of :class:`SimulationConfig`.

    Examples
    --------
    >>> from semiactive import simulate
    >>> r = simulate(vehicle="paper-sim", damper="paper", controller="constant:voltage=1.0",
    ...              road="sine:amplitude=0.04,frequency=2", duration=10, settle=5)
    >>> round(r.metrics["rms_body_acc"], 1)  # doctest: +SKIP
    """
    if config is None:
        config = SimulationConfig.build(**kwargs)
    elif kwargs:
        config = SimulationConfig.build(**{**config.model_dump(), **kwargs})
    return run(config)

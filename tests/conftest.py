"""Fixtures shared by test folders (the test folders are not packages, so shared helpers
live here rather than in a module they import)."""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

SRC = Path(__file__).resolve().parents[1] / "src"


@dataclass(frozen=True)
class StepRoad:
    """A road step of ``height`` at t = 0 (held afterwards)."""

    height: float
    is_random: bool = False

    def elevation(self, t, seed=None):
        return np.full_like(np.asarray(t, dtype=float), self.height)

    def to_config(self):
        return {"type": "step", "height": self.height}


@pytest.fixture
def pid_from_rest_below_step() -> Callable[..., tuple[np.ndarray, np.ndarray]]:
    """``run(gains, damper="paper", n=51) -> (body_disp, body_acc)``: the plant under a PID,
    from rest at zero below a 1 cm road step.

    Runs start at equilibrium over zr(0), so the stepper's state is set to zero by hand and
    the PID stepped from Python (the same compiled plant and controller step as simulate()).
    """
    from semiactive.control.base import ControlContext
    from semiactive.control.pid import PID
    from semiactive.simulation.stepper import QuarterCarSim

    def run(gains, damper="paper", n=51):
        sim = QuarterCarSim(damper=damper, road=StepRoad(0.01), duration=1.0, dt=1e-3)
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
            m = sim.step(pid.step(m))[0]
        return np.array(zs), np.array(acc)

    return run


@pytest.fixture
def fresh_cache_env() -> Callable[..., dict[str, str]]:
    """``env(cache, **extra)``: this process's environment for a child process that uses the
    numba cache folder ``cache`` only and imports this checkout's ``src``.

    semiactive keys its cache folder under ``SEMIACTIVE_NUMBA_BASE`` (set by an import in
    this process) before ``NUMBA_CACHE_DIR``: both are dropped, so the child uses ``cache``.
    """

    def env(cache: Path, **extra: str) -> dict[str, str]:
        drop = ("NUMBA_CACHE_DIR", "SEMIACTIVE_NUMBA_BASE")
        out = {k: v for k, v in os.environ.items() if k not in drop}
        out.update(NUMBA_CACHE_DIR=str(cache), NUMBA_NUM_THREADS="1",
                   PYTHONPATH=str(SRC) + os.pathsep + out.get("PYTHONPATH", ""))  # fmt: skip
        out.update(extra)
        return out

    return env

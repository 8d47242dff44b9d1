"""Controllers of the simulation core: the passive car and a constant voltage."""

from __future__ import annotations

from typing import Any

import numpy as np

from semiactive.control.base import CompiledController, ControlContext
from semiactive.control.dispatch import KIND_CONSTANT, KIND_PASSIVE
from semiactive.errors import ConfigError


class Passive(CompiledController):
    """The passive car: viscous damper ``cs`` of the vehicle, no MR damper."""

    name = "passive"
    kind = KIND_PASSIVE
    uses_mr_damper = False

    def pack(self, ctx: ControlContext) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return np.zeros(1), np.zeros(1, np.int64), np.zeros(1)


class Constant(CompiledController):
    """Constant command voltage.

    Parameters
    ----------
    voltage : float
        Command voltage [V], within [0, v_max] of the damper (checked at setup).
    """

    name = "constant"
    kind = KIND_CONSTANT

    def __init__(self, voltage: float = 0.0) -> None:
        super().__init__()
        self.voltage = float(voltage)

    def setup(self, ctx: ControlContext) -> None:
        if not (0.0 <= self.voltage <= ctx.v_max):
            raise ConfigError("controller.voltage", self.voltage, f"[0, {ctx.v_max:g}] [V]")
        super().setup(ctx)

    def pack(self, ctx: ControlContext) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return np.array([self.voltage]), np.zeros(1, np.int64), np.zeros(1)

    def config(self) -> dict[str, Any]:
        return {"type": self.name, "voltage": self.voltage}

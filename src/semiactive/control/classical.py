"""Controllers of the simulation core: the passive car and a constant voltage."""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from semiactive.base.errors import ConfigError
from semiactive.base.layout import layout, pack
from semiactive.control.base import CompiledController, ControlContext
from semiactive.control.kinds import Kind

ConstantFp = layout("ConstantFp", voltage=1)
"""Float parameters of :class:`Constant`: the voltage [V]."""


@numba.njit(cache=True, error_model="numpy")
def passive_step(fp, ip, state, meas, log):
    """Passive car: no MR damper, the command is 0 V."""
    return 0.0


@numba.njit(cache=True, error_model="numpy")
def constant_step(fp, ip, state, meas, log):
    """Constant command voltage [V]."""
    return fp[ConstantFp.voltage]


class Passive(CompiledController):
    """The passive car: viscous damper ``cs`` of the vehicle, no MR damper."""

    name = "passive"
    kind = Kind.PASSIVE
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
    kind = Kind.CONSTANT

    def __init__(self, voltage: float = 0.0) -> None:
        super().__init__()
        self.voltage = float(voltage)

    def setup(self, ctx: ControlContext) -> None:
        if not (0.0 <= self.voltage <= ctx.v_max):
            raise ConfigError("controller.voltage", self.voltage, f"[0, {ctx.v_max:g}] [V]")
        super().setup(ctx)

    def pack(self, ctx: ControlContext) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return pack(ConstantFp, voltage=self.voltage), np.zeros(1, np.int64), np.zeros(1)

    def config(self) -> dict[str, Any]:
        return {"type": self.name, "voltage": self.voltage}

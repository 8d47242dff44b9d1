"""Controllers: the controller contract, built-in compiled controllers, the registry."""

from semiactive.control.base import (
    CompiledController,
    ControlContext,
    Controller,
    PythonController,
)
from semiactive.control.classical import Constant, Passive
from semiactive.control.measurements import MEAS_NAMES, Measurement
from semiactive.control.registry import CONTROLLERS, parse_controller

__all__ = [
    "CONTROLLERS",
    "MEAS_NAMES",
    "CompiledController",
    "Constant",
    "ControlContext",
    "Controller",
    "Measurement",
    "Passive",
    "PythonController",
    "parse_controller",
]

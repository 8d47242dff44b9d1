"""Physical models: the quarter-car vehicle and the Spencer MR damper."""

from semiactive.models.damper import DAMPER_PRESETS, PARAM_NAMES, SpencerDamper
from semiactive.models.vehicle import G_STANDARD, VEHICLE_PRESETS, QuarterCar

__all__ = [
    "DAMPER_PRESETS",
    "G_STANDARD",
    "PARAM_NAMES",
    "VEHICLE_PRESETS",
    "QuarterCar",
    "SpencerDamper",
]

"""semiactive: semi-active vehicle suspensions with magnetorheological dampers.

Simulation core (quarter car, Spencer MR damper), roads, ISO 2631-1 comfort metrics,
controllers and studies.  All quantities are SI inside the package.
"""

from __future__ import annotations

__version__ = "0.1.0"

from semiactive import _numba_cache  # noqa: E402,F401  (first: keys numba's cache by source)
from semiactive.models import QuarterCar, SpencerDamper  # noqa: E402
from semiactive.simulation import SimulationConfig, SimulationResult, simulate  # noqa: E402

__all__ = [
    "QuarterCar",
    "SimulationConfig",
    "SimulationResult",
    "SpencerDamper",
    "__version__",
    "simulate",
]

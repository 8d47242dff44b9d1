"""Layout of the measurement vector a controller sees at each control step.

Compiled controllers receive a float64 array indexed by these constants; Python
controllers receive the same values as a :class:`Measurement`.  All SI.  ``ROAD`` is NaN
where the road is not known (for example on a rig without a road sensor).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

T, ZS, ZU, VS, VU, AS, AU, TRAVEL, TRAVEL_VEL, FORCE, ROAD, U_EFF, DT = range(13)
N_MEAS = 13
MEAS_NAMES: tuple[str, ...] = (
    "t", "body_disp", "wheel_disp", "body_vel", "wheel_vel", "body_acc", "wheel_acc",
    "susp_travel", "susp_vel", "damper_force", "road", "voltage_eff", "dt",
)  # fmt: skip
MEAS_UNITS: dict[str, str] = {
    "t": "s", "body_disp": "m", "wheel_disp": "m", "body_vel": "m/s", "wheel_vel": "m/s",
    "body_acc": "m/s^2", "wheel_acc": "m/s^2", "susp_travel": "m", "susp_vel": "m/s",
    "damper_force": "N", "road": "m", "voltage_eff": "V", "dt": "s",
}  # fmt: skip


@dataclass(frozen=True)
class Measurement:
    """Measurements of one control step (SI).

    Attributes
    ----------
    t : float
        Time [s].
    body_disp, wheel_disp : float
        Body and wheel displacement from static equilibrium [m].
    body_vel, wheel_vel : float
        Body and wheel velocity [m/s].
    body_acc, wheel_acc : float
        Body and wheel acceleration [m/s^2].
    susp_travel, susp_vel : float
        Suspension travel zs - zu [m] and its rate [m/s].
    damper_force : float
        Dynamic damper force (preload balanced) [N], positive resisting extension.
    road : float
        Road elevation [m] (NaN when unknown).
    voltage_eff : float
        Effective damper voltage after the driver lag [V] (NaN when unknown).
    dt : float
        Control period [s].
    """

    t: float
    body_disp: float
    wheel_disp: float
    body_vel: float
    wheel_vel: float
    body_acc: float
    wheel_acc: float
    susp_travel: float
    susp_vel: float
    damper_force: float
    road: float
    voltage_eff: float
    dt: float

    @classmethod
    def from_array(cls, m: np.ndarray) -> Measurement:
        """Build from a packed measurement vector."""
        return cls(*(float(v) for v in m[:N_MEAS]))

    def to_array(self) -> np.ndarray:
        """Packed measurement vector (see module constants)."""
        return np.array([getattr(self, n) for n in MEAS_NAMES], dtype=np.float64)

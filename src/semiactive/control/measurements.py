"""Layout of the measurement vector a controller sees at each control step.

Compiled controllers receive a float64 array laid out by :data:`Meas` (the constants ``T``,
``ZS``, ... are its offsets); Python controllers receive the same values as a
:class:`Measurement`.  All SI.  What each slot carries depends on the sensor set of the run
(:mod:`semiactive.sensing`); the controller never sees the plant's true state unless the set
is ``ideal``:

=================  ==========  =============================================================
slot               kind        content with a real sensor set (``ideal``: the true value)
=================  ==========  =============================================================
t, dt              time        time of the step, control period [s]
body_disp          estimate    body displacement above the estimator's cut-off [m]
wheel_disp         estimate    wheel displacement above the cut-off [m]
body_vel           estimate    body velocity [m/s]
wheel_vel          estimate    wheel velocity [m/s]
susp_vel           estimate    travel rate [m/s]
road               estimate    road elevation above the cut-off [m]
damper_force       estimate    load cell if fitted, else the damper model's prediction [N]
body_acc           measured    body accelerometer [m/s^2] (NaN without one)
wheel_acc          measured    wheel accelerometer [m/s^2] (NaN without one)
susp_travel        measured    travel sensor (LVDT) [m] (NaN without one)
voltage_eff        measured    damper command feedback [V] (NaN without one)
damper_force_meas  measured    load cell [N] (NaN without one)
road_meas          measured    road / shaker-plate position sensor [m] (NaN without one)
=================  ==========  =============================================================

The measured slots are the channels of :data:`semiactive.sensing.CHANNELS` (each channel
names its slot); :data:`CHANNEL_SLOTS` lists them in channel order.  The layout is a
compile-time constant of the numba kernels, so this module is part of their cache key.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semiactive.base.layout import layout, names
from semiactive.sensing.channels import CHANNELS

#: The measurement vector (order kept from earlier versions; new slots at the end).
Meas = layout(
    "Meas", t=1, body_disp=1, wheel_disp=1, body_vel=1, wheel_vel=1, body_acc=1, wheel_acc=1,
    susp_travel=1, susp_vel=1, damper_force=1, road=1, voltage_eff=1, dt=1,
    damper_force_meas=1, road_meas=1,
)  # fmt: skip
T, ZS, ZU, VS, VU = Meas.t, Meas.body_disp, Meas.wheel_disp, Meas.body_vel, Meas.wheel_vel
AS, AU, TRAVEL, TRAVEL_VEL = Meas.body_acc, Meas.wheel_acc, Meas.susp_travel, Meas.susp_vel
FORCE, ROAD, U_EFF, DT = Meas.damper_force, Meas.road, Meas.voltage_eff, Meas.dt
FORCE_MEAS, ROAD_MEAS = Meas.damper_force_meas, Meas.road_meas
N_MEAS = Meas.size
MEAS_NAMES: tuple[str, ...] = names(Meas)
MEAS_UNITS: dict[str, str] = {
    "t": "s", "body_disp": "m", "wheel_disp": "m", "body_vel": "m/s", "wheel_vel": "m/s",
    "body_acc": "m/s^2", "wheel_acc": "m/s^2", "susp_travel": "m", "susp_vel": "m/s",
    "damper_force": "N", "road": "m", "voltage_eff": "V", "dt": "s", "damper_force_meas": "N",
    "road_meas": "m",
}  # fmt: skip
#: Kind of each slot: ``time``, ``estimate`` or ``measured`` (see the module table).
MEAS_KIND: dict[str, str] = {
    n: ("time" if n in ("t", "dt") else "measured" if n in {c[1] for c in CHANNELS.values()}
        else "estimate")
    for n in MEAS_NAMES
}  # fmt: skip
#: Measurement slot of each sensor channel, in channel order (compile-time constant).
CHANNEL_SLOTS: tuple[int, ...] = tuple(getattr(Meas, c[1]) for c in CHANNELS.values())


@dataclass(frozen=True)
class Measurement:
    """Measurements of one control step (SI; see the module table for estimate/measured).

    Attributes
    ----------
    t : float
        Time [s].
    body_disp, wheel_disp : float
        Body and wheel displacement from static equilibrium [m] (estimates above a cut-off
        with a real sensor set).
    body_vel, wheel_vel : float
        Body and wheel velocity [m/s].
    body_acc, wheel_acc : float
        Body and wheel acceleration [m/s^2] (NaN when not measured).
    susp_travel, susp_vel : float
        Suspension travel zs - zu [m] (NaN when not measured) and its rate [m/s].
    damper_force : float
        Dynamic damper force (preload balanced) [N], positive resisting extension.
    road : float
        Road elevation [m] (NaN when unknown).
    voltage_eff : float
        Effective damper voltage after the driver lag [V] (NaN when unknown).
    dt : float
        Control period [s].
    damper_force_meas : float
        Load-cell force [N] (NaN without a load cell).
    road_meas : float
        Road / plate position sensor [m] (NaN without one).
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
    damper_force_meas: float = float("nan")
    road_meas: float = float("nan")

    @classmethod
    def from_array(cls, m: np.ndarray) -> Measurement:
        """Build from a packed measurement vector."""
        return cls(*(float(v) for v in m[:N_MEAS]))

    def to_array(self) -> np.ndarray:
        """Packed measurement vector (see :data:`Meas`)."""
        return np.array([getattr(self, n) for n in MEAS_NAMES], dtype=np.float64)

"""Mixed skyhook-ADD (SH-ADD) control of Savaresi & Spelta.

Skyhook (SH) is quasi-optimal for comfort around the body resonance, the acceleration-driven
damper (ADD, :mod:`semiactive.control.add`) above it; the mixed law selects, at each instant,
the one whose frequency range the body motion is in (Savaresi & Spelta, "Mixed Sky-Hook and
ADD: Approaching the Filtering Limits of a Semi-Active Suspension", J. Dyn. Sys., Meas.,
Control 129(4), 382-392, 2007, doi 10.1115/1.2745846)::

    damping at maximum  when  a_s^2 <= alpha^2*v_s^2  and  v_s*(v_s - v_u) > 0     (SH)
                        or    a_s^2 >  alpha^2*v_s^2  and  a_s*(v_s - v_u) > 0     (ADD)
    at minimum otherwise

a_s, v_s the body acceleration [m/s^2] and velocity [m/s], v_s - v_u the travel rate [m/s],
``alpha`` [rad/s] the crossover frequency of the two laws (for a harmonic body motion of
frequency w, ``|a_s| = w*|v_s|``: SH below alpha, ADD above).  Minimum and maximum damping as
in :mod:`semiactive.control.add` (``mode=onoff`` or ``mode=force``).

Sensor forms (``sensors``):

* ``sensors=2`` (default), the published two-sensor form: the body accelerometer
  (measurement slot ``body_acc``), the body-velocity and travel-rate estimates
  (``body_vel``, ``susp_vel``); requires a body accelerometer and a travel sensor.
* ``sensors=1``, a one-sensor form that reads the suspension travel only (the travel sensor
  ``susp_travel`` and the travel-rate estimate ``susp_vel``, which a set with that sensor
  alone estimates from it).  Savaresi & Spelta's one-sensor strategy ("A single-sensor
  control strategy for semi-active suspensions", IEEE Trans. Control Syst. Technol. 17(1),
  143-152, 2009) is stated by its title and abstract to need one sensor; its equations
  could not be read for this implementation (the project's search tools return its title
  only), so this form is the project's own reading, documented as such: the body
  acceleration follows from the stroke through the quarter car's force balance,
  a_s = -(ks*x + F)/ms with the damper force F of the damper-state observer (plus the
  parallel damping), and the body velocity is its leaky integral
  v_s' = a_s - 2*pi*f_hp*v_s (``f_hp`` [Hz], drift rejection); the mixed test above is then
  applied to these reconstructions.  The vehicle's ms and ks are those of the controller's
  context (the model, not a measurement).

``alpha`` default: 2*pi*1.8 rad/s (:data:`ALPHA_DEFAULT`).  The source defines alpha as the
frequency where the SH and ADD filtering characteristics cross; its value for this
project's car (``paper-sim``, body resonance about 1.2 Hz) is not in the source, so the
default is the crossover measured on that car with the ``paper`` damper: on sine roads of
road-velocity amplitude 0.05 and 0.1 m/s, on-off SH gives the lower RMS body acceleration
up to 1.8 and 1.5 Hz and on-off ADD from 2.0 and 1.8 Hz (benchmarks/sh_add_crossover.py).
"""

from __future__ import annotations

import math
from typing import Any

import numba
import numpy as np

from semiactive.base.errors import ConfigError, check_positive
from semiactive.base.layout import layout, pack
from semiactive.control import measurements as M
from semiactive.control.add import (
    MinMaxFp,
    MinMaxLaw,
    MinMaxState,
    minmax_apply,
    minmax_command,
    minmax_observe,
)
from semiactive.control.base import CompiledController, ControlContext
from semiactive.control.damper_observer import ObsState, new_observer, observer_force
from semiactive.control.force_tracking import block_dp
from semiactive.control.kinds import Kind

__all__ = ["ALPHA_DEFAULT", "SHADD", "ShAddFp", "ShAddState", "sh_add_step", "sh_add_test"]

ALPHA_DEFAULT = 2.0 * math.pi * 1.8
"""Default crossover frequency of SH and ADD [rad/s] (module docstring)."""

ShAddFp = layout("ShAddFp", mm=MinMaxFp.size, alpha=1, sensors=1, ms=1, ks=1, w_hp=1)
"""Float parameters: the two-state block (:data:`~semiactive.control.add.MinMaxFp`, read
from the front), crossover alpha [rad/s], sensors (1 or 2), body mass ms [kg] and spring
stiffness ks [N/m] of the one-sensor form, its leaky-integrator rate 2*pi*f_hp [rad/s]."""

ShAddState = layout("ShAddState", mm=MinMaxState.size, vs_hat=1)
"""State: the two-state block (observer, previous command), the one-sensor body-velocity
reconstruction [m/s]."""

assert ShAddFp.mm == 0 and ShAddState.mm == 0  # the blocks are read from the front


@numba.njit(cache=True, error_model="numpy", inline="always")
def sh_add_test(a_s, v_s, v_rel, alpha):
    """True for maximum damping: the SH test where a_s^2 <= alpha^2 v_s^2, else ADD's."""
    if a_s * a_s <= alpha * alpha * v_s * v_s:
        return v_s * v_rel > 0.0
    return a_s * v_rel > 0.0


@numba.njit(cache=True, error_model="numpy")
def sh_add_step(fp, ip, state, meas, log):
    """SH-ADD step (module docstring); logs max_damping [-], f_des [N], the a_s [m/s^2] and
    v_s [m/s] the test used."""
    alpha = fp[ShAddFp.alpha]
    if fp[ShAddFp.sensors] == 2.0:
        a_s = meas[M.AS]
        v_s = meas[M.VS]
        v = minmax_command(sh_add_test(a_s, v_s, meas[M.TRAVEL_VEL], alpha), fp, state, meas,
                           log)  # fmt: skip
    else:
        x, xd = minmax_observe(fp, state, meas)
        obs = state[MinMaxState.obs : MinMaxState.obs + ObsState.size]
        f, _ = observer_force(obs, x, xd, block_dp(fp, MinMaxFp.dp))
        f += fp[MinMaxFp.c_par] * xd
        a_s = -(fp[ShAddFp.ks] * x + f) / fp[ShAddFp.ms]
        if not np.isfinite(a_s):
            a_s = 0.0
        dt = meas[M.DT]
        v_s = (state[ShAddState.vs_hat] + dt * a_s) / (1.0 + dt * fp[ShAddFp.w_hp])
        if not np.isfinite(v_s):
            v_s = 0.0  # a non-finite period or state: restart the integrator
        state[ShAddState.vs_hat] = v_s
        v = minmax_apply(sh_add_test(a_s, v_s, xd, alpha), x, xd, fp, state, meas, log)
    log[2] = a_s
    log[3] = v_s
    return v


class SHADD(MinMaxLaw, CompiledController):
    """Mixed skyhook-ADD (module docstring).

    Parameters
    ----------
    alpha : float
        Crossover frequency between SH and ADD [rad/s] (> 0).
    sensors : {1, 2}
        The two-sensor form (body accelerometer + travel sensor) or the one-sensor form
        (travel sensor only).
    f_hp : float
        One-sensor form: corner of the leaky integrator of the body velocity [Hz] (> 0).
    **minmax
        ``mode``, ``c_min``, ``c_max``, ``lag``, ``obs_gain`` of
        :class:`~semiactive.control.add.MinMaxLaw`.
    """

    name = "sh-add"
    kind = Kind.SH_ADD
    log_names = ("max_damping", "f_des", "a_s", "v_s")
    log_units = {"max_damping": "-", "f_des": "N", "a_s": "m/s^2", "v_s": "m/s"}

    def __init__(self, alpha: float = ALPHA_DEFAULT, sensors: int = 2, f_hp: float = 0.2,
                 **minmax: Any) -> None:  # fmt: skip
        super().__init__(**minmax)
        self.alpha = check_positive("controller.alpha", alpha, "rad/s")
        if sensors not in (1, 2) or isinstance(sensors, bool):
            raise ConfigError("controller.sensors", sensors, "1 (travel sensor) or 2")
        self.sensors = int(sensors)
        self.f_hp = check_positive("controller.f_hp", f_hp, "Hz")
        # Instance attribute: the sensor channels depend on the form.
        self.requires = ("susp_travel",) if self.sensors == 1 else ("body_acc", "susp_travel")

    def pack(self, ctx: ControlContext) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        veh = ctx.vehicle
        fp = pack(ShAddFp, mm=self.minmax_fp(ctx), alpha=self.alpha, sensors=float(self.sensors),
                  ms=veh.ms, ks=veh.ks, w_hp=2.0 * math.pi * self.f_hp)  # fmt: skip
        state = pack(ShAddState, mm=pack(MinMaxState, obs=new_observer(), v_prev=0.0),
                     vs_hat=0.0)  # fmt: skip
        return fp, np.zeros(1, np.int64), state

    def config(self) -> dict[str, Any]:
        d = super().config()
        d.update(alpha=self.alpha, sensors=self.sensors)
        if self.sensors == 1:
            d["f_hp"] = self.f_hp
        return d

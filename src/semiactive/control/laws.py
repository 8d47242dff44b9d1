"""Classical semi-active laws: skyhook, groundhook, hybrid; clipped-optimal force tracking.

REFERENCE section 6.  With vs the body velocity, vu the wheel velocity and
vrel = vs - vu (suspension velocity):

* skyhook (Karnopp 1974): the damper should act like a damper to the sky, which a passive
  element can only do while ``vs*vrel > 0``;
* groundhook: the same for the wheel, ``-vu*vrel > 0``;
* hybrid: a blend with weight ``alpha`` (1 = skyhook, 0 = groundhook).

On-off variants switch between 0 V and v_max.  Continuous variants ask for a force
``F = alpha*c_sky*|vs|*S_sky + (1 - alpha)*c_gnd*|vu|*S_gnd`` (S the switching conditions) and
convert it to a voltage with the damper's yield-force gain ``f_gain`` [N/V]
(:func:`yield_force_gain`): ``v = clip(F/f_gain, 0, v_max)``.  ``--controller
skyhook:mode=continuous`` (and groundhook, hybrid) without ``f_gain`` tracks the force through
the damper's inverse model instead (:mod:`semiactive.control.force_tracking`); with an explicit
``f_gain`` it is this linear conversion.

Clipped-optimal control (Dyke et al. 1996): ``v = v_max*H((f_des - f)*f)``, H the unit
step: raise the voltage while the measured damper force ``f`` is smaller in magnitude than
the desired force ``f_des`` of the same sign.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from semiactive.base.errors import ConfigError, check_positive, check_range
from semiactive.base.layout import layout, pack
from semiactive.control import measurements as M
from semiactive.control.base import CompiledController, ControlContext
from semiactive.control.kinds import Kind
from semiactive.models.damper import SpencerDamper

HybridFp = layout("HybridFp", alpha=1, c_sky=1, c_gnd=1, f_gain=1, v_max=1, continuous=1)
"""Float parameters of the hybrid family: alpha [-], c_sky, c_gnd [N s/m], f_gain [N/V],
v_max [V], continuous (1.0 for the continuous mode, 0.0 for on-off)."""


@numba.njit(cache=True, error_model="numpy")
def clipped_optimal(f_des, f_meas, v_max):
    """Dyke's clipped-optimal law: v_max when (f_des - f_meas)*f_meas > 0, else 0 [V]."""
    return v_max if (f_des - f_meas) * f_meas > 0.0 else 0.0


@numba.njit(cache=True, error_model="numpy")
def hybrid_step(fp, ip, state, meas, log):
    """Skyhook / groundhook / hybrid step (see module docstring); returns voltage [V]."""
    vs = meas[M.VS]
    vu = meas[M.VU]
    vrel = vs - vu
    s_sky = 1.0 if vs * vrel > 0.0 else 0.0
    s_gnd = 1.0 if -vu * vrel > 0.0 else 0.0
    alpha = fp[HybridFp.alpha]
    v_max = fp[HybridFp.v_max]
    if fp[HybridFp.continuous] == 0.0:
        return v_max * (alpha * s_sky + (1.0 - alpha) * s_gnd)
    force = (
        alpha * fp[HybridFp.c_sky] * abs(vs) * s_sky
        + (1.0 - alpha) * fp[HybridFp.c_gnd] * abs(vu) * s_gnd
    )
    return min(max(force / fp[HybridFp.f_gain], 0.0), v_max)


def yield_force_gain(damper: SpencerDamper) -> float:
    """Increase of the damper's yield force per volt, alpha_b*z_max*c1/(c0+c1) [N/V].

    Below yield the Bouc-Wen element carries ``alpha*z`` with |z| <= z_max, of which the
    fraction c1/(c0 + c1) reaches the output; evaluated at 0 V.
    """
    c0, c1 = damper.c0(0.0), damper.c1(0.0)
    return damper.alpha_b * damper.z_max * c1 / (c0 + c1)


class Hybrid(CompiledController):
    """Hybrid skyhook-groundhook control (skyhook for alpha = 1, groundhook for alpha = 0).

    Parameters
    ----------
    alpha : float
        Skyhook weight in [0, 1] [-].
    mode : {"onoff", "continuous"}
        Switching between 0 and v_max, or a continuous voltage from the desired force.
    c_sky, c_gnd : float
        Skyhook and groundhook damping of the continuous mode [N s/m].
    f_gain : float, optional
        Force per volt of the continuous mode [N/V]; default :func:`yield_force_gain`.  (The
        registry builds :class:`~semiactive.control.force_tracking.TrackingHybrid` for a
        continuous spec without ``f_gain``.)
    """

    kind = Kind.HYBRID
    requires = ("body_acc", "susp_travel")  # body velocity and travel rate estimates

    def __init__(self, alpha: float = 1.0, mode: str = "onoff", c_sky: float = 4000.0,
                 c_gnd: float = 4000.0, f_gain: float | None = None, name: str = "hybrid") -> None:  # fmt: skip
        super().__init__()
        self.alpha = check_range("controller.alpha", alpha, 0.0, 1.0, "-")
        if mode not in ("onoff", "continuous"):
            raise ConfigError("controller.mode", mode, "onoff or continuous")
        self.mode = mode
        self.c_sky = check_positive("controller.c_sky", c_sky, "N s/m", allow_zero=True)
        self.c_gnd = check_positive("controller.c_gnd", c_gnd, "N s/m", allow_zero=True)
        self.f_gain = None if f_gain is None else check_positive("controller.f_gain", f_gain, "N/V")
        self.name = name

    def pack(self, ctx: ControlContext) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if ctx.damper is None:
            raise ConfigError(
                "controller", self.name, "a controller for the MR damper (not passive)"
            )
        f_gain = self.f_gain if self.f_gain is not None else yield_force_gain(ctx.damper)
        fp = pack(HybridFp, alpha=self.alpha, c_sky=self.c_sky, c_gnd=self.c_gnd, f_gain=f_gain,
                  v_max=ctx.v_max, continuous=1.0 if self.mode == "continuous" else 0.0)  # fmt: skip
        return fp, np.zeros(1, np.int64), np.zeros(1)

    def config(self) -> dict[str, Any]:
        d: dict[str, Any] = {"type": self.name, "alpha": self.alpha, "mode": self.mode}
        if self.mode == "continuous":
            d.update(c_sky=self.c_sky, c_gnd=self.c_gnd, f_gain=self.f_gain)
        return d

"""Acceleration-driven damper (ADD) control (Savaresi, Silani & Bittanti; Savaresi & Spelta).

ADD is the comfort-oriented two-state law that Savaresi & Spelta derive from optimal control
and show to be quasi-optimal above the body resonance ("Mixed Sky-Hook and ADD: Approaching
the Filtering Limits of a Semi-Active Suspension", J. Dyn. Sys., Meas., Control 129(4),
2007, doi 10.1115/1.2745846)::

    damping at maximum  when  a_s*(v_s - v_u) > 0,   at minimum otherwise

with a_s the body acceleration [m/s^2] and v_s - v_u the travel rate [m/s].  It reads the
body accelerometer (measurement slot ``body_acc``) and the travel-rate estimate
(``susp_vel``): the published two-sensor set, a body accelerometer and a travel sensor.

Maximum and minimum damping (shared with :mod:`semiactive.control.sh_add`):

* ``mode=onoff`` (default): v_max and 0 V, the on-off form of the source;
* ``mode=force``: the source's damper is a variable damping coefficient c_in in
  [c_min, c_max], force c_in*(v_s - v_u); this mode asks for that force, c_max*(v_s - v_u) or
  c_min*(v_s - v_u), and tracks it through the damper-state observer and the inverse model
  (:mod:`semiactive.control.force_tracking`), so an MR damper behaves like the two-state
  damper of the source where its force range allows (outside it: the nearest force).
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from semiactive.base.errors import ConfigError, check_positive, check_range
from semiactive.base.layout import layout, pack
from semiactive.control import measurements as M
from semiactive.control.base import CompiledController, ControlContext
from semiactive.control.damper_observer import ObsState, new_observer, observer_measure
from semiactive.control.force_tracking import block_dp, damper_block, track_force
from semiactive.control.kinds import Kind
from semiactive.models.kernels import N_DP_VH

__all__ = [
    "ADD",
    "MinMaxFp",
    "MinMaxLaw",
    "MinMaxState",
    "add_step",
    "minmax_apply",
    "minmax_command",
    "minmax_observe",
]

MinMaxFp = layout(
    "MinMaxFp", v_max=1, force=1, c_min=1, c_max=1, c_par=1, lag=1, obs_gain=1, dp=N_DP_VH
)
"""Float parameters of the two-state laws: v_max [V], force (1.0: ``mode=force``), c_min,
c_max [N s/m], parallel damping [N s/m], lag (1.0: invert the driver lag), observer
load-cell gain [-], the packed damper (DamperVh block)."""

MinMaxState = layout("MinMaxState", obs=ObsState.size, v_prev=1)
"""State of the two-state laws: damper observer (:data:`ObsState`), previous command [V]."""

MODES = ("onoff", "force")


@numba.njit(cache=True, error_model="numpy", inline="always")
def minmax_observe(fp, state, meas):
    """Advance the damper observer of a two-state law; returns (x [m], x' [m/s])."""
    dp = block_dp(fp, MinMaxFp.dp)
    obs = state[MinMaxState.obs : MinMaxState.obs + ObsState.size]
    return observer_measure(obs, meas, state[MinMaxState.v_prev], dp, fp[MinMaxFp.obs_gain],
                            fp[MinMaxFp.c_par])  # fmt: skip


@numba.njit(cache=True, error_model="numpy")
def minmax_apply(on, x, xd, fp, state, meas, log):
    """Command [V] for maximum (``on``) or minimum damping; stores it as the previous one.

    ``mode=onoff``: v_max or 0 V.  ``mode=force``: the force c_max*x' or c_min*x' tracked
    from the observer state, which the caller has advanced to this step (travel ``x`` [m],
    rate ``xd`` [m/s]; :func:`minmax_observe`).  Logs the state (1 max, 0 min) and the
    desired force [N] (NaN in the on-off mode).
    """
    if fp[MinMaxFp.force] == 0.0:
        v = fp[MinMaxFp.v_max] if on else 0.0
        f_des = np.nan
    else:
        c = fp[MinMaxFp.c_max] if on else fp[MinMaxFp.c_min]
        f_des = c * xd
        obs = state[MinMaxState.obs : MinMaxState.obs + ObsState.size]
        v, _ = track_force(obs, f_des, x, xd, fp[MinMaxFp.c_par], meas[M.DT],
                           fp[MinMaxFp.lag], block_dp(fp, MinMaxFp.dp))  # fmt: skip
    state[MinMaxState.v_prev] = v
    log[0] = 1.0 if on else 0.0
    log[1] = f_des
    return v


@numba.njit(cache=True, error_model="numpy")
def minmax_command(on, fp, state, meas, log):
    """:func:`minmax_apply`, the observer advanced first where ``mode=force`` needs it."""
    x, xd = 0.0, 0.0
    if fp[MinMaxFp.force] != 0.0:
        x, xd = minmax_observe(fp, state, meas)
    return minmax_apply(on, x, xd, fp, state, meas, log)


@numba.njit(cache=True, error_model="numpy")
def add_step(fp, ip, state, meas, log):
    """ADD step: maximum damping when a_s*(v_s - v_u) > 0 (module docstring)."""
    return minmax_command(meas[M.AS] * meas[M.TRAVEL_VEL] > 0.0, fp, state, meas, log)


class MinMaxLaw:
    """Options shared by the two-state laws (ADD, SH-ADD; a mixin before
    :class:`~semiactive.control.base.CompiledController`): see the module docstring.

    Parameters
    ----------
    mode : {"onoff", "force"}
        On-off between 0 V and v_max, or the tracked force c*(v_s - v_u).
    c_min, c_max : float
        Minimum and maximum damping of ``mode=force`` [N s/m].
    lag : bool
        ``mode=force``: invert the driver lag.
    obs_gain : float
        ``mode=force``: load-cell gain of the damper observer in [0, 1] [-].
    """

    log_names = ("max_damping", "f_des")
    log_units = {"max_damping": "-", "f_des": "N"}

    name: str

    def __init__(self, mode: str = "onoff", c_min: float = 0.0, c_max: float = 4000.0,
                 lag: bool = True, obs_gain: float = 0.5) -> None:  # fmt: skip
        CompiledController.__init__(self)  # type: ignore[arg-type]
        if mode not in MODES:
            raise ConfigError("controller.mode", mode, "onoff or force")
        self.mode = mode
        self.c_min = check_positive("controller.c_min", c_min, "N s/m", allow_zero=True)
        self.c_max = check_positive("controller.c_max", c_max, "N s/m", allow_zero=True)
        if self.c_max < self.c_min:
            raise ConfigError("controller.c_max", c_max, f">= c_min = {self.c_min:g} [N s/m]")
        self.lag = bool(lag)
        self.obs_gain = check_range("controller.obs_gain", obs_gain, 0.0, 1.0, "-")

    def minmax_fp(self, ctx: ControlContext) -> np.ndarray:
        """The packed :data:`MinMaxFp` block for ``ctx``."""
        if ctx.damper is None:
            raise ConfigError(
                "controller", self.name, "a controller for the MR damper (not passive)"
            )
        return pack(MinMaxFp, v_max=ctx.v_max, force=1.0 if self.mode == "force" else 0.0,
                    c_min=self.c_min, c_max=self.c_max, c_par=ctx.parallel_damping,
                    lag=1.0 if self.lag else 0.0, obs_gain=self.obs_gain,
                    dp=damper_block(ctx.damper, ctx.v_max))  # fmt: skip

    def config(self) -> dict[str, Any]:
        d: dict[str, Any] = {"type": self.name, "mode": self.mode}
        if self.mode == "force":
            d.update(c_min=self.c_min, c_max=self.c_max, lag=self.lag, obs_gain=self.obs_gain)
        return d


class ADD(MinMaxLaw, CompiledController):
    """Acceleration-driven damper (module docstring); options of :class:`MinMaxLaw`."""

    name = "add"
    kind = Kind.ADD
    requires = ("body_acc", "susp_travel")

    def pack(self, ctx: ControlContext) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        state = pack(MinMaxState, obs=new_observer(), v_prev=0.0)
        return self.minmax_fp(ctx), np.zeros(1, np.int64), state

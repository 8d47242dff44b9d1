"""Force tracking through the damper's inverse model; the force-tracking skyhook family.

A law that asks for a damper force F_des [N] (the measurement vector's convention: the
dynamic force, positive resisting extension, parallel damping included) gets its command
in three steps, each a compiled function reused by other controllers:

1. the damper-state observer (:mod:`semiactive.control.damper_observer`) brings the
   controller's copy of (y, z, u) to this step from the measured travel, the travel-rate
   estimate and the command held since the last step (and the command feedback and a load
   cell where the sensor set has them);
2. the inverse model (:func:`semiactive.models.inverse.effective_voltage_for`) gives the
   effective voltage u* whose instantaneous force is F_des - c_par*x' for that state
   (the nearest reachable force where F_des is out of reach: an MR damper only dissipates,
   and its force at 0 V is not zero);
3. :func:`semiactive.models.inverse.command_for` inverts the current driver's first-order
   lag, so that u reaches u* at the end of the control period (``lag=false``: command u*
   itself).

Continuous skyhook / groundhook / hybrid (Karnopp et al. 1974; the hybrid of Ahmadian's
line of work) ask for the signed force::

    F_des = alpha*c_sky*vs*S_sky + (1 - alpha)*c_gnd*(-vu)*S_gnd
    S_sky = [vs*(vs - vu) > 0],  S_gnd = [-vu*(vs - vu) > 0]

(the force on the body is -F_des: a damper to the sky for the body, to the ground for the
wheel, where a passive element can give it).  ``--controller skyhook:mode=continuous``
(and ``groundhook``, ``hybrid``) run this law, kind ``HYBRID_FT``.  With an explicit
``f_gain`` the continuous mode keeps the former linear conversion
``v = clip(|F_des|/f_gain, 0, v_max)`` (:class:`semiactive.control.laws.Hybrid`), and the
on-off forms are unchanged.

The packed damper: a :data:`~semiactive.models.damper.DamperVh` block of the float vector
(the slopes zero for a damper without a voltage-dependent shape: the same numbers, one
compiled code for every damper model).
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
from numba.np.unsafe.ndarray import to_fixed_tuple

from semiactive.base.errors import ConfigError, check_range
from semiactive.base.layout import layout, pack
from semiactive.control import measurements as M
from semiactive.control.base import CompiledController, ControlContext
from semiactive.control.damper_observer import ObsState, new_observer, observer_measure
from semiactive.control.kinds import Kind
from semiactive.control.laws import Hybrid
from semiactive.models.damper import DamperDp, SpencerDamper
from semiactive.models.inverse import command_for, effective_voltage_for
from semiactive.models.kernels import N_DP_VH

__all__ = [
    "TrackFp",
    "TrackState",
    "TrackingHybrid",
    "damper_block",
    "track_force",
    "tracking_hybrid_step",
]

TrackFp = layout(
    "TrackFp", alpha=1, c_sky=1, c_gnd=1, v_max=1, c_par=1, lag=1, obs_gain=1, dp=N_DP_VH
)
"""Float parameters: skyhook weight alpha [-], c_sky, c_gnd [N s/m], v_max [V], parallel
damping c_par [N s/m], lag (1.0: invert the driver lag), observer load-cell gain [-], the
packed damper (a DamperVh block)."""

TrackState = layout("TrackState", obs=ObsState.size, v_prev=1)
"""State: the damper observer (:data:`ObsState`), the previous command [V]."""


def damper_block(damper: SpencerDamper, v_max: float | None = None) -> np.ndarray:
    """The damper packed as a :data:`~semiactive.models.damper.DamperVh` block (slopes 0
    for a damper without a voltage-dependent hysteresis shape), its ``v_max`` replaced by
    the run's saturation ``v_max`` [V] when given."""
    p = damper.packed()
    block = np.pad(p, (0, N_DP_VH - p.size))
    if v_max is not None:
        block[DamperDp.v_max] = v_max
    return block


@numba.njit(cache=True, error_model="numpy", inline="always")
def block_dp(fp, off):
    """The damper block at ``fp[off:]`` as the kernels' DamperVh tuple."""
    return to_fixed_tuple(fp[off : off + N_DP_VH], N_DP_VH)


@numba.njit(cache=True, error_model="numpy")
def track_force(obs, f_des, x, xd, c_par, period, lag, dp):
    """Command [V] for the wanted damper force ``f_des`` [N] (steps 2-3 of the module
    docstring) from the observer state ``obs`` at travel ``x`` [m] and rate ``xd`` [m/s].

    Returns ``(v, u_target)``: the command and the effective voltage it aims at [V].
    """
    u_t = effective_voltage_for(f_des - c_par * xd, x, xd, obs[ObsState.y], obs[ObsState.z], dp)
    if lag != 0.0:
        return command_for(u_t, obs[ObsState.u], period, dp), u_t
    return u_t, u_t


@numba.njit(cache=True, error_model="numpy")
def tracking_hybrid_step(fp, ip, state, meas, log):
    """Force-tracking skyhook / groundhook / hybrid step; returns the command [V].

    Logs the desired force f_des [N] and the effective voltage aimed at, u_target [V].
    """
    dp = block_dp(fp, TrackFp.dp)
    obs = state[TrackState.obs : TrackState.obs + ObsState.size]
    c_par = fp[TrackFp.c_par]
    x, xd = observer_measure(obs, meas, state[TrackState.v_prev], dp, fp[TrackFp.obs_gain], c_par)
    vs = meas[M.VS]
    vu = meas[M.VU]
    vrel = vs - vu
    alpha = fp[TrackFp.alpha]
    f_des = 0.0
    if vs * vrel > 0.0:
        f_des += alpha * fp[TrackFp.c_sky] * vs
    if -vu * vrel > 0.0:
        f_des -= (1.0 - alpha) * fp[TrackFp.c_gnd] * vu
    v, u_t = track_force(obs, f_des, x, xd, c_par, meas[M.DT], fp[TrackFp.lag], dp)
    state[TrackState.v_prev] = v
    log[0] = f_des
    log[1] = u_t
    return v


class TrackingHybrid(CompiledController):
    """Continuous skyhook / groundhook / hybrid tracking its force through the inverse model.

    Parameters
    ----------
    alpha : float
        Skyhook weight in [0, 1] [-] (1: skyhook, 0: groundhook).
    c_sky, c_gnd : float
        Skyhook and groundhook damping [N s/m].
    lag : bool
        Invert the current driver's lag (:func:`~semiactive.models.inverse.command_for`);
        False commands the effective voltage of the wanted force directly.
    obs_gain : float
        Load-cell correction gain of the damper observer in [0, 1] [-] (used only where the
        sensor set has a load cell).
    name : str
        ``skyhook``, ``groundhook`` or ``hybrid`` (tables and result metadata).
    """

    kind = Kind.HYBRID_FT
    requires = ("body_acc", "susp_travel")  # body/wheel velocity and travel estimates
    log_names = ("f_des", "u_target")
    log_units = {"f_des": "N", "u_target": "V"}

    def __init__(self, alpha: float = 1.0, c_sky: float = 4000.0, c_gnd: float = 4000.0,
                 lag: bool = True, obs_gain: float = 0.5, name: str = "hybrid") -> None:  # fmt: skip
        super().__init__()
        # The option checks of the linear form (one place for their messages).
        ref = Hybrid(alpha=alpha, mode="continuous", c_sky=c_sky, c_gnd=c_gnd, name=name)
        self.alpha, self.c_sky, self.c_gnd, self.name = ref.alpha, ref.c_sky, ref.c_gnd, name
        self.lag = bool(lag)
        self.obs_gain = check_range("controller.obs_gain", obs_gain, 0.0, 1.0, "-")

    def pack(self, ctx: ControlContext) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if ctx.damper is None:
            raise ConfigError(
                "controller", self.name, "a controller for the MR damper (not passive)"
            )
        fp = pack(TrackFp, alpha=self.alpha, c_sky=self.c_sky, c_gnd=self.c_gnd,
                  v_max=ctx.v_max, c_par=ctx.parallel_damping, lag=1.0 if self.lag else 0.0,
                  obs_gain=self.obs_gain, dp=damper_block(ctx.damper, ctx.v_max))  # fmt: skip
        state = pack(TrackState, obs=new_observer(), v_prev=0.0)
        return fp, np.zeros(1, np.int64), state

    def config(self) -> dict[str, Any]:
        return {"type": self.name, "alpha": self.alpha, "mode": "continuous",
                "c_sky": self.c_sky, "c_gnd": self.c_gnd, "force": "inverse-model",
                "lag": self.lag, "obs_gain": self.obs_gain}  # fmt: skip

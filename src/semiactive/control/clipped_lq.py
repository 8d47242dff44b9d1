"""Clipped-optimal LQ: the active LQ force, clipped to what the MR damper can give.

Design (:mod:`semiactive.control.lq`): the infinite-horizon discrete LQ gain ``K`` of the
linear quarter car with the ISO 2631 Wk filter as extra states, at the control period, for
the cost ``a_w^2 + q_travel*travel^2 + q_tyre*(kt*tyre_defl)^2 + r*f^2`` (the weights of
:class:`~semiactive.control.lq.LqWeights`).  Each control step:

1. the car states come from the measurement vector (travel sensor, estimated velocities,
   wheel displacement and road; :func:`~semiactive.control.model_based.car_state`), the Wk
   filter states from the controller's own filter of the body accelerometer;
2. the desired force is ``f_des = -K X``;
3. the damper-state observer (:mod:`semiactive.control.damper_observer`) advances the
   controller's internal damper model (y, z, u are not measurable) with the measured travel
   and the last command;
4. ``f_des`` is clipped to the band of forces the damper can reach within the control period
   at the present travel, travel rate and damper state
   (:func:`~semiactive.control.model_based.reachable_band`), the effective voltage of the
   clipped force follows from the inverse model
   (:func:`semiactive.models.inverse.effective_voltage_for`) and the command from the driver
   lag (:func:`semiactive.models.inverse.command_for`).

This is the one-step end of the hybrid-MPC sequence of Giorgetti, Bemporad, Tseng and Hrovat
(explicit MPC with a horizon of one step reduces to clipped LQ); :mod:`semiactive.control.mpc`
is the same cost over a horizon.  The internal damper is packed as a DamperVh block (zero
slopes for a damper without a voltage-dependent hysteresis shape), so the ``spencer-vh``
presets are modelled too.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from semiactive.base.errors import ConfigError
from semiactive.base.layout import layout, pack
from semiactive.control import measurements as M
from semiactive.control.base import CompiledController, ControlContext
from semiactive.control.damper_observer import ObsState, new_observer, observer_measure
from semiactive.control.force_tracking import block_dp, damper_block
from semiactive.control.kinds import Kind
from semiactive.control.lq import DEFAULT_WEIGHTS, LqWeights, augmented_model, lq_design
from semiactive.control.model_based import (
    N_AUG,
    N_WK,
    car_state,
    clip,
    reachable_band,
    wk_observe,
)
from semiactive.models.inverse import command_for, effective_voltage_for
from semiactive.models.kernels import N_DP_VH

ClqFp = layout(
    "ClqFp", K=N_AUG, Aw=N_WK * N_WK, Bw=N_WK, Ca=N_AUG, Da=1, v_max=1, period=1,
    obs_gain=1, c_par=1, dp=N_DP_VH,
)  # fmt: skip
"""Float parameters: LQ gain [N per state unit], the Wk filter (row-major ``Aw``, ``Bw``),
the body acceleration of the design model ``Ca``, ``Da`` (used without a body
accelerometer), v_max [V], control period [s], the observer's load-cell gain [-] and the
parallel damping [N s/m], the internal damper (a DamperVh block)."""
ClqState = layout("ClqState", X=N_AUG, tmp=N_WK, obs=ObsState.size, v_prev=1)
"""State: augmented design state (car, Wk filter), work space, the damper observer, the last
command [V]."""

OBS_GAIN = 0.5
"""Load-cell correction gain of the damper observer [-] (as Fuzzy-DE-PID's ``obs_gain``)."""

LOG_NAMES = ("force_des", "force_lo", "force_hi")
LOG_UNITS = {"force_des": "N", "force_lo": "N", "force_hi": "N"}


@numba.njit(cache=True, error_model="numpy", inline="always")
def observe_damper(fp, off_dp, obs_gain, c_par, obs, v_prev, meas):
    """Advance the internal damper observer ``obs`` (the command ``v_prev`` [V] held since
    the last step; the load cell, where fitted, corrects it with ``obs_gain``, the parallel
    damping ``c_par`` [N s/m] taken out of its reading); returns ``(x, xd, y, z, u, dp)``."""
    dp = block_dp(fp, off_dp)
    x, xd = observer_measure(obs, meas, v_prev, dp, obs_gain, c_par)
    return x, xd, obs[ObsState.y], obs[ObsState.z], obs[ObsState.u], dp


@numba.njit(cache=True, error_model="numpy")
def clipped_lq_step(fp, ip, state, meas, log):
    """One step of clipped-optimal LQ (module docstring); returns the command [V]."""
    X = state[ClqState.X : ClqState.X + N_AUG]
    car_state(meas, X)
    f_des = 0.0
    for i in range(N_AUG):
        f_des -= fp[ClqFp.K + i] * X[i]
    dt = meas[M.DT]
    obs = state[ClqState.obs : ClqState.obs + ObsState.size]
    x, xd, y, z, u, dp = observe_damper(fp, ClqFp.dp, fp[ClqFp.obs_gain], fp[ClqFp.c_par], obs,
                                        state[ClqState.v_prev], meas)  # fmt: skip
    lo, hi = reachable_band(dt, u, x, xd, y, z, dp)
    f = clip(f_des, lo, hi)
    u_t = effective_voltage_for(f, x, xd, y, z, dp)
    v = command_for(u_t, u, dt, dp)
    # The controller's Wk filter, fed with the accelerometer (or the model's acceleration).
    wk_observe(X, meas, f, fp, ClqFp.Ca, ClqFp.Da, ClqFp.Aw, ClqFp.Bw,
               state[ClqState.tmp : ClqState.tmp + N_WK])  # fmt: skip
    state[ClqState.v_prev] = v
    log[0] = f_des
    log[1] = lo
    log[2] = hi
    return v


def design_arrays(ctx: ControlContext, weights: LqWeights) -> dict[str, Any]:
    """The design model and LQ gain of a run (shared by clipped LQ and the MPC)."""
    if ctx.damper is None:
        raise ConfigError("controller", "a model-based law", "a controller for the MR damper")
    model = augmented_model(ctx.vehicle, ctx.parallel_damping, ctx.period)
    if model.Aw.shape[0] != N_WK:  # pragma: no cover - the Wk filter has 4 sections
        raise ConfigError("wk filter order", model.Aw.shape[0], str(N_WK))
    K, P = lq_design(model, weights)
    dp = damper_block(ctx.damper, ctx.v_max)
    return {"model": model, "K": K, "P": P, "dp": dp}


class ClippedLQ(CompiledController):
    """Clipped-optimal LQ on the Wk-augmented linear quarter car (module docstring).

    Parameters
    ----------
    q_travel : float
        Travel weight [(m/s^2)^2/m^2], >= 0.
    q_tyre : float
        Dynamic tyre load weight [(m/s^2)^2/N^2], >= 0.
    r : float
        Force weight [(m/s^2)^2/N^2], > 0.
    """

    kind = Kind.CLIPPED_LQ
    name = "clipped-lq"
    requires = ("body_acc", "susp_travel")
    log_names = LOG_NAMES
    log_units = LOG_UNITS

    def __init__(self, q_travel: float = DEFAULT_WEIGHTS.q_travel,
                 q_tyre: float = DEFAULT_WEIGHTS.q_tyre, r: float = DEFAULT_WEIGHTS.r) -> None:  # fmt: skip
        super().__init__()
        self.weights = LqWeights(q_travel=q_travel, q_tyre=q_tyre, r=r)

    def pack(self, ctx: ControlContext) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        d = design_arrays(ctx, self.weights)
        m = d["model"]
        fp = pack(ClqFp, K=d["K"], Aw=m.Aw.ravel(), Bw=m.Bw, Ca=m.Ca, Da=m.Da,
                  v_max=ctx.v_max, period=ctx.period, obs_gain=OBS_GAIN,
                  c_par=ctx.parallel_damping, dp=d["dp"])  # fmt: skip
        st = np.zeros(ClqState.size)
        st[ClqState.obs : ClqState.obs + ObsState.size] = new_observer()
        return fp, np.zeros(1, np.int64), st

    def config(self) -> dict[str, Any]:
        w = self.weights
        return {"type": self.name, "q_travel": w.q_travel, "q_tyre": w.q_tyre, "r": w.r}

"""Model-predictive control of the MR damper over a horizon, in real time at the control rate.

The hybrid-MPC view of Giorgetti, Bemporad, Tseng and Hrovat (the semi-active quarter car is
a piecewise affine system; MPC over a growing horizon tends to the exact semi-active optimum,
a one-step horizon gives clipped LQ, :mod:`semiactive.control.clipped_lq`), made cheap enough
for 1 kHz on one core:

* **Prediction model**: the linear quarter car with the ISO 2631 Wk filter as states
  (:mod:`semiactive.control.lq`) at the control period ``T``, from the estimate ``X0`` (car
  states from the measurement vector, Wk states from the controller's own filter of the body
  accelerometer).  Without a road-preview sensor the road velocity over the horizon is taken
  as zero (its expectation).
* **Cost**: the LQ cost ``sum_j a_w,j^2 + q_travel*travel_j^2 + q_tyre*(kt*tyre_j)^2 + r*f_j^2``
  over ``N = horizon/T`` steps, with the LQ Riccati solution as terminal cost, so that
  without constraints the first move is the LQ force exactly (a test checks it).  Stacked,
  it is the quadratic ``F'AF + 2 (B X0)'F`` in the forces ``F = (f_0 .. f_N-1)``; ``A`` and
  ``B`` are computed once, at set-up.
* **Constraints (passivity and voltage limits)**: ``f_j`` in the band of forces the damper
  can reach by the end of step ``j`` (:func:`~semiactive.control.model_based.reachable_band`):
  the damper model at effective voltages between what the driver lag allows from the
  present ``u``, evaluated at the predicted travel and travel rate and the internal damper
  state (``y`` held, ``z`` flipped where the predicted travel rate changes sign: the
  hysteresis turns round at a reversal).  The band depends on the predicted motion, which
  depends on ``F``: ``outer`` rounds re-predict the motion with the last solution (a
  sequential convexification of the hybrid problem).
* **Solver**: projected Gauss-Seidel on the box-constrained quadratic program (exact
  minimisation along each force in turn, projected on its band), ``iters`` sweeps per round,
  warm-started from the previous step's solution shifted by one step.  Fixed work per step:
  no clock is read, results are reproducible bit for bit.
* **Output**: the first force, through the inverse damper model and the driver lag, as the
  command (:func:`semiactive.models.inverse.effective_voltage_for`,
  :func:`~semiactive.models.inverse.command_for`).

Horizon up to :data:`N_MAX` steps (100 ms at 1 kHz).  The internal damper is packed as a
DamperVh block (zero slopes for a damper without a voltage-dependent hysteresis shape).
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from semiactive.base.errors import ConfigError, check_range
from semiactive.base.layout import layout, pack
from semiactive.control import measurements as M
from semiactive.control.base import CompiledController, ControlContext
from semiactive.control.clipped_lq import OBS_GAIN, design_arrays, observe_damper
from semiactive.control.damper_observer import ObsState, new_observer
from semiactive.control.kinds import Kind
from semiactive.control.lq import DEFAULT_WEIGHTS, LqWeights, horizon_matrices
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

N_MAX = 100
"""Longest horizon [control steps]."""

MpcIp = layout("MpcIp", n_h=1, iters=1, outer=1)
"""Int parameters: horizon [steps], Gauss-Seidel sweeps per round, rounds."""
MpcFp = layout(
    "MpcFp", Aw=N_WK * N_WK, Bw=N_WK, Ca=N_AUG, Da=1, v_max=1, period=1, obs_gain=1, c_par=1,
    dp=N_DP_VH,
    A=N_MAX * N_MAX, B=N_MAX * N_AUG, Sx=N_MAX * N_AUG, Tx=N_MAX * N_MAX, Sv=N_MAX * N_AUG,
    Tv=N_MAX * N_MAX,
)  # fmt: skip
"""Float parameters: the Wk filter, the design model's body acceleration, v_max [V], period
[s], the observer's load-cell gain [-] and parallel damping [N s/m], internal damper
(a DamperVh block), then row-major blocks of N_MAX rows: the quadratic ``A``
(N x N used), the linear map ``B`` (b = B X0), and the predicted travel ``x_j = Sx_j X0 +
Tx_j F`` and travel rate ``v_j = Sv_j X0 + Tv_j F``."""
MpcState = layout(
    "MpcState", X=N_AUG, tmp=N_WK, obs=ObsState.size, F=N_MAX, b=N_MAX, lo=N_MAX, hi=N_MAX,
    v_prev=1,
)  # fmt: skip
"""State: augmented design state, work space, damper observer, the last solution (warm
start), the linear term, the bands [N], and the last command [V]."""

LOG_NAMES = ("force_des", "force_lo", "force_hi")
LOG_UNITS = {"force_des": "N", "force_lo": "N", "force_hi": "N"}


@numba.njit(cache=True, error_model="numpy", inline="always")
def _row_dot(fp, off, row, width, vec, n):
    s = 0.0
    base = off + row * width
    for i in range(n):
        s += fp[base + i] * vec[i]
    return s


@numba.njit(cache=True, error_model="numpy")
def mpc_step(fp, ip, state, meas, log):
    """One MPC step (module docstring); returns the command [V]."""
    n_h = ip[MpcIp.n_h]
    X = state[MpcState.X : MpcState.X + N_AUG]
    F = state[MpcState.F : MpcState.F + N_MAX]
    b = state[MpcState.b : MpcState.b + N_MAX]
    lo = state[MpcState.lo : MpcState.lo + N_MAX]
    hi = state[MpcState.hi : MpcState.hi + N_MAX]
    car_state(meas, X)
    T = meas[M.DT]
    obs = state[MpcState.obs : MpcState.obs + ObsState.size]
    x, xd, y, z, u, dp = observe_damper(fp, MpcFp.dp, fp[MpcFp.obs_gain], fp[MpcFp.c_par], obs,
                                        state[MpcState.v_prev], meas)  # fmt: skip
    for j in range(n_h):
        b[j] = _row_dot(fp, MpcFp.B, j, N_AUG, X, N_AUG)
    # Warm start: the last solution shifted by one step.
    for j in range(n_h - 1):
        F[j] = F[j + 1]
    for _ in range(ip[MpcIp.outer]):
        for j in range(n_h):
            xj = _row_dot(fp, MpcFp.Sx, j, N_AUG, X, N_AUG) + _row_dot(
                fp, MpcFp.Tx, j, N_MAX, F, n_h
            )
            vj = _row_dot(fp, MpcFp.Sv, j, N_AUG, X, N_AUG) + _row_dot(
                fp, MpcFp.Tv, j, N_MAX, F, n_h
            )
            if j == 0:
                xj, vj = x, xd  # the measured travel and rate at the present step
            zj = z if vj * xd >= 0.0 else -z
            lo[j], hi[j] = reachable_band((j + 1) * T, u, xj, vj, y, zj, dp)
        for _ in range(ip[MpcIp.iters]):
            for j in range(n_h):
                a_jj = fp[MpcFp.A + j * N_MAX + j]
                g = _row_dot(fp, MpcFp.A, j, N_MAX, F, n_h) + b[j]
                F[j] = clip(F[j] - g / a_jj, lo[j], hi[j])
    f = F[0]
    u_t = effective_voltage_for(f, x, xd, y, z, dp)
    v = command_for(u_t, u, T, dp)
    wk_observe(X, meas, f, fp, MpcFp.Ca, MpcFp.Da, MpcFp.Aw, MpcFp.Bw,
               state[MpcState.tmp : MpcState.tmp + N_WK])  # fmt: skip
    state[MpcState.v_prev] = v
    log[0] = f
    log[1] = lo[0]
    log[2] = hi[0]
    return v


def _padded(a: np.ndarray, rows: int, cols: int) -> np.ndarray:
    out = np.zeros((rows, cols))
    out[: a.shape[0], : a.shape[1]] = a
    return out.ravel()


class MPC(CompiledController):
    """Semi-active MPC over a horizon (module docstring).

    Parameters
    ----------
    horizon : float
        Prediction horizon [s]; a whole number of control periods, at most N_MAX of them.
    q_travel, q_tyre, r : float
        Cost weights (:class:`~semiactive.control.lq.LqWeights`).
    iters : int
        Gauss-Seidel sweeps per round, >= 1.
    outer : int
        Rounds of re-predicting the motion for the bands, >= 1.
    """

    kind = Kind.MPC
    name = "mpc"
    requires = ("body_acc", "susp_travel")
    log_names = LOG_NAMES
    log_units = LOG_UNITS

    def __init__(self, horizon: float = 0.05, q_travel: float = DEFAULT_WEIGHTS.q_travel,
                 q_tyre: float = DEFAULT_WEIGHTS.q_tyre, r: float = DEFAULT_WEIGHTS.r,
                 iters: int = 20, outer: int = 1) -> None:  # fmt: skip
        super().__init__()
        self.horizon = check_range("controller.horizon", horizon, 1e-3, 1.0, "s")
        self.weights = LqWeights(q_travel=q_travel, q_tyre=q_tyre, r=r)
        for field, val in (("iters", iters), ("outer", outer)):
            if isinstance(val, bool) or int(val) != val or not 1 <= val <= 1000:
                raise ConfigError(f"controller.{field}", val, "an integer in [1, 1000]")
        self.iters, self.outer = int(iters), int(outer)

    def steps(self, period: float) -> int:
        """Horizon in control steps for the control ``period`` [s]."""
        n_h = round(self.horizon / period)
        if abs(n_h * period - self.horizon) > 1e-9 * max(1.0, self.horizon) or not (
            1 <= n_h <= N_MAX
        ):
            raise ConfigError("controller.horizon", self.horizon,
                              f"a multiple of the control period {period:g} s, at most "
                              f"{N_MAX} periods ({N_MAX * period:g} s)")  # fmt: skip
        return n_h

    def pack(self, ctx: ControlContext) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n_h = self.steps(ctx.period)
        d = design_arrays(ctx, self.weights)
        m = d["model"]
        hm = horizon_matrices(m, self.weights, d["P"], n_h)
        fp = pack(
            MpcFp, Aw=m.Aw.ravel(), Bw=m.Bw, Ca=m.Ca, Da=m.Da, v_max=ctx.v_max,
            period=ctx.period, obs_gain=OBS_GAIN, c_par=ctx.parallel_damping, dp=d["dp"], A=_padded(hm["A"], N_MAX, N_MAX),
            B=_padded(hm["B"], N_MAX, N_AUG), Sx=_padded(hm["Sx"], N_MAX, N_AUG),
            Tx=_padded(hm["Tx"], N_MAX, N_MAX), Sv=_padded(hm["Sv"], N_MAX, N_AUG),
            Tv=_padded(hm["Tv"], N_MAX, N_MAX),
        )  # fmt: skip
        ip = pack(MpcIp, np.int64, n_h=n_h, iters=self.iters, outer=self.outer)
        st = np.zeros(MpcState.size)
        st[MpcState.obs : MpcState.obs + ObsState.size] = new_observer()
        return fp, ip, st

    def config(self) -> dict[str, Any]:
        w = self.weights
        return {"type": self.name, "horizon": self.horizon, "q_travel": w.q_travel,
                "q_tyre": w.q_tyre, "r": w.r, "iters": self.iters, "outer": self.outer}  # fmt: skip

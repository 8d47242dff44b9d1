"""Compiled closed-loop simulation of the quarter car.

The control loop runs at a fixed control period Tc = n_sub*h: at each control step the
controller sees the measurements, returns a voltage that is saturated to [0, v_max] and held
for n_sub integration steps of the ROS2 scheme (:func:`semiactive.models.kernels.ros2_step`).
The road is sampled on the integration grid (``road[j]`` at t = j*h).
"""

from __future__ import annotations

import numba
import numpy as np

from semiactive.control import measurements as M
from semiactive.control.dispatch import controller_step
from semiactive.models.kernels import N_STATE, VS, VU, ZS, ZU, U, Y, Z, ros2_step, vehicle_rhs
from semiactive.simulation.clock import ticks

# Output columns of the closed-loop kernel (one row per control step).
OUT_COLUMNS: tuple[str, ...] = (
    "t", "road", "body_disp", "wheel_disp", "body_vel", "wheel_vel", "body_acc", "wheel_acc",
    "susp_travel", "susp_vel", "tyre_defl", "damper_force", "voltage", "voltage_eff",
    "damper_y", "damper_z",
)  # fmt: skip
OUT_UNITS: dict[str, str] = {
    "t": "s", "road": "m", "body_disp": "m", "wheel_disp": "m", "body_vel": "m/s",
    "wheel_vel": "m/s", "body_acc": "m/s^2", "wheel_acc": "m/s^2", "susp_travel": "m",
    "susp_vel": "m/s", "tyre_defl": "m", "damper_force": "N", "voltage": "V",
    "voltage_eff": "V", "damper_y": "m", "damper_z": "m",
}  # fmt: skip
N_OUT = len(OUT_COLUMNS)

STATUS_OK = -1


@numba.njit(cache=True)
def measure(s, t, zr, dt, vp, dp, der, meas):
    """Fill ``meas`` from state ``s`` at time ``t`` [s] with road ``zr`` [m]; returns force [N]."""
    force, _, _, _ = vehicle_rhs(s, zr, s[U], vp, dp, der)
    meas[M.T] = t
    meas[M.ZS] = s[ZS]
    meas[M.ZU] = s[ZU]
    meas[M.VS] = s[VS]
    meas[M.VU] = s[VU]
    meas[M.AS] = der[VS]
    meas[M.AU] = der[VU]
    meas[M.TRAVEL] = s[ZS] - s[ZU]
    meas[M.TRAVEL_VEL] = s[VS] - s[VU]
    meas[M.FORCE] = force
    meas[M.ROAD] = zr
    meas[M.U_EFF] = s[U]
    meas[M.DT] = dt
    return force


@numba.njit(cache=True)
def advance(s, road, j0, n_sub, h, v, vp, dp, k1, k2, tmp):
    """Integrate ``n_sub`` ROS2 steps from grid index ``j0`` with voltage ``v`` held.

    Returns True while the state stays finite.
    """
    for k in range(n_sub):
        ros2_step(s, road[j0 + k], road[j0 + k + 1], v, h, vp, dp, k1, k2, tmp)
    for i in range(N_STATE):
        if not np.isfinite(s[i]):
            return False
    return True


@numba.njit(cache=True)
def state_out_of_bounds(s, disp_limit, z_limit):
    """True when displacements or z leave physically possible bounds (divergence)."""
    return abs(s[ZS]) > disp_limit or abs(s[ZU]) > disp_limit or abs(s[Z]) > z_limit


@numba.njit(cache=True)
def record(row, s, meas, force, v):
    """Write one output row (see :data:`OUT_COLUMNS`)."""
    row[0] = meas[M.T]
    row[1] = meas[M.ROAD]
    row[2] = s[ZS]
    row[3] = s[ZU]
    row[4] = s[VS]
    row[5] = s[VU]
    row[6] = meas[M.AS]
    row[7] = meas[M.AU]
    row[8] = meas[M.TRAVEL]
    row[9] = meas[M.TRAVEL_VEL]
    row[10] = s[ZU] - meas[M.ROAD]
    row[11] = force
    row[12] = v
    row[13] = s[U]
    row[14] = s[Y]
    row[15] = s[Z]


@numba.njit(cache=True)
def closed_loop(
    s, vp, dp, road, n_ctrl, n_sub, h, v_max, kind, fp, ip, cstate, out, log_out, lat,
    disp_limit, z_limit,
):  # fmt: skip
    """Run ``n_ctrl`` control steps of the built-in controller ``kind``.

    Parameters
    ----------
    s : ndarray (7,)
        Initial state, advanced in place.
    vp, dp : ndarray
        Packed vehicle and damper parameters.
    road : ndarray (n_ctrl*n_sub + 1,)
        Road elevation on the integration grid [m].
    n_ctrl, n_sub : int
        Number of control steps; integration steps per control step.
    h : float
        Integration step [s].
    v_max : float
        Voltage saturation [V].
    kind, fp, ip, cstate :
        Controller kind id, float and int parameters, state (see
        :mod:`semiactive.control.dispatch`).
    out : ndarray (n_ctrl, N_OUT)
        Output rows.
    log_out : ndarray (n_ctrl, n_log)
        Controller diagnostics per step.
    lat : ndarray (n_ctrl,) int64
        Controller step latency [ticks].
    disp_limit, z_limit : float
        Divergence bounds for |zs|, |zu| [m] and |z| [m].

    Returns
    -------
    int
        :data:`STATUS_OK`, or the index of the control step after which the state
        diverged.
    """
    log = np.zeros(max(log_out.shape[1], 1))
    return closed_loop_span(
        s, vp, dp, road, 0, n_ctrl, n_sub, h, v_max, kind, fp, ip, cstate, out, log_out, lat,
        disp_limit, z_limit, log,
    )  # fmt: skip


@numba.njit(cache=True, nogil=True)
def closed_loop_span(
    s, vp, dp, road, i0, i1, n_sub, h, v_max, kind, fp, ip, cstate, out, log_out, lat,
    disp_limit, z_limit, log,
):  # fmt: skip
    """Control steps ``i0 <= i < i1`` of :func:`closed_loop` (the loop body of both).

    Everything that persists from one control step to the next lives in the arguments
    (``s``, ``cstate``, ``log``), so running ``[0, n)`` in consecutive spans gives the same
    bits as one call: :func:`semiactive.simulation.run` uses this to report progress and to
    stop between spans.  ``out``, ``log_out`` and ``lat`` are indexed by the global step
    ``i``; ``log`` is the controller's diagnostics buffer (size ``max(n_log, 1)``).
    Called from Python it releases the GIL (``nogil``), so a server thread stays
    responsive while a run advances in a worker thread.

    Returns
    -------
    int
        :data:`STATUS_OK`, or the index of the control step after which the state
        diverged.
    """
    k1 = np.zeros(N_STATE)
    k2 = np.zeros(N_STATE)
    tmp = np.zeros(N_STATE)
    der = np.zeros(N_STATE)
    meas = np.zeros(M.N_MEAS)
    n_log = log_out.shape[1]
    tc = h * n_sub
    for i in range(i0, i1):
        j = i * n_sub
        force = measure(s, i * tc, road[j], tc, vp, dp, der, meas)
        t0 = ticks()
        v = controller_step(kind, fp, ip, cstate, meas, log)
        lat[i] = ticks() - t0
        if not np.isfinite(v):
            v = 0.0  # safe output: the passive-off state of the MR damper
        v = min(max(v, 0.0), v_max)
        record(out[i], s, meas, force, v)
        for q in range(n_log):
            log_out[i, q] = log[q]
        ok = advance(s, road, j, n_sub, h, v, vp, dp, k1, k2, tmp)
        if not ok or state_out_of_bounds(s, disp_limit, z_limit):
            return i
    return STATUS_OK

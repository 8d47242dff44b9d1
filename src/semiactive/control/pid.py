"""PID control of the body displacement with an MR damper.

The error is e = r - zs with the reference r = 0 (body at static equilibrium) [m].  The PID
output ``u = kp*e + ki*integral(e) + kd*de`` is the force wanted on the body [N]; since the
damper acts on the body with -Fd, the desired damper force is ``Fd_des = -u``.  The voltage
follows from it by Dyke's clipped-optimal law (default, needs the measured damper force) or,
with ``mode=direct``, proportionally, ``v = clip(Fd_des/f_gain, 0, v_max)`` (the paper's
literal reading of "PID output as voltage").

* derivative: backward difference of e through a first-order low-pass with time constant
  ``tf`` [s] (a pure derivative amplifies sensor noise and wheel-hop content);
* anti-windup: the integral only accumulates while the desired force is one the damper can
  produce (``Fd_des*vrel >= 0``: an MR damper only dissipates), and ``|ki*I|`` is clamped to
  ``i_limit`` [N] with the gain of the step that *uses* it: the stored integral is clamped
  with the current ki before the output is formed, and again after it accumulates.  Under
  gain scheduling (Fuzzy-PID, Fuzzy-DE-PID) ki changes from step to step, and a clamp with
  the ki that accumulated the integral would let |ki*I| exceed ``i_limit`` when ki rises.
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np

from semiactive.base.errors import ConfigError, check_positive
from semiactive.base.layout import layout, pack
from semiactive.control import measurements as M
from semiactive.control.base import CompiledController, ControlContext
from semiactive.control.kinds import Kind
from semiactive.control.laws import clipped_optimal, yield_force_gain

PidFp = layout("PidFp", kp=1, ki=1, kd=1, tf=1, i_limit=1, f_gain=1, v_max=1, direct=1, dt=1)
"""Float parameters: gains kp [N/m], ki [N/(m s)], kd [N s/m], derivative filter tf [s],
integral clamp i_limit [N], direct-mode gain f_gain [N/V], v_max [V], direct (1.0 for the
direct mode), control period dt [s].  The fuzzy controllers start their vectors with it."""
PidState = layout("PidState", integral=1, e_prev=1, d_filt=1, init=1)
"""State: integral of e [m s], previous e [m], filtered de [m/s], initialised flag."""


@numba.njit(cache=True, error_model="numpy", inline="always")
def filtered_derivative(e, state, tf, dt):
    """Low-pass filtered backward difference of e; updates state; returns de [m/s]."""
    if state[PidState.init] == 0.0:
        state[PidState.init] = 1.0
        state[PidState.e_prev] = e
        state[PidState.d_filt] = 0.0
    raw = (e - state[PidState.e_prev]) / dt
    state[PidState.d_filt] += dt / (tf + dt) * (raw - state[PidState.d_filt])
    state[PidState.e_prev] = e
    return state[PidState.d_filt]


@numba.njit(cache=True, error_model="numpy", inline="always")
def force_to_voltage(fd_des, f_meas, v_max, f_gain, direct):
    """Voltage from a desired damper force: clipped-optimal or proportional (``direct``)."""
    if direct != 0.0:
        return min(max(fd_des / f_gain, 0.0), v_max)
    return clipped_optimal(fd_des, f_meas, v_max)


@numba.njit(cache=True, error_model="numpy", inline="always")
def pid_apply(kp, ki, kd, e, de, state, vrel, i_limit, dt):
    """PID output with conditional integration; returns the desired damper force [N].

    The integral is clamped to ``|ki*I| <= i_limit`` with the ``ki`` of this step before
    it is used (see the module docstring).
    """
    if ki > 0.0:
        lim = i_limit / ki
        state[PidState.integral] = min(max(state[PidState.integral], -lim), lim)
    u = kp * e + ki * state[PidState.integral] + kd * de
    fd_des = -u
    if fd_des * vrel >= 0.0:
        state[PidState.integral] += e * dt
        if ki > 0.0:
            state[PidState.integral] = min(max(state[PidState.integral], -lim), lim)
    return fd_des


@numba.njit(cache=True, error_model="numpy")
def pid_step(fp, ip, state, meas, log):
    """PID controller step; returns voltage [V]. Logs kp, ki, kd."""
    dt = fp[PidFp.dt]
    e = -meas[M.ZS]
    de = filtered_derivative(e, state, fp[PidFp.tf], dt)
    kp, ki, kd = fp[PidFp.kp], fp[PidFp.ki], fp[PidFp.kd]
    fd = pid_apply(kp, ki, kd, e, de, state, meas[M.TRAVEL_VEL], fp[PidFp.i_limit], dt)
    log[0] = kp
    log[1] = ki
    log[2] = kd
    return pid_voltage(fp, fd, meas)


@numba.njit(cache=True, error_model="numpy", inline="always")
def pid_voltage(fp, fd_des, meas):
    """Voltage for the desired force with the force-to-voltage law of a PID block ``fp``."""
    return force_to_voltage(fd_des, meas[M.FORCE], fp[PidFp.v_max], fp[PidFp.f_gain],
                            fp[PidFp.direct])  # fmt: skip


def _mode(mode: str) -> str:
    if mode not in ("clipped", "direct"):
        raise ConfigError("controller.mode", mode, "clipped (Dyke's clipped-optimal) or direct")
    return mode


def pid_fp(ctx: ControlContext, kp: float, ki: float, kd: float, tf: float, i_limit: float,
           mode: str, f_gain: float | None) -> np.ndarray:  # fmt: skip
    """Packed PID parameters for ``ctx``."""
    if ctx.damper is None:
        raise ConfigError("controller", "pid", "a controller for the MR damper (not passive)")
    g = f_gain if f_gain is not None else yield_force_gain(ctx.damper)
    return pack(PidFp, kp=kp, ki=ki, kd=kd, tf=tf, i_limit=i_limit, f_gain=g, v_max=ctx.v_max,
                direct=1.0 if mode == "direct" else 0.0, dt=ctx.period)  # fmt: skip


class PID(CompiledController):
    """PID on the body displacement (see module docstring).

    Parameters
    ----------
    kp : float
        Proportional gain [N/m].
    ki : float
        Integral gain [N/(m s)].
    kd : float
        Derivative gain [N s/m].
    tf : float
        Derivative filter time constant [s].
    i_limit : float
        Clamp of the integral force |ki*I| [N].
    mode : {"clipped", "direct"}
        Force-to-voltage law.
    f_gain : float, optional
        Force per volt of the direct mode [N/V] (default: the damper's yield-force gain).
    """

    name = "pid"
    kind = Kind.PID
    requires = ("body_acc", "susp_travel")  # body displacement and travel rate estimates
    log_names = ("kp", "ki", "kd")
    log_units = {"kp": "N/m", "ki": "N/(m s)", "kd": "N s/m"}

    def __init__(self, kp: float = 20_000.0, ki: float = 2_000.0, kd: float = 3_000.0,
                 tf: float = 0.01, i_limit: float = 1_000.0, mode: str = "clipped",
                 f_gain: float | None = None) -> None:  # fmt: skip
        super().__init__()
        self.kp = check_positive("controller.kp", kp, "N/m", allow_zero=True)
        self.ki = check_positive("controller.ki", ki, "N/(m s)", allow_zero=True)
        self.kd = check_positive("controller.kd", kd, "N s/m", allow_zero=True)
        self.tf = check_positive("controller.tf", tf, "s")
        self.i_limit = check_positive("controller.i_limit", i_limit, "N", allow_zero=True)
        self.mode = _mode(mode)
        self.f_gain = None if f_gain is None else check_positive("controller.f_gain", f_gain, "N/V")

    def pack(self, ctx: ControlContext) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        fp = pid_fp(ctx, self.kp, self.ki, self.kd, self.tf, self.i_limit, self.mode, self.f_gain)
        return fp, np.zeros(1, np.int64), np.zeros(PidState.size)

    def config(self) -> dict[str, Any]:
        return {"type": self.name, "kp": self.kp, "ki": self.ki, "kd": self.kd, "tf": self.tf,
                "i_limit": self.i_limit, "mode": self.mode, "f_gain": self.f_gain}  # fmt: skip

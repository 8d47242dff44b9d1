"""PID law against an independent discrete reference; anti-windup and the direct mode."""

import numpy as np
import pytest

from semiactive.base.errors import ConfigError
from semiactive.control import measurements as M
from semiactive.control.base import ControlContext
from semiactive.control.laws import yield_force_gain
from semiactive.control.pid import PID, pid_step
from semiactive.models import QuarterCar, SpencerDamper

CTX = ControlContext(QuarterCar.preset("paper-sim"), SpencerDamper.preset("paper"), 1e-3, 2.25)


class ReferencePID:
    """Textbook discrete PID, written from the module docstring."""

    def __init__(self, kp, ki, kd, tf, i_limit, dt):
        self.kp, self.ki, self.kd, self.tf, self.ilim, self.dt = kp, ki, kd, tf, i_limit, dt
        self.i = 0.0
        self.e_prev = None
        self.d = 0.0

    def force(self, zs, vrel):
        e = -zs
        if self.e_prev is None:
            self.e_prev = e
        raw = (e - self.e_prev) / self.dt
        self.d += self.dt / (self.tf + self.dt) * (raw - self.d)
        self.e_prev = e
        fd = -(self.kp * e + self.ki * self.i + self.kd * self.d)
        if fd * vrel >= 0:
            self.i = float(np.clip(self.i + e * self.dt, -self.ilim / self.ki, self.ilim / self.ki))
        return fd


def test_pid_matches_reference_sequence():
    ctrl = PID(kp=20000, ki=3000, kd=2500, tf=0.01, i_limit=500, mode="direct")
    ctrl.setup(CTX)
    fp, ip, st = ctrl.packed_arrays()
    ref = ReferencePID(20000, 3000, 2500, 0.01, 500, 1e-3)
    g = yield_force_gain(CTX.damper)
    rng = np.random.default_rng(0)
    t = np.arange(400) * 1e-3
    zs = 0.03 * np.sin(2 * np.pi * 1.3 * t) + 0.002 * rng.standard_normal(t.size)
    vrel = np.cos(2 * np.pi * 2.1 * t)
    for k in range(t.size):
        m = np.zeros(M.N_MEAS)
        m[M.ZS], m[M.TRAVEL_VEL] = zs[k], vrel[k]
        v = pid_step(fp, ip, st, m, np.zeros(3))
        fd = ref.force(zs[k], vrel[k])
        assert v == pytest.approx(min(max(fd / g, 0.0), 2.25), abs=1e-12)


def test_integral_is_clamped_and_frozen_when_force_not_realisable():
    ctrl = PID(kp=0.0, ki=1000.0, kd=0.0, i_limit=50.0)
    ctrl.setup(CTX)
    fp, ip, st = ctrl.packed_arrays()
    m = np.zeros(M.N_MEAS)
    m[M.ZS] = -0.1  # e = +0.1 -> u > 0 -> fd_des < 0
    m[M.TRAVEL_VEL] = +0.2  # fd_des*vrel < 0: not realisable -> integral frozen
    for _ in range(100):
        pid_step(fp, ip, st, m, np.zeros(3))
    # Only the first step integrates (zero force is realisable); then it is frozen.
    assert st[0] == pytest.approx(0.1 * 1e-3)
    m[M.TRAVEL_VEL] = -0.2  # realisable: integrates, then clamps at i_limit/ki
    for _ in range(2000):
        pid_step(fp, ip, st, m, np.zeros(3))
    assert st[0] == pytest.approx(50.0 / 1000.0)


def test_clipped_mode_is_bang_bang_on_force():
    ctrl = PID(kp=20000, ki=0, kd=0)
    ctrl.setup(CTX)
    fp, ip, st = ctrl.packed_arrays()
    m = np.zeros(M.N_MEAS)
    m[M.ZS] = 0.02  # e = -0.02 -> u = -400 -> fd_des = +400 N
    m[M.FORCE] = 100.0
    assert pid_step(fp, ip, st, m, np.zeros(3)) == 2.25
    m[M.FORCE] = 600.0
    assert pid_step(fp, ip, st, m, np.zeros(3)) == 0.0


def test_pid_options_are_validated():
    with pytest.raises(ConfigError, match=r"controller\.kp"):
        PID(kp=-1)
    with pytest.raises(ConfigError, match=r"controller\.mode"):
        PID(mode="voltage")

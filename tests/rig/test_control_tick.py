"""The compiled control tick: calibration, fault detection and the safe-output rule."""

import numpy as np
import pytest

from semiactive.base.layout import pack
from semiactive.control import measurements as M
from semiactive.control.base import ControlContext
from semiactive.control.registry import parse_controller
from semiactive.rig import runtime as R
from semiactive.rig.config import RigConfig
from semiactive.rig.plant import channel_map
from semiactive.rig.sensing_adapter import estimator_arrays

CFG = RigConfig.load("paper-rig")


class Tick:
    """Drive control_tick as the runtime does, with a constant controller."""

    def __init__(self, voltage=1.5, hold=3, stuck=4, controller=None):
        ctrl = parse_controller(controller or f"constant:voltage={voltage}")
        ctrl.setup(ControlContext(CFG.vehicle, CFG.damper, CFG.period, CFG.damper.v_max))
        self.ctrl = ctrl
        self.fp, self.ip, self.cst = ctrl.packed_arrays()
        self.lim = pack(R.RtLimits, travel_limit=0.036, acc_limit=45.0, hold_ticks=hold,
                        stuck_ticks=stuck, v_max=CFG.damper.v_max, cmd_min=0.0, cmd_max=5.0,
                        period=CFG.period, ideal=1.0)  # fmt: skip
        self.rs = np.zeros(R.RtState.size)
        self.rs[R.RtState.prev_raw : R.RtState.prev_raw + 8] = np.nan
        self.cmap = channel_map(CFG)
        self.meas = np.full(M.N_MEAS, np.nan)
        self.row = np.zeros(R.RecRow.size + 8)
        self.log = np.zeros(8)
        self.k = 0
        self.ea = estimator_arrays(CFG)

    def __call__(self, raw=None, have=True, truth=None, run=True):
        if raw is None:
            raw = np.full(8, np.nan)
            raw[:4] = [0.1 + 1e-3 * self.k, -0.2 - 1e-3 * self.k, 0.3 + 1e-4 * self.k, 1.0]
        truth = np.zeros(8) if truth is None else truth
        self.k += 1
        f = R.control_tick(have, np.asarray(raw, float), truth, self.k * 1e-3, *self.cmap,
                           self.lim, self.rs, self.meas, self.ctrl.kind, self.fp, self.ip,
                           self.cst, self.log, self.row, run, self.ea.fp, self.ea.state,
                           self.ea.out)  # fmt: skip
        return f, self.row[R.RecRow.voltage], self.row[R.RecRow.command]


def test_calibration_and_command_scaling():
    tick = Tick(voltage=1.125)
    f, v, cmd = tick()
    assert f == 0
    assert v == pytest.approx(1.125)
    assert cmd == pytest.approx(5.0 * 1.125 / CFG.damper.v_max)  # 0-5 V over 0..v_max
    ch = CFG.channel("body_acc")
    assert tick.row[R.RecRow.body_acc] == pytest.approx(ch.scale * (0.1 + 1e-3 * 0 - ch.offset))
    assert tick.meas[M.AS] == tick.row[R.RecRow.body_acc]


def test_saturation_to_v_max():
    tick = Tick()
    tick.fp[0] = 99.0  # the constant controller's packed voltage, beyond v_max
    f, v, cmd = tick()
    assert v == CFG.damper.v_max and cmd == 5.0


def test_nan_input_holds_last_valid_then_zero():
    tick = Tick(voltage=2.0, hold=3)
    assert tick()[1] == 2.0
    bad = np.full(8, np.nan)
    out = [tick(raw=bad) for _ in range(6)]
    assert all(f & R.F_NAN for f, _, _ in out)
    assert [v for _, v, _ in out] == [2.0, 2.0, 2.0, 0.0, 0.0, 0.0]
    assert all(np.isfinite(c) for _, _, c in out)
    assert tick()[1] == 2.0  # valid again: the controller drives


def test_lost_sample_counts_and_holds():
    tick = Tick(voltage=1.0, hold=1)
    tick()
    f1, v1, _ = tick(have=False)
    f2, v2, _ = tick(have=False)
    assert f1 & R.F_LOST and f2 & R.F_LOST
    assert (v1, v2) == (1.0, 0.0)


def test_out_of_range_reading():
    raw = np.full(8, np.nan)
    raw[:4] = [10.0, 0.0, 0.0, 0.0]  # body accelerometer at its +10 V rail
    f, _, _ = Tick()(raw=raw)
    assert f & R.F_RANGE


def test_stuck_sensor_only_while_others_move():
    tick = Tick(stuck=4)
    flags = []
    for k in range(10):
        raw = np.full(8, np.nan)
        raw[:4] = [0.5, 0.01 * k, 0.02 * k, 0.5]  # body_acc and plate frozen, others move
        flags.append(tick(raw=raw)[0])
    assert not any(f & R.F_STUCK for f in flags[:4]) and all(f & R.F_STUCK for f in flags[4:])
    rest = Tick(stuck=4)
    still = np.full(8, np.nan)
    still[:4] = 0.0
    assert not any(rest(raw=still)[0] & R.F_STUCK for _ in range(10))  # all quiet: not stuck


def test_travel_and_acceleration_limits():
    raw = np.full(8, np.nan)
    raw[:4] = [0.0, 0.0, 0.04 / CFG.channel("susp_travel").scale, 0.0]
    assert Tick()(raw=raw)[0] & R.F_TRAVEL
    raw[:4] = [50.0 / CFG.channel("body_acc").scale, 0.0, 0.0, 0.0]
    assert Tick()(raw=raw)[0] & R.F_ACC


def test_safe_states_send_zero():
    tick = Tick(voltage=2.0)
    f, v, cmd = tick(run=False)
    assert (v, cmd) == (0.0, 0.0)


def test_nonfinite_controller_output_is_never_sent():
    tick = Tick(hold=0)
    tick.fp[0] = np.nan  # a controller returning NaN
    f, v, cmd = tick()
    assert f & R.F_NONFINITE
    assert v == 0.0 and cmd == 0.0


def test_record_columns_match_layout():
    cols, units = R.record_columns(("kp", "ki"))
    assert len(cols) == R.RecRow.size + 2
    assert cols[R.RecRow.t] == "t" and cols[R.RecRow.command] == "command"
    assert cols[R.RecRow.ai + 3] == "ai3" and cols[R.RecRow.true] == "true_body_disp"
    assert cols[-2:] == ["kp", "ki"] and units["command"] == "V"


def test_kalman_estimator_of_a_vh_damper_runs_its_vh_model():
    """With a spencer-vh damper (dyke-fit) the runtime's estimator gets the DamperVh layout
    (``like``), as the simulation's does: the voltage-dependent hysteresis is in its model."""
    import dataclasses

    from semiactive.models import SpencerDamper

    d = SpencerDamper.preset("dyke-fit")
    cfg = dataclasses.replace(CFG, estimator="kalman", damper=d)
    ea = estimator_arrays(cfg)
    assert ea.like is not None and len(ea.like) == d.packed().size
    assert np.array_equal(np.array(ea.like), ea.estimator.dp)
    assert (
        estimator_arrays(dataclasses.replace(cfg, damper=SpencerDamper.preset("paper"))).like
        is None
    )

    def run(like):
        tick = Tick(voltage=2.0)
        tick.lim[R.RtLimits.ideal] = 0.0  # the controller sees the estimate
        e = estimator_arrays(cfg)
        force = []
        for k in range(200):
            raw = np.full(8, np.nan)
            raw[:4] = [0.5 * np.sin(0.05 * k), -0.2, 0.3 * np.sin(0.03 * k), 1.0]
            R.control_tick(True, raw, np.zeros(8), k * 1e-3, *tick.cmap, tick.lim, tick.rs,
                           tick.meas, tick.ctrl.kind, tick.fp, tick.ip, tick.cst, tick.log,
                           tick.row, True, e.fp, e.state, e.out, like)  # fmt: skip
            force.append(tick.meas[M.FORCE])
        return np.array(force)

    with_vh, without = run(ea.like), run(None)
    assert np.all(np.isfinite(with_vh))
    assert not np.allclose(with_vh, without, rtol=1e-6)  # the vh terms change the estimate

"""The NI-DAQmx backend against nidaqmx's own classes, its driver interpreter mocked.

See :mod:`tests.rig.ni_driver`: ``Task``, channels, timing, readers, writers,
``WatchdogTask``, ``Device`` and the errors are the installed nidaqmx package's code; only
its interpreter (the C library boundary) is an autospec with ``spec_set``.
"""

import numpy as np
import pytest

pytest.importorskip("nidaqmx", reason="nidaqmx is not installed (pip install nidaqmx)")

import nidaqmx  # noqa: E402
import nidaqmx.constants as C  # noqa: E402
from tests.rig.ni_driver import Driver  # noqa: E402

from semiactive.rig import protocol as W  # noqa: E402
from semiactive.rig.backends import RigConnectionError  # noqa: E402
from semiactive.rig.config import PAPER_RIG_TOML, RigConfig  # noqa: E402
from semiactive.rig.nidaqmx_backend import (  # noqa: E402
    LATE_READ,
    LATE_WRITE,
    MISSED_CLOCK,
    NidaqmxBackend,
)

CFG = RigConfig.from_toml_text(PAPER_RIG_TOML)  # kalman: the default, as on hardware
ARM = W.CMD_ARM | W.CMD_RUN_SHAKER


@pytest.fixture
def drv():
    d = Driver()
    with d.patch():
        yield d
    assert d.unexpected_calls() == []


def _started(drv):
    be = NidaqmxBackend(CFG)
    be.start(CFG.period)
    return be


def test_tasks_channels_and_hwtsp_timing(drv):
    be = _started(drv)
    ai = drv.calls("create_ai_voltage_chan")
    assert [a[1] for a in ai] == ["Dev1/ai0", "Dev1/ai1", "Dev1/ai2", "Dev1/ai3"]
    assert all(a[3] == C.TerminalConfiguration.RSE.value for a in ai)
    timing = drv.calls("cfg_samp_clk_timing")
    assert [t[0] for t in timing] == ["semiactive-ai", "semiactive-ao"]
    assert all(t[1] == 1000.0 and t[4] == C.AcquisitionType.HW_TIMED_SINGLE_POINT.value
               for t in timing)  # fmt: skip
    assert timing[1][2] == "/Dev1/ai/SampleClock"  # AO updates on the AI clock
    (ao,) = drv.calls("create_ao_voltage_chan")
    assert ao[1] == "Dev1/ao0" and (ao[3], ao[4]) == (0.0, 5.0)
    assert [d[1] for d in drv.calls("create_do_chan")] == ["Dev1/port0/line0"]
    (wd,) = drv.calls("create_watchdog_timer_task_ex")
    assert wd == ("Dev1", "", 0.02)
    (aoe,) = drv.calls("cfg_watchdog_ao_expir_states")
    assert aoe[1] == "Dev1/ao0" and list(aoe[2]) == [0.0]
    assert list(aoe[3]) == [C.WatchdogAOExpirState.VOLTAGE.value]
    (doe,) = drv.calls("cfg_watchdog_do_expir_states")
    assert doe[1] == "Dev1/port0/line0" and list(doe[2]) == [C.Level.LOW.value]
    # every task started explicitly, once (the AO before the AI clock), and running
    assert [s[0] for s in drv.calls("start_task")] == [
        "semiactive-ao", "semiactive-do", "semiactive-ai", "watchdog"]  # fmt: skip
    assert drv.running == {"semiactive-ai", "semiactive-ao", "semiactive-do", "watchdog"}
    assert drv.ao_out == 0.0 and drv.do_out is False  # safe from the first clock edge
    assert "device watchdog armed" in be.info()["watchdog"]
    be.close()
    assert drv.open == set() and drv.running == set()


def test_writers_do_not_auto_start(drv):
    # A write with auto_start=True starts a timed task; the explicit start() then fails
    # with -200479 on the driver.  Every write goes with auto_start=False.
    be = _started(drv)
    be.write(1.0, 1, ARM, 2)
    assert {a[1] for a in drv.calls("write_analog_scalar_f64")} == {False}
    assert {a[2] for a in drv.calls("write_digital_lines")} == {False}
    be.close()


def test_the_watchdog_timer_is_reset_at_every_write(drv):
    be = _started(drv)
    for _ in range(6):
        be.read(np.zeros(8), np.zeros(8))
        be.write(1.0, 0, ARM, 2)
    assert drv.wd_resets == 6
    assert drv.calls("task_control") == []  # control() is task start/stop, not the reset
    be.close()


def test_per_tick_calls_and_lateness_counted(drv):
    drv.read_errors = {4: LATE_READ, 5: MISSED_CLOCK}  # read 1 is the first sample
    drv.write_errors = {5: LATE_WRITE}  # write 1 is the initial safe value
    be = _started(drv)
    chan, truth = np.zeros(8), np.zeros(8)
    gaps = []
    for k in range(6):
        gaps.append(be.read(chan, truth))
        be.write(1.0 + k, k % 2, ARM, 2)
    writes = [a[3] for a in drv.calls("write_analog_scalar_f64")]
    assert writes == [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    assert len(drv.calls("write_digital_lines")) == 1 + 5  # the initial 0, then on changes
    assert (be.late_reads, be.missed_clocks, be.late_commands) == (1, 1, 1)
    assert gaps == [0, 0, 0, 1, 0, 0] and be.lost == 1
    assert np.isnan(chan[4:]).all() and np.isfinite(chan[:4]).all() and np.isnan(truth).all()
    be.write(3.0, 1, W.CMD_STOP, 3)  # STOP forces the safe outputs whatever is asked
    assert drv.ao_pending == 0.0 and drv.do_out is False and be.rig_state == W.RIG_SAFE
    be.close()


def test_close_writes_the_safe_value_while_the_sample_clock_runs(drv):
    be = _started(drv)
    be.read(np.zeros(8), np.zeros(8))
    be.write(3.0, 1, ARM, 2)
    be.read(np.zeros(8), np.zeros(8))  # the clock edge that outputs 3 V
    assert drv.ao_out == 3.0
    be.close()
    assert drv.ao_out == 0.0 and drv.do_out is False  # reached the pins before the stop
    stops = [s[0] for s in drv.calls("stop_task")]
    assert stops.index("semiactive-ao") < stops.index("semiactive-ai") and stops[-1] == "watchdog"
    assert drv.open == set()


def test_no_device_watchdog_is_reported():
    drv = Driver(watchdog=False)
    with drv.patch():
        be = _started(drv)
        note = be.info()["watchdog"]
        assert "no device watchdog" in note and "Status Code: -200452" in note
        be.close()
    assert drv.open == set()


def test_no_watchdog_task_leak_when_its_expiration_states_fail():
    drv = Driver()
    drv.fail["cfg_watchdog_do_expir_states"] = nidaqmx.errors.DaqError(
        "Watchdog expiration state not supported for this line.", -201175
    )
    with drv.patch():
        be = _started(drv)
        assert "watchdog" not in drv.open  # created, then closed again
        assert "no device watchdog" in be.info()["watchdog"]
        be.close()
    assert drv.open == set()


def test_driver_errors_are_one_line_with_their_status_code(drv):
    drv.read_errors = {4: -200279}
    be = _started(drv)
    be.read(np.zeros(8), np.zeros(8))
    be.read(np.zeros(8), np.zeros(8))
    with pytest.raises(RigConnectionError) as exc:
        be.read(np.zeros(8), np.zeros(8))
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith("NI-DAQmx read: Fake lateness.")
    assert "Task Name: semiactive-ai" in msg and "(Status Code: -200279)" in msg
    be.close()


def test_a_device_without_hwtsp_is_refused_naming_it():
    drv = Driver(ai_modes=(10178, 10123), ao_modes=(10178, 10123), product="USB-6341")
    with drv.patch():
        with pytest.raises(RigConnectionError) as exc:
            _started(drv)
    msg = str(exc.value)
    assert "\n" not in msg and "device Dev1 (USB-6341)" in msg
    assert "no hardware-timed single point for AI and AO" in msg
    assert drv.calls("create_task") == [] and drv.open == set()


def test_an_unknown_device_is_one_line(drv):
    cfg = RigConfig.from_toml_text(PAPER_RIG_TOML.replace('device = "Dev1"', 'device = "Dev9"'))
    with pytest.raises(RigConnectionError, match=r"Device identifier is invalid.*-200220"):
        NidaqmxBackend(cfg).start(cfg.period)


def test_no_driver_installed_is_one_line():
    # nidaqmx raises DaqNotFoundError (an nidaqmx.errors.Error, not a DaqError) when the
    # NI-DAQmx C library is missing: where the interpreter is created.
    from unittest import mock

    def missing(grpc_options=None):
        raise nidaqmx.errors.DaqNotFoundError("Could not find an installation of NI-DAQmx. "
                                              "Please ensure that NI-DAQmx is installed.")  # fmt: skip

    with mock.patch.object(nidaqmx.utils, "_select_interpreter", missing):
        with pytest.raises(RigConnectionError) as exc:
            NidaqmxBackend(CFG).start(CFG.period)
    assert "\n" not in str(exc.value) and "Could not find an installation" in str(exc.value)


def test_no_driver_on_this_machine_is_one_line():
    # The same through the real library, unpatched, where the NI-DAQmx driver is absent.
    try:
        version = nidaqmx.system.System.local().driver_version
        pytest.skip(f"the NI-DAQmx driver {version} is installed here")
    except nidaqmx.errors.DaqNotFoundError:
        pass
    with pytest.raises(RigConnectionError) as exc:
        NidaqmxBackend(CFG).start(CFG.period)
    assert "\n" not in str(exc.value) and str(exc.value).startswith("NI-DAQmx: Could not find")


def test_runtime_on_the_driver_with_the_kalman_estimator(drv):
    from semiactive.rig.runtime import run_rig

    res = run_rig(CFG, NidaqmxBackend(CFG), controller="skyhook",
                  disturbance="sine:frequency=2", duration=0.3)  # fmt: skip
    assert res.loop.ticks == 300 and res.loop.final_state == "IDLE" and res.loop.exit_code == 0
    writes = [a[3] for a in drv.calls("write_analog_scalar_f64")]
    assert all(np.isfinite(writes)) and writes[-1] == 0.0 and drv.ao_out == 0.0
    assert drv.wd_resets >= 300
    assert np.isfinite(res.table["body_vel"]).all()  # the estimator ran
    assert drv.open == set()

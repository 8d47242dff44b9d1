"""The NI-DAQmx backend against a fake of the task API that records the calls."""

import importlib.util

import numpy as np
import pytest
from tests.rig import fake_nidaqmx as F

from semiactive.errors import ConfigError
from semiactive.rig import protocol as W
from semiactive.rig.config import PAPER_RIG_TOML, RigConfig
from semiactive.rig.nidaqmx_backend import LATE_READ, LATE_WRITE, MISSED_CLOCK, NidaqmxBackend

CFG = RigConfig.from_toml_text(PAPER_RIG_TOML.replace('kind = "ideal"', 'kind = "kalman"'))


@pytest.fixture(autouse=True)
def _fresh():
    F.reset()
    yield
    F.reset()


def _names(task):
    return [(c[1], c[2]) for c in F.calls if c[0] == task]


def test_tasks_channels_and_hwtsp_timing():
    be = NidaqmxBackend(CFG, nidaqmx=F.module)
    be.start(CFG.period)
    ai = [c for c in F.calls if c[0] == "semiactive-ai"]
    chans = [c[2][0] for c in ai if c[1] == "add_ai_voltage_chan"]
    assert chans == ["Dev1/ai0", "Dev1/ai1", "Dev1/ai2", "Dev1/ai3"]
    assert all(
        c[3]["terminal_config"] is F.TerminalConfiguration.RSE
        for c in ai
        if c[1] == "add_ai_voltage_chan"
    )
    timing = [c for c in F.calls if c[1] == "cfg_samp_clk_timing"]
    assert [t[0] for t in timing] == ["semiactive-ai", "semiactive-ao"]
    assert all(
        t[2] == (1000.0,) and t[3]["sample_mode"] is F.AcquisitionType.HW_TIMED_SINGLE_POINT
        for t in timing
    )
    assert timing[1][3]["source"] == "/Dev1/ai/SampleClock"  # AO updates on the AI clock
    ao = [c for c in F.calls if c[1] == "add_ao_voltage_chan"][0]
    assert ao[2] == ("Dev1/ao0",) and (ao[3]["min_val"], ao[3]["max_val"]) == (0.0, 5.0)
    assert [c[2] for c in F.calls if c[1] == "add_do_chan"] == [("Dev1/port0/line0",)]
    wd = [c for c in F.calls if c[0] == "watchdog"]
    assert wd[0][1] == "WatchdogTask" and wd[0][3]["timeout"] == 0.02
    assert wd[1][2][0] == [("Dev1/ao0", 0.0, F.WatchdogAOExpirState.VOLTAGE)]
    assert wd[2][2][0] == [("Dev1/port0/line0", F.Level.LOW)]
    # outputs safe before any task starts, then the tasks start
    order = [c[1] for c in F.calls]
    assert order.index("write_one_sample") < order.index("start")
    be.close()
    assert [c[1] for c in F.calls[-3:]] == ["close", "stop", "close"]
    ao_calls = _names("semiactive-ao")
    assert ao_calls[-3:] == [("write_one_sample", (0.0,)), ("stop", ()), ("close", ())]


def test_per_tick_calls_and_lateness_counted():
    F.script["read_errors"] = {3: LATE_READ, 5: MISSED_CLOCK}
    F.script["write_errors"] = {4: LATE_WRITE}
    be = NidaqmxBackend(CFG, nidaqmx=F.module)
    be.start(CFG.period)
    chan, truth = np.zeros(8), np.zeros(8)
    n0 = len(F.calls)
    gaps = []
    for k in range(6):
        gaps.append(be.read(chan, truth))
        be.write(1.0 + k, k % 2, W.CMD_ARM | W.CMD_RUN_SHAKER, 2)
    tick = F.calls[n0:]
    reads = [c for c in tick if c[1] == "read_one_sample"]
    writes = [c for c in tick if c[1] == "write_one_sample"]
    valves = [c for c in tick if c[1] == "write_one_sample_one_line"]
    resets = [c for c in tick if c[1] == "control"]
    assert len(reads) == 6 and len(writes) == 6 and len(resets) == 6
    assert [w[2][0] for w in writes] == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    assert len(valves) == 5  # only on changes: 1,0,1,0,1 after the initial 0
    assert (be.late_reads, be.missed_clocks, be.late_commands) == (1, 1, 1)
    assert gaps == [0, 0, 0, 1, 0, 0] and be.lost == 1
    assert np.isnan(chan[4:]).all() and np.isfinite(chan[:4]).all() and np.isnan(truth).all()
    be.write(3.0, 1, W.CMD_STOP, 3)  # STOP forces the safe outputs whatever is asked
    last = [c for c in F.calls if c[1] in ("write_one_sample", "write_one_sample_one_line")][-2:]
    assert [c[2] for c in last] == [(0.0,), (False,)]
    be.close()


def test_no_device_watchdog_is_reported():
    F.script["watchdog"] = False
    be = NidaqmxBackend(CFG, nidaqmx=F.module)
    be.start(CFG.period)
    assert "no device watchdog" in be.info()["watchdog"]
    be.close()


def test_other_daq_errors_are_one_line():
    from semiactive.rig.backends import RigConnectionError

    F.script["read_errors"] = {4: -200279}
    be = NidaqmxBackend(CFG, nidaqmx=F.module)
    be.start(CFG.period)
    be.read(np.zeros(8), np.zeros(8))
    be.read(np.zeros(8), np.zeros(8))
    with pytest.raises(RigConnectionError, match="-200279"):
        be.read(np.zeros(8), np.zeros(8))
    be.close()


@pytest.mark.skipif(importlib.util.find_spec("nidaqmx") is not None, reason="nidaqmx installed")
def test_missing_package_is_a_one_line_error():
    with pytest.raises(ConfigError) as exc:
        NidaqmxBackend(CFG)
    assert "pip install '.[ni]'" in str(exc.value) and "\n" not in str(exc.value)


def test_runtime_on_the_fake_with_the_kalman_estimator():
    from semiactive.rig.runtime import run_rig

    res = run_rig(CFG, NidaqmxBackend(CFG, nidaqmx=F.module), controller="skyhook",
                  disturbance="sine:frequency=2", duration=0.3)  # fmt: skip
    assert res.loop.ticks == 300 and res.loop.final_state == "IDLE"
    writes = [c[2][0] for c in F.calls if c[1] == "write_one_sample"]
    assert all(np.isfinite(writes)) and writes[-1] == 0.0
    assert np.isfinite(res.table["body_vel"]).all()  # the estimator ran

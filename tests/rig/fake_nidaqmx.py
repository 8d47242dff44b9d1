"""A fake of the nidaqmx task API that records every call (the NI driver is not in CI).

Only what :mod:`semiactive.rig.nidaqmx_backend` uses exists; a call with a wrong name or
argument fails like the real API would (AttributeError / TypeError), and ``calls`` lists
``(object, method, args, kwargs)`` in order for the tests to check.
"""

from __future__ import annotations

import enum
import types

import numpy as np

calls: list[tuple] = []
script: dict = {"read_errors": {}, "write_errors": {}, "volts": None, "watchdog": True}


def reset() -> None:
    calls.clear()
    script.update(read_errors={}, write_errors={}, volts=None, watchdog=True)


class DaqError(Exception):
    def __init__(self, message: str, error_code: int) -> None:
        super().__init__(message)
        self.error_code = error_code


class AcquisitionType(enum.Enum):
    FINITE = 10178
    CONTINUOUS = 10123
    HW_TIMED_SINGLE_POINT = 12522


class TerminalConfiguration(enum.Enum):
    DEFAULT = -1
    RSE = 10083
    NRSE = 10078
    DIFF = 10106


class Level(enum.Enum):
    HIGH = 10192
    LOW = 10214
    TRISTATE = 10310


class WatchdogAOExpirState(enum.Enum):
    VOLTAGE = 10322
    CURRENT = 10134
    NO_CHANGE = 10160


class WDTTaskAction(enum.Enum):
    RESET_TIMER = 0
    CLEAR_EXPIRATION = 1


def _rec(obj, name, *args, **kw):
    calls.append((obj, name, args, kw))


class _Chans:
    def __init__(self, task, kind):
        self.task, self.kind = task, kind

    def add_ai_voltage_chan(
        self,
        physical_channel,
        name_to_assign_to_channel="",
        terminal_config=TerminalConfiguration.DEFAULT,
        min_val=-5.0,
        max_val=5.0,
    ):  # noqa: E501
        _rec(
            self.task.name,
            "add_ai_voltage_chan",
            physical_channel,
            terminal_config=terminal_config,
            min_val=min_val,
            max_val=max_val,
        )
        self.task.n_chan += 1

    def add_ao_voltage_chan(
        self, physical_channel, name_to_assign_to_channel="", min_val=-10.0, max_val=10.0
    ):
        _rec(
            self.task.name,
            "add_ao_voltage_chan",
            physical_channel,
            min_val=min_val,
            max_val=max_val,
        )

    def add_do_chan(self, lines, name_to_assign_to_lines=""):
        _rec(self.task.name, "add_do_chan", lines)


class _Timing:
    def __init__(self, task):
        self.task = task

    def cfg_samp_clk_timing(
        self,
        rate,
        source="",
        active_edge=None,
        sample_mode=AcquisitionType.FINITE,
        samps_per_chan=1000,
    ):
        _rec(self.task.name, "cfg_samp_clk_timing", rate, source=source, sample_mode=sample_mode)


class Task:
    def __init__(self, new_task_name=""):
        self.name = new_task_name
        self.n_chan = 0
        self.ai_channels = _Chans(self, "ai")
        self.ao_channels = _Chans(self, "ao")
        self.do_channels = _Chans(self, "do")
        self.timing = _Timing(self)
        self.in_stream = types.SimpleNamespace(task=self)
        self.out_stream = types.SimpleNamespace(task=self)
        self.n_read = 0
        self.n_write = 0
        _rec(self.name, "Task")

    def start(self):
        _rec(self.name, "start")

    def stop(self):
        _rec(self.name, "stop")

    def close(self):
        _rec(self.name, "close")


class AnalogMultiChannelReader:
    def __init__(self, task_in_stream):
        self.task = task_in_stream.task

    def read_one_sample(self, data, timeout=10.0):
        t = self.task
        t.n_read += 1
        assert isinstance(data, np.ndarray) and data.dtype == np.float64 and data.size == t.n_chan
        _rec(t.name, "read_one_sample", data.size, timeout=timeout)
        k = t.n_read
        if script["volts"] is not None:
            data[:] = script["volts"](k)
        else:
            data[:] = 0.01 * np.sin(0.01 * k + np.arange(data.size))
        if k in script["read_errors"]:
            raise DaqError(f"fake error {script['read_errors'][k]}", script["read_errors"][k])


class AnalogSingleChannelWriter:
    def __init__(self, task_out_stream):
        self.task = task_out_stream.task

    def write_one_sample(self, data, timeout=10):
        t = self.task
        t.n_write += 1
        assert isinstance(data, float) and np.isfinite(data)
        _rec(t.name, "write_one_sample", data)
        if t.n_write in script["write_errors"]:
            raise DaqError("fake late write", script["write_errors"][t.n_write])


class DigitalSingleChannelWriter:
    def __init__(self, task_out_stream):
        self.task = task_out_stream.task

    def write_one_sample_one_line(self, data, timeout=10):
        assert isinstance(data, bool)
        _rec(self.task.name, "write_one_sample_one_line", data)


class AOExpirationState:
    def __init__(self, physical_channel, expiration_state, output_type):
        self.physical_channel, self.expiration_state, self.output_type = (
            physical_channel,
            expiration_state,
            output_type,
        )


class DOExpirationState:
    def __init__(self, physical_channel, expiration_state):
        self.physical_channel, self.expiration_state = physical_channel, expiration_state


class WatchdogTask:
    def __init__(self, device_name, task_name="", timeout=10):
        if not script["watchdog"]:
            raise DaqError("watchdog not supported by this device", -200452)
        self.name = "watchdog"
        _rec("watchdog", "WatchdogTask", device_name, timeout=timeout)

    def cfg_watchdog_ao_expir_states(self, expiration_states):
        _rec(
            "watchdog",
            "cfg_watchdog_ao_expir_states",
            [(s.physical_channel, s.expiration_state, s.output_type) for s in expiration_states],
        )

    def cfg_watchdog_do_expir_states(self, expiration_states):
        _rec(
            "watchdog",
            "cfg_watchdog_do_expir_states",
            [(s.physical_channel, s.expiration_state) for s in expiration_states],
        )

    def control(self, action):
        assert isinstance(action, WDTTaskAction)
        _rec("watchdog", "control", action)

    def start(self):
        _rec("watchdog", "start")

    def stop(self):
        _rec("watchdog", "stop")

    def close(self):
        _rec("watchdog", "close")


module = types.SimpleNamespace(
    Task=Task,
    constants=types.SimpleNamespace(
        AcquisitionType=AcquisitionType,
        TerminalConfiguration=TerminalConfiguration,
        Level=Level,
        WatchdogAOExpirState=WatchdogAOExpirState,
        WDTTaskAction=WDTTaskAction,
    ),
    errors=types.SimpleNamespace(DaqError=DaqError),
    stream_readers=types.SimpleNamespace(AnalogMultiChannelReader=AnalogMultiChannelReader),
    stream_writers=types.SimpleNamespace(
        AnalogSingleChannelWriter=AnalogSingleChannelWriter,
        DigitalSingleChannelWriter=DigitalSingleChannelWriter,
    ),
    system=types.SimpleNamespace(
        WatchdogTask=WatchdogTask,
        watchdog=types.SimpleNamespace(
            AOExpirationState=AOExpirationState, DOExpirationState=DOExpirationState
        ),
    ),
)

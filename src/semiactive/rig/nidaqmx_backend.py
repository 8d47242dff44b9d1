"""NI-DAQmx backend: analog inputs, the driver's analog output, the valve's digital output.

Requires the NI-DAQmx driver and ``pip install ".[ni]"`` (``nidaqmx>=1.0``); the module is
imported only here, and its absence is a one-line error.  RIG.md section 2 has the facts:

* Tasks: one AI task (the fitted channels of ``[channels.*]``, ``daq.terminal``
  configuration, each channel's ``min_volts``/``max_volts``) timed by its sample clock in
  **hardware-timed single point** (``AcquisitionType.HW_TIMED_SINGLE_POINT``) at
  ``rig.loop_rate``; one AO task (``driver.ao``, range ``command_min..command_max``) on the
  AI task's sample clock, also HWTSP; one DO task (``shaker.valve_line``), on demand.
* Per tick: ``AnalogMultiChannelReader.read_one_sample`` into a preallocated array (blocks
  until the next sample clock edge), ``AnalogSingleChannelWriter.write_one_sample``, and a
  digital write only when the valve state changes.
* Lateness: nidaqmx-python wraps neither ``DAQmxWaitForNextSampleClock`` nor the "is late"
  attributes; late reads, late writes and missed sample clocks surface as DAQmx errors
  -209800, -209801 and -209802, caught and counted here (``late_reads``,
  ``late_commands``, ``missed_clocks``), never raised to the loop.
* Watchdog: where the device has a watchdog timer (``nidaqmx.system.WatchdogTask``), it is
  armed with ``daq.watchdog_timeout``, expiration states AO = ``command_min`` (0 A) and
  valve line LOW (exhaust), and its timer is reset at every write: the device goes safe by
  itself when the runtime dies.  Where the device has none (for example most USB devices),
  :meth:`NidaqmxBackend.info` says so; the rig then relies on the current driver's and the
  valve's own fail-safe wiring (docs/guide/rig.md).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from semiactive.errors import ConfigError
from semiactive.rig.backends import Backend, RigConnectionError

LATE_READ, LATE_WRITE, MISSED_CLOCK = -209800, -209801, -209802


def import_nidaqmx() -> Any:
    """The ``nidaqmx`` package, or a one-line :class:`ConfigError` naming the fix."""
    try:
        import nidaqmx
        import nidaqmx.constants
        import nidaqmx.errors
        import nidaqmx.stream_readers
        import nidaqmx.stream_writers
        import nidaqmx.system
    except ImportError:
        raise ConfigError(
            "backend", "nidaqmx", "installed NI-DAQmx driver and pip install '.[ni]' (nidaqmx>=1.0)"
        ) from None
    return nidaqmx


class NidaqmxBackend(Backend):
    """NI hardware through ``nidaqmx`` (see the module docstring).

    Parameters
    ----------
    cfg : RigConfig
        Channels, driver, shaker valve line, DAQ device settings.
    nidaqmx : module, optional
        The ``nidaqmx`` package (a fake in tests); imported when not given.
    """

    name = "nidaqmx"
    provides_truth = False

    def __init__(self, cfg: Any, nidaqmx: Any = None) -> None:
        super().__init__()
        self.nd = nidaqmx if nidaqmx is not None else import_nidaqmx()
        self.cfg = cfg
        self.chans = sorted(cfg.channels, key=lambda c: c.ai)
        self.buf = np.zeros(len(self.chans))
        self.ai_index = np.array([c.ai for c in self.chans], dtype=np.int64)
        self.out = np.zeros(1)
        self.valve = -1
        self.late_reads = 0
        self.missed_clocks = 0
        self.watchdog: Any = None
        self.watchdog_note = ""
        self.tasks: list[Any] = []
        self.timeout = 1.0

    def _code(self, exc: Exception) -> int | None:
        return getattr(exc, "error_code", None)

    def start(self, period: float) -> None:
        """Create and start the tasks and the watchdog; read the first sample."""
        nd, cfg = self.nd, self.cfg
        c = nd.constants
        dev = cfg.daq.device
        rate = cfg.loop_rate
        self.timeout = max(10 * period, 0.1)
        try:
            ai = nd.Task("semiactive-ai")
            self.tasks.append(ai)
            for ch in self.chans:
                ai.ai_channels.add_ai_voltage_chan(
                    f"{dev}/ai{ch.ai}", terminal_config=c.TerminalConfiguration[cfg.daq.terminal],
                    min_val=ch.min_volts, max_val=ch.max_volts,
                )  # fmt: skip
            ai.timing.cfg_samp_clk_timing(rate, sample_mode=c.AcquisitionType.HW_TIMED_SINGLE_POINT)
            ao = nd.Task("semiactive-ao")
            self.tasks.append(ao)
            ao.ao_channels.add_ao_voltage_chan(f"{dev}/{cfg.driver.ao}", min_val=cfg.driver.command_min,
                                               max_val=cfg.driver.command_max)  # fmt: skip
            ao.timing.cfg_samp_clk_timing(rate, source=f"/{dev}/ai/SampleClock",
                                          sample_mode=c.AcquisitionType.HW_TIMED_SINGLE_POINT)  # fmt: skip
            do = nd.Task("semiactive-do")
            self.tasks.append(do)
            do.do_channels.add_do_chan(f"{dev}/{cfg.shaker.valve_line}")
            self.reader = nd.stream_readers.AnalogMultiChannelReader(ai.in_stream)
            self.ao_writer = nd.stream_writers.AnalogSingleChannelWriter(ao.out_stream)
            self.do_writer = nd.stream_writers.DigitalSingleChannelWriter(do.out_stream)
            self._arm_watchdog(dev)
            self.ao_writer.write_one_sample(cfg.driver.command_min)
            self.do_writer.write_one_sample_one_line(False)
            self.valve = 0
            ao.start()
            do.start()
            ai.start()
            if self.watchdog is not None:
                self.watchdog.start()
        except nd.errors.DaqError as exc:
            self.close()
            raise RigConnectionError(f"NI-DAQmx: {exc}".splitlines()[0]) from None
        self.seq = -1
        if self.read(np.full(8, np.nan), np.full(8, np.nan)) < 0:
            raise RigConnectionError("NI-DAQmx: no first sample")

    def _arm_watchdog(self, dev: str) -> None:
        nd, cfg = self.nd, self.cfg
        try:
            wd = nd.system.WatchdogTask(dev, timeout=cfg.daq.watchdog_timeout)
            wd.cfg_watchdog_ao_expir_states([nd.system.watchdog.AOExpirationState(
                physical_channel=f"{dev}/{cfg.driver.ao}", expiration_state=cfg.driver.command_min,
                output_type=nd.constants.WatchdogAOExpirState.VOLTAGE)])  # fmt: skip
            wd.cfg_watchdog_do_expir_states([nd.system.watchdog.DOExpirationState(
                physical_channel=f"{dev}/{cfg.shaker.valve_line}",
                expiration_state=nd.constants.Level.LOW)])  # fmt: skip
            self.watchdog = wd
            self.watchdog_note = f"device watchdog armed ({cfg.daq.watchdog_timeout:g} s)"
        except nd.errors.DaqError as exc:
            self.watchdog = None
            self.watchdog_note = ("no device watchdog (" + str(exc).splitlines()[0] + "): outputs "
                                  "go safe only through the driver's and valve's own wiring")  # fmt: skip

    def first_sample(self, chan: np.ndarray, truth: np.ndarray) -> None:
        """The sample read by :meth:`start`."""
        chan[:] = np.nan
        chan[self.ai_index] = self.buf
        truth[:] = np.nan

    def read(self, chan: np.ndarray, truth: np.ndarray) -> int:
        """Block until the next sample clock edge; count late reads and missed clocks."""
        gap = 0
        try:
            self.reader.read_one_sample(self.buf, timeout=self.timeout)
        except self.nd.errors.DaqError as exc:
            code = self._code(exc)
            if code == LATE_READ:
                self.late_reads += 1
            elif code == MISSED_CLOCK:
                self.missed_clocks += 1
                gap = 1  # at least one sample clock passed unread
                self.lost += 1
            else:
                raise RigConnectionError(f"NI-DAQmx read: {exc}".splitlines()[0]) from None
        self.seq += 1 + gap
        self.arrival_ns = time.perf_counter_ns()
        chan[:] = np.nan
        chan[self.ai_index] = self.buf
        truth[:] = np.nan
        return gap

    def write(self, damper_cmd: float, valve: int, flags: int, host_state: int) -> None:
        """Driver command on the AO (HWTSP), valve on the DO when it changes, watchdog reset."""
        from semiactive.rig import protocol as W

        if flags & (W.CMD_STOP | W.CMD_ESTOP):
            damper_cmd, valve = self.cfg.driver.command_min, 0
        try:
            self.ao_writer.write_one_sample(float(damper_cmd))
        except self.nd.errors.DaqError as exc:
            if self._code(exc) == LATE_WRITE:
                self.late_commands += 1
            else:
                raise RigConnectionError(f"NI-DAQmx write: {exc}".splitlines()[0]) from None
        if valve != self.valve:
            self.do_writer.write_one_sample_one_line(bool(valve))
            self.valve = valve
        if self.watchdog is not None:
            self.watchdog.control(self.nd.constants.WDTTaskAction.RESET_TIMER)
        if flags & (W.CMD_STOP | W.CMD_ESTOP):
            self.rig_state = W.RIG_SAFE

    def close(self) -> None:
        """Outputs to the safe state, then stop and close every task."""
        try:
            if getattr(self, "ao_writer", None) is not None:
                self.ao_writer.write_one_sample(self.cfg.driver.command_min)
            if getattr(self, "do_writer", None) is not None:
                self.do_writer.write_one_sample_one_line(False)
        except self.nd.errors.DaqError:
            pass
        for t in [*self.tasks, *([self.watchdog] if self.watchdog is not None else [])]:
            try:
                t.stop()
            except self.nd.errors.DaqError:
                pass
            t.close()
        self.tasks = []
        self.watchdog = None

    def info(self) -> dict[str, Any]:
        return {"name": self.name, "device": self.cfg.daq.device, "watchdog": self.watchdog_note,
                "late_reads": self.late_reads, "missed_clocks": self.missed_clocks}  # fmt: skip

"""Binary UDP protocol between a rig runtime (host) and a rig endpoint.

Two fixed-size packets, little-endian, no padding, each ending in a CRC-32 (zlib/IEEE 802.3,
the same CRC as Ethernet) over every byte before it.  ``docs/rig-protocol.md`` is the
normative description (byte offsets, rates, watchdog semantics); this module is its
reference implementation with :mod:`struct`, plus numpy structured dtypes of the same layout
that the runtime's hot path reads and writes in place (a test checks that both agree).

* :class:`SensorPacket` (type 1, rig -> host, 100 bytes): sent by the rig at every tick of
  its sample clock (1 kHz): sequence number, the rig's tick time, the raw analog inputs in
  volts, the rig's actual outputs, its state and cumulative counters.
* :class:`CommandPacket` (type 2, host -> rig, 36 bytes): the host's answer to one sensor
  packet: the driver command [V], the valve state and flags.
"""

from __future__ import annotations

import math
import struct
import zlib
from dataclasses import dataclass, field

import numpy as np

from semiactive.base.layout import layout, names

MAGIC = 0x5341  # "SA" read as a little-endian u16 (bytes 0x41 0x53)
VERSION = 1
TYPE_SENSOR = 1
TYPE_COMMAND = 2
N_CHANNELS = 8  # analog inputs AI0..AI7 [V]

#: The truth block of a sensor packet (virtual rig only; NaN on hardware), SI: the car's
#: states [m, m, m/s, m/s], the plate position (the car's road) [m], the damper force [N],
#: the damper's effective voltage [V] and the shaker's gauge pressure [Pa].  The virtual
#: rig writes it (:func:`semiactive.rig.plant.rig_outputs`) and the runtime reads it
#: (``estimator.kind = "ideal"``) by these names only.
Truth = layout(
    "Truth", body_disp=1, wheel_disp=1, body_vel=1, wheel_vel=1, plate_pos=1, damper_force=1,
    voltage_eff=1, pressure=1,
)  # fmt: skip
#: Names of the truth block, in packet order.
TRUTH_NAMES = names(Truth)
N_TRUTH = Truth.size

# Command flags (bit masks).
CMD_ARM = 0x01  # the host is armed: the rig may apply non-zero outputs
CMD_RUN_SHAKER = 0x02  # the valve byte is honoured (else the valve exhausts)
CMD_STOP = 0x04  # controlled stop: damper 0, valve exhaust
CMD_ESTOP = 0x08  # emergency stop: as STOP, and the rig latches SAFE
CMD_RESET = 0x10  # (re)start: clear SAFE, rig back to its initial state, counters to 0

# Sensor flags (bit masks).
SEN_WATCHDOG = 0x01  # the watchdog has tripped (outputs forced safe) since the last RESET
SEN_TRUTH = 0x02  # the truth block holds valid data (virtual rig)
SEN_CMD_LATE = 0x04  # the command for the previous tick did not arrive in time
SEN_CONFIG_OK = 0x08  # the RESET's config_crc matched the endpoint's own configuration
SEN_CONFIG_MISMATCH = 0x10  # the endpoint refused a RESET: its config_crc differs

# Rig states (sensor byte ``rig_state``).
RIG_IDLE = 0  # no host yet
RIG_ACTIVE = 1  # applying the host's commands
RIG_SAFE = 2  # outputs forced safe (watchdog, STOP, ESTOP) until RESET

HEADER_FMT = "<HBBIQ"  # magic, version, type, seq, time_ns
SENSOR_FMT = HEADER_FMT + "IBBBBII8f8fI"
COMMAND_FMT = HEADER_FMT + "IBBBBfII"
SENSOR_SIZE = struct.calcsize(SENSOR_FMT)
COMMAND_SIZE = struct.calcsize(COMMAND_FMT)
assert SENSOR_SIZE == 100 and COMMAND_SIZE == 36

#: numpy view of a sensor packet (same bytes as :data:`SENSOR_FMT`).
SENSOR_DTYPE = np.dtype(
    [
        ("magic", "<u2"), ("version", "u1"), ("type", "u1"), ("seq", "<u4"), ("time_ns", "<u8"),
        ("ack_seq", "<u4"), ("rig_state", "u1"), ("flags", "u1"), ("valve", "u1"),
        ("bad_commands", "u1"), ("late_commands", "<u4"), ("dropped_commands", "<u4"),
        ("channels", "<f4", (N_CHANNELS,)), ("truth", "<f4", (N_TRUTH,)), ("crc", "<u4"),
    ]
)  # fmt: skip
#: numpy view of a command packet (same bytes as :data:`COMMAND_FMT`).
COMMAND_DTYPE = np.dtype(
    [
        ("magic", "<u2"), ("version", "u1"), ("type", "u1"), ("seq", "<u4"), ("time_ns", "<u8"),
        ("ack_seq", "<u4"), ("flags", "u1"), ("valve", "u1"), ("host_state", "u1"),
        ("valid_ticks", "u1"), ("damper_cmd", "<f4"), ("config_crc", "<u4"), ("crc", "<u4"),
    ]
)  # fmt: skip
assert SENSOR_DTYPE.itemsize == SENSOR_SIZE and COMMAND_DTYPE.itemsize == COMMAND_SIZE


class ProtocolError(ValueError):
    """A packet of the wrong size, magic, version, type or CRC."""


def crc32(data: bytes | bytearray | memoryview) -> int:
    """CRC-32 (IEEE 802.3, reflected, init and final XOR 0xFFFFFFFF) of ``data``."""
    return zlib.crc32(data) & 0xFFFFFFFF


def _check(buf: bytes | bytearray | memoryview, size: int, ptype: int) -> None:
    if len(buf) != size:
        raise ProtocolError(f"packet of {len(buf)} bytes; expected {size}")
    magic, version, typ = struct.unpack_from("<HBB", buf, 0)
    if magic != MAGIC:
        raise ProtocolError(f"bad magic 0x{magic:04x}; expected 0x{MAGIC:04x}")
    if version != VERSION:
        raise ProtocolError(f"protocol version {version}; this side speaks {VERSION}")
    if typ != ptype:
        raise ProtocolError(f"packet type {typ}; expected {ptype}")
    (crc,) = struct.unpack_from("<I", buf, size - 4)
    if crc != crc32(memoryview(buf)[: size - 4]):
        raise ProtocolError("CRC mismatch")


@dataclass(frozen=True)
class SensorPacket:
    """Rig -> host packet of one sample-clock tick.

    Attributes
    ----------
    seq : int
        Tick number since the last RESET (u32, wraps).
    time_ns : int
        Rig's clock at the sample instant [ns] (u64; monotonic, arbitrary origin).
    ack_seq : int
        ``ack_seq`` of the command in force for this tick (the sample it answered; the kept
        command is the one with the highest ``ack_seq``), 0 before the first.
    rig_state : int
        ``RIG_IDLE``, ``RIG_ACTIVE`` or ``RIG_SAFE``.
    flags : int
        ``SEN_*`` bits.
    valve : int
        Valve state the rig applies (0 exhaust, 1 supply).
    bad_commands : int
        Datagrams the rig dropped since the RESET (bad size, magic, version, type or CRC,
        or from another address), saturating at 255.
    late_commands : int
        Ticks whose expected command had not arrived when the tick started (cumulative).
    dropped_commands : int
        Command packets never received (gaps in their sequence numbers; cumulative).
    channels : tuple of 8 float
        Analog inputs AI0..AI7 [V] (NaN where unused or failed).
    truth : tuple of 8 float
        True states (:data:`TRUTH_NAMES`, SI) from a virtual rig; NaN on hardware.
    """

    seq: int
    time_ns: int
    ack_seq: int = 0
    rig_state: int = RIG_IDLE
    flags: int = 0
    valve: int = 0
    bad_commands: int = 0
    late_commands: int = 0
    dropped_commands: int = 0
    channels: tuple[float, ...] = field(default=(math.nan,) * N_CHANNELS)
    truth: tuple[float, ...] = field(default=(math.nan,) * N_TRUTH)

    def encode(self) -> bytes:
        """Packed bytes (:data:`SENSOR_SIZE`)."""
        if len(self.channels) != N_CHANNELS or len(self.truth) != N_TRUTH:
            raise ProtocolError(f"sensor packet needs {N_CHANNELS} channels and {N_TRUTH} truth")
        body = struct.pack(
            SENSOR_FMT[:-1], MAGIC, VERSION, TYPE_SENSOR, self.seq & 0xFFFFFFFF, self.time_ns,
            self.ack_seq & 0xFFFFFFFF, self.rig_state, self.flags, self.valve,
            min(self.bad_commands, 255), self.late_commands, self.dropped_commands, *self.channels, *self.truth,
        )  # fmt: skip
        return body + struct.pack("<I", crc32(body))

    @classmethod
    def decode(cls, buf: bytes | bytearray | memoryview) -> SensorPacket:
        """Parse and check (size, magic, version, type, CRC); raises :class:`ProtocolError`."""
        _check(buf, SENSOR_SIZE, TYPE_SENSOR)
        v = struct.unpack(SENSOR_FMT, buf)
        return cls(
            seq=v[3], time_ns=v[4], ack_seq=v[5], rig_state=v[6], flags=v[7], valve=v[8],
            bad_commands=v[9], late_commands=v[10], dropped_commands=v[11], channels=tuple(v[12:20]),
            truth=tuple(v[20:28]),
        )  # fmt: skip


@dataclass(frozen=True)
class CommandPacket:
    """Host -> rig packet answering one sensor packet.

    Attributes
    ----------
    seq : int
        Command number (u32, +1 per packet sent).
    time_ns : int
        Host clock when sent [ns].
    ack_seq : int
        ``seq`` of the sensor packet this command answers.
    flags : int
        ``CMD_*`` bits.
    valve : int
        Requested valve state (0 exhaust, 1 supply); honoured only with ``CMD_RUN_SHAKER``.
    host_state : int
        Runtime state (:class:`semiactive.rig.runtime.State` value), informational.
    damper_cmd : float
        Current-driver command [V] (finite; the rig clips it to its command range).
    valid_ticks : int
        Ticks the rig may apply ``damper_cmd``: at ticks ``ack_seq + 1`` to
        ``ack_seq + valid_ticks``; later, without a newer command, the driver minimum (the
        host's safe-output rule for lost samples, enforced by the rig).  0: no limit but the
        watchdog.  The runtime sends ``safety.hold_ticks + 1`` (at most 255).
    config_crc : int
        With ``CMD_RESET``: :func:`config_crc` of the host's rig file, checked by the
        endpoint (0: not checked).  0 in other commands.
    """

    seq: int
    time_ns: int
    ack_seq: int = 0
    flags: int = 0
    valve: int = 0
    host_state: int = 0
    damper_cmd: float = 0.0
    valid_ticks: int = 0
    config_crc: int = 0

    def encode(self) -> bytes:
        """Packed bytes (:data:`COMMAND_SIZE`)."""
        if not math.isfinite(self.damper_cmd):
            raise ProtocolError(f"damper_cmd {self.damper_cmd!r} is not finite")
        body = struct.pack(
            COMMAND_FMT[:-1], MAGIC, VERSION, TYPE_COMMAND, self.seq & 0xFFFFFFFF, self.time_ns,
            self.ack_seq & 0xFFFFFFFF, self.flags, self.valve, self.host_state,
            self.valid_ticks, self.damper_cmd, self.config_crc & 0xFFFFFFFF,
        )  # fmt: skip
        return body + struct.pack("<I", crc32(body))

    @classmethod
    def decode(cls, buf: bytes | bytearray | memoryview) -> CommandPacket:
        """Parse and check (size, magic, version, type, CRC); raises :class:`ProtocolError`."""
        _check(buf, COMMAND_SIZE, TYPE_COMMAND)
        v = struct.unpack(COMMAND_FMT, buf)
        return cls(
            seq=v[3], time_ns=v[4], ack_seq=v[5], flags=v[6], valve=v[7], host_state=v[8],
            valid_ticks=v[9], damper_cmd=v[10], config_crc=v[11],
        )  # fmt: skip


def config_text(cfg) -> str:
    """What both sides must agree on, as the canonical ASCII text :func:`config_crc` hashes.

    ``semiactive-rig/1;rate_mhz=R;watchdog_us=W;cmd_mv=LO..HI;aiN=QUANTITY:LO..HI;...``:
    the loop rate in mHz, the rig watchdog in us, the driver command range in mV, and every
    fitted analog input in increasing ``N`` with its quantity and volt range in mV, all
    integers (rounded), so that firmware can build the same bytes with ``printf``.
    """
    parts = [
        "semiactive-rig/1",
        f"rate_mhz={round(cfg.loop_rate * 1000)}",
        f"watchdog_us={round(cfg.safety.watchdog * 1e6)}",
        f"cmd_mv={round(cfg.driver.command_min * 1000)}..{round(cfg.driver.command_max * 1000)}",
    ]
    for ch in sorted(cfg.channels, key=lambda c: c.ai):
        parts.append(f"ai{ch.ai}={ch.quantity}:{round(ch.min_volts * 1000)}.."
                     f"{round(ch.max_volts * 1000)}")  # fmt: skip
    return ";".join(parts)


def config_crc(cfg) -> int:
    """CRC-32 of :func:`config_text` (never 0: 0 means "not checked")."""
    return crc32(config_text(cfg).encode("ascii")) or 1


def check_buffer(buf: bytearray | memoryview, size: int, ptype: int) -> bool:
    """True when ``buf`` holds a valid packet of ``size`` bytes and type ``ptype`` (no raise)."""
    try:
        _check(buf, size, ptype)
    except ProtocolError:
        return False
    return True


def seal(buf: bytearray, size: int) -> None:
    """Write the CRC of the first ``size - 4`` bytes of ``buf`` into its last 4 (in place)."""
    struct.pack_into("<I", buf, size - 4, crc32(memoryview(buf)[: size - 4]))


def seq_gap(prev: int, new: int) -> int:
    """Packets missing between u32 sequence numbers ``prev`` and ``new`` (wrap-safe).

    -1 for a repeat of ``prev``; >= 2**31 - 1 for an older packet (see :func:`seq_newer`).
    """
    return ((new - prev) & 0xFFFFFFFF) - 1


def seq_newer(prev: int, new: int) -> bool:
    """True when u32 sequence number ``new`` comes after ``prev`` (less than 2**31 ahead)."""
    return 0 < ((new - prev) & 0xFFFFFFFF) < 1 << 31

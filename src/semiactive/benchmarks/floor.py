"""The timing floor of this machine for a two-process 1 kHz loop over loopback UDP.

A reference for ``semiactive rig bench``: the smallest loop of the same shape as a rig run
-- a clock process that spins to each period boundary and sends a 16-byte datagram, and a
host that polls its socket and answers at once -- with none of the project's work in it
(no physics, no controller, no recording).  Its arrival-period error is what the operating
system and the (virtual) machine alone cost; the rig runtime's figure divided by it says how
much the project adds.  Plain Python on both sides, like the runtime and the virtual rig.
"""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from typing import Any

import numpy as np

from semiactive.rig.timing import percentiles

_CLOCK = r"""
import socket, sys, time
port, n, period = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.bind(("127.0.0.1", 0))
s.setblocking(False)
s.sendto(b"hello", ("127.0.0.1", port))
t0 = time.perf_counter_ns()
for k in range(1, n + 1):
    due = t0 + k * period
    while time.perf_counter_ns() < due:
        pass
    s.sendto(time.perf_counter_ns().to_bytes(8, "little") + k.to_bytes(8, "little"),
             ("127.0.0.1", port))
    try:
        while True:
            s.recv(64)
    except BlockingIOError:
        pass
"""


def platform_floor(duration: float = 10.0, period: float = 1e-3) -> dict[str, Any]:
    """Arrival-period error [us] of the minimal loop of the module docstring.

    Parameters
    ----------
    duration : float
        Run time [s].
    period : float
        Clock period [s].

    Returns
    -------
    dict
        ``period_error_us`` and ``latency_us`` (clock send to host arrival) percentiles,
        ``late_fraction`` (arrival intervals off the period by more than half a period) and
        the number of ``ticks``.
    """
    n = max(10, int(round(duration / period)))
    period_ns = int(round(period * 1e9))
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    proc = subprocess.Popen([sys.executable, "-c", _CLOCK, str(port), str(n), str(period_ns)])
    try:
        sock.settimeout(30.0)
        _, peer = sock.recvfrom(64)  # hello
        sock.setblocking(False)
        arr = np.zeros(n, dtype=np.int64)
        sent = np.zeros(n, dtype=np.int64)
        got = 0
        give_up = time.perf_counter_ns() + int((duration + 10.0) * 1e9)
        while got < n and time.perf_counter_ns() < give_up:
            try:
                b = sock.recv(64)
            except BlockingIOError:
                continue
            arr[got] = time.perf_counter_ns()
            sent[got] = int.from_bytes(b[:8], "little")
            sock.sendto(b"ack", peer)
            got += 1
    finally:
        proc.wait(timeout=30)
        sock.close()
    arr, sent = arr[:got], sent[:got]
    err = np.abs(np.diff(arr) * 1e-3 - period * 1e6)
    return {
        "ticks": int(got),
        "period_error_us": percentiles(err),
        "latency_us": percentiles((arr - sent) * 1e-3),
        "late_fraction": float(np.mean(err > period * 1e6 / 2)),
    }

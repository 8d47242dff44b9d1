"""Waiting for absolute deadlines on a desktop OS (used by the virtual rig and the runtime).

``time.sleep`` overshoots by the kernel's timer slack (50 us by default on Linux) plus the
scheduling delay, and on a virtual machine by the time the hypervisor takes to run an idle
virtual CPU again: on the 2-core development VM, ``sleep_until`` with 100 us of spinning
was late by p99 735 us (max 4 ms) at 1 kHz, spinning the whole period by p99 10 us (max
84 us).  So :func:`sleep_until` sleeps only to :data:`SPIN` before the deadline and spins
the rest; the default spins a whole 1 kHz period (one core busy while a rig loop runs, the
price of a 1 kHz loop on a general-purpose OS without a hardware clock), yielding to any
other runnable task at every turn (:func:`polite_spin`).  The runtime's
UDP backend polls its socket the same way (:class:`semiactive.rig.backends.UdpBackend`).
:func:`tune_process` lowers the timer slack to 1 ns (``prctl(PR_SET_TIMERSLACK)``) and,
only when asked, requests ``SCHED_FIFO`` and locks memory (Linux; silently skipped where
not permitted -- the result says what was granted).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys
import time

import numpy as np

SPIN = 1_000_000  # [ns] spun before a deadline instead of sleeping (module docstring)
POLL = 1_000_000  # [ns] the UDP backend polls its socket this long before a sample is due
_PR_SET_TIMERSLACK = 29


def sleep_until(deadline_ns: int, spin_ns: int | None = None) -> int:
    """Return at ``deadline_ns`` (``time.perf_counter_ns`` clock) or later; returns the time.

    Sleeps until ``spin_ns`` (default :data:`SPIN`) before the deadline, then spins.
    """
    spin = SPIN if spin_ns is None else spin_ns
    while True:
        now = time.perf_counter_ns()
        left = deadline_ns - now
        if left <= 0:
            return now
        if left > spin:
            time.sleep((left - spin) * 1e-9)
        else:
            polite_spin()


def polite_spin() -> None:
    """One turn of a busy wait: offer the CPU to any other runnable task, never idle it.

    ``sched_yield`` returns at once when nothing else waits for this CPU, so the loop stays
    awake (the point of spinning: an idle virtual CPU wakes up late), but a browser or a
    test runner sharing the machine still gets its turn instead of being starved.
    """
    if _YIELD is not None:
        _YIELD()


_YIELD = getattr(os, "sched_yield", None)


def tune_process(realtime: bool = False) -> dict[str, bool]:
    """Lower the timer slack; with ``realtime`` try SCHED_FIFO and mlockall (Linux).

    Returns
    -------
    dict
        ``timerslack``, ``sched_fifo``, ``mlockall``: what was granted.
    """
    out = {"timerslack": False, "sched_fifo": False, "mlockall": False}
    if not sys.platform.startswith("linux"):
        return out
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        out["timerslack"] = libc.prctl(_PR_SET_TIMERSLACK, 1, 0, 0, 0) == 0
        if realtime:
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
                out["sched_fifo"] = True
            except (OSError, AttributeError):
                pass
            out["mlockall"] = libc.mlockall(3) == 0  # MCL_CURRENT | MCL_FUTURE
    except OSError:
        pass
    return out


def percentiles(x: np.ndarray) -> dict[str, float]:
    """p50, p99 and max of ``|x|`` over its finite entries (NaN when there are none).

    The summary of every timing series of the rig (period errors, latencies) [unit of x].
    """
    x = np.abs(np.asarray(x, dtype=float))
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {"p50": float("nan"), "p99": float("nan"), "max": float("nan")}
    p50, p99 = np.percentile(x, [50, 99])
    return {"p50": float(p50), "p99": float(p99), "max": float(x.max())}
